"""Running a campaign: every scenario in worker processes, each result stored as it finishes.

Layout of a campaign's results directory::

    DIR/scenarios/<id>/records.json               written last, atomically: the scenario is done
    DIR/scenarios/<id>/trajectory__<label>.csv    truth checks: signals with their tubes
    DIR/scenarios/<id>/closed_loop.csv            co-simulated signals (or .parquet)
    DIR/campaign.log                              one line per finished scenario ("done <id> ...")
    DIR/results.json                              the aggregate read by ``dipc report``
    DIR/records.parquet                           its records, for a campaign of many (see aggregate)

A scenario whose ``records.json`` exists is not run again, so a campaign interrupted at any
point resumes where it stopped. Scenarios run in long-lived worker processes forked from a fork
server that imported this module once, so a worker starts at once, and the truth's compiled
model and the controller FMUs' embedded Python are loaded once per worker, not per scenario.
Each local worker stores its own scenarios (trajectories, then ``records.json``, then the log
line) and holds the next scenario while it runs one, so it never waits for the campaign process,
whose work per scenario is a few bytes through a pipe. A worker that dies (a segfault or
``abort()`` in an FMU) or runs past the time limit is killed and replaced; the scenario it was
running is stored as an ERROR record, the one it held runs on another worker, and the others go on.
With a Dask scheduler the FMUs are shipped to the workers as bytes and written into a
temporary folder of each worker, which also holds everything the scenario extracts; the
outcomes come back to the campaign process, which stores them.
"""
from __future__ import annotations

import json
import multiprocessing
import multiprocessing.forkserver
import os
import resource
import secrets
import shutil
import signal
import tempfile
import threading
import time
import traceback
from collections import Counter, deque
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import lru_cache
from datetime import datetime, timezone
from multiprocessing.connection import wait
from pathlib import Path
from typing import Callable, Iterable, Mapping

import numpy as np
import pandas as pd
from fmpy import read_model_description
from tqdm import tqdm

from cosim.config import Component, Scenario as CosimScenario, SystemConfig
from cosim.controllers.native import plant_force_model, with_designed_gains
from cosim.errors import DivergenceError
from cosim.master import TIME_COLUMN, CoSimulation, Recording, encode_result
from cosim.pool import InstancePool
from fmu.files import FILE_MODE, write_atomically
from fmu.processes import die_with_parent
from validation.campaign import (DEFAULT_SETTLING_TOLERANCE, STATE_NAMES, TRUTH_CHECKS, Campaign,
                                 CampaignScenario, signal_modifiers, truth_scenario)
from validation.metrics import closed_loop_metrics
from validation.provenance import provenance
from validation.record_table import RecordTableWriter
from validation.records import CheckRecord, Verdict, fmu_failures

SCENARIOS_FOLDER = "scenarios"
RECORDS_FILE = "records.json"
LOG_FILE = "campaign.log"
RESULTS_FILE = "results.json"
#: Written by a Dask campaign into its results directory: a worker that reads the campaign's
#: token there shares the directory and stores its scenarios itself.
RESULTS_TOKEN_FILE = ".dipc-results-token"
#: Where the records go when there are more than INLINE_RECORDS of them.
RECORDS_TABLE = "records.parquet"
INLINE_RECORDS = 20_000
#: Reference step of the step-size study, as a fraction of its smallest step.
REFERENCE_STEP_FRACTION = 0.1
#: Environment variables that set the thread count of the BLAS libraries numpy may load.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: Seconds a worker gets to exit after it was asked to.
WORKER_EXIT_GRACE = 5.0
#: Phases of a co-simulation timed per scenario (see ScenarioOutcome.timings).
COSIM_PHASES = ("load", "initialise", "stepping", "release")
#: Seconds the client waits for a restarted Dask worker (one that ran a hung scenario).
DASK_RESTART_TIMEOUT = 30.0
#: Seconds a Dask cluster may have no worker at all (nannies restarting crashed ones take a few)
#: before the campaign stops instead of waiting forever for scenarios nothing can run.
DASK_WORKERLESS_LIMIT = 120.0
#: Seconds between checks for finished scenarios, and for the cluster's workers while none finish.
DASK_POLL_INTERVAL = 0.05
DASK_WORKER_CHECK_INTERVAL = 1.0
#: Workers in a row that may die while starting before the campaign gives up.
MAX_FAILED_STARTS = 3
#: A worker's first message: it has imported everything and waits for scenarios.
READY = "ready"

#: Scenarios a local worker holds at once: the one it runs and the next, handed over ahead so
#: the worker never waits for the campaign process between two scenarios.
WORKER_QUEUE_DEPTH = 2

#: Told of each scenario as soon as its ``records.json`` is written (progress bar, log).
StoredCallback = Callable[["CampaignScenario", "Verdict"], None]


