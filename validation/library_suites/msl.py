"""The Modelica Standard Library's examples against the Modelica Association's reference results.

Builds the examples that have reference results (``msl-reference-results/<Example>/`` in the
shared folder) in ONE ``build_models`` call, as a user's ``dipc build`` would, runs each FMU (FMI 2
and 3, Co-Simulation, the example's DefaultExperiment), and compares every comparison signal with
the reference in csv-compare's tube (:mod:`.tube`). Every example ends in one row: built?
simulated? signals in tube / total, the worst signal, and otherwise the reason with its file and
line, flagged when the message is a tool's internal.

Run: ``python -m validation.library_suites.msl --out out/bench`` (``make msl``); it writes
``msl.txt`` and ``msl.json`` there.
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas

from .. import csv_compare
from . import libraries
from .building import BuildOutcome, build_isolated, host_folder
from .isolation import Failure, failure_of, run_isolated
from .simulation import SimulationRun, simulate_to_stop_time

#: The issue's targets (issue 24, items 3 and 7).
TARGET_IN_TUBE = 30
TARGET_SECONDS_PER_EXAMPLE = 3.0
#: Time limits: a build that is still running after this is stopped (the 40 examples together);
#: a simulation likewise, each. Both far above what a working front end needs (issue 24 counts
#: builds past 120 s per example as failures).
BUILD_TIME_LIMIT_S = 3600.0
SIMULATION_TIME_LIMIT_S = 300.0
WORK_DIR = libraries.REPO / "build" / "library-suites" / "msl"


@dataclass(frozen=True)
class MslExample:
    """An example with reference results: its model name, reference CSV and comparison signals."""

    name: str
    reference_csv: Path
    signals: list[str]


@dataclass(frozen=True)
class SignalComparison:
    """One comparison signal of one FMU against its reference.

    ``tube_heights_outside`` is the worst deviation in units of the tube's half-height (0 when
    in the tube; inf when the FMU lacks the signal), so signals of different scale rank.
    """

    signal: str
    fmi_version: int
    in_tube: bool
    first_violation_time: float | None
    worst_deviation: float
    tube_heights_outside: float
    note: str = ""


@dataclass
class ExampleResult:
    """The row of one example (see the module docstring)."""

    name: str
    built: bool = False
    simulated: bool = False
    signals_total: int = 0
    signals_in_tube: int = 0
    worst_signal: str | None = None
    stage: str = "build"  # where it stopped: build, simulation, comparison, or "in tube"
    failure: Failure | None = None
    comparisons: list[SignalComparison] = field(default_factory=list)

    @property
    def in_tube(self) -> bool:
        """True when it built, ran to StopTime in FMI 2 and 3, and every signal is in the tube."""
        return self.stage == "in tube"


def discover_examples(reference_folder: Path) -> list[MslExample]:
    """Every ``<Example>/`` of ``reference_folder`` with its ``<Name>.csv.gz`` and
    ``comparisonSignals.txt`` (one name a line; "time" is the abscissa, not a signal), by name.

    Raises
    ------
    FileNotFoundError
        When an example folder lacks one of the two files.
    """
    examples = []
    for folder in sorted(path for path in Path(reference_folder).iterdir() if path.is_dir()):
        csv = folder / f"{folder.name.split('.')[-1]}.csv.gz"
        listing = folder / "comparisonSignals.txt"
        for required in (csv, listing):
            if not required.exists():
                raise FileNotFoundError(f"{required}: missing; every reference folder holds <Name>.csv.gz and "
                                        "comparisonSignals.txt")
        signals = [line.strip() for line in listing.read_text().splitlines()
                   if line.strip() and line.strip() != "time"]
        examples.append(MslExample(folder.name, csv, signals))
    return examples


def load_reference(example: MslExample) -> pandas.DataFrame:
    """The reference result: a "time" column and one column per signal.

    Raises
    ------
    ValueError
        When a comparison signal has no column in the reference.
    """
    frame = pandas.read_csv(example.reference_csv)
    absent = [name for name in ["time", *example.signals] if name not in frame.columns]
    if absent:
        raise ValueError(f"{example.reference_csv}: no column for {', '.join(absent)}")
    return frame


def compare_signals(reference: pandas.DataFrame, run: SimulationRun, signals: list[str],
                    fmi_version: int) -> list[SignalComparison]:
    """Each of ``signals`` of ``run`` against ``reference`` in csv-compare's tube."""
    ref_t = reference["time"].to_numpy(dtype=float)
    comparisons = []
    for name in signals:
        if name not in run.signals:
            comparisons.append(SignalComparison(name, fmi_version, False, None, float("inf"), float("inf"),
                                                note="the FMU has no variable of this name"))
            continue
        ref_y = reference[name].to_numpy(dtype=float)
        verdict = csv_compare.compare_signal(name, ref_t, ref_y, run.time, run.signals[name])
        comparisons.append(SignalComparison(name, fmi_version, bool(verdict.passed), verdict.first_violation_time,
                                            verdict.max_violation, verdict.max_violation / verdict.half_height))
    return comparisons


