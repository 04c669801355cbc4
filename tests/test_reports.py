"""Tests of ``dipc report`` (reports/): HTML in headless Chromium, PDF through poppler, JUnit,
summary, exit codes.

The derivation-audit records are the real ones (:func:`validation.audit.audit_derivation`); the
FMU records, trajectories, closed-loop runs, eigenvalues and step-size study are synthetic, in
the layout ``dipc validate`` writes (see :func:`write_results_dir`).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
import shutil
import subprocess
import urllib.parse
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import matplotlib.collections
import matplotlib.colors
import matplotlib.text
import numpy as np
import pandas as pd
import pytest
from junitparser import JUnitXml
from PIL import Image

from reports import figures
from reports import commands
from reports.junit import AUDIT_SUITE, _unique_names
from reports.text import value_text
from reports.results import RESULTS_FILE, StepSizeStudy
from validation.audit import audit_derivation
from validation.records import CheckRecord, Verdict

FMU_STEMS = ("InvertedDoublePendulum", "GantryDoublePendulum")
SCENARIOS = ("free_swing", "impulse")
SIGNALS = ("x", "theta1", "theta2")
TUBE_HALF_WIDTH = 0.01
MISSING_TRAJECTORY = "InvertedDoublePendulum/crashed"
REPORT_FILES = ("report.html", "report.pdf", "junit.xml", "summary.json")
#: (truth, FMU) eigenvalue texts of the synthetic eigenvalue checks, 1/s.
EIGENVALUES = (("-6.809853+0.000000j", "-6.809850+0.000000j"), ("6.809853+0.000000j", "6.809851+0.000000j"))
CHROMIUM = shutil.which("chromium")
POPPLER = shutil.which("pdftoppm") and shutil.which("pdftotext") and shutil.which("pdfimages")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install chromium)")
needs_poppler = pytest.mark.skipif(not POPPLER, reason="poppler-utils not installed (apt-get install poppler-utils)")


# ---------------------------------------------------------------------------------------------
# Synthetic results directory in the layout of `dipc validate`
# ---------------------------------------------------------------------------------------------

def _reference(signal: str, time: np.ndarray, up: int) -> np.ndarray:
    """A smooth stand-in for the truth's trajectory of ``signal``."""
    return {"x": 0.2 * np.sin(time), "theta1": 0.1 * np.cos(3 * time) * up,
            "theta2": -0.05 * np.sin(5 * time)}[signal]


def _trajectory_frame(up: int, leaves_tube: bool) -> pd.DataFrame:
    time = np.linspace(0.0, 2.0, 201)
    columns = {"time": time}
    for signal in SIGNALS:
        reference = _reference(signal, time, up)
        measured = reference + 0.3 * TUBE_HALF_WIDTH * np.sin(7 * time)
        if leaves_tube and signal == "theta1":
            measured = measured + np.where(time > 1.5, 3 * TUBE_HALF_WIDTH, 0.0)
        columns.update({signal: measured, f"{signal}__reference": reference,
                        f"{signal}__lower": reference - TUBE_HALF_WIDTH,
                        f"{signal}__upper": reference + TUBE_HALF_WIDTH})
    return pd.DataFrame(columns)


def fmu_path(stem: str) -> str:
    return f"build/fmus/fmi2/{stem}.fmu"


def _trajectory_record(stem: str, scenario: str, signal: str, fails: bool) -> CheckRecord:
    return CheckRecord(
        name="trajectory", stage="fmu:trajectory", element=signal, expected=0.0,
        measured=3 * TUBE_HALF_WIDTH if fails else 0.3 * TUBE_HALF_WIDTH,
        tolerance=TUBE_HALF_WIDTH, verdict=Verdict.FAIL if fails else Verdict.PASS,
        message="leaves the tolerance tube at t = 1.51 s" if fails else "inside the tube",
        scenario=scenario, extra={"trajectory": f"{stem}/{scenario}", "fmu": fmu_path(stem)})


def _closed_loop_frame(decay: float) -> pd.DataFrame:
    time = np.linspace(0.0, 5.0, 501)
    envelope = np.exp(-decay * time)
    return pd.DataFrame({"time": time, "plant.x": 0.5 * (1 - envelope),
                         "plant.theta1": 0.1 * envelope * np.cos(4 * time),
                         "plant.theta2": -0.05 * envelope * np.cos(6 * time),
                         "controller.F": -3 * envelope * np.sin(4 * time)})


