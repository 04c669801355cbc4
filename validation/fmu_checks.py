"""Check a plant FMU against the first-principles truth (:mod:`validation.truth`).

Any FMI 2.0 or 3.0 FMU of the cart double pendulum can be checked: the suite's own, or one from
another tool whose variable names a :class:`~validation.namemap.NameMap` translates. Every check
returns :class:`~validation.records.CheckRecord` objects (``fmu_check=True``):

``fmu:trajectory``
    Per scenario and signal (states, mass positions, energies): the FMU's signal inside the
    tolerance tube (:mod:`validation.tubes`) around the truth's. The FMU runs as Co-Simulation
    when it has that interface, else as Model Exchange through fmpy's CVode, both at relative
    tolerance :data:`INTEGRATOR_TOLERANCE`.
``fmu:energy``
    Per unforced scenario: the total energy, evaluated with the truth's formula on the FMU's
    states, departs from its initial value by at most :data:`ENERGY_TOLERANCE` times the run's
    energy scale (max |kinetic| + max |potential|).
``fmu:symmetry``
    Per unforced scenario: from the mirrored initial state the FMU gives the mirrored motion
    (odd signals negated, heights and energies unchanged) within :data:`MIRROR_TOLERANCE`.
``fmu:linearisation``
    Per parameter set: every entry ``A[i][j]``, ``B[i][j]`` of the FMU's linearisation about the
    zero state (from directional derivatives when the FMU provides them, else central
    differences) against the truth's, within :data:`LINEARISATION_TOLERANCE` of ``max |A|``
    (``max |B|``).
``fmu:eigenvalues``
    Eigenvalues of the FMU's ``A`` against the truth's.
``fmu:controllability``
    Rank of ``[b, Ab, ..., A^5 b]`` with ``b`` the force column of ``B``: 6 in both
    configurations.
``fmu:setup``
    The FMU cannot be read, its configuration not determined, or a scenario not run.

Records of the trajectory, energy and symmetry checks name the scenario; those of the
linearisation checks name the parameter set. Every record's ``extra["fmu"]`` is the FMU's path.

For the parameters the hand derivation prints eigenvalues for (4 decimals), the FMU's
eigenvalues are also compared with the printed ones. Those records are findings about the
derivation (``fmu_check=False``, stage: the document's line, e.g. ``line 210``): a
wrongly printed value is reported and never fails the FMU, whose verdict rests on the truth alone.
"""
from __future__ import annotations

import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np
import pandas as pd
from fmpy import simulate_fmu
from scipy.optimize import linear_sum_assignment

from cosim.name_map import NameMap
from fmu.archive import OpenedFmu, open_fmu
from fmu.linearise import linearise_extracted
from validation import audit, truth
from validation.namemap import ENERGY_NAMES, VARIABLE_UNITS
from validation.records import CheckRecord, Verdict
from validation.scenarios import Scenario, default_scenarios
from validation.tubes import TubeComparison, TubeTolerance, compare_to_tube

