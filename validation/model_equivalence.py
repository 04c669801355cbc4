"""Model equivalence of any two models: FMUs of any FMI version and kind, or stored results.

No variable name is assumed. Each side is an FMU (:class:`FmuModel`), a reference result set
written by :func:`write_model_reference` (:class:`StoredModelResult`), or a reference result in
the layout of the MSL and MAP-LIB regression tests (:class:`MslResult`). The comparison
(:func:`compare_models`) has three parts:

1. **Interface** (:mod:`validation.interface`): variables on one side only; changed causality,
   variability, type, unit, min or max; changed start values of parameters and states.
2. **Behaviour**: both sides run the same scenarios; by default those derived from the first
   side's model description (:func:`derived_scenarios`). Every numeric output and continuous
   state of the first side is compared in a tube: the suite's (:mod:`validation.tubes`) when
   both sides sample the same grid, csv-compare's (:mod:`validation.csv_compare`) against an
   MSL-layout reference, whose times are its own.
3. **Linearisation invariants** (:mod:`validation.invariants`) at the start point and at the end
   of the default experiment, for models with continuous states and Model Exchange; from
   directional derivatives when the FMU provides them, else central differences.

What could not be compared is said in :attr:`ModelComparison.notes`, never skipped silently.

An FMU is simulated as Model Exchange (fmpy's CVode at relative tolerance
:data:`INTEGRATOR_TOLERANCE`) when it has that interface, else as Co-Simulation: the comparison
is of the models, not of the fixed-step solvers some FMUs embed (the Reference-FMUs'
Co-Simulation Dahlquist, forward Euler at the output interval, is 0.09 off its exact solution).
"""
from __future__ import annotations

import contextlib
import gzip
import io
import json
import math
import re
import tempfile
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from fmu.archive import open_fmu
from fmu.files import sha256_of, write_atomically
from fmu.linearise import linearise_extracted

from . import csv_compare
from .conventions import EQUIVALENCE_INVARIANT_RTOL, EQUIVALENCE_TUBE_ABS_FLOOR, EQUIVALENCE_TUBE_REL
from .interface import compare_interfaces, interface_from_json, interface_of, interface_to_json
from .invariants import Invariants, compare_invariants, invariants
from .provenance import tool_versions
from .records import CheckRecord, Verdict
from .tubes import TubeTolerance, compare_to_tube