def write_results_dir(directory: Path, audit_records: list[CheckRecord] = (), *,
                      failing_fmu: bool = False, optional_sections: bool = True,
                      missing_trajectory: bool = False, gantry_as_parquet: bool = False) -> dict:
    """Write ``results.json`` and its CSVs as ``dipc validate`` does; return the JSON written.

    Parameters
    ----------
    directory : Path
    audit_records : list of CheckRecord
        Derivation-audit records to include with the synthetic FMU records.
    failing_fmu : bool
        Make the inverted FMU's theta1 leave the tube in the impulse scenario (a failing FMU
        check), and add one ERROR FMU check.
    optional_sections : bool
        Include eigenvalues, closed-loop runs, the step-size study and a campaign file.
    missing_trajectory : bool
        List one more trajectory, whose CSV does not exist (a run that died before writing).
    gantry_as_parquet : bool
        Store the gantry FMU's trajectories as Parquet, as a campaign may.
    """
    (directory / "trajectories").mkdir(parents=True, exist_ok=True)
    records, trajectories = [], {}
    for stem in FMU_STEMS:
        up = figures.configuration_up(stem)
        for scenario in SCENARIOS:
            fails = failing_fmu and stem == FMU_STEMS[0] and scenario == "impulse"
            frame = _trajectory_frame(up, fails)
            if gantry_as_parquet and up == figures.GANTRY_UP:
                relative = f"trajectories/{stem}__{scenario}.parquet"
                frame.to_parquet(directory / relative, index=False)
            else:
                relative = f"trajectories/{stem}__{scenario}.csv"
                frame.to_csv(directory / relative, index=False)
            trajectories[f"{stem}/{scenario}"] = relative
            records += [_trajectory_record(stem, scenario, signal, fails and signal == "theta1")
                        for signal in SIGNALS]
    for k, (truth_value, fmu_value) in enumerate(EIGENVALUES):
        records.append(CheckRecord("eigenvalues", "fmu:eigenvalues", f"eig[{k}] vs truth", truth_value,
                                   fmu_value, "|re|, |im| of the difference <= 1e-05 1/s", Verdict.PASS,
                                   scenario="default_parameters", extra={"fmu": fmu_path(FMU_STEMS[0])}))
    if failing_fmu:
        records.append(CheckRecord("energy", "fmu:energy", "totalEnergy", 0.0, None, 1e-6,
                                   Verdict.ERROR, "signal totalEnergy missing from the FMU",
                                   scenario=f"{FMU_STEMS[1]}/free_swing",
                                   extra={"fmu": fmu_path(FMU_STEMS[1])}))
    if missing_trajectory:
        trajectories[MISSING_TRAJECTORY] = "trajectories/never_written.csv"
    data = {
        "records": [r.to_json() for r in [*records, *audit_records]],
        "provenance": {"fmus": {fmu_path(stem): f"{index:064x}"
                                for index, stem in enumerate(FMU_STEMS, start=1)},
                       "fmu_descriptions": {fmu_path(stem): {"model": f"DIPC.{stem}", "fmi_version": "2.0",
                                                             "units": {"x": "m", "theta1": "rad",
                                                                       "theta2": "rad"}}
                                            for stem in FMU_STEMS},
                       "tool_versions": {"python": "3.11.9", "fmpy": "0.3.32"},
                       "git_commit": "0123456789abcdef0123456789abcdef01234567",
                       "date": "2026-12-13T18:00:00+00:00",
                       "command": ["dipc", "validate", "--out", str(directory)]},
        "trajectories": trajectories,
    }
    if optional_sections:
        (directory / "closed_loop").mkdir(exist_ok=True)
        for controller, decay in (("LqrController", 1.5), ("PolePlacement", 0.8)):
            _closed_loop_frame(decay).to_csv(directory / f"closed_loop/{controller}.csv", index=False)
        open_loop = [[0, 0], [0, 0], [4.9, 0], [-4.9, 0], [2.1, 0], [-2.1, 0]]
        data.update({
            "eigenvalues": {"inverted, LQR": {"open_loop": open_loop,
                                              "closed_loop": [[-1, 1], [-1, -1], [-2, 0.5],
                                                              [-2, -0.5], [-3, 0], [-4, 0]]}},
            "closed_loop_runs": {c: f"closed_loop/{c}.csv" for c in ("LqrController", "PolePlacement")},
            "step_size_study": {"steps": [1e-3, 2e-3, 5e-3, 1e-2],
                                "errors": {"gauss-seidel": [1e-4, 2e-4, 5e-4, 1e-3],
                                           "jacobi": [2e-4, 4e-4, 1e-3, 2e-3]}},
            "campaign_file": "validation/campaigns/default.toml",
        })
    (directory / RESULTS_FILE).write_text(json.dumps(data, indent=1))
    return data


# ---------------------------------------------------------------------------------------------
# Fixtures
# ---------------------------------------------------------------------------------------------

def dipc_report(directory: Path) -> int:
    """Run ``dipc report DIRECTORY`` and return its exit status.

    The parser holds only the ``report`` subcommand, so that work in progress on another
    stage's commands cannot fail these tests.
    """
    parser = argparse.ArgumentParser(prog="dipc")
    commands.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["report", str(directory)])
    return args.handler(args)


@pytest.fixture(scope="module")
def audit_records() -> list[CheckRecord]:
    return audit_derivation()


@pytest.fixture(scope="module")
def passing_report(tmp_path_factory, audit_records) -> tuple[Path, dict]:
    """A report whose FMU checks all pass while the derivation audit has findings."""
    directory = tmp_path_factory.mktemp("passing")
    data = write_results_dir(directory, audit_records)
    assert dipc_report(directory) == 0
    return directory, data


@pytest.fixture(scope="module")
def failing_report(tmp_path_factory) -> tuple[Path, dict, int, str]:
    """A report with a failing and an erroring FMU check, a missing trajectory file and Parquet
    trajectories: the directory, the JSON written, the exit status and what the command printed."""
    directory = tmp_path_factory.mktemp("failing")
    data = write_results_dir(directory, failing_fmu=True, optional_sections=False,
                             missing_trajectory=True, gantry_as_parquet=True)
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        status = dipc_report(directory)
    return directory, data, status, printed.getvalue()


def _summary(directory: Path) -> dict:
    return json.loads((directory / "summary.json").read_text())


# ---------------------------------------------------------------------------------------------
# Verdict, summary, files
# ---------------------------------------------------------------------------------------------

def test_all_files_written_atomically(passing_report):
    directory, _ = passing_report
    assert all((directory / name).stat().st_size > 0 for name in REPORT_FILES)
    assert not list(directory.glob(".*.tmp")), "temporary files left behind"


