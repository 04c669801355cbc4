"""``dipc validate``: results.json with every record and its provenance, trajectory CSVs in the
documented layout, and the exit status (0 pass, 1 an FMU check fails, 2 unusable input)."""
import csv
import hashlib
import json
import re
import shutil
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest

from reports.cli import main
from validation.audit import audit_derivation
from validation.commands import fmu_labels
from validation.fmu_checks import TRAJECTORY_SIGNALS, check_fmu
from validation.records import CheckRecord, Verdict
from validation.scenarios import default_scenarios

SCENARIOS = [s.name for s in default_scenarios() if s.configuration == "inverted"]


@pytest.fixture(scope="module")
def validated(plant_fmus, tmp_path_factory):
    """One run on the suite's inverted FMI 2.0 FMU: (exit status, output folder, FMU)."""
    out = tmp_path_factory.mktemp("validate")
    fmu = plant_fmus["inverted", 2]
    return main(["validate", "--fmu", str(fmu), "--out", str(out)]), out, fmu


def test_passing_fmu_exits_0_and_results_hold_every_record(validated):
    status, out, fmu = validated
    assert status == 0
    results = json.loads((out / "results.json").read_text())
    records = [CheckRecord.from_json(r) for r in results["records"]]
    audit = [r for r in records if r.name == "audit"]
    from_fmu = [r for r in records if r.name != "audit"]  # FMU checks, and the FMU against printed values
    # every record of the two producers, computed again independently of the command
    assert [(r.stage, r.element, r.verdict) for r in audit] == [(r.stage, r.element, r.verdict)
                                                                 for r in audit_derivation()]
    expected = check_fmu(fmu)
    assert [(r.stage, r.scenario, r.element, r.fmu_check) for r in from_fmu] == [
        (r.stage, r.scenario, r.element, r.fmu_check) for r in expected]
    assert all(r.verdict is Verdict.PASS for r in from_fmu)
    assert not list(out.glob(".results.json.*"))  # the temporary file was renamed, not left behind


def test_provenance_names_fmus_tools_commit_date_and_command(validated):
    _, out, fmu = validated
    provenance = json.loads((out / "results.json").read_text())["provenance"]
    assert provenance["fmus"] == {str(fmu): hashlib.sha256(fmu.read_bytes()).hexdigest()}
    assert set(provenance["tool_versions"]) >= {"python", "fmpy", "numpy", "scipy", "sympy", "casadi", "pymoca"}
    assert provenance["tool_versions"]["numpy"] == np.__version__
    assert re.fullmatch(r"[0-9a-f]{40}", provenance["git_commit"])
    date = datetime.fromisoformat(provenance["date"])
    assert date.utcoffset().total_seconds() == 0 and abs((datetime.now(timezone.utc) - date).total_seconds()) < 3600
    assert provenance["command"] == ["dipc", "validate", "--fmu", str(fmu), "--out", str(out)]


def test_trajectory_csvs_hold_signal_reference_and_tube(validated):
    _, out, fmu = validated
    results = json.loads((out / "results.json").read_text())
    stem = fmu.stem
    assert results["trajectories"] == {f"{stem}/{s}": f"trajectories/{stem}__{s}.csv" for s in SCENARIOS}
    with open(out / results["trajectories"][f"{stem}/large_angles"], newline="") as handle:
        rows = list(csv.reader(handle))
    header = rows[0]
    assert header == ["time"] + [f"{sig}{suffix}" for sig in TRAJECTORY_SIGNALS
                                 for suffix in ("", "__reference", "__lower", "__upper")]
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (301, len(header))  # 0 to 3 s every 0.01 s
    column = {name: table[:, k] for k, name in enumerate(header)}
    record = next(CheckRecord.from_json(r) for r in results["records"]
                  if r["stage"] == "fmu:trajectory" and r["scenario"] == "large_angles" and r["element"] == "theta1")
    assert record.extra["trajectory"] == f"{stem}/large_angles"
    # the CSV holds exactly the compared values (17 significant digits)
    assert np.abs(column["theta1"] - column["theta1__reference"]).max() == pytest.approx(record.measured, rel=1e-12)
    assert np.all(column["theta1__lower"] <= column["theta1"]) and np.all(column["theta1"] <= column["theta1__upper"])


def test_defective_fmu_exits_1_and_names_the_symptom(defective_plant_fmus, tmp_path, capsys):
    status = main(["validate", "--fmu", str(defective_plant_fmus["double_cart_mass"]), "--out", str(tmp_path)])
    assert status == 1
    printed = capsys.readouterr().out
    assert "FAIL fmu:" in printed and "FAILED" in printed and str(tmp_path / "results.json") in printed
    records = json.loads((tmp_path / "results.json").read_text())["records"]
    assert any(r["element"] == "A[3][1]" and r["verdict"] == "fail" for r in records)


