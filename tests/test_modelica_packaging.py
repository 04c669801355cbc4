"""Types, libraries, the FMI model description and ``dipc build`` on the test package
``tests/modelica/PackagingTests`` and its library ``tests/modelica/PackagingLib``.

Independent truths: closed-form solutions (free fall, exponential decay), the standard
acceleration of gravity 9.80665 m/s² (3rd CGPM, 1901), the SI definitions of derived units, the
FMI 2.0 / 3.0 schemas as fmpy checks them, and the models' own literal values.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmu.build import build_models
from fmu.errors import MissingLibraryError, ModelicaSyntaxError, ModelNotFoundError, UnsupportedModelError
from fmu.frontend import load_package
from fmu.model_description import base_unit
from reports.cli import main as dipc

MODELICA = Path(__file__).resolve().parent / "modelica"
PACKAGE, LIBRARY = MODELICA / "PackagingTests", MODELICA / "PackagingLib"
MODELS = ("Decay", "FreeFall", "Switched", "NoOutputs", "NoStates", "Bounded")
STANDARD_GRAVITY = 9.80665  # m/s², 3rd CGPM (1901), the value the library declares
INTERFACES = ("CoSimulation", "ModelExchange")


@pytest.fixture(scope="session")
def packaging_fmus() -> dict:
    """{(model, fmi_version): Path}, built once (reused while sources and exporter are unchanged)."""
    out = Path(__file__).resolve().parents[1] / "build" / "test-packaging-fmus"
    report = build_models(PACKAGE, out, list(MODELS), libraries=[LIBRARY])
    assert not report.failures, report.failures
    return {(b.model_name.split(".")[-1], b.fmi_version): b.path for b in report.built}


def variables(fmu: Path) -> dict:
    return {v.name: v for v in read_model_description(str(fmu)).modelVariables}


def model_description(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


def write_package(folder: Path, files: dict[str, str]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("model", MODELS)
def test_every_fmu_passes_fmpy_validation(packaging_fmus, model, version):
    assert validate_fmu(str(packaging_fmus[(model, version)])) == []


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("interface", INTERFACES)
def test_free_fall_with_the_library_constant_and_types(packaging_fmus, version, interface):
    result = simulate_fmu(str(packaging_fmus[("FreeFall", version)]), fmi_type=interface, stop_time=1.0,
                          output_interval=0.05, relative_tolerance=1e-10)
    t = result["time"]
    # a quadratic in t: the embedded Dormand-Prince is exact up to rounding, fmpy's CVode at
    # rtol 1e-10 stays within 1e-8 m over 1 s
    np.testing.assert_allclose(result["h"], 10 - STANDARD_GRAVITY * t**2 / 2, atol=1e-8)
    np.testing.assert_allclose(result["v"], -STANDARD_GRAVITY * t, atol=1e-8)
    np.testing.assert_allclose(result["weight"], 2 * STANDARD_GRAVITY, rtol=1e-15)  # m = 2 kg


def test_library_types_and_causality_reach_the_model_description(packaging_fmus):
    fmi2 = variables(packaging_fmus[("FreeFall", 2)])
    assert (fmi2["h"].causality, fmi2["h"].quantity, fmi2["h"].unit, fmi2["h"].displayUnit) == \
        ("output", "Length", "m", "mm")
    assert fmi2["h"].description == "Height"
    assert (fmi2["m"].unit, fmi2["m"].min) == ("kg", "0.0")
    assert fmi2["weight"].unit == "N"


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("interface", INTERFACES)
def test_decay_with_local_and_package_types(packaging_fmus, version, interface):
    fmu = packaging_fmus[("Decay", version)]
    by_name = variables(fmu)
    rate, amount = by_name["k"], by_name["x"]
    assert (rate.quantity, rate.unit, rate.min, rate.max, rate.nominal) == ("Rate", "1/s", "0.0", "10.0", "0.5")
    assert (amount.quantity, amount.unit, amount.displayUnit, amount.min, amount.nominal) == \
        ("AmountOfSubstance", "mol", "mmol", "0.0", "2.0")
    result = simulate_fmu(str(fmu), fmi_type=interface, stop_time=2.0, output_interval=0.05,
                          relative_tolerance=1e-10)
    # at tolerance 1e-10 the global error of the embedded integrator and of fmpy's CVode stays
    # below 1e-7 relative over a few e-foldings (CVode's grows to ~1e-8 by the end)
    np.testing.assert_allclose(result["x"], 2 * np.exp(-0.5 * result["time"]), rtol=1e-7)


def test_unit_definitions_give_the_si_base_units(packaging_fmus):
    units = {u.name: u for u in read_model_description(str(packaging_fmus[("FreeFall", 2)])).unitDefinitions}
    newton = units["N"].baseUnit
    assert (newton.kg, newton.m, newton.s) == (1, 1, -2)
    metre = units["m"]
    assert [(d.name, d.factor) for d in metre.displayUnits] == [("mm", 1000.0)]
    decay = {u.name: u for u in read_model_description(str(packaging_fmus[("Decay", 3)])).unitDefinitions}
    assert (decay["1/s"].baseUnit.s, decay["mol"].baseUnit.mol) == (-1, 1)


@pytest.mark.parametrize("unit, expected", [
    ("N.m", ((1, 2, -2, 0, 0, 0, 0, 0), 1.0, 0.0)),   # J = kg m² s⁻²
    ("m/s2", ((0, 1, -2, 0, 0, 0, 0, 0), 1.0, 0.0)),
    ("1/s", ((0, 0, -1, 0, 0, 0, 0, 0), 1.0, 0.0)),
    ("km/h", ((0, 1, -1, 0, 0, 0, 0, 0), 1000 / 3600, 0.0)),
    ("deg", ((0, 0, 0, 0, 0, 0, 0, 1), np.pi / 180, 0.0)),
    ("degC", ((0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)),
    ("mm", ((0, 1, 0, 0, 0, 0, 0, 0), 1e-3, 0.0)),
    ("Nm", None),  # not Modelica unit syntax (N.m): exported by name only
])
def test_base_units_of_modelica_unit_strings(unit, expected):
    found = base_unit(unit)
    if expected is None:
        assert found is None
    else:
        assert found[0] == expected[0] and found[1] == pytest.approx(expected[1], rel=1e-15) and \
            found[2] == expected[2]


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_integer_and_boolean_parameters_are_typed(packaging_fmus, version):
    by_name = variables(packaging_fmus[("Switched", version)])
    integer, boolean = ("Integer", "Boolean") if version == 2 else ("Int32", "Boolean")
    assert (by_name["n"].type, by_name["n"].start, by_name["n"].min, by_name["n"].max) == (integer, "2", "1", "4")
    assert (by_name["enabled"].type, by_name["enabled"].start) == (boolean, "true")
    boost = by_name["boost"]
    assert (boost.type, boost.causality, boost.variability, boost.max) == (integer, "input", "discrete", "2")


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("interface", INTERFACES)
def test_integer_and_boolean_parameters_are_set_through_their_own_calls(packaging_fmus, version, interface):
    fmu = str(packaging_fmus[("Switched", version)])
    # fmpy sets an Integer through fmi2SetInteger / fmi3SetInt32 and a Boolean through SetBoolean
    result = simulate_fmu(fmu, fmi_type=interface, stop_time=1.0, output_interval=0.05, relative_tolerance=1e-10,
                          start_values={"n": 3, "boost": 1})
    np.testing.assert_allclose(result["x"], np.exp(-4 * result["time"]), rtol=1e-7)  # tolerance: as for Decay
    frozen = simulate_fmu(fmu, fmi_type=interface, stop_time=1.0, start_values={"enabled": False})
    np.testing.assert_array_equal(frozen["x"], 1.0)


# One set call on a fresh Co-Simulation instance, in a child process: in the full test session
# native code loaded by earlier tests (pythonfmu's libpython) has crashed later in-process calls.
SET_ONCE = """
import sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
fmu, name, value, accessor = sys.argv[1:]
description = read_model_description(fmu)
fmi2 = description.fmiVersion == "2.0"
slave = (FMU2Slave if fmi2 else FMU3Slave)(
    guid=description.guid if fmi2 else description.instantiationToken, instanceName="instance",
    unzipDirectory=extract(fmu, tempfile.mkdtemp()), modelIdentifier=description.coSimulation.modelIdentifier)
