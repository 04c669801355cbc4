"""Running campaigns: crash and hang isolation, resume after SIGKILL, Dask against the local pool.

The scenarios run the misbehaving C FMU of tests/faulty_fmu.py (fixture faulty_fmu). It
integrates ``dx/dt = -k x`` (x(0) = 1) with explicit Euler steps and misbehaves on
request: parameter ``behaviour`` 0 runs normally, 1 calls ``abort()`` in ``fmi2DoStep`` (the
worker process dies), 2 loops forever in ``fmi2DoStep`` (a hang). Parameter ``step_delay`` (s)
sleeps in every step, so a test can make a scenario last long enough to interrupt it.
"""
from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
import time
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import pytest

from validation.campaign import dask_pool, local_pool, storage
from validation.campaign.execution import execute_scenario
from validation.campaign.expansion import load_campaign
from validation.campaign.local_pool import WORKER_QUEUE_DEPTH, WorkerStartError
from validation.campaign.runner import run_campaign
from validation.campaign.storage import (LOG_FILE, RECORDS_FILE, SCENARIOS_FOLDER, _crash_report, _Stored, load_stored,
                                         store_outcome)
from validation.records import Verdict

DIPC = Path(sys.executable).parent / "dipc"


def write_campaign(folder: Path, fmu: Path, body: str, time_limit: float = 60.0,
                   trajectory_format: str = "csv") -> Path:
    """A campaign file on the probe FMU; ``body`` holds its [[scenarios]] groups."""
    path = folder / "probe.toml"
    path.write_text(f"""
[campaign]
name = "probe"
time_limit = {time_limit}
trajectory_format = "{trajectory_format}"

[plants.probe]
fmu = "{fmu}"

{body}
""")
    return path


#: Six scenarios: behaviour 0 (runs), 1 (aborts) and 2 (hangs), each with two decay rates.
CRASH_AND_HANG_SCENARIOS = """
[[scenarios]]
name = "probe"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 1.0
step_size = 0.01
parameters = { behaviour = [0, 1, 2], k = [1.0, 2.0] }
"""


def scenario_records(out_dir: Path, campaign) -> dict[str, list[dict]]:
    """Label -> stored records of every scenario."""
    return {s.label: load_stored(out_dir, s)["records"] for s in campaign.scenarios}


def test_crashing_and_hanging_scenarios_are_errors_and_the_rest_complete(faulty_fmu, tmp_path):
    # 3 s time limit: a normal scenario takes milliseconds once its worker is up (about 1 s).
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, CRASH_AND_HANG_SCENARIOS, time_limit=3.0))
    run = run_campaign(campaign, tmp_path / "out", workers=2, progress=False)
    assert run.failed and run.ran == 6
    for label, records in scenario_records(tmp_path / "out", campaign).items():
        behaviour = label.split("behaviour=")[1].split(",")[0]
        verdicts = [r["verdict"] for r in records]
        if behaviour == "1":
            assert verdicts == ["error"] and "SIGABRT" in records[0]["message"], records
        elif behaviour == "2":
            assert verdicts == ["error"] and "time limit of 3 s" in records[0]["message"], records
        else:
            assert verdicts == ["pass"], records
        assert all(r["scenario"] == label for r in records)


def session_processes(session: int) -> list[int]:
    """Live (not zombie) processes of a session, from /proc."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # ended meanwhile
        if int(fields[3]) == session and fields[0] != "Z":  # fields: state, ppid, pgrp, session
            found.append(int(stat.parent.name))
    return found


def test_the_scenario_a_worker_holds_behind_a_crash_or_a_hang_runs_elsewhere_and_passes(faulty_fmu, tmp_path):
    # One worker holds two scenarios at a time (WORKER_QUEUE_DEPTH): the crashing and the hanging
    # scenario each have a normal one queued behind them on the same worker.
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "crash"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 1.0
step_size = 0.01
parameters = { behaviour = [1, 0] }

[[scenarios]]
name = "hang"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 1.0
step_size = 0.01
parameters = { behaviour = [2, 0] }
""", time_limit=3.0))
    assert WORKER_QUEUE_DEPTH == 2
    assert [s.parameters["behaviour"] for s in campaign.scenarios] == [1, 0, 2, 0]
    run = run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    assert run.verdicts == {"error": 2, "pass": 2}
    messages = {label: records[0]["message"] for label, records in scenario_records(tmp_path / "out", campaign).items()}
    for scenario in campaign.scenarios:
        expected = {1: "SIGABRT", 2: "time limit of 3 s", 0: "ran to 1 s"}[scenario.parameters["behaviour"]]
        assert expected in messages[scenario.label], messages


