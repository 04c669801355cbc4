"""``dipc equiv A B`` and ``dipc reference FMU``: model equivalence as a CI gate.

``dipc equiv A B`` runs the same scenarios on both sides (each an FMU or a reference result set
written by ``dipc reference``), compares trajectories in tolerance tubes and linearisations by
invariants (eigenvalues, Markov parameters, transfer-function values), prints what differs and
by how much, and writes JUnit XML. Exit status: 0 equivalent, 1 not equivalent, 2 unusable input.

Examples
--------
``dipc reference build/fmus/fmi2/InvertedDoublePendulum.fmu --out validation/golden/InvertedDoublePendulum``
``dipc equiv validation/golden/InvertedDoublePendulum build/fmus/fmi2/InvertedDoublePendulum.fmu``
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmu.archive import FmuFileError
from cosim.name_map import NameMapError
from fmu.files import write_atomically
from validation.equivalence import (DEFAULT_TUBE, EquivalenceInputError, compare_sides, load_side,
                                    readable_diff, write_reference)
from validation.namemap import load_plant_name_map
from validation.records import Verdict
from validation.tubes import TubeTolerance

from .junit import junit_xml

EXIT_EQUIVALENT, EXIT_DIFFERENT, EXIT_UNUSABLE_INPUT = 0, 1, 2
UNUSABLE_INPUT_ERRORS = (FmuFileError, EquivalenceInputError, NameMapError, FileNotFoundError)


def register(subparsers) -> None:
    """Add ``equiv`` and ``reference`` to the ``dipc`` subcommands."""
    equiv = subparsers.add_parser("equiv", help="is B still the same system as A? (exit 0 yes, 1 no, 2 unusable)",
                                  description=__doc__.split("\n\n")[1],
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    equiv.add_argument("first", type=Path, metavar="A", help="reference side: FMU or reference result set folder")
    equiv.add_argument("second", type=Path, metavar="B", help="side under test: FMU or reference result set folder")
    equiv.add_argument("--name-map", type=Path, help="TOML name map for an FMU whose names differ from the suite's")
    equiv.add_argument("--junit", type=Path, help="write JUnit XML here (default: equiv-junit.xml in the cwd)",
                       default=Path("equiv-junit.xml"))
    equiv.add_argument("--rel", type=float, help=f"tube half-height relative to a signal's range "
                                                 f"(default {DEFAULT_TUBE.rel:g}, or the reference's)")
    equiv.add_argument("--abs-floor", type=float, help=f"least tube half-height relative to the nominal "
                                                       f"(default {DEFAULT_TUBE.abs_floor:g})")
    equiv.set_defaults(handler=run_equiv, runs_fmus=True)

    reference = subparsers.add_parser("reference", help="write a reference result set (golden record) of an FMU")
    reference.add_argument("fmu", type=Path, metavar="FMU")
    reference.add_argument("--out", type=Path, required=True, help="folder of the reference result set")
    reference.add_argument("--name-map", type=Path, help="TOML name map for an FMU whose names differ")
    reference.set_defaults(handler=run_reference, runs_fmus=True)


def _name_map(path: Path | None):
    return load_plant_name_map(path) if path is not None else None


def run_equiv(args: argparse.Namespace) -> int:
    """Compare ``args.first`` and ``args.second``; print the diff; write JUnit XML."""
    try:
        name_map = _name_map(args.name_map)
        first, second = load_side(args.first, name_map), load_side(args.second, name_map)
        tube = None
        if args.rel is not None or args.abs_floor is not None:
            base = first.tube or DEFAULT_TUBE
            tube = TubeTolerance(rel=args.rel if args.rel is not None else base.rel,
                                 abs_floor=args.abs_floor if args.abs_floor is not None else base.abs_floor)
        records = compare_sides(first, second, tube)
    except UNUSABLE_INPUT_ERRORS as error:
        print(f"dipc equiv: unusable input: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    args.junit.parent.mkdir(parents=True, exist_ok=True)
    write_atomically(args.junit, junit_xml(records))
    print(readable_diff(records))
    print(f"JUnit XML: {args.junit}")
    return EXIT_EQUIVALENT if all(r.verdict is Verdict.PASS for r in records) else EXIT_DIFFERENT


def run_reference(args: argparse.Namespace) -> int:
    """Write the reference result set of ``args.fmu`` to ``args.out``."""
    try:
        manifest = write_reference(args.fmu, args.out, name_map=_name_map(args.name_map))
    except UNUSABLE_INPUT_ERRORS as error:
        print(f"dipc reference: unusable input: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    print(f"reference result set written: {manifest}")
    return 0