def judge_example(example: MslExample, built: dict[int, str], build_failure: Failure | None,
                  runs: dict[int, SimulationRun | Failure]) -> ExampleResult:
    """The row of ``example`` from its build (FMU paths by FMI version, or the failure) and its
    runs (by FMI version: the run, or the failure of the process that ran it)."""
    result = ExampleResult(example.name, signals_total=len(example.signals))
    if build_failure is not None or set(built) != {2, 3}:
        result.failure = build_failure or failure_of("IncompleteBuild", f"built FMI versions {sorted(built)} "
                                                     "only; expected 2 and 3")
        return result
    result.built = True
    result.stage = "simulation"
    for version in (2, 3):
        run = runs[version]
        if isinstance(run, Failure):  # the run's process crashed or passed its time limit
            result.failure = failure_of(run.error_type, f"FMI {version}: {run.message}", run.kind)
            return result
        if not run.completed:
            result.failure = failure_of("SimulationFailed", f"FMI {version}, {run.stage}: {run.message}")
            return result
    result.simulated = True
    result.stage = "comparison"
    reference = load_reference(example)
    result.comparisons = [comparison for version in (2, 3)
                          for comparison in compare_signals(reference, runs[version], example.signals, version)]
    in_tube_everywhere = {name for name in example.signals
                          if all(c.in_tube for c in result.comparisons if c.signal == name)}
    result.signals_in_tube = len(in_tube_everywhere)
    worst = max(result.comparisons, key=lambda c: c.tube_heights_outside, default=None)
    if worst is not None and not worst.in_tube:
        where = f" from t = {worst.first_violation_time:.6g} s" if worst.first_violation_time is not None else ""
        result.worst_signal = (f"{worst.signal} (FMI {worst.fmi_version}): {worst.note}" if worst.note else
                               f"{worst.signal} (FMI {worst.fmi_version}): {worst.tube_heights_outside:.3g} "
                               f"tube heights out{where}")
    if result.signals_in_tube == result.signals_total:
        result.stage = "in tube"
    return result


def run_msl(examples: list[MslExample], library: Path, work_dir: Path = WORK_DIR, build_options: dict | None = None,
            modelica_folder: Path | None = None, build_time_limit_s: float = BUILD_TIME_LIMIT_S,
            simulation_time_limit_s: float = SIMULATION_TIME_LIMIT_S, workers: int = 2) -> dict:
    """Build ``examples`` from ``library`` in one ``build_models`` call, run and compare each.

    Parameters
    ----------
    library : folder
        The library folder given to ``build_models`` (for the MSL: the folder of ``Modelica/``,
        ``ModelicaServices/`` and ``Complex.mo``).
    build_options : dict
        Extra keyword arguments for ``build_models`` (e.g. a front-end switch), passed unchanged.
    modelica_folder : folder or None
        The build's own Modelica folder; None: an empty stand-in package (:func:`host_folder`).
        When it is ``library`` itself, the library is given once, as the build's own folder (a
        front end that finds models only there can then be measured too).

    Returns
    -------
    dict
        ``{"examples": [ExampleResult], "summary": {...}}``; see :func:`summarise`.
    """
    build_options = dict(build_options or {})
    work_dir = Path(work_dir)
    names = [example.name for example in examples]
    modelica_folder = Path(modelica_folder or host_folder(work_dir))
    library_folders = [] if modelica_folder.resolve() == Path(library).resolve() else [Path(library)]
    outcome, whole_failure = build_isolated(modelica_folder, work_dir / "fmus", names, library_folders,
                                            build_options, build_time_limit_s)
    build_seconds = outcome.seconds
    if whole_failure is not None and whole_failure.kind == "error":
        # the call refused every model at once (one name it cannot resolve, one file that does not
        # parse): build each alone so that every row still says why that example fails
        outcome = _build_one_by_one(names, library_folders, work_dir, build_options, modelica_folder,
                                    build_time_limit_s)
    runs = _simulate_all(outcome, examples, simulation_time_limit_s, workers)
    # files named as in the library ("Modelica/Blocks/Sources.mo:299"), not by this machine's copy
    failures = {name: failure.with_paths_relative_to([library, modelica_folder])
                for name, failure in outcome.failures.items()}
    results = [judge_example(example, outcome.built.get(example.name, {}), failures.get(example.name),
                             runs.get(example.name, {}))
               for example in examples]
    return {"examples": results,
            "summary": summarise(results, build_seconds, whole_failure, build_options)}