slave.instantiate()
vr = {v.name: v.valueReference for v in description.modelVariables}[name]
try:
    getattr(slave, accessor)([vr], [int(value) if accessor in ("setInteger", "setInt32") else float(value)])
    print("ACCEPTED")
except Exception as error:
    print("REFUSED", error)
"""


def set_once(fmu: Path, name: str, value, kind: str = "Real") -> str:
    """What the FMU logs and answers when ``name`` is set to ``value`` through the ``kind`` call."""
    import subprocess
    import sys

    version = read_model_description(str(fmu)).fmiVersion
    accessor = {"Real": "setReal", "Integer": "setInteger"}[kind] if version == "2.0" else \
        {"Real": "setFloat64", "Integer": "setInt32"}[kind]
    done = subprocess.run([sys.executable, "-c", SET_ONCE, str(fmu), name, str(value), accessor],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_a_value_outside_its_range_is_refused_naming_variable_value_and_range(packaging_fmus, version):
    answer = set_once(packaging_fmus[("Bounded", version)], "p", 2.0)
    assert "p = 2 is outside its range [-1, 1]" in answer and "REFUSED" in answer and "status 3" in answer
    assert "ACCEPTED" in set_once(packaging_fmus[("Bounded", version)], "p", -1.0)  # the range is closed
    answer = set_once(packaging_fmus[("Switched", version)], "n", 5, "Integer")
    assert "n = 5 is outside its range [1, 4]" in answer and "REFUSED" in answer


# The Integer input boost of Switched set through fmi2SetInteger / fmi3SetInt32 in each mode of a
# Model Exchange instance, in a child process (as SET_ONCE); prints "<mode> ACCEPTED" or "<mode> REFUSED".
SET_DISCRETE_INPUT_BY_MODE = """
import sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model
fmu, version = sys.argv[1], sys.argv[2]
description = read_model_description(fmu)
directory = extract(fmu, tempfile.mkdtemp())
identifier = description.modelExchange.modelIdentifier
if version == "2":
    model = FMU2Model(guid=description.guid, instanceName="instance", unzipDirectory=directory,
                      modelIdentifier=identifier)
    model.instantiate()
    model.setupExperiment()
    set_integer = model.setInteger
