"""Simulation scenarios for checking an FMU against the truth.

A :class:`Scenario` fixes everything one simulation needs: configuration, parameters, initial
state, inputs and time grid, in the suite's names and SI units. :func:`default_scenarios` is the
set ``dipc validate`` runs: small and large initial angles, unforced and forced (constant and
step inputs), default and other parameter values, for both configurations.

Stop times stay at 3 s or less: the upright double pendulum is chaotic, local integration errors
grow like ``exp(6.8 t)`` (its largest eigenvalue is 6.81 1/s), and beyond a few seconds two
correct integrations no longer agree closely enough to judge a model by.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Mapping, Union

import numpy as np

from validation.truth import CONFIGURATIONS, INPUT_NAMES, PARAMETER_NAMES, STATE_NAMES, ParameterError, PlantParameters

#: Parameters other than the defaults, chosen so that no two masses or lengths are equal and
#: g differs from the derivation's 9.8 m/s^2: a term with a swapped index or a hard-coded value
#: shows up here even where the unit defaults hide it.
OTHER_PARAMETERS = {"m1": 2.0, "m2": 0.5, "m3": 0.8, "l1": 0.7, "l2": 1.3, "g": 9.81}
SMALL_ANGLES = {"theta1": 0.1, "theta2": -0.05}
LARGE_ANGLES = {"x": 0.2, "theta1": 0.8, "theta2": -0.5, "v": 0.3, "omega1": 0.0, "omega2": 1.0}
CONSTANT_INPUTS = {"F": 1.5, "T1": -0.4, "T2": 0.25}
DEFAULT_STOP_TIME = 3.0  # [s]
DEFAULT_OUTPUT_INTERVAL = 0.01  # [s]


@dataclass(frozen=True)
class StepInput:
    """Inputs that jump from ``before`` to ``after`` at ``time``.

    Parameters
    ----------
    before, after : mapping of str to float
        ``F`` [N], ``T1``, ``T2`` [N m] before and from ``time`` on; missing inputs are 0.
    time : float
        Step time [s]; a multiple of the scenario's output interval, so that a co-simulation
        master changes the input exactly at a communication point.
    """

    before: Mapping[str, float]
    after: Mapping[str, float]
    time: float


InputSpec = Union[Mapping[str, float], StepInput]


def _vector(values: Mapping[str, float], names: tuple[str, ...]) -> np.ndarray:
    return np.array([float(values.get(name, 0.0)) for name in names])


@dataclass(frozen=True)
class Scenario:
    """One simulation: what to set, how long to run, where to sample.

    Parameters
    ----------
    name : str
        Unique within its configuration, e.g. ``"large_angles"``.
    configuration : str
        ``"inverted"`` or ``"gantry"``.
    parameters : mapping of str to float
        Parameter values that differ from the defaults (SI units: kg, m, m/s^2).
    initial_state : mapping of str to float
        Initial values of ``x, theta1, theta2, v, omega1, omega2`` [m, rad, m/s, rad/s]; missing
        ones are 0.
    inputs : mapping of str to float, or StepInput
        Constant ``F, T1, T2`` [N, N m] (missing ones 0), or a step.
    stop_time : float
        End of the simulation [s] (it starts at 0).
    output_interval : float
        Sample spacing of the compared signals [s].

    Raises
    ------
    ValueError
        Listing every unknown name, non-positive time and misplaced step time, or naming an
        out-of-range parameter.
    """

    name: str
    configuration: str
    parameters: Mapping[str, float] = field(default_factory=dict)
    initial_state: Mapping[str, float] = field(default_factory=dict)
    inputs: InputSpec = field(default_factory=dict)
    stop_time: float = DEFAULT_STOP_TIME
    output_interval: float = DEFAULT_OUTPUT_INTERVAL

    def __post_init__(self) -> None:
        problems = []
        if self.configuration not in CONFIGURATIONS:
            problems.append(f"configuration {self.configuration!r} is not one of {CONFIGURATIONS}")
        input_tables = [self.inputs.before, self.inputs.after] if isinstance(self.inputs, StepInput) else [self.inputs]
        for label, table, known in [("parameters", self.parameters, PARAMETER_NAMES),
                                    ("initial_state", self.initial_state, STATE_NAMES),
                                    *[("inputs", table, INPUT_NAMES) for table in input_tables]]:
            unknown = sorted(set(table) - set(known))
            if unknown:
                problems.append(f"{label} has unknown names {unknown} (known: {', '.join(known)})")
        if not (self.stop_time > 0 and self.output_interval > 0):
            problems.append(f"stop_time {self.stop_time} s and output_interval {self.output_interval} s must be > 0")
        elif not _is_multiple(self.stop_time, self.output_interval):
            problems.append(f"stop_time {self.stop_time} s is not a multiple of output_interval "
                            f"{self.output_interval} s")
        if isinstance(self.inputs, StepInput) and self.output_interval > 0 and not (
                0 < self.inputs.time < self.stop_time and _is_multiple(self.inputs.time, self.output_interval)):
            problems.append(f"step time {self.inputs.time} s must lie inside (0, {self.stop_time}) s on the "
                            f"output grid (interval {self.output_interval} s)")
        if not problems:
            try:
                self.plant_parameters()
            except ParameterError as error:
                problems.append(str(error))
        if problems:
            raise ValueError(f"scenario {self.name!r}: " + "; ".join(problems))

    def plant_parameters(self) -> PlantParameters:
        """The truth's parameters of this scenario."""
        return PlantParameters(**self.parameters, configuration=self.configuration)

    def initial_state_vector(self) -> np.ndarray:
        """Initial state in the order of :data:`~validation.truth.STATE_NAMES`, shape (6,)."""
        return _vector(self.initial_state, STATE_NAMES)

    def output_times(self) -> np.ndarray:
        """Sample times ``0, dt, ..., stop_time`` [s]."""
        return np.arange(round(self.stop_time / self.output_interval) + 1) * self.output_interval

    @property
    def input_switch_times(self) -> tuple[float, ...]:
        """Times [s] inside the run at which the inputs jump."""
        return (self.inputs.time,) if isinstance(self.inputs, StepInput) else ()

    def inputs_at(self, time: float) -> np.ndarray:
        """``(F [N], T1 [N m], T2 [N m])`` at ``time``; at a step the value after it."""
        if isinstance(self.inputs, StepInput):
            return _vector(self.inputs.after if time >= self.inputs.time else self.inputs.before, INPUT_NAMES)
        return _vector(self.inputs, INPUT_NAMES)

    def input_table(self) -> list[tuple[float, np.ndarray]]:
        """Input samples ``(time [s], (F, T1, T2))`` from 0 to ``stop_time``, piecewise constant.

        A switch appears as two rows at the same time, the values before and after it: the
        table format of fmpy and csv-based masters for a discontinuity.
        """
        if isinstance(self.inputs, StepInput):
            before, after = _vector(self.inputs.before, INPUT_NAMES), _vector(self.inputs.after, INPUT_NAMES)
            return [(0.0, before), (self.inputs.time, before), (self.inputs.time, after), (self.stop_time, after)]
        constant = _vector(self.inputs, INPUT_NAMES)
        return [(0.0, constant), (self.stop_time, constant)]

    @property
    def is_forced(self) -> bool:
        """True when any input is non-zero at any time."""
        return any(np.any(values != 0) for _, values in self.input_table())

    def mirrored(self) -> "Scenario":
        """The mirror image: negated initial state, same parameters, zero input.

        The plant is symmetric under ``(x, theta1, theta2) -> -(x, theta1, theta2)``, so an
        unforced motion from the negated state is the negated motion.
        """
        return replace(self, name=f"{self.name}_mirrored", inputs={},
                       initial_state={name: -value for name, value in self.initial_state.items()})


