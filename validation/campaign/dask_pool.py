"""Running scenarios on a Dask cluster.

The FMUs are shipped to the workers as bytes and written into a temporary folder of each worker,
which also holds everything the scenario extracts. A worker that sees the campaign's results
directory stores its scenarios there itself; the outcomes of the others come back to the
campaign process, which stores them.
"""
from __future__ import annotations

import secrets
import tempfile
import threading
import time
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

from fmu.files import write_atomically
from validation.campaign.definition import CampaignScenario
from validation.campaign.outcome import ScenarioOutcome, error_outcome
from validation.campaign.execution import execute_scenario
from validation.campaign.storage import StoredCallback, _Stored, _crash_report, _take_report, store_outcome


#: Written by a Dask campaign into its results directory: a worker that reads the campaign's
#: token there shares the directory and stores its scenarios itself.
RESULTS_TOKEN_FILE = ".dipc-results-token"


#: Seconds the client waits for a restarted Dask worker (one that ran a hung scenario).
DASK_RESTART_TIMEOUT = 30.0


#: Seconds a Dask cluster may have no worker at all (nannies restarting crashed ones take a few)
#: before the campaign stops instead of waiting forever for scenarios nothing can run.
DASK_WORKERLESS_LIMIT = 120.0


#: Seconds between checks for finished scenarios, and for the cluster's workers while none finish.
DASK_POLL_INTERVAL = 0.05


DASK_WORKER_CHECK_INTERVAL = 1.0


class ClusterLostError(RuntimeError):
    """The Dask cluster has had no worker for :data:`DASK_WORKERLESS_LIMIT` seconds; the
    scenarios it did not run are not stored, so running the campaign again resumes them."""


#: Per Dask worker process: its temporary folder, where shipped FMUs are written once.
_DASK_WORKER_FOLDER: dict[str, str] = {}


_DASK_WORKER_LOCK = threading.Lock()


def _fmu_bytes(content: bytes) -> bytes:
    """The FMU file's content, as a Dask task result (see :func:`run_dask`)."""
    return content


def _dask_execute(scenario: CampaignScenario, fmu_bytes: dict[str, bytes], time_limit: float,
                  trajectory_format: str, out_dir: str, token: str) -> "ScenarioOutcome | _Stored":
    """Run ``scenario`` on a Dask worker from the FMUs' bytes; a hang returns an ERROR outcome.

    The FMUs are written into the worker's own temporary folder (inside its local directory),
    once per worker, and the scenario runs with that folder as the temporary directory, so
    nothing is extracted outside it. A worker that sees the campaign's results directory
    ``out_dir`` (its file :data:`RESULTS_TOKEN_FILE` holds ``token``: the same directory, not
    one of the same name on another machine) stores the scenario there itself and returns a
    :class:`_Stored`; any other returns the outcome, encoded, for the client to store. A
    scenario running past ``time_limit`` s is abandoned with
    :attr:`ScenarioOutcome.restart_worker` set (its thread never stores anything): the client
    then restarts the worker, which ends the stuck thread.
    """
    from distributed import get_worker  # distributed loads only for a cluster run

    worker = get_worker()
    with _DASK_WORKER_LOCK:  # a worker may run several scenarios at once, in threads
        if worker.address not in _DASK_WORKER_FOLDER:
            _DASK_WORKER_FOLDER[worker.address] = tempfile.mkdtemp(prefix="dipc-campaign-",
                                                                   dir=worker.local_directory)
            tempfile.tempdir = _DASK_WORKER_FOLDER[worker.address]
        folder = Path(_DASK_WORKER_FOLDER[worker.address])
        locations = {}
        for fmu in scenario.fmus:
            path = folder / fmu.sha256 / fmu.path.name
            if not path.is_file():
                path.parent.mkdir(parents=True, exist_ok=True)
                write_atomically(path, fmu_bytes[fmu.sha256])
            locations[fmu.sha256] = path
    result: list[ScenarioOutcome] = []
    thread = threading.Thread(target=lambda: result.append(execute_scenario(scenario, locations)), daemon=True)
    thread.start()
    thread.join(time_limit)
    if not result:
        outcome = error_outcome(scenario, f"exceeded the time limit of {time_limit:g} s; the worker is restarted",
                                "time_limit")
        outcome.restart_worker = worker.address
        return outcome
    if _sees_results_directory(out_dir, token):
        store_outcome(Path(out_dir), result[0], trajectory_format)
        return _Stored(scenario.id, result[0].verdict, logged=False)
    return result[0].encode(trajectory_format)


