"""modelDescription.xml for FMI 2.0 and FMI 3.0, written from the variable table.

Dependencies in the ModelStructure are the exact sparsity of the CasADi Jacobian, so they are
complete and never over-state coupling. Elements that would be empty (a model without outputs
or states) are left out: both schemas require at least one entry in each.
"""
from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import casadi as ca

from .frontend import Experiment
from .initial_unknowns import initial_jacobian
from .symbolic import ExplicitModel, VariableAttributes
from .variables import Kind, TableEntry, VariableTable


@dataclass(frozen=True)
class ModelHeader:
    """What identifies the FMU besides its variables."""

    model_name: str
    model_identifier: str
    instantiation_token: str
    description: str
    generation_tool: str
    experiment: Experiment


def dependency_map(model: ExplicitModel, table: VariableTable) -> dict[int, list[int]]:
    """Value references each unknown (derivative, algebraic) structurally depends on.

    Knowns are states, inputs and (not final) parameters; a state depends on itself.
    """
    knowns = table.of_kind(Kind.STATE) + table.of_kind(Kind.INPUT) + table.of_kind(Kind.PARAMETER)
    known_symbols = ca.vertcat(model.x, model.u, model.p)
    rows, cols = model.jacobian_wrt(known_symbols).sparsity().get_triplet()
    unknowns = table.of_kind(Kind.DERIVATIVE) + table.of_kind(Kind.ALGEBRAIC)
    dependencies: dict[int, set[int]] = {e.value_reference: set() for e in unknowns}
    for row, col in zip(rows, cols):
        if not knowns[col].is_calculated_parameter:  # a known of nothing: fixed at build time
            dependencies[unknowns[row].value_reference].add(knowns[col].value_reference)
    for state in table.of_kind(Kind.STATE):
        dependencies[state.value_reference] = {state.value_reference}
    for calculated in [e for e in table.of_kind(Kind.PARAMETER) if e.is_calculated_parameter]:
        dependencies[calculated.value_reference] = set()  # a final parameter is its literal binding
    for discrete in table.of_kind(Kind.DISCRETE):  # changed by events only, not by the continuous knowns
        dependencies[discrete.value_reference] = set()
    return {vr: sorted(deps) for vr, deps in dependencies.items()}


def initial_dependency_map(model: ExplicitModel, table: VariableTable,
                           dependencies: dict[int, list[int]]) -> dict[int, list[int]]:
    """Value references each initial unknown depends on, among the knowns of Initialization Mode
    (tunable parameters, inputs, states with ``initial = "exact"``): the exact sparsity of
    :func:`fmu.initial_unknowns.initial_jacobian`, through the calculated parameters, start
    expressions, initial equations and loops, as the FMU's directional derivatives compute it.
    The other entries are those of ``dependencies`` (:func:`dependency_map`): a final parameter
    bound to a literal depends on nothing.
    """
    unknowns = (table.of_kind(Kind.CALCULATED_PARAMETER) + table.of_kind(Kind.STATE) + table.of_kind(Kind.DERIVATIVE)
                + table.of_kind(Kind.ALGEBRAIC))
    knowns = table.of_kind(Kind.STATE) + table.of_kind(Kind.INPUT) + table.of_kind(Kind.PARAMETER)
    initial = dict(dependencies)
    by_unknown: dict[int, set[int]] = {e.value_reference: set() for e in unknowns}
    rows, cols = initial_jacobian(model).sparsity().get_triplet()
    for row, col in zip(rows, cols):
        known = knowns[col]  # the start value of a state the initialisation computes or solves for is no known
        if not known.is_calculated_parameter and not (known.kind is Kind.STATE and known.initial != "exact"):
            by_unknown[unknowns[row].value_reference].add(known.value_reference)
    initial.update({vr: sorted(deps) for vr, deps in by_unknown.items()})
    return initial


def _is_initial_unknown(entry: TableEntry) -> bool:
    """Listed in InitialUnknowns: calculated outputs, derivatives and calculated parameters, and
    the states that the initialisation solves for or computes."""
    return entry.initial in ("approx", "calculated") and (entry.causality in ("output", "calculatedParameter")
                                                          or entry.kind in (Kind.DERIVATIVE, Kind.STATE))


def _continuous_knowns(table: VariableTable) -> set[int]:
    return {e.value_reference for e in table.of_kind(Kind.STATE) + table.of_kind(Kind.INPUT)}


def _number(value: float) -> str:
    return repr(float(value))


