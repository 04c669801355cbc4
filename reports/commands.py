"""``dipc report``: the report of a results directory written by ``dipc validate``.

Writes report.html (self-contained), report.pdf, junit.xml and summary.json into the directory.
Exits 0 whenever the report is written, whatever the verdict (the report is the product; CI gates
on junit.xml or summary.json), 1 when it cannot be written, and 2 when results.json is missing or
malformed.

Examples
--------
``dipc report out/demo``
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .results import ResultsError

EXIT_FAILURE = 1
EXIT_UNUSABLE_INPUT = 2


def register(subparsers) -> None:
    """Add ``report`` to the ``dipc`` subcommands."""
    parser = subparsers.add_parser(
        "report", help="write the HTML/PDF report, junit.xml and summary.json of a results directory",
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("directory", type=Path, metavar="DIR",
                        help="results directory holding results.json (written by `dipc validate`)")
    parser.add_argument("--l1", type=float, default=1.0, help="first link length for the filmstrip [m]")
    parser.add_argument("--l2", type=float, default=1.0, help="second link length for the filmstrip [m]")
    parser.set_defaults(handler=run_report)


def run_report(args: argparse.Namespace) -> int:
    """Build the report of ``args.directory``; print the verdict and the files written."""
    from .render import build_report  # matplotlib and WeasyPrint load only for this command

    try:
        written = build_report(args.directory, l1=args.l1, l2=args.l2)
    except ResultsError as error:
        print(f"dipc report: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    except OSError as error:  # the directory is not writable, or a target is not a file
        print(f"dipc report: cannot write the report into {args.directory}: {error}",
              file=sys.stderr)
        return EXIT_FAILURE
    print(f"verdict: {written.verdict}")
    for path in (written.html, written.pdf, written.junit, written.summary):
        print(f"wrote {path}")
    return 0