def test_audit_findings_do_not_fail_the_verdict(passing_report, audit_records):
    directory, _ = passing_report
    summary = _summary(directory)
    assert any(r.verdict is Verdict.FAIL for r in audit_records)
    assert summary["verdict"] == summary["fmu_checks"]["verdict"] == "PASS"
    assert summary["fmu_checks"]["fail"] == summary["fmu_checks"]["error"] == 0
    findings = summary["derivation_findings"]
    assert findings["affects_verdict"] is False
    assert findings["disagreeing"] == sum(r.verdict is Verdict.FAIL for r in audit_records)
    # a structural line (line 97, MΘ̈ = C + G + T) is no checkable claim: counted apart, no finding
    structural = [r for r in audit_records if r.extra["finding"] == "not audited"]
    assert findings["not_checkable"] == len(structural) == 1 and structural[0].extra["line"] == 97
    assert findings["not_printed"] == 1 and findings["agreeing"] + findings["disagreeing"] + 2 == len(audit_records)
    assert findings["in_words"].endswith("1 structural line (not a checkable claim)")
    listed = [(f["line"], f["element"], f["finding"]) for f in findings["findings"]]
    assert (97, structural[0].element, "not audited") not in listed and len(listed) == findings["disagreeing"] + 1
    # the document's matrices count from 1: the audit's invM_G[1][2] and A[4][2] as printed
    assert {(134, "invM_G[2][3]", "erratum"), (138, "A[5][3]", "consequence"), (116, "C[1]", "consequence")} <= set(listed)
    erratum_134 = next(f for f in findings["findings"] if f["line"] == 134)
    assert erratum_134["affects"] == ["line 138 A[5][3]"]
    # No count of failures outside the FMU block, where it could be read as the verdict's.
    assert not {"by_verdict", "total"} & summary.keys()


def test_summary_counts_equal_the_records(passing_report):
    directory, data = passing_report
    summary = _summary(directory)
    fmu_records = [r for r in data["records"] if r["fmu_check"]]
    block = summary["fmu_checks"]
    assert block["total"] == len(fmu_records) == block["pass"] + block["fail"] + block["error"]
    for verdict in ("pass", "fail", "error"):
        assert block[verdict] == sum(r["verdict"] == verdict for r in fmu_records)
    for stage, counts in block["by_stage"].items():
        assert sum(counts.values()) == sum(r["stage"] == stage for r in fmu_records)
    by_fmu = block["by_fmu"]
    assert set(by_fmu) == {f"{stem}.fmu (FMI 2.0)" for stem in FMU_STEMS}
    for title, entry in by_fmu.items():
        assert entry["pass"] + entry["fail"] + entry["error"] == sum(
            r["extra"]["fmu"] == entry["path"] for r in fmu_records)
        assert entry["sha256"] == data["provenance"]["fmus"][entry["path"]]
    assert summary["derivation_findings"]["elements_audited"] == len(data["records"]) - len(fmu_records)
    assert summary["files"] == dict(zip(("html", "pdf", "junit", "summary"), REPORT_FILES))


def test_failing_fmu_check_fails_the_verdict_but_exits_0(failing_report):
    directory, _, status, printed = failing_report
    assert status == 0  # a FAIL verdict is still a written report
    assert "verdict: FAIL" in printed
    for name in REPORT_FILES:
        assert f"wrote {directory / name}" in printed
    summary = _summary(directory)
    assert summary["verdict"] == "FAIL"
    assert {k: summary["fmu_checks"][k] for k in ("pass", "fail", "error")} == {"pass": 13, "fail": 1, "error": 1}
    html = (directory / "report.html").read_text()
    assert 'class="verdict verdict-fail"' in html
    assert "leaves the tolerance tube at t = 1.51 s" in html
    assert f"{FMU_STEMS[0]}/impulse: 3 checks: 2 pass, 1 fail (theta1)" in html
    assert f"{FMU_STEMS[1]}/impulse: 3 checks: 3 pass" in html  # read from Parquet


def test_report_files_are_readable_by_others(passing_report):
    for name in REPORT_FILES:
        assert (passing_report[0] / name).stat().st_mode & 0o777 == 0o644


# ---------------------------------------------------------------------------------------------
# Unusable input: exit 2, the file and the problem named
# ---------------------------------------------------------------------------------------------

def _corrupt_record(data: dict) -> dict:
    del data["records"][0]["verdict"]
    return data


def _bad_verdict(data: dict) -> dict:
    data["records"][0]["verdict"] = "passed"
    return data


@pytest.mark.parametrize("corrupt, problem", [
    pytest.param(None, "file not found", id="missing"),
    pytest.param(lambda data: "{not json", "not valid JSON", id="not-json"),
    pytest.param(lambda data: [], "top level must be an object", id="not-an-object"),
    pytest.param(lambda data: {k: v for k, v in data.items() if k != "provenance"},
                 "missing key(s) 'provenance'", id="missing-key"),
    pytest.param(lambda data: {**data, "records": {}}, "'records' must be a list", id="records-type"),
    pytest.param(_corrupt_record, "records[0] lacks verdict", id="record-field"),
    pytest.param(_bad_verdict, "verdict 'passed' is not one of", id="verdict-value"),
    pytest.param(lambda data: {**data, "records": [{**data["records"][0], "fmu_check": "no"}]},
                 "records[0]: fmu_check must be true or false", id="fmu-check-type"),
    pytest.param(lambda data: {**data, "eigenvalues": {"a": {"open_loop": [[1]]}}},
                 "eigenvalues['a'].open_loop must be a list of [re, im] pairs", id="eigenvalues"),
    pytest.param(lambda data: {**data, "step_size_study": {"steps": [1, 2], "errors": {"jacobi": [1]}}},
                 "must list one error per step", id="step-size-study"),
])
def test_malformed_results_exit_2_naming_the_file(tmp_path, capsys, corrupt, problem):
    """``corrupt`` rewrites a valid results.json; None stands for a directory never validated."""
    directory = tmp_path / "results"
    results_file = directory / RESULTS_FILE
    if corrupt is not None:
        data = corrupt(write_results_dir(directory, optional_sections=False))
        results_file.write_text(data if isinstance(data, str) else json.dumps(data))
    assert dipc_report(directory) == 2
    error = capsys.readouterr().err
    assert str(results_file) in error and problem in error
    assert not (directory / "report.html").exists()


