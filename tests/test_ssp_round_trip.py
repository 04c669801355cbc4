"""``--write-ssp`` writes the whole scenario: every modifier survives write -> read -> simulate,
and the run from the package equals the original run to the last bit."""
from __future__ import annotations

import pandas as pd
import pytest

from cosim.config import (Component, CouplingOrder, Disturbance, DisturbanceKind, Saturation, Scenario, SensorNoise,
                          SystemConfig)
from cosim.master import simulate
from cosim.ssp import read_ssp, write_ssp

BASE = dict(stop_time=0.5, step_size=1e-2)
COARSE = dict(stop_time=0.5, step_size=0.25)
#: One scenario per modifier (and all at once): each changes the run, so a dropped one shows.
MODIFIED = {
    "jacobi": Scenario(**BASE, order=CouplingOrder.JACOBI),
    "step disturbance": Scenario(**BASE, disturbances=(Disturbance("plant.F", 0.1, 2.0),)),
    "impulse disturbance": Scenario(**BASE, disturbances=(Disturbance("plant.F", 0.2, 0.5, DisturbanceKind.IMPULSE),)),
    "noise with seed": Scenario(**BASE, noise=SensorNoise({"plant.theta1": 1e-3, "plant.x": 2e-3}, seed=7)),
    "saturation": Scenario(**BASE, saturations=(Saturation("plant.F", -3.0, 2.5),)),
    "delay": Scenario(**BASE, delayed_inputs=("plant.F",)),
    "recorded signals": Scenario(**BASE, extra_outputs=("plant.totalEnergy", "plant.xm3")),
    # At 10 ms steps the plant's Dormand-Prince meets 1e-8 and 1e-3 alike in one step per
    # communication step, so the tolerance shows only with steps it has to divide.
    "tolerance": Scenario(**COARSE, relative_tolerance=1e-3),
    "all at once": Scenario(stop_time=0.5, step_size=1e-2, start_time=0.1, order=CouplingOrder.JACOBI,
                            disturbances=(Disturbance("plant.F", 0.3, 1.0), Disturbance("plant.T1", 0.2, 0.1)),
                            noise=SensorNoise({"plant.omega1": 1e-2}, seed=123456789),
                            saturations=(Saturation("plant.F", -4.0, 4.0),), delayed_inputs=("plant.F",),
                            extra_outputs=("plant.kineticEnergy",)),
}


@pytest.fixture(scope="module")
def system(plant_fmus, controllers) -> SystemConfig:
    return SystemConfig((Component("controller", controllers["LqrController"], start_values={"q_x": 20.0}),
                         Component("plant", plant_fmus["inverted", 2], start_values={"theta1": 0.1})))


@pytest.mark.parametrize("name", MODIFIED)
def test_every_modifier_survives_write_read_simulate(system, tmp_path, name):
    scenario = MODIFIED[name]
    read = read_ssp(write_ssp(system, scenario, tmp_path / "s.ssp"), tmp_path / "fmus")
    assert read.scenario() == scenario  # every field, numbers exactly
    original = simulate(system, scenario)
    unmodified = Scenario(**COARSE) if name == "tolerance" else Scenario(**BASE, start_time=scenario.start_time)
    assert not original.equals(simulate(system, unmodified))
    pd.testing.assert_frame_equal(simulate(read.system, read.scenario()), original, check_exact=True)


def test_the_model_exchange_interface_survives(plant_fmus, controllers, tmp_path):
    system = SystemConfig((Component("controller", controllers["LqrController"]),
                           Component("plant", plant_fmus["inverted", 2], interface="me", start_values={"theta1": 0.1})))
    read = read_ssp(write_ssp(system, Scenario(**BASE), tmp_path / "s.ssp"), tmp_path / "fmus")
    assert read.system.component("plant").interface.value == "me"
    pd.testing.assert_frame_equal(simulate(read.system, read.scenario()), simulate(system, Scenario(**BASE)),
                                  check_exact=True)


def test_a_malformed_annotation_is_refused_by_name(system, tmp_path):
    import zipfile

    from cosim.errors import CosimConfigError

    package = write_ssp(system, MODIFIED["saturation"], tmp_path / "s.ssp")
    with zipfile.ZipFile(package) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["SystemStructure.ssd"] = members["SystemStructure.ssd"].replace(b'lower="-3.0"', b'lower="low"')
    with zipfile.ZipFile(package, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(CosimConfigError, match="s.ssp: the org.dipc-suite.scenario annotation is malformed"):
        read_ssp(package, tmp_path / "fmus")


def test_every_scenario_field_is_written_or_refused(system, tmp_path, monkeypatch):
    from dataclasses import fields

    from cosim import ssp
    from cosim.errors import CosimConfigError

    assert set(ssp.WRITTEN_SCENARIO_FIELDS) == {f.name for f in fields(Scenario)}
    # a field the writer does not know yet is refused, not dropped
    monkeypatch.setattr(ssp, "WRITTEN_SCENARIO_FIELDS", tuple(n for n in ssp.WRITTEN_SCENARIO_FIELDS if n != "noise"))
    with pytest.raises(CosimConfigError, match="the scenario's noise cannot be written as SSP"):
        write_ssp(system, MODIFIED["noise with seed"], tmp_path / "s.ssp")
    assert not (tmp_path / "s.ssp").exists()
