"""DIPC.Components: the cart double pendulum assembled from planar-mechanics components with
connect(), compiled through index reduction, against the equation-based models (dipc equiv)
and the first-principles truth (dipc validate)."""
import json
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmu.build import build_package
from reports.cli import main as dipc

REPO = Path(__file__).resolve().parents[1]
# Built once, then reused while the source and the exporter are unchanged (content hash).
FMU_DIR = REPO / "build" / "test-fmus-components"
MODELS = {"inverted": "DIPC.Components.InvertedDoublePendulum", "gantry": "DIPC.Components.GantryDoublePendulum"}
CONFIGURATIONS = ["inverted", "gantry"]


@pytest.fixture(scope="module")
def component_fmus() -> dict:
    """{configuration: Path} of the FMI 2.0 FMUs of the component models."""
    configuration_of = {name: configuration for configuration, name in MODELS.items()}
    built = build_package(REPO / "modelica", FMU_DIR, list(MODELS.values()))
    return {configuration_of[b.model_name]: b.path for b in built if b.fmi_version == 2}


def interface(path: Path) -> dict:
    """{name: (causality, variability, unit)} of the parameters, inputs and outputs."""
    return {v.name: (v.causality, v.variability, v.unit) for v in read_model_description(str(path)).modelVariables
            if v.causality in ("parameter", "input", "output")}


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_component_model_has_the_interface_and_states_of_the_equation_based_model(component_fmus, plant_fmus,
                                                                                  configuration):
    path = component_fmus[configuration]
    assert validate_fmu(str(path)) == []
    assert interface(path) == interface(plant_fmus[configuration, 2])

    def states(fmu: Path) -> list[str]:
        variables = read_model_description(str(fmu)).modelVariables
        return sorted(v.name for v in variables if v.derivative is not None)

    # index reduction kept the generalised coordinates (stateSelect = always) as states; the
    # positions and velocities of the point masses and joints became dummy derivatives
    assert states(path) == states(plant_fmus[configuration, 2])


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_component_model_is_equivalent_to_the_equation_based_model(component_fmus, plant_fmus, configuration,
                                                                   tmp_path, capsys):
    status = dipc(["equiv", str(component_fmus[configuration]), str(plant_fmus[configuration, 2]),
                   "--junit", str(tmp_path / "junit.xml")])
    output = capsys.readouterr().out
    assert status == 0, output
    assert "EQUIVALENT: all" in output


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
def test_component_model_passes_validation_against_the_truth(component_fmus, configuration, tmp_path, capsys):
    status = dipc(["validate", "--fmu", str(component_fmus[configuration]), "--out", str(tmp_path)])
    output = capsys.readouterr().out
    assert status == 0, output
    records = json.loads((tmp_path / "results.json").read_text())["records"]
    fmu_checks = [r for r in records if r.get("fmu_check")]
    assert fmu_checks and all(r["verdict"] == "pass" for r in fmu_checks)
