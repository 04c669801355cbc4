"""The co-simulation checks of a scenario: closed_loop (final state at the set-point) and
step_size_study (co-simulation error against the communication step, both coupling orders).

Each co-simulation reuses this (worker) process's loaded FMU instances (:mod:`cosim.pool`).
"""
from __future__ import annotations

import time
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
from fmpy import read_model_description

from cosim.config import Component, Scenario as CosimScenario, SystemConfig
from cosim.controllers.native import plant_force_model, with_designed_gains
from cosim.errors import DivergenceError
from cosim.master import CoSimulation, Recording, TIME_COLUMN
from cosim.pool import InstancePool
from validation.conventions import STATE_NAMES
from validation.metrics import closed_loop_metrics, controller_force
from validation.records import CheckRecord, Verdict
from validation.campaign.definition import CampaignScenario, DEFAULT_SETTLING_TOLERANCE, signal_modifiers
from validation.campaign.outcome import ScenarioOutcome, _tagged


#: Reference step of the step-size study, as a fraction of its smallest step.
REFERENCE_STEP_FRACTION = 0.1


def _system(scenario: CampaignScenario, plant: Path, controller: Path | None) -> SystemConfig:
    """Controller first: under Gauss–Seidel it acts on the current measurement. A native
    controller (cosim.controllers.native) gets its gains designed for the scenario's plant."""
    plant_component = Component("plant", plant, start_values={**scenario.parameters, **scenario.initial_state,
                                                              **scenario.inputs})
    if controller is None:
        return SystemConfig((plant_component,))
    return with_designed_gains(SystemConfig((
        Component("controller", controller, start_values=scenario.controller_parameters), plant_component)))


def _cosim_scenario(scenario: CampaignScenario, plant: Path, step_size: float, order: str) -> CosimScenario:
    return CosimScenario(stop_time=scenario.stop_time, step_size=step_size, order=order,
                         extra_outputs=tuple(f"plant.{name}" for name in _real_outputs(str(plant))),
                         **signal_modifiers(scenario))


@lru_cache(maxsize=16)
def _real_outputs(plant: str) -> tuple[str, ...]:
    """The plant's real outputs, read once per worker (an FMU's path names one content: local
    campaigns do not rebuild FMUs while they run, Dask copies are named by their hash)."""
    return tuple(v.name for v in read_model_description(plant).modelVariables
                 if v.causality == "output" and v.type in ("Real", "Float64"))


#: The loaded FMU instances of this (worker) process, reset and reused from one co-simulation to
#: the next instead of being loaded and instantiated again; see cosim.pool.
_INSTANCE_POOL: InstancePool | None = None


def _instance_pool() -> InstancePool:
    global _INSTANCE_POOL
    if _INSTANCE_POOL is None:
        _INSTANCE_POOL = InstancePool()
    return _INSTANCE_POOL


def _cosimulate(outcome: ScenarioOutcome, system: SystemConfig, cosim_scenario: CosimScenario,
                inspect: Callable[[CoSimulation], None] | None = None) -> Recording:
    """Run one co-simulation and add its start-up and stepping seconds to the outcome;
    ``inspect`` sees the co-simulation after the run, before its FMUs are freed.

    The signals stay one numpy block (no pandas frame: building one and reading its columns
    cost a closed-loop scenario more than a millisecond, a tenth of its native stepping)."""
    times = [time.perf_counter()]
    with CoSimulation(system, cosim_scenario, _instance_pool()) as cosimulation:
        times.append(time.perf_counter())
        recording = cosimulation.run_recording()
        times.append(time.perf_counter())
        if inspect is not None:
            inspect(cosimulation)
        times.append(time.perf_counter())
    times.append(time.perf_counter())
    load, run, _, release = np.diff(times)
    phases = {"load": load, "initialise": run - cosimulation.loop_seconds,
              "stepping": cosimulation.loop_seconds, "release": release}
    for phase, seconds in phases.items():
        outcome.timings[phase] += float(seconds)
    outcome.timings["startup"] += float(load + phases["initialise"] + release)
    return recording


