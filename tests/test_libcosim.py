"""A peer co-simulation engine: OSP libcosim (libcosimpy) runs the suite's plant FMUs with a native
controller FMU, and its trajectories equal ``dipc simulate --order jacobi``.

libcosim's fixed-step algorithm is a Jacobi scheme (every FMU steps from the outputs of the last
communication point), so the two masters make the same FMI calls with the same values: the
trajectories agree to rounding (1e-12 of each signal's scale; observed ~1e-16 for the states,
~1e-14 N for the force, from libcosim's time kept in integer nanoseconds). libcosim runs in a
child process (:mod:`libcosim_run`): it is native code, and it crashes on FMI 3.0 FMUs, which
its version in libcosimpy 0.0.6 does not read, and on pythonfmu controllers (see README.md,
"Controllers in other hosts").
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.controllers.native import native_design, native_start_values
from reports.cli import main
from validation import truth

HELPER = Path(__file__).resolve().parent / "libcosim_run.py"
STATES = truth.STATE_NAMES
STEP, STOP = 0.01, 3.0  # s
RECORDED = [f"plant.{s}" for s in STATES] + ["controller.F"]


def libcosim(request: dict, folder: Path) -> pd.DataFrame:
    """The recorded signals of a libcosim run (see libcosim_run.py), by time."""
    request_path, result_path = folder / "request.json", folder / "result.json"
    request_path.write_text(json.dumps({"step": STEP, "stop": STOP, "record": RECORDED, **request}))
    completed = subprocess.run([sys.executable, str(HELPER), str(request_path), str(result_path)],
                               capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, f"libcosim failed ({completed.returncode}):\n{completed.stderr[-3000:]}"
    return pd.DataFrame(json.loads(result_path.read_text()))


def dipc_simulate_jacobi(plant: Path, controller: Path, start: dict[str, float], folder: Path) -> pd.DataFrame:
    """``dipc simulate --order jacobi`` on the same loop; also writes the SSP ``folder/loop.ssp``."""
    out = folder / "dipc.csv"
    settings = [f"--set={name}={value!r}" for name, value in start.items()]
    status = main(["simulate", "--plant", str(plant), "--controller", str(controller), *settings,
                   "--stop", str(STOP), "--step", str(STEP), "--order", "jacobi", "--out", str(out),
                   "--write-ssp", str(folder / "loop.ssp")])
    assert status == 0
    return pd.read_csv(out)


def assert_same_trajectories(peer: pd.DataFrame, suite: pd.DataFrame) -> None:
    steps = int(round(STOP / STEP))
    assert len(peer) == steps  # libcosim observes t = 0 .. STOP - STEP
    np.testing.assert_allclose(peer["time"], suite["time"][:steps], rtol=0, atol=1e-12)
    for signal in RECORDED:
        mine, theirs = peer[signal].to_numpy(), suite[signal].to_numpy()[:steps]
        scale = max(1.0, np.abs(theirs).max())
        assert np.abs(mine - theirs).max() <= 1e-12 * scale, signal
    assert np.abs(suite["plant.x"]).max() > 0.05  # the loop moved: the comparison is not of constants


def closed_loop_start(plant: Path, controller: Path, plant_start: dict[str, float]) -> dict[str, float]:
    """Start values of the loop: the controller's gains designed for the plant, x_ref = 0.2 m."""
    gains = native_start_values(native_design(controller), plant, {}, {"x_ref": 0.2})
    return {**{f"plant.{k}": v for k, v in plant_start.items()}, **{f"controller.{k}": v for k, v in gains.items()}}


@pytest.mark.parametrize("configuration, controller, plant_start", [
    ("inverted", "LqrController", {"theta1": 0.1, "theta2": -0.05}),
    ("gantry", "GantryController", {"theta1": 0.5, "theta2": 0.2}),
])
def test_libcosim_runs_the_plant_with_a_native_controller_as_dipc_simulate_jacobi(
        plant_fmus, native_controllers, tmp_path, configuration, controller, plant_start):
    plant, controller_fmu = plant_fmus[configuration, 2], native_controllers[controller, 2]
    start = closed_loop_start(plant, controller_fmu, plant_start)
    suite = dipc_simulate_jacobi(plant, controller_fmu, start, tmp_path)
    components = {"plant": {"fmu": str(plant), "start": {}}, "controller": {"fmu": str(controller_fmu), "start": {}}}
    for signal, value in start.items():
        component, variable = signal.split(".")
        components[component]["start"][variable] = value
    connections = [[f"plant.{s}", f"controller.{s}"] for s in STATES] + [["controller.F", "plant.F"]]
    peer = libcosim({"components": components, "connections": connections}, tmp_path)
    assert_same_trajectories(peer, suite)


def test_libcosim_runs_the_ssp_dipc_simulate_writes(plant_fmus, native_controllers, tmp_path):
    """The SSP from ``dipc simulate --write-ssp`` read by libcosim. libcosim applies an SSP's
    parameter values to parameters and inputs only, so the plant starts at rest here and the
    set-point x_ref = 0.2 m (a controller input) moves the loop."""
    plant, controller = plant_fmus["inverted", 2], native_controllers["LqrController", 2]
    suite = dipc_simulate_jacobi(plant, controller, closed_loop_start(plant, controller, {}), tmp_path)
    peer = libcosim({"ssp": str(tmp_path / "loop.ssp"),
                     "ssp_fmus": {"plant": str(plant), "controller": str(controller)}}, tmp_path)
    assert_same_trajectories(peer, suite)