@dataclass
class ScenarioOutcome:
    """What running one scenario produced.

    Parameters
    ----------
    scenario : CampaignScenario
        The scenario.
    records : list of CheckRecord
        Every verdict; an ERROR record when the scenario failed, crashed or hung.
    frames : dict of str to pandas.DataFrame or cosim.master.Recording
        Name -> signals to store: ``"trajectory:<name>"`` (tube columns, for the report) and
        ``"closed_loop"``; emptied by :meth:`encode`.
    encoded : dict of str to (str, bytes)
        Name -> (file suffix, content) of the frames, filled by :meth:`encode`.
    eigenvalues : dict
        Label -> ``{"open_loop": [[re, im], ...], "closed_loop": [...]}`` (1/s).
    step_size_study : dict or None
        ``{"steps": [...], "errors": {order: [...]}}``.
    metrics : dict
        Closed-loop metrics of :func:`validation.metrics.closed_loop_metrics` (empty without
        a closed loop that ran to its end with finite signals).
    timings : dict
        Seconds: ``"total"`` and, summed over its co-simulations, ``"load"`` (extract the
        FMUs, load their libraries), ``"initialise"`` (instantiate, start values,
        initialisation), ``"stepping"`` (the stepping loops), ``"release"`` (free the instances,
        delete the extracted files) and ``"startup"`` (load + initialise + release: what
        reusing instances would save); ``"cpu"``: the worker's CPU time over the scenario (below
        ``"total"`` when it waited for a core); ``"started"`` (s since the epoch) and
        ``"worker_pid"``: when and in which worker process it ran; ``"store"``, once stored:
        encoding and writing its trajectories (after ``"total"``).
    """

    scenario: CampaignScenario
    records: list[CheckRecord]
    frames: dict[str, pd.DataFrame | Recording] = field(default_factory=dict)
    encoded: dict[str, tuple[str, bytes]] = field(default_factory=dict)
    eigenvalues: dict = field(default_factory=dict)
    step_size_study: dict | None = None
    metrics: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    #: Dask worker to restart: the scenario hung there and its thread cannot be stopped otherwise.
    restart_worker: str | None = None

    def encode(self, trajectory_format: str) -> "ScenarioOutcome":
        """Encode the frames into file contents, as :func:`store_outcome` does first (a Dask
        worker that cannot see the results directory encodes them itself, the costly part of
        storing, and the campaign process then only writes the bytes).

        Tubes are CSV, which the report reads; closed-loop runs take ``trajectory_format``.
        """
        for name, frame in self.frames.items():
            file_format = "csv" if name.startswith("trajectory:") else trajectory_format
            self.encoded[name] = (file_format, encode_result(frame, file_format))
        self.frames = {}
        return self

    @property
    def verdict(self) -> Verdict:
        """ERROR if an FMU check or the scenario itself errored, else FAIL if an FMU check failed,
        else PASS; findings about the hand derivation (``fmu_check=False``) do not count."""
        return scenario_verdict(self.records)


def scenario_verdict(records: list[CheckRecord]) -> Verdict:
    """The verdict of a scenario from its records (see :attr:`ScenarioOutcome.verdict`)."""
    failures = fmu_failures(records)
    if any(r.verdict is Verdict.ERROR for r in failures):
        return Verdict.ERROR
    return Verdict.FAIL if failures else Verdict.PASS


def error_outcome(scenario: CampaignScenario, message: str, element: str = "scenario") -> ScenarioOutcome:
    """An outcome holding one ERROR record: the scenario could not be evaluated."""
    return ScenarioOutcome(scenario, _tagged([CheckRecord(
        name="campaign", stage="campaign", element=element, expected=None, measured=None, tolerance=None,
        verdict=Verdict.ERROR, message=message, scenario=scenario.label)], scenario))


# -------------------------------------------------------------------------------------------
# executing one scenario (in a worker)


def execute_scenario(scenario: CampaignScenario, fmu_locations: Mapping[str, Path] | None = None) -> ScenarioOutcome:
    """Run every check of ``scenario``; an exception in one check family becomes its ERROR record.

    Parameters
    ----------
    scenario : CampaignScenario
        What to run.
    fmu_locations : mapping of str to Path, optional
        FMU content hash -> local file (a Dask worker's copy); by default the campaign's paths.
    """
    started, started_cpu = time.perf_counter(), time.process_time()
    started_at = time.time()  # s since the epoch: orders the scenarios of a worker
    locations = dict(fmu_locations or {})
    plant = locations.get(scenario.plant.sha256, scenario.plant.path) if scenario.plant else None
    controller = (locations.get(scenario.controller.sha256, scenario.controller.path)
                  if scenario.controller else None)
    outcome = ScenarioOutcome(scenario, [], timings=dict.fromkeys(COSIM_PHASES + ("startup",), 0.0))
    families: list[tuple[str, Callable[[], None]]] = []
    if "audit" in scenario.checks:
        families.append(("audit", lambda: _audit(outcome)))
    if any(c in TRUTH_CHECKS for c in scenario.checks):
        families.append(("truth", lambda: _truth_checks(outcome, plant)))
    if "closed_loop" in scenario.checks:
        families.append(("closed_loop", lambda: _closed_loop(outcome, plant, controller)))
    if "step_size_study" in scenario.checks:
        families.append(("step_size_study", lambda: _step_size_study(outcome, plant, controller)))
    for family, run in families:
        try:
            run()
        except Exception as error:  # one family's failure is a verdict; the other families still run
            outcome.records += error_outcome(scenario, f"{type(error).__name__}: {error}", family).records
    outcome.timings["total"] = time.perf_counter() - started
    outcome.timings["cpu"] = time.process_time() - started_cpu
    # The worker's peak resident memory so far (Linux reports kB): what a scenario needs at most.
    peak_rss_bytes = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    outcome.timings.update(started=started_at, worker_pid=os.getpid(), peak_rss_bytes=peak_rss_bytes)
    return outcome