def _closed_loop(outcome: ScenarioOutcome, plant: Path, controller: Path | None) -> None:
    """Co-simulate plant and controller (or the plant alone); check the final state.

    With a controller that ``settles``, every plant state must end within the closed_loop
    tolerance (SI units) of the set-point: the cart at ``x_ref``, everything else 0. Otherwise
    the run only has to reach the stop time. Either way a run whose signals become NaN or
    infinite fails (the loop diverged: a result of the scenario, not an error of the suite).
    """
    scenario = outcome.scenario
    cosim_scenario = _cosim_scenario(scenario, plant, scenario.step_size, scenario.order)
    gains: dict[str, float] = {}
    tolerance = scenario.tolerances.get("closed_loop", DEFAULT_SETTLING_TOLERANCE)

    def record(element, expected, measured, verdict, message, rule=tolerance) -> CheckRecord:
        return CheckRecord(name="closed_loop", stage="cosim:closed_loop", element=element, expected=expected,
                           measured=measured, tolerance=rule, verdict=verdict, message=message,
                           scenario=scenario.label)

    try:
        recording = _cosimulate(outcome, _system(scenario, plant, controller), cosim_scenario,
                                lambda cosimulation: gains.update(_feedback_gain(cosimulation)))
    except DivergenceError as diverged:
        outcome.records += _tagged([record("finite", "finite signals", diverged.signals, Verdict.FAIL,
                                           str(diverged), None)], scenario)
        return
    outcome.frames["closed_loop"] = recording
    if gains:
        outcome.eigenvalues[scenario.label] = _eigenvalues(scenario, plant, gains)
    final_time = float(recording[TIME_COLUMN][-1])
    set_point = {name: 0.0 for name in STATE_NAMES} | {"x": scenario.controller_parameters.get("x_ref", 0.0)}
    outcome.metrics = closed_loop_metrics(recording[TIME_COLUMN],
                                          {name: recording[f"plant.{name}"] for name in STATE_NAMES
                                           if f"plant.{name}" in recording.columns},
                                          set_point, controller_force(recording, len(recording)), tolerance)
    if controller is None or not scenario.settles:
        outcome.records += _tagged([record(
            "stop_time", scenario.stop_time, final_time, Verdict.PASS,
            f"ran to {final_time:g} s with finite signals", None)], scenario)
        return
    records = []
    for name, target in set_point.items():
        value = float(recording[f"plant.{name}"][-1])
        settled = abs(value - target) <= tolerance
        records.append(record(name, target, value, Verdict.PASS if settled else Verdict.FAIL,
                              f"{name} at {scenario.stop_time:g} s is {value:.3g}, set-point {target:g} "
                              f"({'within' if settled else 'outside'} {tolerance:g})"))
    outcome.records += _tagged(records, scenario)


def _feedback_gain(cosimulation: CoSimulation) -> dict[str, float]:
    """The controller's state-feedback gain ``K_<state>`` (N per SI unit), when it has one."""
    controller = cosimulation.instances.get("controller")
    if controller is None:
        return {}
    names = [f"K_{state}" for state in STATE_NAMES]
    if not all(name in controller.variables for name in names):
        return {}  # not a state-feedback controller (open loop)
    values = controller.fmu.getReal([controller.variables[name].valueReference for name in names])
    return dict(zip(STATE_NAMES, map(float, values)))


def _eigenvalues(scenario: CampaignScenario, plant: Path, gains: dict[str, float]) -> dict:
    """Eigenvalues (1/s) of the plant's linearisation at the scenario's parameters, open loop
    and closed by ``F = -K s``, as [re, im] pairs for the report."""
    a_matrix, b_force = plant_force_model(plant, scenario.parameters)
    gain = np.array([[gains[name] for name in STATE_NAMES]])
    return {"open_loop": _pairs(np.linalg.eigvals(a_matrix)),
            "closed_loop": _pairs(np.linalg.eigvals(a_matrix - b_force @ gain))}


def _pairs(values: np.ndarray) -> list[list[float]]:
    """Complex values as sorted [re, im] pairs (the JSON form of results.json)."""
    return [[float(v.real), float(v.imag)] for v in sorted(values, key=lambda v: (v.real, v.imag))]


def _step_size_study(outcome: ScenarioOutcome, plant: Path, controller: Path) -> None:
    """Co-simulation error against communication step, both coupling orders.

    The reference is a Gauss–Seidel run at a tenth of the smallest step. The error of a run is
    the largest deviation of any plant state from the reference on the coarsest step's grid
    (SI units). The check: for each order the error at the smallest step is below the error at
    the largest (the coupling converges as the step shrinks).
    """
    scenario = outcome.scenario
    system = _system(scenario, plant, controller)
    steps = sorted(scenario.steps)
    states = [f"plant.{name}" for name in STATE_NAMES]
    reference = _cosimulate(outcome, system, _cosim_scenario(
        scenario, plant, steps[0] * REFERENCE_STEP_FRACTION, "gauss-seidel"))
    grid = np.arange(round(scenario.stop_time / steps[-1]) + 1) * steps[-1]

    def on_grid(recording: Recording) -> np.ndarray:
        return np.column_stack([np.interp(grid, recording[TIME_COLUMN], recording[s]) for s in states])

    expected = on_grid(reference)
    errors = {}
    for order in ("gauss-seidel", "jacobi"):
        errors[order] = [float(np.abs(on_grid(_cosimulate(outcome, system, _cosim_scenario(
            scenario, plant, step, order))) - expected).max()) for step in steps]
    outcome.step_size_study = {"steps": steps, "errors": errors}
    outcome.records += _tagged([CheckRecord(
        name="step_size_study", stage="cosim:step_size_study", element=order,
        expected=f"error at h = {steps[0]:g} s < error at h = {steps[-1]:g} s", measured=order_errors,
        tolerance=None, verdict=Verdict.PASS if order_errors[0] < order_errors[-1] else Verdict.FAIL,
        message=f"{order}: max state error {order_errors[-1]:.3g} at h = {steps[-1]:g} s, "
                f"{order_errors[0]:.3g} at h = {steps[0]:g} s", scenario=scenario.label)
        for order, order_errors in errors.items()], scenario)
