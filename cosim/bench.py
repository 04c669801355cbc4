"""Benchmark of the co-simulation master: ``python -m cosim.bench --out DIR``.

Plant (suite FMU, FMI 2.0 Co-Simulation) and the Python LQR controller FMU, 10 s at 1 ms.
Every row of the per-step table is the same closed loop, on instances loaded and initialised
before the timer starts:

- ``master``: :class:`cosim.master.CoSimulation`, stepping loop only;
- ``floor``: the same FMI calls the master makes, with the same prepared ctypes arguments,
  written out in one loop (no status checks, no recording): the least any master can do;
- ``naive``: a loop over fmpy's ``FMU2Slave`` methods (``getReal``/``setReal`` with lists).

Timed separately, per run: the master's load (extraction and instantiation of both FMUs), and
``fmpy.simulate_fmu`` of the plant alone as a whole call (extraction, schema validation,
instantiation, run), which cannot close a loop and so is no row of the table. In a separate
traced run: the peak memory of a co-simulation against its result's size.

Writes ``DIR/cosim.json`` and ``DIR/cosim.txt``. Each case runs ``--repeats`` times, the cases
interleaved so that a burst of load on the machine hits all of them alike; the median and the
spread (min, max) are reported, and each ratio is taken per repeat, between runs made side by
side, with its spread.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from ctypes import c_double
from pathlib import Path

import fmpy
import numpy as np

from fmu.files import write_figures

from .config import Component, Scenario, SystemConfig
from .controllers import build_controllers, find_plant_fmu
from .instance import FmuInstance, value_references
from .master import CoSimulation

STOP_TIME, STEP_SIZE = 10.0, 1e-3  # s
STATES = ("x", "theta1", "theta2", "v", "omega1", "omega2")
TARGET_FLOOR_RATIO = 1.3  # master / floor at most
TARGET_NAIVE_SPEED_UP = 2.0  # naive / master at least


def _system(plant: Path, controller: Path) -> SystemConfig:
    return SystemConfig((Component("controller", controller), Component("plant", plant, start_values={"theta1": 0.1})))


def time_master(system: SystemConfig, scenario: Scenario) -> tuple[float, float]:
    """Seconds of the master's stepping loop, and of its load (extraction and instantiation)."""
    start = time.perf_counter()
    with CoSimulation(system, scenario) as cosimulation:
        load_seconds = time.perf_counter() - start
        cosimulation.run()
        return cosimulation.loop_seconds, load_seconds


def measure_memory(system: SystemConfig, scenario: Scenario) -> dict:
    """Peak memory the Python heap (numpy arrays included) reaches in one whole co-simulation,
    loading to frame, against the size of the result it returns (a separate run: tracing slows
    every allocation, so it is not one of the timed runs)."""
    tracemalloc.start()
    try:
        with CoSimulation(system, scenario) as cosimulation:
            frame = cosimulation.run()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    result_bytes = int(frame.memory_usage(index=False).sum())
    return {"peak_bytes": peak, "result_bytes": result_bytes, "peak_over_result": peak / result_bytes}


def _initialised(system: SystemConfig, scenario: Scenario, unzip_root: Path) -> tuple[FmuInstance, FmuInstance]:
    controller, plant = (FmuInstance(c, unzip_root / c.name) for c in system.components)
    for instance in (controller, plant):
        instance.enter_initialisation(scenario.start_time, scenario.stop_time, scenario.relative_tolerance)
        instance.exit_initialisation()
    return controller, plant


def time_floor(system: SystemConfig, scenario: Scenario) -> float:
    """Seconds of the master's calls (Gauss–Seidel, controller first) made bare: the same raw
    functions and prepared arguments, written out in one loop, with no status checks."""
    with tempfile.TemporaryDirectory() as unzip_root:
        controller, plant = _initialised(system, scenario, Path(unzip_root))
        try:
            bus = np.zeros(1 + len(STATES))  # [F, x, theta1, theta2, v, omega1, omega2]
            clock = c_double(scenario.start_time)
            get_measured = plant.getter(value_references([plant.real_reference(s) for s in STATES]), bus, 1)
            set_measured = controller.setter(value_references([controller.real_reference(s) for s in STATES]), bus, 1)
            get_force = controller.getter(value_references([controller.real_reference("F")]), bus, 0)
            set_force = plant.setter(value_references([plant.real_reference("F")]), bus, 0)
            step_controller, step_plant = (i.stepper(scenario.step_size, clock) for i in (controller, plant))
            (set_c, set_c_args), (step_c, step_c_args), (get_c, get_c_args) = (
                (call.function, call.arguments) for call in (set_measured, step_controller, get_force))
            (set_p, set_p_args), (step_p, step_p_args), (get_p, get_p_args) = (
                (call.function, call.arguments) for call in (set_force, step_plant, get_measured))
            get_p(*get_p_args)
            start_time, h = scenario.start_time, scenario.step_size
            start = time.perf_counter()
            for k in range(scenario.step_count):
                clock.value = start_time + k * h
                set_c(*set_c_args)
                step_c(*step_c_args)
                get_c(*get_c_args)
                set_p(*set_p_args)
                step_p(*step_p_args)
                get_p(*get_p_args)
            return time.perf_counter() - start
        finally:
            controller.close()
            plant.close()


