"""Commands that run FMUs run in a child process (reports.isolation): a crashing or hanging FMU
ends the child, and the command reports it with a clear message and exit status 1."""
from __future__ import annotations

import time

import pytest

from faulty_fmu import BEHAVIOURS
from reports.cli import main as dipc


def _simulate(faulty_fmu, controllers, tmp_path, behaviour: str, *options: str) -> list[str]:
    return [*options, "simulate", "--plant", str(faulty_fmu), "--controller", str(controllers["OpenLoopController"]),
            "--allow-unconnected", "--set", f"plant.behaviour={BEHAVIOURS[behaviour]}",
            "--set", "plant.fault_time=0.05",
            "--stop", "0.1", "--step", "0.01", "--out", str(tmp_path / "result.csv")]


def test_a_crashing_fmu_ends_the_child_not_the_command(faulty_fmu, controllers, tmp_path, capsys):
    assert dipc(_simulate(faulty_fmu, controllers, tmp_path, "abort")) == 1
    assert "dipc simulate: the command's process died from signal SIGABRT" in capsys.readouterr().err
    assert not (tmp_path / "result.csv").exists()


def test_a_hanging_fmu_is_stopped_at_the_time_limit(faulty_fmu, controllers, tmp_path, capsys):
    started = time.monotonic()
    assert dipc(_simulate(faulty_fmu, controllers, tmp_path, "hang", "--time-limit", "2")) == 1
    # the limit plus the child's start-up and the kill: far below a hang
    assert time.monotonic() - started < 30
    assert "dipc simulate: exceeded the time limit of 2 s and was stopped" in capsys.readouterr().err
    assert not (tmp_path / "result.csv").exists()


def test_the_childs_output_and_status_reach_the_command(faulty_fmu, controllers, tmp_path, capsys):
    assert dipc(_simulate(faulty_fmu, controllers, tmp_path, "none")) == 0
    assert f"result: {tmp_path / 'result.csv'} (11 rows" in capsys.readouterr().out
    assert dipc(_simulate(faulty_fmu, controllers, tmp_path, "error")) == 1
    assert "dipc simulate: FaultyProbe.fmu: fmi2DoStep returned status 3 at t = 0.05 s" in capsys.readouterr().err


def test_the_time_limit_must_be_positive(capsys):
    with pytest.raises(SystemExit):
        dipc(["--time-limit", "0", "simulate"])
    assert "--time-limit must be positive" in capsys.readouterr().err


def test_the_time_limit_applies_only_to_commands_that_run_fmus(tmp_path, capsys):
    with pytest.raises(SystemExit):
        dipc(["--time-limit", "5", "report", str(tmp_path)])
    assert "--time-limit applies to the commands that run FMUs, not to report" in capsys.readouterr().err
