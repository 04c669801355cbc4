"""Signal handling of the master: disturbances, saturation, delay, seeded noise, several FMUs,
errors that name the FMU and variable, result files, SSP round trips and ``dipc simulate``.

The gantry plant (stable when hanging) with the open-loop force FMU keeps every run bounded,
so the checks are exact arithmetic on the recorded signals.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cosim.config import (Component, Connection, CouplingOrder, Disturbance, DisturbanceKind, Saturation, Scenario,
                          SensorNoise, SystemConfig)
from cosim.errors import ConnectionError_, CosimConfigError, UnknownVariableError, VariableKindError
from cosim.master import simulate, write_result
from cosim.ssp import read_ssp, write_ssp
from reports.cli import main as dipc

STEP = 1e-2  # s


@pytest.fixture
def gantry_open_loop(plant_fmus, controllers):
    def make(**controller_start) -> SystemConfig:
        return SystemConfig((Component("controller", controllers["OpenLoopController"], start_values=controller_start),
                             Component("plant", plant_fmus[("gantry", 2)])))
    return make


def test_step_disturbance_adds_from_its_time(gantry_open_loop):
    scenario = Scenario(stop_time=1.0, step_size=STEP, disturbances=(Disturbance("plant.F", 0.3, 1.5),))
    result = simulate(gantry_open_loop(mode=0), scenario)
    applied = result["plant.F"].to_numpy()[:-1]  # held over [t_k, t_k + h); none after the end
    np.testing.assert_array_equal(applied, np.where(result["time"].to_numpy()[:-1] >= 0.3 - 1e-12, 1.5, 0.0))


def test_impulse_disturbance_has_its_integral_on_an_unconnected_input(gantry_open_loop):
    # 0.2 N·m·s on the joint torque T1 (connected to nothing): one step of 0.2 / h.
    scenario = Scenario(stop_time=1.0, step_size=STEP,
                        disturbances=(Disturbance("plant.T1", 0.5, 0.2, DisturbanceKind.IMPULSE),))
    result = simulate(gantry_open_loop(mode=0), scenario)
    applied = result["plant.T1"].to_numpy()[:-1]
    assert np.count_nonzero(applied) == 1
    assert applied.sum() * STEP == pytest.approx(0.2, rel=1e-12)
    assert result["time"][np.flatnonzero(applied)[0]] == pytest.approx(0.5)
    assert result["plant.theta1"].abs().max() > 1e-3  # the plant felt it


def test_saturation_limits_the_applied_force(gantry_open_loop):
    scenario = Scenario(stop_time=1.0, step_size=STEP, saturations=(Saturation("plant.F", -10.0, 10.0),))
    result = simulate(gantry_open_loop(mode=1, amplitude=50.0, step_time=0.2), scenario)
    assert result["controller.F"].max() == 50.0
    assert result["plant.F"].max() == 10.0


@pytest.mark.parametrize("delayed", [False, True])
def test_one_step_delay(gantry_open_loop, delayed):
    # Gauss–Seidel, controller first: the force the plant holds over [t_k, t_k+h) is the one
    # the controller reports at t_(k+1) (computed from t_k); delayed, the one it reported at t_k.
    scenario = Scenario(stop_time=1.0, step_size=STEP, delayed_inputs=("plant.F",) if delayed else (),
                        saturations=(Saturation("plant.F", -1e9, 1e9),))  # records plant.F either way
    result = simulate(gantry_open_loop(mode=2, amplitude=1.0, chirp_f0=1.0, chirp_f1=3.0, chirp_duration=1.0),
                      scenario)
    applied, commanded = result["plant.F"].to_numpy()[:-1], result["controller.F"].to_numpy()
    np.testing.assert_array_equal(applied, commanded[:-1] if delayed else commanded[1:])


def _noisy(system, seed):
    noise = SensorNoise({"plant.theta1": 1e-3, "plant.x": 1e-2}, seed=seed)
    return simulate(system, Scenario(stop_time=2.0, step_size=1e-3, noise=noise))


def test_same_seed_same_result_other_seed_other_noise(plant_fmus, controllers):
    system = SystemConfig((Component("controller", controllers["LqrController"]),
                           Component("plant", plant_fmus[("inverted", 2)], start_values={"theta1": 0.05})))
    first, second, other = _noisy(system, 7), _noisy(system, 7), _noisy(system, 8)
    pd.testing.assert_frame_equal(first, second, check_exact=True)
    assert not np.array_equal(first["controller.theta1"], other["controller.theta1"])
    # The measured minus the true angle is the noise: 2000 samples estimate its standard
    # deviation to ~1.6 %; 10 % tolerance.
    measured_error = (first["controller.theta1"] - first["plant.theta1"]).to_numpy()[:-1]
    assert measured_error.std() == pytest.approx(1e-3, rel=0.1)
    assert (first["controller.theta2"] == first["plant.theta2"]).iloc[:-1].all()  # no noise asked there


def test_three_fmus_with_explicit_connections(plant_fmus, controllers):
    # An excitation FMU drives the joint torque T1 while the LQR holds the pendulum up. Both
    # FMUs output F, so matching by name is ambiguous and must be refused.
    components = (Component("controller", controllers["LqrController"]),
                  Component("excitation", controllers["OpenLoopController"],
                            start_values={"mode": 2, "amplitude": 0.5, "chirp_duration": 2.0}),
                  Component("plant", plant_fmus[("inverted", 2)]))
    with pytest.raises(ConnectionError_, match="several outputs"):
        simulate(SystemConfig(components), Scenario(stop_time=0.1))
    connections = [Connection(f"plant.{s}", f"controller.{s}") for s in ("x", "theta1", "theta2", "v", "omega1", "omega2")]
    connections += [Connection("controller.F", "plant.F"), Connection("excitation.F", "plant.T1")]
    for order in CouplingOrder:
        result = simulate(SystemConfig(components, tuple(connections)), Scenario(stop_time=6.0, step_size=1e-3,
                                                                                order=order))
        # the chirp (0.5 N·m on T1 for 2 s) visibly moves the links (more than 1 mrad) and the
        # LQR keeps them well inside its linear range (0.2 rad), then brings them back
        assert result["excitation.F"].abs().max() > 0.4
        assert 1e-3 < result["plant.theta1"].abs().max() < 0.2
        assert result[["plant.theta1", "plant.theta2"]].iloc[-1].abs().max() < 1e-3


def test_errors_name_the_fmu_and_the_variable(plant_fmus, controllers, tmp_path):
    plant, controller = plant_fmus[("inverted", 2)], controllers["LqrController"]
    components = (Component("controller", controller), Component("plant", plant))
    with pytest.raises(UnknownVariableError, match=r"InvertedDoublePendulum\.fmu.*'theta3'.*did you mean .*'theta1'"):
        simulate(SystemConfig(components, (Connection("plant.theta3", "controller.theta1"),)), Scenario(stop_time=0.1))
    with pytest.raises(VariableKindError, match=r"LqrController\.fmu.*'F' is output, not input"):
        simulate(SystemConfig(components, (Connection("plant.x", "controller.F"),)), Scenario(stop_time=0.1))
    with pytest.raises(FileNotFoundError, match="missing.fmu"):
        simulate(SystemConfig((Component("plant", tmp_path / "missing.fmu"),)), Scenario(stop_time=0.1))
    with pytest.raises(CosimConfigError, match="feeds no input"):
        simulate(SystemConfig(components), Scenario(stop_time=0.1, noise=SensorNoise({"plant.xm1": 1.0})))
    with pytest.raises(CosimConfigError, match="step size"):
        Scenario(step_size=0.0)
    with pytest.raises(CosimConfigError, match="whole number of steps"):
        Scenario(stop_time=1.0, step_size=0.3)
    assert issubclass(UnknownVariableError, ValueError) and issubclass(ConnectionError_, ValueError)


def test_result_files_round_trip(gantry_open_loop, tmp_path):
    result = simulate(gantry_open_loop(mode=1), Scenario(stop_time=0.5, step_size=STEP,
                                                         extra_outputs=("plant.totalEnergy",)))
    assert "plant.totalEnergy" in result
    for suffix in (".csv", ".parquet"):
        path = write_result(result, tmp_path / f"result{suffix}")
        # every signal is a double; Arrow's CSV writes whole numbers without a decimal point
        read = pd.read_csv(path, dtype=float) if suffix == ".csv" else pd.read_parquet(path)
        # Parquet stores the doubles themselves; CSV text is read back to within one rounding
        pd.testing.assert_frame_equal(read, result, check_exact=suffix == ".parquet", rtol=1e-15)
    with pytest.raises(CosimConfigError, match="suffix"):
        write_result(result, tmp_path / "result.xlsx")


def test_a_recording_writes_the_same_files_as_its_frame(gantry_open_loop, tmp_path):
    """dipc simulate writes the run's Recording (no pandas loaded); the file is byte for byte the
    one its frame gives, and the frame is CoSimulation.run's."""
    from cosim.master import CoSimulation

    scenario = Scenario(stop_time=0.5, step_size=STEP, extra_outputs=("plant.totalEnergy",))
    with CoSimulation(gantry_open_loop(mode=1), scenario) as cosimulation:
        recording = cosimulation.run_recording()
    pd.testing.assert_frame_equal(recording.to_frame(), simulate(gantry_open_loop(mode=1), scenario), check_exact=True)
    for suffix in (".csv", ".parquet"):
        from_recording = write_result(recording, tmp_path / f"recording{suffix}").read_bytes()
        assert from_recording == write_result(recording.to_frame(), tmp_path / f"frame{suffix}").read_bytes()


