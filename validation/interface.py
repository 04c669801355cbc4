"""The interface of a model, read from its model description, and what changed between two.

The interface is what a user of the model sees and sets: its inputs, outputs, parameters and
continuous states. Calculated parameters are left out with the locals: they follow from the
parameters (a change of them shows in the behaviour), and a model built of components has many
that a flat model of the same system has not. The independent variable is left out: it is
time in every FMU, and FMI 3 declares it where FMI 2 need not. For each the
causality, variability, type, unit, min and max are kept, and the start value of parameters and
states (the defaults a simulation starts from). Local variables that are not states are internals
of one tool's translation and not compared (two tools name and keep them differently).

FMI 2 and FMI 3 spell the same types differently; ``Real`` and ``Float64``, ``Integer`` and
``Int32`` compare equal.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from .records import CheckRecord, Verdict

#: FMI 2 type names as their FMI 3 equivalents.
FMI3_TYPE_NAMES = {"Real": "Float64", "Integer": "Int32"}
#: Attributes compared for every variable of the interface, in the order they are reported.
COMPARED_ATTRIBUTES = ("causality", "variability", "type", "unit", "min", "max")
INTERFACE_STAGE = "equivalence:interface"


@dataclass(frozen=True)
class InterfaceVariable:
    """One variable of the interface; attribute values as the model description spells them
    (strings), None where it gives none."""

    name: str
    causality: str
    variability: str
    type: str
    unit: str | None
    min: str | None
    max: str | None
    start: str | None
    is_state: bool

    @property
    def kind(self) -> str:
        """How messages name it: "parameter", "state", "input", "output", ..."""
        return "state" if self.is_state else self.causality

    @property
    def has_compared_start(self) -> bool:
        """Whether a change of its start value is an interface difference (parameters, states)."""
        return self.is_state or self.causality == "parameter"


def _text(value) -> str | None:
    return None if value is None else str(value)


def interface_of(model_description) -> dict[str, InterfaceVariable]:
    """The interface (name -> :class:`InterfaceVariable`) of an fmpy ``ModelDescription``."""
    states = {d.variable.derivative.name for d in model_description.derivatives if d.variable.derivative}
    interface = {}
    for variable in model_description.modelVariables:
        if variable.causality in ("independent", "calculatedParameter") or (
                variable.causality == "local" and variable.name not in states):
            continue
        declared = variable.declaredType
        unit = variable.unit or (declared.unit if declared is not None else None)
        interface[variable.name] = InterfaceVariable(
            name=variable.name, causality=variable.causality, variability=variable.variability,
            type=FMI3_TYPE_NAMES.get(variable.type, variable.type), unit=unit or None,
            min=_text(variable.min if variable.min is not None else getattr(declared, "min", None)),
            max=_text(variable.max if variable.max is not None else getattr(declared, "max", None)),
            start=_text(variable.start), is_state=variable.name in states)
    return interface


def interface_to_json(interface: dict[str, InterfaceVariable]) -> list[dict]:
    """The interface as JSON-friendly dicts (read back by :func:`interface_from_json`)."""
    return [asdict(variable) for variable in interface.values()]


def interface_from_json(data: list[dict]) -> dict[str, InterfaceVariable]:
    """The interface written by :func:`interface_to_json`."""
    variables = [InterfaceVariable(**entry) for entry in data]
    return {variable.name: variable for variable in variables}


def _same_value(first: str | None, second: str | None) -> bool:
    """Equal as numbers when both are numbers ("1" and "1.0"), else as text."""
    if first is None or second is None:
        return first == second
    try:
        return float(first) == float(second)
    except ValueError:
        return first == second


def compare_interfaces(first: dict[str, InterfaceVariable], second: dict[str, InterfaceVariable],
                       first_label: str = "A", second_label: str = "B") -> list[CheckRecord]:
    """One FAIL record per difference of ``second``'s interface from ``first``'s, or a single
    PASS record when there is none.

    Each record's element is the variable, its message names it with both values, e.g.
    ``"parameter m3: start 1 → 1.02 kg"`` or ``"output kineticEnergy: only in B"``.
    """
    records = []

    def differs(variable: str, expected, measured, message: str) -> None:
        records.append(CheckRecord("interface", INTERFACE_STAGE, variable, expected, measured, "equal",
                                   Verdict.FAIL, message))

    for name in first.keys() | second.keys():
        if name not in second or name not in first:
            present, label = (first[name], first_label) if name in first else (second[name], second_label)
            differs(name, label == first_label, label == second_label, f"{present.kind} {name}: only in {label}")
    for name in sorted(first.keys() & second.keys()):
        a, b = first[name], second[name]
        for attribute in COMPARED_ATTRIBUTES:
            before, after = getattr(a, attribute), getattr(b, attribute)
            if not _same_value(before, after):
                differs(name, before, after, f"{a.kind} {name}: {attribute} {before} → {after}")
        if a.is_state != b.is_state:
            differs(name, a.is_state, b.is_state,
                    f"{a.kind} {name}: {'a state' if a.is_state else 'not a state'} in {first_label}, "
                    f"{'a state' if b.is_state else 'not a state'} in {second_label}")
        if (a.has_compared_start or b.has_compared_start) and not _same_value(a.start, b.start):
            unit = f" {a.unit}" if a.unit else ""
            differs(name, a.start, b.start, f"{a.kind} {name}: start {a.start} → {b.start}{unit}")
    records.sort(key=lambda record: record.element)
    if not records:
        records.append(CheckRecord("interface", INTERFACE_STAGE, "interface", len(first), len(second), "equal",
                                   Verdict.PASS, f"the interfaces agree ({len(first)} variables)"))
    return records
