"""The ``dipc`` command: one subcommand per stage module.

The command line is the last stage of the pipeline, so it may see all earlier ones. Each stage
owns its subcommands in its ``commands.py`` (a ``register(subparsers)`` function); this module
only assembles them. Every subcommand exits 0 on success and 1 on failure (2 for unusable input,
where the command documents it).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from cosim.instance import pythonfmu_loaded

STAGE_COMMAND_MODULES = (
    "fmu.commands", "cosim.commands", "validation.commands", "reports.commands", "reports.campaign_command",
    "reports.equivalence_command",
)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``dipc`` argument parser with every stage's subcommands."""
    parser = argparse.ArgumentParser(prog="dipc", description=__doc__.splitlines()[0])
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


def main(argv: list[str] | None = None) -> int:
    """Run ``dipc`` with ``argv`` and return the exit status."""
    args = build_parser().parse_args(argv)
    try:
        status = int(args.handler(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        status = 130
    if argv is None and pythonfmu_loaded():
        # Run as the ``dipc`` program: end without C-level exit handlers, which a loaded PythonFMU
        # binary turns into a crash at exit (see cosim.instance.pythonfmu_loaded).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


if __name__ == "__main__":
    sys.exit(main())