def test_ssp_round_trip_runs_the_same(plant_fmus, controllers, tmp_path):
    # The written package must pass the SSP 1.0 schema (fmpy validates on reading) and give the
    # identical simulation, pythonfmu controller included; a bare .ssd reads the same way.
    system = SystemConfig((Component("controller", controllers["LqrController"], start_values={"q_x": 20.0}),
                           Component("plant", plant_fmus[("inverted", 3)], start_values={"theta1": 0.1})))
    scenario = Scenario(stop_time=2.0, step_size=2e-3)
    package = write_ssp(system, scenario, tmp_path / "system.ssp")
    read = read_ssp(package, tmp_path / "extracted")
    assert (read.start_time, read.stop_time, read.step_size) == (0.0, 2.0, 2e-3)
    assert read.system.component("plant").start_values == {"theta1": 0.1}
    expected = simulate(system, scenario)
    pd.testing.assert_frame_equal(simulate(read.system, read.scenario()), expected, check_exact=True)
    import zipfile
    with zipfile.ZipFile(package) as archive:
        archive.extractall(tmp_path / "unpacked")
    bare = read_ssp(tmp_path / "unpacked" / "SystemStructure.ssd", tmp_path / "unused")
    pd.testing.assert_frame_equal(simulate(bare.system, bare.scenario()), expected, check_exact=True)


