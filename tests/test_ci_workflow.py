"""The example CI gate for a user's own model (validation/ci/github-actions-user-model-gate.yml):
its own `dipc` steps, run as the workflow runs them, on the damped-oscillator package and the
reference result set committed for it (tests/data/reference/DampedOscillator)."""
import os
import shutil
import subprocess
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
WORKFLOW = REPO / "validation" / "ci" / "github-actions-user-model-gate.yml"
PACKAGE = REPO / "tests" / "data" / "modelica" / "Oscillator"
REFERENCE = REPO / "tests" / "data" / "reference" / "DampedOscillator"


def dipc_steps() -> list[str]:
    """The workflow's shell commands that run `dipc`, in order."""
    steps = yaml.safe_load(WORKFLOW.read_text())["jobs"]["gate"]["steps"]
    return [step["run"] for step in steps if "dipc" in step.get("run", "")]


def run_gate(package: Path, work: Path) -> list[subprocess.CompletedProcess]:
    """The workflow's dipc steps in ``work`` (its .venv linked to the suite's), stopping at the first
    that fails, as a job does."""
    (work / ".venv").symlink_to(REPO / ".venv")
    env = {**os.environ, "MODEL_PACKAGE": str(package), "MODEL": "DampedOscillator", "REFERENCE": str(REFERENCE)}
    results = []
    for command in dipc_steps():
        results.append(subprocess.run(["bash", "-c", command], cwd=work, env=env, capture_output=True, text=True))
        if results[-1].returncode != 0:
            break
    return results


def test_the_workflow_builds_compares_and_passes_on_the_committed_reference(tmp_path):
    assert [command.split()[1] for command in dipc_steps()] == ["build", "--time-limit"]
    results = run_gate(PACKAGE, tmp_path)
    assert [r.returncode for r in results] == [0, 0], [r.stdout + r.stderr for r in results]
    assert results[1].stdout.startswith("EQUIVALENT")
    assert (tmp_path / "out" / "equiv" / "junit.xml").is_file()


def test_the_workflow_fails_naming_the_signal_a_changed_model_differs_in(tmp_path):
    """A spring that stiffens with the displacement (a cubic term) changes every signal of the
    motion; the interface stays the same."""
    package = tmp_path / "package"
    shutil.copytree(PACKAGE, package)
    model = package / "DampedOscillator.mo"
    model.write_text(model.read_text().replace("springForce = -stiffness*position;",
                                               "springForce = -stiffness*position - position^3;"))
    work = tmp_path / "work"
    work.mkdir()
    results = run_gate(package, work)
    assert [r.returncode for r in results] == [0, 1], [r.stdout + r.stderr for r in results]
    output = results[1].stdout
    assert output.startswith("NOT EQUIVALENT") and "interface:" not in output
    assert "] springForce: max |B - A|" in output and "leaves the tube at t = 0 s" in output
    assert (work / "out" / "equiv" / "plots").is_dir() and any((work / "out" / "equiv" / "plots").iterdir())
