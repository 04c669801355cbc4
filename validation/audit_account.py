"""The audit's findings in the words every output uses, without the audit's machinery.

:mod:`validation.audit` classifies each printed element of the hand derivation with one of the
finding names below; ``dipc validate``, the report (HTML, PDF), JUnit and summary.json all tell
the counts through :func:`derivation_counts` and name elements through :func:`document_element`,
so they agree. Light on purpose (no sympy): the report imports it.
"""
from __future__ import annotations

import re
from collections import Counter
from typing import Iterable

from validation.records import CheckRecord

CHECK_NAME = "audit"
ERRATUM, CONSEQUENCE, AGREES, RESTATES = "erratum", "consequence", "agrees", "restates"
STATE_DEFINITION, NOT_PRINTED, NOT_AUDITED = "state definition", "not printed", "not audited"


def finding_counts(records: Iterable[CheckRecord]) -> dict[str, int]:
    """How many printed elements are errata, consequences, agreeing, restated, fixed by the state
    definition, not printed, not audited (each printed element counted once, each actual mistake
    once; restatements and the identity and zero blocks of A and B do not pad the agreeing)."""
    counts = Counter(record.extra.get("finding", "") for record in records if record.name == CHECK_NAME)
    return {finding: counts[finding] for finding in (ERRATUM, CONSEQUENCE, AGREES, RESTATES, STATE_DEFINITION,
                                                      NOT_PRINTED, NOT_AUDITED)}


def derivation_counts(records: Iterable[CheckRecord]) -> dict[str, int]:
    """The audit's account in the words every output uses (``dipc validate``, the report's HTML
    and PDF, JUnit, summary.json: one source, so their counts agree): ``audited`` elements,
    ``agreeing`` (agreeing, restated or fixed by the state definition), ``disagreeing`` (the
    ``errata`` and their ``consequences``), ``not_printed`` (a claim shown without its value) and
    ``not_checkable``: structural lines, not a checkable claim (``MΘ̈ = C + G + T`` names a form,
    it states no value), counted apart and never as an error."""
    counts = finding_counts(records)
    return {"audited": sum(counts.values()), "agreeing": counts[AGREES] + counts[RESTATES] + counts[STATE_DEFINITION],
            "disagreeing": counts[ERRATUM] + counts[CONSEQUENCE], "errata": counts[ERRATUM],
            "consequences": counts[CONSEQUENCE], "not_printed": counts[NOT_PRINTED],
            "not_checkable": counts[NOT_AUDITED]}


def derivation_counts_text(counts: dict[str, int]) -> str:
    """:func:`derivation_counts` as one sentence: "244 agreeing, 6 disagreeing (4 errata, 2
    consequences of them), 1 printed without its value, 1 structural line (not a checkable claim)"."""
    def plural(count: int, one: str, many: str) -> str:
        return f"{count} {one if count == 1 else many}"

    parts = [f"{counts['agreeing']} agreeing", f"{counts['disagreeing']} disagreeing ("
             f"{plural(counts['errata'], 'erratum', 'errata')}, "
             f"{plural(counts['consequences'], 'consequence', 'consequences')} of them)"]
    if counts["not_printed"]:
        parts.append(f"{counts['not_printed']} printed without its value")
    if counts["not_checkable"]:
        parts.append(plural(counts["not_checkable"], "structural line", "structural lines")
                     + " (not a checkable claim)")
    return ", ".join(parts)


_INDEX = re.compile(r"\[(\d+)\]")


def document_element(name: str) -> str:
    """An element's name as the document numbers it: the audit indexes matrices and vectors
    from 0 (``C[0]``, ``invM_G[1][2]``), the document's matrices read from 1 (``C[1]``,
    ``invM_G[2][3]``). Also for a place such as ``"line 116 C[0]"``."""
    return _INDEX.sub(lambda match: f"[{int(match.group(1)) + 1}]", name)
