"""SSP: read a system from ``.ssp`` / ``.ssd`` files and write a configured system as ``.ssp``.

The written package is one SystemStructure.ssd plus the FMUs under ``resources/``, with the
start values as inline parameter sets and the time grid both in the SSD default experiment and
in OMSimulator's annotation (a weakly coupled system with a fixed-step master), so OMSimulator
takes it as is. The rest of the scenario, which SSP has no element for, is written in an
annotation of the suite's own namespace (:data:`DIPC_NS`, type :data:`DIPC_ANNOTATION`) on the
system: coupling order, disturbances, sensor noise with its seed, saturations, delayed inputs,
recorded signals, the integrator tolerance of Model Exchange components and each component's
interface. Every number is written in its shortest exact form, so reading the package back gives
the same scenario to the last bit. Other tools ignore the annotation (SSP allows any). Reading
uses fmpy's SSD reader (schema-validated); nested systems and signal dictionaries are not
supported.
"""
from __future__ import annotations

import shutil
import tempfile
import zipfile
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree as ET

from fmpy.ssp.ssd import System, read_ssd

from .config import (Component, Connection, CouplingOrder, Disturbance, DisturbanceKind, Saturation, Scenario,
                     SensorNoise, SystemConfig, split_signal)
from .errors import CosimConfigError
from .instance import REAL_TYPES
from .master import CoSimulation

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
#: The Scenario fields written (time grid in the default experiment and OMSimulator's master, the
#: rest in the suite's annotation); write_ssp refuses a scenario that sets any other.
WRITTEN_SCENARIO_FIELDS = ("start_time", "stop_time", "step_size", "order", "relative_tolerance", "disturbances",
                           "noise", "saturations", "delayed_inputs", "extra_outputs")
#: The suite's own namespace and annotation type, for the scenario SSP cannot express.
DIPC_NS = "https://dipc-suite.invalid/ssp/scenario/1"
DIPC_ANNOTATION = "org.dipc-suite.scenario"
FMU_MIME_TYPE = "application/x-fmu-sharedlibrary"
SSD_FILE = "SystemStructure.ssd"

for _prefix, _uri in (("ssd", SSD_NS), ("ssc", SSC_NS), ("ssv", SSV_NS), ("oms", OMS_NS), ("dipc", DIPC_NS)):
    ET.register_namespace(_prefix, _uri)


def _tag(namespace: str, name: str) -> str:
    return f"{{{namespace}}}{name}"


@dataclass(frozen=True)
class SspSystem:
    """A system read from SSP, with the time grid it declares (None where it declares none)."""

    system: SystemConfig
    start_time: float | None
    stop_time: float | None
    step_size: float | None
    modifiers: dict = field(default_factory=dict)  # Scenario fields from the suite's annotation

    def scenario(self, **overrides) -> Scenario:
        """A :class:`Scenario` on the declared time grid with the declared modifiers, with
        ``overrides`` applied."""
        declared = {"start_time": self.start_time, "stop_time": self.stop_time, "step_size": self.step_size}
        return Scenario(**{**{k: v for k, v in declared.items() if v is not None}, **self.modifiers, **overrides})


