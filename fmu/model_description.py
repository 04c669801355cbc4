"""modelDescription.xml for FMI 2.0 and FMI 3.0, written from the variable table.

Dependencies in the ModelStructure are the exact sparsity of the CasADi Jacobian, so they are
complete and never over-state coupling.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import casadi as ca

from .frontend import Experiment
from .symbolic import ExplicitModel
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

    Knowns are states, inputs and parameters; a state depends on itself.
    """
    knowns = table.of_kind(Kind.STATE) + table.of_kind(Kind.INPUT) + table.of_kind(Kind.PARAMETER)
    known_symbols = ca.vertcat(model.x, model.u, model.p)
    rows, cols = model.jacobian_wrt(known_symbols).sparsity().get_triplet()
    unknowns = table.of_kind(Kind.DERIVATIVE) + table.of_kind(Kind.ALGEBRAIC)
    dependencies: dict[int, set[int]] = {e.value_reference: set() for e in unknowns}
    for row, col in zip(rows, cols):
        dependencies[unknowns[row].value_reference].add(knowns[col].value_reference)
    for state in table.of_kind(Kind.STATE):
        dependencies[state.value_reference] = {state.value_reference}
    return {vr: sorted(deps) for vr, deps in dependencies.items()}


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


def _unit_definitions(root: ET.Element, table: VariableTable) -> None:
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in table.units:
        ET.SubElement(units, "Unit", {"name": unit})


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
    if entry.description:
        attributes["description"] = entry.description
    attributes["causality"] = entry.causality
    attributes["variability"] = entry.variability
    if entry.initial and not (fmi_version == 3 and entry.kind is Kind.TIME):
        attributes["initial"] = entry.initial
    return attributes


def fmi2_model_description(header: ModelHeader, table: VariableTable, dependencies: dict[int, list[int]]) -> bytes:
    """modelDescription.xml of an FMI 2.0 FMU with Model Exchange and Co-Simulation."""
    root = _common_root("2.0", header, "guid")
    root.set("numberOfEventIndicators", "0")
    _interfaces_units_experiment(root, header, table, ("canGetAndSetFMUstate", "canSerializeFMUstate",
                                                       "providesDirectionalDerivative"))
    variables = ET.SubElement(root, "ModelVariables")
    listed = [e for e in table.entries if e.kind is not Kind.TIME]
    index_of = {e.value_reference: position + 1 for position, e in enumerate(listed)}
    for entry in listed:
        scalar = ET.SubElement(variables, "ScalarVariable", _variable_attributes(entry, 2))
        real = {}
        if entry.has_start:
            real["start"] = _number(entry.start)
        if entry.derivative_of is not None:
            real["derivative"] = str(index_of[entry.derivative_of])
        if entry.unit:
            real["unit"] = entry.unit
        ET.SubElement(scalar, "Real", real)

    structure = ET.SubElement(root, "ModelStructure")
    continuous_knowns = _continuous_knowns(table)

    def unknown(parent: ET.Element, entry: TableEntry, allowed: set[int] | None) -> None:
        deps = [d for d in dependencies[entry.value_reference] if allowed is None or d in allowed]
        ET.SubElement(parent, "Unknown", {"index": str(index_of[entry.value_reference]),
                                          "dependencies": " ".join(str(index_of[d]) for d in deps)})

    outputs = ET.SubElement(structure, "Outputs")
    for entry in listed:
        if entry.causality == "output":
            unknown(outputs, entry, continuous_knowns)
    if table.of_kind(Kind.DERIVATIVE):  # the schema allows no empty <Derivatives/> (a model without states)
        derivatives = ET.SubElement(structure, "Derivatives")
        for entry in table.of_kind(Kind.DERIVATIVE):
            unknown(derivatives, entry, continuous_knowns)
    initial = ET.SubElement(structure, "InitialUnknowns")
    for entry in listed:
        if entry.initial == "calculated" and (entry.causality == "output" or entry.kind is Kind.DERIVATIVE):
            unknown(initial, entry, None)
    return _serialise(root)


def fmi3_model_description(header: ModelHeader, table: VariableTable, dependencies: dict[int, list[int]]) -> bytes:
    """modelDescription.xml of an FMI 3.0 FMU with Model Exchange and Co-Simulation."""
    root = _common_root("3.0", header, "instantiationToken")
    _interfaces_units_experiment(root, header, table, ("canGetAndSetFMUState", "canSerializeFMUState",
                                                       "providesDirectionalDerivatives"))
    variables = ET.SubElement(root, "ModelVariables")
    for entry in table.entries:
        attributes = _variable_attributes(entry, 3)
        if entry.has_start:
            attributes["start"] = _number(entry.start)
        if entry.derivative_of is not None:
            attributes["derivative"] = str(entry.derivative_of)
        if entry.unit:
            attributes["unit"] = entry.unit
        ET.SubElement(variables, "Float64", attributes)

    structure = ET.SubElement(root, "ModelStructure")
    continuous_knowns = _continuous_knowns(table)

    def unknown(tag: str, entry: TableEntry, allowed: set[int] | None) -> None:
        deps = [d for d in dependencies[entry.value_reference] if allowed is None or d in allowed]
        ET.SubElement(structure, tag, {"valueReference": str(entry.value_reference),
                                       "dependencies": " ".join(map(str, deps))})

    for entry in table.entries:
        if entry.causality == "output":
            unknown("Output", entry, continuous_knowns)
    for entry in table.of_kind(Kind.DERIVATIVE):
        unknown("ContinuousStateDerivative", entry, continuous_knowns)
    for entry in table.entries:
        if entry.initial == "calculated" and (entry.causality == "output" or entry.kind is Kind.DERIVATIVE):
            unknown("InitialUnknown", entry, None)
    return _serialise(root)


def _serialise(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
