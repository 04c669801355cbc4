"""Model equivalence: is a new FMU still the same system as an old one, or as a golden record?

Each side of a comparison is an FMU or a stored reference result set (:func:`write_reference`).
Both sides run the same scenarios; the trajectories are compared in tolerance tubes
(:mod:`validation.tubes`, the second side against the first) and the linearisations by
invariants that do not depend on state order, state names or coordinates
(:mod:`validation.invariants`). Names are matched after an optional name map.

A reference result set is a folder::

    reference.json                 format, FMU identity, scenarios, tube tolerance, invariants,
                                   the FMU's interface (validation.interface; sets written
                                   before it was recorded lack it)
    trajectories/<scenario>.csv    time and every compared signal

meant to be committed as the golden record of a model.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from fmpy.fmi1 import FMICallException

from cosim.name_map import NameMap
from fmu.archive import check_fmu
from fmu.files import sha256_of, write_atomically
from fmu.linearise import linearise

from .conventions import EQUIVALENCE_INVARIANT_RTOL, EQUIVALENCE_TUBE_ABS_FLOOR, EQUIVALENCE_TUBE_REL
from .fmu_checks import TRAJECTORY_SIGNALS, FmuSetupError, detect_configuration, simulate_scenario
from .interface import interface_from_json, interface_of, interface_to_json
from .invariants import Invariants, compare_invariants, invariants
from .model_equivalence import FailingSignal
from .provenance import tool_versions
from .records import CheckRecord, Verdict
from .scenarios import Scenario, default_scenarios, scenario_from_json, scenario_to_json
from .tubes import TubeTolerance, compare_to_tube

REFERENCE_FORMAT = "dipc-reference/1"
REFERENCE_FILE = "reference.json"
#: Default tube of an equivalence check; the reason for its size is in validation.conventions.
DEFAULT_TUBE = TubeTolerance(rel=EQUIVALENCE_TUBE_REL, abs_floor=EQUIVALENCE_TUBE_ABS_FLOOR)
DEFAULT_INVARIANT_RTOL = EQUIVALENCE_INVARIANT_RTOL


class EquivalenceInputError(ValueError):
    """A side of the comparison is unusable (missing, not an FMU, malformed reference)."""


@dataclass(frozen=True)
class Side:
    """One side of a comparison: its label, configuration, scenarios and how to get signals."""

    label: str
    configuration: str
    scenarios: tuple[Scenario, ...] | None  # a reference fixes its scenarios; an FMU runs any
    invariants: Invariants
    signals: Callable[[Scenario], tuple[np.ndarray, dict[str, np.ndarray]]]
    identity: dict  # file, sha256, model_name, fmi_version of the FMU (for a reference: the recorded FMU)
    tube: TubeTolerance | None = None


def _fmu_side(path: Path, name_map: NameMap | None) -> Side:
    description = check_fmu(path)  # unusable FMU files fail here with the specific reason
    try:
        configuration = detect_configuration(path, name_map)
        lin = linearise(path)
    except FmuSetupError as error:  # which of the two sides, when it does not say
        raise error if str(path) in str(error) else FmuSetupError(f"{path}: {error}") from None
    rename = {fmu_name: suite_name for suite_name, fmu_name in name_map.variables.items()} if name_map else None
    return Side(label=str(path), configuration=configuration, scenarios=None,
                invariants=invariants(lin, rename=rename),
                signals=lambda scenario: simulate_scenario(path, scenario, name_map),
                identity={"file": path.name, "sha256": sha256_of(path), "model_name": description.modelName,
                          "fmi_version": description.fmiVersion})


def _reference_side(folder: Path) -> Side:
    manifest_path = folder / REFERENCE_FILE
    try:
        manifest = json.loads(manifest_path.read_text())
    except FileNotFoundError:
        raise EquivalenceInputError(f"{folder}: neither an FMU nor a reference result set (no {REFERENCE_FILE})") from None
    except json.JSONDecodeError as error:
        raise EquivalenceInputError(f"{manifest_path}: not valid JSON: {error}") from None
    if manifest.get("format") != REFERENCE_FORMAT:
        raise EquivalenceInputError(f"{manifest_path}: format {manifest.get('format')!r}; expected {REFERENCE_FORMAT!r}")
    try:
        scenarios = tuple(scenario_from_json(s) for s in manifest["scenarios"])
        tube = TubeTolerance(**manifest["tube"])
        reference_invariants = Invariants.from_json(manifest["invariants"])
        configuration = manifest["configuration"]
        identity = dict(manifest["fmu"])
    except (KeyError, TypeError, ValueError) as error:
        raise EquivalenceInputError(f"{manifest_path}: malformed reference: {error!r}") from None

    def signals(scenario: Scenario):
        path = folder / "trajectories" / f"{scenario.name}.csv"
        try:
            table = np.genfromtxt(path, delimiter=",", names=True)
        except OSError:
            raise EquivalenceInputError(f"{path}: trajectory of scenario {scenario.name!r} missing") from None
        return np.asarray(table["time"]), {name: np.asarray(table[name]) for name in table.dtype.names if name != "time"}

    return Side(label=str(folder), configuration=configuration, scenarios=scenarios,
                invariants=reference_invariants, signals=signals, identity=identity, tube=tube)


def load_side(path: str | Path, name_map: NameMap | None = None) -> Side:
    """An FMU file or a reference result set folder as one side of a comparison."""
    path = Path(path)
    if path.is_dir():
        return _reference_side(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such FMU or reference result set")
    return _fmu_side(path, name_map)


def recorded_interface(path: str | Path):
    """The interface of an FMU, or the one a reference result set recorded (None when it has none)."""
    path = Path(path)
    if path.is_file():
        return interface_of(check_fmu(path))
    try:
        recorded = json.loads((path / REFERENCE_FILE).read_text()).get("interface")
    except (OSError, ValueError):
        return None
    return interface_from_json(recorded) if recorded is not None else None


def equivalence_scenarios(configuration: str) -> tuple[Scenario, ...]:
    """Scenarios run when neither side fixes them: the validation set of that configuration."""
    return tuple(s for s in default_scenarios() if s.configuration == configuration)


def compare_sides(first: Side, second: Side, tube: TubeTolerance | None = None,
                  invariant_rtol: float = DEFAULT_INVARIANT_RTOL,
                  failing: list[FailingSignal] | None = None) -> list[CheckRecord]:
    """Every record of the comparison of ``second`` against ``first`` (the reference side);
    each signal leaving its tube is appended to ``failing`` when it is given (for plots)."""
    if first.configuration != second.configuration:
        return [CheckRecord("configuration", "equivalence:configuration", "configuration", first.configuration,
                            second.configuration, "equal", Verdict.FAIL,
                            f"{second.label} is the {second.configuration} configuration, "
                            f"{first.label} the {first.configuration}")]
    scenarios = first.scenarios or second.scenarios or equivalence_scenarios(first.configuration)
    tube = tube or first.tube or second.tube or DEFAULT_TUBE
    records: list[CheckRecord] = []
    for scenario in scenarios:
        try:
            times, expected = first.signals(scenario)
        except (FMICallException, RuntimeError) as error:  # an FMU call failed, or fmpy's CVode gave up
            records.append(_run_failed(first, scenario, error, Verdict.ERROR, "the reference side cannot be compared"))
            continue
        try:
            measured_times, measured = second.signals(scenario)
        except (FMICallException, RuntimeError) as error:  # the first side ran it: not the same system
            records.append(_run_failed(second, scenario, error, Verdict.FAIL, f"{first.label} runs it"))
            continue
        if measured_times.shape != times.shape or np.abs(measured_times - times).max() > 1e-9:
            records.append(CheckRecord("trajectory", "equivalence:trajectory", "time", len(times),
                                       len(measured_times), 1e-9, Verdict.ERROR,
                                       "the two sides sample the scenario on different time grids",
                                       scenario.name))
            continue
        for signal in sorted(expected):  # the second side's extra signals are not part of the record
            comparison = compare_to_tube(signal, times, expected[signal], measured.get(signal), tube,
                                         name="trajectory", stage="equivalence:trajectory", scenario=scenario.name)
            records.append(comparison.record)
            if failing is not None and comparison.record.verdict is Verdict.FAIL and comparison.measured is not None:
                failing.append(FailingSignal(scenario.name, signal, times, comparison.measured, comparison.tube.lower,
                                             comparison.tube.upper, times, expected[signal]))
    records += compare_invariants(first.invariants, second.invariants, invariant_rtol)
    return records


def _run_failed(side: Side, scenario: Scenario, error: Exception, verdict: Verdict, consequence: str) -> CheckRecord:
    """The record of a side whose FMU failed to run ``scenario`` (its log went to the console)."""
    return CheckRecord("trajectory", "equivalence:trajectory", "run", "completes", "failed", "-", verdict,
                       f"{side.label} failed to run scenario {scenario.name!r} ({error}); {consequence}",
                       scenario.name)


def write_reference(fmu_path: str | Path, out_dir: str | Path, scenarios: Sequence[Scenario] | None = None,
                    name_map: NameMap | None = None, tube: TubeTolerance = DEFAULT_TUBE) -> Path:
    """Write the reference result set of ``fmu_path`` to ``out_dir``; return the manifest's path."""
    fmu_path, out_dir = Path(fmu_path), Path(out_dir)
    side = _fmu_side(fmu_path, name_map)
    scenarios = tuple(scenarios or equivalence_scenarios(side.configuration))
    (out_dir / "trajectories").mkdir(parents=True, exist_ok=True)
    for scenario in scenarios:
        times, signals = side.signals(scenario)
        names = [n for n in TRAJECTORY_SIGNALS if n in signals]
        table = np.column_stack([times, *(signals[n] for n in names)])
        lines = [",".join(["time", *names])] + [",".join(f"{v:.17g}" for v in row) for row in table]
        write_atomically(out_dir / "trajectories" / f"{scenario.name}.csv", "\n".join(lines) + "\n")
    manifest = {
        "format": REFERENCE_FORMAT,
        "fmu": side.identity,
        "configuration": side.configuration,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "tool_versions": tool_versions(),
        "tube": asdict(tube),
        "scenarios": [scenario_to_json(s) for s in scenarios],
        "invariants": side.invariants.to_json(),
        "interface": interface_to_json(interface_of(check_fmu(fmu_path))),
    }
    manifest_path = out_dir / REFERENCE_FILE
    write_atomically(manifest_path, json.dumps(manifest, indent=1) + "\n")
    return manifest_path

