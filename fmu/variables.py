"""The one variable table of an FMU: value references, C layout and XML all come from here.

The generic C wrapper keeps every variable in one array indexed by value reference. The table
orders the variables in contiguous groups — time, parameters, states, derivatives, inputs,
algebraics — so the generated code passes slices of that array straight to the CasADi
functions, and the wrapper checks access rights by the group a value reference falls in.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from .symbolic import ExplicitModel


class Kind(str, Enum):
    """Group of a variable; fixes its causality, variability and who may set it."""

    TIME = "TIME"
    PARAMETER = "PARAMETER"
    STATE = "STATE"
    DERIVATIVE = "DERIVATIVE"
    INPUT = "INPUT"
    ALGEBRAIC = "ALGEBRAIC"


@dataclass(frozen=True)
class TableEntry:
    """One row of the variable table."""

    value_reference: int
    name: str
    kind: Kind
    start: float
    unit: str
    description: str
    is_output: bool
    derivative_of: int | None = None  # value reference of the state, for derivatives

    @property
    def causality(self) -> str:
        if self.kind is Kind.TIME:
            return "independent"
        if self.kind is Kind.PARAMETER:
            return "parameter"
        if self.kind is Kind.INPUT:
            return "input"
        return "output" if self.is_output else "local"

    @property
    def variability(self) -> str:
        return "fixed" if self.kind is Kind.PARAMETER else "continuous"

    @property
    def initial(self) -> str | None:
        """FMI ``initial`` attribute; None where the standard forbids it."""
        if self.kind in (Kind.PARAMETER, Kind.STATE):
            return "exact"
        if self.kind in (Kind.DERIVATIVE, Kind.ALGEBRAIC):
            return "calculated"
        return None

    @property
    def has_start(self) -> bool:
        return self.kind in (Kind.PARAMETER, Kind.STATE, Kind.INPUT)

    @property
    def c_identifier(self) -> str:
        """Enum name in the generated header, e.g. ``vr_der_theta1``."""
        cleaned = "".join(ch if ch.isalnum() else "_" for ch in self.name.replace("der(", "der_"))
        return "vr_" + cleaned.strip("_")


@dataclass(frozen=True)
class VariableTable:
    """All variables of a model, in value-reference order."""

    entries: tuple[TableEntry, ...]

    def of_kind(self, kind: Kind) -> list[TableEntry]:
        return [e for e in self.entries if e.kind is kind]

    def first(self, kind: Kind) -> int:
        """Value reference of the first variable of ``kind`` (the group's offset)."""
        group = self.of_kind(kind)
        return group[0].value_reference if group else len(self.entries)

    def by_name(self, name: str) -> TableEntry:
        for entry in self.entries:
            if entry.name == name:
                return entry
        raise KeyError(name)

    @property
    def units(self) -> list[str]:
        return sorted({e.unit for e in self.entries if e.unit})


def variable_table(model: ExplicitModel) -> VariableTable:
    """Lay out ``model``'s variables: time, parameters, states, derivatives, inputs, algebraics."""
    rows: list[TableEntry] = []

    def add(name, kind, start, unit, description, is_output, derivative_of=None):
        rows.append(TableEntry(len(rows), name, kind, start, unit, description, is_output, derivative_of))

    add("time", Kind.TIME, 0.0, "s", "Simulation time", False)
    for v in model.parameters:
        add(v.name, Kind.PARAMETER, v.start, v.unit, v.description, False)
    state_refs = {}
    for v in model.states:
        state_refs[v.name] = len(rows)
        add(v.name, Kind.STATE, v.start, v.unit, v.description, v.name in model.outputs)
    for v in model.states:
        add(f"der({v.name})", Kind.DERIVATIVE, 0.0, _derivative_unit(v.unit), f"Time derivative of {v.name}",
            False, state_refs[v.name])
    for v in model.inputs:
        add(v.name, Kind.INPUT, v.start, v.unit, v.description, False)
    for v in model.algebraics:
        add(v.name, Kind.ALGEBRAIC, v.start, v.unit, v.description, v.name in model.outputs)
    return VariableTable(tuple(rows))


def _derivative_unit(unit: str) -> str:
    if not unit:
        return ""
    if unit.endswith("/s"):
        return unit + "2"
    if unit in ("1", ""):
        return "1/s"
    return unit + "/s"