else:
    model = FMU3Model(guid=description.instantiationToken, instanceName="instance", unzipDirectory=directory,
                      modelIdentifier=identifier)
    model.instantiate()
    set_integer = model.setInt32
boost = {v.name: v.valueReference for v in description.modelVariables}["boost"]
def set_boost(mode, value):
    try:
        set_integer([boost], [value])
        print(mode, "ACCEPTED", flush=True)
    except Exception as error:
        print(mode, "REFUSED", error, flush=True)
set_boost("Instantiated", 1)
model.enterInitializationMode()
set_boost("InitializationMode", 1)
model.exitInitializationMode()
set_boost("EventMode", 2)
model.enterContinuousTimeMode()
set_boost("ContinuousTimeMode", 0)
model.enterEventMode()
set_boost("EventModeAgain", 0)
"""


@pytest.mark.parametrize("version, setter", [(2, "fmi2SetInteger"), (3, "fmi3SetInt32")], ids=["fmi2", "fmi3"])
def test_a_discrete_input_is_refused_in_continuous_time_mode_naming_it(packaging_fmus, version, setter):
    """FMI 2.0 (3.2.3) and 3.0 (3.1): Integer/Int32 and Boolean inputs change only at events,
    never in Continuous-Time Mode."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", SET_DISCRETE_INPUT_BY_MODE, str(packaging_fmus[("Switched", version)]),
                           str(version)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    answers = dict(line.split(" ", 1) for line in done.stdout.splitlines() if line.split(" ")[0] in (
        "Instantiated", "InitializationMode", "EventMode", "ContinuousTimeMode", "EventModeAgain"))
    for mode in ("Instantiated", "InitializationMode", "EventMode", "EventModeAgain"):
        assert answers[mode].startswith("ACCEPTED"), (mode, done.stdout)
    assert answers["ContinuousTimeMode"].startswith("REFUSED"), done.stdout
    assert f"{setter}: variable boost" in done.stdout and "cannot be set in Continuous-Time Mode" in done.stdout


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_a_value_of_the_wrong_type_is_refused(packaging_fmus, version):
    answer = set_once(packaging_fmus[("Switched", version)], "n", 3.0)
    assert "variable n (vr 1) is of type Integer, not Real" in answer and "REFUSED" in answer


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_final_parameters_and_constants_are_not_settable(packaging_fmus, version):
    fmu = packaging_fmus[("Bounded", version)]
    by_name = variables(fmu)
    assert by_name["fixedByDeclaration"].causality == "calculatedParameter"
    assert by_name["fixedByModification"].causality == "calculatedParameter"  # extends Base(final ... = 3)
    assert by_name["offset.k"].causality == "calculatedParameter"  # Offset offset(final k = 6)
    assert by_name["p"].causality == "parameter"
    assert "c" not in by_name  # a constant is folded in, never exported as settable
    answer = set_once(fmu, "fixedByModification", 1.0)
    assert "fixedByModification (vr 2) is a final parameter; it cannot be set" in answer and "REFUSED" in answer
    result = simulate_fmu(str(fmu), stop_time=0.1)
    np.testing.assert_array_equal(result["y"], 0.5 + 2 + 3 + 4 + 6)  # p + the finals + c, exact in binary


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_the_gantry_up_is_not_a_settable_parameter(plant_fmus, version):
    fmu = plant_fmus[("gantry", version)]
    assert variables(fmu)["up"].causality == "calculatedParameter"
    answer = set_once(fmu, "up", 1.0)
    assert "up (vr 7) is a final parameter" in answer and "REFUSED" in answer


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_no_empty_outputs_or_derivatives_elements(packaging_fmus, version):
    no_outputs = model_description(packaging_fmus[("NoOutputs", version)]).find("ModelStructure")
    no_states = model_description(packaging_fmus[("NoStates", version)]).find("ModelStructure")
    if version == 2:
        assert no_outputs.find("Outputs") is None and no_outputs.find("Derivatives") is not None
        assert no_states.find("Derivatives") is None and no_states.find("Outputs") is not None
    else:
        assert no_outputs.find("Output") is None and no_outputs.find("ContinuousStateDerivative") is not None
        assert no_states.find("ContinuousStateDerivative") is None and no_states.find("Output") is not None


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("interface", INTERFACES)
def test_models_without_outputs_or_states_simulate(packaging_fmus, version, interface):
    lagging = simulate_fmu(str(packaging_fmus[("NoOutputs", version)]), fmi_type=interface, stop_time=1.0,
                           output_interval=0.05, relative_tolerance=1e-10, output=["x"])
    # x' = y - x with y = 0: x = exp(-t); tolerance as for Decay
    np.testing.assert_allclose(lagging["x"], np.exp(-lagging["time"]), rtol=1e-7)
    gain = simulate_fmu(str(packaging_fmus[("NoStates", version)]), fmi_type=interface, stop_time=1.0,
                        start_values={"u": 1.5})
    np.testing.assert_array_equal(gain["y"], 3.0)  # y = 2 u, exact in binary


