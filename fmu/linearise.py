"""Linearise any Model Exchange FMU about an operating point.

Exact from the FMU's directional derivatives when it provides them, or by central finite
differences of the state derivatives and outputs otherwise (or on request), so that FMUs from
other tools are treated the same way.
"""
from __future__ import annotations

import ctypes
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from .archive import OpenedFmu, open_fmu


@dataclass(frozen=True)
class Linearisation:
    """dx/dt = A dx + B du, dy = C dx + D du about an operating point.

    States are in the order of the FMU's ModelStructure derivatives; inputs and outputs in
    the order of their declaration.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: list[str]
    input_names: list[str]
    output_names: list[str]
    method: str  # "directional" or "finite-differences", the one used


LINEARISATION_METHODS = ("auto", "directional", "finite-differences")


class LinearisationError(ValueError):
    """The FMU cannot be linearised as asked (no Model Exchange, unknown variable)."""


def _provides_directional_derivatives(fmu_path: Path) -> bool:
    """FMI 3.0 ``providesDirectionalDerivatives`` of Model Exchange (fmpy does not read it)."""
    with zipfile.ZipFile(fmu_path) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    element = root.find("ModelExchange")
    return element is not None and element.get("providesDirectionalDerivatives") in ("true", "1")


def _structure(model_description):
    variables = model_description.modelVariables
    derivatives = [d.variable for d in model_description.derivatives]
    states = [d.derivative for d in derivatives]
    inputs = [v for v in variables if v.causality == "input"]
    outputs = [o.variable for o in model_description.outputs]
    return states, derivatives, inputs, outputs


def linearise(fmu_path: str | Path, parameters: dict[str, float] | None = None,
              state: dict[str, float] | None = None, inputs: dict[str, float] | None = None,
              method: str = "auto", relative_step: float = 1e-6) -> Linearisation:
    """Linearise ``fmu_path`` about ``state`` (start values elsewhere) and ``inputs``.

    Parameters
    ----------
    fmu_path : path
        FMI 2.0 or 3.0 FMU with Model Exchange.
    parameters, state, inputs : dict, optional
        Values by variable name, in the FMU's units (SI for the suite's FMUs).
    method : {"auto", "directional", "finite-differences"}
        "auto" uses directional derivatives when the FMU provides them.
    relative_step : float
        Finite-difference step relative to max(1, |value|); central differences make the
        truncation error O(step**2), 1e-6 balances it against round-off (~1e-10 relative).
    """
    fmu_path = Path(fmu_path)
    with tempfile.TemporaryDirectory(prefix="dipc-linearise-") as unzip_directory:
        # checked (zip, schema, binary) and extracted once, before anything is read from it
        return linearise_extracted(open_fmu(fmu_path, unzip_directory), parameters, state, inputs, method,
                                   relative_step)


def linearise_extracted(opened: OpenedFmu, parameters: dict[str, float] | None = None,
                        state: dict[str, float] | None = None, inputs: dict[str, float] | None = None,
                        method: str = "auto", relative_step: float = 1e-6) -> Linearisation:
    """:func:`linearise` on an FMU already checked and extracted (:func:`fmu.archive.open_fmu`),
    for callers that linearise one FMU several times."""
    if method not in LINEARISATION_METHODS:
        raise ValueError(f"linearisation method {method!r}: expected one of {', '.join(LINEARISATION_METHODS)}")
    fmu_path, description = opened.path, opened.model_description
    me = description.modelExchange
    if me is None:
        raise LinearisationError(f"{fmu_path}: no Model Exchange interface; linearisation needs one")
    fmi3 = description.fmiVersion.startswith("3")
    provides = _provides_directional_derivatives(fmu_path) if fmi3 else me.providesDirectionalDerivative
    if method == "auto":
        method = "directional" if provides else "finite-differences"
    if method == "directional" and not provides:
        raise LinearisationError(f"{fmu_path}: the FMU does not provide directional derivatives")
    states, derivatives, input_variables, outputs = _structure(description)
    by_name = {v.name: v for v in description.modelVariables}
    for name in [*(parameters or {}), *(state or {}), *(inputs or {})]:
        if name not in by_name:
            raise LinearisationError(f"{fmu_path}: no variable named {name!r}")

    start_values = {by_name[name].valueReference: value
                    for name, value in {**(parameters or {}), **(state or {}), **(inputs or {})}.items()}
    unknowns = [v.valueReference for v in derivatives + outputs]
    knowns = [v.valueReference for v in states + input_variables]
    fmu = _initialised_model(opened, me.modelIdentifier, start_values)
    try:
        if method == "directional":
            jacobian = np.column_stack([fmu.getDirectionalDerivative(unknowns, knowns, list(seed))
                                        for seed in np.eye(len(knowns))]) if knowns else np.zeros((len(unknowns), 0))
        else:
            fmu.enterContinuousTimeMode()
            jacobian = _finite_differences(fmu, unknowns, len(states),
                                           [v.valueReference for v in input_variables], relative_step)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    n = len(states)
    return Linearisation(
        A=jacobian[:n, :n], B=jacobian[:n, n:], C=jacobian[n:, :n], D=jacobian[n:, n:],
        state_names=[v.name for v in states], input_names=[v.name for v in input_variables],
        output_names=[v.name for v in outputs], method=method,
    )


def _real_accessors(fmu):
    """(set, get) of real values, as fmpy names them for the FMU's FMI version."""
    return (fmu.setFloat64, fmu.getFloat64) if isinstance(fmu, FMU3Model) else (fmu.setReal, fmu.getReal)


def _initialised_model(opened, model_identifier: str, start_values: dict[int, float]):
    """A Model Exchange instance of the extracted FMU, start values applied, out of initialisation."""
    model_class = FMU3Model if opened.fmi_major == 3 else FMU2Model
    fmu = model_class(guid=opened.model_description.guid, unzipDirectory=str(opened.unzip_directory),
                      modelIdentifier=model_identifier, instanceName="linearise")
    fmu.instantiate()
    try:
        if opened.fmi_major == 2:
            fmu.setupExperiment(startTime=0.0)
        if start_values:
            _real_accessors(fmu)[0](list(start_values), list(start_values.values()))
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    except BaseException:
        fmu.freeInstance()
        raise
    return fmu


def _finite_differences(fmu, unknowns, n_states, input_references, relative_step) -> np.ndarray:
    """Central differences in continuous-time mode: states through SetContinuousStates, inputs by reference."""
    set_real, get_real = _real_accessors(fmu)
    state_buffer = (ctypes.c_double * n_states)()
    fmu.getContinuousStates(state_buffer, n_states)
    x0 = np.array(state_buffer, dtype=float)
    u0 = np.array(get_real(input_references), dtype=float) if input_references else np.zeros(0)

    def unknowns_at(point):
        state_buffer[:] = point[:n_states]
        fmu.setContinuousStates(state_buffer, n_states)
        if input_references:
            set_real(input_references, list(point[n_states:]))
        return np.array(get_real(unknowns), dtype=float)

    nominal = np.concatenate([x0, u0])
    columns = []
    for j in range(len(nominal)):
        step = relative_step * max(1.0, abs(nominal[j]))
        offset = np.zeros_like(nominal)
        offset[j] = step
        columns.append((unknowns_at(nominal + offset) - unknowns_at(nominal - offset)) / (2 * step))
    unknowns_at(nominal)
    return np.column_stack(columns) if columns else np.zeros((len(unknowns), 0))
