"""Benchmark of the native stepping loop: ``python -m cosim.native_bench --out DIR``.

The suite's plant (FMI 2.0 Co-Simulation) with the native LQR controller
(``DIPC.Controllers.LqrController``, gains designed for the plant), 10 s at 1 ms, in one
process, cases interleaved, the fastest of ``--repeats`` counting:

- ``native_loop``: :class:`cosim.master.CoSimulation` running its loop in C (stepping only);
- ``fmi_floor``: the two FMUs' own calls (get, set, doStep: the master's calls) made bare from
  C, nothing checked or recorded: what the FMUs themselves cost;
- ``python_loop``: the same pair through the master's Python loop;
- ``python_lqr``: the master's Python loop with the Python LQR controller FMU (pythonfmu);
- ``libcosim``: OSP libcosim (libcosimpy) on the same pair, Jacobi (its fixed-step algorithm),
  in a child process (native code that may crash), its ``simulate_until`` alone timed;

the writing of the native run's recording as CSV and as Parquet against its stepping; then, as
whole processes, ``dipc simulate`` of a 60 s native closed loop writing CSV against a
Python script driving libcosim through the same 60 s and writing the same signals as CSV.

Ratios (targets): ``native_loop / fmi_floor`` <= 1.5; ``libcosim / native_loop`` >= 5;
``dipc simulate`` whole run < libcosim's whole run. Writes ``DIR/native.json`` and
``DIR/native.txt``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from ctypes import c_double
from pathlib import Path

import numpy as np

from . import native_loop
from .bench import measure_and_write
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
NANOSECONDS = 1_000_000_000  # libcosim's time unit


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
    connections = [[f"plant.{s}", f"controller.{s}"] for s in STATES] + [["controller.F", "plant.F"]]
    return {"step": STEP_SIZE, "stop": stop_time, "connections": connections, "csv": str(out_csv) if out_csv else None,
            "components": {"controller": {"fmu": str(controller), "start": controller_start_values(controller, plant)},
                           "plant": {"fmu": str(plant), "start": PLANT_START}}}


def run_libcosim(request: dict) -> dict:
    """Run ``request`` in libcosim (in this process): seconds of ``simulate_until``; with
    ``csv``, the plant's states and the force recorded at every step and written there."""
    from fmpy import read_model_description
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(round(request["step"] * NANOSECONDS)))
    indices, references = {}, {}
    for name, component in request["components"].items():
        indices[name] = execution.add_local_slave(CosimLocalSlave(fmu_path=component["fmu"], instance_name=name))
        references[name] = {v.name: v.valueReference for v in read_model_description(component["fmu"]).modelVariables}
        for variable, value in component["start"].items():
            execution.real_initial_value(indices[name], references[name][variable], float(value))

    def signal(name: str) -> tuple[int, int]:
        component, variable = name.split(".", 1)
        return indices[component], references[component][variable]

    for source, target in request["connections"]:
        execution.connect_real_variables(*signal(source), *signal(target))
    recorded = [f"plant.{s}" for s in STATES] + ["controller.F"]
    observer = None
    if request["csv"]:
        observer = CosimObserver.create_time_series()
        execution.add_observer(observer)
        for name in recorded:
            observer.start_time_series(*signal(name), CosimVariableType.REAL)
    start = time.perf_counter()
    if not execution.simulate_until(target_time=int(round(request["stop"] * NANOSECONDS))):
        raise RuntimeError(f"libcosim stopped: {execution.status()}")
    seconds = time.perf_counter() - start
    if observer is not None:
        import pandas as pd

        samples = int(round(request["stop"] / request["step"])) + 1
        columns = {}
        for name in recorded:
            times, _, values = observer.time_series_real_samples(*signal(name), from_step=0, sample_count=samples)
            columns["time"] = [t / NANOSECONDS for t in times]
            columns[name] = list(values)
        pd.DataFrame(columns).to_csv(request["csv"], index=False)
    return {"simulate_seconds": seconds}


def libcosim_in_child(request: dict) -> tuple[dict, float]:
    """Run ``request`` in a child process; its figures and the child's whole wall time (s)."""
    with tempfile.TemporaryDirectory() as folder:
        request_path, result_path = Path(folder) / "request.json", Path(folder) / "result.json"
        request_path.write_text(json.dumps(request))
        start = time.perf_counter()
        completed = subprocess.run([sys.executable, "-m", "cosim.native_bench", "--libcosim", str(request_path),
                                    str(result_path)], capture_output=True, text=True, env=_child_environment())
        wall = time.perf_counter() - start
        if completed.returncode != 0:
            raise RuntimeError(f"libcosim failed (exit {completed.returncode}): {completed.stderr[-1500:]}")
        return json.loads(result_path.read_text()), wall


