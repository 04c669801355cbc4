"""Native controller FMUs (modelica/DIPC/Controllers) against the tests' own designs and the
Python controller FMUs they replace."""
import numpy as np
import pandas as pd
import pytest

from cosim.config import Component, Scenario, SensorNoise, Saturation, SystemConfig
from cosim.controllers.native import NATIVE_CONTROLLERS, native_design, native_start_values
from cosim.master import CoSimulation, simulate
from design import force_model, lqr_gain


def test_the_lqr_gains_are_the_riccati_solution_for_the_scenarios_plant(plant_fmus, native_controllers):
    """At other plant parameters the gain is designed for those parameters, not the defaults."""
    plant = plant_fmus["inverted", 2]
    parameters = {"m1": 2.0, "m2": 0.5, "m3": 0.8, "l1": 0.7, "l2": 1.3}
    design = native_design(native_controllers["LqrController", 2])
    values = native_start_values(design, plant, parameters, {"x_ref": 0.5})
    expected = lqr_gain(*force_model(plant, parameters)).ravel()
    # the same Riccati solution from the same linearisation: equal up to the solver's rounding
    np.testing.assert_allclose([values[f"K_{s}"] for s in ("x", "theta1", "theta2", "v", "omega1", "omega2")],
                               expected, rtol=1e-12)
    assert values["x_ref"] == 0.5


def test_pole_placement_puts_the_closed_loop_eigenvalues_at_the_poles(plant_fmus, native_controllers):
    plant = plant_fmus["inverted", 2]
    poles = {f"pole{i}": -float(i) for i in range(1, 7)}
    values = native_start_values(native_design(native_controllers["PolePlacementController", 3]), plant, {}, poles)
    a, b = force_model(plant)
    gain = np.array([[values[f"K_{s}"] for s in ("x", "theta1", "theta2", "v", "omega1", "omega2")]])
    # eigenvalues of a 6x6 matrix with gains ~1e3: a relative 1e-6 leaves room for its conditioning
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(a - b @ gain).real), np.sort(list(poles.values())),
                               rtol=1e-6)


def test_every_native_controller_fmu_is_found_by_its_model_name(native_controllers):
    for (identifier, _), path in native_controllers.items():
        assert native_design(path) is NATIVE_CONTROLLERS[identifier]


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_the_native_lqr_closes_the_loop_as_the_python_lqr_does(plant_fmus, controllers, native_controllers, version):
    """Same design, same law: the trajectories differ only by the rounding of the control law's
    arithmetic (another order of operations in the generated C)."""
    plant = Component("plant", plant_fmus["inverted", 2], start_values={"theta1": 0.1, "theta2": -0.05})
    scenario = Scenario(stop_time=3.0, step_size=1e-3)
    start_values = native_start_values(native_design(native_controllers["LqrController", version]),
                                       plant.path, {}, {"x_ref": 0.2})
    native_system = SystemConfig((Component("controller", native_controllers["LqrController", version],
                                            start_values=start_values), plant))
    python_system = SystemConfig((Component("controller", controllers["LqrController"],
                                            start_values={"x_ref": 0.2}), plant))
    with CoSimulation(native_system, scenario) as cosimulation:
        native = cosimulation.run()
        assert cosimulation.ran_natively
    python = simulate(python_system, scenario)
    # a stable closed loop damps rounding differences (1e-16 relative per step) instead of
    # growing them; 1e-10 absolute is far below any physical effect and far above that rounding
    for signal in ("plant.x", "plant.theta1", "plant.theta2", "controller.F"):
        np.testing.assert_allclose(native[signal], python[signal], rtol=0, atol=1e-10)
    assert abs(native["plant.x"].iloc[-1] - 0.2) < 0.05 and abs(native["plant.theta1"].iloc[-1]) < 0.01


def test_a_native_closed_loop_with_noise_and_saturation_matches_the_python_loop_bit_for_bit(
        plant_fmus, native_controllers):
    plant = Component("plant", plant_fmus["inverted", 3], start_values={"theta1": 0.1})
    controller = native_controllers["LqrController", 2]
    system = SystemConfig((Component("controller", controller, start_values=native_start_values(
        native_design(controller), plant.path, {}, {})), plant))
    scenario = Scenario(stop_time=2.0, step_size=1e-3, noise=SensorNoise({"plant.theta1": 1e-3}, seed=3),
                        saturations=(Saturation("plant.F", -10.0, 10.0),))
    frames = [simulate(system, scenario, native=native) for native in (False, True)]
    a, b = (frame.to_numpy() for frame in frames)
    assert ((a == b) | (np.isnan(a) & np.isnan(b))).all()
    assert frames[0]["plant.F"].abs().max() == 10.0  # the saturation acted


def _toml_table(values: dict) -> str:
    return "{ " + ", ".join(f"{name} = {value!r}" for name, value in values.items()) + " }"


