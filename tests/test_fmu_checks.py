"""FMU checks (validation.fmu_checks): the suite's FMUs pass every check, deliberately wrong models
fail the checks that should catch them with messages naming the symptom, and name maps translate
an FMU with other variable names.

The truth is validation.truth (sympy Lagrange equations from the mass positions, scipy DOP853 at
rtol = atol = 1e-12); the tolerances are the module's documented defaults (trajectory tubes
1e-6 of the range for Co-Simulation, 1e-4 for Model Exchange; energy drift 1e-8 / 1e-6 of the
energy scale; mirror 1e-8; linearisation 1e-8 of max |A|). Scenarios are 1 s long here to keep
the tests fast; the defects below change the motion by percent within 0.1 s.
"""
import json
import re
import tempfile
from collections import Counter
from pathlib import Path

import pytest

from fmu_edits import RENAMED, renamed_fmu, rewritten_fmu, with_model_description
from validation.fmu_checks import (FmuSetupError, check_fmu, detect_configuration, parameter_set_label,
                                   run_fmu_checks, simulate_scenario)
from cosim.name_map import NameMap, NameMapError
from validation.namemap import load_plant_name_map
from validation import audit
from validation.records import Verdict, fmu_failures
from validation.tubes import TubeTolerance
from validation.scenarios import (LARGE_ANGLES, OTHER_PARAMETERS, SMALL_ANGLES, Scenario, StepInput,
                                  default_scenarios, scenario_from_json, scenario_to_json)

NAMEMAP_FOLDER = Path(__file__).resolve().parents[1] / "validation" / "namemaps"
ALL_STAGES = {"fmu:trajectory", "fmu:energy", "fmu:symmetry", "fmu:linearisation", "fmu:eigenvalues",
              "fmu:controllability"}


def short_scenarios(configuration: str) -> list[Scenario]:
    """Unforced large angles, a force step with torques, other parameters: 1 s each."""
    return [
        Scenario("large_angles", configuration, initial_state=LARGE_ANGLES, stop_time=1.0),
        Scenario("forced_step", configuration, initial_state=SMALL_ANGLES, stop_time=1.0,
                 inputs=StepInput(before={"T1": -0.4, "T2": 0.25}, after={"F": 1.5, "T1": -0.4, "T2": 0.25},
                                  time=0.5)),
        Scenario("other_parameters", configuration, parameters=OTHER_PARAMETERS, initial_state=LARGE_ANGLES,
                 stop_time=1.0),
    ]


def failing(records, stage=None):
    return [r for r in records if r.verdict is not Verdict.PASS and (stage is None or r.stage == stage)]


def printed_stage(configuration):
    """The stage (document line) of the hand derivation's printed eigenvalues of a configuration."""
    (line,) = [p.line for p in audit.printed_eigenvalues() if p.plant.configuration == configuration]
    return f"line {line}"


# -- the suite's FMUs ---------------------------------------------------------------------------

@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("configuration", ["inverted", "gantry"])
def test_suite_fmus_pass_every_check(plant_fmus, configuration, version):
    result = run_fmu_checks(plant_fmus[configuration, version], scenarios=short_scenarios(configuration))
    assert result.configuration == configuration and result.interface == "CoSimulation"
    assert failing(result.records) == []
    stages = Counter(r.stage for r in result.records if r.fmu_check)
    assert set(stages) == ALL_STAGES
    # 15 signals x 3 scenarios; energy and mirror only for the 2 unforced ones; 2 parameter sets of
    # 36 + 18 entries, 6 eigenvalues vs truth each
    assert stages == {"fmu:trajectory": 45, "fmu:energy": 2, "fmu:symmetry": 30, "fmu:linearisation": 108,
                      "fmu:eigenvalues": 12, "fmu:controllability": 2}
    # and 6 derivation findings: the FMU's eigenvalues against those printed (defaults only)
    assert Counter(r.stage for r in result.records if not r.fmu_check) == {printed_stage(configuration): 6}
    assert {r.extra["fmu"] for r in result.records} == {str(plant_fmus[configuration, version])}
    assert {r.tolerance["method"] for r in result.records if r.stage == "fmu:linearisation"} == {"directional"}
    assert set(result.trajectories) == {"large_angles", "forced_step", "other_parameters"}


def test_printed_eigenvalues_are_checked_for_the_default_parameters_only(plant_fmus):
    records = check_fmu(plant_fmus["gantry", 2], scenarios=short_scenarios("gantry"))
    printed = [r for r in records if r.element.endswith("vs printed")]
    assert len(printed) == 6 and {r.scenario for r in printed} == {"default_parameters"}
    assert not any(r.fmu_check for r in printed)
    # the derivation prints 0, 0, +-6.8099i, +-3.5250i for the gantry
    assert {r.expected for r in printed} == {"0.000000+0.000000j", "0.000000+6.809900j", "0.000000-6.809900j",
                                             "0.000000+3.525000j", "0.000000-3.525000j"}