def time_dipc_simulate(plant: Path, controller: Path, out_csv: Path) -> float:
    """Wall time (s) of ``dipc simulate`` of the 60 s native closed loop, as a user runs it."""
    settings = [f"--set=plant.{k}={v!r}" for k, v in PLANT_START.items()]
    settings += [f"--set=controller.{k}={v!r}" for k, v in controller_start_values(controller, plant).items()]
    command = [sys.executable, "-m", "reports.cli", "simulate", "--plant", str(plant), "--controller",
               str(controller), *settings, "--stop", str(WHOLE_RUN_STOP_TIME), "--step", str(STEP_SIZE),
               "--out", str(out_csv)]
    start = time.perf_counter()
    completed = subprocess.run(command, capture_output=True, text=True, env=_child_environment())
    wall = time.perf_counter() - start
    if completed.returncode != 0:
        raise RuntimeError(f"dipc simulate failed (exit {completed.returncode}): {completed.stderr[-1500:]}")
    return wall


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
                 "simulate_seconds"]}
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
    per_step = {name: min(runs) / scenario.step_count * 1e6 for name, runs in seconds.items()}
    writing_seconds = {suffix: min(runs) for suffix, runs in writing.items()}
    with tempfile.TemporaryDirectory() as folder:
        whole = {"dipc_simulate": [], "libcosim": []}
        for _ in range(repeats):
            whole["dipc_simulate"].append(time_dipc_simulate(plant, controller, Path(folder) / "dipc.csv"))
            whole["libcosim"].append(libcosim_in_child(libcosim_request(
                plant, controller, WHOLE_RUN_STOP_TIME, Path(folder) / "libcosim.csv"))[1])
    whole_seconds = {name: min(runs) for name, runs in whole.items()}
    ratios = {"native_over_floor": per_step["native_loop"] / per_step["fmi_floor"],
              "libcosim_over_native": per_step["libcosim"] / per_step["native_loop"],
              "python_loop_over_native": per_step["python_loop"] / per_step["native_loop"],
              "dipc_simulate_over_libcosim_whole_run": whole_seconds["dipc_simulate"] / whole_seconds["libcosim"]}
    if "python_lqr" in per_step:
        ratios["python_lqr_over_native"] = per_step["python_lqr"] / per_step["native_loop"]
    return {"stop_time_s": STOP_TIME, "step_size_s": STEP_SIZE, "steps": scenario.step_count, "repeats": repeats,
            "whole_run_stop_time_s": WHOLE_RUN_STOP_TIME, "plant": str(plant), "controller": str(controller),
            "load_average": os.getloadavg(), "microseconds_per_step": per_step,
            "whole_run_seconds": whole_seconds, "ratios": ratios, "writing_seconds": writing_seconds,
            "writing_over_native_stepping": {suffix: taken / (per_step["native_loop"] * scenario.step_count * 1e-6)
                                             for suffix, taken in writing_seconds.items()},
            "targets_met": {"floor": ratios["native_over_floor"] <= TARGET_FLOOR_RATIO,
                            "libcosim": ratios["libcosim_over_native"] >= TARGET_LIBCOSIM_SPEED_UP,
                            "whole_run": ratios["dipc_simulate_over_libcosim_whole_run"] < 1.0}}


def format_table(figures: dict) -> str:
    """A short text table of :func:`run_benchmark` figures."""
    ratios, met = figures["ratios"], figures["targets_met"]
    verdict = {True: "met", False: "NOT met"}
    lines = [f"native loop benchmark: plant + native LQR, {figures['stop_time_s']:g} s at "
             f"{figures['step_size_s'] * 1e3:g} ms ({figures['steps']} steps), best of {figures['repeats']}; "
             f"load average {figures['load_average'][0]:.2f}",
             f"{'case':<16}{'us/step':>10}"]
    lines += [f"{name:<16}{value:>10.3f}" for name, value in figures["microseconds_per_step"].items()]
    lines.append(f"native loop / FMI floor = {ratios['native_over_floor']:.3f} (target <= {TARGET_FLOOR_RATIO}: "
                 f"{verdict[met['floor']]})")
    lines.append(f"libcosim / native loop = {ratios['libcosim_over_native']:.2f} (target >= "
                 f"{TARGET_LIBCOSIM_SPEED_UP}: {verdict[met['libcosim']]})")
    lines.append(f"python loop / native loop = {ratios['python_loop_over_native']:.2f}"
                 + (f"; python LQR / native loop = {ratios['python_lqr_over_native']:.2f}"
                    if "python_lqr_over_native" in ratios else ""))
    writing, over = figures["writing_seconds"], figures["writing_over_native_stepping"]
    lines.append("writing the run (" + ", ".join(
        f"{suffix} {writing[suffix] * 1e3:.1f} ms, {over[suffix]:.2f}x its native stepping" for suffix in writing)
        + ")")
    whole = figures["whole_run_seconds"]
    lines.append(f"whole {figures['whole_run_stop_time_s']:g} s run writing CSV: dipc simulate {whole['dipc_simulate']:.2f} s, "
                 f"libcosim from a Python script {whole['libcosim']:.2f} s (dipc faster: {verdict[met['whole_run']]})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; exit 0 when it ran (targets are reported, not enforced), 1 on error."""
    parser = argparse.ArgumentParser(prog="python -m cosim.native_bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="folder for native.json and native.txt")
    parser.add_argument("--fmus", type=Path, default=Path("build/fmus"), help="FMU folder (dipc build --out)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--libcosim", nargs=2, type=Path, metavar=("REQUEST", "RESULT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.libcosim:  # the child process of libcosim_in_child
        request_path, result_path = args.libcosim
        result_path.write_text(json.dumps(run_libcosim(json.loads(request_path.read_text()))))
        return 0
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
