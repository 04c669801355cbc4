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
(audit findings about the hand derivation do not count), 2 for unusable input (a missing or
unreadable FMU or name map, an FMU without the plant's variables, no FMUs built yet), else 0.

Nothing is built implicitly: without ``--fmu`` the FMUs of the repository's build folder are
checked (the command says which), and when there are none it says to run ``dipc build``.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

# Only what --help needs loads here; the checks (sympy, CasADi, fmpy) load in the handler.
from cosim.name_map import NameMapError
from fmu import exit_status
from fmu.files import write_atomically
from validation.conventions import CONFIGURATIONS
from validation.records import CheckRecord, Verdict, fmu_failures

if TYPE_CHECKING:
    from validation.fmu_checks import FmuCheckResult

REPOSITORY = Path(__file__).resolve().parents[1]
#: The repository's build folder, where ``dipc build`` puts the FMUs (not the working directory's).
DEFAULT_FMU_FOLDER = REPOSITORY / "build" / "fmus"
DEFAULT_OUT = Path("out/validate")
FAILURES_SHOWN = 5


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``validate`` to the ``dipc`` command."""
    summary = "audit the hand derivation and check plant FMUs against the first-principles truth"
    parser = subparsers.add_parser("validate", help=summary, description=summary[0].upper() + summary[1:] + ".")
    parser.add_argument("--fmu", type=Path, action="append", default=[], metavar="PATH",
                        help=f"FMU to check (repeatable; default: {DEFAULT_FMU_FOLDER}/fmi2/*.fmu and fmi3/*.fmu, "
                             "as built by `dipc build`)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help=f"output folder for results.json and trajectories/ (default: {DEFAULT_OUT})")
    parser.add_argument("--name-map", type=Path, metavar="FILE",
                        help="TOML name map: suite names -> the FMUs' names (validation/namemaps/ has examples)")
    parser.add_argument("--configuration", choices=CONFIGURATIONS,
                        help="configuration of the FMUs (default: from the model name or the linearisation)")
    parser.add_argument("--derivation", type=Path, metavar="FILE.md",
                        help="hand derivation to audit, in the notation of the suite's (default: "
                             "validation/derivations/hand-derivation.md); its map is FILE.toml beside it, if any")
    parser.set_defaults(handler=run_validate, runs_fmus=True)


def _default_fmus() -> list[Path]:
    """The plant FMUs of the repository's build folder (empty when nothing is built)."""
    return sorted(DEFAULT_FMU_FOLDER.glob("fmi[23]/*.fmu"))


def _other_configuration_hint(fmu_path: Path, configuration: str | None) -> str | None:
    """A hint when the FMU's linearisation looks like the other configuration than the one it
    was checked as (an unstable upright plant, or an oscillating hanging one); else None."""
    from fmu.linearise import LinearisationError, linearise
    from validation.truth import has_unstable_mode

    try:
        looks_like = "inverted" if has_unstable_mode(linearise(fmu_path).A) else "gantry"
    except (LinearisationError, ValueError, RuntimeError):  # no Model Exchange, a failing call
        return None
    if configuration is None or looks_like == configuration:
        return None
    behaviour = "an unstable equilibrium" if looks_like == "inverted" else "purely oscillating modes"
    return (f"  hint: {fmu_path.name} was checked as {configuration}, but its linearisation has {behaviour}, "
            f"as the {looks_like} configuration has; try --configuration {looks_like}")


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
    if args.derivation is not None:
        command += ["--derivation", str(args.derivation)]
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
    from fmu.archive import FmuFileError, check_fmu
    from validation.audit import audit_derivation
    from validation.audit_account import derivation_counts, derivation_counts_text
    from validation.derivation_claims import DerivationMapError
    from validation.derivation_document import DEFAULT_DOCUMENT, DerivationSyntaxError
    from validation.fmu_checks import run_fmu_checks
    from validation.namemap import load_plant_name_map
    from validation.provenance import provenance

    try:
        name_map = load_plant_name_map(args.name_map) if args.name_map is not None else None
    except NameMapError as error:
        print(f"dipc validate: {error}", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT
    missing = [str(path) for path in args.fmu if not path.is_file()]
    if missing:
        print(f"dipc validate: no such FMU: {', '.join(missing)}", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT
    derivation = args.derivation if args.derivation is not None else DEFAULT_DOCUMENT
    try:
        audit_records = audit_derivation(derivation)
    except (DerivationSyntaxError, DerivationMapError, OSError) as error:
        print(f"dipc validate: hand derivation: {error}", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT
    fmus = list(args.fmu)
    if not fmus:
        fmus = _default_fmus()
        if not fmus:
            print(f"dipc validate: no FMUs in {DEFAULT_FMU_FOLDER}/fmi2 or fmi3; run `dipc build` first, "
                  "or name FMUs with --fmu", file=sys.stderr)
            return exit_status.UNUSABLE_INPUT
        print(f"checking the FMUs of {DEFAULT_FMU_FOLDER}: {', '.join(str(p.relative_to(DEFAULT_FMU_FOLDER)) for p in fmus)}")
    for path in fmus:
        try:
            check_fmu(path)
        except FmuFileError as error:
            print(f"dipc validate: {error}", file=sys.stderr)
            return exit_status.UNUSABLE_INPUT
    labels = fmu_labels(fmus)
    unusable = []
    trajectory_folder = args.out / "trajectories"
    trajectory_folder.mkdir(parents=True, exist_ok=True)

    print(f"hand derivation audit of {derivation} (findings do not fail the FMUs): "
          f"{derivation_counts_text(derivation_counts(audit_records))}")
    records, trajectories = list(audit_records), {}
    for fmu_path in fmus:
        result = run_fmu_checks(fmu_path, name_map=name_map, configuration=args.configuration, derivation=derivation)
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
        if result.configuration is None or result.interface is None:  # not even set up: the record says why
            unusable.append((fmu_path, len(fmu_failures(fmu_records))))
            print(f"dipc validate: {fmu_path}: {fmu_records[0].message}", file=sys.stderr)
            continue
        print(_summary_line(f"{fmu_path} ({result.configuration}, {result.interface})", fmu_records))
        failures = fmu_failures(fmu_records)
        if failures:
            by_stage = Counter(record.stage for record in failures)
            print("  failing: " + ", ".join(f"{stage} {count}" for stage, count in by_stage.items()))
        for record in failures[:FAILURES_SHOWN]:
            print(f"  {record.verdict.value.upper()} {record.stage} {record.scenario} {record.element}: "
                  f"{record.message}")
        hint = _other_configuration_hint(fmu_path, result.configuration) if failures else None
        if hint:
            print(hint)

    results_path = args.out / "results.json"
    # atomic (temporary file in DIR, then a rename): a reader never sees half a results file
    write_atomically(results_path, json.dumps({
        "records": [record.to_json() for record in records],
        "provenance": provenance(fmus, _command_line(args)),
        "trajectories": trajectories,
    }, indent=1))
    failures = fmu_failures(records)
    if unusable:  # its set-up record is no failing check of a model: say it could not be checked
        checked_failures = len(failures) - sum(count for _, count in unusable)
        print(f"UNUSABLE: {len(unusable)} FMU(s) could not be checked ({', '.join(str(p) for p, _ in unusable)}); "
              f"{checked_failures} failing check(s) of the others; results in {results_path}")
        return exit_status.UNUSABLE_INPUT
    print(f"{'FAILED' if failures else 'passed'}: {len(failures)} failing FMU check(s); results in {results_path}")
    return exit_status.FAILED if failures else exit_status.SUCCESS
