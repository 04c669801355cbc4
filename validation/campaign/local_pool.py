"""Running scenarios in local worker processes, each storing its own scenarios.

Scenarios run in long-lived worker processes forked from a fork server that imported this module
once, so a worker starts at once, and the truth's compiled model and the controller FMUs'
embedded Python are loaded once per worker, not per scenario. Each local worker stores its own
scenarios (trajectories, then ``records.json``, then the log line) and holds the next scenario
while it runs one, so it never waits for the campaign process, whose work per scenario is a few
bytes through a pipe. A worker that dies (a segfault or ``abort()`` in an FMU) or runs past the
time limit is killed and replaced; the scenario it was running is stored as an ERROR record, the
one it held runs on another worker, and the others go on.
"""
from __future__ import annotations

import multiprocessing
import multiprocessing.forkserver
import os
import shutil
import signal
import tempfile
import time
import traceback
from collections import deque
from multiprocessing.connection import wait
from pathlib import Path

from fmu.processes import die_with_parent
from validation.campaign.definition import CampaignScenario
from validation.campaign.outcome import ScenarioOutcome, error_outcome
from validation.campaign.execution import execute_scenario
from validation.campaign.storage import (StoredCallback, _Stored, _crash_report, _take_report, log_stored,
                                         store_outcome)


#: Environment variables that set the thread count of the BLAS libraries numpy may load.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


#: Seconds a worker gets to exit after it was asked to.
WORKER_EXIT_GRACE = 5.0


#: Workers in a row that may die while starting before the campaign gives up.
MAX_FAILED_STARTS = 3


#: A worker's first message: it has imported everything and waits for scenarios.
READY = "ready"


#: Scenarios a local worker holds at once: the one it runs and the next, handed over ahead so
#: the worker never waits for the campaign process between two scenarios.
WORKER_QUEUE_DEPTH = 2


class WorkerStartError(RuntimeError):
    """Worker processes die before they are ready (a broken installation, not a scenario)."""


def _worker_main(connection, temporary_folder: str, trajectory_format: str, out_dir: str) -> None:
    """Worker loop: receive a scenario, run it, store it into ``out_dir`` and report it (a
    :class:`_Stored`), until told to stop (None).

    An outcome it cannot store (a full disk, say) is reported as an ERROR outcome instead, for
    the campaign process to store (or to stop on, when it cannot either). Everything the
    scenario extracts goes into the worker's own temporary folder.
    """
    tempfile.tempdir = temporary_folder
    # The parent handles Ctrl-C; a worker interrupted mid-scenario would only lose its result.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    try:
        connection.send(READY)  # imports done: the time limit of a first scenario excludes them
        while True:
            scenario = connection.recv()
            if scenario is None:
                return
            try:
                outcome = execute_scenario(scenario)
            except Exception as error:  # whatever escapes execute_scenario is still reported
                outcome = error_outcome(scenario, f"{type(error).__name__}: {error}\n{traceback.format_exc()}")
            try:
                store_outcome(Path(out_dir), outcome, trajectory_format)
                log_stored(Path(out_dir), scenario, outcome.verdict)
                report: _Stored | ScenarioOutcome = _Stored(scenario.id, outcome.verdict)
            except Exception as error:
                report = error_outcome(scenario, f"storing the scenario failed: {type(error).__name__}: {error}",
                                       "store")
            connection.send(report)
    except (EOFError, BrokenPipeError, ConnectionResetError):
        return  # the campaign process is gone (interrupted): nothing to report to


class _Worker:
    """One worker process, its pipe, its temporary folder and the scenarios it holds: the one it
    runs, then those handed over ahead of time (:data:`WORKER_QUEUE_DEPTH` in all).

    The worker runs them in order and reports each, so the first one not yet reported is the
    one it is running: a crash or a hang is that scenario's, and the others go back to the
    queue. A scenario's time limit starts when the worker starts it: when the worker is ready
    (has imported everything, so a slow start is not mistaken for a hang) or has reported the
    scenario before it.
    """

    def __init__(self, context, time_limit: float, trajectory_format: str, out_dir: Path):
        self.folder = tempfile.mkdtemp(prefix="dipc-campaign-worker-")
        self.connection, child_connection = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child_connection, self.folder, trajectory_format,
                                                                  str(out_dir)), daemon=True)
        self.process.start()
        child_connection.close()
        self.time_limit = time_limit
        self.ready = False
        self.held: deque[CampaignScenario] = deque()
        self.deadline = float("inf")

    def assign(self, scenario: CampaignScenario) -> bool:
        """Hand ``scenario`` over; False when the pipe is closed (the process died)."""
        try:
            self.connection.send(scenario)
        except OSError:
            return False
        self.held.append(scenario)
        if len(self.held) == 1:
            self._start_clock()
        return True

    def mark_ready(self) -> None:
        self.ready = True
        self._start_clock()

    def finished(self) -> CampaignScenario:
        """The running scenario, reported; the worker starts the next one it holds."""
        scenario = self.held.popleft()
        self._start_clock()
        return scenario

    def _start_clock(self) -> None:
        self.deadline = time.monotonic() + self.time_limit if self.ready and self.held else float("inf")

    def stop(self, kill: bool = False) -> None:
        """End the process (asking first unless ``kill``) and delete its folder."""
        if not kill and self.process.is_alive():
            try:
                self.connection.send(None)
            except OSError:
                pass
            self.process.join(WORKER_EXIT_GRACE)
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.connection.close()
        shutil.rmtree(self.folder, ignore_errors=True)