def _tagged(records: Iterable[CheckRecord], scenario: CampaignScenario) -> list[CheckRecord]:
    """The records with their campaign scenario and plant FMU (the report groups by it); the
    FMU path names the campaign's file, not a Dask worker's copy of it."""
    tags = {"scenario_id": scenario.id, "campaign_scenario": scenario.label}
    if scenario.plant is not None:
        tags["fmu"] = str(scenario.plant.path)
    return [replace(r, extra={**r.extra, **tags}) for r in records]


# Each check family imports its modules on first use, so a worker pays only for what its
# scenarios run: the audit's and the truth's sympy and scipy take about a second of every
# worker's start, which a closed-loop campaign does not need.


def _audit(outcome: ScenarioOutcome) -> None:
    from validation.audit import audit_derivation

    derivation = outcome.scenario.derivation
    outcome.records += _tagged(audit_derivation(derivation.path if derivation else None), outcome.scenario)


def _truth_checks(outcome: ScenarioOutcome, plant: Path) -> None:
    """The FMU-against-truth checks of validation.fmu_checks on this scenario's plant."""
    from validation.fmu_checks import TRAJECTORY_SIGNALS, parameter_set_label, run_fmu_checks
    from validation.namemap import load_plant_name_map
    from validation.tubes import TubeTolerance

    scenario = outcome.scenario
    checked_scenario = truth_scenario(scenario)
    tolerances = None
    if "trajectory" in scenario.tolerances:
        relative = scenario.tolerances["trajectory"]
        tolerances = {name: TubeTolerance(rel=relative, abs_floor=relative) for name in TRAJECTORY_SIGNALS}
    name_map = load_plant_name_map(scenario.name_map) if scenario.name_map else None
    result = run_fmu_checks(plant, [checked_scenario], name_map, scenario.configuration, tolerances)
    own_parameter_set = parameter_set_label(checked_scenario.plant_parameters())
    linear_stages = {"fmu:linearisation", "fmu:eigenvalues", "fmu:controllability"}
    kept = []
    for record in result.records:
        check = record.stage.removeprefix("fmu:")
        if record.stage in linear_stages:
            # Each parameter set is checked in the scenarios that use it, not also the defaults.
            if record.scenario != own_parameter_set or check not in scenario.checks:
                continue
            record = replace(record, scenario=f"{scenario.label} {own_parameter_set}")
        elif check != "setup" and check not in scenario.checks:
            continue
        kept.append(record)
    if "trajectory" in scenario.checks:  # a tube belongs to the report only when its check was asked for
        for name in result.trajectories:
            outcome.frames[f"trajectory:{name}"] = result.tube_frame(name)
    outcome.records += _tagged(kept, scenario)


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
                                          set_point, _applied_force(recording), tolerance)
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


def _applied_force(recording: Recording) -> np.ndarray:
    """The force on the cart [N] as applied: the plant's input when it is recorded (modified by
    disturbances or saturation), else the controller's output wired to it, else zero."""
    for column in ("plant.F", "controller.F"):
        if column in recording.columns:
            return recording[column]
    return np.zeros(len(recording))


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


# -------------------------------------------------------------------------------------------
# storing (in the main process: the only writer of the results directory)


def scenario_folder(out_dir: Path, scenario: CampaignScenario) -> Path:
    """Where a scenario's files go."""
    return Path(out_dir) / SCENARIOS_FOLDER / scenario.id


def _file_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_=." else "_" for c in name)


def store_outcome(out_dir: Path, outcome: ScenarioOutcome, trajectory_format: str) -> Path:
    """Write a scenario's frames, then its ``records.json`` (the done marker); return the
    path of the latter. :func:`log_stored` adds its line to ``campaign.log`` after it.

    Workers store their own scenarios (a local worker always, a Dask worker when it sees the
    results directory), so neither the frames (megabytes for a 10 s run at 1 ms) nor the
    records pass to the campaign process; that process stores what a Dask worker sends back and
    the ERROR outcome of a worker that crashed or hung. Every file is written to a temporary
    name and renamed, so a kill at any point leaves either no ``records.json`` (the scenario
    reruns) or a complete one.
    """
    folder = scenario_folder(out_dir, outcome.scenario)
    folder.mkdir(parents=True, exist_ok=True)
    started, files = time.perf_counter(), {}
    for name, (file_format, content) in outcome.encode(trajectory_format).encoded.items():
        path = folder / f"{_file_name(name.replace(':', '__'))}.{file_format}"
        write_atomically(path, content)
        files[name] = path.relative_to(out_dir).as_posix()
    outcome.encoded = {}
    outcome.timings["store"] = time.perf_counter() - started
    records_path = folder / RECORDS_FILE
    _write_json(records_path, {
        "id": outcome.scenario.id, "label": outcome.scenario.label, "verdict": outcome.verdict.value,
        "definition": outcome.scenario.definition(),
        "records": [r.to_json() for r in outcome.records], "files": files,
        "eigenvalues": outcome.eigenvalues, "step_size_study": outcome.step_size_study,
        "metrics": outcome.metrics, "timings": outcome.timings, "finished": datetime.now(timezone.utc).isoformat(timespec="seconds")})
    return records_path


