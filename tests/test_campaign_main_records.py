"""The campaign stage gives the records and files it gave before it was split into a package.

tests/data/campaign_records_main_e49849a.json holds what the campaign code of commit e49849a
(the last one before the split) stored for :data:`REFERENCE_CAMPAIGN` on the test FMUs: each
scenario's label, definition, records and trajectory files (as sha256 of their bytes), and the
aggregate results.json, less what differs from run to run by design (timings, finishing time,
provenance, the worker's pid). It was written by ``python tests/test_campaign_main_records.py``
run on that commit, on this machine's build of the test FMUs.

Scenario ids hash the FMUs' content, so they are compared through their definition: the id of
each scenario now must be the hash of the definition stored then, with the FMU hashes of this
build put in. When this build's FMUs are byte for byte those of the reference (the same
compiler, as on the project's machines), records and trajectory files must be identical;
otherwise the numbers may differ in their last digits (another compiler's rounding), and are
compared to 1e-9 relative (far above rounding, far below any change of behaviour). Records name
FMUs by absolute path (the reference's are where it was written), so FMU paths are compared from
their FMI version's folder on; the force metrics redefined since (issue 22) are left out where
the applied and the commanded force differ.
"""
from __future__ import annotations

import hashlib
import json
import re
import sys
from pathlib import Path

import pytest

REFERENCE = Path(__file__).parent / "data" / "campaign_records_main_e49849a.json"

#: The demo's kinds of scenario, short: truth checks on both configurations, the closed loop with
#: a disturbance, a sweep (cross product of two axes), a case list and a step-size study.
REFERENCE_CAMPAIGN = """
[campaign]
name = "reference"
fmu_directory = "{fmus}"
trajectory_format = "csv"

[plants.inverted]
fmu = "fmi2/InvertedDoublePendulum.fmu"
configuration = "inverted"

[plants.gantry]
fmu = "fmi2/GantryDoublePendulum.fmu"
configuration = "gantry"

[controllers.lqr]
fmu = "controllers/LqrController.fmu"

[tolerances]
closed_loop = 1e-2

[[scenarios]]
name = "truth"
checks = ["trajectory", "eigenvalues", "energy", "symmetry"]
plants = ["inverted", "gantry"]
stop_time = 1.0
step_size = 0.01
[[scenarios.cases]]
name = "small_angles"
initial = { theta1 = 0.1, theta2 = -0.05 }
[[scenarios.cases]]
parameters = { m1 = 2.0, l2 = 1.3 }
initial = { theta1 = 0.3 }

[[scenarios]]
name = "upright"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 2.0
step_size = 1e-3
initial = { theta1 = 0.1 }
disturbances = [{ target = "plant.F", kind = "impulse", time = 0.5, magnitude = 0.2 }]

[[scenarios]]
name = "sweep"
checks = ["closed_loop"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 1.0
step_size = 1e-2
order = ["gauss-seidel", "jacobi"]
parameters = { m3 = [0.8, 1.2] }
initial = { theta1 = [0.05, 0.2] }
saturations = [{ target = "plant.F", lower = -20.0, upper = 20.0 }]

[[scenarios]]
name = "coupling"
checks = ["step_size_study"]
plants = ["inverted"]
controllers = ["lqr"]
stop_time = 1.0
steps = [2e-3, 1e-2]
initial = { theta1 = 0.1 }
"""

#: Keys of a stored scenario (records.json) that differ from run to run by design.
VOLATILE_SCENARIO_KEYS = ("timings", "finished")
#: Keys of results.json that differ from run to run (tool versions, date, command line, paths).
VOLATILE_RESULTS_KEYS = ("provenance", "campaign_file")


def reference_fmu_folder(plant_fmus, controllers, folder: Path) -> Path:
    """A folder laid out like `dipc build` output (fmi2/ and controllers/) of the test FMUs."""
    plant_dir = plant_fmus[("inverted", 2)].parent.parent
    folder.mkdir(exist_ok=True)
    (folder / "fmi2").symlink_to(plant_dir / "fmi2")
    (folder / "controllers").symlink_to(controllers["LqrController"].parent)
    return folder


def fmu_hashes(fmu_folder: Path) -> dict[str, str]:
    """Campaign FMU name -> sha256 of the file."""
    files = {"inverted": "fmi2/InvertedDoublePendulum.fmu", "gantry": "fmi2/GantryDoublePendulum.fmu",
             "lqr": "controllers/LqrController.fmu"}
    return {name: hashlib.sha256((fmu_folder / path).read_bytes()).hexdigest() for name, path in files.items()}


def snapshot(out_dir: Path, fmu_folder: Path) -> dict:
    """What a campaign run stored in ``out_dir``, read from its files, less the volatile parts."""
    scenarios = {}
    for records_file in sorted((out_dir / "scenarios").glob("*/records.json")):
        stored = json.loads(records_file.read_text())
        for key in VOLATILE_SCENARIO_KEYS:
            stored.pop(key)
        stored["file_sha256"] = {name: hashlib.sha256((out_dir / relative).read_bytes()).hexdigest()
                                 for name, relative in stored["files"].items()}
        scenarios[stored["label"]] = stored
    results = json.loads((out_dir / "results.json").read_text())
    for key in VOLATILE_RESULTS_KEYS:
        results.pop(key)
    return {"fmu_sha256": fmu_hashes(fmu_folder), "scenarios": scenarios, "results": results}


def run_reference_campaign(folder: Path, fmu_folder: Path) -> dict:
    """Load and run :data:`REFERENCE_CAMPAIGN` in ``folder`` on two workers; its snapshot."""
    from validation.campaign.expansion import load_campaign
    from validation.campaign.runner import run_campaign

    path = folder / "reference.toml"
    path.write_text(REFERENCE_CAMPAIGN.replace("{fmus}", str(fmu_folder)))
    run_campaign(load_campaign(path), folder / "out", workers=2, progress=False)
    return snapshot(folder / "out", fmu_folder)


