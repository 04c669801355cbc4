"""The library runners' own code (validation.library_suites): unpacking, isolation,
failure classification, test discovery, judging and table writing.

The full runs (40 MSL examples, 1,036 compliance tests) belong to `make msl` / `make compliance`;
here each runner goes end to end on two models of its own, chosen so that the expected verdict
follows from Modelica itself, not from what today's front end manages.
"""
import gzip
import io
import json
import re
import tarfile
import time
from pathlib import Path

import numpy as np
import pytest

from validation.library_suites import compliance, libraries, msl
from validation.library_suites.building import build_isolated
from validation.library_suites.isolation import failure_of, is_internal, run_isolated
from validation.library_suites.simulation import SimulationRun, simulate_to_stop_time
from validation import csv_compare

REPO = Path(__file__).resolve().parents[1]
TINY_LIBRARY = REPO / "tests" / "modelica"  # holds LibrarySuiteTiny/


def shared_available() -> bool:
    try:
        libraries.shared_libraries_folder()
        return True
    except FileNotFoundError:
        return False


needs_shared = pytest.mark.skipif(not shared_available(), reason="no shared Modelica libraries (set DIPC_SHARED)")


# --- unpacking ------------------------------------------------------------------------------

def make_tarball(path: Path, members: dict[str, bytes], links: dict[str, str] | None = None) -> Path:
    with tarfile.open(path, "w:gz") as archive:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
        for name, target in (links or {}).items():
            info = tarfile.TarInfo(name)
            info.type, info.linkname = tarfile.SYMTYPE, target
            archive.addfile(info)
    return path


def test_unpack_once_then_leave_the_tree_alone(tmp_path):
    tarball = make_tarball(tmp_path / "Lib-1.tar.gz", {"Lib-1/package.mo": b"package Lib end Lib;"})
    target = libraries.unpack(tarball, tmp_path / "unpacked")
    assert (target / "Lib-1" / "package.mo").read_bytes() == b"package Lib end Lib;"
    (target / "Lib-1" / "package.mo").unlink()
    assert libraries.unpack(tarball, tmp_path / "unpacked") == target  # the marker says: done
    assert not (target / "Lib-1" / "package.mo").exists()


@pytest.mark.parametrize("members, links", [({"../escaped.mo": b"x"}, {}),
                                            ({"/tmp/absolute.mo": b"x"}, {}),
                                            ({"Lib/package.mo": b"x"}, {"Lib/out": "../../.."})])
def test_unpack_refuses_members_outside_the_target(tmp_path, members, links):
    tarball = make_tarball(tmp_path / "Evil.tar.gz", members, links)
    with pytest.raises(ValueError, match="refused"):
        libraries.unpack(tarball, tmp_path / "unpacked")
    assert not (tmp_path / "escaped.mo").exists()
    assert list((tmp_path / "unpacked").rglob("*")) == []  # refused before anything was written


def test_shared_folder_follows_the_override(tmp_path, monkeypatch):
    (tmp_path / "modelica-libraries").mkdir()
    monkeypatch.setenv("DIPC_SHARED", str(tmp_path))
    assert libraries.shared_libraries_folder() == tmp_path / "modelica-libraries"
    monkeypatch.setenv("DIPC_SHARED", str(tmp_path / "nowhere"))
    with pytest.raises(FileNotFoundError, match="DIPC_SHARED"):
        libraries.shared_libraries_folder()


# --- isolation and classification -----------------------------------------------------------

def test_isolated_runs_return_values_errors_crashes_and_timeouts():
    assert run_isolated(sum, ([1, 2, 3],), 60).value == 6
    error = run_isolated(int, ("not a number",), 60).failure
    assert (error.kind, error.error_type) == ("error", "ValueError")
    crash = run_isolated(__import__("os").abort, (), 60).failure  # dies on SIGABRT like a segfault would
    assert crash.kind == "crash" and "SIGABRT" in crash.message and crash.internal
    started = time.perf_counter()
    timeout = run_isolated(time.sleep, (60,), 1.0).failure
    assert timeout.kind == "timeout" and time.perf_counter() - started < 30