def log_stored(out_dir: Path, scenario: CampaignScenario, verdict: Verdict) -> None:
    """Append the line of a stored scenario to ``campaign.log``, by local processes only.

    One write to a file opened for appending: the kernel moves to the end and writes under the
    file's lock, so lines that local workers append at the same time never mix (a network file
    system gives no such promise, so the lines of Dask workers are written by the campaign
    process).
    """
    line = (f"{datetime.now(timezone.utc).isoformat(timespec='seconds')} done {scenario.id} "
            f"{verdict.value} {scenario.label}\n")
    log = os.open(Path(out_dir) / LOG_FILE, os.O_WRONLY | os.O_APPEND | os.O_CREAT, FILE_MODE)
    try:
        os.write(log, line.encode("utf-8"))
    finally:
        os.close(log)


def _write_json(path: Path, data: dict) -> None:
    # Compact: with an indent the json module encodes in Python, ten times slower than its C
    # encoder, which cost the campaign process 6 ms per scenario (a tenth of a core at 2 workers).
    write_atomically(path, json.dumps(data))


def load_stored(out_dir: Path, scenario: CampaignScenario) -> dict | None:
    """The stored ``records.json`` of a finished scenario, or None when it has not finished."""
    path = scenario_folder(out_dir, scenario) / RECORDS_FILE
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


# -------------------------------------------------------------------------------------------
# local worker processes


@dataclass(frozen=True)
class _Stored:
    """A worker's report: it has stored scenario ``scenario_id`` with ``verdict``, and written
    its log line when ``logged``."""

    scenario_id: str
    verdict: Verdict
    logged: bool = True


def _worker_main(connection, temporary_folder: str, trajectory_format: str, out_dir: str) -> None:
    """Worker loop: receive a scenario, run it, store it into ``out_dir`` and report it (a
    :class:`_Stored`), until told to stop (None).

    An outcome it cannot store (a full disk, say) is reported as an ERROR outcome instead, for
    the campaign process to store (or to stop on, when it cannot either). Everything the
    scenario extracts goes into the worker's own temporary folder.
    """
    tempfile.tempdir = temporary_folder
    # The parent handles Ctrl-C; a worker interrupted mid-scenario would only lose its result.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    try:
        connection.send(READY)  # imports done: the time limit of a first scenario excludes them
        while True:
            scenario = connection.recv()
            if scenario is None:
                return
            try:
                outcome = execute_scenario(scenario)
            except Exception as error:  # whatever escapes execute_scenario is still reported
                outcome = error_outcome(scenario, f"{type(error).__name__}: {error}\n{traceback.format_exc()}")
            try:
                store_outcome(Path(out_dir), outcome, trajectory_format)
                log_stored(Path(out_dir), scenario, outcome.verdict)
                report: _Stored | ScenarioOutcome = _Stored(scenario.id, outcome.verdict)
            except Exception as error:
                report = error_outcome(scenario, f"storing the scenario failed: {type(error).__name__}: {error}",
                                       "store")
            connection.send(report)
    except (EOFError, BrokenPipeError, ConnectionResetError):
        return  # the campaign process is gone (interrupted): nothing to report to


class _Worker:
    """One worker process, its pipe, its temporary folder and the scenarios it holds: the one it
    runs, then those handed over ahead of time (:data:`WORKER_QUEUE_DEPTH` in all).

    The worker runs them in order and reports each, so the first one not yet reported is the
    one it is running: a crash or a hang is that scenario's, and the others go back to the
    queue. A scenario's time limit starts when the worker starts it: when the worker is ready
    (has imported everything, so a slow start is not mistaken for a hang) or has reported the
    scenario before it.
    """

    def __init__(self, context, time_limit: float, trajectory_format: str, out_dir: Path):
        self.folder = tempfile.mkdtemp(prefix="dipc-campaign-worker-")
        self.connection, child_connection = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child_connection, self.folder, trajectory_format,
                                                                  str(out_dir)), daemon=True)
        self.process.start()
        child_connection.close()
        self.time_limit = time_limit
        self.ready = False
        self.held: deque[CampaignScenario] = deque()
        self.deadline = float("inf")

    def assign(self, scenario: CampaignScenario) -> bool:
        """Hand ``scenario`` over; False when the pipe is closed (the process died)."""
        try:
            self.connection.send(scenario)
        except OSError:
            return False
        self.held.append(scenario)
        if len(self.held) == 1:
            self._start_clock()
        return True

    def mark_ready(self) -> None:
        self.ready = True
        self._start_clock()

    def finished(self) -> CampaignScenario:
        """The running scenario, reported; the worker starts the next one it holds."""
        scenario = self.held.popleft()
        self._start_clock()
        return scenario

    def _start_clock(self) -> None:
        self.deadline = time.monotonic() + self.time_limit if self.ready and self.held else float("inf")

    def stop(self, kill: bool = False) -> None:
        """End the process (asking first unless ``kill``) and delete its folder."""
        if not kill and self.process.is_alive():
            try:
                self.connection.send(None)
            except OSError:
                pass
            self.process.join(WORKER_EXIT_GRACE)
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.connection.close()
        shutil.rmtree(self.folder, ignore_errors=True)


