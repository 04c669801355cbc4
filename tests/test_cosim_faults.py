"""Faulty FMUs in a co-simulation: each gives a specific error that names the FMU and the cause."""
import re
from pathlib import Path

import numpy as np
import pytest

from cosim.config import Component, Scenario, SystemConfig
from cosim.errors import FmuCallError
from cosim.master import simulate
from fmu.archive import FmuFileError
from fmu_edits import with_model_description


def plant_only(path: Path) -> SystemConfig:
    return SystemConfig(components=(Component("plant", path, start_values={"theta1": 0.1}),))


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_wrong_guid_names_the_fmu_and_the_expected_token(plant_fmus, tmp_path, version):
    attribute = 'guid="' if version == 2 else 'instantiationToken="'
    wrong = with_model_description(
        plant_fmus["inverted", version], tmp_path / "wrong-token.fmu",
        lambda xml: re.sub(attribute + r'\{[^}]*\}"', attribute + '{11111111-2222-3333-4444-555555555555}"', xml))
    with pytest.raises(FmuCallError, match=r"wrong-token\.fmu: fmi\dInstantiate returned status 3: the FMU refused "
                                           r"to instantiate; the FMU logged:\n    .*11111111-2222-3333-4444-555555555555.*expected"):
        simulate(plant_only(wrong), Scenario(stop_time=0.1, step_size=0.01))


def test_an_unusable_fmu_file_is_refused_before_it_runs(plant_fmus, tmp_path):
    old = with_model_description(plant_fmus["inverted", 2], tmp_path / "old.fmu",
                                 lambda xml: xml.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'))
    with pytest.raises(FmuFileError, match=r"old\.fmu: FMI version '1\.0' is not supported"):
        simulate(plant_only(old), Scenario(stop_time=0.1, step_size=0.01))


def test_a_singular_plant_reports_the_fmus_own_reason(plant_fmus):
    """With a massless system the accelerations are 0/0: the FMU's integrator stops with the time."""
    system = SystemConfig(components=(Component("plant", plant_fmus["inverted", 2],
                                                start_values={"theta1": 0.1, "m1": 1e-300, "m2": 1e-300,
                                                              "m3": 1e-300}),))
    with pytest.raises(FmuCallError, match=r"returned status 3; the FMU logged:\n    .*model evaluation gave NaN or infinity at time 0"):
        simulate(system, Scenario(stop_time=1.0, step_size=0.01))


def faulty_system(fmu: Path, behaviour: str, fault_time: float = 0.3) -> SystemConfig:
    from faulty_fmu import BEHAVIOURS

    return SystemConfig(components=(Component("probe", fmu, start_values={
        "behaviour": BEHAVIOURS[behaviour], "fault_time": fault_time}),))


@pytest.mark.parametrize("behaviour, status", [("discard", 2), ("error", 3)])
def test_a_failing_do_step_names_the_status_and_the_time(faulty_fmu, behaviour, status):
    with pytest.raises(FmuCallError, match=rf"FaultyProbe\.fmu: fmi2DoStep returned status {status} at t = 0\.3 s"):
        simulate(faulty_system(faulty_fmu, behaviour), Scenario(stop_time=1.0, step_size=0.1))


def test_silent_divergence_is_reported_with_its_time_and_signal(faulty_fmu):
    from cosim.errors import DivergenceError

    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.4 s: probe\.x became NaN or infinite") as error:
        simulate(faulty_system(faulty_fmu, "nan"), Scenario(stop_time=1.0, step_size=0.1, extra_outputs=("probe.x",)))
    assert error.value.time == pytest.approx(0.4) and error.value.signals == ["probe.x"]


def test_the_probe_runs_cleanly_without_a_fault(faulty_fmu):
    """The same FMU with no fault: explicit Euler gives (1 - k h)^n exactly."""
    result = simulate(faulty_system(faulty_fmu, "none"), Scenario(stop_time=1.0, step_size=0.1,
                                                                   extra_outputs=("probe.x",)))
    assert result["probe.x"].iloc[-1] == pytest.approx(0.9 ** 10, rel=1e-12)


def test_two_instances_of_one_name_keep_their_own_messages(plant_fmus, tmp_path):
    """A worker's pool holds a "plant" of every plant FMU it ran: an error of one must carry its
    own message, not the other's (FMI 2 messages come back by componentEnvironment)."""
    from cosim.instance import FmuInstance, value_references

    first, second = (FmuInstance(Component("plant", plant_fmus[configuration, 2]), tmp_path / configuration)
                     for configuration in ("inverted", "gantry"))
    try:
        for instance in (first, second):
            instance.enter_initialisation(0.0, 1.0, 1e-6)
            instance.exit_initialisation()
        # a state is not an input: setting it in step mode is refused, and the FMU says why
        values = np.zeros(1)
        refused = first.setter(value_references([first.real_reference("theta1")]), values, 0)
        with pytest.raises(FmuCallError, match=r"InvertedDoublePendulum\.fmu: fmi2SetReal returned status 3 at "
                                               r"t = 0\.5 s; the FMU logged:\n    .*fmi2SetReal: variable theta1 .* cannot be set"):
            refused.run(0.5)
        second.getter(value_references([second.real_reference("x")]), values, 0).run(0.5)  # succeeds
        assert second.recent_log_lines() == ()
    finally:
        first.close()
        second.close()
