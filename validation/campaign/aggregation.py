"""The aggregate of a campaign's stored scenarios: ``DIR/results.json``, read by ``dipc report``
(and ``DIR/records.parquet`` for a campaign of many records).
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from validation.provenance import provenance
from validation.record_table import RecordTableWriter
from validation.campaign.definition import Campaign, CampaignScenario
from validation.campaign.storage import _write_json, load_stored


RESULTS_FILE = "results.json"


#: Where the records go when there are more than INLINE_RECORDS of them.
RECORDS_TABLE = "records.parquet"


INLINE_RECORDS = 20_000


def scenario_values(definition: dict) -> dict[str, float]:
    """The values a scenario sets, flat: plant parameters and inputs by name, initial states as
    ``theta1(0)``, controller parameters as ``controller.x_ref`` (SI units)."""
    return {**definition["parameters"], **{f"{k}(0)": v for k, v in definition["initial_state"].items()},
            **definition["inputs"], **{f"controller.{k}": v for k, v in definition["controller_parameters"].items()}}


def _scenario_row(scenario: CampaignScenario, stored: dict) -> dict:
    """One scenario of the results' ``scenarios`` table: what sweep plots and metric tables need."""
    return {"id": scenario.id, "group": scenario.group, "label": scenario.label, "verdict": stored["verdict"],
            "plant": scenario.plant.name if scenario.plant else None,
            "controller": scenario.controller.name if scenario.controller else None,
            "checks": list(scenario.checks), "values": scenario_values(scenario.definition()),
            "parameters": scenario.parameters, "metrics": stored.get("metrics") or {}}


def aggregate(campaign: Campaign, out_dir: Path, command: list[str]) -> tuple[Path, Counter]:
    """Write ``DIR/results.json`` (the layout of ``dipc validate``, read by ``dipc report``) from
    every stored scenario of ``campaign``; return its path and the number of scenarios per verdict.

    The scenarios are read one at a time and their records passed on as they are read: inline
    in ``results.json`` up to :data:`INLINE_RECORDS` records, beyond that streamed in batches
    into ``records.parquet`` (``results.json`` then names it as ``records_file``), so memory
    does not grow with the campaign. ``scenarios`` lists each scenario's group, values,
    verdict and closed-loop metrics; ``axes`` names the values that vary within each group.
    """
    inline: list[dict] = []
    table: RecordTableWriter | None = None
    verdicts: Counter = Counter()
    trajectories, closed_loop_runs, eigenvalues, studies, rows = {}, {}, {}, [], []
    group_values: dict[str, dict[str, set]] = {}
    for scenario in campaign.scenarios:
        stored = load_stored(out_dir, scenario)
        if stored is None:  # only when the run was interrupted before finishing
            continue
        verdicts[stored["verdict"]] += 1
        for name, relative in stored["files"].items():
            if name.startswith("trajectory:"):
                trajectories[name.removeprefix("trajectory:")] = relative
            elif name == "closed_loop":  # CSV or Parquet: the report reads both
                closed_loop_runs[scenario.label] = relative
        for record in stored["records"]:
            if record["stage"] == "fmu:trajectory" and record["scenario"] in trajectories:
                record["extra"] = {**record["extra"], "trajectory": record["scenario"]}
            if table is None and len(inline) >= INLINE_RECORDS:
                table = RecordTableWriter(out_dir / RECORDS_TABLE)
                for earlier in inline:
                    table.add(earlier)
                inline = []
            if table is None:
                inline.append(record)
            else:
                table.add(record)
        eigenvalues.update(stored.get("eigenvalues") or {})
        if stored.get("step_size_study"):
            studies.append(stored["step_size_study"])
        row = _scenario_row(scenario, stored)
        rows.append(row)
        seen = group_values.setdefault(scenario.group, {})
        for name, value in [*row["values"].items(), ("plant", row["plant"]), ("controller", row["controller"])]:
            seen.setdefault(name, set()).add(value)
    campaign_file = str(campaign.path)
    results = {
        "records": inline,
        "provenance": provenance([f.path for f in campaign.fmus().values()], command, campaign_file=campaign_file),
        "campaign_file": campaign_file,
        "campaign_name": campaign.name,
        "trajectories": trajectories,
        "scenarios": rows,
        "axes": {group: [name for name, values in seen.items() if len(values) > 1]
                 for group, seen in group_values.items()},
    }
    if table is not None:
        table.close()
        results["records_file"] = RECORDS_TABLE
    else:
        (out_dir / RECORDS_TABLE).unlink(missing_ok=True)  # from an earlier, larger run of this folder
    if closed_loop_runs:
        results["closed_loop_runs"] = closed_loop_runs
    if eigenvalues:
        results["eigenvalues"] = eigenvalues
    if studies:
        results["step_size_study"] = studies[0]  # the report shows one study: the campaign's first
    path = out_dir / RESULTS_FILE
    _write_json(path, results)
    return path, verdicts