def test_unusable_name_map_or_missing_fmu_exits_2(tmp_path, capsys):
    bad_map = tmp_path / "bad.toml"
    bad_map.write_text('[variables]\nthetaX = "a"\nomega1 = 1\n')
    assert main(["validate", "--name-map", str(bad_map), "--out", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert str(bad_map) in error and "variables.thetaX" in error and "variables.omega1" in error
    assert main(["validate", "--fmu", str(tmp_path / "absent.fmu"), "--out", str(tmp_path)]) == 2
    assert "no such FMU" in capsys.readouterr().err
    assert not (tmp_path / "results.json").exists()


def test_fmu_labels_are_stems_unless_two_fmus_share_one():
    paths = [Path("build/fmus/fmi2/Inverted.fmu"), Path("build/fmus/fmi3/Inverted.fmu"), Path("other/Gantry.fmu")]
    assert fmu_labels(paths) == {paths[0]: "fmi2-Inverted", paths[1]: "fmi3-Inverted", paths[2]: "Gantry"}


@pytest.fixture
def quick_defaults(monkeypatch, tmp_path):
    """Default-FMU discovery in a temporary folder, with one short scenario and no audit (whose
    records other tests check): only the wiring of the defaults is under test here."""
    from validation import commands, fmu_checks
    from validation.scenarios import LARGE_ANGLES, Scenario

    folder = tmp_path / "fmus"
    monkeypatch.setattr(commands, "DEFAULT_FMU_FOLDER", folder)
    monkeypatch.setattr("validation.audit.audit_derivation", lambda path: [])
    monkeypatch.setattr(fmu_checks, "default_scenarios", lambda: [
        Scenario("short", c, initial_state=LARGE_ANGLES, stop_time=0.2) for c in ("inverted", "gantry")])
    return folder


def test_default_fmus_are_the_fmi2_and_fmi3_folders(quick_defaults, plant_fmus, tmp_path):
    for version in (2, 3):
        (quick_defaults / f"fmi{version}").mkdir(parents=True)
        shutil.copy(plant_fmus["gantry", version], quick_defaults / f"fmi{version}")
    assert main(["validate", "--out", str(tmp_path / "out")]) == 0
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert set(results["trajectories"]) == {"fmi2-GantryDoublePendulum/short", "fmi3-GantryDoublePendulum/short"}
    assert len(results["provenance"]["fmus"]) == 2


def test_without_built_fmus_nothing_is_built_and_the_user_is_told_to_build(quick_defaults, tmp_path, monkeypatch,
                                                                          capsys):
    import fmu.build

    def build_package(*args, **kwargs):
        raise AssertionError("dipc validate must not build FMUs")

    monkeypatch.setattr(fmu.build, "build_package", build_package)
    assert main(["validate", "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert f"no FMUs in {quick_defaults}/fmi2 or fmi3; run `dipc build` first" in error
    assert not quick_defaults.exists()


def test_default_fmus_come_from_the_repositorys_build_folder_and_are_named(quick_defaults, plant_fmus, tmp_path,
                                                                         monkeypatch, capsys):
    from validation import commands

    (quick_defaults / "fmi2").mkdir(parents=True)
    shutil.copy(plant_fmus["gantry", 2], quick_defaults / "fmi2")
    monkeypatch.chdir(tmp_path)  # another working directory: the repository's folder is still used
    assert commands.DEFAULT_FMU_FOLDER.is_absolute()
    assert main(["validate", "--out", str(tmp_path / "out")]) == 0
    assert f"checking the FMUs of {quick_defaults}: fmi2/GantryDoublePendulum.fmu" in capsys.readouterr().out
    assert not (tmp_path / "build").exists()


def test_an_unreadable_fmu_exits_2_with_the_reason(tmp_path, capsys):
    fake = tmp_path / "fake.fmu"
    fake.write_text("not an FMU")
    assert main(["validate", "--fmu", str(fake), "--out", str(tmp_path / "out")]) == 2
    assert "fake.fmu: not a zip archive" in capsys.readouterr().err


def test_an_fmu_without_the_plants_variables_exits_2_and_says_which(quick_defaults, faulty_fmu, tmp_path, capsys):
    assert main(["validate", "--fmu", str(faulty_fmu), "--out", str(tmp_path / "out")]) == 2
    printed = capsys.readouterr()
    assert f"dipc validate: {faulty_fmu}:" in printed.err and "theta1" in printed.err
    # it was not checked, so no check of it failed: the last line says so (it said "FAILED: 1 failing FMU check(s)")
    assert f"UNUSABLE: 1 FMU(s) could not be checked ({faulty_fmu}); 0 failing check(s) of the others" in printed.out
    assert "FAILED" not in printed.out


def test_a_plant_checked_as_the_other_configuration_gets_a_hint(quick_defaults, plant_fmus, tmp_path, capsys):
    gantry = plant_fmus["gantry", 2]
    assert main(["validate", "--fmu", str(gantry), "--configuration", "inverted", "--out", str(tmp_path)]) == 1
    assert (f"hint: {gantry.name} was checked as inverted, but its linearisation has purely oscillating modes, "
            "as the gantry configuration has; try --configuration gantry") in capsys.readouterr().out


def test_a_reader_that_goes_away_loses_no_result(faulty_fmu, tmp_path):
    """`dipc validate | head -1`: the pipe closes after the first line; the checks still finish
    and write results.json, and no 'internal error' is reported (the relay stopped the check and
    blamed a BrokenPipeError on the suite)."""
    import subprocess
    import sys

    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "reports.cli", "validate", "--fmu", str(faulty_fmu),
                                "--out", str(out)], cwd=Path(__file__).resolve().parents[1],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    process.stdout.close()  # before the first line: every write to it fails
    _, error = process.communicate(timeout=300)
    assert process.returncode == 2, error  # the FMU is no plant: unusable input, as without the pipe
    assert "internal error" not in error and "Broken pipe" not in error, error
    assert json.loads((out / "results.json").read_text())["records"]
