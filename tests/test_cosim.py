"""Closed-loop behaviour of the co-simulation master with the suite's plant and controller FMUs.

Independent truths: the linearisation's closed-loop prediction ``expm((A - bK) t) s0`` with
``K`` solved here by scipy (not read from the controller), a monolithic reference in which
plant and control law are one ODE integrated by scipy at tight tolerance, the unstable
upright equilibrium, and simple arithmetic for the signal modifiers.
"""
from __future__ import annotations

from ctypes import POINTER, c_double

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from design import lqr_gain
from cosim.config import Component, CouplingOrder, Interface, Scenario, SystemConfig
from cosim.master import simulate
from validation import truth

STATES = truth.STATE_NAMES  # the suite's state order, SI units
PLANT_STATES = [f"plant.{s}" for s in STATES]


@pytest.fixture(scope="session")
def design(upright):
    """(A, b, K) about upright: the linearisation in STATES order, its force column, and the LQR
    gain for the controller's documented default weights, solved here independently of the FMU."""
    a, b = upright
    return a, b, lqr_gain(a, b)


def closed_loop(plant, controller, plant_start=None, controller_start=None, interface=None) -> SystemConfig:
    """Controller first: under Gauss–Seidel it acts on the current measurement."""
    return SystemConfig((Component("controller", controller, start_values=controller_start or {}),
                         Component("plant", plant, interface=interface, start_values=plant_start or {})))


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("interface", [Interface.CO_SIMULATION, Interface.MODEL_EXCHANGE])
def test_lqr_brings_theta1_back_upright(plant_fmus, controllers, fmi_version, interface):
    # Tolerance 1e-3 on every state (SI units) at 10 s: the requirement. Model
    # Exchange: the master integrates the plant with CVode between communication points.
    system = closed_loop(plant_fmus[("inverted", fmi_version)], controllers["LqrController"], {"theta1": 0.1},
                         interface=interface)
    result = simulate(system, Scenario(stop_time=10.0, step_size=1e-3))
    final = result[PLANT_STATES].iloc[-1].abs()
    assert (final < 1e-3).all(), final.to_dict()


def test_small_angles_follow_the_linear_closed_loop(plant_fmus, controllers, design):
    # theta1(0) = 1e-3 rad: nonlinear terms are O(theta²), 1e-3 relative. The controller holds
    # its force over each 1 ms step (zero-order hold), which acts like a delay of h/2; with the
    # fastest closed-loop pole at |lambda| ~ 8.3 /s that deviates by ~|lambda| h/2 ~ 0.4 % of
    # the response. Tolerance: 2 % of each state's peak; a wrong gain deviates by O(100 %).
    a, b, gain = design
    theta0 = 1e-3
    system = closed_loop(plant_fmus[("inverted", 2)], controllers["LqrController"], {"theta1": theta0})
    result = simulate(system, Scenario(stop_time=5.0, step_size=1e-3)).iloc[::10]
    initial = np.zeros(6)
    initial[1] = theta0
    sample = result["time"].iloc[1] - result["time"].iloc[0]
    transition = expm((a - b @ gain) * sample)  # expm((A - bK) t) on the uniform sample grid
    predicted = [initial]
    for _ in range(len(result) - 1):
        predicted.append(transition @ predicted[-1])
    predicted = np.array(predicted)
    simulated = result[PLANT_STATES].to_numpy()
    peak = np.abs(predicted).max(axis=0)
    deviation = np.abs(simulated - predicted).max(axis=0)
    assert (deviation <= 0.02 * peak).all(), dict(zip(STATES, deviation / peak))


def test_with_zero_force_the_pendulum_falls(plant_fmus, controllers):
    # Upright is unstable (eigenvalue +6.8 /s for the default plant): from 0.01 rad the first
    # link passes the horizontal (pi/2 rad) within 3 s. The force must stay exactly zero.
    system = closed_loop(plant_fmus[("inverted", 2)], controllers["OpenLoopController"], {"theta1": 0.01},
                         {"mode": 0})
    result = simulate(system, Scenario(stop_time=3.0, step_size=1e-3))
    assert (result["controller.F"] == 0.0).all()
    assert result["plant.theta1"].abs().max() > np.pi / 2


