"""`dipc equiv` and `dipc reference` for any model: the Modelica Association's Reference-FMUs
(FMI 2 and 3 builds, independent of this suite) and FMUs of the suite's compiler from small
models that differ from each other in one known way."""
import gzip
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from reports.cli import main as dipc
from validation.model_equivalence import MslResult, compare_models, load_model_side

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"  # beside the clone, here and in CI
REFERENCE_FMUS = SHARED / "reference-fmus"
MSL_RESULTS = SHARED / "modelica-libraries" / "msl-reference-results"
OSCILLATOR = REPO / "tests" / "data" / "modelica" / "Oscillator" / "DampedOscillator.mo"

needs_reference_fmus = pytest.mark.skipif(not REFERENCE_FMUS.is_dir(),
                                          reason=f"the Reference-FMUs are not at {REFERENCE_FMUS}")


def reference_fmu(version: int, name: str) -> Path:
    return REFERENCE_FMUS / f"fmi{version}" / f"{name}.fmu"


def equiv(capsys, tmp_path, *arguments) -> tuple[int, str]:
    status = dipc(["equiv", *map(str, arguments), "--junit", str(tmp_path / "junit.xml")])
    return status, capsys.readouterr().out


#: One change each to the damped oscillator's source: (text replaced, replacement).
OSCILLATOR_VARIANTS = {
    "original": ("", ""),
    "stiffer": ('stiffness(unit = "N/m") = 8', 'stiffness(unit = "N/m") = 8.2'),
    "cubic_spring": ("springForce = -stiffness*position;", "springForce = -stiffness*position - position^3;"),
    "energy_output": ('  output Real springForce(unit = "N") "Force of the spring on the mass";',
                      '  output Real springForce(unit = "N") "Force of the spring on the mass";\n'
                      '  output Real kineticEnergy(unit = "J") = 0.5*mass*velocity^2 "Kinetic energy";'),
}


@pytest.fixture(scope="session")
def oscillators(tmp_path_factory) -> dict:
    """FMI 2 FMUs of the damped oscillator and its variants, built by the suite's compiler."""
    from fmu.build import build_package

    built = {}
    source = OSCILLATOR.read_text()
    for variant, (old, new) in OSCILLATOR_VARIANTS.items():
        assert old in source
        folder = tmp_path_factory.mktemp(f"oscillator-{variant}")
        (folder / "source").mkdir()
        (folder / "source" / OSCILLATOR.name).write_text(source.replace(old, new) if old else source)
        fmus = build_package(folder / "source", folder / "fmus")
        built[variant] = next(b.path for b in fmus if b.fmi_version == 2)
    return built


@needs_reference_fmus
@pytest.mark.parametrize("name", ["VanDerPol", "Dahlquist"])
def test_fmi2_and_fmi3_builds_of_a_reference_fmu_agree(capsys, tmp_path, name):
    status, output = equiv(capsys, tmp_path, reference_fmu(2, name), reference_fmu(3, name))
    assert status == 0, output
    assert output.startswith("EQUIVALENT")
    cases = ET.parse(tmp_path / "junit.xml").getroot().findall(".//testcase")
    names = {case.get("name") for case in cases}
    # one case per signal and scenario, one per eigenvalue and operating point
    assert {"x0 [default_experiment]", "x1 [mu_plus_1pct]", "lambda[0] [start]", "lambda[1] [end]"} <= names \
        if name == "VanDerPol" else {"x [k_minus_1pct]", "lambda[0] [end]"} <= names


@needs_reference_fmus
def test_an_added_output_is_an_interface_difference(capsys, tmp_path):
    """The Reference-FMUs' FMI 3 BouncingBall declares one output more than its FMI 2 build: h_ft."""
    status, output = equiv(capsys, tmp_path, reference_fmu(2, "BouncingBall"), reference_fmu(3, "BouncingBall"))
    assert status == 1
    assert "interface:\n  output h_ft: only in B\n" in output
    status, output = equiv(capsys, tmp_path, reference_fmu(2, "BouncingBall"), reference_fmu(3, "BouncingBall"),
                           "--interface-only-warn")
    assert status == 0 and "only the interface differs" in output


def test_an_added_output_of_a_compiled_model_is_an_interface_difference(oscillators, capsys, tmp_path):
    status, output = equiv(capsys, tmp_path, oscillators["original"], oscillators["energy_output"])
    assert status == 1
    assert "  output kineticEnergy: only in B" in output
    assert "trajectories" not in output  # the behaviour of the common outputs is the same