@pytest.mark.parametrize("error_type, message, internal", [
    ("AttributeError", "'StringVariable' object has no attribute 'symbol'", True),
    ("UnsupportedModelError", "model M: not supported by pymoca: None", True),
    ("UnsupportedModelError", "M: the model could not be translated: tuple index out of range", True),
    ("UnsupportedModelError", "M: could not be translated: Error in Function::Function for 'translate'", True),
    ("UnsupportedModelError", "M.mo:12: undeclared name 'y'", False),
    ("AssertionError", "", True),
    ("UnsupportedModelError", "M: the model could not be translated: AssertionError", True),
    ("ModelicaSyntaxError", "Lib/A.mo:3: Modelica syntax error: unexpected ';'", False),
])
def test_internal_messages_are_told_from_statements_about_the_model(error_type, message, internal):
    assert is_internal(error_type, message) is internal


def test_failure_names_the_first_file_and_line():
    failure = failure_of("UnsupportedModelError", "/x/Lib/A.mo:12: undeclared name 'y' (see B.mo:3)")
    assert failure.location == "/x/Lib/A.mo:12"
    assert failure.with_paths_relative_to(["/x"]).location == "Lib/A.mo:12"


# --- the compliance runner ------------------------------------------------------------------

TINY_SUITE = {
    "ModelicaCompliance/package.mo": 'package ModelicaCompliance "tiny"\nend ModelicaCompliance;\n',
    "ModelicaCompliance/Icons.mo": "within ModelicaCompliance;\npackage Icons\n  model TestCase\n  end TestCase;\n"
                                   "end Icons;\n",
    "ModelicaCompliance/Equations/package.mo": "within ModelicaCompliance;\npackage Equations\nend Equations;\n",
    # a string and a comment that look like class headers must not count
    "ModelicaCompliance/Equations/Decays.mo": '''within ModelicaCompliance.Equations;

model Decays "model Fake in a string"
  extends Icons.TestCase;
  // end Decays; said a comment
  Real x(start = 1, fixed = true);
equation
  der(x) = -x;
  annotation(
    __ModelicaAssociation(TestCase(shouldPass = true, section = {"8.3"})),
    experiment(StopTime = 0.1));
end Decays;
''',
    "ModelicaCompliance/Equations/UndeclaredName.mo": '''within ModelicaCompliance.Equations;

model UndeclaredName
  extends Icons.TestCase;
  Real x(start = 1, fixed = true);
equation
  der(x) = notDeclaredAnywhere;
  annotation(
    __ModelicaAssociation(TestCase(shouldPass = false, section = {"5.3"})),
    experiment(StopTime = 0.1));
end UndeclaredName;
''',
    # a test class nested in a package, with a quoted identifier holding a quote
    "ModelicaCompliance/Equations/Quoted.mo": '''within ModelicaCompliance.Equations;

package Quoted
  model 'a"b'
    Real r = time;
    annotation(__ModelicaAssociation(TestCase(shouldPass = true)), experiment(StopTime = 0.1));
  end 'a"b';
end Quoted;
''',
}


@pytest.fixture
def tiny_suite(tmp_path) -> Path:
    for relative, text in TINY_SUITE.items():
        (tmp_path / "suite" / relative).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "suite" / relative).write_text(text)
    return tmp_path / "suite"


def test_discovery_finds_each_test_class_and_its_expectation(tiny_suite):
    found = [(t.name, t.should_pass, t.category, t.file, t.line) for t in compliance.discover_tests(tiny_suite)]
    assert found == [
        ("ModelicaCompliance.Equations.Decays", True, "Equations", "ModelicaCompliance/Equations/Decays.mo", 10),
        ("ModelicaCompliance.Equations.Quoted.'a\"b'", True, "Equations", "ModelicaCompliance/Equations/Quoted.mo", 6),
        ("ModelicaCompliance.Equations.UndeclaredName", False, "Equations",
         "ModelicaCompliance/Equations/UndeclaredName.mo", 9),
    ]


