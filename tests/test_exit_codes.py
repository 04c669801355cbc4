"""The exit-status contract of every ``dipc`` command (README.md, fmu/exit_status.py):
0 success, 1 a check or the run failed, 2 unusable input or usage, 130 interrupted.

Cells another module already tests are named here rather than run twice:

============  ===========================  ===========================  ===========================
command       0                            1                            2
============  ===========================  ===========================  ===========================
build         here                         here (no C compiler)         test_fmu_build (syntax)
simulate      test_simulate_command        test_simulate_command        test_simulate_command, here
validate      test_validate_command        test_validate_command        test_validate_command
report        test_reports                 test_reports (unwritable)    test_reports (malformed)
campaign      here                         here (a scenario errors)     test_campaign, test_cli
equiv         test_equivalence             test_equivalence             test_equivalence
reference     test_equivalence             here (unwritable)            here
============  ===========================  ===========================  ===========================

130 is tested here for every command: SIGINT to a real ``dipc`` process while it works.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from faulty_fmu import BEHAVIOURS
from reports.cli import main as dipc
from test_campaign_runner import write_campaign
from test_fmu_build import write_model

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "validation" / "golden" / "InvertedDoublePendulum"
DECAY_MODEL = "model Decay\n  Real x(start = 1);\nequation\n  der(x) = -x;\nend Decay;\n"


def test_build_exits_0_for_a_model_and_1_without_a_c_compiler(tmp_path, monkeypatch, capsys):
    write_model(tmp_path / "modelica", DECAY_MODEL)
    assert dipc(["build", "--modelica", str(tmp_path / "modelica"), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "fmi2" / "Decay.fmu").is_file()
    assert not (tmp_path / "out" / "controllers").exists()  # no DIPC plant to design them on
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    assert dipc(["build", "--modelica", str(tmp_path / "modelica"), "--out", str(tmp_path / "out"), "--force"]) == 1
    assert "no-such-compiler" in capsys.readouterr().err


def test_simulate_exits_2_for_usage_and_unusable_options(plant_fmus, controllers, tmp_path, capsys):
    with pytest.raises(SystemExit) as usage:
        dipc(["simulate", "--no-such-option"])
    assert usage.value.code == 2
    base = ["simulate", "--plant", str(plant_fmus["inverted", 2]), "--controller", str(controllers["LqrController"])]
    for options, message in ((["--out", str(tmp_path / "r.txt")], "suffix must be .csv or .parquet"),
                             (["--set", "plant.nothing=1"], "'nothing' does not exist"),
                             (["--disturbance", "plant.F:ramp:1:1"], "kind must be step or impulse"),
                             (["--stop", "1", "--step", "0.3"], "not a whole number of steps")):
        assert dipc([*base, *options]) == 2, options
        assert message in capsys.readouterr().err


def _probe_campaign(folder: Path, fmu: Path, behaviour: str, step_delay: float = 0.0) -> Path:
    return write_campaign(folder, fmu, f"""