def test_a_changed_parameter_start_is_named_with_both_values(oscillators, capsys, tmp_path):
    status, output = equiv(capsys, tmp_path, oscillators["original"], oscillators["stiffer"])
    assert status == 1
    assert "  parameter stiffness: start 8.0 → 8.2 N/m" in output
    # and the default run shows it: the frequency rises by sqrt(8.2/8) - 1 = 1.2 %
    assert "] position: max |B - A|" in output
    assert "eigenvalues: 4 of 4 differ" in output  # a pair at the start point and at the end


def test_a_changed_equation_is_caught_by_the_behaviour(oscillators, capsys, tmp_path):
    plots = tmp_path / "plots"
    status, output = equiv(capsys, tmp_path, oscillators["original"], oscillators["cubic_spring"], "--plots", plots)
    assert status == 1
    assert "interface:" not in output  # same variables, same start values
    comparison = compare_models(load_model_side(oscillators["original"]), load_model_side(oscillators["cubic_spring"]))
    failing = [r for r in comparison.records if r.verdict.value == "fail" and r.stage == "equivalence:trajectory"]
    assert {r.element for r in failing} >= {"position", "velocity", "springForce"}
    # the cubic term adds -position^3 = -1 N at the start: the spring force leaves its tube at once
    spring = next(r for r in failing if r.element == "springForce" and r.scenario == "default_experiment")
    assert spring.extra["first_violation_time"] == 0.0
    lines = output.splitlines()
    worst_first = lines[lines.index("trajectories (largest deviation against its tube first):") + 1]
    assert "x the tube half-height" in worst_first and "leaves the tube at t = " in worst_first
    assert sorted(p.name for p in plots.iterdir()) == sorted(
        f"{r.scenario}__{r.element}.png" for r in failing)
    assert len(ET.parse(tmp_path / "junit.xml").getroot().findall(".//failure")) >= len(failing)


@needs_reference_fmus
@pytest.mark.parametrize("version", [2, 3])
def test_a_stateless_fmu_skips_the_linearisation_and_says_so(capsys, tmp_path, version):
    status, output = equiv(capsys, tmp_path, reference_fmu(version, "Feedthrough"), reference_fmu(version, "Feedthrough"))
    assert status == 0, output
    assert "Feedthrough.fmu: no continuous states: linearisation invariants skipped" in output
    assert "linearisation:" not in output
    # its real continuous input got a step and a chirp
    names = {case.get("name") for case in ET.parse(tmp_path / "junit.xml").getroot().findall(".//testcase")}
    assert "Float64_continuous_output [chirp_Float64_continuous_input]" in names


def write_msl_layout(folder: Path, name: str, time: np.ndarray, signals: dict) -> Path:
    """An MSL / MAP-LIB reference result: <name>.csv.gz and comparisonSignals.txt."""
    folder.mkdir(parents=True)
    header = ",".join(f'"{n}"' for n in ["time", *signals])
    rows = [",".join(f"{v:.17g}" for v in row) for row in np.column_stack([time, *signals.values()])]
    with gzip.open(folder / f"{name}.csv.gz", "wt") as stream:
        stream.write("\n".join([header, *rows]) + "\n")
    (folder / "comparisonSignals.txt").write_text("\n".join(["time", *signals]) + "\n")
    return folder


@needs_reference_fmus
@pytest.mark.parametrize("rate, agrees", [(1.0, True), (1.05, False)])
def test_an_fmu_against_an_msl_layout_reference_of_its_exact_solution(capsys, tmp_path, rate, agrees):
    """Dahlquist's test equation dx/dt = -k x, x(0) = 1, k = 1: x = exp(-t). A 5 % faster decay
    differs by up to 0.018 near t = 1 s, beyond csv-compare's tube there (2e-3 of the range 1 plus
    what the 0.02 s half-width allows on a slope of -0.37: about 0.009)."""
    time = np.linspace(0, 10, 501)
    folder = write_msl_layout(tmp_path / "Tests.Dahlquist", "Dahlquist", time, {"x": np.exp(-rate * time)})
    status, output = equiv(capsys, tmp_path, folder, reference_fmu(3, "Dahlquist"))
    assert status == (0 if agrees else 1), output
    assert "a result without a model description: interface not compared" in output
    if not agrees:
        assert "[msl_reference] x leaves the tube at t = " in output