def test_scenarios_of_the_other_configuration_are_not_run(plant_fmus):
    records = check_fmu(plant_fmus["inverted", 2], scenarios=short_scenarios("gantry"))
    assert [r.element for r in records if r.stage == "fmu:setup"] == ["scenarios"]


def test_default_scenarios_cover_both_configurations_forced_and_unforced():
    scenarios = default_scenarios()
    for configuration in ("inverted", "gantry"):
        mine = [s for s in scenarios if s.configuration == configuration]
        assert any(s.is_forced for s in mine) and any(not s.is_forced for s in mine)
        labels = {parameter_set_label(s.plant_parameters()) for s in mine}
        assert "default_parameters" in labels and len(labels) > 1
        assert all(s.stop_time <= 3.0 for s in mine)


def test_scenario_rejects_every_bad_field_at_once():
    with pytest.raises(ValueError) as caught:
        Scenario("bad", "upside_down", parameters={"mass": 1.0}, initial_state={"phi": 0.1},
                 inputs=StepInput(before={}, after={"F": 1.0}, time=0.505), stop_time=1.0)
    message = str(caught.value)
    for fragment in ["'bad'", "upside_down", "['mass']", "['phi']", "step time 0.505 s"]:
        assert fragment in message
    with pytest.raises(ValueError, match="PlantParameters.l2 must be a finite positive number, got -1"):
        Scenario("negative", "gantry", parameters={"l2": -1.0})


def test_scenario_inputs_and_mirror():
    step = Scenario("step", "inverted", initial_state={"theta1": 0.1, "v": -0.2},
                    inputs=StepInput(before={"T1": 1.0}, after={"F": 2.0}, time=0.5), stop_time=1.0)
    assert step.inputs_at(0.49).tolist() == [0.0, 1.0, 0.0] and step.inputs_at(0.5).tolist() == [2.0, 0.0, 0.0]
    assert [t for t, _ in step.input_table()] == [0.0, 0.5, 0.5, 1.0] and step.is_forced
    mirrored = step.mirrored()
    assert mirrored.initial_state == {"theta1": -0.1, "v": 0.2} and not mirrored.is_forced
    assert len(step.output_times()) == 101 and step.output_times()[-1] == pytest.approx(1.0)


def test_scenarios_round_trip_through_json():
    for scenario in default_scenarios():
        assert scenario_from_json(json.loads(json.dumps(scenario_to_json(scenario)))) == scenario
    with pytest.raises(ValueError, match="exactly one of 'constant' or 'step'"):
        scenario_from_json({**scenario_to_json(default_scenarios()[0]), "inputs": {}})


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_model_exchange_only_fmu_without_directional_derivatives_passes(plant_fmus, tmp_path, version):
    """Another tool's FMU may lack Co-Simulation and exact Jacobians: CVode and central differences."""
    def model_exchange_only(text):
        text = re.sub(r"\s*<CoSimulation [^>]*/>", "", text)
        return re.sub(r'providesDirectionalDerivatives?="true"', lambda m: m.group(0).replace("true", "false"), text)

    fmu = with_model_description(plant_fmus["inverted", version], tmp_path / "MeOnly.fmu", model_exchange_only)
    result = run_fmu_checks(fmu, scenarios=short_scenarios("inverted")[:2])
    assert result.interface == "ModelExchange"
    assert failing(result.records) == []
    assert {r.tolerance["method"] for r in result.records if r.stage == "fmu:linearisation"} == {"finite-differences"}


# -- deliberately wrong models ------------------------------------------------------------------

def test_dropped_centrifugal_term_keeps_the_linearisation_but_fails_motion_and_energy(defective_plant_fmus):
    records = check_fmu(defective_plant_fmus["no_centrifugal"], scenarios=short_scenarios("inverted")[:1])
    assert failing(records, "fmu:linearisation") == failing(records, "fmu:eigenvalues") == []
    assert failing(records, "fmu:symmetry") == []  # the dropped term is odd, like the equation
    theta1 = next(r for r in records if r.stage == "fmu:trajectory" and r.element == "theta1")
    assert theta1.verdict is Verdict.FAIL
    assert re.match(r"theta1 leaves the tube at t = 0\.\d+ s by [0-9.e-]+ rad", theta1.message)
    energy = failing(records, "fmu:energy")
    assert len(energy) == 1 and "total energy drifts by" in energy[0].message


