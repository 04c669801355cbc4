"""Benchmark of the native stepping loop: ``python -m cosim.native_bench --out DIR``.

The suite's plant (FMI 2.0 Co-Simulation) with the native LQR controller
(``DIPC.Controllers.LqrController``, gains designed for the plant), 10 s at 1 ms, in one
process, cases interleaved, each figure the median of ``--repeats`` with its min and max:

- ``native_loop``: :class:`cosim.master.CoSimulation` running its loop in C (stepping only);
- ``fmi_floor``: the two FMUs' own calls (get, set, doStep: the master's calls) made bare from
  C, nothing checked or recorded: what the FMUs themselves cost;
- ``python_loop``: the same pair through the master's Python loop;
- ``python_lqr``: the master's Python loop with the Python LQR controller FMU (pythonfmu);
- ``libcosim``: OSP libcosim (libcosimpy) on the same pair, Jacobi (its fixed-step algorithm),
  in a child process (native code that may crash) running :mod:`cosim.libcosim_run`, its
  ``simulate_until`` alone timed;

the writing of the native run's recording as CSV and as Parquet against its stepping; then, as
whole processes doing the same work, ``dipc simulate`` of a 60 s native closed loop against
:mod:`cosim.libcosim_run` through the same 60 s: both record the same 7 signals (:data:`RECORDED`)
at every step (libcosim's observer keeps every sample) and write them as CSV, each process
importing only its own side (libcosim's script: libcosimpy and the standard library); the
whole wall time, the stepping alone and the rest (start-up, loading, writing) apart.

Ratios (targets): ``native_loop / fmi_floor`` <= 1.5; ``libcosim / native_loop`` >= 5;
``dipc simulate`` whole run < libcosim's whole run. Writes ``DIR/native.json`` and
``DIR/native.txt``.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from ctypes import c_double
from pathlib import Path

import numpy as np

from . import native_loop
from .bench import measure_and_write, spread, spread_text
from .config import Component, Scenario, SystemConfig
from .controllers import find_plant_fmu
from .controllers.native import NATIVE_SUBFOLDER, build_native_controllers, native_design, native_start_values
from .instance import FmuInstance, value_references
from .master import CoSimulation, encode_result, write_result

STOP_TIME, STEP_SIZE, WHOLE_RUN_STOP_TIME = 10.0, 1e-3, 60.0  # s
STATES = ("x", "theta1", "theta2", "v", "omega1", "omega2")
PLANT_START = {"theta1": 0.1}
TARGET_FLOOR_RATIO = 1.5  # native loop / FMI floor at most
TARGET_LIBCOSIM_SPEED_UP = 5.0  # libcosim / native loop at least
#: What both sides of the whole-run comparison record, every step, and write as CSV: the plant's
#: states and the force (dipc simulate records every output by default; --record narrows it).
RECORDED = tuple(f"plant.{s}" for s in STATES) + ("controller.F",)
LIBCOSIM_SCRIPT = Path(__file__).resolve().with_name("libcosim_run.py")


def controller_start_values(controller: Path, plant: Path) -> dict[str, float]:
    """The native controller's designed gains for the plant at its defaults."""
    return native_start_values(native_design(controller), plant, {}, {})


def time_loop(system: SystemConfig, scenario: Scenario, native: bool) -> float:
    """Seconds of the master's stepping loop, in C or in Python."""
    with CoSimulation(system, scenario, native=native) as cosimulation:
        cosimulation.run()
        assert cosimulation.ran_natively is native
        return cosimulation.loop_seconds


def time_writing(system: SystemConfig, scenario: Scenario) -> dict[str, float]:
    """Seconds of writing the pair's native run (as ``dipc simulate --out`` does: encoded
    through Arrow, written atomically), as CSV and as Parquet, each to a new file."""
    with CoSimulation(system, scenario, native=True) as cosimulation:
        recording = cosimulation.run_recording()
    seconds = {}
    with tempfile.TemporaryDirectory() as folder:
        for suffix in ("csv", "parquet"):
            encode_result(recording, suffix)  # untimed: the first one imports the format's writer
            start = time.perf_counter()
            write_result(recording, Path(folder) / f"run.{suffix}")
            seconds[suffix] = time.perf_counter() - start
    return seconds