def test_a_diverging_closed_loop_fails_with_the_time_it_diverged(faulty_fmu, tmp_path):
    # Euler on dx/dt = -k x with k = -1000 and h = 0.01: x_n = 11^n, the largest double is passed
    # between n = 296 (11^296 = 1.79e308 * e^-0.006) and n = 297: infinite at t = 2.97 s.
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "unstable"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 5.0
step_size = 0.01
parameters = { k = -1000.0 }
"""))
    run = run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    assert run.verdicts == {"fail": 1}
    [record] = load_stored(tmp_path / "out", campaign.scenarios[0])["records"]
    assert (record["element"], record["verdict"], record["measured"]) == ("finite", "fail", ["plant.x"])
    assert "diverged at t = 2.97 s" in record["message"], record


def test_a_worker_that_dies_after_storing_its_scenario_leaves_it_as_stored(faulty_fmu, tmp_path):
    # The window between a worker's records.json and its report: the stored verdict stands, and
    # only a scenario with nothing stored becomes an ERROR.
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, CRASH_AND_HANG_SCENARIOS))
    stored, unstored = [s for s in campaign.scenarios if s.parameters["behaviour"] == 0]
    store_outcome(tmp_path / "out", execute_scenario(stored), "csv")
    assert _crash_report(tmp_path / "out", stored, "worker", "died") == _Stored(stored.id, Verdict.PASS, logged=False)
    lost = _crash_report(tmp_path / "out", unstored, "worker", "the worker process died")
    assert lost.verdict is Verdict.ERROR and lost.records[0].message == "the worker process died"


def test_workers_that_die_while_starting_stop_the_campaign_and_blame_no_scenario(faulty_fmu, tmp_path, monkeypatch):
    # Forked from this process (not the fork server) so that the worker is this stand-in: a broken
    # installation, where every worker dies before it is ready.
    monkeypatch.setattr(local_pool, "_worker_context", lambda: multiprocessing.get_context("fork"))
    monkeypatch.setattr(local_pool, "_worker_main", lambda *arguments: os._exit(3))
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, CRASH_AND_HANG_SCENARIOS))
    with pytest.raises(WorkerStartError, match=r"3 worker processes in a row died while starting \(the worker "
                                               r"process exited with code 3\)"):
        run_campaign(campaign, tmp_path / "out", workers=2, progress=False)
    assert not list((tmp_path / "out" / SCENARIOS_FOLDER).glob(f"*/{RECORDS_FILE}"))


def test_a_scenario_held_behind_another_gets_its_whole_time_limit(faulty_fmu, tmp_path):
    # Two scenarios of 1.5 s each (15 steps sleeping 0.1 s) on one worker under a 2.5 s limit:
    # the second is handed over when the first starts, but its clock starts only when it does.
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "slow"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 0.15
step_size = 0.01
parameters = { step_delay = 0.1, k = [1.0, 2.0] }
""", time_limit=2.5))
    run = run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    assert run.verdicts == {"pass": 2}, scenario_records(tmp_path / "out", campaign)


def test_killed_campaign_resumes_and_runs_every_scenario_exactly_once(faulty_fmu, tmp_path):
    # 12 scenarios of 0.2 s (20 steps of 10 ms) on 2 workers: about 1.2 s of stepping after the
    # workers start, long enough to kill the command after some but not all have finished.
    file = write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "slow"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 0.2
