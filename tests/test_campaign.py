"""Campaign files: every problem reported at once with its location, expansion, stable ids, and
the checks a scenario runs on the suite's plant and controller FMUs."""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reports.render import build_report
from validation.campaign import aggregation
from validation.campaign.definition import CampaignError
from validation.campaign.expansion import load_campaign
from validation.campaign.runner import run_campaign
from validation.campaign.storage import load_stored
from validation.records import Verdict

DEFAULT_CAMPAIGN = Path(__file__).resolve().parents[1] / "validation" / "campaigns" / "default.toml"


@pytest.fixture(scope="module")
def fmu_folder(plant_fmus, controllers, tmp_path_factory) -> Path:
    """A folder laid out like `dipc build` output: fmi2/, fmi3/ and controllers/."""
    plant_dir = plant_fmus[("inverted", 2)].parent.parent
    folder = tmp_path_factory.mktemp("fmus")
    for version in ("fmi2", "fmi3"):
        (folder / version).symlink_to(plant_dir / version)
    (folder / "controllers").symlink_to(controllers["LqrController"].parent)
    return folder


def campaign_file(folder: Path, fmus: Path, body: str, name: str = "c.toml") -> Path:
    path = folder / name
    path.write_text(f"""
[campaign]
fmu_directory = "{fmus}"

[plants.inverted]
fmu = "fmi2/InvertedDoublePendulum.fmu"
configuration = "inverted"

[plants.gantry]
fmu = "fmi2/GantryDoublePendulum.fmu"
configuration = "gantry"

[controllers.lqr]
fmu = "controllers/LqrController.fmu"
{body}""")
    return path