def time_fmi_floor(system: SystemConfig, scenario: Scenario) -> float:
    """Seconds of the pair's FMI calls made bare from C: Gauss–Seidel, controller first, the
    same get, set and doStep calls as the master's, on initialised instances, with no status
    checked and nothing recorded."""
    with tempfile.TemporaryDirectory() as unzip_root:
        controller, plant = (FmuInstance(c, Path(unzip_root) / c.name) for c in system.components)
        try:
            for instance in (controller, plant):
                instance.enter_initialisation(scenario.start_time, scenario.stop_time, scenario.relative_tolerance)
                instance.exit_initialisation()
            bus = np.zeros(1 + len(STATES))  # [F, x, theta1, theta2, v, omega1, omega2]
            clock = c_double(scenario.start_time)
            measured = value_references([plant.real_reference(s) for s in STATES])
            measured_inputs = value_references([controller.real_reference(s) for s in STATES])
            calls = [controller.setter(measured_inputs, bus, 1), controller.stepper(scenario.step_size, clock),
                     controller.getter(value_references([controller.real_reference("F")]), bus, 0),
                     plant.setter(value_references([plant.real_reference("F")]), bus, 0),
                     plant.stepper(scenario.step_size, clock), plant.getter(measured, bus, 1)]
            calls[-1].run(scenario.start_time)  # the initial measurement
            native_loop.library()
            start = time.perf_counter()
            native_loop.calls_only([native for call in calls for native in call.native], scenario.step_count,
                                   scenario.start_time, scenario.step_size)
            return time.perf_counter() - start
        finally:
            controller.close()
            plant.close()


def libcosim_request(plant: Path, controller: Path, stop_time: float, out_csv: Path | None) -> dict:
    """The pair for :mod:`cosim.libcosim_run`; with ``out_csv``, :data:`RECORDED` kept in full and
    written there."""
    connections = [[f"plant.{s}", f"controller.{s}"] for s in STATES] + [["controller.F", "plant.F"]]
    components = {"controller": {"fmu": str(controller), "start": controller_start_values(controller, plant)},
                  "plant": {"fmu": str(plant), "start": PLANT_START}}
    return {"step": STEP_SIZE, "stop": stop_time, "connections": connections, "csv": str(out_csv) if out_csv else None,
            "record": list(RECORDED), "components": components}


def libcosim_in_child(request: dict) -> tuple[dict, float]:
    """Run ``request`` in a child process running :data:`LIBCOSIM_SCRIPT` as a file (it imports
    libcosimpy and the standard library only); its phases' seconds and the child's whole wall
    time (s)."""
    with tempfile.TemporaryDirectory() as folder:
        request_path, result_path = Path(folder) / "request.json", Path(folder) / "result.json"
        request_path.write_text(json.dumps(request))
        start = time.perf_counter()
        completed = subprocess.run([sys.executable, str(LIBCOSIM_SCRIPT), str(request_path), str(result_path)],
                                   capture_output=True, text=True)
        wall = time.perf_counter() - start
        if completed.returncode != 0:
            raise RuntimeError(f"libcosim failed (exit {completed.returncode}): {completed.stderr[-1500:]}")
        return json.loads(result_path.read_text()), wall


def time_dipc_simulate(plant: Path, controller: Path, out_csv: Path) -> tuple[float, float]:
    """Wall time (s) of ``dipc simulate`` of the 60 s native closed loop, as a user runs it,
    recording :data:`RECORDED` as libcosim's side does; and its stepping's, as it prints it."""
    settings = [f"--set=plant.{k}={v!r}" for k, v in PLANT_START.items()]
    settings += [f"--set=controller.{k}={v!r}" for k, v in controller_start_values(controller, plant).items()]
    command = [sys.executable, "-m", "reports.cli", "simulate", "--plant", str(plant), "--controller",
               str(controller), *settings, "--stop", str(WHOLE_RUN_STOP_TIME), "--step", str(STEP_SIZE),
               *(f"--record={signal}" for signal in RECORDED), "--out", str(out_csv)]
    start = time.perf_counter()
    completed = subprocess.run(command, capture_output=True, text=True, env=_child_environment())
    wall = time.perf_counter() - start
    if completed.returncode != 0:
        raise RuntimeError(f"dipc simulate failed (exit {completed.returncode}): {completed.stderr[-1500:]}")
    stepping = re.search(r"steps\) in ([0-9.]+) s wall time", completed.stdout)
    if stepping is None:
        raise RuntimeError(f"dipc simulate printed no wall time: {completed.stdout[-500:]}")
    return wall, float(stepping.group(1))