step_size = 0.01
parameters = { step_delay = 0.01, k = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0] }
initial = { x = [1.0, 2.0] }
""")
    out = tmp_path / "out"
    scenarios = out / SCENARIOS_FOLDER
    command = [str(DIPC), "campaign", str(file), "--out", str(out), "--workers", "2", "--no-progress"]
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 60
    while len(list(scenarios.glob(f"*/{RECORDS_FILE}"))) < 3 and time.monotonic() < deadline:
        assert first.poll() is None, f"dipc campaign exited early: {first.stderr.read().decode()}"
        time.sleep(0.02)
    first.kill()  # SIGKILL to the command alone: its workers must not outlive it
    first.wait()
    deadline = time.monotonic() + 10
    while session_processes(first.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not session_processes(first.pid), "workers outlived the killed command"
    finished_first = {p.parent.name: p.stat().st_mtime_ns for p in scenarios.glob(f"*/{RECORDS_FILE}")}
    assert 3 <= len(finished_first) < 12, "the kill should land mid-way"
    assert not (out / "results.json").exists()

    second = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert second.returncode == 0, second.stdout + second.stderr
    assert f"resumed {len(finished_first)} already finished" in second.stdout
    campaign = load_campaign(file)
    done = Counter(line.split()[2] for line in (out / LOG_FILE).read_text().splitlines() if line.split()[1] == "done")
    assert done == Counter({s.id: 1 for s in campaign.scenarios})
    for scenario_id, mtime in finished_first.items():  # not rewritten by the second run
        assert (scenarios / scenario_id / RECORDS_FILE).stat().st_mtime_ns == mtime
    results = json.loads((out / "results.json").read_text())
    assert len(results["records"]) == 12 and len(results["closed_loop_runs"]) == 12
    for name in ("report.html", "report.pdf", "junit.xml", "summary.json"):
        assert (out / name).is_file(), name


@contextmanager
def _token_no_worker_sees(out_dir, results_token=dask_pool._results_token):
    """As dask_pool._results_token, but the token handed to the workers is not the file's:
    every worker then behaves as one on another machine, without the results directory."""
    with results_token(out_dir) as token:
        yield token[::-1]


@pytest.mark.parametrize("workers_see_the_results", [True, False], ids=["shared-directory", "remote-workers"])
def test_dask_cluster_gives_the_same_records_as_the_local_pool(faulty_fmu, tmp_path, monkeypatch,
                                                                workers_see_the_results):
    distributed = pytest.importorskip("distributed")
    if not workers_see_the_results:
        monkeypatch.setattr(dask_pool, "_results_token", _token_no_worker_sees)
    stored_here = []  # scenarios this (the campaign) process stores; Dask workers are other processes

    def counted_store(out_dir, outcome, trajectory_format, store=storage.store_outcome):
        stored_here.append(outcome.scenario.id)
        return store(out_dir, outcome, trajectory_format)
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "decay"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 1.0
step_size = 0.01
parameters = { k = [0.5, 1.0, 2.0] }
initial = { x = [1.0, -1.0] }
"""))
    run_campaign(campaign, tmp_path / "local", workers=2, progress=False)
    monkeypatch.setattr(storage, "store_outcome", counted_store)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run_campaign(campaign, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert len(stored_here) == (0 if workers_see_the_results else len(campaign.scenarios))
    local, dask = scenario_records(tmp_path / "local", campaign), scenario_records(tmp_path / "dask", campaign)
    assert local == dask and len(local) == 6
    for scenario in campaign.scenarios:  # the trajectories too, to the last bit
        files = load_stored(tmp_path / "local", scenario)["files"]
        assert files
        for relative in files.values():
            assert (tmp_path / "local" / relative).read_bytes() == (tmp_path / "dask" / relative).read_bytes()
    assert all(r["verdict"] == Verdict.PASS.value for records in local.values() for r in records)
    logged = Counter(line.split()[2] for line in (tmp_path / "dask" / LOG_FILE).read_text().splitlines())
    assert logged == Counter({s.id: 1 for s in campaign.scenarios})
    assert not (tmp_path / "dask" / dask_pool.RESULTS_TOKEN_FILE).exists()


def test_closed_loop_runs_are_stored_as_parquet_when_asked(faulty_fmu, tmp_path):
    import pandas as pd

    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "decay"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 1.0
step_size = 0.1
parameters = { k = 2.0 }
""", trajectory_format="parquet"))
    run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    stored = load_stored(tmp_path / "out", campaign.scenarios[0])
    assert stored["files"]["closed_loop"].endswith("closed_loop.parquet")
    frame = pd.read_parquet(tmp_path / "out" / stored["files"]["closed_loop"])
    assert frame["plant.x"].iloc[-1] == pytest.approx((1 - 0.1 * 2.0) ** 10, rel=1e-12)  # Euler: (1 - h k)^n
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert results["closed_loop_runs"] == {campaign.scenarios[0].label: stored["files"]["closed_loop"]}


def test_on_dask_a_crash_and_a_hang_are_errors_and_the_rest_complete(faulty_fmu, tmp_path):
    dask, distributed = pytest.importorskip("dask"), pytest.importorskip("distributed")
    # On Dask the limit counts from the task's start, worker start-up included (on a loaded 2-core
    # machine that can take seconds), so it is longer than the local pool's.
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, CRASH_AND_HANG_SCENARIOS, time_limit=10.0))
    # A worker is sent only as many tasks as it has threads (saturation 1, see run_dask), so a
    # crash takes down its own scenario alone; Dask retries it 3 times, then gives up.
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}), distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as cluster:
        run = run_campaign(campaign, tmp_path / "out", scheduler=cluster.scheduler_address, progress=False)
    assert run.failed and run.verdicts == {"pass": 2, "error": 4}, scenario_records(tmp_path / "out", campaign)
    for label, records in scenario_records(tmp_path / "out", campaign).items():
        behaviour = label.split("behaviour=")[1].split(",")[0]
        expected = {"0": "ran to 1 s", "1": "KilledWorker", "2": "exceeded the time limit of 10 s"}[behaviour]
        assert len(records) == 1 and expected in records[0]["message"], records


def test_on_a_dask_cluster_without_workers_the_campaign_stops_and_stores_nothing(faulty_fmu, tmp_path, monkeypatch):
    # A cluster whose workers are all gone (here: never started) must end the campaign with a
    # message, not wait forever; the scenarios it could not run stay unstored, to be resumed.
    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(dask_pool, "DASK_WORKERLESS_LIMIT", 1.0)
    campaign = load_campaign(write_campaign(tmp_path, faulty_fmu, CRASH_AND_HANG_SCENARIOS))
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address=None) as cluster:
        with pytest.raises(dask_pool.ClusterLostError, match=r"no worker for 1 s; 6 scenarios were not run"):
            run_campaign(campaign, tmp_path / "out", scheduler=cluster.scheduler_address, progress=False)
    assert all(load_stored(tmp_path / "out", scenario) is None for scenario in campaign.scenarios)


def test_ctrl_c_says_how_many_scenarios_are_stored_and_how_to_resume(faulty_fmu, tmp_path):
    """SIGINT to the command (as Ctrl-C sends it): exit 130 with the count of the scenarios
    stored on disk, which the same command then resumes from."""
    import signal

    file = write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "slow"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 0.2
step_size = 0.01
parameters = { step_delay = 0.01, k = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0] }
initial = { x = [1.0, 2.0] }
""")
    out = tmp_path / "out"
    command = [str(DIPC), "campaign", str(file), "--out", str(out), "--workers", "2", "--no-progress"]
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while len(list((out / SCENARIOS_FOLDER).glob(f"*/{RECORDS_FILE}"))) < 2 and time.monotonic() < deadline:
        assert first.poll() is None, f"dipc campaign exited early: {first.stderr.read()}"
        time.sleep(0.02)
    first.send_signal(signal.SIGINT)
    _, stderr = first.communicate(timeout=30)
    stored = len(list((out / SCENARIOS_FOLDER).glob(f"*/{RECORDS_FILE}")))
    assert first.returncode == 130, stderr
    assert f"interrupted: {stored}/12 scenarios stored; rerun the same command to resume" in stderr
    assert 2 <= stored < 12, "the interruption should land mid-way"