INTEGRATOR_TOLERANCE = 1e-10
CO_SIMULATION, MODEL_EXCHANGE = "CoSimulation", "ModelExchange"
#: Default trajectory tubes per interface. Largest observed deviations of the suite's FMUs over
#: the default scenarios (3 s; the worst is the forced upright run with other parameters, where
#: the instability amplifies local errors most) are 1.7e-8 of a signal's range with
#: Co-Simulation (embedded DOPRI5) and 2.2e-6 of it with Model Exchange (fmpy's CVode controls
#: its local error more loosely); the tubes leave a margin of about 50. A wrong term moves a
#: signal by percent of its range.
TRAJECTORY_TOLERANCE = {
    CO_SIMULATION: TubeTolerance(rel=1e-6, abs_floor=1e-6),
    MODEL_EXCHANGE: TubeTolerance(rel=1e-4, abs_floor=1e-4),
}
#: Largest drift of the total energy over a scenario, relative to the energy scale
#: ``max |KE| + max |PE|``. Observed at most 1.0e-10 (Co-Simulation) and 1.2e-8 (Model
#: Exchange): margins 100 and 80.
ENERGY_TOLERANCE = {CO_SIMULATION: 1e-8, MODEL_EXCHANGE: 1e-6}
#: Mirror symmetry: the model is odd in (x, theta1, theta2) exactly (sin is odd, cos even in
#: floating point too), so an integrator taking the same steps reproduces it to round-off;
#: 1e-8 of max(1, max |signal|) allows adaptive step-size control to differ by round-off.
MIRROR_TOLERANCE = TubeTolerance(rel=0.0, abs_floor=1e-8)
#: Linearisation entries, relative to max |A| (max |B|): exact Jacobians agree to round-off,
#: central differences (step 1e-6) to about 1e-10.
LINEARISATION_TOLERANCE = 1e-8
#: Eigenvalues, relative to the largest |eigenvalue| of the truth's A: an entry error of 1e-8
#: moves the simple eigenvalues by about that much; the double zero eigenvalue stays exactly 0
#: because nothing depends on x or v.
EIGENVALUE_TOLERANCE = 1e-6
FULL_RANK = 6
#: Signals compared along trajectories: states, mass positions, energies.
TRAJECTORY_SIGNALS = (*truth.STATE_NAMES, *truth.POSITION_NAMES, *ENERGY_NAMES)
#: Signals that change sign under the mirror (x, theta1, theta2) -> -(x, theta1, theta2); the
#: other trajectory signals (heights, energies) are even.
ODD_SIGNALS = frozenset((*truth.STATE_NAMES, "xm1", "xm2", "xm3"))
#: Derivative of each state, for naming the entries of A and B in messages.
STATE_DERIVATIVES = ("dx/dt", "dtheta1/dt", "dtheta2/dt", "dv/dt", "domega1/dt", "domega2/dt")


class FmuSetupError(Exception):
    """The FMU cannot be read, lacks a variable a check needs, or cannot be linearised; the
    message says which."""


@dataclass(frozen=True)
class FmuCheckResult:
    """Everything :func:`run_fmu_checks` found about one FMU.

    Attributes
    ----------
    fmu_path : Path
        The FMU checked.
    configuration : str or None
        ``"inverted"`` or ``"gantry"``; None when it could not be determined.
    interface : str or None
        ``"CoSimulation"`` or ``"ModelExchange"``: the interface simulated.
    records : list of CheckRecord
        All verdicts.
    trajectories : dict
        ``{scenario name: {signal: TubeComparison}}`` of the trajectory check, for plotting.
    """

    fmu_path: Path
    configuration: str | None
    interface: str | None
    records: list[CheckRecord]
    trajectories: dict[str, dict[str, TubeComparison]]

    def tube_frame(self, scenario: str) -> pd.DataFrame:
        """One scenario's signals with their tubes: ``time``, then per signal ``<sig>``,
        ``<sig>__reference``, ``__lower``, ``__upper``; a missing signal's own column is NaN."""
        comparisons = self.trajectories[scenario]
        time = next(iter(comparisons.values())).tube.time
        columns = {"time": time}
        for signal, comparison in comparisons.items():
            tube = comparison.tube
            columns[signal] = comparison.measured if comparison.measured is not None else np.full(time.shape, np.nan)
            columns.update({f"{signal}__reference": tube.reference, f"{signal}__lower": tube.lower,
                            f"{signal}__upper": tube.upper})
        return pd.DataFrame(columns)


def check_fmu(fmu_path: str | Path, scenarios: Sequence[Scenario] | None = None, name_map: NameMap | None = None,
              configuration: str | None = None,
              tolerances: Mapping[str, TubeTolerance] | None = None) -> list[CheckRecord]:
    """Run every FMU check on ``fmu_path``; see :func:`run_fmu_checks`.

    Returns
    -------
    list of CheckRecord
        One record per checked element (see the module docstring).
    """
    return run_fmu_checks(fmu_path, scenarios, name_map, configuration, tolerances).records


