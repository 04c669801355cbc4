"""Events (fmu.events and the C wrapper's event handling): when, reinit, pre, edge, sample."""
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmu.build import build_package
from fmu.errors import UnsupportedModelError
from fmu.frontend import load_package
from fmu.symbolic import explicit_model
from model_files import write_model

PACKAGE = Path(__file__).resolve().parent / "modelica" / "EventsAndIndex"
# Built once, then reused while the source and the exporter are unchanged (content hash).
FMU_DIR = Path(__file__).resolve().parents[1] / "build" / "test-fmus-events-and-index"
MODELS = ["EventsAndIndex.BouncingBall", "EventsAndIndex.HysteresisController", "EventsAndIndex.SampledController",
          "EventsAndIndex.EventOperators"]
INTERFACES = [(2, "ModelExchange"), (2, "CoSimulation"), (3, "ModelExchange"), (3, "CoSimulation")]


@pytest.fixture(scope="module")
def fmus() -> dict:
    """{(short model name, FMI version): Path}."""
    return {(b.model_name.split(".")[-1], b.fmi_version): b.path for b in build_package(PACKAGE, FMU_DIR, MODELS)}


def simulate(path: Path, interface: str, stop_time: float, output=None) -> np.ndarray:
    return simulate_fmu(str(path), fmi_type=interface, stop_time=stop_time, output_interval=0.01,
                        relative_tolerance=1e-10, record_events=False, output=output)


@pytest.mark.parametrize("version, interface", INTERFACES)
def test_bouncing_ball_bounces_at_the_analytic_times(fmus, version, interface):
    """Dropped from h0 = 1 m with e = 0.8: the k-th bounce is at t1 = sqrt(2 h0 / g) plus the
    flights 2 e^j v1 / g, v1 = sqrt(2 g h0). The FMU's bounce times are read back from its
    outputs: between bounces the motion is ballistic, so (h, v) at any output point gives the
    time since the last bounce, tau = (sqrt(v^2 + 2 g h) - v) / g."""
    path = fmus[("BouncingBall", version)]
    assert validate_fmu(str(path)) == []
    h0, e, g = 1.0, 0.8, 9.81
    v1 = np.sqrt(2 * g * h0)
    bounces = np.sqrt(2 * h0 / g) + np.concatenate([[0.0], np.cumsum(2 * e ** np.arange(1, 12) * v1 / g)])
    result = simulate(path, interface, 3.0)
    t, h, v = result["time"], result["h"], result["v"]
    after_first = (t > bounces[0] + 1e-6) & (np.min(np.abs(t[:, None] - bounces[None, :]), axis=1) > 1e-6)
    last_bounce = t[after_first] - (np.sqrt(v[after_first] ** 2 + 2 * g * h[after_first]) - v[after_first]) / g
    expected = bounces[np.searchsorted(bounces, t[after_first]) - 1]
    assert len(np.unique(expected)) == 6  # all six bounces before 3 s are seen
    # both integrators at rtol 1e-10, the crossing located to 1e-13 s (CS) or by CVode (ME),
    # plus the indicator's hysteresis (1e-9 m at 4 m/s): 1e-8 s is what the issue asks
    np.testing.assert_allclose(last_bounce, expected, atol=1e-8)
    assert np.all(h > -1e-8)  # the ball never falls through the floor


def hysteresis_reference(t: np.ndarray):
    """T(t) and the heater's state of the thermostat model, switching analytically: the room
    relaxes towards 27 degC (heater on) or 7 degC (off) with tau = 2 s, and the switches happen
    where the exponential reaches 19 degC (off) or 15 degC (on)."""
    tau, ambient, heated, low, high = 2.0, 7.0, 27.0, 15.0, 19.0
    switches, heating, start, temperature = [0.0], [True], 0.0, 12.0
    while start < t[-1]:
        goal, threshold = (heated, high) if heating[-1] else (ambient, low)
        start += tau * np.log((goal - temperature) / (goal - threshold))
        temperature = threshold
        switches.append(start)
        heating.append(not heating[-1])
    index = np.searchsorted(switches, t, side="right") - 1
    on = np.array(heating)[index]
    at_switch = np.r_[12.0, [low if h else high for h in heating[1:]]][index]
    goal = np.where(on, heated, ambient)
    elapsed = t - np.array(switches)[index]
    return goal + (at_switch - goal) * np.exp(-elapsed / tau), on, np.array(switches[1:]), np.array(heating[1:])