def _is_multiple(value: float, interval: float) -> bool:
    return math.isclose(value / interval, round(value / interval), abs_tol=1e-9)


def default_scenarios() -> tuple[Scenario, ...]:
    """The scenario set of ``dipc validate``: five per configuration, 3 s each.

    * ``small_angles``: theta1 = 0.1 rad, theta2 = -0.05 rad, unforced (near-linear at first).
    * ``large_angles``: every state non-zero, up to 0.8 rad and 1 rad/s, unforced.
    * ``forced_step``: small angles; constant torques T1 = -0.4 N m, T2 = 0.25 N m and a force step
      F: 0 -> 1.5 N at 1 s.
    * ``other_parameters``: large angles with :data:`OTHER_PARAMETERS`, unforced.
    * ``other_parameters_forced``: small angles with :data:`OTHER_PARAMETERS` and constant
      inputs :data:`CONSTANT_INPUTS`.
    """
    torques = {"T1": CONSTANT_INPUTS["T1"], "T2": CONSTANT_INPUTS["T2"]}
    return tuple(
        scenario
        for configuration in CONFIGURATIONS
        for scenario in (
            Scenario("small_angles", configuration, initial_state=SMALL_ANGLES),
            Scenario("large_angles", configuration, initial_state=LARGE_ANGLES),
            Scenario("forced_step", configuration, initial_state=SMALL_ANGLES,
                     inputs=StepInput(before=torques, after={**torques, "F": CONSTANT_INPUTS["F"]}, time=1.0)),
            Scenario("other_parameters", configuration, parameters=OTHER_PARAMETERS, initial_state=LARGE_ANGLES),
            Scenario("other_parameters_forced", configuration, parameters=OTHER_PARAMETERS,
                     initial_state=SMALL_ANGLES, inputs=CONSTANT_INPUTS),
        )
    )


def scenario_to_json(scenario: Scenario) -> dict:
    """The scenario as a JSON-serialisable dict (read back by :func:`scenario_from_json`).

    Inputs are ``{"constant": {...}}`` or ``{"step": {"before": {...}, "after": {...}, "time": t}}``.
    """
    if isinstance(scenario.inputs, StepInput):
        inputs = {"step": {"before": dict(scenario.inputs.before), "after": dict(scenario.inputs.after),
                           "time": scenario.inputs.time}}
    else:
        inputs = {"constant": dict(scenario.inputs)}
    return {"name": scenario.name, "configuration": scenario.configuration,
            "parameters": dict(scenario.parameters), "initial_state": dict(scenario.initial_state),
            "inputs": inputs, "stop_time": scenario.stop_time, "output_interval": scenario.output_interval}


def scenario_from_json(data: Mapping) -> Scenario:
    """The scenario written by :func:`scenario_to_json`.

    Raises
    ------
    KeyError, TypeError, ValueError
        If a field is missing, has the wrong type, or the scenario is invalid.
    """
    inputs_data = data["inputs"]
    if set(inputs_data) == {"step"}:
        step = inputs_data["step"]
        inputs: InputSpec = StepInput(before=dict(step["before"]), after=dict(step["after"]), time=float(step["time"]))
    elif set(inputs_data) == {"constant"}:
        inputs = dict(inputs_data["constant"])
    else:
        raise ValueError(f"inputs must hold exactly one of 'constant' or 'step', got {sorted(inputs_data)}")
    return Scenario(name=str(data["name"]), configuration=str(data["configuration"]),
                    parameters=dict(data["parameters"]), initial_state=dict(data["initial_state"]),
                    inputs=inputs, stop_time=float(data["stop_time"]), output_interval=float(data["output_interval"]))