def run_fmu_checks(fmu_path: str | Path, scenarios: Sequence[Scenario] | None = None,
                   name_map: NameMap | None = None, configuration: str | None = None,
                   tolerances: Mapping[str, TubeTolerance] | None = None,
                   derivation: Path | None = None) -> FmuCheckResult:
    """Check one FMU against the truth and keep the tubes for plotting.

    Parameters
    ----------
    fmu_path : path
        FMI 2.0 or 3.0 FMU with Co-Simulation and/or Model Exchange.
    scenarios : sequence of Scenario, optional
        Scenarios to simulate; those of the FMU's configuration are run. Default:
        :func:`~validation.scenarios.default_scenarios`.
    name_map : NameMap, optional
        Suite name -> FMU name; by default the FMU uses the suite's names.
    configuration : {"inverted", "gantry"}, optional
        The FMU's configuration. Default: from the model name (containing "inverted" or
        "gantry"), else from the linearisation (gantry eigenvalues are imaginary).
    tolerances : mapping of str to TubeTolerance, optional
        Trajectory tube per signal, replacing :data:`TRAJECTORY_TOLERANCE` for that signal.
    derivation : Path, optional
        The hand derivation whose printed eigenvalues the FMU's are compared with (findings
        about it); default: the suite's.

    Returns
    -------
    FmuCheckResult
    """
    fmu_path = Path(fmu_path)
    try:
        with _opened(fmu_path, name_map, tolerances, derivation) as checker:
            result = checker.run(list(default_scenarios() if scenarios is None else scenarios), configuration)
    except FmuSetupError as error:  # a missing or broken file is a verdict, not a crash
        result = FmuCheckResult(fmu_path, configuration, None, [_setup_record("fmu", str(error))], {})
    tagged = [replace(record, extra={**record.extra, "fmu": str(fmu_path)}) for record in result.records]
    return replace(result, records=tagged)


def detect_configuration(fmu_path: str | Path, name_map: NameMap | None = None) -> str:
    """The FMU's configuration: from its model name, else from its linearisation.

    Parameters
    ----------
    fmu_path : path
        FMI 2.0 or 3.0 FMU.
    name_map : NameMap, optional
        Suite name -> FMU name.

    Returns
    -------
    str
        ``"inverted"`` when the model name contains "inverted" (and not "gantry"), ``"gantry"``
        in the opposite case; otherwise ``"inverted"`` when ``A`` has an eigenvalue with positive
        real part (the upright equilibrium is unstable), else ``"gantry"`` (imaginary pairs).

    Raises
    ------
    FmuSetupError
        If the FMU cannot be read, or the name is silent and it cannot be linearised.
    """
    with _opened(Path(fmu_path), name_map) as checker:
        return checker.detect_configuration()