@lru_cache(maxsize=8)
def _sees_results_directory(out_dir: str, token: str) -> bool:
    """Whether this process sees the campaign's results directory (read once per campaign)."""
    try:
        return (Path(out_dir) / RESULTS_TOKEN_FILE).read_text(encoding="utf-8") == token
    except OSError:
        return False


@contextmanager
def _results_token(out_dir: Path):
    """A fresh token in the results directory while a Dask campaign runs (see :func:`_dask_execute`)."""
    path = write_atomically(Path(out_dir) / RESULTS_TOKEN_FILE, secrets.token_hex(16))
    try:
        yield path.read_text(encoding="utf-8")
    finally:
        path.unlink(missing_ok=True)


def run_dask(scenarios: list[CampaignScenario], address: str, time_limit: float, trajectory_format: str,
             on_stored: StoredCallback, out_dir: Path) -> None:
    """Run ``scenarios`` on the Dask cluster at ``address``, each stored into the results
    directory ``out_dir`` (by its worker when the worker sees that directory, else here when its
    outcome comes back), and tell ``on_stored`` of each.

    A scenario whose worker dies every time it is tried (Dask retries a task whose worker died,
    then gives up with ``KilledWorker``) is stored as an ERROR record. Configure the scheduler
    with ``distributed.scheduler.worker-saturation: 1.0``: a worker then holds only the tasks it
    runs, so a crashing FMU takes down no queued scenario with it (each death counts against
    every task on the worker, and an innocent one blamed four times is given up too).
    """
    from distributed import Client, as_completed  # distributed loads only for a cluster run

    with _results_token(out_dir) as token, Client(address) as client:
        fmus = {f.sha256: f for scenario in scenarios for f in scenario.fmus}
        # One task per FMU returning its bytes rather than scatter: the scheduler keeps a task's
        # input, so the bytes are recomputed when a worker holding them dies (a crashing FMU
        # kills workers), where scattered data would be lost with every task needing it.
        shipped = {sha: client.submit(_fmu_bytes, fmu.path.read_bytes(), key=f"dipc-fmu-{sha}", pure=False)
                   for sha, fmu in fmus.items()}
        futures = {client.submit(_dask_execute, scenario, {f.sha256: shipped[f.sha256] for f in scenario.fmus},
                                 time_limit, trajectory_format, str(Path(out_dir).resolve()), token,
                                 key=f"dipc-scenario-{scenario.id}", pure=False): scenario
                   for scenario in scenarios}
        # as_completed hands over each finished task once; waiting on the set of pending futures
        # costs the client a pass over all of them per finished task (seconds of CPU per thousand).
        completed, workerless_since, workers_checked = as_completed(futures), None, time.monotonic()
        while futures:
            done = completed.next_batch(block=False)
            if not done:
                time.sleep(DASK_POLL_INTERVAL)
            for future in done:
                # Dropped once collected: a future held keeps its result (megabytes of frames) in
                # its worker's memory until the campaign ends.
                scenario = futures.pop(future)
                try:
                    outcome = future.result()
                except Exception as error:  # KilledWorker after crashes, or a serialisation failure
                    outcome = _crash_report(out_dir, scenario, "worker",
                                            f"{type(error).__name__}: {error} (the worker died running it)")
                if isinstance(outcome, ScenarioOutcome) and outcome.restart_worker:
                    # A worker that does not come back in time is left to its nanny; the others go on.
                    client.restart_workers([outcome.restart_worker], timeout=DASK_RESTART_TIMEOUT,
                                           raise_for_error=False)
                _take_report(out_dir, scenario, outcome, trajectory_format, on_stored)
            if done:
                workerless_since = None
                continue
            if time.monotonic() - workers_checked < DASK_WORKER_CHECK_INTERVAL:
                continue
            workers_checked = time.monotonic()
            if client.scheduler_info()["workers"]:
                workerless_since = None
            elif workerless_since is None:
                workerless_since = time.monotonic()
            elif time.monotonic() - workerless_since > DASK_WORKERLESS_LIMIT:
                raise ClusterLostError(
                    f"the Dask cluster at {address} has had no worker for {DASK_WORKERLESS_LIMIT:g} s; "
                    f"{len(futures)} scenarios were not run (start workers and run the campaign again to resume them)")