def test_even_term_in_an_odd_equation_breaks_the_mirror_symmetry(defective_plant_fmus):
    # small angles: from the large ones the wrong model's motion runs away within a second
    small = Scenario("small_angles", "inverted", initial_state=SMALL_ANGLES, stop_time=1.0)
    records = check_fmu(defective_plant_fmus["cos_centrifugal"], scenarios=[small])
    assert failing(records, "fmu:linearisation") == []  # quadratic in omega1: no first-order change
    symmetry = {r.element: r for r in failing(records, "fmu:symmetry")}
    assert {"x", "theta1", "theta2"} <= set(symmetry)
    assert re.match(r"from the mirrored initial state, theta1 should come out negated: theta1 leaves the tube "
                    r"at t = 0\.\d+ s", symmetry["theta1"].message)


def test_doubled_cart_mass_fails_the_linearisation_entries_it_changes(defective_plant_fmus):
    records = check_fmu(defective_plant_fmus["double_cart_mass"], scenarios=short_scenarios("inverted")[:1])
    wrong = {r.element: r for r in failing(records, "fmu:linearisation") if r.scenario == "default_parameters"}
    # independent expectation: with m1 -> 2 m1 the cart row of M(0) becomes (4, 2, 1) instead of
    # (3, 2, 1), which changes column theta1 of A and every entry of B, and nothing else
    assert set(wrong) == {"A[3][1]", "A[4][1]", "A[5][1]"} | {f"B[{i}][{j}]" for i in (3, 4, 5) for j in range(3)}
    assert wrong["A[3][1]"].message.startswith("A[3][1] = -9.8 expected -19.6")
    assert wrong["B[3][0]"].message.startswith("B[3][0] = 0.5 expected 1")
    assert any(r.element.endswith("vs printed") for r in failing(records, printed_stage("inverted")))
    assert failing(records, "fmu:trajectory") and failing(records, "fmu:energy")


def test_ignored_force_fails_forced_motion_b_and_controllability(defective_plant_fmus):
    unforced, forced = short_scenarios("inverted")[:2]
    records = check_fmu(defective_plant_fmus["force_ignored"], scenarios=[unforced, forced])
    assert {r.scenario for r in failing(records, "fmu:trajectory")} == {"forced_step"}
    assert {r.element for r in failing(records, "fmu:linearisation")} == {"B[3][0]", "B[4][0]", "B[5][0]"}
    controllability = failing(records, "fmu:controllability")
    assert controllability and controllability[0].message.startswith("rank [b, Ab, ..., A^5 b] = 0 expected 6")
    # x reacts to the force first: it leaves its tube right after the step at 0.5 s
    x = next(r for r in records if r.stage == "fmu:trajectory" and r.scenario == "forced_step" and r.element == "x")
    assert 0.5 < x.extra["first_violation_time"] <= 0.6


def test_unreadable_fmu_is_an_error_record(tmp_path):
    broken = tmp_path / "broken.fmu"
    broken.write_bytes(b"not a zip")
    records = check_fmu(broken)
    assert [(r.stage, r.verdict) for r in records] == [("fmu:setup", Verdict.ERROR)]
    assert str(broken) in records[0].message and "not a zip archive" in records[0].message


def test_an_fmu_escaping_its_folder_is_refused_before_extraction(plant_fmus, tmp_path):
    evil = rewritten_fmu(plant_fmus["inverted", 2], tmp_path / "evil.fmu", lambda name, data: [(name, data)] + (
        [("../escaped.txt", b"x")] if name == "modelDescription.xml" else []))
    records = check_fmu(evil)
    assert [(r.stage, r.verdict) for r in records] == [("fmu:setup", Verdict.ERROR)]
    assert "outside the extraction folder" in records[0].message
    assert not list(Path(tempfile.gettempdir()).glob("escaped.txt"))


# -- name maps ----------------------------------------------------------------------------------

def test_renamed_fmu_passes_through_a_name_map(plant_fmus, tmp_path):
    """Also detects the configuration from the linearisation, as the model name says nothing."""
    fmu = renamed_fmu(plant_fmus["gantry", 2], tmp_path / "Plant.fmu")
    map_file = tmp_path / "plant.toml"
    map_file.write_text("[variables]\n" + "".join(f'{k} = "{v}"\n' for k, v in RENAMED.items() if k != "m1")
                        + '[parameters]\nm1 = "cart.m"\n')
    result = run_fmu_checks(fmu, scenarios=short_scenarios("gantry")[:2], name_map=load_plant_name_map(map_file))
    assert result.configuration == "gantry"
    assert failing(result.records) == []