def _build_one_by_one(names: list[str], library_folders: list[Path], work_dir: Path, build_options: dict,
                      modelica_folder: Path, time_limit_s: float) -> BuildOutcome:
    """Each model in its own isolated ``build_models`` call (the fallback of :func:`run_msl`)."""
    built, failures, seconds = {}, {}, 0.0
    for name in names:
        outcome, _ = build_isolated(modelica_folder, work_dir / "fmus", [name], library_folders, build_options,
                                    time_limit_s / max(1, len(names)))
        built.update(outcome.built)
        failures.update(outcome.failures)
        seconds += outcome.seconds
    return BuildOutcome(built, failures, seconds)


def _simulate_all(outcome: BuildOutcome, examples: list[MslExample], time_limit_s: float,
                  workers: int) -> dict[str, dict[int, SimulationRun | Failure]]:
    """Every built FMU run in its own child process, ``workers`` at a time."""
    signals = {example.name: example.signals for example in examples}
    jobs = [(name, version, path) for name, paths in outcome.built.items() for version, path in paths.items()]

    def run(job):
        name, version, path = job
        result = run_isolated(simulate_to_stop_time, (path, signals[name]), time_limit_s)
        return name, version, result.value if result.failure is None else result.failure

    runs: dict[str, dict[int, SimulationRun | Failure]] = {}
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for name, version, run_or_failure in pool.map(run, jobs):
            runs.setdefault(name, {})[version] = run_or_failure
    return runs


def summarise(results: list[ExampleResult], build_seconds: float, whole_failure: Failure | None,
              build_options: dict) -> dict:
    """The figures: counts per stage, internal messages, mean build seconds per example."""
    count = len(results)
    return {
        "examples": count,
        "built": sum(r.built for r in results),
        "simulated": sum(r.simulated for r in results),
        "in_tube": sum(r.in_tube for r in results),
        "internal_messages": sum(1 for r in results if r.failure is not None and r.failure.internal),
        "build_call_seconds": round(build_seconds, 3),
        # a call that failed as a whole built nothing to divide by: no per-example figure then
        "build_seconds_per_example": round(build_seconds / count, 3) if count and whole_failure is None else None,
        "build_call_failure": whole_failure.as_dict() if whole_failure else None,
        "target_in_tube": TARGET_IN_TUBE,
        "target_build_seconds_per_example": TARGET_SECONDS_PER_EXAMPLE,
        "build_options": build_options,
        "front_end": front_end_description(build_options),
        "machine": f"{platform.machine()}, {platform.python_implementation()} {platform.python_version()}",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }


def front_end_description(build_options: dict) -> str:
    """The generation tool of the front end ``build_options`` choose (its version and CasADi's)."""
    from fmu import build

    return build.GENERATION_TOOLS[build_options.get("front_end", "pymoca")]


def result_as_dict(result: ExampleResult) -> dict:
    """An :class:`ExampleResult` as JSON-ready data (inf deviations as null)."""
    data = asdict(result)
    data["in_tube"] = result.in_tube
    for comparison in data["comparisons"]:
        for key in ("worst_deviation", "tube_heights_outside"):
            if not np.isfinite(comparison[key]):
                comparison[key] = None
    return data


