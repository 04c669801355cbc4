"""``dipc build``: compile the Modelica models (and the suite's controller FMUs) into FMUs."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import exit_status
from .errors import CompilationError, CompilerNotFoundError, ModelicaSyntaxError, ModelNotFoundError, UnsupportedModelError

DEFAULT_MODELICA_FOLDER = Path(__file__).resolve().parent.parent / "modelica"

# Later stages add their own FMU builders here (e.g. the controller FMUs of ``cosim``); each is
# called as builder(out_dir, plant_fmus) -> list of paths after the plant FMUs are built.
EXTRA_BUILDERS: list = []


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``build`` to the ``dipc`` command."""
    parser = subparsers.add_parser("build", help="compile the Modelica models into FMI 2.0 and 3.0 FMUs")
    parser.add_argument("--out", type=Path, default=Path("build/fmus"), help="output folder (default: build/fmus)")
    parser.add_argument("--modelica", type=Path, default=DEFAULT_MODELICA_FOLDER,
                        help="folder of the Modelica package (default: the suite's modelica/)")
    parser.add_argument("--model", action="append", help="build only this model (repeatable)")
    parser.add_argument("--force", action="store_true", help="rebuild even when nothing changed")
    parser.set_defaults(handler=run_build)


def run_build(args: argparse.Namespace) -> int:
    """Build the FMUs; print one line per FMU; exit 2 for an unusable model, 1 when the C
    compiler is missing or fails, each with a specific message."""
    from .build import build_package  # pymoca and CasADi load only for this command

    try:
        built = build_package(args.modelica, args.out, args.model, args.force)
    except (ModelicaSyntaxError, ModelNotFoundError, UnsupportedModelError, FileNotFoundError) as error:
        print(f"dipc build: {error}", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT
    except (CompilerNotFoundError, CompilationError) as error:
        print(f"dipc build: {error}", file=sys.stderr)
        return exit_status.FAILED
    for fmu in built:
        print(f"{'built  ' if fmu.rebuilt else 'current'} {fmu.path}")
    for builder in EXTRA_BUILDERS:
        for path in builder(args.out, built):
            print(f"built   {path}")
    return 0