@needs_shared
def test_discovery_counts_the_suites_own_figures():
    # the shared README and issue 24: 1,036 test models, 604 that must pass and 432 that must fail
    tests = compliance.discover_tests(libraries.compliance_folder())
    assert (len(tests), sum(t.should_pass for t in tests)) == (1036, 604)
    assert {t.category for t in tests} >= {"Classes", "Equations", "Functions", "Redeclare"}


@pytest.mark.parametrize("should_pass, stage, met", [
    (True, "completed", True), (True, "build", False), (True, "simulation", False), (True, "unresolved", False),
    (False, "build", True), (False, "initialisation", True), (False, "simulation", False),
    (False, "completed", False), (False, "unresolved", False)])
def test_expectations(should_pass, stage, met):
    assert compliance.expectation_met(should_pass, stage) is met


@pytest.mark.slow
def test_compliance_runner_end_to_end_on_two_tests(tiny_suite, tmp_path):
    # a decay any Modelica tool builds and runs, and a model using an undeclared name (invalid
    # by the specification, 5.3): each built on its own folder (the layout every front end takes)
    tests = [t for t in compliance.discover_tests(tiny_suite) if "Quoted" not in t.name]
    results = compliance.run_suite(tests, tiny_suite, tmp_path / "work", workers=2,
                                   progress=tmp_path / "out" / "partial.jsonl", layout="own-folder")
    by_name = {r.test.name.split(".")[-1]: r for r in results}
    assert (by_name["Decays"].stage, by_name["Decays"].met) == ("completed", True)
    refused = by_name["UndeclaredName"]
    assert (refused.stage, refused.met) == ("build", True)
    assert "notDeclaredAnywhere" in refused.failure.message and not refused.failure.internal
    # where the front end names a file, it is named as in the suite, not by the runner's copy
    assert refused.failure.location in (None, *(f"ModelicaCompliance/Equations/UndeclaredName.mo:{line}"
                                                 for line in range(1, 12)))
    assert len((tmp_path / "out" / "partial.jsonl").read_text().splitlines()) == 2
    about = {"suite": "tiny", "front_end": "test", "build_options": {}, "date": "today", "seconds": 1.0,
             "workers": 2, "layout": "own-folder"}
    json_path, doc_path = compliance.write_outputs(results, about, tmp_path / "out", tmp_path / "compliance.md")
    total = json.loads(json_path.read_text())["summary"]["total"]
    assert (total["passed"], total["should_pass"], total["refused"], total["should_fail"]) == (1, 1, 1, 1)
    assert "| Equations | 1 / 1 | 100.0 % | 1 / 1 | 100.0 % | 0 |" in doc_path.read_text()
    # a stored run reads back to the same figures (what --report-from regenerates the table from)
    again = [compliance.result_from_dict(row) for row in json.loads(json_path.read_text())["tests"]]
    assert compliance.summarise(again) == compliance.summarise(results)


# --- the MSL runner -------------------------------------------------------------------------

@needs_shared
def test_msl_examples_are_those_the_shared_readme_lists():
    readme = (libraries.shared_libraries_folder() / "README.md").read_text()
    listed = re.findall(r"^- `(Modelica\.[\w.]+)`$", readme, re.M)
    examples = msl.discover_examples(libraries.msl_reference_folder())
    assert len(listed) == 40 and [e.name for e in examples] == sorted(listed)
    assert all(e.signals and "time" not in e.signals for e in examples)


@needs_shared
@pytest.mark.parametrize("name", ["Modelica.Mechanics.Translational.Examples.Accelerate",
                                  "Modelica.Blocks.Examples.PID_Controller"])
