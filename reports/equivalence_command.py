"""``dipc equiv A B`` and ``dipc reference FMU``: model equivalence as a CI gate.

``dipc equiv A B`` runs the same scenarios on both sides (each an FMU or a reference result set
written by ``dipc reference``), compares trajectories in tolerance tubes and linearisations by
invariants (eigenvalues, Markov parameters, transfer-function values), prints what differs and
by how much, and writes JUnit XML. Exit status: 0 equivalent, 1 not equivalent, 2 unusable input.

Tolerances: a trajectory of B agrees with A's when it stays inside the tube around A's, of
half-height max(REL * the range of A's signal, ABS_FLOOR * max(1, max |A's signal|)) (--rel,
--abs-floor; a reference result set carries the tube it was written with). The linearisation
invariants agree within a relative difference of {invariant_rtol:g}: eigenvalues and
transfer-function values relative to max(1, |value|), each Markov parameter C A^k B relative
to max(1, its largest entry).

Examples
--------
dipc reference build/fmus/fmi2/InvertedDoublePendulum.fmu --out validation/golden/InvertedDoublePendulum
dipc equiv validation/golden/InvertedDoublePendulum build/fmus/fmi2/InvertedDoublePendulum.fmu
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmu import exit_status
from validation.conventions import EQUIVALENCE_INVARIANT_RTOL, EQUIVALENCE_TUBE_ABS_FLOOR, EQUIVALENCE_TUBE_REL

EXIT_EQUIVALENT, EXIT_DIFFERENT, EXIT_UNUSABLE_INPUT = exit_status.SUCCESS, exit_status.FAILED, exit_status.UNUSABLE_INPUT
#: Trajectory differences listed before "... and N more" (all are in the JUnit file).
TRAJECTORY_LINES = 12
DESCRIPTION = (__doc__.split("\n\n", 1)[1].split("\nExamples")[0].replace("``", "")
               .format(invariant_rtol=EQUIVALENCE_INVARIANT_RTOL))


def _unusable_input_errors() -> tuple[type[Exception], ...]:
    """What a side that cannot be compared raises: a missing or broken file, a malformed
    reference or name map, an FMU without the plant's variables or a Model Exchange interface."""
    from cosim.name_map import NameMapError
    from fmu.archive import FmuFileError
    from fmu.linearise import LinearisationError
    from validation.equivalence import EquivalenceInputError
    from validation.fmu_checks import FmuSetupError

    return (FmuFileError, EquivalenceInputError, NameMapError, FileNotFoundError, FmuSetupError, LinearisationError)


