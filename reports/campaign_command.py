"""``dipc campaign``: run a campaign file's scenarios in parallel, then write the report.

Each scenario's result is stored as soon as it finishes, so rerunning the same command after
an interruption runs only the unfinished scenarios. Exits 1 when an FMU check failed or a
scenario errored (crashed, hung, could not run), 2 when the campaign file is unusable (every
problem is listed with its location), else 0.

Examples
--------
``dipc campaign validation/campaigns/default.toml --out out/campaign``

``dipc campaign my.toml --workers 4``

``dipc campaign my.toml --scheduler tcp://10.0.0.5:8786``
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from validation.campaign import CampaignError, load_campaign
from validation.campaign_runner import WorkerStartError, run_campaign

from .commands import register as register_report

EXIT_UNUSABLE_INPUT = 2
DEFAULT_OUT = Path("out/campaign")


def register(subparsers) -> None:
    """Add ``campaign`` to the ``dipc`` subcommands."""
    parser = subparsers.add_parser(
        "campaign", help="run a campaign of scenarios in parallel (resumable) and write the report",
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", type=Path, metavar="FILE", help="campaign TOML file (see validation.campaign)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"results directory (default: {DEFAULT_OUT})")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: one per CPU core)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask distributed scheduler at ADDRESS (e.g. tcp://host:8786)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run_campaign_command)


def run_campaign_command(args: argparse.Namespace) -> int:
    """Handler of ``dipc campaign``; see the module docstring for the exit status."""
    if args.workers is not None and args.workers < 1:
        print("dipc campaign: --workers must be at least 1", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    try:
        campaign = load_campaign(args.file)
    except CampaignError as error:
        print(f"dipc campaign: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    command = ["dipc", "campaign", str(args.file), "--out", str(args.out)]
    command += ["--workers", str(args.workers)] if args.workers else []
    command += ["--scheduler", args.scheduler] if args.scheduler else []
    print(f"campaign {campaign.name}: {len(campaign.scenarios)} scenarios -> {args.out}")
    try:
        run = run_campaign(campaign, args.out, args.workers, args.scheduler, command, progress=not args.no_progress)
    except WorkerStartError as error:
        print(f"dipc campaign: {error}", file=sys.stderr)
        return 1
    counts = ", ".join(f"{count} {verdict}" for verdict, count in sorted(run.verdicts.items()))
    print(f"ran {run.ran}, resumed {run.resumed} already finished; scenarios: {counts}")
    print(f"wrote {run.results_path}")
    if _report(args.out) != 0:
        return 1  # the report command said why
    return 1 if run.failed else 0


def _report(directory: Path) -> int:
    """Run ``dipc report DIRECTORY`` (with its own defaults); return its exit status."""
    parser = argparse.ArgumentParser(prog="dipc")
    register_report(parser.add_subparsers())
    report_args = parser.parse_args(["report", str(directory)])
    return report_args.handler(report_args)
