"""Findings about the hand derivation, each with its consequence for the later printed results.

A finding is an audited element that disagrees with the truth (FAIL) or could not be checked
(ERROR). Its consequence is read from the derivation's own order: every later stage that
builds on the finding's quantity (positions -> velocities -> energies -> Lagrangian -> equations
of motion -> matrix form -> linearisation -> state space -> eigenvalues and controllability) is
either *affected* (it disagrees too, so the error may have been carried on) or *not affected*
(it agrees with the truth: the error was not carried on, or was corrected). The FMUs are never
affected: they are compiled from the Modelica model, not from the derivation.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

from validation.records import CheckRecord, Verdict

#: How far along the derivation a quantity comes (validation.derivation.Quantity values): a
#: later stage builds on an earlier one when its quantity comes later.
QUANTITY_LEVEL = {
    "position": 0, "velocity": 1, "kinetic_energy": 2, "potential_energy": 2, "lagrangian": 3,
    "momentum": 4, "coordinate_gradient": 4, "lagrange_equation": 5, "mass_matrix": 6,
    "velocity_vector": 6, "gravity_vector": 6, "input_vector": 6, "small_angle_rule": 7,
    "linearised_mass_matrix": 8, "linearised_gravity_vector": 8, "gravity_stiffness": 8,
    "acceleration_stiffness": 9, "force_gain": 9, "state_matrix": 10, "force_input_matrix": 10,
    "eigenvalue": 11, "controllability_rank": 11, "controllable_claim": 11, "unstable_claim": 11,
}
FMU_CONSEQUENCE = ("no FMU result: the FMUs are compiled from the Modelica model, not from "
                   "this derivation")
#: Keys of a derivation record's ``extra`` that locate it in the document (line number and the
#: quoted text), shown with the finding when the audit provides them.
SOURCE_KEYS = ("line", "source_text", "source_line", "quote", "quoted_text")


@dataclass(frozen=True)
class Finding:
    """One derivation element that disagrees with the truth or could not be checked.

    Parameters
    ----------
    record : CheckRecord
        The audit record.
    affected : list of str
        Later stages built on it that disagree too, each with its disagreeing elements.
    not_affected : list of str
        Later stages built on it that agree with the truth.
    source : dict
        Where the element is in the document ({"line": ..., "quote": ...}), when known.
    """

    record: CheckRecord
    affected: list[str] = field(default_factory=list)
    not_affected: list[str] = field(default_factory=list)
    source: dict = field(default_factory=dict)

    @property
    def printed(self):
        """What the derivation prints (the record's ``measured``)."""
        return self.record.measured

    @property
    def correct(self):
        """The truth's value (the record's ``expected``)."""
        return self.record.expected

    @property
    def consequence(self) -> str:
        """The consequence as one sentence list: affected, not affected, FMUs."""
        parts = []
        if self.affected:
            parts.append("later results that disagree too: " + "; ".join(self.affected))
        if self.not_affected:
            parts.append("later results that agree (not affected): " + ", ".join(self.not_affected))
        if not self.affected and not self.not_affected:
            parts.append("no later printed result builds on it")
        parts.append(FMU_CONSEQUENCE)
        return ". ".join(part[0].upper() + part[1:] for part in parts) + "."

    @property
    def short_consequence(self) -> str:
        """The consequence in a few words, for the first page."""
        def listed(stages: list[str]) -> str:
            names = [stage.split(" (")[0] for stage in stages]
            return ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")

        parts = []
        if self.affected:
            parts.append(f"disagree too: {listed(self.affected)}")
        if self.not_affected:
            parts.append(f"agree: {len(self.not_affected)} later stage{'s' if len(self.not_affected) > 1 else ''}")
        if not parts:
            parts.append("nothing printed later builds on it")
        return "; ".join(parts) + "; FMUs not affected"

    def to_json(self) -> dict:
        """The finding as summary.json and JUnit properties give it."""
        record = self.record
        return {"stage": record.stage, "element": record.element, "verdict": record.verdict.value,
                "printed": record.measured, "correct": record.expected, "difference": record.message,
                "location": record.extra.get("location", ""), "source": self.source,
                "affects": self.affected, "does_not_affect": self.not_affected,
                "fmus_affected": False}


def _level(record: CheckRecord) -> int | None:
    return QUANTITY_LEVEL.get(str(record.extra.get("quantity", "")))


def derivation_findings(records: Iterable[CheckRecord]) -> list[Finding]:
    """The findings among the derivation-audit records (``fmu_check=False``), in their order.

    Parameters
    ----------
    records : iterable of CheckRecord
        Any records; FMU checks are ignored. Their order is the derivation's.

    Returns
    -------
    list of Finding
    """
    audit = [r for r in records if not r.fmu_check]
    stages: dict[str, list[CheckRecord]] = {}
    for record in audit:
        stages.setdefault(record.stage, []).append(record)
    order = list(stages)
    findings = []
    for record in audit:
        if record.verdict is Verdict.PASS:
            continue
        level = _level(record)
        affected, not_affected = [], []
        for later in order[order.index(record.stage) + 1:]:
            group = stages[later]
            levels = [lvl for lvl in map(_level, group) if lvl is not None]
            if level is None or not levels or max(levels) <= level:
                continue
            disagreeing = [r.element for r in group if r.verdict is not Verdict.PASS]
            if disagreeing:
                affected.append(f"{later} ({', '.join(disagreeing)})")
            else:
                not_affected.append(later)
        source = {key: record.extra[key] for key in SOURCE_KEYS if record.extra.get(key) not in (None, "")}
        findings.append(Finding(record, affected, not_affected, source))
    return findings