def test_dipc_simulate(plant_fmus, controllers, tmp_path, capsys):
    out = tmp_path / "run.csv"
    status = dipc(["simulate", "--plant", str(plant_fmus[("inverted", 2)]), "--controller",
                   str(controllers["LqrController"]), "--set", "plant.theta1=0.1", "--stop", "1", "--step", "0.01",
                   "--order", "jacobi", "--saturation", "plant.F=-30:30", "--write-ssp", str(tmp_path / "s.ssp"),
                   "--out", str(out)])
    assert status == 0
    assert str(out) in capsys.readouterr().out
    result = pd.read_csv(out)
    assert len(result) == 101 and result["plant.theta1"].iloc[0] == 0.1
    assert dipc(["simulate", "--system", str(tmp_path / "s.ssp"), "--out", str(tmp_path / "again.csv")]) == 0
    # The SSP holds the whole scenario (grid, order, saturation, recorded signals): the run from
    # it is the same run, to the last bit (CSV writes floats exactly).
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "again.csv"), result, check_exact=True)
    assert dipc(["simulate", "--plant", str(tmp_path / "none.fmu"), "--controller", str(controllers["LqrController"]),
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert "none.fmu" in capsys.readouterr().err


def test_a_file_that_is_not_an_fmu_is_refused_by_name(plant_fmus, tmp_path, capsys):
    not_an_fmu = tmp_path / "notes.fmu"
    not_an_fmu.write_text("not a zip")
    with pytest.raises(ValueError, match=r"notes\.fmu: not a zip archive"):
        simulate(SystemConfig((Component("plant", not_an_fmu),)), Scenario(stop_time=0.1))
    assert dipc(["simulate", "--plant", str(plant_fmus[("inverted", 2)]), "--controller", str(not_an_fmu),
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert "notes.fmu" in capsys.readouterr().err


def test_an_ssp_entry_escaping_the_extraction_folder_is_refused(tmp_path):
    import zipfile

    package = tmp_path / "evil.ssp"
    with zipfile.ZipFile(package, "w") as archive:
        archive.writestr("SystemStructure.ssd", '<?xml version="1.0"?><ssd:SystemStructureDescription '
                         'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" '
                         'name="evil"><ssd:System name="s"/></ssd:SystemStructureDescription>')
        archive.writestr("../outside.fmu", b"")
    with pytest.raises(CosimConfigError, match="outside"):
        read_ssp(package, tmp_path / "extracted")
    assert not (tmp_path / "outside.fmu").exists()


def test_scenario_signals_and_start_values_may_use_aliases(plant_fmus, controllers):
    """A plant whose force input is known by its alias "u": saturation and disturbance on
    "plant.u", and a start value by alias, act exactly as on "plant.F" (same FMU, same run)."""
    plant_path, controller = plant_fmus[("inverted", 2)], Component("controller", controllers["LqrController"])
    by_name = SystemConfig((controller, Component("plant", plant_path, start_values={"theta1": 0.1})))
    aliases = {"F": "u", "theta1": "angle"}  # FMU name -> interface name, alike on both sides
    by_alias = SystemConfig((Component("controller", controllers["LqrController"], aliases=aliases),
                             Component("plant", plant_path, start_values={"angle": 0.1}, aliases=aliases)))

    def scenario(signal: str) -> Scenario:
        return Scenario(stop_time=1.0, step_size=1e-2, saturations=(Saturation(signal, -2.0, 2.0),),
                        disturbances=(Disturbance(signal, 0.5, 1.0, DisturbanceKind.STEP),))

    expected = simulate(by_name, scenario("plant.F"))
    through_aliases = simulate(by_alias, scenario("plant.u"))
    assert expected["plant.F"].abs().max() == 2.0  # the limit is reached, so it is tested
    for column in ("plant.F", "plant.x", "plant.theta1", "controller.F"):
        pd.testing.assert_series_equal(through_aliases[column], expected[column], check_exact=True)