def register(subparsers) -> None:
    """Add ``equiv`` and ``reference`` to the ``dipc`` subcommands."""
    equiv = subparsers.add_parser("equiv", help="is B still the same system as A? (exit 0 yes, 1 no, 2 unusable)",
                                  description=DESCRIPTION, epilog="examples:\n" + "".join(f"  {line}\n" for line in __doc__.split("--------\n")[1].splitlines()),
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    equiv.add_argument("first", type=Path, metavar="A", help="reference side: FMU or reference result set folder")
    equiv.add_argument("second", type=Path, metavar="B", help="side under test: FMU or reference result set folder")
    equiv.add_argument("--name-map", type=Path, help="TOML name map for an FMU whose names differ from the suite's")
    equiv.add_argument("--junit", type=Path, help="write JUnit XML here (default: equiv-junit.xml in the cwd)",
                       default=Path("equiv-junit.xml"))
    equiv.add_argument("--rel", type=float, metavar="REL",
                       help=f"tube half-height as a fraction of the range (max - min) of A's signal "
                            f"(default {EQUIVALENCE_TUBE_REL:g}, or the reference result set's)")
    equiv.add_argument("--abs-floor", type=float, metavar="ABS_FLOOR",
                       help=f"least tube half-height, as a fraction of max(1, max |A's signal|): keeps the tube "
                            f"open for a signal that hardly moves (default {EQUIVALENCE_TUBE_ABS_FLOOR:g}, "
                            "or the reference result set's)")
    equiv.set_defaults(handler=run_equiv, runs_fmus=True)

    reference = subparsers.add_parser("reference", help="write a reference result set (golden record) of an FMU",
                                      description="Write a reference result set of an FMU (trajectories as CSV, "
                                                  "metadata, tube, linearisation invariants) to commit as a golden "
                                                  "record for `dipc equiv`. Exit status: 0 written, 1 failed, "
                                                  "2 unusable input.")
    reference.add_argument("fmu", type=Path, metavar="FMU", help="plant FMU (FMI 2.0 or 3.0, with Model Exchange)")
    reference.add_argument("--out", type=Path, required=True, help="folder of the reference result set")
    reference.add_argument("--name-map", type=Path, help="TOML name map for an FMU whose names differ")
    reference.set_defaults(handler=run_reference, runs_fmus=True)


def _name_map(path: Path | None):
    from validation.namemap import load_plant_name_map

    return load_plant_name_map(path) if path is not None else None


def equivalence_report(records) -> str:
    """The verdict, then the trajectory differences (largest against its tube first, with the
    time it leaves the tube), then one line per kind of linearisation invariant."""
    from validation.records import Verdict

    differing = [r for r in records if r.verdict is not Verdict.PASS]
    if not differing:
        return f"EQUIVALENT: all {len(records)} checks agree"
    lines = [f"NOT EQUIVALENT: {len(differing)} of {len(records)} checks differ"]
    for record in (r for r in differing if r.stage == "equivalence:configuration"):
        lines.append(f"  {record.message}")
    trajectories = [r for r in differing if r.stage == "equivalence:trajectory"]
    if trajectories:
        lines.append("trajectories (largest deviation against its tube first):")
        trajectories.sort(key=_tube_ratio, reverse=True)
        for record in trajectories[:TRAJECTORY_LINES]:
            lines.append(f"  {_trajectory_line(record)}")
        if len(trajectories) > TRAJECTORY_LINES:
            lines.append(f"  ... and {len(trajectories) - TRAJECTORY_LINES} more (see the JUnit file)")
    kinds = {"eigenvalues": "eigenvalues", "markov": "Markov parameters", "transfer": "transfer-function values"}
    invariant_records = [r for r in records if r.stage.split(":")[-1] in kinds]
    if invariant_records:
        lines.append("linearisation:")
    for kind, title in kinds.items():
        of_kind = [r for r in invariant_records if r.stage == f"equivalence:{kind}"]
        failing = [r for r in of_kind if r.verdict is not Verdict.PASS]
        if not of_kind:
            continue
        if not failing:
            lines.append(f"  {title}: all {len(of_kind)} agree")
            continue
        worst = max(failing, key=_relative_difference)
        lines.append(f"  {title}: {len(failing)} of {len(of_kind)} differ; largest: {worst.message}")
    return "\n".join(lines)


def _tube_ratio(record) -> float:
    """Deviation over the tube's half-height; a missing or non-finite signal sorts first."""
    half_height = (record.tolerance or {}).get("half_height") if isinstance(record.tolerance, dict) else None
    if record.measured is None or not half_height:
        return float("inf")
    return float(record.measured) / half_height


def _trajectory_line(record) -> str:
    where = f"[{record.scenario}] " if record.scenario else ""
    ratio = _tube_ratio(record)
    if ratio == float("inf"):
        return f"{where}{record.message}"
    first = record.extra.get("first_violation_time")
    leaves = f", leaves the tube at t = {first:.4g} s" if first is not None else ""
    return (f"{where}{record.element}: max |B - A| {record.measured:.3g} = {ratio:.3g} x the tube half-height "
            f"{record.tolerance['half_height']:.2g}{leaves}")


def _relative_difference(record) -> float:
    try:
        expected, measured = complex(record.expected), complex(record.measured)
    except (TypeError, ValueError):
        return float("inf")  # a count or a missing entry: the most telling difference
    return abs(measured - expected) / max(1.0, abs(expected))


def run_equiv(args: argparse.Namespace) -> int:
    """Compare ``args.first`` and ``args.second``; print the diff; write JUnit XML."""
    from fmu.files import write_atomically
    from validation.equivalence import DEFAULT_TUBE, compare_sides, load_side
    from validation.records import Verdict
    from validation.tubes import TubeTolerance

    from .junit import junit_xml

    try:
        name_map = _name_map(args.name_map)
        first, second = load_side(args.first, name_map), load_side(args.second, name_map)
        tube = None
        if args.rel is not None or args.abs_floor is not None:
            base = first.tube or DEFAULT_TUBE
            tube = TubeTolerance(rel=args.rel if args.rel is not None else base.rel,
                                 abs_floor=args.abs_floor if args.abs_floor is not None else base.abs_floor)
        records = compare_sides(first, second, tube)
    except _unusable_input_errors() as error:
        print(f"dipc equiv: unusable input: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    try:
        args.junit.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(args.junit, junit_xml(records, {}))  # the records name no FMU: one suite
    except OSError as error:
        print(f"dipc equiv: cannot write the JUnit file {args.junit}: {error}", file=sys.stderr)
        return exit_status.FAILED
    print(equivalence_report(records))
    print(f"JUnit XML: {args.junit}")
    return EXIT_EQUIVALENT if all(r.verdict is Verdict.PASS for r in records) else EXIT_DIFFERENT


def run_reference(args: argparse.Namespace) -> int:
    """Write the reference result set of ``args.fmu`` to ``args.out``."""
    from validation.equivalence import write_reference

    try:
        manifest = write_reference(args.fmu, args.out, name_map=_name_map(args.name_map))
    except _unusable_input_errors() as error:
        print(f"dipc reference: unusable input: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    except OSError as error:  # the folder cannot be made or written
        print(f"dipc reference: cannot write the reference result set into {args.out}: {error}", file=sys.stderr)
        return exit_status.FAILED
    print(f"reference result set written: {manifest}")
    return exit_status.SUCCESS