def test_missing_trajectory_file_is_shown_not_fatal(failing_report):
    directory, data, status, _ = failing_report
    assert status == 0
    missing = directory / data["trajectories"][MISSING_TRAJECTORY]
    assert f"trajectory {MISSING_TRAJECTORY}: {missing} not found" in (directory / "report.html").read_text()


def test_unwritable_report_exits_1(tmp_path, capsys):
    (tmp_path / RESULTS_FILE).write_text(json.dumps(
        {"records": [_trajectory_record("Plant", "s", "x", False).to_json()], "provenance": {},
         "trajectories": {}}))
    (tmp_path / "summary.json").mkdir()  # a folder where the file should go
    assert dipc_report(tmp_path) == 1
    assert "cannot write the report into" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# JUnit
# ---------------------------------------------------------------------------------------------

def _junit_suites(directory: Path) -> dict:
    """{suite name: junitparser TestSuite}, read as CI test publishers read the file."""
    return {suite.name: suite for suite in JUnitXml.fromfile(str(directory / "junit.xml"))}


def test_junit_one_suite_per_fmu_with_unique_names(passing_report, failing_report):
    for directory, data, *_ in (passing_report, failing_report):
        suites = _junit_suites(directory)
        fmu_suites = {name: suite for name, suite in suites.items() if "FMI" in name}
        assert set(fmu_suites) == {f"{stem}.fmu (FMI 2.0)" for stem in FMU_STEMS}
        cases = [(suite.name, case.classname, case.name) for suite in suites.values() for case in suite]
        assert len(cases) == len(data["records"])
        # Identical checks of two FMUs (same scenario, same signal) stay apart: CI tools merge
        # test cases by class name and name.
        assert len({(classname, name) for _, classname, name in cases}) == len(cases)
        for stem in FMU_STEMS:
            suite = fmu_suites[f"{stem}.fmu (FMI 2.0)"]
            own = [r for r in data["records"] if r["fmu_check"] and r["extra"]["fmu"] == fmu_path(stem)]
            assert suite.tests == len(own)
            assert {p.name: p.value for p in suite.properties()}["path"] == fmu_path(stem)
            outcomes = Counter(type(case.result[0]).__name__ if case.result else "pass" for case in suite)
            assert outcomes == Counter({"pass": sum(r["verdict"] == "pass" for r in own),
                                        "Failure": sum(r["verdict"] == "fail" for r in own),
                                        "Error": sum(r["verdict"] == "error" for r in own)}) - Counter()


def test_junit_findings_never_fail(passing_report, failing_report, audit_records):
    suites = _junit_suites(passing_report[0])
    audit = suites[AUDIT_SUITE]
    assert audit.tests == len(audit_records)
    assert audit.failures == audit.errors == 0 and all(case.is_passed for case in audit)
    # the structural line (not a checkable claim) is counted, not carried as a finding
    findings = [r for r in audit_records if r.verdict is not Verdict.PASS and r.extra["finding"] != "not audited"]
    assert ET.parse(passing_report[0] / "junit.xml").getroot().find(
        f"./testsuite[@name='{AUDIT_SUITE}']/properties/property[@name='not_checkable']").get("value") == "1"
    # junitparser reads no properties of a test case: those are read with ElementTree.
    cases = ET.parse(passing_report[0] / "junit.xml").getroot().findall(
        f"./testsuite[@name='{AUDIT_SUITE}']/testcase")
    carried = {case.get("name"): {p.get("name"): p.get("value") for p in case.iter("property")}
               for case in cases if case.find("system-out") is not None}
    assert {case.name for case in audit if case.system_out} == set(carried)
    assert len(carried) == len(findings)
    # the derivation repeats element names on several lines (KE, L): cases are named uniquely
    case_names = dict(zip(map(id, audit_records), _unique_names(audit_records)))
    for record in findings:
        properties = carried[case_names[id(record)]]
        assert (properties["finding"], properties["verdict"]) == (record.extra["finding"], record.verdict.value)
        assert properties["printed"] == value_text(record.measured)
        assert properties["line"] == str(record.extra["line"])
    assert sum(s.failures + s.errors for s in suites.values()) == 0  # the run is green
    failing = {s.name: s for s in _junit_suites(failing_report[0]).values()}
    assert (failing[f"{FMU_STEMS[0]}.fmu (FMI 2.0)"].failures, failing[f"{FMU_STEMS[1]}.fmu (FMI 2.0)"].errors) == (1, 1)


# ---------------------------------------------------------------------------------------------
# HTML: self-contained, and clean in headless Chromium
# ---------------------------------------------------------------------------------------------

def test_html_is_self_contained(passing_report):
    html = (passing_report[0] / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html), "external resource"
    assert not re.search(r"<(link|iframe)\b", html)
    images = re.findall(r'<img src="([^"]*)"', html)
    assert images and all(src.startswith("data:image/png;base64,") for src in images)  # embedded, not linked
    assert "@import" not in html
    for section in ("answer", "findings-detail", "trajectories", "eigenvalues", "closed-loop", "filmstrip",
                    "step-size", "checks", "provenance"):
        assert f'<section id="{section}"' in html
    # error plots of 4 trajectories, 1 eigenvalue plot, the 2 controllers in 1 overlay, a
    # filmstrip per run, the step-size study
    assert len(images) == 4 + 1 + 1 + 2 + 1


def test_no_empty_sections_without_their_data(failing_report):
    html = (failing_report[0] / "report.html").read_text()
    for section in ("eigenvalues", "closed-loop", "step-size", "filmstrip", "energy", "sweeps", "findings-detail"):
        assert f'<section id="{section}">' not in html
    assert "The hand derivation was not audited in this run." in html


