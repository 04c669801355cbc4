"""Check records: the one result type every check in the suite produces.

A record is one verdict on one element: a matrix entry, a vector entry, a scalar equation, a
trajectory signal, an eigenvalue. Reports, JUnit files and exit codes are all computed from lists
of records, so every check states what it expected, what it measured and within which tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any


class Verdict(str, Enum):
    """Outcome of one check."""

    PASS = "pass"
    FAIL = "fail"
    ERROR = "error"  # the check could not be evaluated (crash, missing signal, bad input)


@dataclass(frozen=True)
class CheckRecord:
    """One verdict on one element.

    Parameters
    ----------
    name : str
        Check name, e.g. ``"audit"``, ``"trajectory"``, ``"eigenvalues"``.
    stage : str
        Where the element comes from: a derivation stage (``"matrix_form"``) or an FMU check
        family (``"fmu:trajectory"``).
    element : str
        The element, e.g. ``"M[0][1]"``, ``"C[0]"``, ``"F_equation"``, ``"theta1"``.
    expected : Any
        The independent truth (JSON-serialisable: number, string of a term, list).
    measured : Any
        What the derivation or the FMU gives.
    tolerance : Any
        The tolerance applied, with its rule (a number or a short description).
    verdict : Verdict
        PASS, FAIL or ERROR.
    message : str
        Human-readable explanation; for a failure it names the symptom.
    scenario : str
        The scenario or FMU the record belongs to (empty for the derivation audit).
    fmu_check : bool
        True when a FAIL is a failure of the FMU (drives the exit code); False for findings
        about the hand derivation, which are reported but do not fail the FMU.
    """

    name: str
    stage: str
    element: str
    expected: Any
    measured: Any
    tolerance: Any
    verdict: Verdict
    message: str = ""
    scenario: str = ""
    fmu_check: bool = True
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """Return the record as a JSON-serialisable dict (its values as they are, not copied:
        ``dataclasses.asdict`` deep-copies them, which took a campaign process half a
        millisecond per scenario)."""
        data = {name: getattr(self, name) for name in _FIELD_NAMES}
        data["verdict"] = self.verdict.value
        data["extra"] = dict(self.extra)
        return data

    @classmethod
    def from_json(cls, data: dict) -> "CheckRecord":
        """Rebuild a record written by :meth:`to_json`."""
        return cls(**{**data, "verdict": Verdict(data["verdict"])})


_FIELD_NAMES = tuple(f.name for f in fields(CheckRecord))


def fmu_failures(records: list[CheckRecord]) -> list[CheckRecord]:
    """Records that count as a failure of the FMU (FAIL or ERROR on an FMU check)."""
    return [r for r in records if r.fmu_check and r.verdict is not Verdict.PASS]
