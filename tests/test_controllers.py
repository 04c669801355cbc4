"""The suite's controller FMUs: gains designed inside the FMU, excitation signals, the build cache.

Truths computed here: the LQR gain's optimality (the Riccati residual of its closed-loop cost
from a Lyapunov equation), its closed-loop stability and an independent design
(tests/design.py), the eigenvalues of ``A - bK`` for pole placement, and the closed-form step
and chirp signals.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from scipy.linalg import solve_continuous_lyapunov

from design import LQR_DEFAULT_FORCE_WEIGHT, LQR_DEFAULT_STATE_WEIGHTS, force_model, lqr_gain
from cosim.config import Component, Scenario, SystemConfig
from cosim.controllers import build_controllers
from cosim.master import simulate
from validation import truth

STATES = truth.STATE_NAMES  # the suite's state order, SI units


def initialised_values(fmu_path, start_values: dict, names, tmp_path) -> np.ndarray:
    """Values of ``names`` after initialisation with ``start_values`` (fmpy, no master)."""
    description = read_model_description(str(fmu_path))
    references = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(fmu_path), str(tmp_path / "unzipped")),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="probe")
    fmu.instantiate()
    try:
        for name, value in start_values.items():
            fmu.setReal([references[name]], [value])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        return np.array(fmu.getReal([references[n] for n in names]))
    finally:
        fmu.terminate()
        fmu.freeInstance()


GAIN_NAMES = [f"K_{s}" for s in STATES]


@pytest.mark.parametrize("weights", [{}, {"q_theta1": 400.0, "r_F": 0.5}])
def test_lqr_gain_is_optimal_for_the_weight_parameters(controllers, upright, tmp_path, weights):
    """Three independent facts about the FMU's gain K, none from the controller's own Riccati call:
    the closed loop is stable; K is optimal (the cost matrix P_K of the closed loop, from a
    Lyapunov equation, satisfies the Riccati equation and gives K = R^-1 b' P_K); and K equals
    the tests' own design from the Hamiltonian's stable subspace (tests/design.py)."""
    a, b = upright
    defaults = dict(zip([f"q_{s}" for s in STATES], LQR_DEFAULT_STATE_WEIGHTS), r_F=LQR_DEFAULT_FORCE_WEIGHT)
    chosen = {**defaults, **weights}
    q, r = np.diag([chosen[f"q_{s}"] for s in STATES]), np.array([[chosen["r_F"]]])
    gain = initialised_values(controllers["LqrController"], weights, GAIN_NAMES, tmp_path)[None, :]

    closed_loop = a - b @ gain
    assert np.linalg.eigvals(closed_loop).real.max() < -0.1  # stable, with margin (slowest mode ~ -1 /s)
    # cost of the closed loop: A_cl' P + P A_cl + Q + K' R K = 0 (unique for a stable A_cl)
    cost = solve_continuous_lyapunov(closed_loop.T, -(q + gain.T @ r @ gain))
    residual = a.T @ cost + cost @ a - cost @ b @ np.linalg.solve(r, b.T @ cost) + q
    # 1e-8 of |P|: both the Lyapunov solve and a gain exact to ~1e-12 leave residuals near round-off
    # times the conditioning (|A| |P| ~ 1e4 |P| eps); a gain 1e-6 off leaves ~1e-6 |P|
    assert np.abs(residual).max() < 1e-8 * np.abs(cost).max()
    np.testing.assert_allclose(gain, np.linalg.solve(r, b.T @ cost), rtol=1e-8)
    # the Hamiltonian eigenvectors' P is as exact as their conditioning: 1e-7 relative
    np.testing.assert_allclose(gain.ravel(), lqr_gain(a, b, np.diag(q), r[0, 0]).ravel(), rtol=1e-7)


@pytest.mark.parametrize("state_weights, force_weight", [
    (LQR_DEFAULT_STATE_WEIGHTS, LQR_DEFAULT_FORCE_WEIGHT), ((10.0, 400.0, 100.0, 1.0, 1.0, 1.0), 0.5),
    ((1.0,) * 6, 1.0)])
def test_the_numpy_riccati_solve_equals_scipys(upright, state_weights, force_weight):
    """The controllers solve the Riccati equation with numpy alone (no scipy import in the FMU);
    scipy's solve_continuous_are (QZ on the extended pencil) is the truth. 1e-12 relative to the
    largest entry: both are backward stable, and the Newton refinement leaves P at round-off times
    the conditioning of this 6-state problem (~1e-13 seen for these weights; weights spread over
    six decades or more leave both solvers ~1e-11 apart, as far as their conditioning allows)."""
    from scipy.linalg import solve_continuous_are

    from cosim.controllers.controller_base import stabilising_riccati_solution

    a, b = upright
    q, r = np.diag(state_weights), np.array([[force_weight]])
    expected = solve_continuous_are(a, b, q, r)
    np.testing.assert_allclose(stabilising_riccati_solution(a, b, q, r), expected, rtol=0,
                               atol=1e-12 * np.abs(expected).max())


def test_a_riccati_equation_without_a_stabilising_solution_is_refused(upright):
    """No weight on the cart's position or speed: the cart's double integrator is a mode Q does
    not see, the Hamiltonian has eigenvalues at 0 and no gain is optimal (scipy refuses it too)."""
    from cosim.controllers.controller_base import stabilising_riccati_solution

    a, b = upright
    with pytest.raises(ValueError, match="no stabilising solution"):
        stabilising_riccati_solution(a, b, np.diag([0.0, 100.0, 100.0, 0.0, 0.0, 0.0]), np.array([[0.01]]))


@pytest.mark.parametrize("poles", [(-1.5, -2.0, -2.5, -3.0, -3.5, -4.0), (-0.5, -0.6, -0.7, -0.8, -0.9, -1.0),
                                   (-0.1, -1.0, -3.0, -10.0, -30.0, -100.0)])
def test_the_numpy_pole_placement_equals_scipys(upright, poles):
    """The controllers place poles with numpy alone (no scipy.signal import in the FMU);
    scipy.signal.place_poles is the truth. With one input the gain is unique, so both differ by
    round-off times the conditioning of the eigenvector matrix: 1e-10 relative per entry holds
    with margin (~3e-11 seen for the clustered poles, ~1e-13 for the defaults)."""
    from scipy.signal import place_poles

    from cosim.controllers.controller_base import pole_placement_gain

    a, b = upright
    np.testing.assert_allclose(pole_placement_gain(a, b, poles), place_poles(a, b, np.array(poles)).gain_matrix,
                               rtol=1e-10, atol=0)


#: Designs the gain from the modules and linearisation of a controller FMU's resources/, imported
#: top-level as inside the FMU, then prints the scipy modules that were loaded, as JSON.
RESOURCES_DESIGN_SCRIPT = """
import json, sys
from controller_base import LINEARISATION_FILE, load_linearisation
from pole_placement import DEFAULT_POLES, pole_placement_gain
pole_placement_gain(*load_linearisation(LINEARISATION_FILE), DEFAULT_POLES)
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] == "scipy")))
"""


def test_the_pole_placement_fmu_designs_its_gain_without_scipy(controllers, tmp_path):
    """Importing scipy.signal would cost every start of the FMU more than its whole simulation."""
    resources = Path(extract(str(controllers["PolePlacementController"]), str(tmp_path / "unzipped"))) / "resources"
    run = subprocess.run([sys.executable, "-c", RESOURCES_DESIGN_SCRIPT], cwd=resources, capture_output=True,
                         text=True, timeout=60, env={"PYTHONPATH": str(resources), "PATH": "/usr/bin:/bin"})
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout) == []


def test_a_repeated_pole_is_refused(upright):
    """One input places each closed-loop pole once (the eigenvectors of a repeated pole coincide)."""
    from cosim.controllers.controller_base import pole_placement_gain

    with pytest.raises(ValueError, match=r"poles must be distinct .*got -2 \[1/s\] more than once"):
        pole_placement_gain(*upright, (-1.0, -2.0, -2.0, -3.0, -4.0, -5.0))


@pytest.mark.parametrize("poles", [(-1.5, -2.0, -2.5, -3.0, -3.5, -4.0), (-1.0, -2.0, -3.0, -4.0, -5.0, -6.0)])
def test_pole_placement_puts_the_closed_loop_poles_at_the_parameters(controllers, upright, tmp_path, poles):
    # Eigenvalues of A - bK, sorted, within 1e-6 relative: place_poles is exact up to the
    # conditioning of the eigenvalue problem for these well-separated real poles.
    a, b = upright
    gain = initialised_values(controllers["PolePlacementController"],
                              {f"pole{i}": p for i, p in enumerate(poles, start=1)}, GAIN_NAMES, tmp_path)
    eigenvalues = np.sort(np.linalg.eigvals(a - b @ gain[None, :]).real)
    np.testing.assert_allclose(eigenvalues, np.sort(poles), rtol=1e-6)


def test_pole_placement_brings_theta1_back_upright(plant_fmus, controllers):
    # Slowest pole -1.5 /s: from 0.1 rad the states decay well below 1e-3 in 10 s.
    system = SystemConfig((Component("controller", controllers["PolePlacementController"]),
                           Component("plant", plant_fmus[("inverted", 2)], start_values={"theta1": 0.1})))
    result = simulate(system, Scenario(stop_time=10.0, step_size=1e-3))
    assert (result[[f"plant.{s}" for s in STATES]].iloc[-1].abs() < 1e-3).all()


def open_loop_force(controllers, plant_fmus, parameters: dict, step: float = 1e-2, stop: float = 3.0):
    """(times at which each force was computed, force) of the open-loop FMU driving the gantry.

    Row k of ``controller.F`` is the FMU's output after its step from t_(k-1) (row 0: after
    initialisation, computed at t_0), so it is the force at t_(k-1)."""
    system = SystemConfig((Component("controller", controllers["OpenLoopController"], start_values=parameters),
                           Component("plant", plant_fmus[("gantry", 2)])))
    result = simulate(system, Scenario(stop_time=stop, step_size=step))
    computed_at = np.concatenate([[0.0], result["time"].to_numpy()[:-1]])
    return computed_at, result["controller.F"].to_numpy()


def test_open_loop_step(controllers, plant_fmus):
    times, force = open_loop_force(controllers, plant_fmus, {"mode": 1, "amplitude": 2.5, "step_time": 1.0})
    np.testing.assert_array_equal(force, np.where(times >= 1.0, 2.5, 0.0))


def test_open_loop_chirp(controllers, plant_fmus):
    # Closed form of the linear sweep, to rounding (1e-12 N).
    parameters = {"mode": 2, "amplitude": 3.0, "chirp_f0": 0.2, "chirp_f1": 1.5, "chirp_duration": 2.0}
    times, force = open_loop_force(controllers, plant_fmus, parameters)
    rate = (1.5 - 0.2) / 2.0
    expected = np.where(times < 2.0, 3.0 * np.sin(2 * math.pi * (0.2 * times + 0.5 * rate * times**2)), 0.0)
    np.testing.assert_allclose(force, expected, rtol=0, atol=1e-12)


def test_build_controllers_rebuilds_nothing_unchanged(plant_fmus, controllers):
    before = {name: path.stat().st_mtime_ns for name, path in controllers.items()}
    plant_dir = plant_fmus[("inverted", 2)].parent.parent
    again = build_controllers(plant_dir, plant_dir.parent / "test-cosim")
    assert {path.stem: path.stat().st_mtime_ns for path in again} == before
    assert {p.stem for p in again} == {"LqrController", "PolePlacementController", "OpenLoopController",
                                       "GantryController"}


def test_gains_are_designed_for_the_plant_parameters_built_for(plant_fmus, tmp_path_factory, tmp_path):
    # A heavier cart and lighter tip: the gain must be the Riccati solution of *that* plant's
    # linearisation (1e-8 relative, as above) and hold that plant upright.
    parameters = {"m1": 2.0, "m3": 0.5}
    plant = plant_fmus[("inverted", 2)]
    built = {p.stem: p for p in build_controllers(plant.parent.parent, tmp_path_factory.mktemp("heavy_cart"),
                                                  plant_parameters=parameters)}
    expected = lqr_gain(*force_model(plant, parameters)).ravel()
    gain = initialised_values(built["LqrController"], {}, GAIN_NAMES, tmp_path)
    np.testing.assert_allclose(gain, expected, rtol=1e-8)
    system = SystemConfig((Component("controller", built["LqrController"]),
                           Component("plant", plant, start_values={**parameters, "theta1": 0.1})))
    result = simulate(system, Scenario(stop_time=10.0, step_size=1e-3))
    assert (result[[f"plant.{s}" for s in STATES]].iloc[-1].abs() < 1e-3).all()


def test_a_controller_refusing_its_parameters_fails_its_first_step_with_the_reason(plant_fmus, controllers):
    """The refusal is logged leaving initialisation and fails the first step (PythonFMU gives an
    exception no safe way out of initialisation); the interpreter stays sound for the next run."""
    from cosim.errors import FmuCallError

    plant = Component("plant", plant_fmus[("gantry", 2)])
    refusing = SystemConfig((Component("controller", controllers["OpenLoopController"], start_values={"mode": 7}),
                             plant))
    with pytest.raises(FmuCallError, match=r"OpenLoopController\.fmu: fmi2DoStep returned status 2 at t = 0 s; the FMU logged:\n    .*"
                                           r"OpenLoopController: leaving initialisation failed: ValueError: "
                                           r"OpenLoopController: mode must be 0, 1 or 2, got 7"):
        simulate(refusing, Scenario(stop_time=0.1))
    healthy = simulate(SystemConfig((Component("controller", controllers["OpenLoopController"]), plant)),
                       Scenario(stop_time=0.1))
    assert (healthy["controller.F"] == 0.0).all()  # mode 0: zero force, exactly


@pytest.mark.parametrize("controller, start_values, reason", [
    ("LqrController", {"q_x": -1.0}, r"LQR weights: expected q_<state> >= 0 and r_F > 0, got q_x = -1"),
    ("LqrController", {"r_F": 0.0}, r"LQR weights: expected q_<state> >= 0 and r_F > 0, got r_F = 0"),
    ("PolePlacementController", {"pole1": 2.0}, r"closed-loop poles must be negative \(a stable loop\), got pole1 = 2"),
])
def test_a_design_that_cannot_stabilise_is_refused_with_the_parameter(plant_fmus, controllers, controller,
                                                                       start_values, reason):
    """A negative LQR weight or a zero force weight makes the cost unbounded, and a pole at +2 /s
    asks for an unstable loop: each ran before, exit 0, to x = -4644 m (q_x = -1, theta1 = 0.1)."""
    from cosim.errors import FmuCallError

    system = SystemConfig((Component("controller", controllers[controller], start_values=start_values),
                           Component("plant", plant_fmus[("inverted", 2)], start_values={"theta1": 0.1})))
    with pytest.raises(FmuCallError, match=f"leaving initialisation failed: ValueError: {reason}"):
        simulate(system, Scenario(stop_time=0.1))


@pytest.fixture(scope="module")
def raising_controller(tmp_path_factory) -> Path:
    """The test controller of tests/data/controllers, built like the suite's (pythonfmu imports
    the source with its folder on the path: the shared base goes next to it)."""
    import shutil

    from cosim.controllers import SOURCE_DIRECTORY, ControllerSpec, _build_one

    folder = tmp_path_factory.mktemp("raising")
    source = shutil.copy(Path(__file__).resolve().parent / "data" / "controllers" / "raising_controller.py", folder)
    base = shutil.copy(SOURCE_DIRECTORY / "controller_base.py", folder)
    _build_one(ControllerSpec("RaisingController", (source, base), None), None, folder / "RaisingController.fmu")
    return folder / "RaisingController.fmu"


def test_a_control_law_that_raises_fails_its_step_with_the_reason(plant_fmus, controllers, raising_controller):
    """In this process: the exception never reaches PythonFMU, so the interpreter stays sound
    and the next co-simulation runs normally."""
    from cosim.errors import FmuCallError

    plant = Component("plant", plant_fmus[("inverted", 2)], start_values={"theta1": 0.1})
    failing = SystemConfig((Component("controller", raising_controller, start_values={"fail_time": 0.05}), plant))
    with pytest.raises(FmuCallError, match=r"RaisingController\.fmu: fmi2DoStep returned status 2 at t = 0\.05 s; the FMU logged:\n    .*"
                                           r"RaisingController: the force at t = 0\.05 s failed: ZeroDivisionError"):
        simulate(failing, Scenario(stop_time=0.1, step_size=1e-2))
    healthy = SystemConfig((Component("controller", controllers["LqrController"]), plant))
    before = simulate(healthy, Scenario(stop_time=0.1, step_size=1e-2))
    with pytest.raises(FmuCallError, match=r"RaisingController\.fmu: fmi2DoStep returned status 2 at t = 0\.05 s"):
        simulate(failing, Scenario(stop_time=0.1, step_size=1e-2))
    after = simulate(healthy, Scenario(stop_time=0.1, step_size=1e-2))
    pd.testing.assert_frame_equal(after, before, check_exact=True)


def test_a_design_for_a_plant_that_is_no_pendulum_says_what_the_plant_lacks():
    """A cart-pole driven by a motor voltage (states x, i, theta, v, omega; input u): dipc
    simulate with a native controller printed "'theta1' is not in list"."""
    from cosim.controllers.controller_base import force_model

    with pytest.raises(ValueError, match=r"^the plant has no theta1, theta2, omega1, omega2, F \(states x, i, theta, "
                                         r"v, omega; inputs u\): the gain is designed for the cart double pendulum$"):
        force_model(np.zeros((5, 5)), np.zeros((5, 1)), ["x", "i", "theta", "v", "omega"], ["u"])
