"""The Modelica -> FMU pipeline: generic over models, cached by content, clear about bad input."""
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmu.build import build_package
from fmu.errors import CompilerNotFoundError, ModelicaSyntaxError, UnsupportedModelError
from reports.cli import main as dipc
from model_files import MODEL_FILE, write_model

DATA = Path(__file__).resolve().parent / "data" / "modelica"
OSCILLATOR_SOURCE = DATA / "Oscillator" / "DampedOscillator.mo"


@pytest.fixture(scope="module")
def oscillator_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("oscillator")
    return {b.fmi_version: b.path for b in build_package(DATA / "Oscillator", out)}


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_unrelated_model_goes_through_the_same_pipeline(oscillator_fmus, version):
    """Damped oscillator m x'' + c x' + k x = F with F = 0.5 N: compare with the closed form."""
    fmu = str(oscillator_fmus[version])
    assert validate_fmu(fmu) == []
    mass, stiffness, damping, force = 2.0, 8.0, 0.4, 0.5
    result = simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=5.0, output_interval=0.01,
                          relative_tolerance=1e-10, start_values={"force": force})
    t = result["time"]
    decay, omega0 = damping / (2 * mass), np.sqrt(stiffness / mass)
    omega_d = np.sqrt(omega0**2 - decay**2)
    rest = force / stiffness
    x0 = 1.0 - rest  # start at 1 m, at rest, relative to the forced equilibrium
    expected = rest + np.exp(-decay * t) * x0 * (np.cos(omega_d * t) + decay / omega_d * np.sin(omega_d * t))
    # the embedded integrator at tolerance 1e-10 over 500 output steps stays within 1e-8 m
    np.testing.assert_allclose(result["position"], expected, atol=1e-8)
    np.testing.assert_allclose(result["springForce"], -stiffness * result["position"], rtol=1e-12)


def test_units_and_descriptions_come_from_the_modelica_source(oscillator_fmus):
    variables = {v.name: v for v in read_model_description(str(oscillator_fmus[2])).modelVariables}
    assert variables["stiffness"].unit == "N/m"
    assert variables["stiffness"].description == "Spring stiffness"
    assert variables["stiffness"].causality == "parameter"
    assert variables["force"].causality == "input"
    assert variables["position"].causality == "output"
    assert variables["velocity"].causality == "local"
    assert variables["der(velocity)"].unit == "m/s2"


def test_second_build_is_skipped_until_the_source_changes(tmp_path):
    source = tmp_path / "src"
    shutil.copytree(DATA / "Oscillator", source)
    first = build_package(source, tmp_path / "out")
    assert all(b.rebuilt for b in first)
    assert not any(b.rebuilt for b in build_package(source, tmp_path / "out"))
    model = source / "DampedOscillator.mo"
    model.write_text(model.read_text().replace("= 8 ", "= 9 "))
    rebuilt = build_package(source, tmp_path / "out")
    assert all(b.rebuilt for b in rebuilt)
    assert {b.content_hash for b in rebuilt}.isdisjoint({b.content_hash for b in first})


def test_both_fmi_versions_are_made_from_one_translation(tmp_path, monkeypatch):
    import fmu.build

    translations = []
    original = fmu.build.explicit_model
    monkeypatch.setattr(fmu.build, "explicit_model", lambda *args: translations.append(args) or original(*args))
    built = build_package(DATA / "Oscillator", tmp_path / "out", force=True)
    assert sorted(b.fmi_version for b in built) == [2, 3] and all(b.rebuilt for b in built)
    assert len(translations) == 1


def test_syntax_error_names_file_and_line(tmp_path):
    path = write_model(tmp_path, "model Broken\n  Real x(start = 1);\nequation\n  der(x) = -x\nend Broken;\n") / MODEL_FILE
    with pytest.raises(ModelicaSyntaxError, match=r"Broken\.mo:5: Modelica syntax error") as error:
        build_package(tmp_path, tmp_path / "out")
    assert error.value.path == str(path) and error.value.line == 5


def test_unbalanced_model_lists_the_unknowns(tmp_path):
    write_model(tmp_path, "model Broken\n  Real x(start = 1);\n  Real y;\nequation\n  der(x) = -x;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"unbalanced model: 1 equations for 2 unknowns \(der\(x\), y\)"):
        build_package(tmp_path, tmp_path / "out")


def test_structurally_singular_model_names_equation_and_variable(tmp_path):
    write_model(tmp_path, "model Broken\n  Real x(start = 1);\n  Real y;\nequation\n  der(x) = -x;\n"
                          "  x = 2*time;\nend Broken;\n")
    with pytest.raises(UnsupportedModelError, match=r"structurally singular: equations #1 .*; #2 .* over-determine x "
                                                    r"\(2 equations for 1 unknowns\); y under-determined \(1 unknowns in no equation\)"):
        build_package(tmp_path, tmp_path / "out")


def test_missing_compiler_is_reported(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-dipc")
    with pytest.raises(CompilerNotFoundError, match="no C compiler found.*no-such-compiler-dipc"):
        build_package(DATA / "Oscillator", tmp_path / "out")


def test_dipc_build_exits_2_for_an_unusable_model_with_the_error(tmp_path, capsys):
    write_model(tmp_path, "model Broken\n  Real x\nend Broken;\n")
    assert dipc(["build", "--modelica", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "Broken.mo:3: Modelica syntax error" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").rglob("*.fmu"))


def test_two_models_that_would_share_an_fmu_file_are_refused(tmp_path):
    model = "    model Pendulum\n      Real x(start = 1, fixed = true);\n    equation\n      der(x) = -x;\n    end Pendulum;\n"
    write_model(tmp_path / "src", f"package P\n  package A\n{model}  end A;\n  package B\n{model}  end B;\nend P;\n")
    with pytest.raises(UnsupportedModelError, match=r"models P\.A\.Pendulum, P\.B\.Pendulum would all be built as "
                                                     r"Pendulum\.fmu"):
        build_package(tmp_path / "src", tmp_path / "out", ["P.A.Pendulum", "P.B.Pendulum"])
    assert not (tmp_path / "out").exists()


def test_linearise_refuses_an_unknown_method_and_a_file_that_is_not_an_fmu(plant_fmus, tmp_path):
    from fmu.archive import FmuFileError
    from fmu.linearise import linearise

    with pytest.raises(ValueError, match="method 'fd': expected one of auto, directional, finite-differences"):
        linearise(plant_fmus["inverted", 2], method="fd")
    not_an_fmu = tmp_path / "notes.fmu"
    not_an_fmu.write_text("not a zip")
    with pytest.raises(FmuFileError, match="not a zip archive"):
        linearise(not_an_fmu)