def _worker_context():
    """Workers forked from a fork server that has imported this module once: a worker (and the
    replacement of a crashed one) starts at once instead of importing numpy, pandas and fmpy
    again, and it inherits no threads, locks or FMU state of the campaign process."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([__name__])
    # One BLAS thread per worker: the workers are the parallelism, and OpenBLAS threads that
    # spin between a scenario's small matrix operations take the cores the other workers need
    # (measured: 14 % more CPU than wall time per scenario, for nothing). The fork server reads
    # the variables when it starts and imports numpy; the campaign process keeps its own.
    unset = [name for name in BLAS_THREAD_VARIABLES if name not in os.environ]
    os.environ.update(dict.fromkeys(unset, "1"))
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        for name in unset:
            del os.environ[name]
    return context


class WorkerStartError(RuntimeError):
    """Worker processes die before they are ready (a broken installation, not a scenario)."""


class ClusterLostError(RuntimeError):
    """The Dask cluster has had no worker for :data:`DASK_WORKERLESS_LIMIT` seconds; the
    scenarios it did not run are not stored, so running the campaign again resumes them."""


def _death_message(exit_code: int | None) -> str:
    if exit_code is not None and exit_code < 0:
        return f"the worker process died from signal {signal.Signals(-exit_code).name} (crash in an FMU?)"
    return f"the worker process exited with code {exit_code}"


def run_local(scenarios: list[CampaignScenario], workers: int, time_limit: float, trajectory_format: str,
              on_stored: StoredCallback, out_dir: Path) -> None:
    """Run ``scenarios`` on ``workers`` local processes, which store each into the results
    directory ``out_dir`` themselves; tell ``on_stored`` of each.

    A worker holds its next scenario while it runs one, so it never waits for this process.
    A crash or a hang stays tied to its scenario (see :class:`_Worker`): the worker is killed
    (at ``time_limit`` s for a hang) and replaced, the scenario it ran is stored as an ERROR
    record, and the one it held next runs on another worker.
    """
    context = _worker_context()
    pending = deque(scenarios)
    pool = [_Worker(context, time_limit, trajectory_format, out_dir) for _ in range(min(workers, len(scenarios)))]
    failed_starts = 0  # in a row

    def failed_start(worker: _Worker) -> None:
        nonlocal failed_starts
        failed_starts += 1
        if failed_starts >= MAX_FAILED_STARTS:
            raise WorkerStartError(f"{failed_starts} worker processes in a row died while starting "
                                   f"({_death_message(worker.process.exitcode)})")

    try:
        while pending or any(w.held for w in pool):
            for index, worker in enumerate(pool):
                while pending and len(worker.held) < WORKER_QUEUE_DEPTH and worker.assign(pending[0]):
                    pending.popleft()
                if pending and not worker.held:  # it died idle, its pipe closed: replace it
                    failed_start(worker)
                    worker.stop(kill=True)
                    pool[index] = _Worker(context, time_limit, trajectory_format, out_dir)
            busy = [w for w in pool if w.held]
            if not busy:
                continue
            timeout = max(0.0, min(w.deadline for w in busy) - time.monotonic())
            wait([w.connection for w in busy] + [w.process.sentinel for w in busy],
                 None if timeout == float("inf") else timeout)
            for index, worker in enumerate(pool):
                if not worker.held:
                    continue
                reports, failure = _collect(worker)
                for scenario, report in reports:
                    failed_starts = 0
                    _take_report(out_dir, scenario, report, trajectory_format, on_stored)
                if failure is None:
                    continue
                worker.stop(kill=True)
                pool[index] = _Worker(context, time_limit, trajectory_format, out_dir)
                if not worker.held:
                    continue  # it died after reporting everything it held
                if not worker.ready:
                    # It died before it could run anything: not the scenarios' fault, run them again.
                    pending.extendleft(reversed(worker.held))
                    failed_start(worker)
                    continue
                failed_starts = 0
                crashed = worker.held.popleft()
                pending.extendleft(reversed(worker.held))
                _take_report(out_dir, crashed, _crash_report(out_dir, crashed, *failure), trajectory_format,
                             on_stored)
    finally:
        for worker in pool:
            worker.stop(kill=bool(worker.held))


def _collect(worker: _Worker) -> tuple[list[tuple[CampaignScenario, "_Stored | ScenarioOutcome"]],
                                       tuple[str, str] | None]:
    """Every report the worker has sent, each with its scenario, and why the worker must be
    replaced (None: it goes on) as ``(element, message)`` of the ERROR record of the scenario it
    was running: it died, or that scenario ran past its time limit."""
    reports = []
    while worker.connection.poll():
        try:
            message = worker.connection.recv()
        except (EOFError, OSError):
            worker.process.join(WORKER_EXIT_GRACE)
            return reports, ("worker", _death_message(worker.process.exitcode))
        if message == READY:
            worker.mark_ready()
            continue
        scenario = worker.finished()
        if isinstance(message, _Stored) and message.scenario_id != scenario.id:
            raise RuntimeError(f"worker {worker.process.pid} reported scenario {message.scenario_id} while "
                               f"running {scenario.id}")
        reports.append((scenario, message))
    if not worker.process.is_alive():
        return reports, ("worker", _death_message(worker.process.exitcode))
    if worker.held and time.monotonic() > worker.deadline:
        return reports, ("time_limit", f"exceeded the time limit of {worker.time_limit:g} s; the worker was killed")
    return reports, None


def _crash_report(out_dir: Path, scenario: CampaignScenario, element: str, message: str) -> "_Stored | ScenarioOutcome":
    """What a worker that died or hung running ``scenario`` leaves: the scenario as it stored it,
    when it died after that but before reporting it, else an ERROR outcome to store."""
    stored = load_stored(out_dir, scenario)
    if stored is not None:
        return _Stored(scenario.id, Verdict(stored["verdict"]), logged=False)
    return error_outcome(scenario, message, element)


def _take_report(out_dir: Path, scenario: CampaignScenario, report: "_Stored | ScenarioOutcome",
                 trajectory_format: str, on_stored: StoredCallback) -> None:
    """Pass a stored scenario on to ``on_stored``, storing it first when it is an outcome and
    logging it when its worker did not."""
    if isinstance(report, ScenarioOutcome):
        store_outcome(out_dir, report, trajectory_format)
    if isinstance(report, ScenarioOutcome) or not report.logged:
        log_stored(out_dir, scenario, report.verdict)
    on_stored(scenario, report.verdict)


# -------------------------------------------------------------------------------------------
# Dask


#: Per Dask worker process: its temporary folder, where shipped FMUs are written once.
_DASK_WORKER_FOLDER: dict[str, str] = {}
_DASK_WORKER_LOCK = threading.Lock()


def _fmu_bytes(content: bytes) -> bytes:
    """The FMU file's content, as a Dask task result (see :func:`run_dask`)."""
    return content