def test_simulate_scenario_and_detect_configuration_through_a_name_map(plant_fmus, tmp_path):
    """The public pieces the checks are built from: the same signals under the suite's names."""
    fmu = renamed_fmu(plant_fmus["inverted", 3], tmp_path / "Plant.fmu")
    name_map = NameMap(variables={k: v for k, v in RENAMED.items() if k != "m1"}, parameters={"m1": "cart.m"})
    assert detect_configuration(fmu, name_map) == "inverted"
    scenario = short_scenarios("inverted")[0]
    times, signals = simulate_scenario(fmu, scenario, name_map)
    expected_times, expected = simulate_scenario(plant_fmus["inverted", 3], scenario)
    assert set(signals) == set(expected) and signals["theta1"].tolist() == expected["theta1"].tolist()
    assert times.tolist() == expected_times.tolist()
    with pytest.raises(FmuSetupError, match="theta1"):
        simulate_scenario(fmu, scenario)
    with pytest.raises(FmuSetupError, match="cannot read"):
        detect_configuration(tmp_path / "absent.fmu")


def test_renamed_fmu_without_a_name_map_reports_the_missing_names(plant_fmus, tmp_path):
    fmu = renamed_fmu(plant_fmus["gantry", 2], tmp_path / "Plant.fmu")
    records = check_fmu(fmu, scenarios=short_scenarios("gantry")[:1], configuration="gantry")
    assert records and all(r.verdict is Verdict.ERROR for r in records)
    assert "theta1" in records[0].message and "theta2" in records[0].message


def test_suite_name_map_passes_the_suite_fmu(plant_fmus):
    name_map = load_plant_name_map(NAMEMAP_FOLDER / "suite.toml")
    assert set(name_map.variables) >= {"x", "theta1", "totalEnergy"} and set(name_map.parameters) == {
        "m1", "m2", "m3", "l1", "l2", "g"}
    assert failing(check_fmu(plant_fmus["inverted", 3], scenarios=short_scenarios("inverted")[:1],
                             name_map=name_map)) == []


def test_every_example_name_map_loads():
    examples = sorted(NAMEMAP_FOLDER.glob("*.toml"))
    assert len(examples) >= 2
    for path in examples:
        assert load_plant_name_map(path).variables


def test_name_map_errors_are_all_reported_with_file_and_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[variables]\ntheta1 = "phi"\nthetaX = "a"\nm1 = "cart.m"\nomega1 = 3\nomega2 = "phi"\n'
                    '[parameters]\ng = ""\n[extra]\nfoo = 1\n')
    with pytest.raises(NameMapError) as caught:
        load_plant_name_map(path)
    problems = caught.value.problems
    assert len(problems) == 6
    text = str(caught.value)
    assert str(path) in text
    for fragment in ["[extra]", "variables.thetaX: unknown suite name", "variables.m1: unknown suite name "
                     "(it belongs in [parameters])", "variables.omega1: the FMU name must be a non-empty string",
                     "parameters.g: the FMU name must be a non-empty string",
                     "variables.omega2: FMU name 'phi' is already mapped by variables.theta1"]:
        assert fragment in text


def test_tolerance_per_signal_replaces_the_default_tube(plant_fmus):
    """A tube of 1e-15 rad (below the integrator's 1e-10 tolerance) must fail theta1 and only theta1."""
    scenario = short_scenarios("inverted")[:1]
    records = check_fmu(plant_fmus["inverted", 2], scenarios=scenario,
                        tolerances={"theta1": TubeTolerance(rel=0.0, abs_floor=1e-15)})
    assert [r.element for r in failing(records)] == ["theta1"]


def test_a_wrongly_printed_eigenvalue_is_a_derivation_finding_not_an_fmu_failure(plant_fmus, monkeypatch, tmp_path):
    """Mutation: the gantry's printed 6.8099i becomes 6.9099i. The correct FMU's verdict is unchanged;
    the printed value is reported as a finding about the derivation."""
    gantry = plant_fmus["gantry", 2]
    scenarios = short_scenarios("gantry")[:1]
    original = check_fmu(gantry, scenarios=scenarios)
    stage = printed_stage("gantry")
    text = audit.DEFAULT_DOCUMENT.read_text()
    assert text.count("0.0000 + 6.8099i") == 1
    mutated = tmp_path / "hand-derivation.md"
    mutated.write_text(text.replace("0.0000 + 6.8099i", "0.0000 + 6.9099i"))
    monkeypatch.setattr(audit, "DEFAULT_DOCUMENT", mutated)
    records = check_fmu(gantry, scenarios=scenarios)
    assert fmu_failures(records) == fmu_failures(original) == []
    assert [(r.element, r.verdict) for r in records if r.fmu_check] == [
        (r.element, r.verdict) for r in original if r.fmu_check]
    findings = failing(records, stage)
    assert [r.expected for r in findings] == ["0.000000+6.909900j"] and not findings[0].fmu_check
    assert f"hand derivation ({stage})" in findings[0].message