def test_a_bad_campaign_file_lists_all_its_problems_with_their_locations(fmu_folder, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(f"""
scenario = []                       # typo of scenarios

[campaign]
fmu_directory = "{fmu_folder}"
time_limit = "long"

[plants.inverted]
fmu = "fmi2/InvertedDoublePendulum.fmu"
configuration = "upside-down"

[plants.ghost]
fmu = "fmi2/NoSuchPlant.fmu"

[controllers.lqr]
fmu = "controllers/LqrController.fmu"
parameters = {{ r_F = 0.1, q_z = 1.0 }}

[[scenarios]]
name = "angles"
checks = ["trajectory"]
plants = ["inverted"]
initial = {{ theta1 = "a", theta3 = 0.1 }}

[[scenarios]]
name = "loop"
checks = ["closed_loop", "teleport"]
plants = ["nowhere"]
stop_time = -1.0

[[scenarios]]
checks = ["audit"]
frobnicate = 1
""")
    with pytest.raises(CampaignError) as raised:
        load_campaign(path)
    expected = [
        "bad.toml: scenario: unknown key",
        'bad.toml: campaign.time_limit: expected a number, got "long"',
        'bad.toml: plants.inverted.configuration: expected one of inverted, gantry, got "upside-down"',
        "bad.toml: plants.ghost.fmu: file not found",
        "bad.toml: controllers.lqr.parameters.q_z: the controller FMU has no variable 'q_z'",
        'bad.toml: scenarios[0].initial.theta1: expected a number, got "a"',
        "bad.toml: scenarios[0].initial.theta3: the plant 'inverted' FMU has no variable 'theta3'",
        'bad.toml: scenarios[1].checks[1]: expected one of audit, ',
        "bad.toml: scenarios[1].plants[0]: no plant 'nowhere'",
        "bad.toml: scenarios[1].stop_time: expected a positive number, got -1.0",
        "bad.toml: scenarios[2].frobnicate: unknown key",
        "bad.toml: scenarios[2].name: missing (required)",
    ]
    problems = raised.value.problems
    for text in expected:
        assert any(problem.startswith(text) for problem in problems), (text, problems)
    assert len(problems) == len(expected), problems
    assert isinstance(raised.value, ValueError) and all(p in str(raised.value) for p in problems)


def test_a_tolerance_that_is_not_positive_is_refused_at_load(fmu_folder, tmp_path):
    """|difference| <= -1 (or <= 0 for a tube) no run can meet: every check would fail, so the file
    is refused, naming each such tolerance, campaign-wide and per group."""
    path = campaign_file(tmp_path, fmu_folder, """
[tolerances]
closed_loop = -1e-3

[[scenarios]]
name = "tube"
checks = ["trajectory"]
plants = ["inverted"]
tolerances = { trajectory = 0 }
""", name="tolerances.toml")
    with pytest.raises(CampaignError) as raised:
        load_campaign(path)
    assert sorted(raised.value.problems) == [
        "tolerances.toml: scenarios[0].tolerances.trajectory: expected a positive number, got 0.0",
        "tolerances.toml: tolerances.closed_loop: expected a positive number, got -0.001"]


def test_values_outside_the_fmus_range_are_refused_at_load_naming_key_variable_value_and_range(fmu_folder, tmp_path):
    """m3 has min = 0 in modelica/DIPC/CartDoublePendulum.mo: a negative mass is refused when the
    campaign loads (it used to run, recorded only as "fmi2SetReal failed"), in a list, in a case
    and in a single value, each at its own key path."""
    path = campaign_file(tmp_path, fmu_folder, """
[[scenarios]]
name = "masses"
checks = ["closed_loop"]
plants = ["inverted"]
parameters = { m3 = [1.0, -2.0], m1 = -0.5 }
[[scenarios.cases]]
parameters = { m2 = -1.0 }
""", name="ranges.toml")
    with pytest.raises(CampaignError) as raised:
        load_campaign(path)
    assert sorted(raised.value.problems) == [
        "ranges.toml: scenarios[0].cases[0].parameters.m2: the plant 'inverted' FMU's m2 = -1 is outside its "
        "range [0, inf] kg (parameter)",
        "ranges.toml: scenarios[0].parameters.m1: the plant 'inverted' FMU's m1 = -0.5 is outside its range "
        "[0, inf] kg (parameter)",
        "ranges.toml: scenarios[0].parameters.m3[1]: the plant 'inverted' FMU's m3 = -2 is outside its range "
        "[0, inf] kg (parameter)"]


def test_what_the_truth_or_the_master_cannot_run_and_unused_settings_are_reported_at_load(fmu_folder, tmp_path):
    path = campaign_file(tmp_path, fmu_folder, """
[[scenarios]]
name = "grid"
checks = ["trajectory"]
plants = ["inverted"]
stop_time = 1.0
step_size = 0.3
disturbances = [{ target = "plant.F", time = 0.5, magnitude = 1.0 }]

[[scenarios]]
name = "limits"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
saturations = [{ target = "plant.F", lower = 5.0, upper = -5.0 }]
step_input = { time = 1.0, after = { F = 1.0 } }
""", name="semantic.toml")
    with pytest.raises(CampaignError) as raised:
        load_campaign(path)
    assert raised.value.problems == [
        "semantic.toml: scenarios[0].disturbances: applies to closed_loop and step_size_study only, not to "
        "['trajectory']",
        "semantic.toml: scenarios[1].step_input: applies to the truth checks only (use disturbances in closed_loop)",
    ]
    path.write_text(path.read_text().replace("disturbances = [", "# ").replace("step_input", "# step_input"))
    with pytest.raises(CampaignError) as raised:
        load_campaign(path)
    assert raised.value.problems == [
        "semantic.toml: scenarios[0]: stop_time 1.0 s is not a multiple of output_interval 0.3 s",
        "semantic.toml: scenarios[1]: saturation of plant.F: lower 5.0 > upper -5.0",
    ]


def test_dipc_campaign_exits_2_and_lists_the_problems_of_an_unusable_file(tmp_path, capsys):
    from reports.campaign_command import register

    path = tmp_path / "typo.toml"
    path.write_text("[campain]\nname = 1\n")
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["campaign", str(path), "--out", str(tmp_path / "out")])
    assert args.handler(args) == 2
    error = capsys.readouterr().err
    assert "typo.toml: campain: unknown key" in error and "typo.toml: scenarios: the campaign has no scenarios" in error
    assert not (tmp_path / "out").exists()


def test_toml_syntax_errors_name_the_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[campaign]\nname = \n")
    with pytest.raises(CampaignError) as raised:
        load_campaign(path)
    assert raised.value.problems[0].startswith("broken.toml: not valid TOML") and "line 2" in raised.value.problems[0]


def test_lists_multiply_cases_are_explicit_and_ids_are_stable(fmu_folder, tmp_path):
    body = """
[[scenarios]]
name = "grid"
checks = ["trajectory"]
plants = ["inverted", "gantry"]
parameters = { m2 = [1.0, 2.0] }
initial = { theta1 = [0.1, 0.2, 0.3] }

[[scenarios]]
name = "picked"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
order = ["gauss-seidel", "jacobi"]

[[scenarios.cases]]
name = "small"
initial = { theta1 = 0.05 }

[[scenarios.cases]]
initial = { theta1 = 0.1, theta2 = -0.1 }
"""
    campaign = load_campaign(campaign_file(tmp_path, fmu_folder, body))
    labels = [s.label for s in campaign.scenarios]
    assert len(labels) == 2 * 2 * 3 + 2 * 2 and len(set(labels)) == len(labels)
    assert "grid/gantry/m2=2,theta1=0.3" in labels
    assert "picked/inverted/lqr/jacobi/small" in labels
    assert "picked/inverted/lqr/gauss-seidel/theta1=0.1,theta2=-0.1" in labels
    ids = {s.label: s.id for s in campaign.scenarios}
    assert len(set(ids.values())) == len(ids)

    # The same definitions elsewhere give the same ids; a changed value changes only its scenarios.
    moved = tmp_path / "moved"
    moved.mkdir()
    again = load_campaign(campaign_file(moved, fmu_folder, body.replace("[0.1, 0.2, 0.3]", "[0.1, 0.2, 0.4]")))
    changed = {s.label: s.id for s in again.scenarios}
    assert {label for label in ids if changed.get(label) != ids[label]} == {
        label for label in ids if label.endswith("theta1=0.3")}