def _csv_shape(path: Path) -> dict:
    """Rows and columns of a written CSV: what each side of the whole run wrote."""
    with path.open() as file:
        header = file.readline().strip().split(",")
        rows = sum(1 for _ in file)
    return {"rows": rows, "columns": header}


def _child_environment() -> dict[str, str]:
    """This process's environment with the suite's sources first on the path."""
    root = str(Path(__file__).resolve().parents[1])
    return {**os.environ, "PYTHONPATH": os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])])}


def run_benchmark(plant: Path, controller: Path, python_controller: Path | None, repeats: int) -> dict:
    """Every case ``repeats`` times, interleaved; figures in microseconds per communication step."""
    scenario = Scenario(stop_time=STOP_TIME, step_size=STEP_SIZE)
    plant_component = Component("plant", plant, start_values=PLANT_START)
    native_pair = SystemConfig((Component("controller", controller,
                                          start_values=controller_start_values(controller, plant)), plant_component))
    cases = {"native_loop": lambda: time_loop(native_pair, scenario, native=True),
             "fmi_floor": lambda: time_fmi_floor(native_pair, scenario),
             "python_loop": lambda: time_loop(native_pair, scenario, native=False),
             "libcosim": lambda: libcosim_in_child(libcosim_request(plant, controller, STOP_TIME, None))[0][
                 "simulate"]}
    if python_controller is not None:
        python_pair = SystemConfig((Component("controller", python_controller), plant_component))
        cases["python_lqr"] = lambda: time_loop(python_pair, scenario, native=False)
    seconds = {name: [] for name in cases}
    writing = {"csv": [], "parquet": []}
    for _ in range(repeats):
        for name, case in cases.items():
            seconds[name].append(case())
        for suffix, taken in time_writing(native_pair, scenario).items():
            writing[suffix].append(taken)
    per_step_spread = {name: spread([taken / scenario.step_count * 1e6 for taken in runs])
                       for name, runs in seconds.items()}
    per_step = {name: figure["median"] for name, figure in per_step_spread.items()}
    writing_spread = {suffix: spread(runs) for suffix, runs in writing.items()}
    writing_seconds = {suffix: figure["median"] for suffix, figure in writing_spread.items()}
    with tempfile.TemporaryDirectory() as folder:
        whole = {"dipc_simulate": [], "libcosim": []}
        stepping = {"dipc_simulate": [], "libcosim": []}
        for _ in range(repeats):
            wall, stepped = time_dipc_simulate(plant, controller, Path(folder) / "dipc.csv")
            whole["dipc_simulate"].append(wall)
            stepping["dipc_simulate"].append(stepped)
            phases, wall = libcosim_in_child(libcosim_request(plant, controller, WHOLE_RUN_STOP_TIME,
                                                              Path(folder) / "libcosim.csv"))
            whole["libcosim"].append(wall)
            stepping["libcosim"].append(phases["simulate"])
        written = {name: _csv_shape(Path(folder) / f"{stem}.csv")
                   for name, stem in (("dipc_simulate", "dipc"), ("libcosim", "libcosim"))}
    whole_spread = {name: spread(runs) for name, runs in whole.items()}
    # start-up, loading and writing: the whole process but its stepping, run by run
    outside_stepping = {name: spread([w - s for w, s in zip(whole[name], stepping[name])]) for name in whole}
    whole_seconds = {name: figure["median"] for name, figure in whole_spread.items()}
    ratios = {"native_over_floor": per_step["native_loop"] / per_step["fmi_floor"],
              "libcosim_over_native": per_step["libcosim"] / per_step["native_loop"],
              "python_loop_over_native": per_step["python_loop"] / per_step["native_loop"],
              "dipc_simulate_over_libcosim_whole_run": whole_seconds["dipc_simulate"] / whole_seconds["libcosim"]}
    if "python_lqr" in per_step:
        ratios["python_lqr_over_native"] = per_step["python_lqr"] / per_step["native_loop"]
    return {"stop_time_s": STOP_TIME, "step_size_s": STEP_SIZE, "steps": scenario.step_count, "repeats": repeats,
            "whole_run_stop_time_s": WHOLE_RUN_STOP_TIME, "plant": str(plant), "controller": str(controller),
            "load_average": os.getloadavg(), "microseconds_per_step": per_step,
            "microseconds_per_step_spread": per_step_spread, "whole_run_seconds": whole_seconds,
            "whole_run_spread": whole_spread, "whole_run_stepping_spread": {n: spread(r) for n, r in stepping.items()},
            "whole_run_outside_stepping_spread": outside_stepping, "whole_run_written": written,
            "ratios": ratios, "writing_seconds": writing_seconds, "writing_spread": writing_spread,
            "writing_over_native_stepping": {suffix: taken / (per_step["native_loop"] * scenario.step_count * 1e-6)
                                             for suffix, taken in writing_seconds.items()},
            "targets_met": {"floor": ratios["native_over_floor"] <= TARGET_FLOOR_RATIO,
                            "libcosim": ratios["libcosim_over_native"] >= TARGET_LIBCOSIM_SPEED_UP,
                            "whole_run": ratios["dipc_simulate_over_libcosim_whole_run"] < 1.0}}