@pytest.mark.parametrize("version, interface", INTERFACES)
def test_hysteresis_controller_switches_where_the_thresholds_are_crossed(fmus, version, interface):
    path = fmus[("HysteresisController", version)]
    assert validate_fmu(str(path)) == []
    result = simulate(path, interface, 20.0, output=["T", "heating", "switchOns"])
    temperature, on, switches, heating_after = hysteresis_reference(result["time"])
    # both integrators at rtol 1e-10 on a state of 20 degC over 20 s and 12 switches: 1e-6 K;
    # a switch late by dt would show as |dT/dt| dt ~ 4 K/s dt, so the switches hold to ~1e-7 s
    np.testing.assert_allclose(result["T"], temperature, atol=1e-6)
    away = np.min(np.abs(result["time"][:, None] - switches[None, :]), axis=1) > 1e-6
    np.testing.assert_array_equal(result["heating"][away], on[away].astype(float))
    # edge(heating > 0.5) counts the switch-ons after the start (the heater starts on)
    switch_ons = np.array([np.sum((switches <= t) & heating_after) for t in result["time"]])
    np.testing.assert_array_equal(result["switchOns"][away], switch_ons[away])


@pytest.mark.parametrize("version, interface", INTERFACES)
def test_sampled_controller_holds_its_input_between_samples(fmus, version, interface):
    """x' = -a x + u with u = k (r - x(t_k)) held from each sample t_k = 0.1 k s: solved exactly
    interval by interval, x(t) = u/a + (x(t_k) - u/a) exp(-a (t - t_k))."""
    path = fmus[("SampledController", version)]
    assert validate_fmu(str(path)) == []
    a, k, r, period = 1.0, 2.0, 1.0, 0.1
    result = simulate(path, interface, 2.0, output=["x", "u"])
    t = result["time"]
    samples = np.arange(0, 2.0 + 1e-9, period)
    x_at_sample, u_held = [0.0], []
    for _ in samples:
        u = k * (r - x_at_sample[-1])
        u_held.append(u)
        x_at_sample.append(u / a + (x_at_sample[-1] - u / a) * np.exp(-a * period))
    index = np.minimum(np.floor(t / period + 1e-9).astype(int), len(samples) - 1)
    u_expected = np.array(u_held)[index]
    x_expected = u_expected / a + (np.array(x_at_sample)[index] - u_expected / a) * np.exp(-a * (t - samples[index]))
    # integrators at rtol 1e-10 over 20 sample periods of an O(1) state
    np.testing.assert_allclose(result["x"], x_expected, atol=1e-8)
    between = np.abs(t / period - np.round(t / period)) > 1e-6
    np.testing.assert_allclose(result["u"][between], u_expected[between], atol=1e-8)


@pytest.mark.parametrize("version, interface", INTERFACES)
def test_initial_and_change_fire_where_they_should(fmus, version, interface):
    """x = sin(t) with a hysteresis of +-0.5: `high` changes at pi/6, 7 pi/6, 13 pi/6 and 19 pi/6
    (four changes before 10 s), each counted by when change(high); initial() sets started."""
    path = fmus[("EventOperators", version)]
    assert validate_fmu(str(path)) == []
    result = simulate(path, interface, 10.0, output=["x", "high", "changes", "started"])
    t = result["time"]
    switches = np.array([1, 7, 13, 19]) * np.pi / 6
    away = np.min(np.abs(t[:, None] - switches[None, :]), axis=1) > 1e-6
    np.testing.assert_array_equal(result["changes"][away], np.searchsorted(switches, t[away]))
    np.testing.assert_array_equal(result["high"][away], np.searchsorted(switches, t[away]) % 2)
    assert np.all(result["started"] == 1.0)


def test_terminal_fires_in_the_update_that_terminate_runs(fmus, tmp_path):
    path = fmus[("EventOperators", 2)]
    description = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    slave = FMU2Slave(guid=description.guid, unzipDirectory=extract(str(path), str(tmp_path)),
                      modelIdentifier=description.coSimulation.modelIdentifier, instanceName="terminal")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.0)
    assert slave.getReal([vr["finished"], vr["started"]]) == [0.0, 1.0]
    slave.terminate()
    assert slave.getReal([vr["finished"]]) == [1.0]
    slave.freeInstance()


def test_event_indicators_and_discrete_variables_are_declared(fmus):
    for version in (2, 3):
        description = read_model_description(str(fmus[("HysteresisController", version)]))
        assert description.numberOfEventIndicators == 3  # T > T_high, T < T_low, heating > 0.5
        variables = {v.name: v for v in description.modelVariables}
        assert variables["heating"].variability == "discrete"
        assert variables["switchOns"].variability == "discrete"
        assert not any(name.startswith(("pre[", "relation[")) for name in variables)  # the machinery stays inside


def test_reinit_of_a_variable_that_is_not_a_state_is_refused(tmp_path):
    folder = write_model(tmp_path, "model Broken\n  Real x(start = 1);\n  Real y;\nequation\n  der(x) = -x;\n"
                                   "  y = 2*x;\n  when x < 0.5 then\n    reinit(y, 1);\n  end when;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"reinit\(y, …\): 'y' is not a state"):
        explicit_model(load_package(folder), "Broken")


def test_a_discrete_variable_without_a_when_equation_is_refused(tmp_path):
    folder = write_model(tmp_path, "model Broken\n  Real x(start = 1);\n  discrete Real u;\nequation\n"
                                   "  der(x) = -x + u;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"discrete variable 'u' is not assigned in any when-equation"):
        explicit_model(load_package(folder), "Broken")