def simulate_scenario(fmu_path: str | Path, scenario: Scenario,
                      name_map: NameMap | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Simulate one scenario on the FMU as the trajectory check does.

    Co-Simulation when the FMU has it, else Model Exchange (CVode), at relative tolerance
    :data:`INTEGRATOR_TOLERANCE`; all parameters and the whole initial state are set.

    Parameters
    ----------
    fmu_path : path
        FMI 2.0 or 3.0 FMU.
    scenario : Scenario
        What to simulate (its configuration is not checked against the FMU's).
    name_map : NameMap, optional
        Suite name -> FMU name.

    Returns
    -------
    times : numpy.ndarray, shape (n,)
        The scenario's output grid [s].
    signals : dict of str to numpy.ndarray
        The :data:`TRAJECTORY_SIGNALS` the FMU has, by suite name, in SI units.

    Raises
    ------
    FmuSetupError
        If the FMU cannot be read, lacks a state, parameter or a forced input, or returns
        another time grid. Errors of the FMU during the run propagate from fmpy.
    """
    with _opened(Path(fmu_path), name_map) as checker:
        return checker.simulate(scenario)


@contextmanager
def _opened(fmu_path: Path, name_map: NameMap | None, tolerances: Mapping[str, TubeTolerance] | None = None,
            derivation: Path | None = None) -> Iterator["_FmuChecker"]:
    """A checker on the FMU, extracted once for all its simulations and removed afterwards.

    The FMU is checked before anything is extracted (fmu.archive: zip, entries inside the
    folder, schema, FMI version, a binary for this platform)."""
    unzip_dir = tempfile.mkdtemp(prefix="dipc-check-")
    try:
        try:
            opened = open_fmu(fmu_path, unzip_dir)
        except (OSError, ValueError) as error:  # FmuFileError names the file and the problem
            raise FmuSetupError(f"cannot read {fmu_path}: {error}") from None
        yield _FmuChecker(opened, name_map or NameMap(), dict(tolerances or {}), derivation)
    finally:
        shutil.rmtree(unzip_dir, ignore_errors=True)


def _setup_record(element: str, message: str, scenario: str = "") -> CheckRecord:
    return CheckRecord(name="setup", stage="fmu:setup", element=element, expected=None, measured=None,
                       tolerance=None, verdict=Verdict.ERROR, message=message, scenario=scenario)


def parameter_set_label(parameters: truth.PlantParameters) -> str:
    """Short name of a parameter set for records: ``"default_parameters"`` or the values."""
    if parameters == truth.PlantParameters(configuration=parameters.configuration):
        return "default_parameters"
    return "parameters(" + ", ".join(f"{name}={value:g}" for name, value in
                                     zip(truth.PARAMETER_NAMES, parameters.values())) + ")"


def reference_signals(scenario: Scenario, times: np.ndarray) -> dict[str, np.ndarray]:
    """The truth's trajectory signals of ``scenario`` at ``times`` [s].

    The integration restarts at each input switch, so the integrator never steps across a
    discontinuity; the input holds its value after the switch from the switch on, as a
    co-simulation master applies it at that communication point.

    Returns
    -------
    dict of str to numpy.ndarray
        Every name of :data:`TRAJECTORY_SIGNALS`, shape ``times.shape``.
    """
    p = scenario.plant_parameters()
    states = np.empty((len(times), 6))
    state = scenario.initial_state_vector()
    boundaries = [times[0], *[t for t in scenario.input_switch_times if times[0] < t < times[-1]], times[-1]]
    for start, end in zip(boundaries[:-1], boundaries[1:]):
        inside = (times >= start) & (times <= end)
        segment_times = np.unique(np.concatenate([[start], times[inside], [end]]))
        segment = truth.simulate(p, state, segment_times, inputs=scenario.inputs_at(start))
        states[inside] = segment[np.isin(segment_times, times[inside])]
        state = segment[-1]
    kinetic, potential, total = truth.energies(states, p)
    return {**dict(zip(truth.STATE_NAMES, states.T)), **truth.mass_positions(states, p),
            "kineticEnergy": kinetic, "potentialEnergy": potential, "totalEnergy": total}


class _FmuChecker:
    """The checks of one FMU, sharing its description, name map and extracted files (every
    simulation and linearisation runs from the one extraction)."""

    def __init__(self, opened: OpenedFmu, name_map: NameMap, tolerances: dict[str, TubeTolerance],
                 derivation: Path | None = None):
        self.opened = opened
        self.derivation = derivation
        self.fmu_path = opened.path
        self.description = description = opened.model_description
        self.unzip_dir = str(opened.unzip_directory)
        self.name_map = name_map
        self.tolerances = tolerances
        self.variables = {v.name: v for v in description.modelVariables}
        self.interface = CO_SIMULATION if description.coSimulation is not None else MODEL_EXCHANGE

    def run(self, scenarios: list[Scenario], configuration: str | None) -> FmuCheckResult:
        try:
            configuration = configuration or self.detect_configuration()
        except FmuSetupError as error:
            return FmuCheckResult(self.fmu_path, None, self.interface,
                                  [_setup_record("configuration", str(error))], {})
        records: list[CheckRecord] = []
        trajectories: dict[str, dict[str, TubeComparison]] = {}
        applicable = [s for s in scenarios if s.configuration == configuration]
        if not applicable:
            records.append(_setup_record("scenarios", f"no scenario for the {configuration} configuration"))
        for scenario in applicable:
            scenario_records, comparisons = self._scenario_checks(scenario)
            records += scenario_records
            if comparisons:
                trajectories[scenario.name] = comparisons
        parameter_sets = dict.fromkeys([truth.PlantParameters(configuration=configuration),
                                        *(s.plant_parameters() for s in applicable)])
        for parameters in parameter_sets:
            records += self._linear_checks(parameters)
        return FmuCheckResult(self.fmu_path, configuration, self.interface, records, trajectories)

    def _present(self, suite_name: str) -> bool:
        return self.name_map.fmu_name(suite_name) in self.variables

    def _require(self, suite_names: Sequence[str], purpose: str) -> None:
        missing = [f"{n} (as {self.name_map.fmu_name(n)!r})" if self.name_map.fmu_name(n) != n else n
                   for n in suite_names if not self._present(n)]
        if missing:
            raise FmuSetupError(f"{purpose} needs variables the FMU lacks: {', '.join(missing)}")

    def detect_configuration(self) -> str:
        model_name = self.description.modelName.lower()
        named = [c for c in truth.CONFIGURATIONS if c in model_name]
        if len(named) == 1:
            return named[0]
        a_matrix = self._linearisation(None)[0]
        # Upright: a real eigenvalue pair +-6.8 1/s; hanging: purely imaginary (oscillation).
        return "inverted" if truth.has_unstable_mode(a_matrix) else "gantry"

    # -- simulation ----------------------------------------------------------------------------

    def simulate(self, scenario: Scenario) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Run ``scenario``: sample times [s] and the trajectory signals the FMU has (suite names)."""
        self._require([*truth.STATE_NAMES, *truth.PARAMETER_NAMES], f"scenario {scenario.name}")
        p = scenario.plant_parameters()
        start_values = {**self.name_map.fmu_start_values(), **{
            self.name_map.fmu_name(name): value for name, value in
            [*zip(truth.PARAMETER_NAMES, p.values()), *zip(truth.STATE_NAMES, scenario.initial_state_vector())]}}
        table = scenario.input_table()
        self._require([name for k, name in enumerate(truth.INPUT_NAMES) if any(row[k] != 0 for _, row in table)],
                      f"scenario {scenario.name}")
        # an input the FMU lacks is allowed while the scenario keeps it at zero
        used_inputs = [k for k, name in enumerate(truth.INPUT_NAMES) if self._present(name)]
        signal = np.array([(t, *row[used_inputs]) for t, row in table],
                          dtype=[("time", float), *((self.name_map.fmu_name(truth.INPUT_NAMES[k]), float)
                                                    for k in used_inputs)])
        outputs = [name for name in TRAJECTORY_SIGNALS if self._present(name)]
        result = simulate_fmu(self.unzip_dir, fmi_type=self.interface, stop_time=scenario.stop_time,
                              output_interval=scenario.output_interval, relative_tolerance=INTEGRATOR_TOLERANCE,
                              start_values=start_values, input=signal if used_inputs else None,
                              output=[self.name_map.fmu_name(n) for n in outputs])
        # At an input switch Model Exchange records the instant twice (before and after the
        # event); the compared signals are continuous there, so the later sample is kept.
        last_at_instant = np.append(np.diff(result["time"]) > 0, True)
        result = result[last_at_instant]
        times = np.asarray(result["time"], dtype=float)
        expected_times = scenario.output_times()
        if times.shape != expected_times.shape or np.abs(times - expected_times).max() > 1e-9:
            raise FmuSetupError(f"scenario {scenario.name}: the FMU returned {len(times)} samples, not the "
                              f"{len(expected_times)} of the {scenario.output_interval} s grid")
        return times, {name: np.asarray(result[self.name_map.fmu_name(name)], dtype=float) for name in outputs}

    def _scenario_checks(self, scenario: Scenario) -> tuple[list[CheckRecord], dict[str, TubeComparison]]:
        try:
            times, simulated = self.simulate(scenario)
        except Exception as error:  # an FMU that cannot run the scenario fails it, others still run
            return [_setup_record("simulation", f"cannot simulate: {error}", scenario.name)], {}
        reference = reference_signals(scenario, times)
        default = TRAJECTORY_TOLERANCE[self.interface]
        comparisons = {
            name: compare_to_tube(name, times, reference[name], simulated.get(name),
                                  self.tolerances.get(name, default), unit=VARIABLE_UNITS[name],
                                  scenario=scenario.name)
            for name in TRAJECTORY_SIGNALS}
        records = [c.record for c in comparisons.values()]
        if not scenario.is_forced:
            records.append(self._energy_record(scenario, times, simulated))
            records += self._symmetry_records(scenario, times, simulated)
        return records, comparisons

    def _energy_record(self, scenario: Scenario, times: np.ndarray, simulated: dict) -> CheckRecord:
        states = np.column_stack([simulated[name] for name in truth.STATE_NAMES])
        kinetic, potential, total = truth.energies(states, scenario.plant_parameters())
        scale = float(np.abs(kinetic).max() + np.abs(potential).max())
        relative = ENERGY_TOLERANCE[self.interface]
        bound = relative * scale
        drift = np.abs(total - total[0])
        largest = float(drift.max())
        if not np.isfinite(largest):
            verdict, largest = Verdict.FAIL, None
            message = f"total energy is not finite from t = {times[np.argmax(~np.isfinite(drift))]:.4g} s"
        elif largest <= bound:
            verdict = Verdict.PASS
            message = f"total energy conserved: drift {largest:.2g} J <= {bound:.2g} J"
        else:
            verdict = Verdict.FAIL
            message = (f"total energy drifts by {largest:.2g} J ({largest / scale:.2g} of the energy scale "
                       f"{scale:.3g} J) without input; it leaves the {bound:.2g} J bound at "
                       f"t = {times[np.argmax(drift > bound)]:.4g} s")
        return CheckRecord(name="energy", stage="fmu:energy", element="totalEnergy", expected=float(total[0]),
                           measured=largest,
                           tolerance={"relative": relative, "energy_scale": scale, "bound": bound},
                           verdict=verdict, message=message, scenario=scenario.name)

    def _symmetry_records(self, scenario: Scenario, times: np.ndarray, simulated: dict) -> list[CheckRecord]:
        mirror = scenario.mirrored()
        try:
            _, mirrored = self.simulate(mirror)
        except Exception as error:
            return [_setup_record("simulation", f"cannot simulate the mirrored scenario: {error}", scenario.name)]
        records = []
        for name in TRAJECTORY_SIGNALS:
            if name not in simulated:
                continue  # already an ERROR of the trajectory check
            record = compare_to_tube(name, times, (-1 if name in ODD_SIGNALS else 1) * simulated[name],
                                     mirrored.get(name), MIRROR_TOLERANCE, unit=VARIABLE_UNITS[name],
                                     name="symmetry", stage="fmu:symmetry", scenario=scenario.name).record
            parity = "negated" if name in ODD_SIGNALS else "unchanged"
            records.append(replace(record, expected=f"{parity} under the mirror",
                                   message=f"from the mirrored initial state, {name} should come out {parity}: "
                                           f"{record.message}"))
        return records

    # -- linearisation -------------------------------------------------------------------------

    def _linearisation(self, parameters: truth.PlantParameters | None):
        """The FMU's A, B in the suite's state and input order, the method, and the absent inputs.

        The columns of B for the torques the FMU lacks are NaN; the force is required (the
        controllability check needs it).
        """
        self._require([*truth.STATE_NAMES, "F"], "linearisation")
        values = self.name_map.fmu_start_values()
        if parameters is not None:
            values.update({self.name_map.fmu_name(name): value
                           for name, value in zip(truth.PARAMETER_NAMES, parameters.values())})
        try:
            lin = linearise_extracted(self.opened, parameters=values or None)
        except Exception as error:
            raise FmuSetupError(f"cannot linearise: {error}") from None
        state_names = [self.name_map.suite_name(name) for name in lin.state_names]
        if sorted(state_names) != sorted(truth.STATE_NAMES):
            raise FmuSetupError(f"the FMU's states {lin.state_names} are not the suite's {list(truth.STATE_NAMES)}")
        order = [state_names.index(name) for name in truth.STATE_NAMES]
        input_names = [self.name_map.suite_name(name) for name in lin.input_names]
        b_matrix = np.column_stack([lin.B[order, input_names.index(name)] if name in input_names
                                    else np.full(6, np.nan) for name in truth.INPUT_NAMES])
        a_matrix = lin.A[np.ix_(order, order)]
        if not (np.all(np.isfinite(a_matrix)) and np.all(np.isfinite(b_matrix[:, 0]))):
            raise FmuSetupError("the FMU's linearisation is not finite (NaN or inf in A or in the force column of B)")
        return a_matrix, b_matrix, lin.method, {name for name in truth.INPUT_NAMES if name not in input_names}

    def _linear_checks(self, parameters: truth.PlantParameters) -> list[CheckRecord]:
        label = parameter_set_label(parameters)
        try:
            a_fmu, b_fmu, method, absent_inputs = self._linearisation(parameters)
        except FmuSetupError as error:
            return [_setup_record("linearisation", str(error), label)]
        a_truth, b_truth = truth.linearisation(parameters)
        records = _matrix_records("A", a_fmu, a_truth, method, label, truth.STATE_NAMES)
        records += _matrix_records("B", b_fmu, b_truth, method, label, truth.INPUT_NAMES, absent_inputs)
        truth_eigenvalues = np.linalg.eigvals(a_truth)
        fmu_eigenvalues = np.linalg.eigvals(a_fmu)
        truth_tolerance = EIGENVALUE_TOLERANCE * float(np.abs(truth_eigenvalues).max())
        records += _eigenvalue_records(truth_eigenvalues, fmu_eigenvalues, truth_tolerance, "truth", label)
        records += _printed_eigenvalue_findings(parameters, fmu_eigenvalues, truth_tolerance, label, self.derivation)
        records.append(_controllability_record(a_fmu, b_fmu, a_truth, b_truth, label))
        return records


def _matrix_records(matrix: str, measured: np.ndarray, expected: np.ndarray, method: str, label: str,
                    column_names: Sequence[str], absent_columns: frozenset | set = frozenset()) -> list[CheckRecord]:
    """One record per entry; tolerance LINEARISATION_TOLERANCE * max |expected|.

    Entries in ``absent_columns`` (inputs the FMU lacks) are ERROR records.
    """
    tolerance = LINEARISATION_TOLERANCE * float(np.abs(expected).max())
    records = []
    for (i, j), want in np.ndenumerate(expected):
        got = float(measured[i, j])
        element = f"{matrix}[{i}][{j}]"
        meaning = f"d({STATE_DERIVATIVES[i]})/d{column_names[j]}"
        if column_names[j] in absent_columns:
            verdict, got = Verdict.ERROR, None
            message = f"{element} ({meaning}): the FMU has no input {column_names[j]}"
        elif abs(got - want) <= tolerance:
            verdict, message = Verdict.PASS, f"{element} = {got:.6g} agrees with the truth"
        else:
            verdict = Verdict.FAIL
            flipped = " (sign flipped)" if want != 0 and abs(got + want) <= tolerance else ""
            message = f"{element} = {got:.6g} expected {want:.6g}{flipped}: {meaning} at the equilibrium"
        records.append(CheckRecord(name="linearisation", stage="fmu:linearisation", element=element,
                                   expected=float(want), measured=got,
                                   tolerance={"absolute": tolerance, "method": method,
                                              "rule": f"{LINEARISATION_TOLERANCE:g} * max|{matrix}|"},
                                   verdict=verdict, message=message, scenario=label))
    return records


def _printed_eigenvalue_findings(parameters: truth.PlantParameters, fmu_eigenvalues: np.ndarray,
                                 truth_tolerance: float, label: str, derivation: Path | None) -> list[CheckRecord]:
    """The FMU's eigenvalues against those the hand derivation prints for exactly these parameters:
    findings about the derivation (``fmu_check=False``), none when it prints none.

    The tolerance is the printing's rounding (half a unit of the last printed digit) plus the FMU's
    allowance against the truth: an FMU that passes against the truth agrees with correctly
    printed values, so a disagreement points at the printed value.
    """
    for printed in audit.printed_eigenvalues(derivation):
        if printed.plant == parameters:
            stage = f"line {printed.line}"
            rounding = 0.5 * 10.0 ** -printed.decimals
            records = _eigenvalue_records(printed.values, fmu_eigenvalues, rounding + truth_tolerance, "printed", label)
            return [replace(r, stage=stage, fmu_check=False, message=f"hand derivation ({stage}): {r.message}",
                            extra={**r.extra, "line": printed.line, "source_text": printed.source_text,
                                   "configuration": parameters.configuration})
                    for r in records]
    return []


def _complex_text(value: complex) -> str:
    """``"re+imj"`` to 6 decimals, without the sign of a rounded zero (-0.000000)."""
    return f"{round(value.real, 6) + 0.0:.6f}{round(value.imag, 6) + 0.0:+.6f}j"


def _eigenvalue_records(expected: np.ndarray, measured: np.ndarray, tolerance: float, source: str,
                        label: str) -> list[CheckRecord]:
    """Pair eigenvalues by least total distance; each pair agrees when |re| and |im| differ <= tolerance."""
    rows, columns = linear_sum_assignment(np.abs(expected[:, None] - measured[None, :]))
    records = []
    for k, (row, column) in enumerate(sorted(zip(rows, columns), key=lambda pair: (expected[pair[0]].real,
                                                                                    expected[pair[0]].imag))):
        want, got = expected[row], measured[column]
        difference = got - want
        agrees = max(abs(difference.real), abs(difference.imag)) <= tolerance
        message = (f"eigenvalue {_complex_text(got)} agrees with the {source} value {_complex_text(want)}"
                   if agrees else f"eigenvalue {_complex_text(got)} expected {_complex_text(want)} ({source}); "
                                  f"nearest pairing, difference {abs(difference):.3g} 1/s")
        records.append(CheckRecord(name="eigenvalues", stage="fmu:eigenvalues", element=f"eig[{k}] vs {source}",
                                   expected=_complex_text(want), measured=_complex_text(got),
                                   tolerance=f"|re|, |im| of the difference <= {tolerance:.3g} 1/s",
                                   verdict=Verdict.PASS if agrees else Verdict.FAIL, message=message,
                                   scenario=label))
    return records


def _force_controllability_rank(a_matrix: np.ndarray, b_matrix: np.ndarray) -> int:
    """Numerical rank of [b, Ab, ..., A^5 b], b the force column (numpy's SVD default threshold).

    Each column is scaled to unit length (the rank is unchanged): unscaled, A^5 b is about
    30^5 times b and the threshold, relative to the largest singular value, would hide b.
    """
    columns = []
    column = b_matrix[:, 0]
    for _ in range(6):
        norm = np.linalg.norm(column)
        if norm == 0:
            break  # every later A^k b is zero too
        columns.append(column / norm)
        column = a_matrix @ columns[-1]
    return int(np.linalg.matrix_rank(np.column_stack(columns))) if columns else 0


def _controllability_record(a_fmu, b_fmu, a_truth, b_truth, label: str) -> CheckRecord:
    rank = _force_controllability_rank(a_fmu, b_fmu)
    truth_rank = _force_controllability_rank(a_truth, b_truth)
    agrees = rank == FULL_RANK
    message = (f"controllable from the force: rank [b, Ab, ..., A^5 b] = {rank}" if agrees
               else f"rank [b, Ab, ..., A^5 b] = {rank} expected {FULL_RANK} (truth: {truth_rank}): "
                    "the FMU's cart force does not reach every state")
    return CheckRecord(name="controllability", stage="fmu:controllability", element="rank(force)",
                       expected=FULL_RANK, measured=rank, tolerance="exact (numpy SVD rank threshold)",
                       verdict=Verdict.PASS if agrees else Verdict.FAIL, message=message, scenario=label)
