"""Model equivalence as a CI gate: the fresh FMU matches the golden record; a changed model does not."""
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from reports.cli import main as dipc
from validation.equivalence import REFERENCE_FILE, compare_sides, equivalence_scenarios, load_side
from validation.fmu_checks import TRAJECTORY_TOLERANCE, reference_signals
from validation.records import Verdict
from validation.scenarios import scenario_from_json
from validation.tubes import compare_to_tube

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "validation" / "golden" / "InvertedDoublePendulum"


def test_golden_record_agrees_with_the_first_principles_truth():
    """The committed record is anchored to the truth, not only to an earlier build."""
    manifest = json.loads((GOLDEN / REFERENCE_FILE).read_text())
    side = load_side(GOLDEN)
    for scenario in map(scenario_from_json, manifest["scenarios"]):
        times, signals = side.signals(scenario)
        truth_signals = reference_signals(scenario, times)
        for name in ("x", "theta1", "theta2", "omega1", "totalEnergy"):
            record = compare_to_tube(name, times, truth_signals[name], signals[name],
                                     TRAJECTORY_TOLERANCE["CoSimulation"], scenario=scenario.name).record
            assert record.verdict is Verdict.PASS, record.message


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_fresh_fmu_is_equivalent_to_the_golden_record(plant_fmus, version, tmp_path, capsys):
    junit = tmp_path / "junit.xml"
    status = dipc(["equiv", str(GOLDEN), str(plant_fmus["inverted", version]), "--junit", str(junit)])
    output = capsys.readouterr().out
    assert status == 0, output
    assert "EQUIVALENT: all" in output
    cases = ET.parse(junit).getroot().findall(".//testcase")
    assert cases and not ET.parse(junit).getroot().findall(".//failure")


def test_two_fmus_of_the_same_system_are_equivalent(plant_fmus):
    records = compare_sides(load_side(plant_fmus["inverted", 2]), load_side(plant_fmus["inverted", 3]))
    assert records and all(r.verdict is Verdict.PASS for r in records)


def test_other_configuration_is_not_equivalent(plant_fmus):
    records = compare_sides(load_side(plant_fmus["inverted", 2]), load_side(plant_fmus["gantry", 2]))
    assert [r.element for r in records if r.verdict is Verdict.FAIL] == ["configuration"]


@pytest.mark.parametrize("defect, symptom", [
    ("heavier_cart_default", "  eigenvalues: "),
    ("no_centrifugal", "max |B - A| "),
])
def test_perturbed_model_is_not_equivalent(defective_plant_fmus, tmp_path, capsys, defect, symptom):
    variant = defective_plant_fmus[defect]
    status = dipc(["equiv", str(GOLDEN), str(variant), "--junit", str(tmp_path / "junit.xml")])
    output = capsys.readouterr().out
    assert status == 1
    assert "NOT EQUIVALENT" in output and symptom in output
    assert "configuration configuration" not in output
    # trajectories lead, largest deviation against its tube first; then one line per invariant kind
    lines = output.splitlines()
    ratios = [float(line.split(" = ")[1].split(" x ")[0]) for line in lines if "x the tube half-height" in line]
    assert ratios == sorted(ratios, reverse=True)
    if ratios:
        assert lines.index("trajectories (largest deviation against its tube first):") < lines.index("linearisation:")
    invariant_lines = lines[lines.index("linearisation:") + 1:-1]
    assert [line.split(":")[0].strip() for line in invariant_lines] == [
        "eigenvalues", "Markov parameters", "transfer-function values"]
    failures = ET.parse(tmp_path / "junit.xml").getroot().findall(".//failure")
    assert failures


def test_dropped_velocity_term_keeps_the_linearisation_invariants(defective_plant_fmus):
    """A centrifugal term vanishes at the equilibrium: only the trajectories can see it."""
    variant = defective_plant_fmus["no_centrifugal"]
    records = compare_sides(load_side(GOLDEN), load_side(variant))
    failing_stages = {r.stage for r in records if r.verdict is not Verdict.PASS}
    assert failing_stages == {"equivalence:trajectory"}