def format_table(figures: dict) -> str:
    """A short text table of :func:`run_benchmark` figures: each the median of the repeats, with
    its min .. max."""
    ratios, met = figures["ratios"], figures["targets_met"]
    verdict = {True: "met", False: "NOT met"}
    lines = [f"native loop benchmark: plant + native LQR, {figures['stop_time_s']:g} s at "
             f"{figures['step_size_s'] * 1e3:g} ms ({figures['steps']} steps), median (min .. max) of "
             f"{figures['repeats']}; load average {figures['load_average'][0]:.2f}",
             f"{'case':<16}{'us/step':>28}"]
    lines += [f"{name:<16}{spread_text(value, unit='', digits=3):>28}"
              for name, value in figures["microseconds_per_step_spread"].items()]
    lines.append(f"native loop / FMI floor = {ratios['native_over_floor']:.3f} (target <= {TARGET_FLOOR_RATIO}: "
                 f"{verdict[met['floor']]})")
    lines.append(f"libcosim / native loop = {ratios['libcosim_over_native']:.2f} (target >= "
                 f"{TARGET_LIBCOSIM_SPEED_UP}: {verdict[met['libcosim']]})")
    lines.append(f"python loop / native loop = {ratios['python_loop_over_native']:.2f}"
                 + (f"; python LQR / native loop = {ratios['python_lqr_over_native']:.2f}"
                    if "python_lqr_over_native" in ratios else ""))
    writing, over = figures["writing_spread"], figures["writing_over_native_stepping"]
    lines.append("writing the run (" + ", ".join(
        f"{suffix} {spread_text(writing[suffix], 1e3, ' ms', 1)}, {over[suffix]:.2f}x its native stepping"
        for suffix in writing) + ")")
    whole, stepping, rest = (figures["whole_run_spread"], figures["whole_run_stepping_spread"],
                             figures["whole_run_outside_stepping_spread"])
    written = figures["whole_run_written"]
    lines.append(f"whole {figures['whole_run_stop_time_s']:g} s run, each process recording the same "
                 f"{len(written['dipc_simulate']['columns']) - 1} signals and writing CSV "
                 f"(dipc {written['dipc_simulate']['rows']} rows, libcosim {written['libcosim']['rows']}):")
    for name, label in (("dipc_simulate", "dipc simulate"), ("libcosim", "libcosim script")):
        lines.append(f"  {label:<16} whole {spread_text(whole[name])}; stepping {spread_text(stepping[name])}; "
                     f"start-up, loading and writing {spread_text(rest[name])}")
    lines.append(f"  dipc simulate / libcosim whole run = {ratios['dipc_simulate_over_libcosim_whole_run']:.2f} "
                 f"(dipc faster: {verdict[met['whole_run']]})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; exit 0 when it ran (targets are reported, not enforced), 1 on error."""
    parser = argparse.ArgumentParser(prog="python -m cosim.native_bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="folder for native.json and native.txt")
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"), help="FMU folder (dipc build --out)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    if args.out is None:
        parser.error("--out is required")

    def measure() -> dict:
        plant = find_plant_fmu(args.fmus, "InvertedDoublePendulum").resolve()
        build_native_controllers(args.fmus)
        controller = (args.fmus / NATIVE_SUBFOLDER / "fmi2" / "LqrController.fmu").resolve()
        python_controller = args.fmus / "controllers" / "LqrController.fmu"
        return run_benchmark(plant, controller, python_controller if python_controller.is_file() else None,
                             args.repeats)

    return measure_and_write("cosim.native_bench", measure, format_table, args.out, "native")


if __name__ == "__main__":
    sys.exit(main())
