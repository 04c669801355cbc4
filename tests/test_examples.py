"""examples/own_controller: the how-to's controller FMU is built with pythonfmu, swapped into
``dipc simulate`` and run in a campaign, as its README says."""
from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from reports.cli import main as dipc

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "own_controller"
STATES = ("x", "theta1", "theta2", "v", "omega1", "omega2")


def _design_module():
    spec = importlib.util.spec_from_file_location("design_gain", EXAMPLE / "design_gain.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def own_controller(tmp_path_factory) -> Path:
    """The example's FMU, built as its README says (pythonfmu in a child process)."""
    folder = tmp_path_factory.mktemp("own-controller")
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(EXAMPLE / "state_feedback.py"),
                    "-d", str(folder)], check=True, cwd=folder, capture_output=True)
    return folder / "StateFeedback.fmu"


@pytest.fixture(scope="module")
def gain(plant_fmus) -> dict[str, float]:
    return _design_module().lqr_gain(str(plant_fmus["inverted", 2]))


def test_the_designed_gain_stabilises_the_upright_linearisation(plant_fmus, gain, upright):
    a, b = upright  # the suite's own reading of the plant's linearisation (tests/design.py)
    k = np.array([[gain[f"k_{s}"] for s in STATES]])
    assert np.linalg.eigvals(a - b @ k).real.max() < 0


def test_the_campaign_carries_the_designed_gain(gain):
    text = (EXAMPLE / "campaign.toml").read_text()
    written = {name: float(value) for name, value in re.findall(r"(k_\w+) = ([-\d.e]+)", text)}
    assert written.keys() == gain.keys()
    for name, value in gain.items():  # the same Riccati solve on the same linearisation
        assert written[name] == pytest.approx(value, rel=1e-9)


def test_swapped_into_dipc_simulate_it_settles_as_the_suites_lqr_does(own_controller, plant_fmus, controllers, gain,
                                                                       tmp_path, capsys):
    plant = str(plant_fmus["inverted", 2])
    settings = [option for name, value in gain.items() for option in ("--set", f"controller.{name}={value!r}")]
    assert dipc(["simulate", "--plant", plant, "--controller", str(own_controller), "--set", "plant.theta1=0.1",
                 *settings, "--out", str(tmp_path / "own.csv")]) == 0
    assert "settled: yes" in capsys.readouterr().out
    assert dipc(["simulate", "--plant", plant, "--controller", str(controllers["LqrController"]),
                 "--set", "plant.theta1=0.1", "--out", str(tmp_path / "suite.csv")]) == 0
    own, suite = pd.read_csv(tmp_path / "own.csv"), pd.read_csv(tmp_path / "suite.csv")
    # The same LQR design (weights, Riccati solve) in both FMUs: the gains agree to ~1e-12
    # relative, so do the trajectories, far inside 1e-9.
    for state in STATES:
        np.testing.assert_allclose(own[f"plant.{state}"], suite[f"plant.{state}"], rtol=0, atol=1e-9)


def test_it_runs_in_the_example_campaign(own_controller, plant_fmus, controllers, tmp_path):
    fmus = tmp_path / "fmus"
    (fmus / "fmi2").mkdir(parents=True)
    (fmus / "controllers").mkdir()
    shutil.copy(plant_fmus["inverted", 2], fmus / "fmi2")
    shutil.copy(own_controller, fmus / "controllers")
    shutil.copy(controllers["LqrController"], fmus / "controllers")
    text = (EXAMPLE / "campaign.toml").read_text()
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(text.replace('fmu_directory = "../../build/fmus"', f'fmu_directory = "{fmus}"'))
    assert campaign.read_text() != text
    assert dipc(["campaign", str(campaign), "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"]) == 0
    records = json.loads((tmp_path / "out" / "results.json").read_text())["records"]
    mine = [r for r in records if "/mine/" in r["scenario"]]
    # both initial angles, every state settled at the set-point
    assert {r["scenario"] for r in mine} == {"upright/inverted/mine/theta1=0.1", "upright/inverted/mine/theta1=-0.2"}
    assert {r["element"] for r in mine} >= set(STATES) and all(r["verdict"] == "pass" for r in mine)
