"""``dipc report``: the report of a results directory written by ``dipc validate`` or ``dipc campaign``.

Writes report.html (self-contained), report.pdf, junit.xml and summary.json into the directory.
Exits 0 whenever the report is written, whatever the verdict (the report is the product; CI gates
on junit.xml or summary.json), 1 when it cannot be written, and 2 when results.json is missing or
malformed.

Examples
--------
``dipc report out/demo``

``dipc report out/demo --pdf full``
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmu import exit_status

from .results import ResultsError

EXIT_FAILURE = exit_status.FAILED
EXIT_UNUSABLE_INPUT = exit_status.UNUSABLE_INPUT


def register(subparsers) -> None:
    """Add ``report`` to the ``dipc`` subcommands."""
    parser = subparsers.add_parser(
        "report", help="write the HTML/PDF report, junit.xml and summary.json of a results directory",
        description="Write report.html (self-contained), report.pdf, junit.xml and summary.json into DIR, "
                    "from DIR/results.json as `dipc validate` or `dipc campaign` writes it. Exit status: 0 "
                    "when the report is written, whatever the verdict (CI gates on junit.xml or summary.json), "
                    "1 when it cannot be written, 2 when results.json is missing or malformed.")
    parser.add_argument("directory", type=Path, metavar="DIR",
                        help="results directory holding results.json (written by `dipc validate` or `dipc campaign`)")
    parser.add_argument("--pdf", choices=("summary", "full"), default="summary",
                        help="what report.pdf holds: the first page, failures, findings and figures "
                             "(summary, the default), or also every check (full)")
    parser.set_defaults(handler=run_report)


def run_report(args: argparse.Namespace) -> int:
    """Build the report of ``args.directory``; print the verdict and the files written."""
    from .render import build_report  # matplotlib and WeasyPrint load only for this command

    try:
        written = build_report(args.directory, pdf=args.pdf,
                               progress=lambda stage: print(f"dipc report: {stage} ...", file=sys.stderr, flush=True))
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
