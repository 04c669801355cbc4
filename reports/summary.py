"""Overall verdict and record counts: what the report, ``summary.json`` and the CLI print.

The overall verdict is about the FMUs only: it is PASS when no FMU check failed or errored.
Findings about the hand derivation (``fmu_check=False``) are counted in a block of their own,
which says that they do not enter the verdict, and never turn it to FAIL.
"""
from __future__ import annotations

from collections import Counter
from typing import Iterable

from validation.audit_account import derivation_counts, derivation_counts_text
from validation.records import CheckRecord, Verdict, fmu_failures

from .findings import derivation_findings as findings_of
from .results import FmuInfo

PASS, FAIL = "PASS", "FAIL"
VERDICTS = tuple(v.value for v in Verdict)
#: The group of FMU checks that name no FMU (a campaign scenario that could not start).
NO_FMU = "no FMU"
VERDICT_RULE = ("FAIL when any FMU check fails or errors; findings about the hand derivation "
                "are reported but never change the verdict")


def overall_verdict(records: list[CheckRecord]) -> str:
    """``"PASS"`` when no FMU check failed or errored, else ``"FAIL"``."""
    return FAIL if fmu_failures(records) else PASS


def fmu_check_records(records: Iterable[CheckRecord]) -> list[CheckRecord]:
    """Records whose failure is a failure of an FMU."""
    return [r for r in records if r.fmu_check]


def derivation_records(records: Iterable[CheckRecord]) -> list[CheckRecord]:
    """Records about the hand derivation (reported, never failing the FMU)."""
    return [r for r in records if not r.fmu_check]


def verdict_counts(records: Iterable[CheckRecord]) -> dict[str, int]:
    """{verdict: count} with every verdict present (zero when unused)."""
    counts = Counter(r.verdict.value for r in records)
    return {verdict: counts[verdict] for verdict in VERDICTS}


def stage_counts(records: Iterable[CheckRecord]) -> dict[str, dict[str, int]]:
    """{stage: {verdict: count}} in order of first appearance."""
    by_stage: dict[str, list[CheckRecord]] = {}
    for record in records:
        by_stage.setdefault(record.stage, []).append(record)
    return {stage: verdict_counts(group) for stage, group in by_stage.items()}


def records_by_fmu(records: Iterable[CheckRecord], fmus: dict[str, FmuInfo]) -> dict[str, list[CheckRecord]]:
    """FMU checks grouped by the FMU they ran on (``extra["fmu"]``): {FMU path or NO_FMU: records},
    the FMUs in the provenance's order."""
    grouped: dict[str, list[CheckRecord]] = {path: [] for path in fmus}
    for record in fmu_check_records(records):
        grouped.setdefault(str(record.extra.get("fmu") or NO_FMU), []).append(record)
    return {path: group for path, group in grouped.items() if group}


def summary(records: list[CheckRecord], files: dict[str, str], fmus: dict[str, FmuInfo]) -> dict:
    """The content of ``summary.json``.

    Parameters
    ----------
    records : list of CheckRecord
    files : dict
        {kind: file name} of the files written (``html``, ``pdf``, ``junit``, ``summary``),
        relative to the results directory so that the summary stays valid when it is moved.
    fmus : dict
        {path: FmuInfo} of the results' FMUs.

    Returns
    -------
    dict
        ``verdict`` and ``verdict_rule``; ``fmu_checks``: the block the verdict is computed
        from (its counts, by stage and by FMU with each FMU's file, model, FMI version,
        SHA-256 and verdict); ``derivation_findings``: the separate block of the hand
        derivation's audit (``affects_verdict: false``, counts, and each finding); ``files``.
    """
    checks = fmu_check_records(records)
    audit = derivation_records(records)
    by_fmu = {}
    for path, group in records_by_fmu(records, fmus).items():
        info = fmus.get(path)
        by_fmu[info.title if info else path] = {
            "path": path, "model": info.model if info else None,
            "fmi_version": info.fmi_version if info else None, "sha256": info.sha256 if info else None,
            "verdict": overall_verdict(group), **verdict_counts(group)}
    counts = derivation_counts(audit)
    return {
        "verdict": overall_verdict(records),
        "verdict_rule": VERDICT_RULE,
        "fmu_checks": {"verdict": overall_verdict(records), "total": len(checks), **verdict_counts(checks),
                       "by_stage": stage_counts(checks), "by_fmu": by_fmu},
        "derivation_findings": {
            "affects_verdict": False, "elements_audited": len(audit),
            **{name: count for name, count in counts.items() if name != "audited"},
            "in_words": derivation_counts_text(counts) if audit else "",
            "findings": [finding.to_json() for finding in findings_of(audit)]},
        "files": files,
    }
