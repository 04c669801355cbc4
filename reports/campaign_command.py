"""``dipc campaign``: run a campaign file's scenarios in parallel, then write the report.

Each scenario's result is stored as soon as it finishes, so rerunning the same command after
an interruption runs only the unfinished scenarios. Exits 1 when an FMU check failed or a
scenario errored (crashed, hung, could not run), 2 when the campaign file is unusable (every
problem is listed with its location) or the scheduler cannot be reached, 130 on Ctrl-C (saying
how many scenarios are stored, which the same command resumes from), else 0.

Examples
--------
``dipc campaign validation/campaigns/default.toml --out out/campaign``

``dipc campaign my.toml --workers 4``

``dipc campaign my.toml --scheduler tcp://10.0.0.5:8786``
"""
from __future__ import annotations

import argparse
import os
import socket
import sys
from pathlib import Path
from urllib.parse import urlsplit

from fmu import exit_status

from .commands import register as register_report

DEFAULT_OUT = Path("out/campaign")
#: Seconds to wait for a Dask scheduler before saying it cannot be reached.
SCHEDULER_CONNECT_TIMEOUT = 5.0


def register(subparsers) -> None:
    """Add ``campaign`` to the ``dipc`` subcommands."""
    parser = subparsers.add_parser(
        "campaign", help="run a campaign of scenarios in parallel (resumable) and write the report",
        description=_plain(__doc__.split("\nExamples")[0]).replace("dipc campaign: run", "Run", 1),
        epilog="examples:\n" + "\n".join("  " + _plain(line) for line in __doc__.split("--------\n")[1].split("\n\n")),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", type=Path, metavar="FILE",
                        help="campaign TOML file; every key is documented in docs/campaign-file.md")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"results directory (default: {DEFAULT_OUT})")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: one per CPU core)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask distributed scheduler at ADDRESS (e.g. tcp://host:8786)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run_campaign_command)


def _plain(text: str) -> str:
    """Docstring text as help text: without the reST literal markup."""
    return text.replace("``", "").strip()


def run_campaign_command(args: argparse.Namespace) -> int:
    """Handler of ``dipc campaign``; see the module docstring for the exit status."""
    if args.workers is not None and args.workers < 1:
        print("dipc campaign: --workers must be at least 1", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT
    from validation.campaign.dask_pool import ClusterLostError
    from validation.campaign.definition import CampaignError
    from validation.campaign.expansion import load_campaign
    from validation.campaign.local_pool import WorkerStartError
    from validation.campaign.runner import CampaignInterrupted, run_campaign

    try:
        campaign = load_campaign(args.file)
    except CampaignError as error:
        print(f"dipc campaign: {error}", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT
    if args.scheduler:
        problem = scheduler_problem(args.scheduler)
        if problem:
            print(f"dipc campaign: {problem}", file=sys.stderr)
            return exit_status.UNUSABLE_INPUT
        # the Dask client gives up as soon, should the scheduler go away after the probe
        os.environ.setdefault("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", f"{SCHEDULER_CONNECT_TIMEOUT:g}s")
    command = ["dipc", "campaign", str(args.file), "--out", str(args.out)]
    command += ["--workers", str(args.workers)] if args.workers else []
    command += ["--scheduler", args.scheduler] if args.scheduler else []
    print(f"campaign {campaign.name}: {len(campaign.scenarios)} scenarios -> {args.out}")
    try:
        run = run_campaign(campaign, args.out, args.workers, args.scheduler, command, progress=not args.no_progress)
    except CampaignInterrupted as interrupted:
        print(f"dipc campaign: interrupted: {interrupted}", file=sys.stderr)
        return exit_status.INTERRUPTED
    except (WorkerStartError, ClusterLostError) as error:
        print(f"dipc campaign: {error}", file=sys.stderr)
        return exit_status.FAILED
    except OSError as error:  # the scheduler went away (distributed raises OSError subclasses)
        if not args.scheduler:
            raise
        print(f"dipc campaign: lost the scheduler at {args.scheduler}: {error}", file=sys.stderr)
        return exit_status.FAILED
    counts = ", ".join(f"{count} {verdict}" for verdict, count in sorted(run.verdicts.items()))
    print(f"ran {run.ran}, resumed {run.resumed} already finished; scenarios: {counts}")
    print(f"wrote {run.results_path}")
    if _report(args.out) != 0:
        return exit_status.FAILED  # the report command said why
    return exit_status.FAILED if run.failed else exit_status.SUCCESS


def scheduler_problem(address: str, timeout: float = SCHEDULER_CONNECT_TIMEOUT) -> str | None:
    """Why the Dask scheduler at ``address`` (``tcp://host:port``) cannot be used, or None.

    A TCP connection is tried for ``timeout`` seconds: the Dask client would wait 30 s before
    failing with a traceback. Other schemes (``tls://``, ``inproc://``) are left to the client.
    """
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp":
        return None
    host = parts.hostname
    try:
        port = parts.port
    except ValueError:  # not a number, or out of range
        port = None
    if not host or port is None:
        return f"--scheduler {address}: expected tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786"
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return None
    except OSError as error:
        reason = "no answer" if isinstance(error, TimeoutError) else (error.strerror or str(error))
        return (f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({reason}); "
                "is `dask scheduler` running there, and is the port open?")


def _report(directory: Path) -> int:
    """Run ``dipc report DIRECTORY`` (with its own defaults); return its exit status."""
    parser = argparse.ArgumentParser(prog="dipc")
    register_report(parser.add_subparsers())
    report_args = parser.parse_args(["report", str(directory)])
    return report_args.handler(report_args)