def test_a_resumed_progress_bar_counts_the_resumed_scenarios(faulty_fmu, tmp_path, capsys):
    def campaign_of(rates: str):
        return load_campaign(write_campaign(tmp_path, faulty_fmu, f"""
[[scenarios]]
name = "decay"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 0.1
step_size = 0.01
parameters = {{ k = {rates} }}
"""))
    run_campaign(campaign_of("[1.0, 2.0]"), tmp_path / "out", workers=1, progress=False)
    run = run_campaign(campaign_of("[1.0, 2.0, 3.0]"), tmp_path / "out", workers=1, progress=True)
    assert (run.ran, run.resumed) == (1, 2)
    final_bar = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    assert "3/3" in final_bar and "pass=3" in final_bar, final_bar


def test_closed_loop_runs_are_stored_as_parquet_by_default(faulty_fmu, tmp_path):
    path = tmp_path / "default_format.toml"
    path.write_text(write_campaign(tmp_path, faulty_fmu, """
[[scenarios]]
name = "decay"
checks = ["closed_loop"]
plants = ["probe"]
stop_time = 0.1
step_size = 0.1
""").read_text().replace('trajectory_format = "csv"\n', ""))
    campaign = load_campaign(path)
    assert campaign.trajectory_format == "parquet"
    run_campaign(campaign, tmp_path / "out", workers=1, progress=False)
    assert load_stored(tmp_path / "out", campaign.scenarios[0])["files"]["closed_loop"].endswith(".parquet")