MODEL_REFERENCE_FORMAT = "dipc-reference/2"
REFERENCE_FILE = "reference.json"
MSL_SIGNALS_FILE = "comparisonSignals.txt"
TRAJECTORY_STAGE = "equivalence:trajectory"
DEFAULT_TUBE = TubeTolerance(rel=EQUIVALENCE_TUBE_REL, abs_floor=EQUIVALENCE_TUBE_ABS_FLOOR)
#: ME integration tolerance: the integrator's error stays far below the tube (1e-4 of a range).
INTEGRATOR_TOLERANCE = 1e-10
#: Without a DefaultExperiment the scenarios run 1 s; a grid finer than MAX_SAMPLES intervals is
#: coarsened to DEFAULT_SAMPLES, so that a tiny stepSize does not make a run of millions of rows.
DEFAULT_STOP_TIME, DEFAULT_SAMPLES, MAX_SAMPLES = 1.0, 500, 20_000
#: A step or chirp moves a real input by this fraction of max(1, |start|): enough to move the
#: outputs far beyond a tube of 1e-4 of their range, little enough to stay near the start point.
INPUT_AMPLITUDE = 0.1
#: The chirp sweeps from 1 to CHIRP_CYCLES cycles per run (at least 50 samples per cycle at the
#: default 500 samples).
CHIRP_CYCLES = 10.0
#: Tunable parameters are perturbed by this fraction of |start| (absolute when the start is 0).
PARAMETER_PERTURBATION = 0.01
REAL_TYPES = ("Float64", "Float32")
NUMERIC_TYPES = (*REAL_TYPES, "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                 "Boolean", "Enumeration")


class ModelEquivalenceError(ValueError):
    """A side is unusable: a malformed reference result set, a signal it lacks, a bad scenario."""


@dataclass(frozen=True)
class InputSignal:
    """A real input set for a run: held at ``start_value`` (``"constant"``), a ``"step"`` by
    ``amplitude`` at ``time`` [s], or a ``"chirp"`` ``start_value + amplitude sin(phase)``
    sweeping from 1 to :data:`CHIRP_CYCLES` cycles over the run."""

    kind: str
    start_value: float
    amplitude: float
    time: float = 0.0

    def table(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows (time, value) for fmpy's input table; a step appears as two rows at its time."""
        if self.kind == "constant":
            return np.array([times[0], times[-1]]), np.full(2, self.start_value)
        if self.kind == "step":
            before, after = self.start_value, self.start_value + self.amplitude
            return (np.array([times[0], self.time, self.time, times[-1]]), np.array([before, before, after, after]))
        duration = times[-1] - times[0]
        elapsed = times - times[0]
        f0, f1 = 1.0 / duration, CHIRP_CYCLES / duration
        phase = 2 * np.pi * (f0 * elapsed + (f1 - f0) * elapsed ** 2 / (2 * duration))
        return times, self.start_value + self.amplitude * np.sin(phase)


@dataclass(frozen=True)
class ModelScenario:
    """One simulation of a model: its span, output grid, start values and moved inputs.

    ``start_values`` (parameters, initial states) and ``inputs`` are keyed by the FMU's names;
    inputs not listed are held at their start values.
    """

    name: str
    start_time: float
    stop_time: float
    output_interval: float
    start_values: Mapping[str, float] = field(default_factory=dict)
    inputs: Mapping[str, InputSignal] = field(default_factory=dict)

    def output_times(self) -> np.ndarray:
        """The grid ``start_time, start_time + interval, ..., stop_time`` [s]."""
        count = round((self.stop_time - self.start_time) / self.output_interval)
        return self.start_time + np.arange(count + 1) * self.output_interval

    @property
    def file_name(self) -> str:
        """The CSV file of its trajectories in a reference result set."""
        return re.sub(r"[^A-Za-z0-9_.+-]", "_", self.name) + ".csv"

    def to_json(self) -> dict:
        return {**asdict(self), "inputs": {name: asdict(signal) for name, signal in self.inputs.items()}}

    @classmethod
    def from_json(cls, data: Mapping) -> "ModelScenario":
        return cls(name=str(data["name"]), start_time=float(data["start_time"]), stop_time=float(data["stop_time"]),
                   output_interval=float(data["output_interval"]), start_values=dict(data["start_values"]),
                   inputs={name: InputSignal(**signal) for name, signal in data["inputs"].items()})


def default_experiment(model_description) -> ModelScenario:
    """The ``DefaultExperiment`` (or 0 to 1 s) on the grid of its ``stepSize`` (else 500 intervals)."""
    experiment = model_description.defaultExperiment
    start = float(experiment.startTime) if experiment is not None and experiment.startTime is not None else 0.0
    stop = float(experiment.stopTime) if experiment is not None and experiment.stopTime is not None \
        else start + DEFAULT_STOP_TIME
    step = float(experiment.stepSize) if experiment is not None and experiment.stepSize is not None else None
    if step is None or not 0 < step <= stop - start or (stop - start) / step > MAX_SAMPLES \
            or not math.isclose((stop - start) / step, round((stop - start) / step), abs_tol=1e-9):
        step = (stop - start) / DEFAULT_SAMPLES
    return ModelScenario("default_experiment", start, stop, step)


def _type(variable) -> str:
    return {"Real": "Float64", "Integer": "Int32"}.get(variable.type, variable.type)


def derived_scenarios(model_description) -> tuple[ModelScenario, ...]:
    """The scenarios of a model without any given: the default experiment with every input held
    at its start value; then a step and a chirp on each real continuous input in turn; then each
    real parameter (fixed or tunable) perturbed by +1 % and -1 % of its start (skipping a value
    outside its min/max), so that a changed default and a changed dependence both show."""
    base = default_experiment(model_description)
    times = base.output_times()
    step_time = float(times[len(times) // 2])
    scenarios = [base]
    for variable in model_description.modelVariables:
        if variable.causality == "input" and variable.variability == "continuous" and _type(variable) in REAL_TYPES:
            start = float(variable.start) if variable.start is not None else 0.0
            amplitude = INPUT_AMPLITUDE * max(1.0, abs(start))
            for kind in ("step", "chirp"):
                signal = InputSignal(kind, start, amplitude, step_time if kind == "step" else 0.0)
                scenarios.append(ModelScenario(f"{kind}_{variable.name}", base.start_time, base.stop_time,
                                               base.output_interval, inputs={variable.name: signal}))
    for variable in model_description.modelVariables:
        if variable.causality == "parameter" and variable.variability in ("fixed", "tunable") \
                and _type(variable) in REAL_TYPES and variable.start is not None:
            start = float(variable.start)
            delta = PARAMETER_PERTURBATION * abs(start) if start else PARAMETER_PERTURBATION
            for sign, label in ((1, "plus"), (-1, "minus")):
                value = start + sign * delta
                low = float(variable.min) if variable.min is not None else -math.inf
                high = float(variable.max) if variable.max is not None else math.inf
                if low <= value <= high:
                    scenarios.append(ModelScenario(f"{variable.name}_{label}_1pct", base.start_time, base.stop_time,
                                                   base.output_interval, start_values={variable.name: value}))
    return tuple(scenarios)


Signals = tuple[np.ndarray, dict[str, np.ndarray]]


class FmuModel:
    """An FMU as a side of a comparison, extracted once for all its runs (removed with the object)."""

    kind = "FMU"

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.label = str(path)
        self._folder = tempfile.TemporaryDirectory(prefix="dipc-equiv-")
        self.opened = open_fmu(self.path, self._folder.name)  # FmuFileError names the file and the problem
        self.description = self.opened.model_description
        self.interface = interface_of(self.description)
        self.fmi_type = "ModelExchange" if self.description.modelExchange is not None else "CoSimulation"
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.state_names = [name for name, variable in self.interface.items() if variable.is_state]
        self.signal_names = [name for name, variable in self.interface.items()
                             if (variable.causality == "output" and variable.type in NUMERIC_TYPES)
                             or variable.is_state]
        self.scenarios = None  # an FMU runs any scenario
        self.tube = None
        self._runs: dict[ModelScenario, Signals] = {}

    @property
    def identity(self) -> dict:
        return {"file": self.path.name, "sha256": sha256_of(self.path), "model_name": self.description.modelName,
                "fmi_version": self.description.fmiVersion}

    def signals(self, scenario: ModelScenario) -> Signals:
        """Times on the scenario's grid and every output and state of the FMU, by name.

        Raises
        ------
        ModelEquivalenceError
            If the FMU returns another grid. Errors of the FMU during the run propagate from fmpy.
        """
        key = json.dumps(scenario.to_json(), sort_keys=True)
        if key not in self._runs:
            self._runs[key] = self._simulate(scenario)
        return self._runs[key]

    def _simulate(self, scenario: ModelScenario) -> Signals:
        grid = scenario.output_times()
        inputs = {name: signal for name, signal in scenario.inputs.items() if name in self.variables}
        table = _input_table(scenario, inputs, grid) if inputs else None
        start_values = {name: value for name, value in scenario.start_values.items() if name in self.variables}
        with contextlib.redirect_stdout(io.StringIO()):  # fmpy prints a warning for each input held at its start
            result = simulate_fmu(str(self.opened.unzip_directory), validate=False, fmi_type=self.fmi_type,
                                  start_time=scenario.start_time, stop_time=scenario.stop_time,
                                  output_interval=scenario.output_interval,
                                  relative_tolerance=INTEGRATOR_TOLERANCE,
                                  start_values=start_values, input=table,
                                  output=self.signal_names, model_description=self.description)
        times = np.asarray(result["time"], dtype=float)
        # keep the grid's instants only, the last sample at each (the value after an event there)
        on_grid = np.isclose((times - scenario.start_time) / scenario.output_interval,
                             np.round((times - scenario.start_time) / scenario.output_interval), atol=1e-6)
        last = np.append(np.diff(times) > 0, True)
        result = result[on_grid & last]
        times = np.asarray(result["time"], dtype=float)
        # a model may end the run early (it calls terminate): the grid up to there
        if not 0 < len(times) <= len(grid) or np.abs(times - grid[:len(times)]).max() > 1e-9 * max(1.0, abs(grid[-1])):
            raise ModelEquivalenceError(f"{self.label}: scenario {scenario.name}: the FMU returned {len(times)} "
                                        f"samples off the {scenario.output_interval:g} s grid of {len(grid)}")
        return times, {name: np.asarray(result[name], dtype=float) for name in self.signal_names}

    def linearisations(self) -> tuple[dict[str, Invariants], list[str]]:
        """Invariants at the start point and at the end of the default experiment, and notes on
        what was skipped and why."""
        if not self.state_names:
            return {}, [f"{self.label}: no continuous states: linearisation invariants skipped"]
        if self.description.modelExchange is None:
            return {}, [f"{self.label}: no Model Exchange interface: linearisation invariants skipped"]
        notes = []
        if not any(v.causality == "input" for v in self.interface.values()):
            notes.append(f"{self.label}: no inputs: eigenvalues only (no Markov parameters or transfer functions)")
        _, end_signals = self.signals(default_experiment(self.description))
        end_state = {name: float(end_signals[name][-1]) for name in self.state_names}
        points = {"start": None, "end": end_state}
        return {point: invariants(linearise_extracted(self.opened, state=state)) for point, state in points.items()}, \
            notes


def _input_table(scenario: ModelScenario, inputs: Mapping[str, InputSignal], grid: np.ndarray) -> np.ndarray:
    """fmpy's input table of the moved inputs: one chirp, or constants and steps at one time."""
    tables = {name: signal.table(grid) for name, signal in inputs.items()}
    switching = {tuple(times) for (times, _), signal in zip(tables.values(), inputs.values())
                 if signal.kind != "constant"}
    if len(switching) > 1:
        raise ModelEquivalenceError(f"scenario {scenario.name}: moved inputs must share their switching times "
                                    "(one chirp, or steps at one time)")
    rows = np.array(switching.pop()) if switching else np.array([grid[0], grid[-1]])
    columns = [values if len(values) == len(rows) else np.full(len(rows), values[0]) for _, values in tables.values()]
    return np.array(list(zip(rows, *columns)), dtype=[("time", float), *((name, float) for name in tables)])


def _read_trajectory(path: Path) -> Signals:
    try:
        table = np.genfromtxt(path, delimiter=",", names=True, deletechars="", autostrip=True)
    except OSError:
        raise ModelEquivalenceError(f"{path}: trajectory missing") from None
    names = table.dtype.names
    return np.atleast_1d(table[names[0]]), {name: np.atleast_1d(table[name]) for name in names[1:]}


class StoredModelResult:
    """A reference result set written by :func:`write_model_reference`."""

    kind = "reference result set"

    def __init__(self, folder: Path, manifest: dict):
        self.label = str(folder)
        self.folder = folder
        try:
            self.interface = interface_from_json(manifest["interface"])
            self.scenarios = tuple(ModelScenario.from_json(s) for s in manifest["scenarios"])
            self.tube = TubeTolerance(**manifest["tube"])
            self._invariants = {point: Invariants.from_json(data) for point, data in manifest["invariants"].items()}
            self._notes = list(manifest["linearisation_notes"])
            self.identity = dict(manifest["fmu"])
        except (KeyError, TypeError, ValueError) as error:
            raise ModelEquivalenceError(f"{folder / REFERENCE_FILE}: malformed reference: {error!r}") from None

    def signals(self, scenario: ModelScenario) -> Signals:
        if scenario not in self.scenarios:
            raise ModelEquivalenceError(f"{self.label} holds no scenario {scenario.name!r}")
        return _read_trajectory(self.folder / "trajectories" / scenario.file_name)

    def linearisations(self) -> tuple[dict[str, Invariants], list[str]]:
        return self._invariants, self._notes


class MslResult:
    """A reference result in the MSL / MAP-LIB layout: ``<Name>.csv`` or ``<Name>.csv.gz`` (time
    first, one column per signal) and ``comparisonSignals.txt`` (``time``, then the signals to
    compare, one a line) in one folder; compared with csv-compare's tube."""

    kind = "MSL reference result"
    interface = None
    tube = None

    def __init__(self, folder: Path):
        self.label = str(folder)
        self.folder = folder
        wanted = [line.strip() for line in (folder / MSL_SIGNALS_FILE).read_text().splitlines() if line.strip()]
        self.signal_names = [name for name in wanted if name != "time"]
        candidates = sorted([*folder.glob("*.csv"), *folder.glob("*.csv.gz")])
        stem = folder.name.rsplit(".", 1)[-1]
        named = [path for path in candidates if path.name in (f"{stem}.csv", f"{stem}.csv.gz")]
        if len(named or candidates) != 1:
            raise ModelEquivalenceError(f"{folder}: expected one result file {stem}.csv[.gz] beside "
                                        f"{MSL_SIGNALS_FILE}, found {[p.name for p in candidates] or 'none'}")
        self.result_file = (named or candidates)[0]
        self.time, self.values = self._read()
        intervals = np.diff(self.time)
        positive = intervals[intervals > 0]
        interval = float(np.median(positive)) if positive.size else 1.0
        span = float(self.time[-1] - self.time[0])
        interval = span / max(1, min(MAX_SAMPLES, round(span / interval))) if span > 0 else 1.0
        self.scenarios = (ModelScenario("msl_reference", float(self.time[0]), float(self.time[-1]) if span > 0
                                        else float(self.time[0]) + 1.0, interval),)

    def _read(self) -> Signals:
        import pandas as pd

        opener = gzip.open if self.result_file.suffix == ".gz" else open
        with opener(self.result_file, "rt") as stream:
            frame = pd.read_csv(stream)
        frame.columns = [str(c).strip() for c in frame.columns]
        missing = [name for name in ["time", *self.signal_names] if name not in frame.columns]
        if missing:
            raise ModelEquivalenceError(f"{self.result_file}: {MSL_SIGNALS_FILE} names signals the result lacks: "
                                        f"{', '.join(missing)}")
        return frame["time"].to_numpy(float), {name: frame[name].to_numpy(float) for name in self.signal_names}

    def signals(self, scenario: ModelScenario) -> Signals:
        return self.time, self.values

    def linearisations(self) -> tuple[dict[str, Invariants], list[str]]:
        return {}, [f"{self.label}: a result without a model: linearisation invariants not compared"]


def is_msl_result(folder: Path) -> bool:
    """Whether ``folder`` holds a result in the MSL / MAP-LIB layout."""
    return (folder / MSL_SIGNALS_FILE).is_file() and not (folder / REFERENCE_FILE).is_file()


def load_model_side(path: str | Path):
    """An FMU file, a reference result set or an MSL-layout folder as one side of a comparison.

    Raises
    ------
    FileNotFoundError
        If nothing is at ``path``.
    ModelEquivalenceError
        If a folder is none of the two result layouts or is malformed.
    fmu.archive.FmuFileError
        If the FMU is unusable.
    """
    path = Path(path)
    if path.is_file():
        return FmuModel(path)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such FMU or reference result set")
    if is_msl_result(path):
        return MslResult(path)
    manifest_path = path / REFERENCE_FILE
    try:
        manifest = json.loads(manifest_path.read_text())
    except FileNotFoundError:
        raise ModelEquivalenceError(f"{path}: neither an FMU nor a reference result set (no {REFERENCE_FILE}, "
                                    f"no {MSL_SIGNALS_FILE})") from None
    except json.JSONDecodeError as error:
        raise ModelEquivalenceError(f"{manifest_path}: not valid JSON: {error}") from None
    if manifest.get("format") != MODEL_REFERENCE_FORMAT:
        raise ModelEquivalenceError(f"{manifest_path}: format {manifest.get('format')!r}; expected "
                                    f"{MODEL_REFERENCE_FORMAT!r}")
    return StoredModelResult(path, manifest)


@dataclass(frozen=True)
class FailingSignal:
    """A signal that leaves its tube, with what a plot of it needs."""

    scenario: str
    signal: str
    time: np.ndarray
    measured: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    reference_time: np.ndarray
    reference: np.ndarray


@dataclass(frozen=True)
class ModelComparison:
    """The records of a comparison, its notes (what was skipped and why) and its failing signals."""

    records: list[CheckRecord]
    notes: list[str]
    failing: list[FailingSignal]


def _csv_compare_record(result: csv_compare.SignalComparison, scenario: str) -> CheckRecord:
    verdict = Verdict.PASS if result.passed else (Verdict.ERROR if result.passed is None else Verdict.FAIL)
    return CheckRecord("trajectory", TRAJECTORY_STAGE, result.signal, "inside tube",
                       None if result.passed is None else result.max_violation,
                       {"rule": "csv-compare", "half_height": result.half_height, "half_width": result.half_width},
                       verdict, result.message, scenario,
                       extra={"first_violation_time": result.first_violation_time, "csv_compare": True})


def _behaviour(first, second, scenario: ModelScenario, signal_names: Sequence[str], tube: TubeTolerance,
               failing: list[FailingSignal]) -> list[CheckRecord]:
    """The trajectory records of one scenario (or the record of the side that cannot run it)."""
    try:
        times, expected = first.signals(scenario)
    except (FMICallException, RuntimeError, ModelEquivalenceError) as error:
        return [_run_failed(first, scenario, error, Verdict.ERROR, "the reference side cannot be compared")]
    try:
        measured_times, measured = second.signals(scenario)
    except (FMICallException, RuntimeError, ModelEquivalenceError) as error:
        return [_run_failed(second, scenario, error, Verdict.FAIL, f"{first.label} runs it")]
    records = []
    if isinstance(first, MslResult) or isinstance(second, MslResult):
        for result in csv_compare.compare(times, expected, measured_times, measured, signals=signal_names):
            records.append(_csv_compare_record(result, scenario.name))
            if result.passed is False:
                lower, upper = csv_compare.tube(times, expected[result.signal]).bounds(measured_times)
                failing.append(FailingSignal(scenario.name, result.signal, measured_times, measured[result.signal],
                                             lower, upper, times, expected[result.signal]))
        return records
    if measured_times.shape != times.shape or np.abs(measured_times - times).max() > 1e-9:
        return [CheckRecord("trajectory", TRAJECTORY_STAGE, "time", len(times), len(measured_times), 1e-9,
                            Verdict.ERROR, "the two sides sample the scenario on different time grids", scenario.name)]
    for signal in signal_names:
        comparison = compare_to_tube(signal, times, expected[signal], measured.get(signal), tube,
                                     name="trajectory", stage=TRAJECTORY_STAGE, scenario=scenario.name)
        records.append(comparison.record)
        if comparison.record.verdict is Verdict.FAIL and comparison.measured is not None:
            failing.append(FailingSignal(scenario.name, signal, times, comparison.measured, comparison.tube.lower,
                                         comparison.tube.upper, times, expected[signal]))
    return records


def _run_failed(side, scenario: ModelScenario, error: Exception, verdict: Verdict, consequence: str) -> CheckRecord:
    return CheckRecord("trajectory", TRAJECTORY_STAGE, "run", "completes", "failed", "-", verdict,
                       f"{side.label} failed to run scenario {scenario.name!r} ({error}); {consequence}",
                       scenario.name)


def _compared_signals(first) -> list[str]:
    """The first side's outputs and states (for a stored result: its columns)."""
    if isinstance(first, FmuModel):
        return first.signal_names
    if isinstance(first, MslResult):
        return first.signal_names
    return sorted(set(_read_trajectory(first.folder / "trajectories" / first.scenarios[0].file_name)[1]))


def compare_models(first, second, scenarios: Sequence[ModelScenario] | None = None,
                   tube: TubeTolerance | None = None,
                   invariant_rtol: float = EQUIVALENCE_INVARIANT_RTOL) -> ModelComparison:
    """Compare ``second`` against ``first`` (the reference side): interface, behaviour on
    ``scenarios`` (default: those a stored side fixes, else :func:`derived_scenarios` of the
    first model), linearisation invariants at the start point and the end of the default
    experiment. ``tube`` defaults to the stored side's, else :data:`DEFAULT_TUBE`."""
    records, notes, failing = [], [], []
    if first.interface is not None and second.interface is not None:
        records += compare_interfaces(first.interface, second.interface)
    else:
        without = first if first.interface is None else second
        notes.append(f"{without.label}: a result without a model description: interface not compared")
    if scenarios is None:
        stored = first.scenarios or second.scenarios
        described = next((side.description for side in (first, second) if isinstance(side, FmuModel)), None)
        scenarios = stored or derived_scenarios(described)
    tube = tube or first.tube or second.tube or DEFAULT_TUBE
    signal_names = _compared_signals(first)
    for scenario in scenarios:
        records += _behaviour(first, second, scenario, signal_names, tube, failing)
    first_invariants, first_notes = first.linearisations()
    second_invariants, second_notes = second.linearisations()
    notes += dict.fromkeys(first_notes + second_notes)  # each once, in order
    for point in ("start", "end"):
        if point in first_invariants and point in second_invariants:
            records += compare_invariants(first_invariants[point], second_invariants[point], invariant_rtol,
                                          scenario=point)
    return ModelComparison(records, notes, failing)


def write_model_reference(fmu_path: str | Path, out_dir: str | Path,
                          scenarios: Sequence[ModelScenario] | None = None,
                          tube: TubeTolerance = DEFAULT_TUBE) -> Path:
    """Write the reference result set of any FMU to ``out_dir``; return the manifest's path.

    Its scenarios default to :func:`derived_scenarios`; the set holds each scenario's outputs
    and states as CSV, the interface, the tube and the linearisation invariants.
    """
    model = FmuModel(fmu_path)
    out_dir = Path(out_dir)
    scenarios = tuple(scenarios or derived_scenarios(model.description))
    (out_dir / "trajectories").mkdir(parents=True, exist_ok=True)
    for scenario in scenarios:
        times, signals = model.signals(scenario)
        header = ",".join(["time", *signals])
        table = np.column_stack([times, *signals.values()])
        lines = [header] + [",".join(f"{v:.17g}" for v in row) for row in table]
        write_atomically(out_dir / "trajectories" / scenario.file_name, "\n".join(lines) + "\n")
    lin, notes = model.linearisations()
    manifest = {
        "format": MODEL_REFERENCE_FORMAT,
        "fmu": model.identity,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "tool_versions": tool_versions(),
        "tube": asdict(tube),
        "interface": interface_to_json(model.interface),
        "scenarios": [s.to_json() for s in scenarios],
        "invariants": {point: values.to_json() for point, values in lin.items()},
        "linearisation_notes": notes,
    }
    manifest_path = out_dir / REFERENCE_FILE
    write_atomically(manifest_path, json.dumps(manifest, indent=1) + "\n")
    return manifest_path