def _common_root(version: str, header: ModelHeader, token_attribute: str) -> ET.Element:
    return ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": version,
            "modelName": header.model_name,
            token_attribute: header.instantiation_token,
            "description": header.description,
            "generationTool": header.generation_tool,
            "variableNamingConvention": "structured",
        },
    )


def _interfaces_units_experiment(root: ET.Element, header: ModelHeader, table: VariableTable,
                                 capability_flags: tuple[str, ...]) -> None:
    """ModelExchange and CoSimulation (with ``capability_flags`` true, spelled as the FMI version
    spells them), UnitDefinitions and DefaultExperiment, in the order both schemas require."""
    capabilities = {"modelIdentifier": header.model_identifier, **dict.fromkeys(capability_flags, "true")}
    ET.SubElement(root, "ModelExchange", capabilities)
    ET.SubElement(root, "CoSimulation", {**capabilities, "canHandleVariableCommunicationStepSize": "true"})
    _unit_definitions(root, table)
    _default_experiment(root, header.experiment)


# SI base-unit exponents (kg, m, s, A, K, mol, cd, rad) and factor of the unit symbols that
# Modelica unit strings use (Modelica Language Specification 19.1); "g" is 1e-3 kg.
_BASE_NAMES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_SYMBOLS: dict[str, tuple[tuple[int, ...], float, float]] = {  # exponents, factor, offset
    "kg": ((1, 0, 0, 0, 0, 0, 0, 0), 1.0, 0.0), "g": ((1, 0, 0, 0, 0, 0, 0, 0), 1e-3, 0.0),
    "m": ((0, 1, 0, 0, 0, 0, 0, 0), 1.0, 0.0), "s": ((0, 0, 1, 0, 0, 0, 0, 0), 1.0, 0.0),
    "A": ((0, 0, 0, 1, 0, 0, 0, 0), 1.0, 0.0), "K": ((0, 0, 0, 0, 1, 0, 0, 0), 1.0, 0.0),
    "mol": ((0, 0, 0, 0, 0, 1, 0, 0), 1.0, 0.0), "cd": ((0, 0, 0, 0, 0, 0, 1, 0), 1.0, 0.0),
    "rad": ((0, 0, 0, 0, 0, 0, 0, 1), 1.0, 0.0), "deg": ((0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180, 0.0),
    "rev": ((0, 0, 0, 0, 0, 0, 0, 1), 2 * math.pi, 0.0), "sr": ((0,) * 8, 1.0, 0.0),
    "min": ((0, 0, 1, 0, 0, 0, 0, 0), 60.0, 0.0), "h": ((0, 0, 1, 0, 0, 0, 0, 0), 3600.0, 0.0),
    "Hz": ((0, 0, -1, 0, 0, 0, 0, 0), 1.0, 0.0), "N": ((1, 1, -2, 0, 0, 0, 0, 0), 1.0, 0.0),
    "Pa": ((1, -1, -2, 0, 0, 0, 0, 0), 1.0, 0.0), "bar": ((1, -1, -2, 0, 0, 0, 0, 0), 1e5, 0.0),
    "J": ((1, 2, -2, 0, 0, 0, 0, 0), 1.0, 0.0), "W": ((1, 2, -3, 0, 0, 0, 0, 0), 1.0, 0.0),
    "C": ((0, 0, 1, 1, 0, 0, 0, 0), 1.0, 0.0), "V": ((1, 2, -3, -1, 0, 0, 0, 0), 1.0, 0.0),
    "Ohm": ((1, 2, -3, -2, 0, 0, 0, 0), 1.0, 0.0), "F": ((-1, -2, 4, 2, 0, 0, 0, 0), 1.0, 0.0),
    "S": ((-1, -2, 3, 2, 0, 0, 0, 0), 1.0, 0.0), "Wb": ((1, 2, -2, -1, 0, 0, 0, 0), 1.0, 0.0),
    "T": ((1, 0, -2, -1, 0, 0, 0, 0), 1.0, 0.0), "H": ((1, 2, -2, -2, 0, 0, 0, 0), 1.0, 0.0),
    "l": ((0, 3, 0, 0, 0, 0, 0, 0), 1e-3, 0.0), "degC": ((0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15),
}
_PREFIXES = {"T": 1e12, "G": 1e9, "M": 1e6, "k": 1e3, "h": 1e2, "da": 1e1, "d": 1e-1, "c": 1e-2, "m": 1e-3,
             "u": 1e-6, "n": 1e-9, "p": 1e-12}
_UNIT_FACTOR = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


def base_unit(unit: str) -> tuple[tuple[int, ...], float, float] | None:
    """SI exponents, factor and offset of a Modelica unit string ("N.m", "m/s2", "1/s", "mm");
    None when it uses a symbol outside the table (the unit is then exported by name only)."""
    numerator, _, denominator = unit.partition("/")
    exponents, factor, offset = [0] * len(_BASE_NAMES), 1.0, 0.0
    for part, sign in ((numerator, 1), (denominator, -1)):
        if part in ("", "1"):
            continue
        for term in part.split("."):
            match = _UNIT_FACTOR.match(term)
            if not match:
                return None
            symbol, power = match.group(1), int(match.group(2) or 1) * sign
            scale = 1.0
            if symbol not in _SYMBOLS:
                prefix = next((p for p in sorted(_PREFIXES, key=len, reverse=True)
                               if symbol.startswith(p) and symbol[len(p):] in _SYMBOLS), None)
                if prefix is None:
                    return None
                scale, symbol = _PREFIXES[prefix], symbol[len(prefix):]
            symbol_exponents, symbol_factor, symbol_offset = _SYMBOLS[symbol]
            offset = symbol_offset if unit == symbol else offset  # an offset applies to a lone unit only
            exponents = [e + power * s for e, s in zip(exponents, symbol_exponents)]
            factor *= (scale * symbol_factor) ** power
    return tuple(exponents), factor, offset


def _unit_definitions(root: ET.Element, table: VariableTable) -> None:
    display_units: dict[str, set[str]] = {}
    for attributes in (entry.attributes for entry in table.entries):
        if attributes.unit:
            display_units.setdefault(attributes.unit, set())
            if attributes.display_unit and attributes.display_unit != attributes.unit:
                display_units[attributes.unit].add(attributes.display_unit)
    if not display_units:
        return
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted(display_units):
        element = ET.SubElement(units, "Unit", {"name": unit})
        base = base_unit(unit)
        if base is None:
            continue
        exponents, factor, offset = base
        attributes = {name: str(power) for name, power in zip(_BASE_NAMES, exponents) if power}
        if factor != 1.0:
            attributes["factor"] = _number(factor)
        if offset:
            attributes["offset"] = _number(offset)
        ET.SubElement(element, "BaseUnit", attributes)
        for display in sorted(display_units[unit]):
            shown = base_unit(display)
            if shown is None or shown[0] != exponents:
                continue  # not a unit of the same dimension: not a display unit the tool can convert to
            # display value = factor * value + offset (FMI 2.0 2.2.2, FMI 3.0 2.4.3)
            display_factor = factor / shown[1]
            ET.SubElement(element, "DisplayUnit", {"name": display, "factor": _number(display_factor),
                                                   "offset": _number((offset - shown[2]) / shown[1])})


def _default_experiment(root: ET.Element, experiment: Experiment) -> None:
    attributes = {
        "startTime": _number(experiment.start_time),
        "stopTime": _number(experiment.stop_time),
        "tolerance": _number(experiment.tolerance),
    }
    if experiment.interval:
        attributes["stepSize"] = _number(experiment.interval)
    ET.SubElement(root, "DefaultExperiment", attributes)


def _variable_attributes(entry: TableEntry, fmi_version: int) -> dict[str, str]:
    attributes = {"name": entry.name, "valueReference": str(entry.value_reference)}
    if entry.attributes.description:
        attributes["description"] = entry.attributes.description
    attributes["causality"] = entry.causality
    attributes["variability"] = entry.variability
    if entry.initial and not (fmi_version == 3 and entry.kind is Kind.TIME):
        attributes["initial"] = entry.initial
    return attributes


def _start_text(entry: TableEntry) -> str:
    if entry.attributes.type_name == "Boolean":
        return "true" if entry.start else "false"
    if entry.attributes.type_name == "Integer":
        return str(int(entry.start))
    return _number(entry.start)


def _type_attributes(variable: VariableAttributes) -> dict[str, str]:
    """quantity, unit, displayUnit, min, max, nominal as the type allows (in schema order)."""
    if variable.type_name == "Boolean":
        return {}
    as_text = _number if variable.type_name == "Real" else (lambda value: str(int(value)))
    attributes = {"quantity": variable.quantity} if variable.quantity else {}
    if variable.type_name == "Real":
        if variable.unit:
            attributes["unit"] = variable.unit
        if variable.display_unit and variable.unit and variable.display_unit != variable.unit:
            attributes["displayUnit"] = variable.display_unit
    for name, value in (("min", variable.minimum), ("max", variable.maximum)):
        if value is not None:
            attributes[name] = as_text(value)
    if variable.type_name == "Real" and variable.nominal is not None:
        attributes["nominal"] = _number(variable.nominal)
    return attributes


def fmi2_model_description(header: ModelHeader, table: VariableTable, dependencies: dict[int, list[int]],
                           initial_dependencies: dict[int, list[int]] | None = None) -> bytes:
    """modelDescription.xml of an FMI 2.0 FMU with Model Exchange and Co-Simulation.

    ``initial_dependencies`` (default ``dependencies``): see :func:`initial_dependency_map`.
    """
    root = _common_root("2.0", header, "guid")
    root.set("numberOfEventIndicators", str(sum(e.event_indicator for e in table.entries)))
    _interfaces_units_experiment(root, header, table, ("canGetAndSetFMUstate", "canSerializeFMUstate",
                                                       "providesDirectionalDerivative"))
    variables = ET.SubElement(root, "ModelVariables")
    listed = [e for e in table.entries if e.kind is not Kind.TIME and e.exported]
    index_of = {e.value_reference: position + 1 for position, e in enumerate(listed)}
    for entry in listed:
        scalar = ET.SubElement(variables, "ScalarVariable", _variable_attributes(entry, 2))
        typed = _type_attributes(entry.attributes)
        if entry.has_start:
            typed["start"] = _start_text(entry)
        if entry.derivative_of is not None:
            typed["derivative"] = str(index_of[entry.derivative_of])
        ET.SubElement(scalar, entry.attributes.type_name, typed)

    structure = ET.SubElement(root, "ModelStructure")
    continuous_knowns = _continuous_knowns(table)

    def unknowns(tag: str, entries: list[TableEntry], allowed: set[int] | None, by_unknown=dependencies) -> None:
        if not entries:
            return
        parent = ET.SubElement(structure, tag)
        for entry in entries:
            deps = [d for d in by_unknown[entry.value_reference] if allowed is None or d in allowed]
            ET.SubElement(parent, "Unknown", {"index": str(index_of[entry.value_reference]),
                                              "dependencies": " ".join(str(index_of[d]) for d in deps)})

    unknowns("Outputs", [e for e in listed if e.causality == "output"], continuous_knowns)
    unknowns("Derivatives", table.of_kind(Kind.DERIVATIVE), continuous_knowns)
    unknowns("InitialUnknowns", [e for e in listed if _is_initial_unknown(e)], None,
             initial_dependencies or dependencies)
    return _serialise(root)


_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def fmi3_model_description(header: ModelHeader, table: VariableTable, dependencies: dict[int, list[int]],
                           initial_dependencies: dict[int, list[int]] | None = None) -> bytes:
    """modelDescription.xml of an FMI 3.0 FMU with Model Exchange and Co-Simulation.

    ``initial_dependencies`` (default ``dependencies``): see :func:`initial_dependency_map`.
    """
    root = _common_root("3.0", header, "instantiationToken")
    _interfaces_units_experiment(root, header, table, ("canGetAndSetFMUState", "canSerializeFMUState",
                                                       "providesDirectionalDerivatives", "providesAdjointDerivatives"))
    variables = ET.SubElement(root, "ModelVariables")
    exported = [e for e in table.entries if e.exported]
    for entry in exported:
        attributes = _variable_attributes(entry, 3)
        attributes.update(_type_attributes(entry.attributes))
        if entry.has_start:
            attributes["start"] = _start_text(entry)
        if entry.derivative_of is not None:
            attributes["derivative"] = str(entry.derivative_of)
        ET.SubElement(variables, _FMI3_TYPES[entry.attributes.type_name], attributes)

    structure = ET.SubElement(root, "ModelStructure")
    continuous_knowns = _continuous_knowns(table)

    def unknown(tag: str, entry: TableEntry, allowed: set[int] | None, by_unknown=dependencies) -> None:
        deps = [d for d in by_unknown[entry.value_reference] if allowed is None or d in allowed]
        ET.SubElement(structure, tag, {"valueReference": str(entry.value_reference),
                                       "dependencies": " ".join(map(str, deps))})

    for entry in exported:
        if entry.causality == "output":
            unknown("Output", entry, continuous_knowns)
    for entry in table.of_kind(Kind.DERIVATIVE):
        unknown("ContinuousStateDerivative", entry, continuous_knowns)
    for entry in exported:
        if _is_initial_unknown(entry):
            unknown("InitialUnknown", entry, None, initial_dependencies or dependencies)
    for entry in exported:
        if entry.event_indicator:
            unknown("EventIndicator", entry, continuous_knowns)
    return _serialise(root)


def _serialise(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