def test_first_page_tables_name_the_fmus_and_the_eigenvalues(passing_report):
    html = (passing_report[0] / "report.html").read_text()
    answer = html[html.index('<section id="answer"'):html.index("</section>", html.index('<section id="answer"'))]
    for stem in FMU_STEMS:
        assert f"{stem}.fmu" in answer and f"DIPC.{stem}" in answer
    for truth_value, fmu_value in EIGENVALUES:
        assert truth_value in answer and fmu_value in answer
    # The check matrix: every FMU check stage against both FMUs.
    assert "<th>fmu:trajectory</th>" in answer and "6/6" in answer


def _chromium(url: str, user_data: Path, *options: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={user_data}", "--window-size=1200,900",
         "--enable-logging=stderr", "--v=0",
         # the appendix inflates its data asynchronously: let it finish before the DOM is read
         "--virtual-time-budget=10000", *options, url],
        capture_output=True, text=True, timeout=60)


def _console_messages(stderr: str) -> list[str]:
    # The report's script never logs, so any console line is an error (an uncaught exception
    # or a resource that failed to load).
    return [line for line in stderr.splitlines() if ":CONSOLE" in line]


@needs_chromium
@pytest.mark.parametrize("report", ["passing_report", "failing_report"])
def test_html_in_chromium_without_console_errors_shows_verdict(report, request, tmp_path):
    directory = request.getfixturevalue(report)[0]
    screenshot = tmp_path / "report.png"
    run = _chromium((directory / "report.html").resolve().as_uri(), tmp_path / "profile",
                    f"--screenshot={screenshot}")
    assert run.returncode == 0, run.stderr[-2000:]
    assert _console_messages(run.stderr) == []
    image = Image.open(screenshot).convert("RGB")
    assert image.size == (1200, 900)
    colours = np.asarray(image).reshape(-1, 3)
    assert len(np.unique(colours, axis=0)) > 50, "screenshot is blank"
    # The verdict banner, first thing on the page, is green for PASS and red for FAIL.
    expected = (0x1A, 0x7F, 0x37) if report == "passing_report" else (0xC6, 0x28, 0x28)
    banner = np.all(np.abs(colours.astype(int) - expected) <= 3, axis=1).reshape(900, 1200)
    assert banner[:250].sum() > 20_000, "verdict banner not visible at the top"


def _rendered_rows(dom: str) -> list[dict]:
    """The attributes of the appendix rows the page's script drew."""
    table = dom[dom.index('<table id="checks-table"'):]
    table = table[:table.index("</table>")]
    return [dict(re.findall(r'([\w-]+)="([^"]*)"', attributes))
            for attributes in re.findall(r"<tr ([^>]*data-verdict[^>]*)>", table)]


@needs_chromium
def test_html_appendix_filters_follow_the_url_fragment(passing_report, tmp_path):
    directory, data = passing_report
    stage = next(r["stage"] for r in data["records"] if r["verdict"] == "fail" and not r["fmu_check"])
    url = (directory / "report.html").resolve().as_uri() + "#" + urllib.parse.urlencode(
        {"verdict": "fail", "stage": stage})
    run = _chromium(url, tmp_path / "profile", "--dump-dom")
    assert run.returncode == 0 and _console_messages(run.stderr) == []
    shown = [(row["data-verdict"], row["data-stage"]) for row in _rendered_rows(run.stdout)]
    expected = [r for r in data["records"] if r["verdict"] == "fail" and r["stage"] == stage]
    assert shown == [("fail", stage)] * len(expected) and expected
    assert f"{len(expected)} of {len(data['records'])} shown" in run.stdout