@pytest.mark.parametrize("plant, target", [("NoOutputs", "y"), ("NoStates", "u")])
def test_models_without_outputs_or_states_run_in_dipc_simulate(packaging_fmus, tmp_path, plant, target):
    import pandas as pd

    out = tmp_path / "run.csv"
    # Switched (x = exp(-2 t), no inputs) drives the plant's input
    status = dipc(["simulate", "--plant", str(packaging_fmus[(plant, 2)]), "--controller",
                   str(packaging_fmus[("Switched", 3)]), "--connect", f"controller.x=plant.{target}",
                   "--stop", "1", "--step", "0.01", "--out", str(out)])
    assert status == 0
    run = pd.read_csv(out)
    assert run["time"].iloc[-1] == pytest.approx(1.0)
    if plant == "NoStates":  # y = 2 u, u the controller's x of the same or the previous step (coupling)
        assert run["plant.y"].iloc[0] == 2.0
        assert np.all(np.diff(run["plant.y"]) < 0)


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_dipc_simulate_records_and_summarises_a_state_that_is_no_output(packaging_fmus, tmp_path, capsys, version):
    import pandas as pd

    out = tmp_path / "run.csv"
    # NoOutputs' x is a plain Real state; Switched's output x = exp(-2 t) drives its input y
    status = dipc(["simulate", "--plant", str(packaging_fmus[("NoOutputs", version)]), "--controller",
                   str(packaging_fmus[("Switched", 3)]), "--connect", "controller.x=plant.y",
                   "--stop", "1", "--step", "0.01", "--out", str(out)])
    printed = capsys.readouterr().out
    assert status == 0
    run = pd.read_csv(out)
    t = run["time"].to_numpy()
    # x' = exp(-2 t) - x, x(0) = 1: x = 2 exp(-t) - exp(-2 t); the coupling holds y over each
    # 0.01 s step, an error of the order of h |y'| / 2 = 0.01
    np.testing.assert_allclose(run["plant.x"], 2 * np.exp(-t) - np.exp(-2 * t), atol=5e-3)
    assert f"plant.x = {run['plant.x'].iloc[-1]:.4g}" in printed.split("final state: ")[1].splitlines()[0]
    # at t = 1 s x still falls by 7 % of its range over the last 0.1 s: not settled
    assert "plant.x" in printed.split("settled: no, still moving: ")[1].split(" (rule")[0]


