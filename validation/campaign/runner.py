"""Running a campaign: every unfinished scenario on the local pool or a Dask cluster, then the aggregate.

The stage's modules import one way: definition <- schema <- expansion <- outcome <- cosim_checks <-
execution <- storage <- local_pool, dask_pool <- aggregation <- runner.
"""
from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from validation.records import Verdict
from validation.campaign.definition import Campaign, CampaignScenario
from validation.campaign.storage import is_stored, load_stored
from validation.campaign.local_pool import run_local
from validation.campaign.dask_pool import run_dask
from validation.campaign.aggregation import aggregate


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during a campaign: how many of its scenarios are stored, so that its user knows
    what running the same command again will resume (a KeyboardInterrupt still, for callers that
    only know that one)."""

    def __init__(self, stored: int, total: int):
        self.stored, self.total = stored, total
        super().__init__(f"{stored}/{total} scenarios stored; rerun the same command to resume")


@dataclass(frozen=True)
class CampaignRun:
    """What :func:`run_campaign` did.

    Attributes
    ----------
    results_path : Path
        ``DIR/results.json``.
    ran, resumed : int
        Scenarios run now, and scenarios found finished from an earlier run.
    verdicts : dict
        Verdict value -> number of scenarios.
    failed : bool
        True when an FMU check failed or a scenario errored (the exit status is 1).
    """

    results_path: Path
    ran: int
    resumed: int
    verdicts: dict
    failed: bool


def run_campaign(campaign: Campaign, out_dir: Path | str, workers: int | None = None, scheduler: str | None = None,
                 command: list[str] | None = None, progress: bool = True) -> CampaignRun:
    """Run every unfinished scenario of ``campaign`` and aggregate all into ``DIR/results.json``.

    Parameters
    ----------
    campaign : Campaign
        A loaded campaign.
    out_dir : path
        Results directory; finished scenarios found in it are not run again.
    workers : int, optional
        Local worker processes; default: the number of CPU cores.
    scheduler : str, optional
        Address of a Dask distributed scheduler; when given, scenarios run there.
    command : list of str, optional
        The command line, for the provenance.
    progress : bool
        Show a progress bar (tqdm, on stderr) with counts and ETA.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    counts: Counter = Counter()  # verdict value -> stored scenarios, the resumed ones included
    to_run = []
    for scenario in campaign.scenarios:
        stored_before = load_stored(out_dir, scenario)
        if stored_before is None:
            to_run.append(scenario)
        else:
            counts[stored_before["verdict"]] += 1
    resumed = len(campaign.scenarios) - len(to_run)
    bar = tqdm(total=len(campaign.scenarios), initial=resumed, unit="scenario", desc=campaign.name,
               disable=not progress, dynamic_ncols=True)

    def show_counts() -> None:
        bar.set_postfix({kind.value: counts[kind.value] for kind in Verdict}, refresh=False)

    def stored(scenario: CampaignScenario, verdict: Verdict) -> None:
        counts[verdict.value] += 1
        show_counts()
        bar.update(1)

    show_counts()
    try:
        if to_run and scheduler:
            run_dask(to_run, scheduler, campaign.time_limit, campaign.trajectory_format, stored, out_dir)
        elif to_run:
            run_local(to_run, workers or os.cpu_count() or 1, campaign.time_limit, campaign.trajectory_format,
                      stored, out_dir)
    except KeyboardInterrupt:
        # Counted on disk: a worker may have stored a scenario it had not reported yet.
        raise CampaignInterrupted(sum(is_stored(out_dir, s) for s in campaign.scenarios),
                                  len(campaign.scenarios)) from None
    finally:
        bar.close()
    results_path, verdicts = aggregate(campaign, out_dir, command or [])
    failed = any(verdict != Verdict.PASS.value for verdict in verdicts)
    return CampaignRun(results_path, len(to_run), resumed, dict(verdicts), failed)