@needs_chromium
def test_html_appendix_pages_with_failures_first(failing_report, passing_report, tmp_path):
    for directory, data, *_ in (failing_report, passing_report):
        records = data["records"]
        pages = -(-len(records) // 100)
        first = _rendered_rows(_chromium((directory / "report.html").resolve().as_uri(), tmp_path / "p1",
                                         "--dump-dom").stdout)
        failing = [r for r in records if r["verdict"] != "pass"]
        assert len(first) == min(100, len(records))
        assert [row["data-verdict"] for row in first[:len(failing)]] == sorted(
            (r["verdict"] for r in failing), key=["error", "fail"].index)[:100]
        if pages > 1:
            run = _chromium((directory / "report.html").resolve().as_uri() + f"#page={pages}", tmp_path / "p2",
                            "--dump-dom")
            assert f"page {pages} of {pages}" in run.stdout
            assert len(_rendered_rows(run.stdout)) == len(records) - 100 * (pages - 1)


@needs_chromium
def test_first_screen_holds_the_findings_and_the_eigenvalues(passing_report, tmp_path):
    """The report is opened at 1200 x 900 px with a probe appended (the report itself is not
    changed) that writes where the findings and the eigenvalue table are laid out."""
    html = (passing_report[0] / "report.html").read_text()
    probe = ("<script>window.addEventListener('load', function () { var placed = {};"
             " ['findings', 'eigenvalue-table'].forEach(function (id) {"
             " var box = document.getElementById(id).getBoundingClientRect();"
             " placed[id] = [box.top, box.bottom, box.height]; });"
             " document.body.setAttribute('data-layout', JSON.stringify(placed)); });</script></body>")
    probed = tmp_path / "probed.html"
    probed.write_text(html.replace("</body>", probe))
    run = _chromium(probed.as_uri(), tmp_path / "profile", "--dump-dom")
    layout = json.loads(re.search(r'data-layout="([^"]*)"', run.stdout).group(1).replace("&quot;", '"'))
    for element, (top, bottom, height) in layout.items():
        assert height > 50 and 0 <= top and bottom <= 900, (element, top, bottom)


# ---------------------------------------------------------------------------------------------
# PDF: pages, text, vector figures
# ---------------------------------------------------------------------------------------------

def _pdf_text(pdf: Path, *options: str) -> str:
    return subprocess.run(["pdftotext", *options, str(pdf), "-"], check=True, text=True, capture_output=True,
                          timeout=60).stdout


@needs_poppler
def test_pdf_page_one_is_the_summary(passing_report, audit_records, tmp_path):
    pdf = passing_report[0] / "report.pdf"
    subprocess.run(["pdftoppm", "-r", "30", "-png", str(pdf), str(tmp_path / "page")],
                   check=True, timeout=60)
    pages = sorted(tmp_path.glob("page-*.png"))
    assert 2 <= len(pages) <= 15  # the demo's target; this report holds as much
    assert len(np.unique(np.asarray(Image.open(pages[0]).convert("L")))) > 10
    first = _pdf_text(pdf, "-layout", "-f", "1", "-l", "1")
    assert "PASS" in first and "FMU checks: 14 pass, 0 fail, 0 error" in first
    assert "Validation report: default" in first  # the campaign
    assert "2026-12-13T18:00:00+00:00" in first
    assert "Findings about the hand derivation" in first
    for record in audit_records:
        if record.verdict is not Verdict.PASS and record.extra["finding"] != "not audited":
            # numbered as the document's matrices, from 1 (the audit's C[0] is printed C[1])
            assert re.sub(r"\[(\d+)\]", lambda m: f"[{int(m.group(1)) + 1}]", record.element) in first
    # In content-stream order each table cell's text is contiguous, only wrapped.
    squeezed = re.sub(r"\s+", "", _pdf_text(pdf, "-raw"))
    for record in audit_records:
        if record.verdict is not Verdict.PASS:
            assert re.sub(r"\s+", "", value_text(record.measured)) in squeezed
            assert re.sub(r"\s+", "", value_text(record.expected)) in squeezed
    # Figures are the HTML's images, drawn once: as many raster images in the PDF.
    images = subprocess.run(["pdfimages", "-list", str(pdf)], check=True, text=True,
                            capture_output=True, timeout=60).stdout.splitlines()
    drawn = [row.split() for row in images[2:] if row.split()[2] == "image"]
    assert len(drawn) == (passing_report[0] / "report.html").read_text().count('<img src="data:image/png') > 0


@needs_poppler
def test_pdf_tolerances_as_text_no_json_no_broken_words(passing_report, tmp_path):
    directory = passing_report[0]
    text = _pdf_text(directory / "report.pdf")
    assert not re.search(r"\d+ of \d+ shown", text)  # no filters
    assert '{"' not in text and "tolerance tube" in text
    # --pdf full adds every check, its tolerances as rules in words.
    full = tmp_path / "full"
    shutil.copytree(directory, full)
    parser = argparse.ArgumentParser(prog="dipc")
    commands.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["report", str(full), "--pdf", "full"])
    assert args.handler(args) == 0
    full_text = _pdf_text(full / "report.pdf")
    assert "Appendix: every check" in full_text and "Appendix: every check" not in text
    assert '{"' not in full_text and "exact: difference reduces to 0" in full_text
    # A word is never split across lines ("fmu:linearisatio n"): no line ends with the start of
    # a stage or element name whose rest starts the next line, but at a separator.
    names = {name for r in json.loads((directory / "results.json").read_text())["records"]
             for name in (r["stage"], r["element"]) if len(name) >= 6}
    lines = [line.strip() for line in full_text.splitlines()]
    for line, following in zip(lines, lines[1:]):
        for name in names:
            for cut in (cut for cut in range(3, len(name) - 1) if name[cut - 1] not in "._/:,=*+]"):
                assert not (line.endswith(name[:cut]) and following.startswith(name[cut:])), \
                    f"{name} broken: {line!r} / {following!r}"


# ---------------------------------------------------------------------------------------------
# Filmstrip kinematics
# ---------------------------------------------------------------------------------------------