@pytest.mark.skipif(not MSL_RESULTS.is_dir(), reason=f"the MSL reference results are not at {MSL_RESULTS}")
def test_an_msl_reference_folder_is_read_and_compared(tmp_path):
    source = MSL_RESULTS / "Modelica.Blocks.Examples.Filter"
    reference = MslResult(source)
    assert reference.signal_names[:2] == ["Bessel.x[1]", "Bessel.x[2]"] and len(reference.signal_names) == 12
    assert reference.scenarios[0].start_time == reference.time[0]
    same = compare_models(reference, MslResult(source))
    assert same.records and all(r.verdict.value == "pass" for r in same.records)

    shifted = {name: values.copy() for name, values in reference.values.items()}
    late = reference.time > 0.5 * reference.time[-1]
    span = np.ptp(shifted["Butterworth.x[2]"])
    shifted["Butterworth.x[2]"][late] += 0.01 * span  # five times the tube's half-height
    copy = write_msl_layout(tmp_path / "Modelica.Blocks.Examples.Filter", "Filter", reference.time, shifted)
    changed = compare_models(reference, MslResult(copy))
    failing = [r for r in changed.records if r.verdict.value != "pass"]
    assert [r.element for r in failing] == ["Butterworth.x[2]"]
    assert failing[0].extra["first_violation_time"] == pytest.approx(0.5 * reference.time[-1], rel=0.01)


@needs_reference_fmus
def test_a_reference_set_of_any_fmu_round_trips_and_is_not_overwritten(capsys, tmp_path):
    out = tmp_path / "golden"
    assert dipc(["reference", str(reference_fmu(2, "VanDerPol")), "--out", str(out)]) == 0
    capsys.readouterr()
    status, output = equiv(capsys, tmp_path, out, reference_fmu(3, "VanDerPol"))
    assert status == 0, output
    assert dipc(["reference", str(reference_fmu(2, "VanDerPol")), "--out", str(out)]) == 2
    refusal = capsys.readouterr().err
    assert "already holds a reference result set" in refusal and "pass --force to overwrite it" in refusal
    assert dipc(["reference", str(reference_fmu(3, "Dahlquist")), "--out", str(out), "--force"]) == 0
    capsys.readouterr()
    status, output = equiv(capsys, tmp_path, out, reference_fmu(3, "VanDerPol"))
    assert status == 1 and "only in" in output


def test_unusable_sides_exit_2(capsys, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    status = dipc(["equiv", str(empty), str(empty), "--scenarios", "derived", "--junit", str(tmp_path / "j.xml")])
    assert status == 2
    assert "neither an FMU nor a reference result set" in capsys.readouterr().err
    msl = write_msl_layout(tmp_path / "Broken", "Broken", np.linspace(0, 1, 3), {"y": np.zeros(3)})
    (msl / "comparisonSignals.txt").write_text("time\ny\nz\n")
    assert dipc(["equiv", str(msl), str(msl), "--junit", str(tmp_path / "j.xml")]) == 2
    assert "comparisonSignals.txt names signals the result lacks: z" in capsys.readouterr().err


def test_a_scenario_file_of_the_user_overrides_the_derived_scenarios(oscillators, capsys, tmp_path):
    """Both sides run the file's scenarios: with the stiffness set to the changed default 8.2 N/m
    the two oscillators move alike (a step of the force included). The interface and the
    linearisations at the defaults (the default experiment's start and end) still differ."""
    scenarios = tmp_path / "scenarios.toml"
    scenarios.write_text("""
[[scenarios]]
name = "stiff"
parameters = { stiffness = 8.2 }
initial = { position = [0.5, -0.5] }
step_input = { time = 1.0, before = { force = 0.0 }, after = { force = 1.0 } }
stop_time = 2.0
step_size = 0.01
""")
    status, output = equiv(capsys, tmp_path, oscillators["original"], oscillators["stiffer"], "--scenarios", scenarios)
    assert status == 1
    assert "parameter stiffness: start 8.0 → 8.2 N/m" in output and "eigenvalues: 4 of 4 differ" in output
    assert "trajectories" not in output
    names = {case.get("name") for case in ET.parse(tmp_path / "junit.xml").getroot().findall(".//testcase")}
    assert {"position [stiff/position=0.5]", "springForce [stiff/position=-0.5]"} <= names
    assert not any("default_experiment" in name for name in names)

    scenarios.write_text('[[scenarios]]\nname = "bad"\nchecks = ["trajectory"]\n')
    assert dipc(["equiv", str(oscillators["original"]), str(oscillators["stiffer"]), "--scenarios", str(scenarios),
                 "--junit", str(tmp_path / "junit.xml")]) == 2
    assert "checks do not apply to a comparison's scenarios" in capsys.readouterr().err
