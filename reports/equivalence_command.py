"""``dipc equiv A B`` and ``dipc reference FMU``: model equivalence as a CI gate.

``dipc equiv A B`` compares any two models, each an FMU (FMI 2 or 3, Model Exchange or
Co-Simulation), a reference result set written by ``dipc reference``, or a reference result in
the MSL / MAP-LIB layout (a folder with Example.csv[.gz] and comparisonSignals.txt). First the
interface (variables on one side only; changed causality, variability, type, unit, min, max;
changed start values of parameters and states): a difference there alone makes the verdict "not
equivalent" unless --interface-only-warn. Then the behaviour on the same scenarios (derived from
A's model description: the DefaultExperiment, a step and a chirp on each real input, each
parameter +-1 %; or the DIPC plant's set, --scenarios dipc, chosen by itself for the suite's
plants and their reference sets), and the linearisation invariants (eigenvalues, Markov
parameters, transfer-function values) at the start and the end of the default experiment. It
prints what differs and by how much, and writes JUnit XML. Exit status: 0 equivalent, 1 not
equivalent, 2 unusable input.

Tolerances: a trajectory of B agrees with A's when it stays inside the tube around A's, of
half-height max(REL * the range of A's signal, ABS_FLOOR * max(1, max |A's signal|)) (--rel,
--abs-floor; a reference result set carries the tube it was written with); against an
MSL-layout result csv-compare's tube (2e-3 of the ranges of time and signal). The linearisation
invariants agree within a relative difference of {invariant_rtol:g}: eigenvalues and
transfer-function values relative to max(1, |value|), each Markov parameter C A^k B relative
to max(1, its largest entry).

Examples
--------
dipc reference build/fmus/fmi2/InvertedDoublePendulum.fmu --out validation/golden/InvertedDoublePendulum
dipc equiv validation/golden/InvertedDoublePendulum build/fmus/fmi2/InvertedDoublePendulum.fmu
dipc equiv VanDerPol-old.fmu VanDerPol.fmu --plots out/equiv-plots
dipc equiv msl-reference-results/Modelica.Blocks.Examples.Filter Filter.fmu
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmu import exit_status
from validation.conventions import EQUIVALENCE_INVARIANT_RTOL, EQUIVALENCE_TUBE_ABS_FLOOR, EQUIVALENCE_TUBE_REL

EXIT_EQUIVALENT, EXIT_DIFFERENT, EXIT_UNUSABLE_INPUT = exit_status.SUCCESS, exit_status.FAILED, exit_status.UNUSABLE_INPUT
#: Differing signals listed before "... and N more" (all are in the JUnit file).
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
    from validation.model_equivalence import ModelEquivalenceError

    return (FmuFileError, EquivalenceInputError, ModelEquivalenceError, NameMapError, FileNotFoundError,
            FmuSetupError, LinearisationError)


SCENARIO_CHOICES = ("auto", "derived", "dipc")
SCENARIOS_HELP = ("which scenarios: a scenario FILE.toml of your own ([[scenarios]] groups in the campaign "
                  "syntax, docs/campaign-file.md, in the model's names: stop_time, step_size, parameters, "
                  "initial, inputs, step_input, cases), 'derived' from A's model description (DefaultExperiment, a step and a chirp "
                  "on each real input, each parameter +-1 %%), 'dipc' the DIPC plant's validation set with its "
                  "name map, or 'auto' (default): derived when a side is another model (an FMU without every "
                  "state of the DIPC plant, a reference set of any model, an MSL-layout result) and no name "
                  "map is given, dipc otherwise")


def register(subparsers) -> None:
    """Add ``equiv`` and ``reference`` to the ``dipc`` subcommands."""
    equiv = subparsers.add_parser("equiv", help="is B still the same system as A? (exit 0 yes, 1 no, 2 unusable)",
                                  description=DESCRIPTION, epilog="examples:\n" + "".join(f"  {line}\n" for line in __doc__.split("--------\n")[1].splitlines()),
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    equiv.add_argument("first", type=Path, metavar="A",
                       help="reference side: FMU, reference result set or MSL-layout result folder")
    equiv.add_argument("second", type=Path, metavar="B",
                       help="side under test: FMU, reference result set or MSL-layout result folder")
    equiv.add_argument("--scenarios", default="auto", metavar="{auto,derived,dipc,FILE}", help=SCENARIOS_HELP)
    equiv.add_argument("--interface-only-warn", action="store_true",
                       help="an interface difference alone is a warning (exit 0 when the behaviour and "
                            "linearisation agree), not a failure")
    equiv.add_argument("--plots", type=Path, metavar="DIR",
                       help="write a small PNG of each signal leaving its tube (B against A's tube) into DIR")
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
                                      description="Write a reference result set of any FMU (trajectories as CSV, "
                                                  "interface, metadata, tube, linearisation invariants) to commit "
                                                  "as a golden record for `dipc equiv`. An existing set is kept "
                                                  "unless --force. Exit status: 0 written, 1 failed, 2 unusable "
                                                  "input (or a set already there).")
    reference.add_argument("fmu", type=Path, metavar="FMU", help="FMU (FMI 2.0 or 3.0)")
    reference.add_argument("--out", type=Path, required=True, help="folder of the reference result set")
    reference.add_argument("--scenarios", default="auto", metavar="{auto,derived,dipc,FILE}", help=SCENARIOS_HELP)
    reference.add_argument("--force", action="store_true", help="overwrite a reference result set already in --out")
    reference.add_argument("--name-map", type=Path, help="TOML name map for an FMU whose names differ")
    reference.set_defaults(handler=run_reference, runs_fmus=True)


def _name_map(path: Path | None):
    if path is None:
        return None
    from validation.namemap import load_plant_name_map  # imports the truth (sympy): only when asked

    return load_plant_name_map(path)


def _is_other_model(path: Path) -> bool:
    """Whether ``path`` is positively not the DIPC plant's: an FMU without every state of the
    plant, a reference result set of any model, or an MSL-layout result. Anything unreadable
    says nothing here (the loader reports it)."""
    import json

    from fmu.archive import FmuFileError, check_fmu
    from validation.conventions import STATE_NAMES  # not validation.truth: its sympy costs 0.7 s here
    from validation.model_equivalence import MODEL_REFERENCE_FORMAT, REFERENCE_FILE, is_msl_result

    if path.is_dir():
        if is_msl_result(path):
            return True
        try:
            return json.loads((path / REFERENCE_FILE).read_text()).get("format") == MODEL_REFERENCE_FORMAT
        except (OSError, ValueError, AttributeError):
            return False
    try:
        names = {variable.name for variable in check_fmu(path).modelVariables}
    except (FmuFileError, OSError):
        return False
    return not set(STATE_NAMES) <= names


def _scenario_mode(choice: str, paths: list[Path], name_map) -> str:
    """``"dipc"``, ``"derived"`` or ``"file"`` for ``--scenarios choice`` (see :data:`SCENARIOS_HELP`)."""
    if choice not in SCENARIO_CHOICES:
        return "file"
    if choice != "auto":
        return choice
    return "derived" if name_map is None and any(_is_other_model(path) for path in paths) else "dipc"


def equivalence_report(records, notes=()) -> str:
    """The verdict and the notes on what was not compared, then the interface differences, the
    trajectory differences (largest against its tube first, with the time it leaves the tube)
    and one line per kind of linearisation invariant."""
    from validation.records import Verdict

    differing = [r for r in records if r.verdict is not Verdict.PASS]
    lines = [f"EQUIVALENT: all {len(records)} checks agree" if not differing
             else f"NOT EQUIVALENT: {len(differing)} of {len(records)} checks differ"]
    lines += [f"note: {note}" for note in notes]
    for record in (r for r in differing if r.stage == "equivalence:configuration"):
        lines.append(f"  {record.message}")
    interface = [r for r in differing if r.stage == "equivalence:interface"]
    if interface:
        lines.append("interface:")
        lines += [f"  {record.message}" for record in interface]
    trajectories = [r for r in differing if r.stage == "equivalence:trajectory"]
    if trajectories:
        # per signal its worst scenario (where it leaves the tube first there), worst signal first
        by_signal: dict = {}
        for record in sorted(trajectories, key=_tube_ratio, reverse=True):
            by_signal.setdefault(record.element, []).append(record)
        lines.append("trajectories (largest deviation against its tube first):")
        for records_of_signal in list(by_signal.values())[:TRAJECTORY_LINES]:
            others = len(records_of_signal) - 1
            also = f" (and in {others} other scenario{'s' if others > 1 else ''})" if others else ""
            lines.append(f"  {_trajectory_line(records_of_signal[0])}{also}")
        if len(by_signal) > TRAJECTORY_LINES:
            lines.append(f"  ... and {len(by_signal) - TRAJECTORY_LINES} more signals (see the JUnit file)")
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
        point = f"[{worst.scenario}] " if worst.scenario else ""
        lines.append(f"  {title}: {len(failing)} of {len(of_kind)} differ; largest: {point}{worst.message}")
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
    if ratio == float("inf") or record.extra.get("csv_compare"):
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


def _tube_option(args: argparse.Namespace, base):
    """The tube of --rel and --abs-floor over ``base`` (the stored side's or the default), or None."""
    from validation.tubes import TubeTolerance

    if args.rel is None and args.abs_floor is None:
        return None
    return TubeTolerance(rel=args.rel if args.rel is not None else base.rel,
                         abs_floor=args.abs_floor if args.abs_floor is not None else base.abs_floor)


def _dipc_comparison(args: argparse.Namespace, name_map, failing: list):
    """Records and notes of the DIPC comparison, led by the interface when both sides know theirs."""
    from validation.equivalence import DEFAULT_TUBE, compare_sides, load_side, recorded_interface
    from validation.interface import compare_interfaces

    first, second = load_side(args.first, name_map), load_side(args.second, name_map)
    records, notes = [], []
    interfaces = [recorded_interface(args.first), recorded_interface(args.second)]
    if None in interfaces:
        without = args.first if interfaces[0] is None else args.second
        notes.append(f"{without}: a reference set written before interfaces were recorded: interface not "
                     "compared (rewrite it with dipc reference --force to record it)")
    else:
        records += compare_interfaces(*interfaces)
    records += compare_sides(first, second, _tube_option(args, first.tube or DEFAULT_TUBE), failing=failing)
    return records, notes


def _scenario_file(args: argparse.Namespace):
    """The scenarios of ``--scenarios FILE``, or None for the derived ones."""
    from validation.scenario_file import load_scenario_file

    return load_scenario_file(args.scenarios) if args.scenarios not in SCENARIO_CHOICES else None


def _model_comparison(args: argparse.Namespace, failing: list):
    """Records and notes of the comparison of any two models."""
    from validation.model_equivalence import DEFAULT_TUBE, compare_models, load_model_side

    first, second = load_model_side(args.first), load_model_side(args.second)
    comparison = compare_models(first, second, _scenario_file(args), _tube_option(args, first.tube or DEFAULT_TUBE))
    failing += comparison.failing
    return comparison.records, comparison.notes


def run_equiv(args: argparse.Namespace) -> int:
    """Compare ``args.first`` and ``args.second``; print the diff; write JUnit XML (and plots)."""
    from fmu.files import write_atomically
    from validation.records import Verdict

    from .equivalence_plots import write_failing_plots
    from .junit import junit_xml

    failing: list = []
    try:
        name_map = _name_map(args.name_map)
        if _scenario_mode(args.scenarios, [args.first, args.second], name_map) == "dipc":
            records, notes = _dipc_comparison(args, name_map, failing)
        else:
            records, notes = _model_comparison(args, failing)
    except _unusable_input_errors() as error:
        print(f"dipc equiv: unusable input: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    try:
        args.junit.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(args.junit, junit_xml(records, {}))  # the records name no FMU: one suite
        plots = write_failing_plots(failing, args.plots) if args.plots is not None else []
    except OSError as error:
        print(f"dipc equiv: cannot write the JUnit file or plots ({args.junit}, {args.plots}): {error}",
              file=sys.stderr)
        return exit_status.FAILED
    print(equivalence_report(records, notes))
    print(f"JUnit XML: {args.junit}")
    if args.plots is not None:
        print(f"plots of {len(plots)} signal(s) leaving their tube: {args.plots}")
    differing = {r.stage for r in records if r.verdict is not Verdict.PASS}
    if differing == {"equivalence:interface"} and args.interface_only_warn:
        print("warning: only the interface differs (--interface-only-warn): exit status 0")
        return EXIT_EQUIVALENT
    return EXIT_DIFFERENT if differing else EXIT_EQUIVALENT


def run_reference(args: argparse.Namespace) -> int:
    """Write the reference result set of ``args.fmu`` to ``args.out`` (never over one without --force)."""
    from validation.equivalence import REFERENCE_FILE, write_reference
    from validation.model_equivalence import write_model_reference

    existing = args.out / REFERENCE_FILE
    if existing.exists() and not args.force:
        print(f"dipc reference: {args.out} already holds a reference result set ({existing}); "
              "pass --force to overwrite it", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    try:
        name_map = _name_map(args.name_map)
        if _scenario_mode(args.scenarios, [args.fmu], name_map) == "dipc":
            manifest = write_reference(args.fmu, args.out, name_map=name_map)
        else:
            manifest = write_model_reference(args.fmu, args.out, _scenario_file(args))
    except _unusable_input_errors() as error:
        print(f"dipc reference: unusable input: {error}", file=sys.stderr)
        return EXIT_UNUSABLE_INPUT
    except OSError as error:  # the folder cannot be made or written
        print(f"dipc reference: cannot write the reference result set into {args.out}: {error}", file=sys.stderr)
        return exit_status.FAILED
    print(f"reference result set written: {manifest}")
    return exit_status.SUCCESS
