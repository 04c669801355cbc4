"""What running one scenario produces (:class:`ScenarioOutcome`) and its verdict."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable

import pandas as pd

from cosim.master import Recording, encode_result
from validation.records import CheckRecord, Verdict, fmu_failures
from validation.campaign.definition import CampaignScenario


#: Phases of a co-simulation timed per scenario (see ScenarioOutcome.timings).
COSIM_PHASES = ("load", "initialise", "stepping", "release")


@dataclass
class ScenarioOutcome:
    """What running one scenario produced.

    Parameters
    ----------
    scenario : CampaignScenario
        The scenario.
    records : list of CheckRecord
        Every verdict; an ERROR record when the scenario failed, crashed or hung.
    frames : dict of str to pandas.DataFrame or cosim.master.Recording
        Name -> signals to store: ``"trajectory:<name>"`` (tube columns, for the report) and
        ``"closed_loop"``; emptied by :meth:`encode`.
    encoded : dict of str to (str, bytes)
        Name -> (file suffix, content) of the frames, filled by :meth:`encode`.
    eigenvalues : dict
        Label -> ``{"open_loop": [[re, im], ...], "closed_loop": [...]}`` (1/s).
    step_size_study : dict or None
        ``{"steps": [...], "errors": {order: [...]}}``.
    metrics : dict
        Closed-loop metrics of :func:`validation.metrics.closed_loop_metrics` (empty without
        a closed loop that ran to its end with finite signals).
    timings : dict
        Seconds: ``"total"`` and, summed over its co-simulations, ``"load"`` (extract the
        FMUs, load their libraries), ``"initialise"`` (instantiate, start values,
        initialisation), ``"stepping"`` (the stepping loops), ``"release"`` (free the instances,
        delete the extracted files) and ``"startup"`` (load + initialise + release: what
        reusing instances would save); ``"cpu"``: the worker's CPU time over the scenario (below
        ``"total"`` when it waited for a core); ``"started"`` (s since the epoch) and
        ``"worker_pid"``: when and in which worker process it ran; ``"store"``, once stored:
        encoding and writing its trajectories (after ``"total"``).
    """

    scenario: CampaignScenario
    records: list[CheckRecord]
    frames: dict[str, pd.DataFrame | Recording] = field(default_factory=dict)
    encoded: dict[str, tuple[str, bytes]] = field(default_factory=dict)
    eigenvalues: dict = field(default_factory=dict)
    step_size_study: dict | None = None
    metrics: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    #: Dask worker to restart: the scenario hung there and its thread cannot be stopped otherwise.
    restart_worker: str | None = None

    def encode(self, trajectory_format: str) -> "ScenarioOutcome":
        """Encode the frames into file contents, as :func:`store_outcome` does first (a Dask
        worker that cannot see the results directory encodes them itself, the costly part of
        storing, and the campaign process then only writes the bytes).

        Tubes are CSV, which the report reads; closed-loop runs take ``trajectory_format``.
        """
        for name, frame in self.frames.items():
            file_format = "csv" if name.startswith("trajectory:") else trajectory_format
            self.encoded[name] = (file_format, encode_result(frame, file_format))
        self.frames = {}
        return self

    @property
    def verdict(self) -> Verdict:
        """ERROR if an FMU check or the scenario itself errored, else FAIL if an FMU check failed,
        else PASS; findings about the hand derivation (``fmu_check=False``) do not count."""
        return scenario_verdict(self.records)


def scenario_verdict(records: list[CheckRecord]) -> Verdict:
    """The verdict of a scenario from its records (see :attr:`ScenarioOutcome.verdict`)."""
    failures = fmu_failures(records)
    if any(r.verdict is Verdict.ERROR for r in failures):
        return Verdict.ERROR
    return Verdict.FAIL if failures else Verdict.PASS


def error_outcome(scenario: CampaignScenario, message: str, element: str = "scenario") -> ScenarioOutcome:
    """An outcome holding one ERROR record: the scenario could not be evaluated."""
    return ScenarioOutcome(scenario, _tagged([CheckRecord(
        name="campaign", stage="campaign", element=element, expected=None, measured=None, tolerance=None,
        verdict=Verdict.ERROR, message=message, scenario=scenario.label)], scenario))


def _tagged(records: Iterable[CheckRecord], scenario: CampaignScenario) -> list[CheckRecord]:
    """The records with their campaign scenario and plant FMU (the report groups by it); the
    FMU path names the campaign's file, not a Dask worker's copy of it."""
    tags = {"scenario_id": scenario.id, "campaign_scenario": scenario.label}
    if scenario.plant is not None:
        tags["fmu"] = str(scenario.plant.path)
    return [replace(r, extra={**r.extra, **tags}) for r in records]