def test_msl_reference_in_its_own_tube_and_a_shifted_copy_out(name):
    example = next(e for e in msl.discover_examples(libraries.msl_reference_folder()) if e.name == name)
    reference = msl.load_reference(example)
    t = reference["time"].to_numpy()
    exact = run_of(t, {s: reference[s].to_numpy() for s in example.signals})
    assert all(c.in_tube for c in msl.compare_signals(reference, exact, example.signals, 2))
    # every signal moved up by twice its tube height: out of the tube, by at most one tube height
    # (the upper edge is at least r + dy; more where the window holds larger values)
    shifted = run_of(t, {s: reference[s].to_numpy() + 2 * csv_compare.tube(t, reference[s].to_numpy()).half_height
                         for s in example.signals})
    comparisons = msl.compare_signals(reference, shifted, example.signals, 2)
    assert not any(c.in_tube for c in comparisons)
    assert all(0 < c.tube_heights_outside <= 1 + 1e-9 for c in comparisons)


def run_of(t, signals) -> SimulationRun:
    return SimulationRun("completed", "", float(t[-1]), float(t[-1]), np.asarray(t), signals)


def write_reference(folder: Path, name: str, t, columns: dict) -> msl.MslExample:
    example_folder = folder / name
    example_folder.mkdir(parents=True)
    lines = [",".join(["time", *columns])] + [",".join(repr(float(v)) for v in row)
                                              for row in zip(t, *columns.values())]
    with gzip.open(example_folder / f"{name.split('.')[-1]}.csv.gz", "wt") as stream:
        stream.write("\n".join(lines) + "\n")
    (example_folder / "comparisonSignals.txt").write_text("time\n" + "\n".join(columns) + "\n")
    return example_folder


def test_msl_judging_names_the_stage_and_the_worst_signal(tmp_path):
    t = np.linspace(0, 1, 101)
    write_reference(tmp_path, "Lib.Example", t, {"a": t, "b": np.sin(t)})
    example = msl.discover_examples(tmp_path)[0]
    right = run_of(t, {"a": t, "b": np.sin(t)})
    assert msl.judge_example(example, {2: "a.fmu", 3: "b.fmu"}, None, {2: right, 3: right}).in_tube
    wrong_b = run_of(t, {"a": t})  # b missing from the FMU 3
    result = msl.judge_example(example, {2: "a.fmu", 3: "b.fmu"}, None, {2: right, 3: wrong_b})
    assert (result.stage, result.signals_in_tube, result.signals_total) == ("comparison", 1, 2)
    assert result.worst_signal.startswith("b (FMI 3): the FMU has no variable")
    refused = failure_of("UnsupportedModelError", "Lib/Example.mo:7: undeclared name 'c'")
    row = msl.judge_example(example, {}, refused, {})
    assert (row.built, row.stage) == (False, "build")
    table = msl.format_table([row, result], msl.summarise([row, result], 4.0, None, {}))
    assert "build: UnsupportedModelError: undeclared name 'c' [Lib/Example.mo:7]" in table
    assert "2.00 s per example" in table


