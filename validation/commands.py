"""``dipc validate``: audit the hand derivation and check plant FMUs against the truth.

Output layout (read by the report generator; keep it stable)::

    DIR/results.json
        {"records": [CheckRecord.to_json(), ...],
         "provenance": {"fmus": {path: sha256}, "tool_versions": {...}, "git_commit": str | null,
                        "date": ISO 8601 UTC, "command": [argv]},
         "trajectories": {"<fmu-label>/<scenario>": "trajectories/<fmu-label>__<scenario>.csv"}}
    DIR/trajectories/<fmu-label>__<scenario>.csv
        columns: time, then per signal <sig>, <sig>__reference, <sig>__lower, <sig>__upper

``<fmu-label>`` is the FMU's file stem, prefixed with its folder name (``fmi2-``, ``fmi3-``) when
two checked FMUs share a stem. Each trajectory record's ``extra`` holds ``"fmu"`` (the path)
and ``"trajectory"`` (its key in ``trajectories``). Exit status: 1 when an FMU check fails
(audit findings about the hand derivation do not count), 2 for unusable input, else 0.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path


from cosim.name_map import NameMapError
from fmu.files import write_atomically
from validation.audit import audit_derivation
from validation.fmu_checks import FmuCheckResult, run_fmu_checks
from validation.namemap import load_plant_name_map
from validation.provenance import provenance
from validation.records import CheckRecord, Verdict, fmu_failures
from validation.truth import CONFIGURATIONS

REPOSITORY = Path(__file__).resolve().parents[1]
DEFAULT_FMU_FOLDER = Path("build/fmus")
DEFAULT_OUT = Path("out/validate")
FAILURES_SHOWN = 5


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``validate`` to the ``dipc`` command."""
    summary = "audit the hand derivation and check plant FMUs against the first-principles truth"
    parser = subparsers.add_parser("validate", help=summary, description=summary[0].upper() + summary[1:] + ".")
    parser.add_argument("--fmu", type=Path, action="append", default=[], metavar="PATH",
                        help=f"FMU to check (repeatable; default: {DEFAULT_FMU_FOLDER}/fmi2/*.fmu and fmi3/*.fmu, "
                             "built if missing)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help=f"output folder for results.json and trajectories/ (default: {DEFAULT_OUT})")
    parser.add_argument("--name-map", type=Path, metavar="FILE",
                        help="TOML name map: suite names -> the FMUs' names (validation/namemaps/ has examples)")
    parser.add_argument("--configuration", choices=CONFIGURATIONS,
                        help="configuration of the FMUs (default: from the model name or the linearisation)")
    parser.set_defaults(handler=run_validate, runs_fmus=True)


def _default_fmus() -> list[Path]:
    """The suite's plant FMUs, built from the suite's Modelica package when none exist yet."""
    found = sorted(DEFAULT_FMU_FOLDER.glob("fmi[23]/*.fmu"))
    if found:
        return found
    from fmu.build import build_package  # only needed (and its compiler checks only run) here

    return [built.path for built in build_package(REPOSITORY / "modelica", DEFAULT_FMU_FOLDER)]


def fmu_labels(paths: list[Path]) -> dict[Path, str]:
    """Unique short names: the stem, prefixed with the folder name where stems collide."""
    stems = Counter(path.stem for path in paths)
    return {path: path.stem if stems[path.stem] == 1 else f"{path.parent.name}-{path.stem}" for path in paths}


def _command_line(args: argparse.Namespace) -> list[str]:
    """The ``dipc validate`` command equivalent to ``args`` (argv of the run, options spelled out)."""
    command = ["dipc", "validate"]
    for path in args.fmu:
        command += ["--fmu", str(path)]
    command += ["--out", str(args.out)]
    if args.name_map is not None:
        command += ["--name-map", str(args.name_map)]
    if args.configuration is not None:
        command += ["--configuration", args.configuration]
    return command


def write_trajectory_csv(path: Path, result: FmuCheckResult, scenario: str) -> None:
    """One scenario's signals with their tubes (:meth:`FmuCheckResult.tube_frame`) as CSV; floats in
    their shortest exact form, so the report re-reads the tested values exactly."""
    write_atomically(path, result.tube_frame(scenario).to_csv(index=False))


def _summary_line(label: str, records: list[CheckRecord]) -> str:
    counts = Counter(record.verdict for record in records)
    return f"{label}: {counts[Verdict.PASS]} pass, {counts[Verdict.FAIL]} fail, {counts[Verdict.ERROR]} error"


def run_validate(args: argparse.Namespace) -> int:
    """Run the audit and the FMU checks, write the results, print a summary; see the module docstring."""
    try:
        name_map = load_plant_name_map(args.name_map) if args.name_map is not None else None
    except NameMapError as error:
        print(f"dipc validate: {error}", file=sys.stderr)
        return 2
    missing = [str(path) for path in args.fmu if not path.is_file()]
    if missing:
        print(f"dipc validate: no such FMU: {', '.join(missing)}", file=sys.stderr)
        return 2
    fmus = list(args.fmu) or _default_fmus()
    labels = fmu_labels(fmus)
    trajectory_folder = args.out / "trajectories"
    trajectory_folder.mkdir(parents=True, exist_ok=True)

    audit_records = audit_derivation()
    print(_summary_line("hand derivation audit (findings do not fail the FMUs)", audit_records))
    records, trajectories = list(audit_records), {}
    for fmu_path in fmus:
        result = run_fmu_checks(fmu_path, name_map=name_map, configuration=args.configuration)
        label = labels[fmu_path]
        for scenario, comparisons in result.trajectories.items():
            key = f"{label}/{scenario}"
            relative = f"trajectories/{label}__{scenario}.csv"
            write_trajectory_csv(args.out / relative, result, scenario)
            trajectories[key] = relative
        fmu_records = [replace(record, extra={**record.extra, "trajectory": f"{label}/{record.scenario}"})
                       if record.stage == "fmu:trajectory" and f"{label}/{record.scenario}" in trajectories
                       else record for record in result.records]
        records += fmu_records
        print(_summary_line(f"{fmu_path} ({result.configuration}, {result.interface})", fmu_records))
        failures = fmu_failures(fmu_records)
        if failures:
            by_stage = Counter(record.stage for record in failures)
            print("  failing: " + ", ".join(f"{stage} {count}" for stage, count in by_stage.items()))
        for record in failures[:FAILURES_SHOWN]:
            print(f"  {record.verdict.value.upper()} {record.stage} {record.scenario} {record.element}: "
                  f"{record.message}")

    results_path = args.out / "results.json"
    # atomic (temporary file in DIR, then a rename): a reader never sees half a results file
    write_atomically(results_path, json.dumps({
        "records": [record.to_json() for record in records],
        "provenance": provenance(fmus, _command_line(args)),
        "trajectories": trajectories,
    }, indent=1))
    failures = fmu_failures(records)
    print(f"{'FAILED' if failures else 'passed'}: {len(failures)} failing FMU check(s); results in {results_path}")
    return 1 if failures else 0
