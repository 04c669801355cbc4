"""The report's first page as data: FMUs, the check matrix, eigenvalues, the worst trajectory
error per FMU and the closed-loop metrics.

Everything here is computed from the records and the campaign's scenario table in one pass over
each, so its cost grows with the number of FMUs, parameter sets and scenarios shown, not with
the number of passing checks beyond that pass.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable

from validation.metrics import METRIC_UNITS
from validation.records import CheckRecord, Verdict

from .results import FmuInfo
from .summary import NO_FMU, verdict_counts

#: The parameter set at the end of a linearisation record's scenario (validation.fmu_checks).
PARAMETER_SET = re.compile(r"(default_parameters|parameters\(.*\))$")
#: Beyond this many closed-loop scenarios the first page shows one row per group and
#: controller (the worst value of each metric); every scenario is in the sweep plots.
FIRST_PAGE_SCENARIO_ROWS = 12
TRAJECTORY_STAGE = "fmu:trajectory"


@dataclass(frozen=True)
class CheckMatrix:
    """Check kinds (rows) x FMUs (columns): {verdict: count} per cell."""

    kinds: list[str]
    fmus: list[str]
    cells: dict[tuple[str, str], dict[str, int]]


@dataclass(frozen=True)
class EigenvalueTable:
    """Eigenvalues [1/s] of one model at one parameter set: truth, each FMU, printed."""

    model: str
    parameter_set: str
    columns: list[str]
    rows: list[list[str]]


@dataclass(frozen=True)
class TrajectoryError:
    """The largest FMU-minus-truth deviation of one FMU over its trajectory checks."""

    fmu: str
    signal: str
    scenario: str
    deviation: float
    unit: str
    half_height: float
    verdict: Verdict

    @property
    def tube_fraction(self) -> float:
        """Deviation over the tube's half-height (above 1: outside the tube)."""
        return self.deviation / self.half_height if self.half_height > 0 else float("inf")


@dataclass(frozen=True)
class MetricRow:
    """Closed-loop metrics of one scenario, or the worst over a group and controller."""

    scenario: str
    controller: str
    plant: str
    scenarios: int
    failing: int
    metrics: dict = field(default_factory=dict)
    never_settled: int = 0


def fmu_of(record: CheckRecord, fmus: dict[str, FmuInfo]) -> str:
    """The title of the FMU a record belongs to (``NO_FMU`` when it names none)."""
    path = record.extra.get("fmu")
    if not path:
        return NO_FMU
    info = fmus.get(str(path))
    return info.title if info else str(path)


def check_matrix(records: Iterable[CheckRecord], fmus: dict[str, FmuInfo]) -> CheckMatrix:
    """Counts of every FMU check kind (its stage) per FMU."""
    grouped: dict[tuple[str, str], list[CheckRecord]] = {}
    kinds, columns = {}, {}
    for record in records:
        if record.fmu_check:
            column = fmu_of(record, fmus)
            kinds.setdefault(record.stage, None)
            columns.setdefault(column, None)
            grouped.setdefault((record.stage, column), []).append(record)
    return CheckMatrix(list(kinds), list(columns),
                       {key: verdict_counts(group) for key, group in grouped.items()})


def eigenvalue_tables(records: Iterable[CheckRecord], fmus: dict[str, FmuInfo]) -> list[EigenvalueTable]:
    """One table per model and parameter set: the truth's eigenvalues, each FMU's, and those the
    hand derivation prints (where it prints them for that parameter set)."""
    tables: dict[tuple[str, str], dict] = {}
    for record in records:
        # The comparisons with printed values are findings about the derivation, in its stage
        # ("line N"), not the FMU's: every eigenvalue record is picked by its name.
        if record.name != "eigenvalues":
            continue
        match = PARAMETER_SET.search(record.scenario)
        path = str(record.extra.get("fmu", ""))
        info = fmus.get(path)
        key = (info.model if info else path, match.group(1) if match else record.scenario)
        table = tables.setdefault(key, {"truth": {}, "printed": {}, "fmus": {}})
        index, _, source = record.element.partition(" vs ")
        # Several scenarios share a parameter set: the first record of each value is kept.
        if source == "truth":
            table["truth"].setdefault(index, record.expected)
            table["fmus"].setdefault(info.title if info else path, {}).setdefault(index, record.measured)
        else:  # "vs printed": the derivation's value is the expected one, paired with an FMU's
            table["printed"].setdefault(path, []).append((record.measured, record.expected))
    result = []
    for (model, parameter_set), table in tables.items():
        # The printed values are paired with the FMU values they were checked against, and so
        # land on the row of that FMU value's truth.
        pairs = next(iter(table["printed"].values()), [])
        fmu_values = next(iter(table["fmus"].values()), {})
        printed = {}
        for index, value in fmu_values.items():
            match = next((pair for pair in pairs if pair[0] == value), None)
            if match is not None:
                pairs.remove(match)
                printed[index] = match[1]
        columns = ["truth", *table["fmus"], *(["printed"] if printed else [])]
        rows = [[truth_value, *(values.get(index, "—") for values in table["fmus"].values()),
                 *([printed.get(index, "—")] if printed else [])]
                for index, truth_value in table["truth"].items()]
        result.append(EigenvalueTable(model, parameter_set, columns, rows))
    return result


def worst_trajectory_errors(records: Iterable[CheckRecord], fmus: dict[str, FmuInfo]) -> list[TrajectoryError]:
    """Per FMU, the trajectory check that uses most of its tube."""
    worst: dict[str, TrajectoryError] = {}
    for record in records:
        if record.stage != TRAJECTORY_STAGE or not isinstance(record.measured, (int, float)) \
                or not isinstance(record.tolerance, dict) or "half_height" not in record.tolerance:
            continue
        info = fmus.get(str(record.extra.get("fmu", "")))
        candidate = TrajectoryError(fmu_of(record, fmus), record.element, record.scenario, float(record.measured),
                                    info.units.get(record.element, "") if info else "",
                                    float(record.tolerance["half_height"]), record.verdict)
        current = worst.get(candidate.fmu)
        if current is None or candidate.tube_fraction > current.tube_fraction:
            worst[candidate.fmu] = candidate
    return list(worst.values())


def _worst(values: list, largest: bool = True):
    present = [v for v in values if v is not None]
    if not present:
        return None
    return max(present) if largest else min(present)


def metric_rows(scenarios: list[dict]) -> list[MetricRow]:
    """Closed-loop metrics per controller and scenario; past :data:`FIRST_PAGE_SCENARIO_ROWS`
    scenarios, one row per group and controller with the worst value of each metric."""
    measured = [row for row in scenarios if row.get("metrics")]
    if len(measured) <= FIRST_PAGE_SCENARIO_ROWS:
        return [MetricRow(row["label"], row.get("controller") or "none", row.get("plant") or "", 1,
                          int(row["verdict"] != Verdict.PASS.value), row["metrics"],
                          int(row["metrics"].get("settling_time") is None)) for row in measured]
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for row in measured:
        groups.setdefault((row["group"], row.get("controller") or "none", row.get("plant") or ""), []).append(row)
    rows = []
    for (group, controller, plant), members in groups.items():
        metrics = {name: _worst([m["metrics"].get(name) for m in members]) for name in METRIC_UNITS}
        rows.append(MetricRow(f"{group} (worst of {len(members)})", controller, plant, len(members),
                              sum(m["verdict"] != Verdict.PASS.value for m in members), metrics,
                              sum(m["metrics"].get("settling_time") is None for m in members)))
    return rows