def test_a_side_whose_fmu_fails_a_scenario_is_not_equivalent(plant_fmus):
    """A model with a sign slipped (axm2's centripetal term) stops with 'step size underflow' in
    the scenarios with large motions: that side fails those scenarios and the comparison goes on
    (dipc equiv ended in 'internal error' before). Here every run of the second side raises
    fmpy's exception for a failed doStep."""
    from dataclasses import replace

    from fmpy.fmi1 import FMICallException

    reference = load_side(plant_fmus["inverted", 2])

    def failing_signals(scenario):
        raise FMICallException(function="fmi2DoStep", status=3)

    broken = replace(load_side(plant_fmus["inverted", 3]), label="broken.fmu", signals=failing_signals)
    records = compare_sides(reference, broken)
    runs = [r for r in records if r.element == "run"]
    assert runs and all(r.verdict is Verdict.FAIL for r in runs)
    assert len(runs) == len(equivalence_scenarios("inverted"))
    assert "broken.fmu failed to run scenario" in runs[0].message and "fmi2DoStep failed" in runs[0].message
    assert any(r.stage != "equivalence:trajectory" and r.verdict is Verdict.PASS for r in records)  # invariants still compared

    records = compare_sides(broken, reference)
    assert {r.verdict for r in records if r.element == "run"} == {Verdict.ERROR}


def test_unusable_inputs_exit_2(tmp_path, plant_fmus, capsys):
    not_a_zip = tmp_path / "plain.fmu"
    not_a_zip.write_text("no zip")
    assert dipc(["equiv", str(GOLDEN), str(not_a_zip), "--junit", str(tmp_path / "j.xml")]) == 2
    assert "plain.fmu: not a zip archive" in capsys.readouterr().err

    broken = tmp_path / "broken-reference"
    broken.mkdir()
    (broken / REFERENCE_FILE).write_text("{not json")
    assert dipc(["equiv", str(broken), str(plant_fmus["inverted", 2]), "--junit", str(tmp_path / "j.xml")]) == 2
    assert "reference.json: not valid JSON" in capsys.readouterr().err

    assert dipc(["equiv", str(tmp_path / "absent"), str(plant_fmus["inverted", 2])]) == 2
    assert "no such FMU or reference result set" in capsys.readouterr().err


def test_reference_round_trip(plant_fmus, tmp_path):
    """A reference written now compares equal to the FMU it came from, sample for sample."""
    out = tmp_path / "ref"
    assert dipc(["reference", str(plant_fmus["gantry", 3]), "--out", str(out)]) == 0
    side = load_side(out)
    fmu_side = load_side(plant_fmus["gantry", 3])
    scenario = side.scenarios[0]
    times, stored = side.signals(scenario)
    fresh_times, fresh = fmu_side.signals(scenario)
    np.testing.assert_array_equal(times, fresh_times)
    for name, values in stored.items():
        np.testing.assert_array_equal(values, fresh[name])  # 17 significant digits: exact


def test_a_changed_parameter_default_of_the_plant_is_named_with_both_values(plant_fmus, defective_plant_fmus,
                                                                           tmp_path, capsys):
    """m1's default 1 kg became 1.05 kg (tests/conftest.py): the interface names it, the DIPC
    scenarios set every parameter and cannot see it. A reference set written before interfaces
    were recorded (the committed golden record) says that it compares none."""
    variant = defective_plant_fmus["heavier_cart_default"]
    status = dipc(["equiv", str(plant_fmus["inverted", 2]), str(variant), "--junit", str(tmp_path / "junit.xml")])
    output = capsys.readouterr().out
    assert status == 1
    assert "interface:\n  parameter m1: start 1.0 → 1.05 kg\n" in output
    dipc(["equiv", str(GOLDEN), str(variant), "--junit", str(tmp_path / "junit.xml")])
    assert "InvertedDoublePendulum: a reference set written before interfaces were recorded" in capsys.readouterr().out
    reference = tmp_path / "reference"
    assert dipc(["reference", str(plant_fmus["inverted", 2]), "--out", str(reference)]) == 0
    assert json.loads((reference / REFERENCE_FILE).read_text())["interface"]
