"""Findings about the hand derivation, each with its consequence for the later printed results.

A finding is an audited element that disagrees with the truth (FAIL) or is printed without its
value (ERROR); a structural line (not a checkable claim) is counted, not listed. Elements are
named as the document numbers them (from 1). The audit (:mod:`validation.audit`) tells for each
element its line in the document (``extra["line"]``, ``extra["source_text"]``), what it is
(``extra["finding"]``: an erratum, or a consequence of one), the lines it is derived from
(``extra["follows_from"]``) and, for an erratum, the later elements that are wrong because of it
(``extra["consequences"]``): what the finding affects. What it does not affect is read from the
same graph: the later elements derived from it, directly or not, that are right (among them
those that do not follow from it, ``extra["does_not_follow_from"]``). The FMUs are never
affected: they are compiled from the Modelica model, not from the derivation.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

from validation.audit_account import NOT_AUDITED, document_element
from validation.records import CheckRecord, Verdict

FMU_CONSEQUENCE = ("no FMU result: the FMUs are compiled from the Modelica model, not from "
                   "this derivation")
#: Later results named in a finding's short consequence before "and n more".
SHORT_LIST = 3


def _place(record: CheckRecord) -> str:
    """``"line 116 C[1]"``: where a derivation element is, numbered as the document numbers it."""
    line = record.extra.get("line")
    element = document_element(record.element)
    return f"line {line} {element}" if line is not None else f"{record.stage} {element}"


def _elements(count: int) -> str:
    return f"{count} later element{'' if count == 1 else 's'}"


def _by_line(places: list[str]) -> list[str]:
    """``["line 116 M[1][1]", "line 116 G[1]", "line 128 M[1][1]"]`` as
    ``["line 116 (M[1][1], G[1])", "line 128 M[1][1]"]``."""
    grouped: dict[str, list[str]] = {}
    for place in places:
        words = place.split(" ", 2 if place.startswith("line ") else 1)
        grouped.setdefault(" ".join(words[:-1]), []).append(words[-1])
    return [f"{where} {elements[0]}" if len(elements) == 1 else f"{where} ({', '.join(elements)})"
            for where, elements in grouped.items()]


@dataclass(frozen=True)
class Finding:
    """One derivation element that disagrees with the truth or could not be checked.

    Parameters
    ----------
    record : CheckRecord
        The audit record.
    affected : list of str
        Later printed elements wrong because of it, as the audit traced them
        (``extra["consequences"]``), numbered as the document numbers them (``"line 116 C[1]"``).
    not_affected : list of str
        Later printed elements derived from it, or from the same lines, that are right.
    """

    record: CheckRecord
    affected: list[str] = field(default_factory=list)
    not_affected: list[str] = field(default_factory=list)

    @property
    def kind(self) -> str:
        """The audit's finding: ``erratum``, ``consequence``, ``not printed``, ``not audited``."""
        return str(self.record.extra.get("finding") or self.record.verdict.value)

    @property
    def element(self) -> str:
        """The element as the document numbers it (1-based matrix and vector indices)."""
        return document_element(self.record.element)

    @property
    def anchor(self) -> str:
        """The id of the finding's detail in the HTML report, which its short consequence links to."""
        return f"finding-{self.record.extra.get('line', self.record.stage)}-{self.element}".replace(" ", "-")

    @property
    def source(self) -> dict:
        """{"line": n, "quote": the printed text} when the audit gives them."""
        extra = self.record.extra
        return {key: extra[name] for key, name in (("line", "line"), ("quote", "source_text"))
                if extra.get(name) not in (None, "")}

    @property
    def consequence(self) -> str:
        """The consequence in sentences: what it affects, what it does not, the FMUs."""
        parts = []
        of = self.record.extra.get("consequence_of")
        if of:
            parts.append(f"a consequence of the erratum on line {', '.join(map(str, of))}, not a mistake of its own")
        if self.affected:
            parts.append(f"affects {_elements(len(self.affected))}, wrong because of it: " + ", ".join(self.affected))
        if self.not_affected:
            parts.append(f"{_elements(len(self.not_affected))} derived from it are right (not affected): "
                         + ", ".join(_by_line(self.not_affected)))
        if not self.affected and not self.not_affected and not of:
            parts.append("no later printed result is derived from it")
        parts.append(FMU_CONSEQUENCE)
        return ". ".join(part[0].upper() + part[1:] for part in parts) + "."

    @property
    def short_consequence(self) -> str:
        """The consequence in a few words, for the first page."""
        def listed(places: list[str]) -> str:
            return ", ".join(places[:SHORT_LIST]) + (f" and {len(places) - SHORT_LIST} more"
                                                     if len(places) > SHORT_LIST else "")

        parts = []
        of = self.record.extra.get("consequence_of")
        if of:
            parts.append(f"follows from line {', '.join(map(str, of))}")
        if self.affected:
            parts.append(f"affects {_elements(len(self.affected))}: {listed(self.affected)}")
        if self.not_affected:
            lines = _by_line(self.not_affected)
            parts.append(f"{_elements(len(self.not_affected))} on {len(lines)} line{'s' if len(lines) > 1 else ''} "
                         "derived from it are right")
        return "; ".join(parts + ["FMUs not affected"])

    def to_json(self) -> dict:
        """The finding as summary.json gives it."""
        record = self.record
        return {"line": record.extra.get("line"), "element": self.element, "finding": self.kind,
                "verdict": record.verdict.value, "printed": record.measured, "correct": record.expected,
                "difference": record.message, "source_text": record.extra.get("source_text", ""),
                "consequence_of": record.extra.get("consequence_of", []), "affects": self.affected,
                "does_not_affect": self.not_affected, "fmus_affected": False}


def _derived_from(line, audit: list[CheckRecord]) -> list[CheckRecord]:
    """Every element derived, directly or through others, from the elements on ``line``."""
    lines, derived, grown = {line}, {}, True
    while grown:
        grown = False
        for record in audit:
            if id(record) not in derived and set(record.extra.get("follows_from") or ()) & lines:
                derived[id(record)] = record
                lines.add(record.extra.get("line"))
                grown = True
    return list(derived.values())


def derivation_findings(records: Iterable[CheckRecord]) -> list[Finding]:
    """The findings among the derivation-audit records (``fmu_check=False``), in their order:
    the elements that disagree or print no value; not the structural lines (not a checkable
    claim), which :func:`validation.audit_account.derivation_counts` counts apart.

    Parameters
    ----------
    records : iterable of CheckRecord
        Any records; FMU checks are ignored.

    Returns
    -------
    list of Finding
    """
    audit = [r for r in records if not r.fmu_check]
    findings = []
    for record in audit:
        if record.verdict is Verdict.PASS or record.extra.get("finding") == NOT_AUDITED:
            continue
        line = record.extra.get("line")
        derived = _derived_from(line, audit) if line is not None else []
        affected = [document_element(str(place)) for place in record.extra.get("consequences") or ()]
        derived_ids = {id(r) for r in derived}
        right = [r for r in audit if r.verdict is Verdict.PASS and
                 (id(r) in derived_ids or line in (r.extra.get("does_not_follow_from") or ()))]
        findings.append(Finding(record, affected, [_place(r) for r in right]))
    return findings
