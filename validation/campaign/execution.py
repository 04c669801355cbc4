"""Executing one scenario in a worker: every check family it asks for, each failure an ERROR record.

Each check family imports its modules on first use, so a worker pays only for what its scenarios
run: the audit's and the truth's sympy and scipy take about a second of every worker's start,
which a closed-loop campaign does not need.
"""
from __future__ import annotations

import os
import resource
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Mapping

from validation.campaign.definition import CampaignScenario, TRUTH_CHECKS, truth_scenario
from validation.campaign.outcome import COSIM_PHASES, ScenarioOutcome, _tagged, error_outcome
from validation.campaign.cosim_checks import _closed_loop, _step_size_study


def execute_scenario(scenario: CampaignScenario, fmu_locations: Mapping[str, Path] | None = None) -> ScenarioOutcome:
    """Run every check of ``scenario``; an exception in one check family becomes its ERROR record.

    Parameters
    ----------
    scenario : CampaignScenario
        What to run.
    fmu_locations : mapping of str to Path, optional
        FMU content hash -> local file (a Dask worker's copy); by default the campaign's paths.
    """
    started, started_cpu = time.perf_counter(), time.process_time()
    started_at = time.time()  # s since the epoch: orders the scenarios of a worker
    locations = dict(fmu_locations or {})
    plant = locations.get(scenario.plant.sha256, scenario.plant.path) if scenario.plant else None
    controller = (locations.get(scenario.controller.sha256, scenario.controller.path)
                  if scenario.controller else None)
    outcome = ScenarioOutcome(scenario, [], timings=dict.fromkeys(COSIM_PHASES + ("startup",), 0.0))
    families: list[tuple[str, Callable[[], None]]] = []
    if "audit" in scenario.checks:
        families.append(("audit", lambda: _audit(outcome)))
    if any(c in TRUTH_CHECKS for c in scenario.checks):
        families.append(("truth", lambda: _truth_checks(outcome, plant)))
    if "closed_loop" in scenario.checks:
        families.append(("closed_loop", lambda: _closed_loop(outcome, plant, controller)))
    if "step_size_study" in scenario.checks:
        families.append(("step_size_study", lambda: _step_size_study(outcome, plant, controller)))
    for family, run in families:
        try:
            run()
        except Exception as error:  # one family's failure is a verdict; the other families still run
            outcome.records += error_outcome(scenario, f"{type(error).__name__}: {error}", family).records
    outcome.timings["total"] = time.perf_counter() - started
    outcome.timings["cpu"] = time.process_time() - started_cpu
    # The worker's peak resident memory so far (Linux reports kB): what a scenario needs at most.
    peak_rss_bytes = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    outcome.timings.update(started=started_at, worker_pid=os.getpid(), peak_rss_bytes=peak_rss_bytes)
    return outcome


def _audit(outcome: ScenarioOutcome) -> None:
    from validation.audit import audit_derivation

    derivation = outcome.scenario.derivation
    outcome.records += _tagged(audit_derivation(derivation.path if derivation else None), outcome.scenario)


def _truth_checks(outcome: ScenarioOutcome, plant: Path) -> None:
    """The FMU-against-truth checks of validation.fmu_checks on this scenario's plant."""
    from validation.fmu_checks import TRAJECTORY_SIGNALS, parameter_set_label, run_fmu_checks
    from validation.namemap import load_plant_name_map
    from validation.tubes import TubeTolerance

    scenario = outcome.scenario
    checked_scenario = truth_scenario(scenario)
    tolerances = None
    if "trajectory" in scenario.tolerances:
        relative = scenario.tolerances["trajectory"]
        tolerances = {name: TubeTolerance(rel=relative, abs_floor=relative) for name in TRAJECTORY_SIGNALS}
    name_map = load_plant_name_map(scenario.name_map) if scenario.name_map else None
    result = run_fmu_checks(plant, [checked_scenario], name_map, scenario.configuration, tolerances)
    own_parameter_set = parameter_set_label(checked_scenario.plant_parameters())
    linear_stages = {"fmu:linearisation", "fmu:eigenvalues", "fmu:controllability"}
    kept = []
    for record in result.records:
        check = record.stage.removeprefix("fmu:")
        if record.stage in linear_stages:
            # Each parameter set is checked in the scenarios that use it, not also the defaults.
            if record.scenario != own_parameter_set or check not in scenario.checks:
                continue
            record = replace(record, scenario=f"{scenario.label} {own_parameter_set}")
        elif check != "setup" and check not in scenario.checks:
            continue
        kept.append(record)
    if "trajectory" in scenario.checks:  # a tube belongs to the report only when its check was asked for
        for name in result.trajectories:
            outcome.frames[f"trajectory:{name}"] = result.tube_frame(name)
    outcome.records += _tagged(kept, scenario)
