"""The one variable table of an FMU: value references, C layout and XML all come from here.

The generic C wrapper keeps every variable in one array indexed by value reference (Integer
and Boolean values too, as doubles). The table orders the variables in contiguous groups —
time, parameters, discrete variables, calculated parameters, states, derivatives, inputs, algebraics — so the generated code passes
slices of that array straight to the CasADi functions, and the wrapper checks access rights by
the group a value reference falls in and, per variable, its type, range and finality
(``model_variables.c``, :func:`write_variable_attributes`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from .errors import UnsupportedModelError
from .symbolic import ExplicitModel, Variable, VariableAttributes


class Kind(str, Enum):
    """Group of a variable; fixes its causality, variability and who may set it."""

    TIME = "TIME"
    PARAMETER = "PARAMETER"
    DISCRETE = "DISCRETE"  # changed only at events; right after the parameters (one argument of the C functions)
    CALCULATED_PARAMETER = "CALCULATED_PARAMETER"  # bound to an expression of the parameters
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
    is_output: bool
    attributes: VariableAttributes = VariableAttributes()  # a final parameter is a calculatedParameter
    derivative_of: int | None = None  # value reference of the state, for derivatives
    exported: bool = True  # False for the event machinery's own memories, kept out of the XML
    event_indicator: bool = False  # an algebraic variable that is one of the model's event indicators
    # states the initialisation solves for ("approx": start is Newton's guess) or computes from
    # parameters ("calculated"); None: the kind's default
    initial_override: str | None = None

    @property
    def causality(self) -> str:
        if self.kind is Kind.TIME:
            return "independent"
        if self.kind is Kind.PARAMETER:
            return "calculatedParameter" if self.attributes.final else "parameter"
        if self.kind is Kind.CALCULATED_PARAMETER:
            return "calculatedParameter"
        if self.kind is Kind.INPUT:
            return "input"
        return "output" if self.is_output else "local"

    @property
    def variability(self) -> str:
        if self.kind in (Kind.PARAMETER, Kind.CALCULATED_PARAMETER):
            return "fixed"
        return "continuous" if self.attributes.type_name == "Real" and self.kind is not Kind.DISCRETE else "discrete"

    @property
    def initial(self) -> str | None:
        """FMI ``initial`` attribute; None where the standard forbids it."""
        if self.initial_override:
            return self.initial_override
        if self.kind is Kind.PARAMETER:
            return "calculated" if self.attributes.final else "exact"
        if self.kind in (Kind.STATE, Kind.DISCRETE):
            return "exact"
        if self.kind in (Kind.DERIVATIVE, Kind.ALGEBRAIC, Kind.CALCULATED_PARAMETER):
            return "calculated"
        return None

    @property
    def has_start(self) -> bool:
        return (self.kind in (Kind.STATE, Kind.DISCRETE, Kind.INPUT) and self.initial != "calculated") or (
            self.kind is Kind.PARAMETER and not self.attributes.final)

    @property
    def is_calculated_parameter(self) -> bool:
        return (self.kind is Kind.PARAMETER and self.attributes.final) or self.kind is Kind.CALCULATED_PARAMETER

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


def variable_table(model: ExplicitModel) -> VariableTable:
    """Lay out ``model``'s variables: time, parameters, discrete, calculated parameters, states,
    derivatives, inputs, algebraics (the event indicators last)."""
    rows: list[TableEntry] = []

    def add(kind: Kind, variable: Variable, is_output: bool, event_indicator: bool = False,
            initial_override: str | None = None) -> None:
        attributes = variable.attributes
        low = -math.inf if attributes.minimum is None else attributes.minimum
        high = math.inf if attributes.maximum is None else attributes.maximum
        if not low <= variable.start <= high:  # the FMU would refuse its own start value
            raise UnsupportedModelError(f"{model.name}: {variable.name} = {variable.start:g} is outside its range "
                                        f"[{low:g}, {high:g}]")
        rows.append(TableEntry(len(rows), variable.name, kind, variable.start, is_output, attributes,
                               event_indicator=event_indicator, initial_override=initial_override))

    rows.append(TableEntry(0, "time", Kind.TIME, 0.0, False,
                           VariableAttributes(unit="s", description="Simulation time", quantity="Time")))
    for v in model.parameters:
        add(Kind.PARAMETER, v, False)
    if model.events:
        for v in model.events.discrete:
            add(Kind.DISCRETE, v, v.name in model.outputs)
        for name, start in zip(model.events.hidden_names, model.events.hidden_starts):
            rows.append(TableEntry(len(rows), name, Kind.DISCRETE, start, False, exported=False))
    for v in model.calculated_parameters:
        add(Kind.CALCULATED_PARAMETER, v, False)
    state_refs = {}
    initialisation = model.initialisation
    for index, v in enumerate(model.states):
        state_refs[v.name] = len(rows)
        initial = None
        if initialisation and index in initialisation.free:
            initial = "approx"
        elif initialisation and index in initialisation.start_values:
            initial = "calculated"
        add(Kind.STATE, v, v.name in model.outputs, initial_override=initial)
    for v in model.states:
        attributes = VariableAttributes(unit=_derivative_unit(v.attributes.unit),
                                        description=f"Time derivative of {v.name}")
        rows.append(TableEntry(len(rows), f"der({v.name})", Kind.DERIVATIVE, 0.0, False, attributes,
                               state_refs[v.name]))
    for v in model.inputs:
        add(Kind.INPUT, v, False)
    first_indicator = len(model.algebraics) - (model.events.indicators.numel() if model.events else 0)
    for position, v in enumerate(model.algebraics):
        add(Kind.ALGEBRAIC, v, v.name in model.outputs, event_indicator=position >= first_indicator)
    return VariableTable(tuple(rows))


_C_TYPES = {"Real": "VARIABLE_REAL", "Integer": "VARIABLE_INTEGER", "Boolean": "VARIABLE_BOOLEAN"}


def _c_number(value: float | None, default: str) -> str:
    return default if value is None else repr(float(value))


def _c_attributes(attributes: VariableAttributes) -> str:
    """The ``VariableAttributes`` initialiser (fmu_core.h) of one variable."""
    return (f"{{{_C_TYPES[attributes.type_name]}, {_c_number(attributes.minimum, '-INFINITY')}, "
            f"{_c_number(attributes.maximum, 'INFINITY')}, {_c_number(attributes.nominal, '1.0')}, "
            f"{int(attributes.final)}}}")


def write_variable_attributes(table: VariableTable, folder: Path) -> Path:
    """Write ``model_variables.c``: each variable's type, range, nominal and finality, by value
    reference, for the wrapper's checks (``MODEL_VARIABLE_ATTRIBUTES`` in fmu_core.h)."""
    rows = [f"    {_c_attributes(entry.attributes)}, /* {entry.name} */" for entry in table.entries]
    path = folder / "model_variables.c"
    path.write_text("/* Generated by dipc-suite from the variable table; do not edit. */\n"
                    "#include <math.h>\n#include \"fmu_core.h\"\n\n"
                    "const VariableAttributes MODEL_VARIABLE_ATTRIBUTES[N_VARIABLES] = {\n"
                    + "\n".join(rows) + "\n};\n")
    return path


def _derivative_unit(unit: str) -> str:
    if not unit:
        return ""
    if unit.endswith("/s"):
        return unit + "2"
    if unit in ("1", ""):
        return "1/s"
    return unit + "/s"
