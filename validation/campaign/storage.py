"""Storing scenario outcomes in a campaign's results directory, and what resumption reads.

Layout of a campaign's results directory::

    DIR/scenarios/<id>/records.json               written last, atomically: the scenario is done
    DIR/scenarios/<id>/trajectory__<label>.csv    truth checks: signals with their tubes
    DIR/scenarios/<id>/closed_loop.csv            co-simulated signals (or .parquet)
    DIR/campaign.log                              one line per finished scenario ("done <id> ...")
    DIR/results.json                              the aggregate (validation.campaign.aggregation)

A scenario whose ``records.json`` exists is not run again, so a campaign interrupted at any
point resumes where it stopped.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

from fmu.files import FILE_MODE, write_atomically
from validation.records import Verdict
from validation.campaign.definition import CampaignScenario
from validation.campaign.outcome import ScenarioOutcome, error_outcome


SCENARIOS_FOLDER = "scenarios"
RECORDS_FILE = "records.json"
LOG_FILE = "campaign.log"


#: Told of each scenario as soon as its ``records.json`` is written (progress bar, log).
StoredCallback = Callable[["CampaignScenario", "Verdict"], None]


def scenario_folder(out_dir: Path, scenario: CampaignScenario) -> Path:
    """Where a scenario's files go."""
    return Path(out_dir) / SCENARIOS_FOLDER / scenario.id


def _file_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_=." else "_" for c in name)


def store_outcome(out_dir: Path, outcome: ScenarioOutcome, trajectory_format: str) -> Path:
    """Write a scenario's frames, then its ``records.json`` (the done marker); return the
    path of the latter. :func:`log_stored` adds its line to ``campaign.log`` after it.

    Workers store their own scenarios (a local worker always, a Dask worker when it sees the
    results directory), so neither the frames (megabytes for a 10 s run at 1 ms) nor the
    records pass to the campaign process; that process stores what a Dask worker sends back and
    the ERROR outcome of a worker that crashed or hung. Every file is written to a temporary
    name and renamed, so a kill at any point leaves either no ``records.json`` (the scenario
    reruns) or a complete one.
    """
    folder = scenario_folder(out_dir, outcome.scenario)
    folder.mkdir(parents=True, exist_ok=True)
    started, files = time.perf_counter(), {}
    for name, (file_format, content) in outcome.encode(trajectory_format).encoded.items():
        path = folder / f"{_file_name(name.replace(':', '__'))}.{file_format}"
        write_atomically(path, content)
        files[name] = path.relative_to(out_dir).as_posix()
    outcome.encoded = {}
    outcome.timings["store"] = time.perf_counter() - started
    records_path = folder / RECORDS_FILE
    _write_json(records_path, {
        "id": outcome.scenario.id, "label": outcome.scenario.label, "verdict": outcome.verdict.value,
        "definition": outcome.scenario.definition(),
        "records": [r.to_json() for r in outcome.records], "files": files,
        "eigenvalues": outcome.eigenvalues, "step_size_study": outcome.step_size_study,
        "metrics": outcome.metrics, "timings": outcome.timings, "finished": datetime.now(timezone.utc).isoformat(timespec="seconds")})
    return records_path


def log_stored(out_dir: Path, scenario: CampaignScenario, verdict: Verdict) -> None:
    """Append the line of a stored scenario to ``campaign.log``, by local processes only.

    One write to a file opened for appending: the kernel moves to the end and writes under the
    file's lock, so lines that local workers append at the same time never mix (a network file
    system gives no such promise, so the lines of Dask workers are written by the campaign
    process).
    """
    line = (f"{datetime.now(timezone.utc).isoformat(timespec='seconds')} done {scenario.id} "
            f"{verdict.value} {scenario.label}\n")
    log = os.open(Path(out_dir) / LOG_FILE, os.O_WRONLY | os.O_APPEND | os.O_CREAT, FILE_MODE)
    try:
        os.write(log, line.encode("utf-8"))
    finally:
        os.close(log)


def _write_json(path: Path, data: dict) -> None:
    # Compact: with an indent the json module encodes in Python, ten times slower than its C
    # encoder, which cost the campaign process 6 ms per scenario (a tenth of a core at 2 workers).
    write_atomically(path, json.dumps(data))


def is_stored(out_dir: Path, scenario: CampaignScenario) -> bool:
    """Whether the scenario has finished: its ``records.json`` exists (see :func:`store_outcome`)."""
    return (scenario_folder(out_dir, scenario) / RECORDS_FILE).is_file()


def load_stored(out_dir: Path, scenario: CampaignScenario) -> dict | None:
    """The stored ``records.json`` of a finished scenario, or None when it has not finished."""
    path = scenario_folder(out_dir, scenario) / RECORDS_FILE
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


@dataclass(frozen=True)
class _Stored:
    """A worker's report: it has stored scenario ``scenario_id`` with ``verdict``, and written
    its log line when ``logged``."""

    scenario_id: str
    verdict: Verdict
    logged: bool = True


def _crash_report(out_dir: Path, scenario: CampaignScenario, element: str, message: str) -> "_Stored | ScenarioOutcome":
    """What a worker that died or hung running ``scenario`` leaves: the scenario as it stored it,
    when it died after that but before reporting it, else an ERROR outcome to store."""
    stored = load_stored(out_dir, scenario)
    if stored is not None:
        return _Stored(scenario.id, Verdict(stored["verdict"]), logged=False)
    return error_outcome(scenario, message, element)


def _take_report(out_dir: Path, scenario: CampaignScenario, report: "_Stored | ScenarioOutcome",
                 trajectory_format: str, on_stored: StoredCallback) -> None:
    """Pass a stored scenario on to ``on_stored``, storing it first when it is an outcome and
    logging it when its worker did not."""
    if isinstance(report, ScenarioOutcome):
        store_outcome(out_dir, report, trajectory_format)
    if isinstance(report, ScenarioOutcome) or not report.logged:
        log_stored(out_dir, scenario, report.verdict)
    on_stored(scenario, report.verdict)