def _dask_execute(scenario: CampaignScenario, fmu_bytes: dict[str, bytes], time_limit: float,
                  trajectory_format: str, out_dir: str, token: str) -> "ScenarioOutcome | _Stored":
    """Run ``scenario`` on a Dask worker from the FMUs' bytes; a hang returns an ERROR outcome.

    The FMUs are written into the worker's own temporary folder (inside its local directory),
    once per worker, and the scenario runs with that folder as the temporary directory, so
    nothing is extracted outside it. A worker that sees the campaign's results directory
    ``out_dir`` (its file :data:`RESULTS_TOKEN_FILE` holds ``token``: the same directory, not
    one of the same name on another machine) stores the scenario there itself and returns a
    :class:`_Stored`; any other returns the outcome, encoded, for the client to store. A
    scenario running past ``time_limit`` s is abandoned with
    :attr:`ScenarioOutcome.restart_worker` set (its thread never stores anything): the client
    then restarts the worker, which ends the stuck thread.
    """
    from distributed import get_worker  # distributed loads only for a cluster run

    worker = get_worker()
    with _DASK_WORKER_LOCK:  # a worker may run several scenarios at once, in threads
        if worker.address not in _DASK_WORKER_FOLDER:
            _DASK_WORKER_FOLDER[worker.address] = tempfile.mkdtemp(prefix="dipc-campaign-",
                                                                   dir=worker.local_directory)
            tempfile.tempdir = _DASK_WORKER_FOLDER[worker.address]
        folder = Path(_DASK_WORKER_FOLDER[worker.address])
        locations = {}
        for fmu in scenario.fmus:
            path = folder / fmu.sha256 / fmu.path.name
            if not path.is_file():
                path.parent.mkdir(parents=True, exist_ok=True)
                write_atomically(path, fmu_bytes[fmu.sha256])
            locations[fmu.sha256] = path
    result: list[ScenarioOutcome] = []
    thread = threading.Thread(target=lambda: result.append(execute_scenario(scenario, locations)), daemon=True)
    thread.start()
    thread.join(time_limit)
    if not result:
        outcome = error_outcome(scenario, f"exceeded the time limit of {time_limit:g} s; the worker is restarted",
                                "time_limit")
        outcome.restart_worker = worker.address
        return outcome
    if _sees_results_directory(out_dir, token):
        store_outcome(Path(out_dir), result[0], trajectory_format)
        return _Stored(scenario.id, result[0].verdict, logged=False)
    return result[0].encode(trajectory_format)


@lru_cache(maxsize=8)
def _sees_results_directory(out_dir: str, token: str) -> bool:
    """Whether this process sees the campaign's results directory (read once per campaign)."""
    try:
        return (Path(out_dir) / RESULTS_TOKEN_FILE).read_text(encoding="utf-8") == token
    except OSError:
        return False


@contextmanager
def _results_token(out_dir: Path):
    """A fresh token in the results directory while a Dask campaign runs (see :func:`_dask_execute`)."""
    path = write_atomically(Path(out_dir) / RESULTS_TOKEN_FILE, secrets.token_hex(16))
    try:
        yield path.read_text(encoding="utf-8")
    finally:
        path.unlink(missing_ok=True)