def write_ssp(system: SystemConfig, scenario: Scenario, path: Path | str, name: str = "dipc") -> Path:
    """Write ``system`` and the whole of ``scenario`` as an SSP package.

    The connections written are the resolved ones (matched by name when the system has none),
    and every signal is written in its FMU's own name (a name map's aliases are resolved), so
    :func:`read_ssp` gives a system and scenario that simulate identically.

    Raises
    ------
    CosimConfigError
        When the scenario sets something the package cannot hold (none today; a Scenario field
        added later is refused until it is written), or the system cannot be configured.
    """
    path = Path(path)
    unwritten = [f.name for f in fields(Scenario) if f.name not in WRITTEN_SCENARIO_FIELDS
                 and getattr(scenario, f.name) != (f.default if f.default is not MISSING else f.default_factory())]
    if unwritten:
        raise CosimConfigError(f"{path.name}: the scenario's {', '.join(unwritten)} cannot be written as SSP yet")
    with CoSimulation(system, scenario) as cosimulation:  # resolves connections, checks names
        connections = cosimulation.connections
        ports = {c.name: cosimulation.instances[c.name] for c in system.components}
        root = ET.Element(_tag(SSD_NS, "SystemStructureDescription"), {"version": "1.0", "name": name})
        ssd_system = ET.SubElement(root, _tag(SSD_NS, "System"), {"name": "system"})
        elements = ET.SubElement(ssd_system, _tag(SSD_NS, "Elements"))
        for component in system.components:
            instance = ports[component.name]
            element = ET.SubElement(elements, _tag(SSD_NS, "Component"), {
                "name": component.name, "type": FMU_MIME_TYPE, "source": f"resources/{component.name}.fmu"})
            connectors = ET.SubElement(element, _tag(SSD_NS, "Connectors"))
            for causality in ("input", "output"):
                for variable in instance.names_with_causality(causality):
                    connector = ET.SubElement(connectors, _tag(SSD_NS, "Connector"),
                                              {"name": variable, "kind": causality})
                    ET.SubElement(connector, _tag(SSC_NS, "Real"))
            if component.start_values:
                _write_parameter_binding(element, component, instance)
        connections_element = ET.SubElement(ssd_system, _tag(SSD_NS, "Connections"))
        for connection in connections:
            (start_element, start_connector), (end_element, end_connector) = (
                split_signal(connection.source), split_signal(connection.target))
            ET.SubElement(connections_element, _tag(SSD_NS, "Connection"), {
                "startElement": start_element, "startConnector": start_connector,
                "endElement": end_element, "endConnector": end_connector})
        annotations = ET.SubElement(ssd_system, _tag(SSD_NS, "Annotations"))
        _write_oms_master(annotations, scenario)
        _write_scenario_annotation(annotations, cosimulation.scenario, system)
        ET.SubElement(root, _tag(SSD_NS, "DefaultExperiment"),
                      {"startTime": repr(scenario.start_time), "stopTime": repr(scenario.stop_time)})
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(SSD_FILE, ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        for component in system.components:
            archive.write(component.path, f"resources/{component.name}.fmu")
    return path


def _write_parameter_binding(element: ET.Element, component: Component, instance) -> None:
    bindings = ET.SubElement(element, _tag(SSD_NS, "ParameterBindings"))
    values = ET.SubElement(ET.SubElement(bindings, _tag(SSD_NS, "ParameterBinding")), _tag(SSD_NS, "ParameterValues"))
    parameter_set = ET.SubElement(values, _tag(SSV_NS, "ParameterSet"), {"version": "1.0", "name": component.name})
    parameters = ET.SubElement(parameter_set, _tag(SSV_NS, "Parameters"))
    for variable_name, value in component.start_values.items():
        variable = instance.variable(variable_name)
        parameter = ET.SubElement(parameters, _tag(SSV_NS, "Parameter"), {"name": variable.name})
        if variable.type in REAL_TYPES:
            ET.SubElement(parameter, _tag(SSV_NS, "Real"), {"value": repr(float(value))})
        else:
            ET.SubElement(parameter, _tag(SSV_NS, "Integer"), {"value": str(int(value))})


def _write_oms_master(annotations: ET.Element, scenario: Scenario) -> None:
    """OMSimulator reads the master and its step from this vendor annotation ("oms-ma" is its
    fixed-step master for weakly coupled systems)."""
    annotation = ET.SubElement(annotations, _tag(SSC_NS, "Annotation"), {"type": "org.openmodelica"})
    information = ET.SubElement(ET.SubElement(annotation, _tag(OMS_NS, "Annotations")),
                                _tag(OMS_NS, "SimulationInformation"))
    ET.SubElement(information, _tag(OMS_NS, "FixedStepMaster"),
                  {"description": "oms-ma", "stepSize": repr(scenario.step_size)})


def _write_scenario_annotation(annotations: ET.Element, scenario: Scenario, system: SystemConfig) -> None:
    """The scenario beyond the time grid, in the suite's namespace (see the module docstring)."""
    annotation = ET.SubElement(annotations, _tag(SSC_NS, "Annotation"), {"type": DIPC_ANNOTATION})
    root = ET.SubElement(annotation, _tag(DIPC_NS, "Scenario"), {
        "order": scenario.order.value, "relativeTolerance": repr(scenario.relative_tolerance)})
    for component in system.components:
        if component.interface is not None:
            ET.SubElement(root, _tag(DIPC_NS, "Interface"), {"component": component.name,
                                                             "type": component.interface.value})
    for disturbance in scenario.disturbances:
        ET.SubElement(root, _tag(DIPC_NS, "Disturbance"), {
            "target": disturbance.target, "kind": disturbance.kind.value, "time": repr(disturbance.time),
            "magnitude": repr(disturbance.magnitude)})
    if scenario.noise is not None:
        noise = ET.SubElement(root, _tag(DIPC_NS, "Noise"), {"seed": str(scenario.noise.seed)})
        for signal, deviation in scenario.noise.standard_deviations.items():
            ET.SubElement(noise, _tag(DIPC_NS, "Signal"), {"name": signal, "standardDeviation": repr(deviation)})
    for saturation in scenario.saturations:
        ET.SubElement(root, _tag(DIPC_NS, "Saturation"), {
            "target": saturation.target, "lower": repr(saturation.lower), "upper": repr(saturation.upper)})
    for signal in scenario.delayed_inputs:
        ET.SubElement(root, _tag(DIPC_NS, "Delay"), {"target": signal})
    for signal in scenario.extra_outputs:
        ET.SubElement(root, _tag(DIPC_NS, "Record"), {"signal": signal})


def _read_scenario_annotation(root: ET.Element, where: str) -> tuple[dict, dict[str, str]]:
    """The Scenario fields and the component interfaces of the suite's annotation (empty when
    the file has none, as one written by another tool)."""
    scenario = root.find(f".//{_tag(DIPC_NS, 'Scenario')}")
    if scenario is None:
        return {}, {}
    try:
        noise = scenario.find(_tag(DIPC_NS, "Noise"))
        fields = {
            "order": CouplingOrder(scenario.get("order", CouplingOrder.GAUSS_SEIDEL.value)),
            "relative_tolerance": float(scenario.get("relativeTolerance", Scenario.relative_tolerance)),
            "disturbances": tuple(Disturbance(e.get("target"), float(e.get("time")), float(e.get("magnitude")),
                                              DisturbanceKind(e.get("kind")))
                                  for e in scenario.iter(_tag(DIPC_NS, "Disturbance"))),
            "noise": None if noise is None else SensorNoise(
                {e.get("name"): float(e.get("standardDeviation")) for e in noise.iter(_tag(DIPC_NS, "Signal"))},
                int(noise.get("seed"))),
            "saturations": tuple(Saturation(e.get("target"), float(e.get("lower")), float(e.get("upper")))
                                 for e in scenario.iter(_tag(DIPC_NS, "Saturation"))),
            "delayed_inputs": tuple(e.get("target") for e in scenario.iter(_tag(DIPC_NS, "Delay"))),
            "extra_outputs": tuple(e.get("signal") for e in scenario.iter(_tag(DIPC_NS, "Record"))),
        }
        interfaces = {e.get("component"): e.get("type") for e in scenario.iter(_tag(DIPC_NS, "Interface"))}
    except (TypeError, ValueError) as error:  # a missing attribute (None), a malformed number or name
        raise CosimConfigError(f"{where}: the {DIPC_ANNOTATION} annotation is malformed: {error}") from None
    return fields, interfaces


def read_ssp(path: Path | str, fmu_directory: Path | str) -> SspSystem:
    """Read the system of an ``.ssp`` package or a bare ``.ssd`` file.

    Parameters
    ----------
    path : Path
        ``.ssp`` (FMU sources inside the package) or ``.ssd`` (sources relative to its folder).
    fmu_directory : Path
        Where the FMUs of an ``.ssp`` are extracted to; they must stay there while simulated.

    Raises
    ------
    CosimConfigError
        For nested systems, components that are not FMUs, or connections to the system's own
        connectors.
    """
    path, fmu_directory = Path(path), Path(fmu_directory)
    if not path.is_file():
        raise FileNotFoundError(f"SSP file not found: {path}")
    if path.suffix == ".ssd":
        with tempfile.TemporaryDirectory(prefix="dipc-ssd-") as staging:
            package = Path(staging) / "system.ssp"
            with zipfile.ZipFile(package, "w") as archive:
                archive.write(path, SSD_FILE)
            description = read_ssd(str(package))
        source_root = path.parent
    else:
        description = read_ssd(str(path))
        source_root = fmu_directory
        fmu_directory.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(path) as archive:
            for member in archive.namelist():
                if member.endswith(".fmu"):
                    parts = PurePosixPath(member.replace("\\", "/")).parts
                    if member.startswith("/") or ".." in parts:
                        raise CosimConfigError(f"{path.name}: entry {member!r} would be written outside {fmu_directory}")
                    target = fmu_directory / member
                    target.parent.mkdir(parents=True, exist_ok=True)
                    with archive.open(member) as source, open(target, "wb") as destination:
                        shutil.copyfileobj(source, destination)
    system = description.system
    components = []
    for element in system.elements:
        if isinstance(element, System):
            raise CosimConfigError(f"{path.name}: nested system {element.name!r} is not supported")
        if element.type not in (None, FMU_MIME_TYPE) or not str(element.source).endswith(".fmu"):
            raise CosimConfigError(f"{path.name}: component {element.name!r} is not an FMU ({element.source})")
        start_values = {}
        for binding in element.parameterBindings:
            for parameter_set in binding.parameterValues:
                start_values.update({p.name: float(p.value) for p in parameter_set.parameters})
        components.append(Component(element.name, source_root / element.source, start_values=start_values))
    connections = []
    for connection in system.connections:
        if connection.startElement is None or connection.endElement is None:
            raise CosimConfigError(f"{path.name}: connections to the system's own connectors are not supported")
        connections.append(Connection(f"{connection.startElement}.{connection.startConnector}",
                                      f"{connection.endElement}.{connection.endConnector}"))
    if path.suffix == ".ssd":
        ssd_text = path.read_bytes()
    else:
        with zipfile.ZipFile(path) as archive:
            ssd_text = archive.read(SSD_FILE)
    root = ET.fromstring(ssd_text)
    start_time, stop_time, step_size = _read_time_grid(root)
    modifiers, interfaces = _read_scenario_annotation(root, path.name)
    components = [replace(c, interface=interfaces[c.name]) if c.name in interfaces else c for c in components]
    return SspSystem(SystemConfig(tuple(components), tuple(connections)), start_time, stop_time, step_size, modifiers)


def _read_time_grid(root: ET.Element) -> tuple[float | None, float | None, float | None]:
    """Default experiment and OMSimulator fixed step of an SSD (fmpy's reader keeps neither)."""
    experiment = root.find(_tag(SSD_NS, "DefaultExperiment"))
    start = stop = step = None
    if experiment is not None:
        start = float(experiment.get("startTime")) if experiment.get("startTime") else None
        stop = float(experiment.get("stopTime")) if experiment.get("stopTime") else None
    master = root.find(f".//{_tag(OMS_NS, 'FixedStepMaster')}")
    if master is not None and master.get("stepSize"):
        step = float(master.get("stepSize"))
    return start, stop, step
