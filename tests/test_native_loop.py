"""The stepping loop in C (cosim.native_loop) against the Python loop of the same master.

The Python loop is the reference: the C loop must give the same record to the last bit (NaN
where the Python loop has NaN), with every modifier of the master at work, in both coupling
orders and for FMI 2 and FMI 3, and report failures as the Python loop does.
"""
import numpy as np
import pytest

from cosim.config import Component, Connection, Disturbance, Saturation, Scenario, SensorNoise, SystemConfig
from cosim.errors import CosimConfigError, FmuCallError
from cosim.master import CoSimulation


def run_both(system: SystemConfig, scenario: Scenario):
    frames = {}
    for native in (False, True):
        with CoSimulation(system, scenario, native=native) as cosimulation:
            frames[native] = cosimulation.run()
            assert cosimulation.ran_natively is native
    return frames[False], frames[True]


def assert_bitwise_equal(python, native):
    assert list(python.columns) == list(native.columns)
    a, b = python.to_numpy(), native.to_numpy()
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    assert same.all(), f"first difference in row {np.argmin(same.all(axis=1))}"


def coupled_plants(plant_fmus, follower_version: int) -> SystemConfig:
    """Two native plants in a loop (the leader's angle pushes the follower's cart, the follower's
    cart position pushes back): every kind of transfer, a contiguous and a gathered input."""
    return SystemConfig(
        (Component("leader", plant_fmus["inverted", 2], start_values={"theta1": 0.2}),
         Component("follower", plant_fmus["gantry", follower_version], start_values={"theta1": 0.1})),
        connections=(Connection("leader.theta1", "follower.F"), Connection("leader.omega1", "follower.T1"),
                     Connection("follower.x", "leader.F"), Connection("follower.theta2", "leader.T2")))


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("follower_version", [2, 3], ids=["fmi2", "fmi3"])
def test_every_modifier_gives_the_python_loops_record_bit_for_bit(plant_fmus, order, follower_version):
    scenario = Scenario(
        stop_time=0.5, step_size=1e-3, order=order,
        noise=SensorNoise({"leader.theta1": 1e-2, "follower.x": 1e-3}, seed=7),
        disturbances=(Disturbance("leader.F", 0.1, 2.0, "step"), Disturbance("follower.F", 0.25, 0.05, "impulse"),
                      Disturbance("follower.T2", 0.2, 0.3)),  # unconnected: a constant slot of the bus
        saturations=(Saturation("leader.F", -0.5, 0.5), Saturation("follower.F", -1.0, 1.0)),
        delayed_inputs=("leader.F", "follower.T1"),
        extra_outputs=("leader.totalEnergy",))
    python, native = run_both(coupled_plants(plant_fmus, follower_version), scenario)
    assert_bitwise_equal(python, native)
    # the modifiers acted: the saturation bound was reached, the impulse passed through
    assert python["leader.F"].abs().max() == 0.5
    assert python["follower.F"].abs().max() == 1.0


def test_unmodified_inputs_read_straight_from_the_bus(plant_fmus):
    python, native = run_both(coupled_plants(plant_fmus, 2), Scenario(stop_time=0.3, step_size=1e-3))
    assert_bitwise_equal(python, native)


def test_a_python_controller_runs_the_python_loop_and_native_true_says_why(plant_fmus, controllers):
    system = SystemConfig((Component("controller", controllers["LqrController"]),
                           Component("plant", plant_fmus["inverted", 2], start_values={"theta1": 0.1})))
    scenario = Scenario(stop_time=0.01, step_size=1e-3)
    with CoSimulation(system, scenario) as cosimulation:
        cosimulation.run()
        assert not cosimulation.ran_natively
    with pytest.raises(CosimConfigError, match=r"native loop .*controller must run in Python"):
        with CoSimulation(system, scenario, native=True) as cosimulation:
            cosimulation.run()


@pytest.mark.parametrize("behaviour, status", [("discard", 2), ("error", 3)])
def test_a_failing_step_in_the_native_loop_names_the_fmu_status_and_time(faulty_fmu, behaviour, status):
    from faulty_fmu import BEHAVIOURS

    system = SystemConfig((Component("probe", faulty_fmu, start_values={
        "behaviour": BEHAVIOURS[behaviour], "fault_time": 0.3}),))
    with pytest.raises(FmuCallError, match=rf"FaultyProbe\.fmu: fmi2DoStep returned status {status} at t = 0\.3 s"):
        with CoSimulation(system, Scenario(stop_time=1.0, step_size=0.1), native=True) as cosimulation:
            cosimulation.run()