def run_dask(scenarios: list[CampaignScenario], address: str, time_limit: float, trajectory_format: str,
             on_stored: StoredCallback, out_dir: Path) -> None:
    """Run ``scenarios`` on the Dask cluster at ``address``, each stored into the results
    directory ``out_dir`` (by its worker when the worker sees that directory, else here when its
    outcome comes back), and tell ``on_stored`` of each.

    A scenario whose worker dies every time it is tried (Dask retries a task whose worker died,
    then gives up with ``KilledWorker``) is stored as an ERROR record. Configure the scheduler
    with ``distributed.scheduler.worker-saturation: 1.0``: a worker then holds only the tasks it
    runs, so a crashing FMU takes down no queued scenario with it (each death counts against
    every task on the worker, and an innocent one blamed four times is given up too).
    """
    from distributed import Client, as_completed  # distributed loads only for a cluster run

    with _results_token(out_dir) as token, Client(address) as client:
        fmus = {f.sha256: f for scenario in scenarios for f in scenario.fmus}
        # One task per FMU returning its bytes rather than scatter: the scheduler keeps a task's
        # input, so the bytes are recomputed when a worker holding them dies (a crashing FMU
        # kills workers), where scattered data would be lost with every task needing it.
        shipped = {sha: client.submit(_fmu_bytes, fmu.path.read_bytes(), key=f"dipc-fmu-{sha}", pure=False)
                   for sha, fmu in fmus.items()}
        futures = {client.submit(_dask_execute, scenario, {f.sha256: shipped[f.sha256] for f in scenario.fmus},
                                 time_limit, trajectory_format, str(Path(out_dir).resolve()), token,
                                 key=f"dipc-scenario-{scenario.id}", pure=False): scenario
                   for scenario in scenarios}
        # as_completed hands over each finished task once; waiting on the set of pending futures
        # costs the client a pass over all of them per finished task (seconds of CPU per thousand).
        completed, workerless_since, workers_checked = as_completed(futures), None, time.monotonic()
        while futures:
            done = completed.next_batch(block=False)
            if not done:
                time.sleep(DASK_POLL_INTERVAL)
            for future in done:
                # Dropped once collected: a future held keeps its result (megabytes of frames) in
                # its worker's memory until the campaign ends.
                scenario = futures.pop(future)
                try:
                    outcome = future.result()
                except Exception as error:  # KilledWorker after crashes, or a serialisation failure
                    outcome = _crash_report(out_dir, scenario, "worker",
                                            f"{type(error).__name__}: {error} (the worker died running it)")
                if isinstance(outcome, ScenarioOutcome) and outcome.restart_worker:
                    # A worker that does not come back in time is left to its nanny; the others go on.
                    client.restart_workers([outcome.restart_worker], timeout=DASK_RESTART_TIMEOUT,
                                           raise_for_error=False)
                _take_report(out_dir, scenario, outcome, trajectory_format, on_stored)
            if done:
                workerless_since = None
                continue
            if time.monotonic() - workers_checked < DASK_WORKER_CHECK_INTERVAL:
                continue
            workers_checked = time.monotonic()
            if client.scheduler_info()["workers"]:
                workerless_since = None
            elif workerless_since is None:
                workerless_since = time.monotonic()
            elif time.monotonic() - workerless_since > DASK_WORKERLESS_LIMIT:
                raise ClusterLostError(
                    f"the Dask cluster at {address} has had no worker for {DASK_WORKERLESS_LIMIT:g} s; "
                    f"{len(futures)} scenarios were not run (start workers and run the campaign again to resume them)")


# -------------------------------------------------------------------------------------------
# the campaign


@dataclass(frozen=True)
class CampaignRun:
    """What :func:`run_campaign` did.

    Attributes
    ----------
    results_path : Path
        ``DIR/results.json``.
    ran, resumed : int
        Scenarios run now, and scenarios found finished from an earlier run.
    verdicts : dict
        Verdict value -> number of scenarios.
    failed : bool
        True when an FMU check failed or a scenario errored (the exit status is 1).
    """

    results_path: Path
    ran: int
    resumed: int
    verdicts: dict
    failed: bool


