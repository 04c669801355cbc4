"""``dipc simulate``: close the loop around a plant FMU with a controller FMU, one scenario.

Every output and every continuous state of every component is recorded (``--record`` narrows
that); after the run the command prints a summary (final states, peak input magnitudes, whether
the states settled, wall time, where the result went) and, with ``--plot``, draws the states and inputs. Exit status: 0
the result was written; 1 the run failed (an FMU call, a divergence, the model failing at its
parameters: the trajectory up to the failure is written all the same), or with
``--expect-settled`` the states did not settle; 2 a system or scenario that cannot be simulated
as given (before anything runs: the FMU files, every --set name, type and range, every
component connected).

Examples
--------
dipc simulate --plant build/fmus/fmi2/InvertedDoublePendulum.fmu --controller build/fmus/controllers/LqrController.fmu --set plant.theta1=0.1 --plot out/lqr.png

dipc simulate --system system.ssp --stop 5 --out out/run.parquet
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from fmu import exit_status

# config and errors load nothing heavy; the master (numpy, fmpy) loads in the handler, pandas never
from .config import (Component, Connection, CouplingOrder, Disturbance, DisturbanceKind, Interface, Saturation,
                     Scenario, SensorNoise, SystemConfig, split_signal)
from .errors import CosimConfigError, DivergenceError, FmuCallError

PLANT, CONTROLLER = "plant", "controller"
DEFAULT_RESULT = Path("out/simulate/result.csv")


def _build_controllers(out_dir: Path, plant_fmus) -> list[Path]:
    """``dipc build``'s hook for the controller FMUs (pythonfmu loads only when building); those
    of the DIPC plants among ``plant_fmus``, none for another Modelica package."""
    from .controllers import build_for_dipc_build, dipc_plants_among

    if not dipc_plants_among(plant_fmus):
        print("dipc build: the suite's controller FMUs are not built: no DIPC plant among the built models",
              file=sys.stderr)
        return []
    return build_for_dipc_build(out_dir, plant_fmus)


def register(subparsers) -> None:
    """Add ``simulate`` to the ``dipc`` subcommands, and the controller FMUs to ``dipc build``
    (through the build stage's hook: ``fmu`` must not import ``cosim``)."""
    from fmu import commands as build_commands

    if _build_controllers not in build_commands.EXTRA_BUILDERS:
        build_commands.EXTRA_BUILDERS.append(_build_controllers)
    parser = subparsers.add_parser(
        "simulate", help="co-simulate a plant FMU with a controller FMU",
        description=__doc__.split("\nExamples")[0].replace("``", "").replace("dipc simulate: close", "Close", 1),
        epilog="examples:\n" + "\n".join("  " + line for line in __doc__.split("--------\n")[1].split("\n\n")),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_argument_group("system (either --plant and --controller, or --system)")
    source.add_argument("--plant", type=Path, help="plant FMU (component 'plant')")
    source.add_argument("--controller", type=Path, help="controller FMU (component 'controller')")
    source.add_argument("--system", type=Path, help="read the system from an .ssp or .ssd file instead")
    source.add_argument("--map", action="append", default=[], metavar="COMPONENT=FILE",
                        help="name map TOML of a component's FMU, e.g. controller=names.toml (repeatable; "
                             "default: the FMU's own names)")
    source.add_argument("--connect", action="append", default=[], metavar="SOURCE=TARGET",
                        help="explicit connection, e.g. plant.x=controller.pos (repeatable; default: every input "
                             "connected to the output of the same name)")
    source.add_argument("--plant-interface", choices=[i.value for i in Interface],
                        help="drive the plant through co-simulation (cs) or model exchange (me) "
                             "(default: cs when the FMU has it, else me)")
    parser.add_argument("--set", action="append", default=[], metavar="COMPONENT.VAR=VALUE",
                        help="parameter or start value, e.g. plant.theta1=0.1 or controller.x_ref=1 (repeatable; "
                             "default: the FMU's start values); outputs the FMU computes, constants, calculated "
                             "parameters and values outside min/max are refused")
    run = parser.add_argument_group("scenario")
    run.add_argument("--stop", type=float, help="stop time [s] (default: the system's, else 10)")
    run.add_argument("--step", type=float, help="communication step [s] (default: the system's, else 1e-3)")
    run.add_argument("--order", choices=[o.value for o in CouplingOrder], default=None,
                     help="coupling: gauss-seidel steps the components in turn (controller, then plant, each "
                          "seeing the other's new outputs), jacobi all at once on the previous outputs "
                          "(default: the system's, else gauss-seidel)")
    run.add_argument("--disturbance", action="append", default=[], metavar="SIGNAL:KIND:TIME:MAGNITUDE",
                     help="additive input disturbance, e.g. plant.F:impulse:1.0:0.5 (N·s) or plant.F:step:2:1 (N) "
                          "(repeatable; default: none)")
    run.add_argument("--noise", action="append", default=[], metavar="SIGNAL=STD",
                     help="sensor noise standard deviation, e.g. plant.theta1=1e-3 (repeatable; default: none)")
    run.add_argument("--seed", type=int, default=None, help="noise seed (default: the system's, else 0)")
    run.add_argument("--saturation", action="append", default=[], metavar="SIGNAL=LOWER:UPPER",
                     help="input limits, e.g. plant.F=-20:20 (repeatable; default: none)")
    run.add_argument("--delay", action="append", default=[], metavar="SIGNAL",
                     help="input receiving its value one step late, e.g. plant.F (repeatable; default: none)")
    run.add_argument("--record", action="append", default=[], metavar="SIGNAL",
                     help="output or state to record, e.g. plant.totalEnergy (repeatable; default: every output and "
                          "every state of every component; given, only these and the connected ones)")
    checks = parser.add_argument_group("checks")
    checks.add_argument("--expect-settled", action="store_true",
                        help="fail (exit 1) when the states did not settle, e.g. the pendulum fell (default: the "
                             "summary says 'settled: no' and the exit status is 0)")
    checks.add_argument("--allow-unconnected", action="store_true",
                        help="run, with a warning, a system of which a component's inputs are all unconnected or "
                             "whose outputs drive nothing (default: refused)")
    output = parser.add_argument_group("output")
    output.add_argument("--out", type=Path, default=DEFAULT_RESULT,
                        help=f"result file, .csv or .parquet (default: {DEFAULT_RESULT})")
    output.add_argument("--plot", type=Path, metavar="FILE",
                        help="also plot the states and inputs against time, as .png, .svg or .pdf (default: no plot)")
    output.add_argument("--write-ssp", type=Path, metavar="FILE",
                        help="also write the whole configured scenario as .ssp (default: none)")
    parser.set_defaults(handler=run_simulate, runs_fmus=True)


def _pair(entry: str, option: str, form: str = "NAME=VALUE") -> tuple[str, str]:
    """The two sides of one ``NAME=VALUE`` entry of ``option``, both non-empty."""
    name, equals, value = entry.partition("=")
    if not equals or not name or not value:
        raise CosimConfigError(f"{option} {entry!r}: expected {form}")
    return name, value


def _assignments(entries: list[str], option: str) -> dict[str, str]:
    """``component.variable=VALUE`` entries of a repeatable option, by signal."""
    parsed = {}
    for entry in entries:
        name, value = _pair(entry, option)
        split_signal(name)
        parsed[name] = value
    return parsed


def _float(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise CosimConfigError(f"{what}: {text!r} is not a number") from None


def build_system(args: argparse.Namespace, fmu_directory: Path) -> tuple[SystemConfig, Callable[..., Scenario]]:
    """The system of the command line, and what makes a scenario on the time grid it declares
    (``--system``: the SSP's, see :meth:`cosim.ssp.SspSystem.scenario`; else the defaults)."""
    from .name_map import load_name_map
    from .ssp import read_ssp

    settings = {name: _float(value, f"--set {name}") for name, value in _assignments(args.set, "--set").items()}
    if args.system is not None:
        if args.plant or args.controller:
            raise CosimConfigError("give either --system or --plant/--controller, not both")
        ssp_system = read_ssp(args.system, fmu_directory)
        system, scenario_on_grid = ssp_system.system, ssp_system.scenario
    else:
        if args.plant is None or args.controller is None:
            raise CosimConfigError("--plant and --controller are both required (or --system)")
        system = SystemConfig((Component(CONTROLLER, args.controller), Component(PLANT, args.plant)))
        scenario_on_grid = Scenario
    map_files = dict(_pair(entry, "--map", "COMPONENT=FILE, e.g. controller=names.toml") for entry in args.map)
    name_maps = {component: load_name_map(path) for component, path in map_files.items()}
    components = []
    for component in system.components:
        start_values, aliases = dict(component.start_values), dict(component.aliases)
        if component.name in name_maps:
            start_values.update(name_maps[component.name].start_values)
            aliases.update(name_maps[component.name].aliases)
        start_values.update({split_signal(k)[1]: v for k, v in settings.items() if split_signal(k)[0] == component.name})
        interface = args.plant_interface if component.name == PLANT and args.plant_interface else component.interface
        components.append(Component(component.name, component.path, interface, start_values, aliases))
    names = {c.name for c in components}
    for option, named in (("--set", {split_signal(k)[0] for k in settings}), ("--map", set(name_maps))):
        if named - names:
            raise CosimConfigError(f"{option} names unknown components {sorted(named - names)}; "
                                   f"the system has {sorted(names)}")
    # a list, not a mapping: one output may feed several inputs
    connections = tuple(Connection(*_pair(entry, "--connect", "SOURCE=TARGET, e.g. plant.x=controller.x"))
                        for entry in args.connect) or system.connections
    return SystemConfig(tuple(components), connections), scenario_on_grid


def build_scenario(args: argparse.Namespace, scenario_on_grid: Callable[..., Scenario]) -> Scenario:
    """The scenario of the command line: the system's (its time grid and, from an SSP file
    written by ``--write-ssp``, its modifiers), with the options' grid, order and seed
    replacing the system's and their modifiers added to it."""
    disturbances = []
    for entry in args.disturbance:
        parts = entry.split(":")
        if len(parts) != 4:
            raise CosimConfigError(f"--disturbance {entry!r}: expected SIGNAL:KIND:TIME:MAGNITUDE")
        signal, kind, time, magnitude = parts
        if kind not in {k.value for k in DisturbanceKind}:
            raise CosimConfigError(f"--disturbance {entry!r}: kind must be step or impulse")
        disturbances.append(Disturbance(signal, _float(time, "--disturbance time"),
                                        _float(magnitude, "--disturbance magnitude"), DisturbanceKind(kind)))
    saturations = []
    for signal, limits in _assignments(args.saturation, "--saturation").items():
        lower, colon, upper = limits.partition(":")
        if not colon:
            raise CosimConfigError(f"--saturation {signal}={limits}: expected LOWER:UPPER")
        saturations.append(Saturation(signal, _float(lower, "--saturation"), _float(upper, "--saturation")))
    noise = {k: _float(v, "--noise") for k, v in _assignments(args.noise, "--noise").items()}
    grid = {name: value for name, value in (("stop_time", args.stop), ("step_size", args.step)) if value is not None}
    base = scenario_on_grid(**grid)
    if noise or args.seed is not None:
        declared = base.noise or SensorNoise({}, 0)
        base = replace(base, noise=SensorNoise({**declared.standard_deviations, **noise},
                                               declared.seed if args.seed is None else args.seed))
    return replace(base, order=CouplingOrder(args.order) if args.order else base.order,
                   disturbances=base.disturbances + tuple(disturbances), saturations=base.saturations + tuple(saturations),
                   delayed_inputs=base.delayed_inputs + tuple(args.delay),
                   extra_outputs=base.extra_outputs + tuple(args.record))


def every_output_and_state(system: SystemConfig) -> tuple[str, ...]:
    """Every real output and every continuous state of every component, as signals: what
    ``dipc simulate`` records by default (a state need not be an output, e.g. a motor current)."""
    from fmu.archive import check_fmu

    from .instance import REAL_TYPES, continuous_state_names

    signals = []
    for component in system.components:
        description = check_fmu(component.path)
        states = continuous_state_names(description)
        signals += [f"{component.name}.{variable.name}" for variable in description.modelVariables
                    if (variable.causality == "output" or variable.name in states) and variable.type in REAL_TYPES]
    return tuple(signals)


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``dipc simulate``; see the module docstring for the exit status."""
    from fmu.archive import FmuFileError

    from .master import CoSimulation, write_result
    from .name_map import NameMapError
    from .run_summary import PLOT_FORMATS, plot_run, run_signals, settled, summary_lines
    from .ssp import write_ssp
    from .system_checks import design_warnings, start_value_problems, unconnected_components, undriving_controller

    def refuse(*messages: str) -> int:
        for message in messages:
            print(f"dipc simulate: {message}", file=sys.stderr)
        return exit_status.UNUSABLE_INPUT

    def fail(error: Exception) -> int:
        print(f"dipc simulate: {error}", file=sys.stderr)
        return exit_status.FAILED

    if args.out.suffix not in (".csv", ".parquet", ".pq"):
        return refuse(f"--out {args.out}: the suffix must be .csv or .parquet")
    if args.plot is not None and args.plot.suffix.lower() not in PLOT_FORMATS:
        return refuse(f"--plot {args.plot}: the suffix must be one of {', '.join(PLOT_FORMATS)}")
    with tempfile.TemporaryDirectory(prefix="dipc-simulate-") as fmu_directory:
        try:
            system, scenario_on_grid = build_system(args, Path(fmu_directory))
            problems = start_value_problems(system)  # first: a gain design runs the plant at these values
            if problems:
                return refuse(*problems)
            from .controllers.native import with_designed_gains

            try:
                system = with_designed_gains(system, PLANT)  # a native controller's gains not given
            except FmuCallError as error:  # the plant fails at its parameters (l2 = 0): a model failure
                return fail(error)
            except ValueError as error:  # the design refuses its tuning (a negative weight, an unstable pole)
                return refuse(f"the native controller's gain cannot be designed: {error}")
            scenario = build_scenario(args, scenario_on_grid)
            if not scenario.extra_outputs:
                scenario = replace(scenario, extra_outputs=every_output_and_state(system))
            cosimulation = CoSimulation(system, scenario)
        except (CosimConfigError, FmuFileError, NameMapError, FileNotFoundError) as error:
            return refuse(str(error))
        with cosimulation:
            unconnected = unconnected_components(cosimulation) + undriving_controller(cosimulation, CONTROLLER)
            if unconnected and not args.allow_unconnected:
                return refuse(*unconnected, "(--allow-unconnected runs it all the same)")
            for warning in (unconnected if args.allow_unconnected else []) + design_warnings(cosimulation):
                print(f"dipc simulate: warning: {warning}", file=sys.stderr)
            try:
                if args.write_ssp is not None:
                    print(f"scenario written to {write_ssp(system, scenario, args.write_ssp)}")
                started = time.perf_counter()
                result = cosimulation.run_recording()
                wall_seconds = time.perf_counter() - started
            except CosimConfigError as error:
                return refuse(str(error))
            except (FmuCallError, DivergenceError) as error:
                fail(error)
                partial = cosimulation.partial_recording()
                _write_partial(partial, args.out)
                if args.plot is not None and partial is not None and len(partial):  # a failure is where a plot helps most
                    try:
                        plot = plot_run(partial, run_signals(cosimulation, partial), args.plot)
                        print(f"dipc simulate: the plot up to the failure is {plot}", file=sys.stderr)
                    except OSError as plot_error:
                        print(f"dipc simulate: cannot write the plot: {plot_error}", file=sys.stderr)
                return exit_status.FAILED
            signals = run_signals(cosimulation, result)
        try:
            path = write_result(result, args.out)
            plot = plot_run(result, signals, args.plot) if args.plot is not None else None
        except OSError as error:
            print(f"dipc simulate: cannot write the result: {error}", file=sys.stderr)
            return exit_status.FAILED
    for line in summary_lines(result, signals, wall_seconds, path):
        print(line)
    if plot is not None:
        print(f"plot: {plot}")
    if args.expect_settled:
        if not signals.states:
            print("dipc simulate: --expect-settled: no state was recorded, so settling cannot be judged",
                  file=sys.stderr)
            return exit_status.FAILED
        is_settled, moving = settled(result, signals.states)
        if not is_settled:
            print(f"dipc simulate: --expect-settled: the run did not settle ({', '.join(moving)} still moving)",
                  file=sys.stderr)
            return exit_status.FAILED
    return exit_status.SUCCESS


def _write_partial(partial, out: Path) -> None:
    """Write the trajectory up to a failure, and say so (or that there is none)."""
    from .master import write_result

    if partial is None or len(partial) == 0:
        print("dipc simulate: the run failed before its first step; no result written", file=sys.stderr)
        return
    try:
        path = write_result(partial, out)
    except OSError as error:
        print(f"dipc simulate: cannot write the partial result: {error}", file=sys.stderr)
        return
    print(f"dipc simulate: the trajectory up to the failure (t = {partial['time'][0]:g} .. "
          f"{partial['time'][-1]:g} s, {len(partial)} rows) is written to {path}", file=sys.stderr)