def test_a_package_constant_is_lost_no_more_when_package_mo_sorts_last():
    # Units.mo sorts before package.mo: parsed first, pymoca would keep only PackagingLib's classes
    assert "g_n" in load_package(LIBRARY).tree.classes["PackagingLib"].symbols
    assert load_package(PACKAGE, [LIBRARY]).own_classes == ("PackagingTests",)


# ---- dipc build: which models, libraries, failures --------------------------------------------

def test_dipc_build_builds_the_models_with_an_experiment_annotation(tmp_path, capsys):
    status = dipc(["build", "--modelica", str(PACKAGE), "--library", str(LIBRARY), "--out", str(tmp_path)])
    assert status == 0, capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "fmi2").glob("*.fmu")) == ["Decay.fmu", "FreeFall.fmu"]
    assert not (tmp_path / "controllers").exists()  # no DIPC plant built: no controllers, no empty folder


def test_a_missing_library_is_named_and_the_other_models_still_build(tmp_path, capsys):
    status = dipc(["build", "--modelica", str(PACKAGE), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 1
    assert "FreeFall.mo:3: PackagingTests.FreeFall uses PackagingLib.g_n, but no library named PackagingLib was " \
           "given; pass the folder that holds package PackagingLib with --library DIR" in err
    assert "1 of 2 models failed: PackagingTests.FreeFall" in err and "Traceback" not in err
    assert (tmp_path / "fmi2" / "Decay.fmu").is_file() and (tmp_path / "fmi3" / "Decay.fmu").is_file()


def test_a_library_that_is_not_a_folder_is_refused(tmp_path, capsys):
    status = dipc(["build", "--modelica", str(PACKAGE), "--library", str(LIBRARY / "package.mo"), "--out",
                   str(tmp_path)])
    assert status == 2
    assert f"library {LIBRARY / 'package.mo'}: not a folder; give the folder that holds the package" in \
        capsys.readouterr().err


def test_modelica_standard_library_used_but_not_given(tmp_path):
    write_package(tmp_path / "src", {"UsesMsl.mo": "model UsesMsl\n  import SI = Modelica.Units.SI;\n"
                                                   "  SI.Length x(start = 1, fixed = true);\nequation\n"
                                                   "  der(x) = -x;\nend UsesMsl;\n"})
    report = build_models(tmp_path / "src", tmp_path / "out")
    [failure] = report.failures
    assert isinstance(failure.error, MissingLibraryError)
    with pytest.raises(MissingLibraryError, match=r"UsesMsl\.mo:2: UsesMsl uses Modelica\.Units\.SI, but no library "
                                                  r"named Modelica was given"):
        raise failure.error


def test_a_short_model_name_is_accepted_when_unique(tmp_path, capsys):
    assert dipc(["build", "--modelica", str(PACKAGE), "--model", "NoStates", "--out", str(tmp_path)]) == 0
    assert [p.name for p in (tmp_path / "fmi2").glob("*.fmu")] == ["NoStates.fmu"]
    assert dipc(["build", "--modelica", str(PACKAGE), "--model", "Nowhere", "--out", str(tmp_path)]) == 2
    assert "model 'Nowhere' not found" in capsys.readouterr().err


def test_an_ambiguous_short_name_lists_the_candidates(tmp_path):
    write_package(tmp_path, {"P.mo": "package P\n  package A\n    model M\n      Real x(start = 1, fixed = true);\n"
                                     "    equation\n      der(x) = -x;\n    end M;\n  end A;\n  package B\n"
                                     "    model M\n      Real x(start = 1, fixed = true);\n    equation\n"
                                     "      der(x) = -x;\n    end M;\n  end B;\nend P;\n"})
    with pytest.raises(ModelNotFoundError, match=r"model name 'M' is ambiguous: P\.A\.M, P\.B\.M"):
        load_package(tmp_path).resolve_model_name("M")


def test_without_experiment_annotations_every_non_partial_model_is_selected(tmp_path):
    from fmu.build import select_models

    write_package(tmp_path, {"Q.mo": "package Q\n  partial model Base\n    Real x(start = 1, fixed = true);\n"
                                     "  end Base;\n  model One\n    extends Base;\n  equation\n    der(x) = -x;\n"
                                     "  end One;\n  model Two\n    extends Base;\n  equation\n    der(x) = -2*x;\n"
                                     "  end Two;\nend Q;\n"})
    assert select_models(load_package(tmp_path)) == ["Q.One", "Q.Two"]


def test_one_failing_model_is_reported_and_the_others_build(tmp_path, capsys):
    good = "model Good\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -x;\n" \
           "  annotation(experiment(StopTime = 1));\nend Good;\n"
    bad = "model Bad\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -k*x;\n" \
          "  annotation(experiment(StopTime = 1));\nend Bad;\n"
    write_package(tmp_path / "src", {"Good.mo": good, "Bad.mo": bad})
    status = dipc(["build", "--modelica", str(tmp_path / "src"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 1
    assert f"{tmp_path / 'src' / 'Bad.mo'}:4: Bad: undeclared name 'k'" in err and "Traceback" not in err
    assert (tmp_path / "out" / "fmi2" / "Good.fmu").is_file()
    assert not (tmp_path / "out" / "fmi2" / "Bad.fmu").exists()


def test_a_syntax_error_in_a_library_file_names_it(tmp_path):
    gain = "within BrokenLib;\nmodel Gain\n  parameter Real k = 2\nend Gain;\n"  # no ";" after the 2
    library = write_package(tmp_path / "BrokenLib", {"package.mo": "within ;\npackage BrokenLib\nend BrokenLib;\n",
                                                     "Gain.mo": gain})
    write_package(tmp_path / "src", {"M.mo": "model M\n  BrokenLib.Gain g;\n  Real x(start = 1, fixed = true);\n"
                                             "equation\n  der(x) = -g.k*x;\nend M;\n"})
    [failure] = build_models(tmp_path / "src", tmp_path / "out", libraries=[library]).failures
    with pytest.raises(ModelicaSyntaxError, match=r"BrokenLib/Gain\.mo:4: Modelica syntax error"):
        raise failure.error


def test_vendor_annotations_are_ignored():
    # Decay carries __OpenModelica_simulationFlags(...) and __OpenModelica_commandLineOptions = "..."
    experiment = load_package(PACKAGE, [LIBRARY]).experiment("PackagingTests.Decay")
    assert (experiment.stop_time, experiment.tolerance) == (2.0, 1e-10)


@pytest.mark.parametrize("source, message", [
    ("model E\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -sin(x, 2);\nend E;\n",
     r"E\.mo:4: E: wrong number of arguments in a call of sin: takes 1, 2 given"),
    ("model E\n  function twice\n    input Real u;\n    output Real y;\n  algorithm\n    y := 2*u;\n"
     "  end twice;\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -twice(x, 3);\nend E;\n",
     r"E\.mo:10: E: wrong number of arguments in a call of E\.twice: takes 1, 2 given"),
    ("model E\n  Real x(start = 1, fixed = true);\n  parameter Boolean on = true;\nequation\n"
     "  der(x) = -x + on;\nend E;\n",
     r"E\.mo:5: E: type mismatch: Boolean on in an arithmetic expression \(\+\)"),
    ("model E\n  Real x(start = 1, fixed = true);\n  Real y;\nequation\n  der(x) = -x;\n  y = x.z;\nend E;\n",
     r"E\.mo:6: E: undeclared name 'x\.z'$"),  # pymoca alone reads x.z as x
    ("model E\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -Modelica.Constants.pi*x;\nend E;\n",
     r"E\.mo:4: E: undeclared name 'Modelica\.Constants\.pi': no variable Modelica, and no library named Modelica "
     r"was given"),
    ("model E\n  type Length = Real(unit = \"m\");\n  Lenght x(start = 1, fixed = true);\nequation\n"
     "  der(x) = -x;\nend E;\n", r"E\.mo:3: E: type Lenght of x not found"),
    ("model E\n  parameter Integer n = 2.5;\n  Real x(start = 1, fixed = true);\nequation\n  der(x) = -n*x;\nend E;\n",
     r"E\.mo:2: E: type mismatch: Integer n has value 2\.5, a Real"),  # pymoca alone truncates it to 2
    ("model E\n  parameter Real m(min = 0) = -1;\n  Real x(start = 1, fixed = true);\nequation\n"
     "  der(x) = -m*x;\nend E;\n",
     r"E: m = -1 is outside its range \[0, inf\]"),
    ("package P\n  function f\n    input Real x;\n    output Real y;\n  algorithm\n    y := k3*x;\n  end f;\n"
     "  model E\n    Real x(start = 1, fixed = true);\n  equation\n    der(x) = -f(x);\n  end E;\nend P;\n",
     r"E\.mo:6: P\.E: undeclared name 'k3'$"),  # in a function of the package, not of the model
    ("model E\n  Real q[4](each start = 1, each fixed = true);\n  Real v[4];\nequation\n  for i in 1:4 loop\n"
     "    der(q[i]) = v[i];\n    v[i] = -q[i + 1];\n  end for;\nend E;\n",
     r"E\.mo:7: E: index 5 of q is out of bounds: q has size 4 \(indices 1 to 4\)$"),
])
def test_semantic_errors_are_named(tmp_path, source, message):
    write_package(tmp_path / "src", {"E.mo": source})
    with pytest.raises((UnsupportedModelError, MissingLibraryError), match=message):
        raise build_models(tmp_path / "src", tmp_path / "out").failures[0].error