def run_campaign(campaign: Campaign, out_dir: Path | str, workers: int | None = None, scheduler: str | None = None,
                 command: list[str] | None = None, progress: bool = True) -> CampaignRun:
    """Run every unfinished scenario of ``campaign`` and aggregate all into ``DIR/results.json``.

    Parameters
    ----------
    campaign : Campaign
        A loaded campaign.
    out_dir : path
        Results directory; finished scenarios found in it are not run again.
    workers : int, optional
        Local worker processes; default: the number of CPU cores.
    scheduler : str, optional
        Address of a Dask distributed scheduler; when given, scenarios run there.
    command : list of str, optional
        The command line, for the provenance.
    progress : bool
        Show a progress bar (tqdm, on stderr) with counts and ETA.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    to_run = [s for s in campaign.scenarios if load_stored(out_dir, s) is None]
    resumed = len(campaign.scenarios) - len(to_run)
    counts: Counter = Counter()
    bar = tqdm(total=len(campaign.scenarios), initial=resumed, unit="scenario", desc=campaign.name,
               disable=not progress, dynamic_ncols=True)

    def stored(scenario: CampaignScenario, verdict: Verdict) -> None:
        counts[verdict.value] += 1
        bar.set_postfix({kind.value: counts[kind.value] for kind in Verdict}, refresh=False)
        bar.update(1)

    try:
        if to_run and scheduler:
            run_dask(to_run, scheduler, campaign.time_limit, campaign.trajectory_format, stored, out_dir)
        elif to_run:
            run_local(to_run, workers or os.cpu_count() or 1, campaign.time_limit, campaign.trajectory_format,
                      stored, out_dir)
    finally:
        bar.close()
    results_path, verdicts = aggregate(campaign, out_dir, command or [])
    failed = any(verdict != Verdict.PASS.value for verdict in verdicts)
    return CampaignRun(results_path, len(to_run), resumed, dict(verdicts), failed)


def scenario_values(definition: dict) -> dict[str, float]:
    """The values a scenario sets, flat: plant parameters and inputs by name, initial states as
    ``theta1(0)``, controller parameters as ``controller.x_ref`` (SI units)."""
    return {**definition["parameters"], **{f"{k}(0)": v for k, v in definition["initial_state"].items()},
            **definition["inputs"], **{f"controller.{k}": v for k, v in definition["controller_parameters"].items()}}


def _scenario_row(scenario: CampaignScenario, stored: dict) -> dict:
    """One scenario of the results' ``scenarios`` table: what sweep plots and metric tables need."""
    return {"id": scenario.id, "group": scenario.group, "label": scenario.label, "verdict": stored["verdict"],
            "plant": scenario.plant.name if scenario.plant else None,
            "controller": scenario.controller.name if scenario.controller else None,
            "checks": list(scenario.checks), "values": scenario_values(scenario.definition()),
            "parameters": scenario.parameters, "metrics": stored.get("metrics") or {}}


def aggregate(campaign: Campaign, out_dir: Path, command: list[str]) -> tuple[Path, Counter]:
    """Write ``DIR/results.json`` (the layout of ``dipc validate``, read by ``dipc report``) from
    every stored scenario of ``campaign``; return its path and the number of scenarios per verdict.

    The scenarios are read one at a time and their records passed on as they are read: inline
    in ``results.json`` up to :data:`INLINE_RECORDS` records, beyond that streamed in batches
    into ``records.parquet`` (``results.json`` then names it as ``records_file``), so memory
    does not grow with the campaign. ``scenarios`` lists each scenario's group, values,
    verdict and closed-loop metrics; ``axes`` names the values that vary within each group.
    """
    inline: list[dict] = []
    table: RecordTableWriter | None = None
    verdicts: Counter = Counter()
    trajectories, closed_loop_runs, eigenvalues, studies, rows = {}, {}, {}, [], []
    group_values: dict[str, dict[str, set]] = {}
    for scenario in campaign.scenarios:
        stored = load_stored(out_dir, scenario)
        if stored is None:  # only when the run was interrupted before finishing
            continue
        verdicts[stored["verdict"]] += 1
        for name, relative in stored["files"].items():
            if name.startswith("trajectory:"):
                trajectories[name.removeprefix("trajectory:")] = relative
            elif name == "closed_loop":  # CSV or Parquet: the report reads both
                closed_loop_runs[scenario.label] = relative
        for record in stored["records"]:
            if record["stage"] == "fmu:trajectory" and record["scenario"] in trajectories:
                record["extra"] = {**record["extra"], "trajectory": record["scenario"]}
            if table is None and len(inline) >= INLINE_RECORDS:
                table = RecordTableWriter(out_dir / RECORDS_TABLE)
                for earlier in inline:
                    table.add(earlier)
                inline = []
            if table is None:
                inline.append(record)
            else:
                table.add(record)
        eigenvalues.update(stored.get("eigenvalues") or {})
        if stored.get("step_size_study"):
            studies.append(stored["step_size_study"])
        row = _scenario_row(scenario, stored)
        rows.append(row)
        seen = group_values.setdefault(scenario.group, {})
        for name, value in [*row["values"].items(), ("plant", row["plant"]), ("controller", row["controller"])]:
            seen.setdefault(name, set()).add(value)
    campaign_file = str(campaign.path)
    results = {
        "records": inline,
        "provenance": provenance([f.path for f in campaign.fmus().values()], command, campaign_file=campaign_file),
        "campaign_file": campaign_file,
        "campaign_name": campaign.name,
        "trajectories": trajectories,
        "scenarios": rows,
        "axes": {group: [name for name, values in seen.items() if len(values) > 1]
                 for group, seen in group_values.items()},
    }
    if table is not None:
        table.close()
        results["records_file"] = RECORDS_TABLE
    else:
        (out_dir / RECORDS_TABLE).unlink(missing_ok=True)  # from an earlier, larger run of this folder
    if closed_loop_runs:
        results["closed_loop_runs"] = closed_loop_runs
    if eigenvalues:
        results["eigenvalues"] = eigenvalues
    if studies:
        results["step_size_study"] = studies[0]  # the report shows one study: the campaign's first
    path = out_dir / RESULTS_FILE
    _write_json(path, results)
    return path, verdicts