def test_gantry_controller_reaches_set_point_with_bounded_sway(plant_fmus, controllers):
    # Set-point 1 m. Required: within 1 mm after 15 s; sway below 0.1 rad (5.7 deg) throughout
    # and below 1e-4 rad over the last 5 s (little residual sway).
    system = closed_loop(plant_fmus[("gantry", 2)], controllers["GantryController"], controller_start={"x_ref": 1.0})
    result = simulate(system, Scenario(stop_time=20.0, step_size=1e-3))
    settled = result[result["time"] >= 15.0]
    sway = result[["plant.theta1", "plant.theta2"]].abs()
    assert (settled["plant.x"] - 1.0).abs().max() < 1e-3
    assert sway.to_numpy().max() < 0.1
    assert settled[["plant.theta1", "plant.theta2"]].abs().to_numpy().max() < 1e-4


class MonolithicReference:
    """Plant (Model Exchange FMU) and control law ``F = -K s`` as one ODE, integrated by scipy.

    No communication step: the force is continuous in time, so the co-simulation's deviation
    from this solution is its coupling error alone (same plant equations, same gain).
    """

    def __init__(self, plant_fmu, gain, unzip_dir):
        description = read_model_description(str(plant_fmu))
        self.fmu = FMU2Model(guid=description.guid, unzipDirectory=extract(str(plant_fmu), str(unzip_dir)),
                             modelIdentifier=description.modelExchange.modelIdentifier, instanceName="reference")
        # The continuous-state vector is in ModelStructure order: permute to and from STATES.
        fmu_order = [d.variable.derivative.name for d in description.derivatives]
        self.to_fmu = np.array([STATES.index(name) for name in fmu_order])
        self.from_fmu = np.argsort(self.to_fmu)
        self.force_vr = [next(v.valueReference for v in description.modelVariables if v.name == "F")]
        self.gain = gain.ravel()
        self.state_count = len(STATES)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()

    def rhs(self, time, state):
        self.fmu.setTime(time)
        fmu_state = np.ascontiguousarray(state[self.to_fmu])
        self.fmu.setContinuousStates(fmu_state.ctypes.data_as(POINTER(c_double)), self.state_count)
        self.fmu.setReal(self.force_vr, [-float(self.gain @ state)])
        derivatives = np.empty(self.state_count)
        self.fmu.getDerivatives(derivatives.ctypes.data_as(POINTER(c_double)), self.state_count)
        return derivatives[self.from_fmu]

    def solve(self, initial, times):
        solution = solve_ivp(self.rhs, (times[0], times[-1]), initial, method="DOP853", t_eval=times,
                             rtol=1e-12, atol=1e-12)
        assert solution.success, solution.message
        return solution.y.T

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("order", [CouplingOrder.GAUSS_SEIDEL, CouplingOrder.JACOBI])
def test_coupling_error_is_first_order_in_the_step(plant_fmus, controllers, design, tmp_path, order):
    # The plant runs as Model Exchange under CVode at rtol 1e-10, so the co-simulation's
    # deviation from the monolithic reference is the zero-order hold of the force: O(h).
    # Observed order between successive halvings of h must lie in [0.8, 1.2] (1 expected;
    # the band allows the O(h²) remainder at the largest step).
    _, _, gain = design
    plant = plant_fmus[("inverted", 2)]
    stop, compare_every = 2.0, 0.04  # s; a grid shared by every step size
    initial = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
    times = np.arange(0.0, stop + 1e-12, compare_every)
    reference = MonolithicReference(plant, gain, tmp_path / "reference")
    try:
        expected = reference.solve(initial, times)
    finally:
        reference.close()
    system = closed_loop(plant, controllers["LqrController"], {"theta1": 0.1}, interface=Interface.MODEL_EXCHANGE)
    errors = []
    steps = (0.01, 0.005, 0.0025, 0.00125)  # s; larger steps are outside the asymptotic range
    for step in steps:
        result = simulate(system, Scenario(stop_time=stop, step_size=step, order=order, relative_tolerance=1e-10))
        stride = int(round(compare_every / step))
        errors.append(np.abs(result[PLANT_STATES].to_numpy()[::stride] - expected).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert ((orders > 0.8) & (orders < 1.2)).all(), dict(zip(steps, errors))
