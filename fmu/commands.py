"""``dipc build``: compile the Modelica models (and the suite's controller FMUs) into FMUs."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import exit_status
from .errors import CompilationError, CompilerNotFoundError, ModelicaSyntaxError, ModelNotFoundError, UnsupportedModelError

DEFAULT_MODELICA_FOLDER = Path(__file__).resolve().parent.parent / "modelica"

# Later stages add their own FMU builders here (e.g. the controller FMUs of ``cosim``); each is
# called as builder(out_dir, built_fmus) -> list of paths after the models' FMUs are built, with
# the BuiltFmu of every model built or current, and decides from those whether it has work.
EXTRA_BUILDERS: list = []


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``build`` to the ``dipc`` command."""
    parser = subparsers.add_parser(
        "build", help="compile the Modelica models into FMI 2.0 and 3.0 FMUs",
        description="Build the named models (--model), else the models with an experiment annotation, else "
                    "every non-partial model of the package; a model that fails is reported and the others are "
                    "still built (exit 1 if any failed).")
    parser.add_argument("--out", type=Path, default=Path("build/fmus"), help="output folder (default: build/fmus)")
    parser.add_argument("--modelica", type=Path, default=DEFAULT_MODELICA_FOLDER,
                        help="folder of the Modelica package (default: the suite's modelica/)")
    parser.add_argument("--model", action="append", metavar="NAME",
                        help="build this model; a short name is enough when it is unique (repeatable)")
    parser.add_argument("--library", action="append", type=Path, default=[], metavar="DIR",
                        help="folder of a package the models use, or a folder of packages, like a MODELICAPATH "
                             "entry (repeatable)")
    parser.add_argument("--force", action="store_true", help="rebuild even when nothing changed")
    parser.add_argument("--front-end", choices=("pymoca", "rumoca"), default="pymoca",
                        help="Modelica front end: pymoca (default, being retired) or rumoca (the Modelica Standard "
                             "Library; events not yet translated)")
    parser.set_defaults(handler=run_build)


def run_build(args: argparse.Namespace) -> int:
    """Build the FMUs; print one line per FMU and one per failed model. Exit 2 for input no
    model can be built from (a file that does not parse, an unknown model name), 1 when a model
    failed (the others are still built), 0 when every requested model built."""
    from .build import build_models  # pymoca and CasADi load only for this command

    try:
        report = build_models(args.modelica, args.out, args.model, args.force, args.library, args.front_end)
    except (ModelicaSyntaxError, ModelNotFoundError, UnsupportedModelError, FileNotFoundError) as error:
        print(f"dipc build: {error}", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT
    except (CompilerNotFoundError, CompilationError) as error:
        print(f"dipc build: {error}", file=sys.stderr)
        return exit_status.FAILED
    for fmu in report.built:
        print(f"{'built  ' if fmu.rebuilt else 'current'} {fmu.path}")
    for failure in report.failures:
        message = str(failure.error)
        named = message if failure.model_name in message else f"{failure.model_name}: {message}"
        print(f"dipc build: {named}", file=sys.stderr)
    if report.failures:
        requested = len(report.failures) + len({b.model_name for b in report.built})
        print(f"dipc build: {len(report.failures)} of {requested} models failed: "
              f"{', '.join(f.model_name for f in report.failures)}", file=sys.stderr)
    for builder in EXTRA_BUILDERS:
        try:
            paths = builder(args.out, report.built)
        except Exception as error:  # a later stage's builder: its failure is reported, never a traceback
            print(f"dipc build: {getattr(builder, '__module__', 'extra builder')}: {error}", file=sys.stderr)
            return exit_status.FAILED
        for path in paths:
            print(f"built   {path}")
    return exit_status.FAILED if report.failures else exit_status.SUCCESS
