"""JUnit XML of the check records, for CI.

One ``<testcase>`` per record (``classname`` = stage, ``name`` = element, with the scenario in
brackets when there is one). FMU checks and the hand-derivation audit go to separate
``<testsuite>`` elements so that a CI job can gate on the FMUs alone; in both, a FAIL is a
``<failure>`` and an ERROR an ``<error>``.
"""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET

from validation.records import CheckRecord, Verdict

from .summary import derivation_findings, fmu_check_records

FMU_SUITE = "fmu checks"
AUDIT_SUITE = "hand-derivation audit"


def testcase_name(record: CheckRecord) -> str:
    """The element, with the scenario in brackets when the record has one."""
    return f"{record.element} [{record.scenario}]" if record.scenario else record.element


def _detail(record: CheckRecord) -> str:
    return "\n".join(f"{label}: {json.dumps(value, default=str)}" for label, value in (
        ("expected", record.expected), ("measured", record.measured),
        ("tolerance", record.tolerance), ("message", record.message)))


def _testsuite(name: str, records: list[CheckRecord]) -> ET.Element:
    suite = ET.Element("testsuite", name=name, tests=str(len(records)),
                       failures=str(sum(r.verdict is Verdict.FAIL for r in records)),
                       errors=str(sum(r.verdict is Verdict.ERROR for r in records)))
    for record in records:
        case = ET.SubElement(suite, "testcase", classname=record.stage, name=testcase_name(record))
        if record.verdict is not Verdict.PASS:
            tag = "failure" if record.verdict is Verdict.FAIL else "error"
            outcome = ET.SubElement(case, tag, message=record.message or record.verdict.value,
                                    type=record.name)
            outcome.text = _detail(record)
    return suite


def junit_xml(records: list[CheckRecord]) -> str:
    """Return the JUnit XML document for ``records``.

    Parameters
    ----------
    records : list of CheckRecord

    Returns
    -------
    str
        A ``<testsuites>`` document with the suites ``"fmu checks"`` and
        ``"hand-derivation audit"``.
    """
    suites = [_testsuite(FMU_SUITE, fmu_check_records(records)),
              _testsuite(AUDIT_SUITE, derivation_findings(records))]
    root = ET.Element("testsuites", tests=str(len(records)),
                      failures=str(sum(int(s.get("failures")) for s in suites)),
                      errors=str(sum(int(s.get("errors")) for s in suites)))
    root.extend(suites)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
