"""Every FMU the suite builds passes fmpy's validation (the FMI schema, and the model
structure rules fmpy checks beyond it: complete Outputs, Derivatives and InitialUnknowns)."""
import pytest
from fmpy.validation import validate_fmu

from fmu_edits import with_model_description


def suite_fmus(plant_fmus, controllers, native_controllers) -> dict:
    """{label: Path} of the plant FMUs, the Python controller FMUs and the native controller FMUs."""
    return {**{f"plant {configuration} fmi{version}": path for (configuration, version), path in plant_fmus.items()},
            **{f"pythonfmu {name}": path for name, path in controllers.items()},
            **{f"native {name} fmi{version}": path for (name, version), path in native_controllers.items()}}


def test_every_fmu_the_suite_builds_passes_fmpy_validation(plant_fmus, controllers, native_controllers):
    fmus = suite_fmus(plant_fmus, controllers, native_controllers)
    assert len(fmus) == 4 + 4 + 6  # 2 plants x 2 FMI versions, 4 Python controllers, 3 native x 2
    problems = {label: validate_fmu(str(path)) for label, path in fmus.items()}
    assert {label: found for label, found in problems.items() if found} == {}


def test_the_validation_sees_a_missing_initial_unknown(controllers, tmp_path):
    """The check above can fail: without the InitialUnknowns the builder adds, fmpy objects."""
    def without_initial_unknowns(text):
        start, end = text.index("<InitialUnknowns>"), text.index("</InitialUnknowns>") + len("</InitialUnknowns>")
        return text[:start] + text[end:]

    stripped = with_model_description(controllers["LqrController"], tmp_path / "LqrController.fmu",
                                      without_initial_unknowns)
    assert any("InitialUnknowns" in problem for problem in validate_fmu(str(stripped)))