def _without_fmu_hashes(value):
    """``value`` with every FMU content hash and scenario id blanked (they follow this build's FMUs)."""
    if isinstance(value, dict):
        return {k: ("<hash>" if k in ("sha256", "scenario_id", "id") and isinstance(v, str)
                    else _fmu_in_its_folder(v) if k == "fmu" and isinstance(v, str) else _without_fmu_hashes(v))
                for k, v in value.items()}
    if isinstance(value, list):
        return [_without_fmu_hashes(v) for v in value]
    if isinstance(value, str):  # a stored file's folder is named by the scenario id
        return re.sub(r"scenarios/[0-9a-f]{16}/", "scenarios/<id>/", value)
    return value


def _fmu_in_its_folder(path: str) -> str:
    """An FMU's path from its FMI version's folder on (``fmi2/Plant.fmu``): records name the FMU
    by its absolute path, which is where the build that wrote them was."""
    return "/".join(Path(path).parts[-2:])


def _scenario_id(definition: dict) -> str:
    """The id rule of the reference commit: 16 hex digits of the sha256 of the canonical JSON."""
    canonical = json.dumps(definition, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def _with_fmu_hashes(definition: dict, hashes: dict[str, str]) -> dict:
    """The reference definition with this build's FMU hashes."""
    return {**definition, **{role: {**definition[role], "sha256": hashes[definition[role]["name"]]}
                             for role in ("plant", "controller") if definition[role]}}


def test_the_campaign_stores_what_main_stored(plant_fmus, controllers, tmp_path):
    reference = json.loads(REFERENCE.read_text())
    now = run_reference_campaign(tmp_path, reference_fmu_folder(plant_fmus, controllers, tmp_path / "fmus"))
    assert sorted(now["scenarios"]) == sorted(reference["scenarios"])
    for label, then in reference["scenarios"].items():
        stored = now["scenarios"][label]
        assert stored["id"] == _scenario_id(_with_fmu_hashes(then["definition"], now["fmu_sha256"])), label
    same_build = now["fmu_sha256"] == reference["fmu_sha256"]
    disturbed = {label for label, then in reference["scenarios"].items()
                 if any(then["definition"].get(key) for key in ("disturbances", "saturations", "noise"))}
    for side in (now, reference):
        _without_redefined_force_metrics(side, disturbed)
    now, reference = (_without_fmu_hashes({k: v for k, v in side.items() if k != "fmu_sha256"})
                      for side in (now, reference))
    if same_build:
        assert now == reference
        return
    for stored in [*now["scenarios"].values(), *reference["scenarios"].values()]:
        # trajectories hold the FMU's numbers: another build, other last digits, other bytes
        stored["file_sha256"] = sorted(stored["file_sha256"])
    _assert_close(now, reference, "")


#: Metrics redefined since the reference (issue 22): of the controller's command, no longer of the
#: force applied to the plant; the two differ only where a disturbance, a saturation or noise
#: modifies that force.
REDEFINED_FORCE_METRICS = ("peak_force", "force_integral")


def _without_redefined_force_metrics(snapshot_: dict, disturbed: set[str]) -> None:
    """Drop the redefined force metrics of the ``disturbed`` scenarios (a disturbance, saturation
    or noise between command and plant), in place; elsewhere both
    definitions give the same numbers and stay compared."""
    for label in disturbed:
        metric_sets = [snapshot_["scenarios"][label]["metrics"]]
        metric_sets += [entry["metrics"] for entry in snapshot_["results"]["scenarios"] if entry["label"] == label]
        for metrics in metric_sets:
            for name in REDEFINED_FORCE_METRICS:
                metrics.pop(name, None)


def _assert_close(now, then, where: str) -> None:
    """Equal structure and strings; floats to 1e-9 relative (see the module docstring)."""
    if isinstance(then, float) and isinstance(now, float):
        assert now == pytest.approx(then, rel=1e-9, abs=1e-12), where
    elif isinstance(then, dict) and isinstance(now, dict):
        assert sorted(now) == sorted(then), where
        for key in then:
            _assert_close(now[key], then[key], f"{where}.{key}")
    elif isinstance(then, list) and isinstance(now, list):
        assert len(now) == len(then), where
        for index, (a, b) in enumerate(zip(now, then)):
            _assert_close(a, b, f"{where}[{index}]")
    elif not isinstance(then, str) or not isinstance(now, str) or then != now:
        assert now == then, where


if __name__ == "__main__":  # regenerate the reference: run on the commit it names, from the repository root
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from cosim.controllers import build_controllers
    from fmu.build import build_package

    sys.path.insert(0, str(Path(__file__).parent))
    from conftest import TEST_FMU_DIR

    configuration_of = {"DIPC.InvertedDoublePendulum": "inverted", "DIPC.GantryDoublePendulum": "gantry"}
    built = build_package(Path(__file__).resolve().parents[1] / "modelica", TEST_FMU_DIR)
    plants = {(configuration_of[b.model_name], b.fmi_version): b.path for b in built}
    plant_dir = plants[("inverted", 2)].parent.parent
    controller_paths = {p.stem: p for p in build_controllers(plant_dir, plant_dir.parent / "test-cosim")}
    with tempfile.TemporaryDirectory() as temporary:
        fmus = reference_fmu_folder(plants, controller_paths, Path(temporary) / "fmus")
        REFERENCE.write_text(json.dumps(run_reference_campaign(Path(temporary), fmus), indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE}")