@pytest.mark.slow
def test_msl_runner_end_to_end_on_two_examples(tmp_path):
    # both models against the reference exp(-t) (the exact solution of Decay, not a simulation):
    # Decay lies in the tube; DecayTooFast (exp(-1.1 t)) leaves it once 0.1 t exp(-t) exceeds
    # dy + dx |slope| ~ 3.3e-3, between t = 0.03 and 0.04 (see LibrarySuiteTiny)
    t = np.linspace(0, 1, 101)
    references = tmp_path / "references"
    for name in ("Decay", "DecayTooFast"):
        write_reference(references, f"LibrarySuiteTiny.{name}", t, {"x": np.exp(-t)})
    examples = msl.discover_examples(references)
    outcome = msl.run_msl(examples, TINY_LIBRARY / "LibrarySuiteTiny", tmp_path / "work",
                          modelica_folder=TINY_LIBRARY / "LibrarySuiteTiny")
    decay, too_fast = outcome["examples"]
    assert (decay.built, decay.simulated, decay.in_tube, decay.signals_in_tube) == (True, True, True, 1)
    assert (too_fast.simulated, too_fast.in_tube, too_fast.signals_in_tube) == (True, False, 0)
    first_out = min(c.first_violation_time for c in too_fast.comparisons)
    assert 0.03 < first_out <= 0.04 + 1e-9
    text_path, json_path = msl.write_outputs(outcome, tmp_path / "out")
    figures = json.loads(json_path.read_text())["summary"]
    assert (figures["built"], figures["simulated"], figures["in_tube"]) == (2, 2, 1)
    assert "Decay" in text_path.read_text() and "1/1" in text_path.read_text()


def test_a_build_past_its_time_limit_fails_each_model_it_had_not_written(tmp_path):
    names = ["LibrarySuiteTiny.Decay", "LibrarySuiteTiny.DecayTooFast"]
    # 0.05 s: less than compiling one FMU takes (gcc alone needs more), so nothing is written
    outcome, failure = build_isolated(TINY_LIBRARY / "LibrarySuiteTiny", tmp_path, names, [], {}, 0.05)
    assert failure.kind == "timeout"
    assert outcome.built == {} and set(outcome.failures) == set(names)


@pytest.mark.slow
def test_msl_runner_builds_each_alone_when_the_one_call_refuses_them_all(tmp_path):
    # an example whose model does not exist: a front end may refuse the whole call for it; the
    # row of the one that exists must still come from its own build
    t = np.linspace(0, 1, 101)
    references = tmp_path / "references"
    for name in ("Decay", "Missing"):
        write_reference(references, f"LibrarySuiteTiny.{name}", t, {"x": np.exp(-t)})
    outcome = msl.run_msl(msl.discover_examples(references), TINY_LIBRARY / "LibrarySuiteTiny", tmp_path / "work",
                          modelica_folder=TINY_LIBRARY / "LibrarySuiteTiny")
    decay, missing = outcome["examples"]
    assert decay.in_tube
    assert (missing.built, missing.stage) == (False, "build") and "Missing" in missing.failure.message


@pytest.mark.slow
def test_a_run_stopped_by_a_failing_assert_is_a_failed_run_in_fmi_2_and_3(tmp_path):
    # FMI 2 answers the failed assert with Discard and terminates, and fmpy then ends the run
    # without an error; FMI 3 raises: both must read as stopped at t = 0.5 with the assert's text
    outcome, failure = build_isolated(TINY_LIBRARY / "LibrarySuiteTiny", tmp_path, ["LibrarySuiteTiny.AssertLate"],
                                      [], {}, 300)
    assert failure is None, failure
    for version, path in sorted(outcome.built["LibrarySuiteTiny.AssertLate"].items()):
        # in a child process, as the runner runs every FMU: fmpy's native logger proxy forwards to
        # the callback structure it was given last, which another test's FMU may have left behind
        isolated = run_isolated(simulate_to_stop_time, (path, ["x"]), 300)
        assert isolated.failure is None, isolated.failure
        run = isolated.value
        assert (run.stage, run.completed) == ("simulation", False), version
        assert "x passed 0.5" in run.message, version
        assert 0.45 <= run.reached_time <= 0.55, version


def test_a_build_call_that_failed_as_a_whole_gives_no_time_per_example():
    refused = failure_of("ModelNotFoundError", "model 'Lib.X' not found")
    figures = msl.summarise([msl.ExampleResult("Lib.X", failure=refused)], 2.0, refused, {})
    assert figures["build_seconds_per_example"] is None
    assert "no time per example" in msl.format_table([msl.ExampleResult("Lib.X", failure=refused)], figures)