def with_fmu_folder(campaign: Path, fmu_folder: Path, folder: Path) -> Path:
    """A copy of a shipped campaign file reading its FMUs from ``fmu_folder``."""
    path = folder / campaign.name
    path.write_text(campaign.read_text().replace('fmu_directory = "../../build/fmus"',
                                                 f'fmu_directory = "{fmu_folder}"'))
    return path


@pytest.mark.parametrize("campaign", sorted(DEFAULT_CAMPAIGN.parent.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_campaign_is_valid(campaign, fmu_folder, tmp_path):
    assert load_campaign(with_fmu_folder(campaign, fmu_folder, tmp_path)).scenarios


def test_the_default_campaign_covers_both_configurations_and_every_controller(fmu_folder, tmp_path):
    campaign = load_campaign(with_fmu_folder(DEFAULT_CAMPAIGN, fmu_folder, tmp_path))
    checks = {c for s in campaign.scenarios for c in s.checks}
    assert {"audit", "trajectory", "linearisation", "eigenvalues", "controllability", "energy", "symmetry",
            "closed_loop", "step_size_study"} <= checks
    assert {s.configuration for s in campaign.scenarios if s.configuration} == {"inverted", "gantry"}
    from cosim.controllers import CONTROLLERS
    assert {s.controller.path.stem for s in campaign.scenarios if s.controller} == {c.model_name for c in CONTROLLERS}
    assert any(s.parameters for s in campaign.scenarios) and any(not s.parameters for s in campaign.scenarios
                                                                  if s.configuration)
    for scenario in campaign.scenarios:  # lean enough for `make demo`
        assert scenario.stop_time <= (10.0 if {"closed_loop", "step_size_study"} & set(scenario.checks) else 3.0)


def test_a_scenario_runs_its_truth_closed_loop_and_step_size_checks(fmu_folder, tmp_path):
    campaign = load_campaign(campaign_file(tmp_path, fmu_folder, """
[[scenarios]]
name = "truth"
checks = ["trajectory", "energy"]
plants = ["inverted"]
stop_time = 1.0
initial = { theta1 = 0.1 }

[[scenarios]]
name = "upright"
checks = ["closed_loop", "step_size_study"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 10.0
step_size = 1e-3
steps = [2e-3, 1e-2]
initial = { theta1 = 0.1 }
"""))
    # In a worker process: FMUs (the controller embeds Python) are never loaded into pytest's.
    out = tmp_path / "out"
    run = run_campaign(campaign, out, workers=1, progress=False)
    assert not run.failed
    truth_scenario, loop_scenario = campaign.scenarios
    truth = load_stored(out, truth_scenario)
    stages = {r["stage"] for r in truth["records"]}
    assert stages == {"fmu:trajectory", "fmu:energy"}, stages  # only the checks asked for
    assert all(r["verdict"] == Verdict.PASS.value for r in truth["records"])
    tube = pd.read_csv(out / truth["files"][f"trajectory:{truth_scenario.label}"])
    assert {"time", "theta1", "theta1__reference", "theta1__lower", "theta1__upper"} <= set(tube.columns)

    loop = load_stored(out, loop_scenario)
    settled = [r for r in loop["records"] if r["stage"] == "cosim:closed_loop"]
    assert [r["element"] for r in settled] == ["x", "theta1", "theta2", "v", "omega1", "omega2"]
    assert all(r["verdict"] == Verdict.PASS.value for r in loop["records"]), [r["message"] for r in loop["records"]]
    study = loop["step_size_study"]
    assert study["steps"] == [2e-3, 1e-2] and set(study["errors"]) == {"gauss-seidel", "jacobi"}
    timings = loop["timings"]
    assert 0 < timings["startup"] and 0 < timings["stepping"] < timings["total"]
    results = json.loads((out / "results.json").read_text())
    assert set(results["eigenvalues"]) == {loop_scenario.label}  # open and closed loop, for the report
    assert max(re for re, _ in results["eigenvalues"][loop_scenario.label]["closed_loop"]) < 0


def test_a_scenario_without_the_trajectory_check_stores_no_tube(fmu_folder, tmp_path):
    campaign = load_campaign(campaign_file(tmp_path, fmu_folder, """
[[scenarios]]
name = "lin"
checks = ["linearisation"]
plants = ["inverted"]
"""))
    run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    stored = load_stored(tmp_path / "out", campaign.scenarios[0])
    assert not any(name.startswith("trajectory:") for name in stored["files"]), stored["files"]
    assert {r["stage"] for r in stored["records"]} == {"fmu:linearisation"}
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert results["trajectories"] == {}


def test_a_sweep_is_drawn_as_a_heat_map_marking_its_failing_scenarios(fmu_folder, tmp_path, monkeypatch):
    """The LQR on the upright plant over m2 x theta1(0). A handful of records is enough to make
    the runner store them as Parquet (the limit is lowered), which the report then reads."""
    monkeypatch.setattr(aggregation, "INLINE_RECORDS", 10)
    campaign = load_campaign(campaign_file(tmp_path, fmu_folder, """
[[scenarios]]
name = "masses"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 10.0
step_size = 0.01
parameters = { m2 = [0.5, 1.0, 3.0] }
initial = { theta1 = [0.05, 0.3] }
"""))
    out = tmp_path / "out"
    run_campaign(campaign, out, workers=2, progress=False)
    results = json.loads((out / "results.json").read_text())
    assert results["records"] == [] and results["records_file"] == "records.parquet"
    assert results["axes"]["masses"] == ["m2", "theta1(0)"]
    build_report(out)
    html = (out / "report.html").read_text()
    sweeps = html[html.index('<section id="sweeps">'):html.index("</section>", html.index('<section id="sweeps">'))]
    assert html.index('<section id="sweeps">') < html.index('id="fmus"')  # on the first screen, below the verdict
    marks = " ".join(re.findall(r'data-marks="([^"]*)"', sweeps))  # the gids each sweep figure drew
    marked = set(re.findall(r'\bfailing-([0-9a-f]{16})-\d+\b', marks))
    stored = {s.id: load_stored(out, s) for s in campaign.scenarios}
    failing = {scenario_id for scenario_id, data in stored.items() if data["verdict"] != Verdict.PASS.value}
    # A sweep that fails nowhere or everywhere would not show that the marks follow the verdicts.
    assert failing and len(failing) < len(stored)
    assert marked == failing
    assert "theta1(0)" in sweeps and "settling time [s]" in sweeps
    records = [r for data in stored.values() for r in data["records"]]
    checks = json.loads((out / "summary.json").read_text())["fmu_checks"]
    assert checks["total"] == len(records)
    assert checks["fail"] == sum(r["verdict"] == "fail" for r in records) > 0


def test_the_force_metrics_measure_the_controllers_command_not_the_disturbance(fmu_folder, tmp_path):
    # a 0.5 N s impulse at 1 ms steps is 500 N on the plant's input for one step; the LQR answers
    # with a few newtons: the peak and the integral are the controller's, read back from the
    # stored trajectory (its controller.F column), not the applied force's
    campaign = load_campaign(campaign_file(tmp_path, fmu_folder, """
[[scenarios]]
name = "kicked"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 3.0
step_size = 1e-3
disturbances = [{ target = "plant.F", kind = "impulse", time = 0.5, magnitude = 0.5 }]
"""))
    out = tmp_path / "out"
    run_campaign(campaign, out, workers=1, progress=False)
    stored = load_stored(out, campaign.scenarios[0])
    stored_file = out / next(path for key, path in stored["files"].items() if key.startswith("closed_loop"))
    trajectory = pd.read_parquet(stored_file) if stored_file.suffix == ".parquet" else pd.read_csv(stored_file)
    commanded, applied = trajectory["controller.F"].to_numpy(), trajectory["plant.F"].to_numpy()
    assert np.nanmax(abs(applied)) > 400.0  # the impulse is in the recording
    metrics = stored["metrics"]
    assert metrics["peak_force"] == pytest.approx(np.nanmax(abs(commanded)), rel=1e-12)
    assert metrics["peak_force"] < 100.0
    valued = np.isfinite(commanded)  # the last sample of an input has no value
    # the integral of the recorded samples: the trapezoid rule on the same samples, to rounding
    assert metrics["force_integral"] == pytest.approx(
        np.trapezoid(commanded[valued] ** 2, trajectory["time"].to_numpy()[valued]), rel=1e-9)
