"""The one name-map format (cosim.name_map): loading, checking, and one file serving the plant
checks and the co-simulation of the same renamed FMU."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.config import Component, Scenario, SystemConfig
from cosim.master import simulate
from cosim.name_map import NameMap, NameMapError, load_name_map
from fmu_edits import RENAMED, renamed_fmu


def _map_file(tmp_path, text: str):
    path = tmp_path / "names.toml"
    path.write_text(text)
    return path


def test_any_suite_name_loads_without_known_names(tmp_path):
    name_map = load_name_map(_map_file(tmp_path, '[variables]\nx = "pos"\nF = "force"\n'
                                                 '[start_values]\nk_pos = 10\nx_ref = 0.5\n'))
    assert name_map.variables == {"x": "pos", "F": "force"}
    assert name_map.aliases == {"pos": "x", "force": "F"}
    assert name_map.start_values == {"k_pos": 10.0, "x_ref": 0.5}
    assert name_map.fmu_start_values() == {"k_pos": 10.0, "x_ref": 0.5}


def test_start_values_are_keyed_by_either_name():
    name_map = NameMap(variables={"theta1": "phi"}, start_values={"theta1": 0.1, "k": 2.0})
    assert name_map.fmu_start_values() == {"phi": 0.1, "k": 2.0}


def test_every_problem_is_reported_at_once(tmp_path):
    path = _map_file(tmp_path, '[variables]\nx = ""\ny = "a"\nz = "a"\n[start_values]\nk = "ten"\nj = nan\nb = true\n'
                               '[aliases.controller]\npos = "x"\n')
    with pytest.raises(NameMapError) as caught:
        load_name_map(path)
    text = str(caught.value)
    assert str(path) in text and len(caught.value.problems) == 6
    for fragment in ["unknown table or key [aliases]", "variables.x: the FMU name must be a non-empty string",
                     "variables.z: FMU name 'a' is already mapped by variables.y",
                     "start_values.k: expected a finite number, got 'ten'", "start_values.j: expected a finite number",
                     "start_values.b: expected a finite number, got True"]:
        assert fragment in text


def test_a_table_that_is_not_a_table(tmp_path):
    with pytest.raises(NameMapError, match=r"\[variables\] must be a table, got str"):
        load_name_map(_map_file(tmp_path, 'variables = "x"\n'))


@pytest.mark.parametrize("content, message", [(b"[variables\n", "not valid TOML"), (b"\xff\xfe[", "not UTF-8 text")],
                         ids=["not-toml", "not-utf8"])
def test_a_file_that_cannot_be_read_as_toml(tmp_path, content, message):
    path = tmp_path / "broken.toml"
    path.write_bytes(content)
    with pytest.raises(NameMapError, match=message):
        load_name_map(path)
    with pytest.raises(NameMapError, match="cannot read"):
        load_name_map(tmp_path / "absent.toml")


def test_lookups_are_inverse():
    name_map = NameMap(variables={"theta1": "pendulum.phi1"}, parameters={"m1": "cart.m"})
    assert name_map.fmu_name("theta1") == "pendulum.phi1" and name_map.fmu_name("m1") == "cart.m"
    assert name_map.fmu_name("x") == "x"
    assert name_map.suite_name("pendulum.phi1") == "theta1" and name_map.suite_name("x") == "x"


def test_one_file_serves_the_plant_checks_and_the_cosimulation(plant_fmus, controllers, tmp_path):
    """The renamed plant co-simulated through the map the plant checks read: the same
    trajectory as the suite's plant, exactly (same binary, only the names differ)."""
    from validation.namemap import load_plant_name_map

    fmu = renamed_fmu(plant_fmus["inverted", 2], tmp_path / "Renamed.fmu")
    path = _map_file(tmp_path, "[variables]\n" + "".join(f'{k} = "{v}"\n' for k, v in RENAMED.items() if k != "m1")
                     + '[parameters]\nm1 = "cart.m"\n[start_values]\ntheta1 = 0.1\n')
    plant_map, cosim_map = load_plant_name_map(path), load_name_map(path)
    assert plant_map == cosim_map
    controller = Component("controller", controllers["LqrController"])
    renamed = Component("plant", fmu, start_values=cosim_map.start_values, aliases=cosim_map.aliases)
    suite = Component("plant", plant_fmus["inverted", 2], start_values={"theta1": 0.1})
    scenario = Scenario(stop_time=2.0, step_size=1e-3)
    through_map = simulate(SystemConfig((controller, renamed)), scenario)
    reference = simulate(SystemConfig((controller, suite)), scenario)
    for signal in ("controller.F", "plant.x", "plant.v"):
        np.testing.assert_array_equal(through_map[signal], reference[signal])
    # the renamed angle is recorded under the FMU's own name, fed to the controller as theta1
    np.testing.assert_array_equal(through_map["plant.pendulum.phi1"], reference["plant.theta1"])
