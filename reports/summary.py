"""Overall verdict and record counts: what the report, ``summary.json`` and the CLI print.

The overall verdict is about the FMUs only: it is PASS when no FMU check failed or errored.
Findings about the hand derivation (``fmu_check=False``) are counted separately and never turn
the verdict to FAIL.
"""
from __future__ import annotations

from collections import Counter
from typing import Iterable

from validation.records import CheckRecord, Verdict, fmu_failures

PASS, FAIL = "PASS", "FAIL"
VERDICTS = tuple(v.value for v in Verdict)


def overall_verdict(records: list[CheckRecord]) -> str:
    """``"PASS"`` when no FMU check failed or errored, else ``"FAIL"``."""
    return FAIL if fmu_failures(records) else PASS


def fmu_check_records(records: Iterable[CheckRecord]) -> list[CheckRecord]:
    """Records whose failure is a failure of an FMU."""
    return [r for r in records if r.fmu_check]


def derivation_findings(records: Iterable[CheckRecord]) -> list[CheckRecord]:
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


def summary(records: list[CheckRecord], files: dict[str, str]) -> dict:
    """The content of ``summary.json``.

    Parameters
    ----------
    records : list of CheckRecord
    files : dict
        {kind: file name} of the files written (``html``, ``pdf``, ``junit``, ``summary``),
        relative to the results directory so that the summary stays valid when it is moved.

    Returns
    -------
    dict
        ``verdict``, ``total``, ``by_verdict``, ``by_stage``, ``fmu_checks`` and
        ``derivation_findings`` (each {verdict: count}), and ``files``.
    """
    return {
        "verdict": overall_verdict(records),
        "total": len(records),
        "by_verdict": verdict_counts(records),
        "by_stage": stage_counts(records),
        "fmu_checks": verdict_counts(fmu_check_records(records)),
        "derivation_findings": verdict_counts(derivation_findings(records)),
        "files": files,
    }