def time_naive(system: SystemConfig, scenario: Scenario) -> float:
    """Seconds of the same exchange through fmpy's list-based FMU2Slave methods."""
    with tempfile.TemporaryDirectory() as unzip_root:
        controller, plant = _initialised(system, scenario, Path(unzip_root))
        try:
            measured = [plant.real_reference(s) for s in STATES]
            measured_inputs = [controller.real_reference(s) for s in STATES]
            force, force_input = [controller.real_reference("F")], [plant.real_reference("F")]
            c, p, h = controller.fmu, plant.fmu, scenario.step_size
            rows = []
            start = time.perf_counter()
            for k in range(scenario.step_count):
                t = k * h
                states = p.getReal(measured)
                c.setReal(measured_inputs, states)
                c.doStep(t, h)
                u = c.getReal(force)
                p.setReal(force_input, u)
                p.doStep(t, h)
                rows.append([t, *states, *u])
            return time.perf_counter() - start
        finally:
            controller.close()
            plant.close()


def time_simulate_fmu(plant: Path, scenario: Scenario) -> float:
    """Seconds of ``fmpy.simulate_fmu`` on the plant alone, whole call (it has no loop timer)."""
    start = time.perf_counter()
    fmpy.simulate_fmu(str(plant), fmi_type="CoSimulation", stop_time=scenario.stop_time,
                      step_size=scenario.step_size, output_interval=scenario.step_size, start_values={"theta1": 0.1})
    return time.perf_counter() - start


def _spread(values: list[float]) -> dict:
    return {"median": float(np.median(values)), "min": float(min(values)), "max": float(max(values))}


def run_benchmark(plant: Path, controller: Path, repeats: int = 7) -> dict:
    """Time every case ``repeats`` times, interleaved; return figures in microseconds per
    communication step (the closed loop) and seconds per call (load, ``simulate_fmu``)."""
    system, scenario = _system(plant, controller), Scenario(stop_time=STOP_TIME, step_size=STEP_SIZE)
    seconds: dict[str, list[float]] = {"master": [], "floor": [], "naive": [], "master_load": [],
                                       "simulate_fmu_plant_alone": []}
    for _ in range(repeats):
        loop, load = time_master(system, scenario)
        seconds["master"].append(loop)
        seconds["master_load"].append(load)
        seconds["floor"].append(time_floor(system, scenario))
        seconds["naive"].append(time_naive(system, scenario))
        seconds["simulate_fmu_plant_alone"].append(time_simulate_fmu(plant, scenario))
    closed_loop = ("master", "floor", "naive")
    per_step = {name: _spread([s / scenario.step_count * 1e6 for s in seconds[name]]) for name in closed_loop}
    per_call = {name: _spread(seconds[name]) for name in ("master_load", "simulate_fmu_plant_alone")}

    def paired(numerator: str, denominator: str) -> dict:
        return _spread([n / d for n, d in zip(seconds[numerator], seconds[denominator])])

    ratios = {"master_over_floor": paired("master", "floor"), "naive_over_master": paired("naive", "master"),
              # The best any master can reach against the naive loop with these FMUs.
              "naive_over_floor": paired("naive", "floor")}
    memory = measure_memory(system, scenario)
    return {
        "stop_time_s": STOP_TIME, "step_size_s": STEP_SIZE, "steps": scenario.step_count, "repeats": repeats,
        "plant": str(plant), "controller": str(controller),
        "microseconds_per_step": per_step, "seconds_per_call": per_call, "ratios": ratios, "memory": memory,
        "targets": {"master_over_floor_at_most": TARGET_FLOOR_RATIO,
                    "naive_over_master_at_least": TARGET_NAIVE_SPEED_UP},
        "targets_met": {"floor": ratios["master_over_floor"]["median"] <= TARGET_FLOOR_RATIO,
                        "naive": ratios["naive_over_master"]["median"] >= TARGET_NAIVE_SPEED_UP},
    }


