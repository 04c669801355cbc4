"""Native controller FMUs: the suite's state-feedback controllers as Modelica blocks.

``modelica/DIPC/Controllers`` holds the control law ``F = -K (s - s_ref)`` with the gains as
parameters; the suite's compiler (:mod:`fmu.build`) makes native FMUs of it, which the C
stepping loop (:mod:`cosim.native_loop`) runs without Python. The gains are designed here, in
Python, with the same designs (:func:`~cosim.controllers.controller_base.lqr_gain`,
:func:`~cosim.controllers.controller_base.pole_placement_gain`) and default tuning as the
Python controller FMUs, on the plant FMU's linearisation at each scenario's plant parameters,
and given to the FMU as start values. The Python controllers stay the Python path.
"""
from __future__ import annotations

import io
import os
from contextlib import redirect_stdout
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import FmuCallError
from .controller_base import STATE_NAMES, force_model, lqr_gain, pole_placement_gain
from .gantry import GANTRY_FORCE_WEIGHT, GANTRY_STATE_WEIGHTS
from .lqr import DEFAULT_FORCE_WEIGHT, DEFAULT_STATE_WEIGHTS
from .pole_placement import DEFAULT_POLES

MODELICA_FOLDER = Path(__file__).resolve().parents[2] / "modelica"
#: Where, under a build folder, the native controller FMUs go (``fmi2/`` and ``fmi3/`` below).
NATIVE_SUBFOLDER = Path("controllers") / "native"
GAIN_NAMES = tuple(f"K_{name}" for name in STATE_NAMES)


@dataclass(frozen=True)
class NativeDesign:
    """How one native controller's gains are designed.

    ``defaults`` are the design parameters (LQR weights ``q_<state>``, ``r_F``; or poles
    ``pole1`` ... ``pole6`` in 1/s) with the Python controller's defaults.
    """

    model_name: str  # Modelica name; the FMU is <last part>.fmu
    method: str  # "lqr" or "pole_placement"
    defaults: tuple[tuple[str, float], ...]

    @property
    def identifier(self) -> str:
        return self.model_name.rsplit(".", 1)[-1]


def _lqr_defaults(state_weights, force_weight) -> tuple[tuple[str, float], ...]:
    return (*((f"q_{name}", w) for name, w in zip(STATE_NAMES, state_weights)), ("r_F", force_weight))


NATIVE_CONTROLLERS = {design.identifier: design for design in (
    NativeDesign("DIPC.Controllers.LqrController", "lqr", _lqr_defaults(DEFAULT_STATE_WEIGHTS, DEFAULT_FORCE_WEIGHT)),
    NativeDesign("DIPC.Controllers.PolePlacementController", "pole_placement",
                 tuple((f"pole{i}", p) for i, p in enumerate(DEFAULT_POLES, start=1))),
    NativeDesign("DIPC.Controllers.GantryController", "lqr", _lqr_defaults(GANTRY_STATE_WEIGHTS, GANTRY_FORCE_WEIGHT)),
)}


def build_native_controllers(out_dir: Path | str, force: bool = False) -> list:
    """Compile every native controller into ``out_dir/controllers/native/fmi{2,3}/``.

    Returns :class:`fmu.build.BuiltFmu` records; a build is skipped while the Modelica source
    and the exporter are unchanged.
    """
    from fmu.build import build_package  # the compiler: only when building

    return build_package(MODELICA_FOLDER, Path(out_dir) / NATIVE_SUBFOLDER,
                         [design.model_name for design in NATIVE_CONTROLLERS.values()], force)


def native_design(fmu_path: Path | str) -> NativeDesign | None:
    """The design of a native controller FMU, found by its model name; None for another FMU."""
    model_name = _model_name(*_file_identity(fmu_path))
    return next((d for d in NATIVE_CONTROLLERS.values() if d.model_name == model_name), None)


def native_start_values(design: NativeDesign, plant_fmu: Path | str, plant_parameters: dict[str, float],
                        controller_parameters: dict[str, float]) -> dict[str, float]:
    """Start values for a native controller FMU: its gains ``K_<state>`` designed for the plant
    at ``plant_parameters`` (SI), then every controller parameter that is not a design
    parameter (``x_ref``, ...) passed through.

    ``controller_parameters`` may hold design parameters under the Python controllers' names
    (``q_theta1``, ``r_F``, ``pole3``, ...), which replace the defaults.
    """
    design_values = dict(design.defaults)
    passed_on = {}
    for name, value in controller_parameters.items():
        if name in design_values:
            design_values[name] = float(value)
        else:
            passed_on[name] = value
    gains = _designed_gains(design.method, tuple(design_values.items()), *_file_identity(plant_fmu),
                            _parameter_key(plant_parameters))
    return {**dict(zip(GAIN_NAMES, gains)), **passed_on}


