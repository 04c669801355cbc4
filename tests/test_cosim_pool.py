"""Reusing loaded FMU instances between co-simulations (fmi2Reset / fmi3Reset) changes nothing
in the results and skips the loading."""
import pandas as pd
import pytest

from cosim.config import Component, Scenario, SystemConfig
from cosim.master import simulate
from cosim.pool import InstancePool


@pytest.fixture(scope="module")
def lqr_controller(controllers):
    return controllers["LqrController"]


def closed_loop(plant, controller, theta1: float) -> SystemConfig:
    return SystemConfig((Component("controller", controller),
                         Component("plant", plant, start_values={"theta1": theta1})))


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_pooled_runs_equal_fresh_runs(plant_fmus, lqr_controller, version):
    plant = plant_fmus[("inverted", version)]
    scenario = Scenario(stop_time=2.0, step_size=1e-2)
    pool = InstancePool()
    try:
        pooled = [simulate(closed_loop(plant, lqr_controller, theta1), scenario, pool) for theta1 in (0.1, -0.2, 0.1)]
    finally:
        pool.close()
    fresh = [simulate(closed_loop(plant, lqr_controller, theta1), scenario) for theta1 in (0.1, -0.2)]
    # a reset instance starts from exactly the state of a new one: bit-identical results
    pd.testing.assert_frame_equal(pooled[0], fresh[0], check_exact=True)
    pd.testing.assert_frame_equal(pooled[1], fresh[1], check_exact=True)
    pd.testing.assert_frame_equal(pooled[2], fresh[0], check_exact=True)
    assert pool.reused >= 2  # the plant at least, in both later runs


def test_a_failed_run_is_not_reused(faulty_fmu):
    from cosim.errors import FmuCallError
    from faulty_fmu import BEHAVIOURS

    pool = InstancePool()
    failing = SystemConfig((Component("probe", faulty_fmu, start_values={"behaviour": BEHAVIOURS["error"]}),))
    healthy = SystemConfig((Component("probe", faulty_fmu, start_values={"behaviour": BEHAVIOURS["none"]}),))
    try:
        with pytest.raises(FmuCallError):
            simulate(failing, Scenario(stop_time=0.5, step_size=0.1), pool)
        result = simulate(healthy, Scenario(stop_time=1.0, step_size=0.1, extra_outputs=("probe.x",)), pool)
        assert pool.reused == 0
        assert result["probe.x"].iloc[-1] == pytest.approx(0.9 ** 10, rel=1e-12)
    finally:
        pool.close()