def _median_and_spread(spread: dict, unit_scale: float = 1.0, digits: int = 2) -> str:
    return (f"{spread['median'] * unit_scale:.{digits}f} [{spread['min'] * unit_scale:.{digits}f}, "
            f"{spread['max'] * unit_scale:.{digits}f}]")


def format_table(figures: dict) -> str:
    """A short text table of :func:`run_benchmark` figures."""
    lines = [f"cosim benchmark: plant + Python LQR controller, {figures['stop_time_s']:g} s at "
             f"{figures['step_size_s'] * 1e3:g} ms ({figures['steps']} steps), median [min, max] of "
             f"{figures['repeats']} interleaved repeats",
             "the closed loop, warm instances (loaded and initialised before the timer):",
             f"  {'case':<10}{'us/step':>26}"]
    lines += [f"  {name:<10}{_median_and_spread(value):>26}" for name, value in figures["microseconds_per_step"].items()]
    ratios, met = figures["ratios"], figures["targets_met"]
    lines.append(f"  master / floor = {_median_and_spread(ratios['master_over_floor'], digits=3)} "
                 f"(target <= {TARGET_FLOOR_RATIO}: {'met' if met['floor'] else 'NOT met'})")
    lines.append(f"  naive / master = {_median_and_spread(ratios['naive_over_master'], digits=3)} "
                 f"(target >= {TARGET_NAIVE_SPEED_UP}: {'met' if met['naive'] else 'NOT met'}; "
                 f"bound naive / floor = {ratios['naive_over_floor']['median']:.3f})")
    calls = figures["seconds_per_call"]
    lines.append("timed separately, whole calls:")
    lines.append(f"  master load (extract and instantiate both FMUs): {_median_and_spread(calls['master_load'], 1e3)} ms")
    lines.append(f"  fmpy.simulate_fmu, plant alone (no loop; extraction, validation, instantiation, run): "
                 f"{_median_and_spread(calls['simulate_fmu_plant_alone'], 1e3)} ms")
    memory = figures["memory"]
    lines.append(f"memory: peak {memory['peak_bytes'] / 2**20:.2f} MiB of Python heap for a result of "
                 f"{memory['result_bytes'] / 2**20:.2f} MiB ({memory['peak_over_result']:.2f}x: the record array "
                 "and the frame built from it)")
    return "\n".join(lines)


def spread(values: list[float]) -> dict:
    """A repeated measurement as a benchmark prints it: ``min``, ``median`` and ``max`` over its
    ``repeats`` (the median is the figure; other load on the machine widens the spread)."""
    ordered = sorted(values)
    return {"min": ordered[0], "median": float(np.median(ordered)), "max": ordered[-1], "repeats": len(ordered)}


def spread_text(figure: dict, scale: float = 1.0, unit: str = " s", digits: int = 2) -> str:
    """``"0.64 s (0.61 .. 0.70)"``: a :func:`spread` figure, its median first, times ``scale``."""
    return (f"{figure['median'] * scale:.{digits}f}{unit} ({figure['min'] * scale:.{digits}f} .. "
            f"{figure['max'] * scale:.{digits}f})")


def measure_and_write(program: str, measure: Callable[[], dict], format_table: Callable[[dict], str],
                      folder: Path, name: str) -> int:
    """The tail of a co-simulation benchmark's command line: run ``measure``, then write its
    figures and their table to ``folder/NAME.json`` and ``folder/NAME.txt`` (and print the table).

    Returns
    -------
    int
        Exit status: 0 when it ran (targets are reported, not enforced); 1 when an FMU is
        missing or a run failed, the reason printed on stderr after ``program``.
    """
    try:
        figures = measure()
    except (FileNotFoundError, RuntimeError, ValueError) as error:
        print(f"{program}: {error}", file=sys.stderr)
        return 1
    write_figures(folder, name, figures, format_table(figures))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; exit 0 when it ran (targets are reported, not enforced), 1 on error."""
    parser = argparse.ArgumentParser(prog="python -m cosim.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for cosim.json and cosim.txt")
    parser.add_argument("--plants", type=Path, default=Path("build/fmus"), help="plant FMU folder (dipc build)")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)

    def measure() -> dict:
        plant = find_plant_fmu(args.plants, "InvertedDoublePendulum")
        controller = args.plants / "controllers" / "LqrController.fmu"
        if not controller.is_file():
            controller = next(p for p in build_controllers(args.plants, args.out / "build") if p.stem == "LqrController")
        return run_benchmark(plant, controller, args.repeats)

    return measure_and_write("cosim.bench", measure, format_table, args.out, "cosim")


if __name__ == "__main__":
    sys.exit(main())
