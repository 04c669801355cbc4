"""JUnit XML of the check records, for CI.

One ``<testsuite>`` per FMU, named with its file and FMI version
(``"fmi2/InvertedDoublePendulum.fmu (FMI 2.0)"``, properties: path, model, SHA-256); its test
cases are its checks, ``classname`` = ``<FMU>.<stage>``, ``name`` = the element with the
scenario in brackets, unique within the suite (a repeat gets `` #2``). A FAIL is a
``<failure>``, an ERROR an ``<error>``: these are the failures the verdict is made of.

The hand derivation's audit is a separate suite whose cases never fail: a finding does not fail
the verdict, so it must not turn a CI run red. Each case carries the finding as properties
(finding, verdict, printed, correct, line, quote) and its explanation and consequence as
``<system-out>``.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import Counter

from validation.audit_account import derivation_counts, derivation_counts_text
from validation.records import CheckRecord, Verdict

from .findings import derivation_findings
from .results import FmuInfo
from .summary import NO_FMU, derivation_records, records_by_fmu
from .text import tolerance_text, value_text

AUDIT_SUITE = "hand-derivation findings (reported; never fail the verdict)"
CAMPAIGN_SUITE = "campaign scenarios without an FMU"


def testcase_name(record: CheckRecord) -> str:
    """The element, with the scenario in brackets when the record has one."""
    return f"{record.element} [{record.scenario}]" if record.scenario else record.element


def _unique_names(records: list[CheckRecord]) -> list[str]:
    seen: Counter = Counter()
    names = []
    for record in records:
        name = testcase_name(record)
        seen[name] += 1
        names.append(name if seen[name] == 1 else f"{name} #{seen[name]}")
    return names


def _detail(record: CheckRecord) -> str:
    return "\n".join(f"{label}: {text}" for label, text in (
        ("expected", value_text(record.expected)), ("measured", value_text(record.measured)),
        ("tolerance", tolerance_text(record.tolerance)), ("message", record.message)))


def _properties(parent: ET.Element, values: dict) -> None:
    properties = ET.SubElement(parent, "properties")
    for name, value in values.items():
        ET.SubElement(properties, "property", name=name, value=str(value))


def _class_prefix(label: str) -> str:
    # CI tools split a classname at dots into package and class: the FMU's file name keeps
    # its dot-free stem and folder, so that "fmi2-InvertedDoublePendulum" is one package.
    return label.removesuffix(".fmu").replace("/", "-").replace(".", "_")


def _fmu_suite(name: str, prefix: str, records: list[CheckRecord], properties: dict) -> ET.Element:
    suite = ET.Element("testsuite", name=name, tests=str(len(records)),
                       failures=str(sum(r.verdict is Verdict.FAIL for r in records)),
                       errors=str(sum(r.verdict is Verdict.ERROR for r in records)))
    if properties:
        _properties(suite, properties)
    for record, case_name in zip(records, _unique_names(records)):
        case = ET.SubElement(suite, "testcase", classname=f"{prefix}.{record.stage.replace(':', '.')}",
                             name=case_name)
        if record.verdict is not Verdict.PASS:
            tag = "failure" if record.verdict is Verdict.FAIL else "error"
            outcome = ET.SubElement(case, tag, message=record.message or record.verdict.value,
                                    type=record.name)
            outcome.text = _detail(record)
    return suite


def _audit_suite(records: list[CheckRecord]) -> ET.Element:
    findings = {id(f.record): f for f in derivation_findings(records)}
    suite = ET.Element("testsuite", name=AUDIT_SUITE, tests=str(len(records)), failures="0", errors="0")
    counts = derivation_counts(records)
    _properties(suite, {"affects_verdict": "false", **{name: counts[name] for name in
                        ("agreeing", "disagreeing", "errata", "consequences", "not_printed", "not_checkable")},
                        "in_words": derivation_counts_text(counts)})
    for record, case_name in zip(records, _unique_names(records)):
        case = ET.SubElement(suite, "testcase", classname=f"derivation.{record.stage}", name=case_name)
        finding = findings.get(id(record))
        if finding is None:
            continue
        _properties(case, {"finding": finding.kind, "verdict": record.verdict.value,
                           "printed": value_text(record.measured), "correct": value_text(record.expected),
                           **finding.source})
        out = ET.SubElement(case, "system-out")
        out.text = f"{record.message}\nConsequence: {finding.consequence}"
    return suite


def junit_xml(records: list[CheckRecord], fmus: dict[str, FmuInfo]) -> str:
    """Return the JUnit XML document for ``records``.

    Parameters
    ----------
    records : list of CheckRecord
    fmus : dict
        {path: FmuInfo} of the results' FMUs.

    Returns
    -------
    str
        A ``<testsuites>`` document: one suite per FMU, one for FMU checks that name no FMU
        (if any), and the hand-derivation findings suite (never failing).
    """
    suites = []
    for path, group in records_by_fmu(records, fmus).items():
        info = fmus.get(path)
        if path == NO_FMU:
            suites.append(_fmu_suite(CAMPAIGN_SUITE, "campaign", group, {}))
        elif info is None:
            suites.append(_fmu_suite(path, _class_prefix(path.rsplit("/", 1)[-1]), group, {"path": path}))
        else:
            suites.append(_fmu_suite(info.title, _class_prefix(info.label), group,
                                     {"path": path, "model": info.model, "fmi_version": info.fmi_version,
                                      "sha256": info.sha256}))
    audit = derivation_records(records)
    if audit:
        suites.append(_audit_suite(audit))
    root = ET.Element("testsuites", tests=str(len(records)),
                      failures=str(sum(int(s.get("failures")) for s in suites)),
                      errors=str(sum(int(s.get("errors")) for s in suites)))
    root.extend(suites)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