def test_mass_positions_inverted_and_gantry():
    cart, m2, m3 = figures.mass_positions(0.5, np.pi / 2, -np.pi / 2, up=1, l1=1.0, l2=2.0)
    np.testing.assert_allclose(cart, [0.5, 0.0])
    np.testing.assert_allclose(m2, [1.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(m3, [1.5, 2.0], atol=1e-12)
    _, m2, m3 = figures.mass_positions([0.0], [0.0], [0.0], up=-1)
    np.testing.assert_allclose(np.hstack([m2, m3]), [[0.0, 0.0], [-1.0, -2.0]])


def texts(figure) -> str:
    """Every text a figure draws (titles, labels, tick labels, legends, annotations), a line each."""
    return "\n".join(text.get_text() for text in figure.findobj(matplotlib.text.Text))


def test_excursion_between_drawn_samples_is_marked():
    time = np.linspace(0.0, 1.0, 20 * figures.MAX_PLOTTED_SAMPLES + 2)
    reference = np.sin(time)
    measured = reference.copy()
    measured[1] += 1.0  # one sample, which the decimated lines skip
    frame = pd.DataFrame({"time": time, "x": measured, "x__reference": reference,
                          "x__lower": reference - 0.1, "x__upper": reference + 0.1})
    drawn = texts(figures.trajectory_figure(frame, "spike"))
    assert "outside the tube" in drawn and "x: 10x the tube" in drawn
    assert "outside the tube" not in texts(figures.trajectory_figure(frame.assign(x=reference), "clean"))


def test_filmstrip_draws_the_runs_own_geometry():
    """Recorded mass positions of a run with l1 = 0.3 m, l2 = 0.6 m give links of those lengths,
    whatever the defaults; without them the given lengths are used."""
    angles = np.linspace(0.0, 1.0, 5)
    cart, m2, m3 = figures.mass_positions(0.1 * angles, angles, -angles, up=1, l1=0.3, l2=0.6)
    frame = pd.DataFrame({"time": angles, "plant.x": 0.1 * angles, "plant.theta1": angles,
                          "plant.theta2": -angles, **{f"plant.{axis}m{k}": position[row]
                                                      for k, position in ((1, cart), (2, m2), (3, m3))
                                                      for row, axis in ((0, "x"), (1, "z"))}})
    drawn = figures.filmstrip_positions(frame, up=1)  # default lengths 1 m: not used
    np.testing.assert_allclose(np.hypot(*(drawn[1] - drawn[0])), 0.3, rtol=1e-12)
    np.testing.assert_allclose(np.hypot(*(drawn[2] - drawn[1])), 0.6, rtol=1e-12)
    angles_only = frame[["time", "plant.x", "plant.theta1", "plant.theta2"]]
    np.testing.assert_allclose(np.hypot(*(figures.filmstrip_positions(angles_only, 1, 0.3, 0.6)[2]
                                          - figures.filmstrip_positions(angles_only, 1, 0.3, 0.6)[1])), 0.6)


def test_step_size_study_names_the_observed_and_expected_order():
    """Errors exactly proportional to h^1 and h^2 have observed orders 1 and 2."""
    steps = [1e-3, 2e-3, 5e-3, 1e-2]
    assert figures.observed_order(steps, [3 * h for h in steps]) == pytest.approx(1.0, abs=1e-12)
    assert figures.observed_order(steps, [7 * h ** 2 for h in steps]) == pytest.approx(2.0, abs=1e-12)
    drawn = texts(figures.step_size_figure(StepSizeStudy(steps, {"jacobi": [3 * h for h in steps]})))
    assert "jacobi: observed order 1.00" in drawn and "expected order 1" in drawn
    assert "communication step h [s]" in drawn and "max |state − reference| [SI units]" in drawn


def test_trajectory_axes_carry_the_model_descriptions_units():
    time = np.linspace(0.0, 1.0, 11)
    frame = pd.DataFrame({"time": time, "theta1": time, "theta1__reference": time,
                          "theta1__lower": time - 0.1, "theta1__upper": time + 0.1})
    drawn = texts(figures.trajectory_figure(frame, "units", {"theta1": "rad"}))
    assert "theta1 − truth [rad]" in drawn and "time [s]" in drawn


@pytest.mark.parametrize("configuration", ["inverted", "gantry"])
def test_the_eigenvalue_table_puts_the_printed_values_beside_truth_and_fmu(plant_fmus, configuration):
    # From the real checks, not synthetic records: the comparisons with printed values are
    # derivation findings (stage "line N"), and the table must still find them.
    from reports.overview import eigenvalue_tables
    from validation.audit import printed_eigenvalues
    from validation.fmu_checks import run_fmu_checks
    from validation.truth import PlantParameters

    fmu = plant_fmus[(configuration, 2)]
    records = run_fmu_checks(fmu, scenarios=[], configuration=configuration).records
    table = next(t for t in eigenvalue_tables(records, {}) if t.parameter_set == "default_parameters")
    assert table.columns[-1] == "printed"
    printed = next(p for p in printed_eigenvalues() if p.plant == PlantParameters(configuration=configuration))
    # Each printed value lands on the row of the truth it rounds to (half a unit of its last digit).
    column = [row[-1] for row in table.rows]
    assert "—" not in column
    for row in table.rows:
        assert abs(complex(row[-1]) - complex(row[0])) <= 0.5 * 10.0 ** -printed.decimals + 1e-9
    by_parts = lambda value: (value.real, value.imag)  # noqa: E731
    assert sorted(map(complex, column), key=by_parts) == pytest.approx(sorted(printed.values, key=by_parts))


def test_the_closed_loop_force_is_the_controllers_and_the_impulse_an_event():
    """The plant's input carries the impulse (500 N for 1 ms); the F panel draws the
    controller's command and the impulse apart, as an event of 0.5 N·s found on every sample."""
    time = np.round(np.arange(0.0, 2.0005, 0.001), 6)
    commanded = -3.0 * np.exp(-time)
    applied = commanded.copy()
    applied[1000] += 500.0  # at t = 1 s, one step
    frame = pd.DataFrame({"time": time, "plant.x": np.zeros_like(time), "plant.F": applied,
                          "controller.F": commanded})
    assert figures.closed_loop_columns(frame) == ["plant.x", "controller.F"]
    [event] = figures.disturbance_events(frame)
    assert (event.start, event.peak) == (pytest.approx(1.0), pytest.approx(500.0))
    assert event.impulse == pytest.approx(0.5) and event.end - event.start == pytest.approx(0.001)
    figure = figures.closed_loop_figure({"lqr": frame}, "impulse")
    assert "disturbance-1" in figures.render_png(figure).marks  # the event's line
    assert "disturbance 0.5 N·s" in texts(figure) and "F_controller" in texts(figure)
    assert figures.disturbance_events(frame.drop(columns="controller.F")) == []  # nothing to tell apart


def _sweep_points(facets=("lqr",), failing_from=0.3, settles=True) -> list:
    """A 1-D sweep over theta1(0) (0.1 .. 0.5 rad): failing from ``failing_from`` on, peak force
    rising from 499.5 N by 0.1 N a step (a 0.3 % spread), settling time 2 s unless never."""
    points = []
    for offset, facet in enumerate(facets):
        for k, value in enumerate((0.1, 0.2, 0.3, 0.4, 0.5)):
            points.append(figures.SweepPoint(f"{offset:04x}{k:012x}", {"theta1(0)": value}, facet, value >= failing_from,
                                             {"peak_force": 499.5 + 0.1 * k + offset,
                                              "settling_time": 2.0 if settles else None}))
    return points


def test_a_one_dimensional_sweep_is_drawn_as_lines_with_its_failures_in_red():
    points = _sweep_points()
    metrics = [m for m in figures.SWEEP_METRICS if m[0] in ("failing", "peak_force")]
    figure = figures.sweep_figure("upright", points, ["theta1(0)"], metrics)
    verdict, force = figure.axes[:2]
    levels = verdict.collections[0].get_offsets()[:, 1]
    assert levels.tolist() == [0, 0, 1, 1, 1] and [t.get_text() for t in verdict.get_yticklabels()] == ["pass", "fail"]
    reds = [tuple(c) for c in verdict.collections[0].get_facecolors()]
    red = matplotlib.colors.to_rgba(figures.FAILING_COLOUR)
    assert [c == red for c in reds] == [False, False, True, True, True]
    assert sorted(figures.render_png(figure).marks) == sorted(
        f"failing-{p.scenario_id}-{panel}" for p in points if p.failing for panel in (0, 1))
    assert force.get_ylim()[0] == 0  # 499.5 .. 499.9 N from zero: the 0.1 % steps look as small as they are


def test_an_empty_metric_panel_says_it_was_not_computed():
    metrics = [m for m in figures.SWEEP_METRICS if m[0] in ("failing", "settling_time")]
    figure = figures.sweep_figure("large angles", _sweep_points(settles=False), ["theta1(0)"], metrics)
    assert "not computed: no scenario settled" in texts(figure.axes[1]) and not figure.axes[1].lines


def test_the_heat_maps_of_a_groups_controllers_share_one_colour_scale_with_readable_ticks():
    points = [figures.SweepPoint(f"{k:016x}", {"m2": m2, "l2": l2}, facet, False, {"peak_force": base + m2 * l2})
              for k, (facet, base, m2, l2) in enumerate((facet, base, m2, l2) for facet, base in (("lqr", 10.0),
                                                        ("pole", 30.0)) for m2 in (0.5, 1.0) for l2 in (0.6, 1.4))]
    metric = [m for m in figures.SWEEP_METRICS if m[0] == "peak_force"]
    figure = figures.sweep_figure("masses", points, ["m2", "l2"], metric)
    meshes = [c for axes in figure.axes for c in axes.collections if isinstance(c, matplotlib.collections.QuadMesh)]
    # the heat maps and their colour bars: both controllers' min and max
    assert len(meshes) == 4 and {mesh.get_clim() for mesh in meshes} == {(10.3, 31.4)}
    figures.render_png(figure)  # ticks are labelled when drawn
    colour_bar = figure.axes[-1]
    labels = [t.get_text() for t in colour_bar.get_yticklabels() if t.get_text()]
    assert len(set(labels)) == len(labels) > 1 and not colour_bar.yaxis.get_offset_text().get_text()


def test_more_than_two_parameter_sets_fold_their_eigenvalue_tables_below(tmp_path):
    """Four parameter sets: the first screen keeps two tables and says where the others are."""
    data = write_results_dir(tmp_path, optional_sections=False)
    extra = [CheckRecord("eigenvalues", "fmu:eigenvalues", f"eig[{k}] vs truth", truth_value, fmu_value,
                         "|re|, |im| of the difference <= 1e-05 1/s", Verdict.PASS,
                         scenario=f"parameters(m2={m2})", extra={"fmu": fmu_path(FMU_STEMS[0])}).to_json()
             for m2 in (1.5, 2.0, 2.5) for k, (truth_value, fmu_value) in enumerate(EIGENVALUES)]
    (tmp_path / "results.json").write_text(json.dumps({**data, "records": data["records"] + extra}))
    assert dipc_report(tmp_path) == 0
    html = (tmp_path / "report.html").read_text()
    first = html[html.index('<div id="eigenvalue-table"'):html.index('<div id="fmus"')]
    assert first.count('<table class="eigenvalues">') == 2
    assert "2 more parameter sets" in first and 'href="#eigenvalues-all"' in first
    folded = html[html.index('<section id="eigenvalues-all">'):]
    assert folded[:folded.index("</section>")].count("<caption>") == 4


@needs_poppler
@pytest.mark.parametrize("which", ["passing", "failing"])
def test_no_pdf_page_holds_only_its_footer_or_the_tool_versions(passing_report, failing_report, which):
    pdf = (passing_report if which == "passing" else failing_report)[0] / "report.pdf"
    pages = _pdf_text(pdf, "-layout").split("\f")[:-1]
    footer = re.compile(r"dipc-suite validation report\s+page \d+ of \d+")
    images = subprocess.run(["pdfimages", "-list", str(pdf)], check=True, text=True, capture_output=True,
                            timeout=60).stdout.splitlines()[2:]
    pages_with_images = {int(row.split()[0]) for row in images}
    for number, text in enumerate(pages, start=1):
        assert footer.sub("", text).strip() or number in pages_with_images, f"page {number} holds only its footer"
    provenance = next(text for text in pages if "Provenance" in text)
    assert "Tool versions" in provenance


def test_dipc_report_tells_each_long_stage_as_it_begins(tmp_path, capsys):
    write_results_dir(tmp_path, optional_sections=False)
    assert dipc_report(tmp_path) == 0
    printed = capsys.readouterr()
    stages = [line for line in printed.err.splitlines() if line.startswith("dipc report: ")]
    assert stages == ["dipc report: reading results.json and drawing the figures ...",
                      "dipc report: report.html and junit.xml written; writing report.pdf ..."]
    assert (tmp_path / "report.html").exists() and "verdict: " in printed.out


def test_figures_drawn_in_worker_processes_are_those_drawn_here(monkeypatch):
    """Past PARALLEL_FIGURES the figures are drawn in forked workers: the same pixels and marks."""
    built = [figures.sweep_figure("upright", _sweep_points(failing_from=limit), ["theta1(0)"],
                                  [m for m in figures.SWEEP_METRICS if m[0] in ("failing", "peak_force")])
             for limit in (0.2, 0.4)]
    here = figures.render_all(built)
    monkeypatch.setattr(figures, "PARALLEL_FIGURES", 1)
    monkeypatch.setattr(figures.os, "cpu_count", lambda: 2)
    assert figures.render_all(built) == here and here[0].marks != here[1].marks
