"""``dipc simulate``: close the loop around a plant FMU with a controller FMU, one scenario.

Examples
--------
``dipc simulate --plant build/fmus/fmi2/InvertedDoublePendulum.fmu
--controller build/fmus/controllers/LqrController.fmu --set plant.theta1=0.1 --out out/lqr.csv``

``dipc simulate --system system.ssp --stop 5 --out out/run.parquet``
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from .config import (Component, Connection, CouplingOrder, Disturbance, DisturbanceKind, Interface, Saturation,
                     Scenario, SensorNoise, SystemConfig, split_signal)
from .errors import CosimConfigError, DivergenceError, FmuCallError
from .master import simulate, write_result
from .name_map import load_name_map
from .ssp import read_ssp, write_ssp

PLANT, CONTROLLER = "plant", "controller"
DEFAULT_RESULT = Path("out/simulate/result.csv")


def register(subparsers) -> None:
    """Add ``simulate`` to the ``dipc`` subcommands, and the controller FMUs to ``dipc build``
    (through the build stage's hook: ``fmu`` must not import ``cosim``)."""
    from fmu import commands as build_commands
    from .controllers import build_for_dipc_build

    if build_for_dipc_build not in build_commands.EXTRA_BUILDERS:
        build_commands.EXTRA_BUILDERS.append(build_for_dipc_build)
    parser = subparsers.add_parser(
        "simulate", help="co-simulate a plant FMU with a controller FMU",
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_argument_group("system (either --plant and --controller, or --system)")
    source.add_argument("--plant", type=Path, help="plant FMU (component 'plant')")
    source.add_argument("--controller", type=Path, help="controller FMU (component 'controller')")
    source.add_argument("--system", type=Path, help="read the system from an .ssp or .ssd file instead")
    source.add_argument("--map", action="append", default=[], metavar="COMPONENT=FILE",
                        help="name map TOML of a component's FMU, e.g. controller=names.toml (repeatable)")
    source.add_argument("--connect", action="append", default=[], metavar="SOURCE=TARGET",
                        help="explicit connection, e.g. plant.x=controller.pos (repeatable; replaces matching "
                             "by name)")
    source.add_argument("--plant-interface", choices=[i.value for i in Interface],
                        help="drive the plant through co-simulation or model exchange (default: cs if present)")
    parser.add_argument("--set", action="append", default=[], metavar="COMPONENT.VAR=VALUE",
                        help="parameter or start value, e.g. plant.theta1=0.1 or controller.x_ref=1 (repeatable)")
    run = parser.add_argument_group("scenario")
    run.add_argument("--stop", type=float, help="stop time [s] (default: the system's, else 10)")
    run.add_argument("--step", type=float, help="communication step [s] (default: the system's, else 1e-3)")
    run.add_argument("--order", choices=[o.value for o in CouplingOrder], default=CouplingOrder.GAUSS_SEIDEL.value)
    run.add_argument("--disturbance", action="append", default=[], metavar="SIGNAL:KIND:TIME:MAGNITUDE",
                     help="e.g. plant.F:impulse:1.0:0.5 (N·s) or plant.F:step:2:1 (N) (repeatable)")
    run.add_argument("--noise", action="append", default=[], metavar="SIGNAL=STD",
                     help="sensor noise standard deviation, e.g. plant.theta1=1e-3 (repeatable)")
    run.add_argument("--seed", type=int, default=0, help="noise seed")
    run.add_argument("--saturation", action="append", default=[], metavar="SIGNAL=LOWER:UPPER",
                     help="input limits, e.g. plant.F=-20:20 (repeatable)")
    run.add_argument("--delay", action="append", default=[], metavar="SIGNAL",
                     help="input receiving its value one step late, e.g. plant.F (repeatable)")
    run.add_argument("--record", action="append", default=[], metavar="SIGNAL",
                     help="extra output to record, e.g. plant.totalEnergy (repeatable)")
    output = parser.add_argument_group("output")
    output.add_argument("--out", type=Path, default=DEFAULT_RESULT, help="result file, .csv or .parquet")
    output.add_argument("--write-ssp", type=Path, metavar="FILE", help="also write the configured system as .ssp")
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
    """The scenario of the command line on the system's time grid, options overriding it."""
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
    noise = _assignments(args.noise, "--noise")
    grid = {name: value for name, value in (("stop_time", args.stop), ("step_size", args.step)) if value is not None}
    return scenario_on_grid(
        **grid, order=CouplingOrder(args.order), disturbances=tuple(disturbances), saturations=tuple(saturations),
        noise=SensorNoise({k: _float(v, "--noise") for k, v in noise.items()}, args.seed) if noise else None,
        delayed_inputs=tuple(args.delay), extra_outputs=tuple(args.record))


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``dipc simulate``: 0 when the result was written, 1 otherwise."""
    try:
        with tempfile.TemporaryDirectory(prefix="dipc-simulate-") as fmu_directory:
            system, scenario_on_grid = build_system(args, Path(fmu_directory))
            scenario = build_scenario(args, scenario_on_grid)
            if args.write_ssp is not None:
                print(f"system written to {write_ssp(system, scenario, args.write_ssp)}")
            result = simulate(system, scenario)
        path = write_result(result, args.out)
    except (ValueError, FmuCallError, DivergenceError, OSError) as error:  # configuration, FMU file, FMU call, divergence
        print(f"dipc simulate: {error}", file=sys.stderr)
        return 1
    print(f"result written to {path} ({len(result)} rows, {len(result.columns) - 1} signals)")
    return 0