[[scenarios]]
name = "probe"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 0.1
step_size = 0.01
parameters = {{ behaviour = {BEHAVIOURS[behaviour]}, step_delay = {step_delay} }}
""", time_limit=30.0)


@pytest.mark.parametrize("behaviour, status", [("none", 0), ("error", 1)])
def test_campaign_exits_0_when_every_scenario_passes_and_1_when_one_errors(faulty_fmu, tmp_path, behaviour, status):
    campaign = _probe_campaign(tmp_path, faulty_fmu, behaviour)
    assert dipc(["campaign", str(campaign), "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"]) == status
    assert (tmp_path / "out" / "summary.json").is_file()


def test_reference_exits_2_for_an_unusable_fmu_and_1_when_it_cannot_write(plant_fmus, tmp_path, capsys):
    not_an_fmu = tmp_path / "plain.fmu"
    not_an_fmu.write_text("no zip")
    assert dipc(["reference", str(not_an_fmu), "--out", str(tmp_path / "ref")]) == 2
    assert "plain.fmu: not a zip archive" in capsys.readouterr().err
    occupied = tmp_path / "occupied"
    occupied.write_text("a file where the folder should go")
    assert dipc(["reference", str(plant_fmus["gantry", 2]), "--out", str(occupied)]) == 1
    error = capsys.readouterr().err
    assert f"dipc reference: cannot write the reference result set into {occupied}" in error
    assert "internal error" not in error


def _children(pid: int) -> list[str]:
    return Path(f"/proc/{pid}/task/{pid}/children").read_text().split()


def _interrupted(argv: list[str], tmp_path: Path, isolated: bool, at_work: Path | None = None
                 ) -> subprocess.CompletedProcess:
    """Run ``dipc argv`` as a program, send it SIGINT (Ctrl-C) while it works, and return how it
    ended. A command that runs FMUs is interrupted once its isolated child runs (the handler is
    at work); the others once ``at_work`` exists (a file the command writes before its slow
    part), else after 2.5 s."""
    process = subprocess.Popen([sys.executable, "-m", "reports.cli", *argv], cwd=tmp_path, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               env={**os.environ, "PYTHONPATH": str(REPO)})
    if isolated:
        deadline = time.monotonic() + 30
        while not _children(process.pid) and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.2)  # into the handler's work
    elif at_work is not None:
        deadline = time.monotonic() + 60
        while not at_work.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
    else:
        time.sleep(2.5)
    assert process.poll() is None, f"dipc {argv[0]} ended before it could be interrupted"
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    return subprocess.CompletedProcess(argv, process.returncode, stdout, stderr)


@pytest.fixture(scope="module")
def results_directory(tmp_path_factory) -> Path:
    from test_reports import write_results_dir

    directory = tmp_path_factory.mktemp("results")
    write_results_dir(directory, failing_fmu=True)  # its PDF takes seconds to render
    return directory


@pytest.mark.parametrize("command", ["build", "simulate", "validate", "report", "campaign", "equiv", "reference"])
def test_ctrl_c_exits_130_without_a_traceback(command, plant_fmus, controllers, faulty_fmu, results_directory,
                                              tmp_path):
    argv = {
        "build": ["build", "--modelica", str(REPO / "modelica"), "--out", str(tmp_path / "fmus"), "--force"],
        "simulate": ["simulate", "--plant", str(faulty_fmu), "--controller", str(controllers["OpenLoopController"]),
                     "--allow-unconnected", "--set", f"plant.behaviour={BEHAVIOURS['hang']}",
                     "--stop", "0.1", "--step", "0.01"],
        "validate": ["validate", "--fmu", str(plant_fmus["inverted", 2]), "--out", str(tmp_path / "validate")],
        "report": ["report", str(results_directory)],
        "campaign": ["campaign", str(_probe_campaign(tmp_path, faulty_fmu, "none", step_delay=1.0)),
                     "--out", str(tmp_path / "campaign"), "--workers", "1", "--no-progress"],
        "equiv": ["equiv", str(GOLDEN), str(plant_fmus["inverted", 2]), "--junit", str(tmp_path / "j.xml")],
        "reference": ["reference", str(plant_fmus["inverted", 2]), "--out", str(tmp_path / "reference")],
    }[command]
    # The report writes its HTML before the PDF, which takes seconds: Ctrl-C lands in the PDF.
    at_work = results_directory / "report.html" if command == "report" else None
    if at_work is not None:
        at_work.unlink(missing_ok=True)
    ended = _interrupted(argv, tmp_path, isolated=command in ("simulate", "validate", "equiv", "reference"),
                         at_work=at_work)
    assert ended.returncode == 130, ended.stderr
    assert "interrupted" in ended.stderr and "Traceback" not in ended.stderr


@pytest.mark.parametrize("command", ["equiv", "reference"])
def test_equiv_and_reference_exit_2_for_an_fmu_that_is_no_plant(command, faulty_fmu, controllers, plant_fmus,
                                                                tmp_path, capsys):
    """A small non-pendulum FMU, and a controller FMU without Model Exchange, are unusable
    input for a comparison of plants (--scenarios dipc; by default they are compared as any
    model, tests/test_model_equivalence.py): a clear message, no traceback, exit 2."""
    for fmu, message in ((faulty_fmu, "theta1"), (controllers["LqrController"], "no Model Exchange interface")):
        argv = (["equiv", str(plant_fmus["inverted", 2]), str(fmu), "--junit", str(tmp_path / "j.xml")]
                if command == "equiv" else ["reference", str(fmu), "--out", str(tmp_path / "ref")])
        argv.append("--scenarios=dipc")
        assert dipc(argv) == 2
        error = capsys.readouterr().err
        assert f"dipc {command}: unusable input: " in error and message in error and "Traceback" not in error
        assert str(fmu) in error  # which FMU: for equiv, one of two