def _worker_context():
    """Workers forked from a fork server that has imported this module once: a worker (and the
    replacement of a crashed one) starts at once instead of importing numpy, pandas and fmpy
    again, and it inherits no threads, locks or FMU state of the campaign process."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([__name__])
    # One BLAS thread per worker: the workers are the parallelism, and OpenBLAS threads that
    # spin between a scenario's small matrix operations take the cores the other workers need
    # (measured: 14 % more CPU than wall time per scenario, for nothing). The fork server reads
    # the variables when it starts and imports numpy; the campaign process keeps its own.
    unset = [name for name in BLAS_THREAD_VARIABLES if name not in os.environ]
    os.environ.update(dict.fromkeys(unset, "1"))
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        for name in unset:
            del os.environ[name]
    return context


def _death_message(exit_code: int | None) -> str:
    if exit_code is not None and exit_code < 0:
        return f"the worker process died from signal {signal.Signals(-exit_code).name} (crash in an FMU?)"
    return f"the worker process exited with code {exit_code}"


def run_local(scenarios: list[CampaignScenario], workers: int, time_limit: float, trajectory_format: str,
              on_stored: StoredCallback, out_dir: Path) -> None:
    """Run ``scenarios`` on ``workers`` local processes, which store each into the results
    directory ``out_dir`` themselves; tell ``on_stored`` of each.

    A worker holds its next scenario while it runs one, so it never waits for this process.
    A crash or a hang stays tied to its scenario (see :class:`_Worker`): the worker is killed
    (at ``time_limit`` s for a hang) and replaced, the scenario it ran is stored as an ERROR
    record, and the one it held next runs on another worker.
    """
    context = _worker_context()
    pending = deque(scenarios)
    pool = [_Worker(context, time_limit, trajectory_format, out_dir) for _ in range(min(workers, len(scenarios)))]
    failed_starts = 0  # in a row

    def failed_start(worker: _Worker) -> None:
        nonlocal failed_starts
        failed_starts += 1
        if failed_starts >= MAX_FAILED_STARTS:
            raise WorkerStartError(f"{failed_starts} worker processes in a row died while starting "
                                   f"({_death_message(worker.process.exitcode)})")

    try:
        while pending or any(w.held for w in pool):
            for index, worker in enumerate(pool):
                while pending and len(worker.held) < WORKER_QUEUE_DEPTH and worker.assign(pending[0]):
                    pending.popleft()
                if pending and not worker.held:  # it died idle, its pipe closed: replace it
                    failed_start(worker)
                    worker.stop(kill=True)
                    pool[index] = _Worker(context, time_limit, trajectory_format, out_dir)
            busy = [w for w in pool if w.held]
            if not busy:
                continue
            timeout = max(0.0, min(w.deadline for w in busy) - time.monotonic())
            wait([w.connection for w in busy] + [w.process.sentinel for w in busy],
                 None if timeout == float("inf") else timeout)
            for index, worker in enumerate(pool):
                if not worker.held:
                    continue
                reports, failure = _collect(worker)
                for scenario, report in reports:
                    failed_starts = 0
                    _take_report(out_dir, scenario, report, trajectory_format, on_stored)
                if failure is None:
                    continue
                worker.stop(kill=True)
                pool[index] = _Worker(context, time_limit, trajectory_format, out_dir)
                if not worker.held:
                    continue  # it died after reporting everything it held
                if not worker.ready:
                    # It died before it could run anything: not the scenarios' fault, run them again.
                    pending.extendleft(reversed(worker.held))
                    failed_start(worker)
                    continue
                failed_starts = 0
                crashed = worker.held.popleft()
                pending.extendleft(reversed(worker.held))
                _take_report(out_dir, crashed, _crash_report(out_dir, crashed, *failure), trajectory_format,
                             on_stored)
    finally:
        for worker in pool:
            worker.stop(kill=bool(worker.held))


def _collect(worker: _Worker) -> tuple[list[tuple[CampaignScenario, "_Stored | ScenarioOutcome"]],
                                       tuple[str, str] | None]:
    """Every report the worker has sent, each with its scenario, and why the worker must be
    replaced (None: it goes on) as ``(element, message)`` of the ERROR record of the scenario it
    was running: it died, or that scenario ran past its time limit."""
    reports = []
    while worker.connection.poll():
        try:
            message = worker.connection.recv()
        except (EOFError, OSError):
            worker.process.join(WORKER_EXIT_GRACE)
            return reports, ("worker", _death_message(worker.process.exitcode))
        if message == READY:
            worker.mark_ready()
            continue
        scenario = worker.finished()
        if isinstance(message, _Stored) and message.scenario_id != scenario.id:
            raise RuntimeError(f"worker {worker.process.pid} reported scenario {message.scenario_id} while "
                               f"running {scenario.id}")
        reports.append((scenario, message))
    if not worker.process.is_alive():
        return reports, ("worker", _death_message(worker.process.exitcode))
    if worker.held and time.monotonic() > worker.deadline:
        return reports, ("time_limit", f"exceeded the time limit of {worker.time_limit:g} s; the worker was killed")
    return reports, None