def format_table(results: list[ExampleResult], summary: dict) -> str:
    """The text table: one row per example, then the figures against the targets."""
    header = ("example", "built", "simulated", "in tube", "worst signal / reason")
    rows = []
    for r in results:
        reason = r.worst_signal or ""
        if r.failure is not None:
            where = f" [{r.failure.location}]" if r.failure.location else ""
            reason = f"{r.stage}: {r.failure.summary(subject=r.name)}{where}"
        rows.append((r.name.removeprefix("Modelica."), "yes" if r.built else "no", "yes" if r.simulated else "no",
                     f"{r.signals_in_tube}/{r.signals_total}" if r.simulated else "-", reason))
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(4)]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row[:4], widths)) + "  " + row[4]
             for row in [header, *rows]]
    s = summary
    per_example = s["build_seconds_per_example"]
    lines += [
        "",
        f"front end: {s['front_end']}; build options: {s['build_options'] or 'none'}; {s['machine']}; {s['date']}",
        f"built {s['built']}/{s['examples']}, simulated {s['simulated']}/{s['examples']}, "
        f"in tube {s['in_tube']}/{s['examples']} (target >= {s['target_in_tube']})",
        f"build: one call of {s['build_call_seconds']:.1f} s, {per_example:.2f} s per example "
        f"(target <= {s['target_build_seconds_per_example']:g} s)" if per_example is not None else
        f"build: one call of {s['build_call_seconds']:.1f} s, no time per example (the call did not build them)",
        f"refusals whose message is a tool's internal: {s['internal_messages']} (target 0)",
    ]
    if s["build_call_failure"]:
        lines.append(f"the one build call failed as a whole: {s['build_call_failure']['message'][:200]}")
    return "\n".join(lines) + "\n"


def write_outputs(outcome: dict, out_dir: Path, stem: str = "msl") -> tuple[Path, Path]:
    """Write ``<stem>.txt`` (the table) and ``<stem>.json`` (rows and figures) into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    text_path, json_path = out_dir / f"{stem}.txt", out_dir / f"{stem}.json"
    text_path.write_text(format_table(outcome["examples"], outcome["summary"]))
    json_path.write_text(json.dumps({"summary": outcome["summary"],
                                     "examples": [result_as_dict(r) for r in outcome["examples"]]}, indent=1))
    return text_path, json_path


def parse_build_options(pairs: list[str]) -> dict:
    """``["front_end=rumoca", "n=2"]`` -> ``{"front_end": "rumoca", "n": 2}`` (values read as JSON
    when they parse, else kept as text).

    Raises
    ------
    ValueError
        For an item without "=".
    """
    options = {}
    for pair in pairs:
        key, equals, value = pair.partition("=")
        if not equals or not key:
            raise ValueError(f"build option {pair!r}: expected KEY=VALUE")
        try:
            options[key] = json.loads(value)
        except json.JSONDecodeError:
            options[key] = value
    return options


def main(argv: list[str] | None = None) -> int:
    """Command line: run the MSL examples and write the table to ``--out``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="folder for msl.txt and msl.json")
    parser.add_argument("--example", action="append", default=[], metavar="NAME",
                        help="only these examples (default: all with reference results)")
    parser.add_argument("--build-option", action="append", default=[], metavar="KEY=VALUE",
                        help="keyword argument passed to build_models, e.g. front_end=rumoca")
    parser.add_argument("--build-time-limit", type=float, default=BUILD_TIME_LIMIT_S, metavar="S")
    parser.add_argument("--simulation-time-limit", type=float, default=SIMULATION_TIME_LIMIT_S, metavar="S")
    parser.add_argument("--work", type=Path, default=WORK_DIR, help="folder for the FMUs")
    parser.add_argument("--modelica", type=Path, default=None, metavar="DIR",
                        help="the build's own Modelica folder (default: an empty stand-in package); "
                             "'msl' builds from the MSL folder itself")
    args = parser.parse_args(argv)
    examples = discover_examples(libraries.msl_reference_folder())
    if args.example:
        unknown = set(args.example) - {example.name for example in examples}
        if unknown:
            parser.error(f"no reference results for {', '.join(sorted(unknown))}")
        examples = [example for example in examples if example.name in args.example]
    library = libraries.msl_folder()
    modelica_folder = library if str(args.modelica) == "msl" else args.modelica
    outcome = run_msl(examples, library, args.work, parse_build_options(args.build_option), modelica_folder,
                      args.build_time_limit, args.simulation_time_limit)
    text_path, json_path = write_outputs(outcome, args.out)
    print(text_path.read_text(), end="")
    print(f"wrote {text_path} and {json_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