def with_designed_gains(system, plant_name: str = "plant"):
    """``system`` (a :class:`cosim.config.SystemConfig`) with the gains of every native
    controller designed for the component ``plant_name``, at the plant parameters among its
    start values (the FMU's defaults for the rest). Gains given as ``K_<state>`` start values
    replace the designed ones (the others stay designed: a gain left 0 would topple the
    pendulum); a controller given all of them, and a system without that plant, are left as
    configured.

    Raises
    ------
    fmu.archive.FmuFileError
        The plant or a controller is no usable FMU.
    cosim.errors.FmuCallError
        The plant fails at these parameters (a model failure), with the FMU's own log lines.
    ValueError
        The design refuses its tuning (a negative weight, an unstable pole).
    """
    from dataclasses import replace

    plants = [c for c in system.components if c.name == plant_name]
    if not plants:
        return system
    plant = plants[0]
    parameters = _parameter_names(*_file_identity(plant.path))
    plant_parameters = {name: value for name, value in plant.start_values.items() if name in parameters}
    components = []
    for component in system.components:
        design = None if component is plant or set(GAIN_NAMES) <= set(component.start_values) else (
            native_design(component.path))
        if design is not None:
            component = replace(component, start_values=native_start_values(
                design, plant.path, plant_parameters, dict(component.start_values)))
        components.append(component)
    return replace(system, components=tuple(components))


def plant_force_model(plant_fmu: Path | str, parameters: dict[str, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and the force column ``b`` of the plant FMU's linearisation at the zero state and
    ``parameters`` (SI), in :data:`STATE_NAMES` order.

    Cached by file and parameters: a campaign linearises each plant once per parameter set, not
    once per scenario. The arrays are shared; do not modify them.
    """
    return _force_model(*_file_identity(plant_fmu), _parameter_key(parameters or {}))


def _file_identity(path: Path | str) -> tuple[str, int, int]:
    """Absolute path, modification time (ns) and size: a rebuilt FMU is read again."""
    absolute = os.path.abspath(path)
    status = os.stat(absolute)
    return absolute, status.st_mtime_ns, status.st_size


def _parameter_key(parameters: dict[str, float]) -> tuple:
    return tuple(sorted((name, float(value)) for name, value in parameters.items()))


@lru_cache(maxsize=64)
def _model_name(path: str, modified: int, size: int) -> str:
    from fmu.archive import check_fmu  # a file that is no usable FMU: FmuFileError, naming it

    return check_fmu(path).modelName


@lru_cache(maxsize=64)
def _parameter_names(path: str, modified: int, size: int) -> frozenset[str]:
    from fmu.archive import check_fmu  # a file that is no usable FMU: FmuFileError, naming it

    return frozenset(v.name for v in check_fmu(path).modelVariables if v.causality == "parameter")


@lru_cache(maxsize=256)
def _designed_gains(method: str, design_values: tuple, plant: str, modified: int, size: int,
                    plant_parameters: tuple) -> tuple[float, ...]:
    """``K`` in :data:`STATE_NAMES` order."""
    a, b = _force_model(plant, modified, size, plant_parameters)
    values = dict(design_values)
    if method == "lqr":
        gain = lqr_gain(a, b, [values[f"q_{name}"] for name in STATE_NAMES], values["r_F"])
    elif method == "pole_placement":
        gain = pole_placement_gain(a, b, [values[f"pole{i}"] for i in range(1, len(STATE_NAMES) + 1)])
    else:
        raise ValueError(f"unknown design method {method!r}; expected 'lqr' or 'pole_placement'")
    return tuple(float(k) for k in np.asarray(gain).reshape(len(STATE_NAMES)))


@lru_cache(maxsize=64)
def _force_model(plant: str, modified: int, size: int, parameters: tuple) -> tuple[np.ndarray, np.ndarray]:
    from fmpy.fmi1 import FMICallException

    from fmu.linearise import linearise  # the build stage: only needed when designing

    log = io.StringIO()
    try:
        with redirect_stdout(log):  # fmpy's default logger prints the FMU's messages: kept for the error
            linearisation = linearise(plant, dict(parameters) or None)
    except FMICallException as error:  # a model failure at these parameters (l2 = 0: a division by zero)
        raise FmuCallError(plant, error.function, error.status,
                           detail="the plant fails where it is linearised to design the controller's gain",
                           log_lines=log.getvalue().splitlines()) from None
    a, b = force_model(linearisation.A, linearisation.B, linearisation.state_names, linearisation.input_names)
    a.flags.writeable = b.flags.writeable = False  # shared by every caller of the cache
    return a, b
