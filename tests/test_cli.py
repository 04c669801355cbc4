"""The ``dipc`` command as a whole: what each command loads at start-up, internal errors
reported in one line with a log, help texts without markup, an unreachable scheduler."""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reports.cli import build_parser, main as dipc

REPO = Path(__file__).resolve().parents[1]
#: Libraries only the compiler (pymoca, CasADi) and the truth (sympy) need.
HEAVY = ("sympy", "pymoca", "casadi")

#: Runs ``dipc`` with argv, the handler in this process (not the isolated child, whose imports
#: the parent never sees), then prints the heavy libraries that were loaded, as JSON.
LOADED_MODULES_SCRIPT = """
import json, sys
import reports.isolation as isolation
isolation.run_isolated = lambda command, handler, args, time_limit=None: handler(args)
from reports.cli import main
try:
    status = main(sys.argv[1:])
except SystemExit as exit:
    status = exit.code
print(json.dumps({"status": status, "loaded": sorted(m for m in sys.modules if m.split(".")[0] in %r)}))
""" % (HEAVY,)


def _loaded_by(*argv: str) -> dict:
    run = subprocess.run([sys.executable, "-c", LOADED_MODULES_SCRIPT, *argv], cwd=REPO, capture_output=True,
                         text=True, timeout=120, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], *([command, "--help"] for command in
                                                  ("build", "simulate", "validate", "report", "campaign", "equiv",
                                                   "reference"))])
def test_help_loads_neither_the_compiler_nor_the_truth(argv):
    outcome = _loaded_by(*argv)
    assert outcome == {"status": 0, "loaded": []}


def test_simulate_loads_neither_the_compiler_nor_the_truth(plant_fmus, controllers, tmp_path):
    outcome = _loaded_by("simulate", "--plant", str(plant_fmus["inverted", 2]),
                         "--controller", str(controllers["LqrController"]), "--set", "plant.theta1=0.05",
                         "--stop", "0.1", "--out", str(tmp_path / "run.csv"))
    assert outcome == {"status": 0, "loaded": []}
    assert (tmp_path / "run.csv").is_file()


def _help_texts(parser) -> dict[str, str]:
    texts = {"dipc": parser.format_help()}
    subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    texts.update({name: sub.format_help() for name, sub in subparsers.choices.items()})
    return texts


def test_help_texts_have_no_markup_and_every_option_has_help():
    for command, text in _help_texts(build_parser()).items():
        assert "``" not in text, command
    parser = build_parser()
    subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for command, subparser in subparsers.choices.items():
        for action in subparser._actions:
            assert action.help, f"dipc {command} {action.option_strings or action.dest} has no help"


def test_an_internal_error_prints_one_line_and_keeps_the_traceback_in_a_log(tmp_path, monkeypatch, capsys):
    import reports.render

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug of the suite")

    monkeypatch.setattr(reports.render, "build_report", broken)
    monkeypatch.setenv("DIPC_LOG_DIR", str(tmp_path / "logs"))
    assert dipc(["report", str(tmp_path)]) == 1
    error = capsys.readouterr().err
    assert "Traceback" not in error and len(error.strip().splitlines()) == 1
    assert "dipc report: internal error (ZeroDivisionError: a bug of the suite); the traceback is in " in error
    log = Path(error.split("the traceback is in ")[1].split(";")[0])
    assert log.parent == tmp_path / "logs"
    assert "Traceback" in log.read_text() and "ZeroDivisionError: a bug of the suite" in log.read_text()


def test_an_internal_error_in_an_isolated_command_is_reported_the_same_way(tmp_path, monkeypatch, capsys):
    import validation.equivalence

    def broken(*args, **kwargs):
        raise KeyError("oops")

    monkeypatch.setattr(validation.equivalence, "load_side", broken)
    monkeypatch.setenv("DIPC_LOG_DIR", str(tmp_path / "logs"))
    assert dipc(["equiv", str(tmp_path), str(tmp_path)]) == 1
    error = capsys.readouterr().err
    assert "Traceback" not in error and "dipc equiv: internal error (KeyError: 'oops')" in error
    assert "KeyError" in next((tmp_path / "logs").iterdir()).read_text()


def test_an_unreachable_scheduler_is_a_clear_message_within_seconds(plant_fmus, tmp_path, capsys):
    # A campaign of the test's own: the shipped ones read `dipc build`'s output, which a fresh
    # clone does not have.
    campaign = tmp_path / "free.toml"
    campaign.write_text(f"""
[campaign]
name = "free"

[plants.inverted]
fmu = "{plant_fmus[("inverted", 2)]}"

[[scenarios]]
name = "free"
checks = ["closed_loop"]
plants = ["inverted"]
stop_time = 1.0
step_size = 0.01
""")
    with socket.socket() as probe:  # a port nothing listens on: bound, never listening
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
        started = time.monotonic()
        status = dipc(["campaign", str(campaign), "--out", str(tmp_path / "out"), "--scheduler", address,
                       "--no-progress"])
    assert status == 2
    assert time.monotonic() - started < 10
    error = capsys.readouterr().err
    assert f"cannot reach the Dask scheduler at {address}" in error and "Traceback" not in error
    assert not (tmp_path / "out" / "results.json").exists()


def test_a_malformed_scheduler_address_is_refused():
    from reports.campaign_command import scheduler_problem

    assert "expected tcp://HOST:PORT" in scheduler_problem("tcp://host-without-port")


def test_a_mistyped_option_is_named_with_the_subcommands_closest_option(capsys):
    with pytest.raises(SystemExit) as usage:
        dipc(["simulate", "--plnt", "plant.fmu", "--controller", "c.fmu"])
    assert usage.value.code == 2
    error = capsys.readouterr().err
    assert "dipc simulate: error: unknown option --plnt (did you mean --plant?); unexpected arguments: plant.fmu" in error
    assert error.startswith("usage: dipc simulate ")  # the subcommand's usage, not the top level's
    with pytest.raises(SystemExit):
        dipc(["report", "results", "--zzzzzz=1"])
    assert "dipc report: error: unknown option --zzzzzz\n" in capsys.readouterr().err  # nothing close: no guess
