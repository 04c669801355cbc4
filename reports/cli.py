"""The ``dipc`` command: one subcommand per stage module.

The command line is the last stage of the pipeline, so it may see all earlier ones. Each stage
owns its subcommands in its ``commands.py`` (a ``register(subparsers)`` function); this module
only assembles them. A command module loads only argparse-level modules when imported; its
handler imports what the command uses, so ``dipc --help`` and each command start fast.

Every subcommand keeps one exit-status contract (:mod:`fmu.exit_status`, tabled in README.md):
0 success, 1 a check or the run failed, 2 unusable input or usage, 130 interrupted. No traceback
reaches the user: an internal error prints one line and the path of a log holding the traceback
(:func:`reports.isolation.report_internal_error`). Subcommands that run FMUs (their parsers set
``runs_fmus``) run in a child process (:mod:`reports.isolation`).
"""
from __future__ import annotations

import argparse
import difflib
import importlib
import os
import sys

from fmu import exit_status
from reports.isolation import report_internal_error, run_isolated

STAGE_COMMAND_MODULES = (
    "fmu.commands", "cosim.commands", "validation.commands", "reports.commands", "reports.campaign_command",
    "reports.equivalence_command",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``dipc`` argument parser with every stage's subcommands."""
    parser = argparse.ArgumentParser(prog="dipc", description="dipc-suite: Modelica -> FMU -> co-simulation -> "
                                     "validation -> report, for a cart carrying a double pendulum.",
                                     epilog="exit status: 0 success, 1 a check or the run failed, "
                                            "2 unusable input or usage, 130 interrupted")
    parser.add_argument("--time-limit", type=float, metavar="S",
                        help="seconds a command that runs FMUs may take; then it is stopped (exit 1)")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in STAGE_COMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name != module_name:
                raise
            continue  # a stage without commands
        module.register(subparsers)
    return parser


def unknown_options_message(subparser: argparse.ArgumentParser, unknown: list[str]) -> str:
    """What a subcommand says of the arguments it does not know: each option with the closest of
    its own options ("unknown option --plnt (did you mean --plant?)"), then any stray values."""
    known = [option for action in subparser._actions for option in action.option_strings]
    parts = []
    for argument in unknown:
        if not argument.startswith("-"):
            continue
        name = argument.split("=", 1)[0]
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
        parts.append(f"unknown option {name}" + (f" (did you mean {close[0]}?)" if close else ""))
    values = [argument for argument in unknown if not argument.startswith("-")]
    if values:
        parts.append(f"unexpected arguments: {' '.join(values)}")
    return "; ".join(parts)


def _subparser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """The parser of subcommand ``command``."""
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return subparsers.choices[command]


def main(argv: list[str] | None = None) -> int:
    """Run ``dipc`` with ``argv`` and return the exit status."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the subcommand's usage and its own closest option, not the top-level usage
        _subparser(parser, args.command).error(unknown_options_message(_subparser(parser, args.command), unknown))
    if args.time_limit is not None and args.time_limit <= 0:
        parser.error(f"--time-limit must be positive, got {args.time_limit:g}")
    if args.time_limit is not None and not getattr(args, "runs_fmus", False):
        hint = "; a campaign's scenarios take the time_limit of the campaign file" if args.command == "campaign" else ""
        parser.error(f"--time-limit applies to the commands that run FMUs, not to {args.command}{hint}")
    try:
        if getattr(args, "runs_fmus", False):
            # FMU code is native: a crash or a hang in it must not take the command down.
            status = run_isolated(args.command, args.handler, args, args.time_limit)
        else:
            status = int(args.handler(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        status = exit_status.INTERRUPTED
    except Exception:  # a bug of the suite, not a verdict: one line here, the traceback in a log
        status = report_internal_error(args.command)
    if argv is None and _pythonfmu_loaded():
        # Run as the ``dipc`` program: end without C-level exit handlers, which a loaded PythonFMU
        # binary turns into a crash at exit (see cosim.instance.pythonfmu_loaded).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


def _pythonfmu_loaded() -> bool:
    instance_module = sys.modules.get("cosim.instance")  # not imported: only a command that ran FMUs has it
    return instance_module is not None and instance_module.pythonfmu_loaded()


if __name__ == "__main__":
    sys.exit(main())