def _run_native_lqr_scenario(tmp_path, plant_fmus, native_controllers, plant_parameters=None, weights=None,
                             controller_parameters=None):
    """Run one 10 s closed loop of the inverted plant with the native LQR through a campaign file:
    ``weights`` on the controller, ``plant_parameters`` and ``controller_parameters`` on the
    scenario. Returns (scenario, outcome); its six closed-loop checks must pass."""
    from validation.campaign.execution import execute_scenario
    from validation.campaign.expansion import load_campaign

    campaign_file = tmp_path / "native.toml"
    campaign_file.write_text(f"""
[campaign]
name = "native"

[plants.inverted]
fmu = "{plant_fmus['inverted', 2]}"
configuration = "inverted"

[controllers.lqr_native]
fmu = "{native_controllers['LqrController', 2]}"
parameters = {_toml_table(weights or {})}

[[scenarios]]
name = "native"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr_native"]
stop_time = 10.0
step_size = 0.001
parameters = {_toml_table(plant_parameters or {})}
initial = {{ theta1 = 0.05 }}
controller_parameters = {_toml_table(controller_parameters or {})}
""")
    (scenario,) = load_campaign(campaign_file).scenarios
    outcome = execute_scenario(scenario)
    assert [r.verdict.name for r in outcome.records] == ["PASS"] * 6, [r.message for r in outcome.records]
    return scenario, outcome


def test_a_campaign_naming_a_native_controller_designs_it_for_each_scenarios_plant(
        plant_fmus, native_controllers, tmp_path):
    """The runner sets the gains designed for the scenario's plant parameters: the loop settles
    and the closed-loop eigenvalues it reports are those of that design."""
    parameters = {"m1": 2.0, "m2": 0.5, "m3": 0.8, "l1": 0.7, "l2": 1.3}
    scenario, outcome = _run_native_lqr_scenario(tmp_path, plant_fmus, native_controllers, plant_parameters=parameters,
                                                 controller_parameters={"x_ref": 0.3})
    a, b = force_model(plant_fmus["inverted", 2], parameters)
    expected = np.linalg.eigvals(a - b @ lqr_gain(a, b))
    reported = np.array([complex(*pair) for pair in outcome.eigenvalues[scenario.label]["closed_loop"]])
    # the same design from the same linearisation; eigenvalues of a well-conditioned closed loop
    np.testing.assert_allclose(np.sort_complex(reported), np.sort_complex(expected), rtol=1e-9)


def test_a_campaign_sets_the_design_weights_of_a_native_controller(plant_fmus, native_controllers, tmp_path):
    """q_x and r_F are no variables of the FMU but weights of its design, as for dipc simulate
    --set controller.q_x=...: the campaign accepts them and the loop has the gain they design."""
    from design import LQR_DEFAULT_STATE_WEIGHTS

    scenario, outcome = _run_native_lqr_scenario(tmp_path, plant_fmus, native_controllers, weights={"q_x": 50.0},
                                                 controller_parameters={"r_F": 0.5})
    a, b = force_model(plant_fmus["inverted", 2])
    expected = np.linalg.eigvals(a - b @ lqr_gain(a, b, (50.0, *LQR_DEFAULT_STATE_WEIGHTS[1:]), 0.5))
    default = np.linalg.eigvals(a - b @ lqr_gain(a, b))
    reported = np.array([complex(*pair) for pair in outcome.eigenvalues[scenario.label]["closed_loop"]])
    # the same design from the same linearisation; eigenvalues of a well-conditioned closed loop
    np.testing.assert_allclose(np.sort_complex(reported), np.sort_complex(expected), rtol=1e-9)
    assert not np.allclose(np.sort_complex(reported), np.sort_complex(default), rtol=1e-3)  # the weights were used


def test_dipc_simulate_designs_a_native_controller_given_no_gains_for_the_plant_it_runs(
        plant_fmus, native_controllers, tmp_path):
    """Without --set controller.K_..., the gains are designed for the plant's parameters given on
    the command line (not its defaults): the loop settles at the set-point, and the record holds
    the force of exactly that design."""
    from reports.cli import main

    plant, controller = plant_fmus["inverted", 2], native_controllers["LqrController", 2]
    out = tmp_path / "run.csv"
    status = main(["simulate", "--plant", str(plant), "--controller", str(controller), "--set", "plant.m1=2.0",
                   "--set", "plant.theta1=0.05", "--set", "controller.x_ref=0.3", "--stop", "10", "--out", str(out)])
    assert status == 0
    frame = pd.read_csv(out, dtype=float)
    assert abs(frame["plant.x"].iloc[-1] - 0.3) < 1e-3 and abs(frame["plant.theta1"].iloc[-1]) < 1e-3
    gain = lqr_gain(*force_model(plant, {"m1": 2.0})).ravel()
    first = frame.iloc[0]
    state = np.array([first["plant.x"] - 0.3, *(first[f"plant.{s}"] for s in ("theta1", "theta2", "v", "omega1",
                                                                             "omega2"))])
    # the first force is -K s at the initial state: CSV keeps every double exactly, the gains
    # agree with this independent Riccati solution to its rounding (rtol 1e-12 above)
    assert first["controller.F"] == pytest.approx(-gain @ state, rel=1e-10)


def test_a_plant_failing_at_its_parameters_fails_the_design_with_its_own_log_lines(plant_fmus, tmp_path):
    """l2 = 0 divides by zero: the design's linearisation fails with the FMU's message, also in a
    process that made an instance of its own first (fmpy's logger proxy then forwards to ours)."""
    from cosim.controllers.native import plant_force_model
    from cosim.errors import FmuCallError
    from cosim.instance import FmuInstance

    plant = plant_fmus["inverted", 2]
    instance = FmuInstance(Component("plant", plant), tmp_path / "first")
    try:
        instance.enter_initialisation(0.0, 1.0, 1e-6)
        instance.exit_initialisation()
        with pytest.raises(FmuCallError, match=r"fmi2ExitInitializationMode returned status 3: the plant fails where it "
                                               r"is linearised .*; the FMU logged:\n    .*model evaluation gave NaN"):
            plant_force_model(plant, {"l2": 0.0})
    finally:
        instance.close()
