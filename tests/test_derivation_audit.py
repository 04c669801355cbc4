"""The audit of the hand derivation document (validation/derivations/hand-derivation.md):
parsed (validation.derivation_document), classified (validation.derivation_claims), audited
(validation.audit).

Expectations come from outside the code under test: the audit of the hand-written transcription
as it stood on main before this parser (tests/data/derivation_audit_main_c47b595.json), the
errata confirmed independently with the truth's numeric API or by hand at m = 1 kg, l = 1 m, and
copies of the document changed by hand (errata corrected, one element mutated, prose reworded).
"""
from __future__ import annotations

import html
import json
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from reports.cli import main
from reports.render import build_report
from validation import audit, audit_account, truth
from validation.campaign.definition import CampaignError
from validation.campaign.execution import execute_scenario
from validation.campaign.expansion import load_campaign
from validation.derivation_claims import (DEFAULT_MAP, DerivationMapError, Element, NotAudited, derivation_elements,
                                         load_map)
from validation.derivation_document import DEFAULT_DOCUMENT, DerivationSyntaxError, read_document
from validation.fmu_checks import FmuCheckResult
from validation.records import CheckRecord, Verdict

DOCUMENT_TEXT = DEFAULT_DOCUMENT.read_text(encoding="utf-8")
TODAY = json.loads((Path(__file__).parent / "data" / "derivation_audit_main_c47b595.json").read_text())

#: The errata of the committed document: (line, element).
ERRATA = {(79, "L"), (108, "F_rearranged"), (116, "C[2]"), (134, "invM_G[1][2]")}
#: Elements wrong only because they follow from an erratum: (line, element) -> erratum lines.
CONSEQUENCES = {(116, "C[0]"): [108], (138, "A[4][2]"): [134]}


@lru_cache(maxsize=None)
def audit_text(text: str) -> tuple:
    """The audit of a copy of the document (cached: every display is parsed once per text)."""
    return tuple(audit.audit_derivation(DEFAULT_DOCUMENT, text=text))


def edited(text: str, line: int, old: str, new: str) -> str:
    """``text`` with ``old`` replaced by ``new`` once, on line ``line`` only."""
    lines = text.split("\n")
    assert lines[line - 1].count(old) >= 1, (line, old)
    lines[line - 1] = lines[line - 1].replace(old, new, 1)
    return "\n".join(lines)


#: The committed document with its errata corrected by hand: (line, printed, corrected).
CORRECTIONS = [
    (79, r"- 2gc_1 - gs_{12}$$", r"- 2gc_1 - gc_{12}$$"),
    (108, r"= F + 2s_1\dot{\theta}_1^2 - s_{12}", r"= F + 2s_1\dot{\theta}_1^2 + s_{12}"),
    (116, r"+2s_1\dot{\theta}_1^2 - s_{12}", r"+2s_1\dot{\theta}_1^2 + s_{12}"),
    (116, r"+s_2\dot{\theta}_1\dot{\theta}_2 - s_{12}\dot{x}(\dot{\theta}_1 + \dot{\theta}_2) \end{bmatrix}",
     r"-s_2\dot{\theta}_1^2 \end{bmatrix}"),
    (134, r"0 & 3 & 1 \\ 0 & -3 & 3", r"0 & 3 & -1 \\ 0 & -3 & 3"),
    (138, r"0 & 3g & g & 0", r"0 & 3g & -g & 0"),
]


def corrected_text() -> str:
    text = DOCUMENT_TEXT
    for line, old, new in CORRECTIONS:
        text = edited(text, line, old, new)
    return text


@pytest.fixture(scope="module")
def records() -> tuple:
    return audit_text(DOCUMENT_TEXT)


def by_finding(records, finding: str) -> set:
    return {(r.extra["line"], r.element) for r in records if r.extra["finding"] == finding}


# ---------------------------------------------------------------------------------------------
# Today's findings, from the committed document
# ---------------------------------------------------------------------------------------------

#: Where each stage of the transcription is printed: stage -> line, or element -> line.
TODAY_LINES = {
    "positions": {"y1": 17, "x1": 17, "y2": 21, "x2": 21, "y3": 25, "x3": 25}, "positions_shorthand": 29,
    "velocities": 35, "KE_definition": 37, "KE_expanded": 39, "KE_simplified": 43, "PE_definition": 47,
    "PE_substituted": 49, "PE_simplified": 51, "L_restated_F": 57, "F_definition": 61, "F_dt_line": 63,
    "F_expanded": 65, "L_restated_T1": 69, "T1_definition": 71, "T1_dt_line": 73, "T1_expanded": 75,
    "L_restated_T2": 79, "T2_definition": 81, "T2_dt_line": 83, "T2_expanded": 85,
    "nonlinear_dynamics": {"F_nonlinear": 89, "T1_nonlinear": 91, "T2_nonlinear": 93}, "rearranged":
    {"F_rearranged": 108, "T1_rearranged": 110, "T2_rearranged": 112}, "matrix_form": 116,
    "small_angle": {"c1": 122, "s1": 124, "thetadot1*thetadot2": 126}, "linearised_matrix_form": 128,
    "linearised_gravity_matrix": 132, "linearised_solved": 134, "state_space": 138,
}


def today_as_printed() -> list[tuple]:
    """Today's (line, element, verdict), with the deliberate changes of issue 14:

    * the ``*_dt_line`` records of a whole ``Q = d/dt(p) - (g)`` line go: the line is its two
      printed brackets, each audited once (their records stay);
    * ``matlab_inverted`` B goes: ``>> B = [0;0;0;1;-1;1];`` ends with ``;`` and prints nothing;
    * ``T2_definition`` (line 81) passes: it states Lagrange's equation for L in general, right;
      the erratum is the Lagrangian printed above it (line 79), counted there once;
    * line 97 (``M Theta'' = C(theta, theta') + G(theta) + T``, the form's names) is listed as not audited.
    """
    names = {"KE_definition": "KE", "KE_expanded": "KE", "KE_simplified": "KE", "PE_definition": "PE",
             "PE_substituted": "PE", "PE_simplified": "PE", "F_expanded": "F", "T1_expanded": "T1",
             "T2_expanded": "T2", "F_nonlinear": "F", "T1_nonlinear": "T1", "T2_nonlinear": "T2",
             "F_definition": "F (Lagrange's equation)", "T1_definition": "T1 (Lagrange's equation)",
             "T2_definition": "T2 (Lagrange's equation)"}
    coordinate = {"F": ("x", "xdot"), "T1": ("theta1", "thetadot1"), "T2": ("theta2", "thetadot2")}
    rows = []
    for stage, element, verdict in TODAY["records"]:
        if element.endswith("_dt_line") or (stage == "matlab_inverted" and element.startswith("B[")):
            continue
        lines = TODAY_LINES.get(stage, stage)  # MATLAB blocks: matched by configuration and element
        where = lines[element] if isinstance(lines, dict) else lines
        if element == "T2_definition":
            verdict = "pass"
        if element.startswith("L_restated"):
            element = "L"
        if ".momentum" in element or ".gradient" in element:
            q = element.split("_")[0]
            element = f"{q}: dL/d{coordinate[q][1 if '.momentum' in element else 0]}"
        rows.append((where, names.get(element, names.get(stage, element)), verdict))
    return rows


def test_committed_document_gives_todays_elements_and_verdicts(records):
    """Same elements and verdicts as the transcription's audit on main, except the deliberate
    changes listed in :func:`today_as_printed`; the MATLAB blocks by configuration and element."""
    expected = today_as_printed()
    symbolic = [(r.extra["line"], r.element, r.verdict.value) for r in records if r.extra["line"] < 140
                and r.extra["line"] != 97]
    assert symbolic == [row for row in expected if not str(row[0]).startswith("matlab")]
    matlab = sorted((r.extra["configuration"], r.element, r.verdict.value) for r in records if r.extra["line"] > 140)
    assert matlab == sorted((stage.removeprefix("matlab_"), element, verdict)
                            for stage, element, verdict in expected if str(stage).startswith("matlab"))
    (form,) = [r for r in records if r.extra["line"] == 97]
    assert form.verdict is Verdict.ERROR and form.extra["finding"] == "not audited"


def test_each_actual_mistake_counts_once(records):
    assert by_finding(records, "erratum") == ERRATA
    consequences = {(r.extra["line"], r.element): r.extra["consequence_of"] for r in records
                    if r.extra["finding"] == "consequence"}
    assert consequences == CONSEQUENCES
    failing = {(r.extra["line"], r.element) for r in records if r.verdict is Verdict.FAIL}
    assert failing == ERRATA | set(CONSEQUENCES)
    erratum_108 = next(r for r in records if (r.extra["line"], r.element) == (108, "F_rearranged"))
    assert erratum_108.extra["consequences"] == ["line 116 C[0]"]
    counts = audit_account.finding_counts(records)
    assert (counts["erratum"], counts["consequence"], counts["not printed"], counts["not audited"]) == (4, 2, 1, 1)
    # the identity and zero blocks of the three printed A (27 entries each) and the first three
    # rows of the two printed B are fixed by the choice of state: not counted as agreeing
    assert counts["state definition"] == 3 * 27 + 2 * 3
    assert sum(counts.values()) == len(records)


def test_right_result_after_a_wrong_predecessor_says_it_does_not_follow(records):
    """Line 83's dL/dtheta2 is right although the L above it (line 79) is wrong."""
    record = next(r for r in records if r.extra["line"] == 83 and r.element == "T2: dL/dtheta2")
    assert record.verdict is Verdict.PASS and record.extra["does_not_follow_from"] == [79]
    assert "right, does not follow from line 79" in record.message
    momentum = next(r for r in records if r.extra["line"] == 83 and r.element == "T2: dL/dthetadot2")
    assert "does_not_follow_from" not in momentum.extra  # the wrong term has no velocity in it


def test_restated_elements_are_counted_once(records):
    restated = by_finding(records, "restates")
    assert {(89, "F"), (91, "T1"), (93, "T2"), (69, "L")} <= restated
    # the input vector [F; T1; T2] is audited where first printed (line 116), restated at 128 and 132
    assert {(line, f"T[{i}]") for line in (128, 132) for i in range(3)} <= restated
    assert not {(116, f"T[{i}]") for i in range(3)} & restated


def test_unprinted_rank_is_reported_not_guessed(records):
    (record,) = [r for r in records if r.element == "rank" and r.verdict is Verdict.ERROR]
    assert record.extra["line"] == 155 and record.measured is None and record.expected == 6
    assert record.extra["finding"] == "not printed" and "not printed" in record.message


def test_every_record_carries_its_line_and_printed_text(records):
    lines = DOCUMENT_TEXT.split("\n")
    sha256 = read_document().sha256
    for record in records:
        line = record.extra["line"]
        assert record.extra["source_text"].split("\n")[0].strip() == lines[line - 1].strip(), record.element
        assert record.name == "audit" and record.fmu_check is False and record.stage == f"line {line}"
        assert record.extra["document_sha256"] == sha256
    assert len({(r.extra["line"], r.element) for r in records}) == len(records)
    record = records[0]
    assert CheckRecord.from_json(json.loads(json.dumps(record.to_json()))) == record


# ---------------------------------------------------------------------------------------------
# Independent confirmation of the errata
# ---------------------------------------------------------------------------------------------

def test_truth_confirms_the_state_space_row_omega1():
    """inv(M0) K by hand: M0 = [[3,3,1],[3,5,2],[1,2,1]] has det 1 and adjugate
    [[1,-1,1],[-1,2,-3],[1,-3,6]]; K = g [[0,0,0],[0,3,1],[0,1,1]]; row 1 = g [0, 3, -1], so the
    printed +g (line 134) is wrong and the MATLAB block's -9.8 (line 151) right."""
    plant = truth.PlantParameters()
    inverse = np.array([[1, -1, 1], [-1, 2, -3], [1, -3, 6]])
    stiffness = plant.g * np.array([[0, 0, 0], [0, 3, 1], [0, 1, 1]])
    a_matrix, b_matrix = truth.linearisation(plant)
    np.testing.assert_allclose(a_matrix[3:6, 0:3], inverse @ stiffness, atol=1e-12)  # exact integers
    np.testing.assert_allclose(b_matrix[3:6, :], inverse, atol=1e-12)
    assert a_matrix[4, 2] == pytest.approx(-plant.g)


def test_truth_confirms_the_velocity_vector_terms():
    """Hand computation at theta1 = 0, theta2 = pi/2, thetadot1 = 1, all else 0.

    The links turn rigidly about joint 1: m2 at (0, 1) and m3 at (1, 1) relative to it have
    centripetal accelerations (0, -1) and (-1, -1). With zero accelerations of the coordinates,
    C = -(inertial generalised forces): C[0] = +1 and C[2] = -((-1, -1) . (0, -1)) = -1.
    The printed C[0] (line 116) gives -1 and the printed C[2] gives 0.
    """
    plant = truth.PlantParameters()
    c = truth.velocity_vector([0.0, 0.0, np.pi / 2], [0.0, 1.0, 0.0], plant)
    assert c[0] == pytest.approx(1.0, abs=1e-12) and c[2] == pytest.approx(-1.0, abs=1e-12)  # round-off only
    model = truth.symbolic_model()
    point = {model.q[1]: 0, model.q[2]: sp.pi / 2, model.qdot[0]: 0, model.qdot[1]: 1, model.qdot[2]: 0}
    printed = {e.name: e.printed for e in derivation_elements(read_document(), load_map())
               if isinstance(e, Element) and e.line == 116}
    assert (printed["C[0]"].subs(point), printed["C[2]"].subs(point)) == (-1, 0)


# ---------------------------------------------------------------------------------------------
# Copies of the document
# ---------------------------------------------------------------------------------------------

def test_corrected_copy_gives_no_disagreement():
    records = audit_text(corrected_text())
    assert [(r.extra["line"], r.element) for r in records if r.verdict is Verdict.FAIL] == []
    assert {(r.extra["line"], r.extra["finding"]) for r in records if r.verdict is Verdict.ERROR} == {
        (97, "not audited"), (155, "not printed")}
    assert not any("does_not_follow_from" in r.extra for r in records)


#: One change per printed element kind: (line, printed, changed, element flagged, kind of change);
#: a prose claim turned round by a negation or by its antonym.
MUTATIONS = [
    (17, r"y_1 = x", r"y_1 = 2x", "y1", "factor"),
    (21, r"y_2 = y_1 + \sin", r"y_2 = y_1 - \sin", "y2", "sign"),
    (25, r"x_3 = x_2 +", r"x_3 = x_1 +", "x3", "index"),
    (29, r"\mathbf{x}_3 = \mathbf{c}_1", r"\mathbf{x}_3 = \mathbf{c}_2", "x3", "index"),
    (35, r"\dot{\mathbf{x}}_2 = -\mathbf{s}_1", r"\dot{\mathbf{x}}_2 = \mathbf{s}_1", "xdot2", "sign"),
    (37, r"\frac{1}{2} m_2", r"\frac{1}{2} m_3", "KE", "index"),
    (39, r"KE = & \frac{1}{2}", r"KE = & \frac{3}{2}", "KE", "factor"),
    (43, r"+ 2\mathbf{c}_1", r"- 2\mathbf{c}_1", "KE", "sign"),
    (47, r"m_2 g x_2", r"m_2 g x_3", "PE", "index"),
    (49, r"PE = g c_1", r"PE = 2g c_1", "PE", "factor"),
    (51, r"+ g c_{12}", r"- g c_{12}", "PE", "sign"),
    (57, r"- 2gc_1 - gc_{12}", r"- 2gc_1 + gc_{12}", "L", "sign"),
    (61, r"\frac{\partial L}{\partial x}$$", r"\frac{\partial L}{\partial \theta_1}$$",
     "F (Lagrange's equation)", "index"),
    (63, r"3\dot{x} + 2c_1", r"3\dot{x} + c_1", "F: dL/dxdot", "factor"),
    (65, r"- 2s_1\dot{\theta}_1^2", r"+ 2s_1\dot{\theta}_1^2", "F", "sign"),
    (69, r"+ 2c_1\dot{x}\dot{\theta}_1", r"+ 2c_2\dot{x}\dot{\theta}_1", "L", "index"),
    (71, r"\partial \dot{\theta}_1", r"\partial \dot{\theta}_2", "T1 (Lagrange's equation)", "index"),
    (73, r"+ 2gs_1 + gs_{12}", r"+ gs_1 + gs_{12}", "T1: dL/dtheta1", "factor"),
    (75, r"+ c_{12}\ddot{x}", r"- c_{12}\ddot{x}", "T1", "sign"),
    (79, r"+ c_2\dot{\theta}_1(", r"+ c_1\dot{\theta}_1(", "L", "index"),
    (81, r"- \frac{\partial L}", r"+ \frac{\partial L}", "T2 (Lagrange's equation)", "sign"),
    (83, r"+ c_{12}\dot{x}\right)", r"+ 2c_{12}\dot{x}\right)", "T2: dL/dthetadot2", "factor"),
    (85, r"- gs_{12} \end", r"+ gs_{12} \end", "T2", "sign"),
    (89, r"F = 3\ddot{x}", r"F = 2\ddot{x}", "F", "factor"),
    (91, r"- 2gs_1", r"- 2gs_2", "T1", "index"),
    (93, r"+ c_2\ddot{\theta}_1", r"- c_2\ddot{\theta}_1", "T2", "sign"),
    (108, r"$$3\ddot{x}", r"$$3\ddot{\theta}_1", "F_rearranged", "index"),
    (110, r"+ 2gs_1 + gs_{12}", r"+ 2gs_1 - gs_{12}", "T1_rearranged", "sign"),
    (112, r"+ gs_{12} \end", r"+ 2gs_{12} \end", "T2_rearranged", "factor"),
    (116, r"(3 + 2c_2)", r"(3 + 2c_1)", "M[1][1]", "index"),
    (116, r"+ g \begin{bmatrix} 0 \\ +2s_1", r"+ g \begin{bmatrix} 0 \\ -2s_1", "G[1]", "sign"),
    (122, r"c_1 \approx 1", r"c_1 \approx 2", "c1", "factor"),
    (124, r"s_1 \approx \theta_1", r"s_1 \approx -\theta_1", "s1", "sign"),
    (128, r"+2\theta_1 + \theta_1 + \theta_2", r"+2\theta_1 + \theta_2 + \theta_2", "G[1]", "index"),
    (132, r"0 & 1 & 1 \end", r"0 & 1 & 2 \end", "G[2][2]", "factor"),
    (134, r"1 \\ -1 \\ 1 \end{bmatrix} F", r"1 \\ 1 \\ 1 \end{bmatrix} F", "invM_F[1]", "sign"),
    (138, r"0 & -2g & 0", r"0 & -3g & 0", "A[3][1]", "factor"),
    (150, r"-19.6000", r"19.6000", "A[3][1]", "sign"),
    (169, r"-6.8099", r"-6.8199", "eig[2]", "factor"),
    (188, r"0 -29.4000 9.8000", r"0 -29.4000 -9.8000", "A[4][2]", "sign"),
    (201, r"-1", r"1", "B[4]", "sign"),
    (214, r"3.5250i", r"3.6250i", "eig[4]", "factor"),
    (223, r"ans = 6", r"ans = 5", "rank", "factor"),
    (158, r"the system is controllable", r"the system is not controllable", "controllable", "negation"),
    (175, r"it will fall", r"it won't fall", "unstable", "negation"),
    (175, r"it will fall", r"it is stable", "unstable", "antonym"),
    (226, r"too is controllable", r"too is uncontrollable", "controllable", "antonym"),
]


@pytest.mark.parametrize("line, old, new, element, change", MUTATIONS,
                         ids=[f"{m[0]}-{m[3]}-{m[4]}" for m in MUTATIONS])
def test_a_changed_element_is_the_one_erratum_at_its_line(line, old, new, element, change):
    """Each printed element of the corrected copy changed in turn: exactly that element at that
    line is an erratum; whatever follows from it is a consequence, not a second mistake."""
    records = audit_text(edited(corrected_text(), line, old, new))
    assert by_finding(records, "erratum") == {(line, element)}
    (record,) = [r for r in records if (r.extra["line"], r.element) == (line, element)]
    assert record.verdict is Verdict.FAIL and new.strip("$") in record.extra["source_text"]
    for other in records:
        if other.extra["finding"] == "consequence":
            assert other.extra["consequence_of"] == [line] and other.extra["line"] > line


def test_reworded_prose_and_reordered_statements_still_parse_and_audit_alike(records):
    text = DOCUMENT_TEXT.replace("Take the derivatives:", "Differentiating each position with respect to time:")
    text = text.replace("Simplifying\n", "After collecting terms,\n").replace("Form the LaGrangian:", "The Lagrangian:")
    text = edited(text, 17, r"y_1 = x \quad x_1 = 0", r"x_1 = 0 \quad y_1 = x")
    # the claims in other words, meaning the same (the last one edited first: it adds a line)
    text = edited(text, 226, "This too is controllable", "The gantry is not uncontrollable")
    text = edited(text, 175, "If you turn it off, it will fall.", "Left to itself it never stays up: it falls.")
    text = edited(text, 158, "Surprisingly, the system is controllable from the force input.",
                  "It is not surprising, then, that the system can be\ncontrolled with the force alone.")
    lines = text.split("\n")
    lines[121], lines[123] = lines[123], lines[121]  # s1 ~ theta1 before c1 ~ 1
    changed = audit_text("\n".join(lines))

    def verdicts(found):
        return sorted((r.extra["quantity"] if "quantity" in r.extra else "", r.element, r.verdict.value,
                       r.extra["finding"]) for r in found)
    assert verdicts(changed) == verdicts(records)
    assert by_finding(changed, "erratum") == ERRATA
    claims = [(r.extra["line"], r.element, r.measured) for r in changed
              if r.extra.get("quantity", "").endswith("_claim")]
    # the sentence on line 158 now runs over two lines: its claim is where its words are
    assert claims == [(159, "controllable", "controllable"), (176, "unstable", "unstable"),
                      (227, "controllable", "controllable")]


def test_a_prose_claim_takes_its_polarity_from_the_document():
    """A negation a few words before the claim's words turns it round, one in another clause or
    further away does not; a sentence over two lines is read whole; questions and lead-ins claim
    nothing; a line saying both is not audited. The truth (m = 1 kg, l = 1 m): controllable from
    the force, the upright equilibrium unstable."""
    text = "\n".join([
        "Is the system controllable?", "Checking whether the system is stable:", "",
        "It is not surprising that the system is controllable.", "",
        "The open loop is not", "stable; the system cannot be controlled.", "",
        "It falls, it is stable."])
    elements = derivation_elements(read_document("claims.md", text), load_map())
    assert [(e.line, e.name, e.printed) for e in elements if isinstance(e, Element)] == [
        (4, "controllable", True), (7, "controllable", False), (7, "unstable", True)]
    (both,) = [e for e in elements if isinstance(e, NotAudited)]
    assert (both.line, both.name, both.reason) == (9, "unstable", "the line says both unstable and stable")
    records = audit.audit_derivation(Path("claims.md"), text=text)
    assert [(r.extra["line"], r.element, r.verdict, r.extra["finding"]) for r in records] == [
        (4, "controllable", Verdict.PASS, "agrees"), (7, "controllable", Verdict.FAIL, "erratum"),
        (7, "unstable", Verdict.PASS, "agrees"), (9, "unstable", Verdict.ERROR, "not audited")]
    assert records[1].message.startswith("says not controllable, the truth is controllable")


def test_a_map_claim_without_words_is_refused_naming_its_key(tmp_path):
    derivation_map = tmp_path / "claims.toml"
    derivation_map.write_text(DEFAULT_MAP.read_text().replace('asserts = ["controllable", "controlled"]\n', ""))
    with pytest.raises(DerivationMapError, match=r"claims.toml: claim\[0\]\.asserts must be a list of words"):
        load_map(derivation_map)


def test_a_claim_after_a_wrong_printed_output_is_its_consequence():
    """The gantry's rank printed 5 (line 223) and the claim under it turned round to match: the
    claim follows from the printed rank, so it is that erratum's consequence, not a second one."""
    text = edited(edited(corrected_text(), 223, "ans = 6", "ans = 5"), 226, "This too is controllable",
                  "This is not controllable")
    records = audit_text(text)
    assert by_finding(records, "erratum") == {(223, "rank")}
    (claim,) = [r for r in records if r.extra["line"] == 226]
    assert (claim.verdict, claim.extra["finding"], claim.extra["consequence_of"]) == (
        Verdict.FAIL, "consequence", [223])


# ---------------------------------------------------------------------------------------------
# Documents that cannot be read, elements that cannot be classified
# ---------------------------------------------------------------------------------------------

def test_another_document_in_the_notation_is_audited_at_its_own_lines():
    """A display over several lines, an aligned equation, and the assumptions it states."""
    text = "\n".join([
        "# Another derivation", "", "- $m_1 = m_2 = m_3 = 1\\text{kg}$", "- $l_1 = l_2 = 1\\text{m}$", "",
        "$$", "PE = 2g c_1 + g c_{12}", "$$", "",
        r"$$\begin{aligned} F = & 3\ddot{x} + 2c_1\ddot{\theta}_1 - 2s_1\dot{\theta}_1^2 \\ "
        r"& + c_{12}(\ddot{\theta}_1 + \ddot{\theta}_2) - s_{12}(\dot{\theta}_1 + \dot{\theta}_2)^2 \end{aligned}$$",
        "", "$$PE = 2g c_1$$"])
    records = audit.audit_derivation(Path("another.md"), text=text)
    assert [(r.extra["line"], r.element, r.verdict, r.extra["finding"]) for r in records] == [
        (6, "PE", Verdict.PASS, "agrees"), (10, "F", Verdict.PASS, "agrees"), (12, "PE", Verdict.FAIL, "erratum")]
    assert records[0].extra["source_text"] == "$$\nPE = 2g c_1 + g c_{12}\n$$"
    assert "m1 = 1 kg" in records[0].extra["parameters"]


def test_unparsable_equation_is_an_error_naming_its_line():
    text = edited(DOCUMENT_TEXT, 65, r"} = 3\ddot{x}", r"} = 3\ddot{x} + \frac{3}{")
    with pytest.raises(DerivationSyntaxError) as raised:
        read_document("broken.md", text)
    assert raised.value.line == 65 and str(raised.value).startswith("broken.md:65: cannot parse the equation")


def test_unclosed_display_and_bad_matlab_output_name_their_lines():
    with pytest.raises(DerivationSyntaxError, match=r"^x.md:3: display equation opened by \$\$ is never closed"):
        read_document("x.md", "# T\n\n$$F = 3\\ddot{x}\n")
    with pytest.raises(DerivationSyntaxError, match=r"^x.md:3: MATLAB output is not a row of numbers"):
        read_document("x.md", "```\n>> eig(A)\n0 zero\n```\n")


def test_an_unclassifiable_element_is_listed_as_not_audited():
    text = "## Notes\n\n$$Q = x + 1$$\n\n$$F = 3\\ddot{x}$$\n"
    records = audit.audit_derivation(Path("notes.md"), text=text)
    assert [(r.extra["line"], r.verdict, r.extra["finding"]) for r in records] == [
        (3, Verdict.ERROR, "not audited"), (5, Verdict.FAIL, "erratum")]
    assert "not audited" in records[0].message and "Q" in records[0].message
    elements = derivation_elements(read_document("notes.md", text), load_map())
    assert isinstance(elements[0], NotAudited) and elements[0].line == 3


@pytest.fixture()
def stubbed_fmu(tmp_path, monkeypatch) -> Path:
    """An FMU file for ``dipc validate`` whose checks are stubbed at their two entry points (it
    passes the archive check; the checks give one passing record naming the derivation they were
    handed): the command runs the audit only. (It runs in a child process: the record carries
    what the stub saw.)"""
    fmu = tmp_path / "stub.fmu"
    fmu.write_bytes(b"")

    def checks(path, **options):
        seen = CheckRecord("stub", "fmu:stub", "derivation", None, str(options.get("derivation")), None, Verdict.PASS)
        return FmuCheckResult(path, "inverted", "CoSimulation", [seen], {})
    monkeypatch.setattr("fmu.archive.check_fmu", lambda path: None)
    monkeypatch.setattr("validation.fmu_checks.run_fmu_checks", checks)
    return fmu


def test_the_command_the_report_junit_and_the_summary_tell_the_same_counts(tmp_path, stubbed_fmu, capsys):
    """One account of the committed document everywhere: its errata and consequences (above),
    the rank printed without its value, and line 97 (MΘ̈ = C + G + T) a structural line."""
    out = tmp_path / "out"
    assert main(["validate", "--fmu", str(stubbed_fmu), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    build_report(out)
    told = (f"{len(ERRATA) + len(CONSEQUENCES)} disagreeing ({len(ERRATA)} errata, {len(CONSEQUENCES)} consequences "
            "of them), 1 printed without its value, 1 structural line (not a checkable claim)")
    summary = json.loads((out / "summary.json").read_text())["derivation_findings"]
    assert summary["in_words"].endswith(told) and summary["in_words"] in printed
    assert html.escape(summary["in_words"]) in (out / "report.html").read_text()
    assert f'name="in_words" value="{html.escape(summary["in_words"])}"' in (out / "junit.xml").read_text()
    audited = summary["agreeing"] + summary["disagreeing"] + summary["not_printed"] + summary["not_checkable"]
    assert audited == summary["elements_audited"]


def test_dipc_validate_audits_the_given_derivation(tmp_path, stubbed_fmu, capsys):
    document = tmp_path / "corrected.md"
    document.write_text(corrected_text())
    status = main(["validate", "--derivation", str(document), "--fmu", str(stubbed_fmu), "--out", str(tmp_path / "out")])
    assert status == 0
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    audited = [CheckRecord.from_json(r) for r in results["records"] if r["name"] == "audit"]
    assert audited and not [r for r in audited if r.verdict is Verdict.FAIL]
    # the FMU's eigenvalues are compared with this document's printed ones
    assert [r["measured"] for r in results["records"] if r["name"] == "stub"] == [str(document)]
    assert {r.extra["document"] for r in audited} == {str(document)}
    assert "0 errata" in capsys.readouterr().out
    assert results["provenance"]["command"][-2:] == ["--derivation", str(document)]


def test_report_quotes_and_links_the_line_of_each_disagreement(tmp_path, stubbed_fmu):
    out = tmp_path / "out"
    assert main(["validate", "--fmu", str(stubbed_fmu), "--out", str(out)]) == 0
    build_report(out)
    page = (out / "report.html").read_text()
    for line in (79, 108, 134, 138):
        assert f'href="file://{DEFAULT_DOCUMENT}#L{line}">line {line}</a>' in page
    quoted = html.escape(DOCUMENT_TEXT.split("\n")[78].strip(), quote=False)
    assert f'<code class="source">{quoted}</code>' in page
    assert "line 116</a>: consequence" in page and "line 79</a>: erratum" in page


def test_dipc_validate_refuses_an_unparsable_derivation(tmp_path, capsys):
    document = tmp_path / "broken.md"
    document.write_text(edited(DOCUMENT_TEXT, 116, r"\begin{bmatrix} 3 &", r"\begin{bmatrix} 3 & &"))
    status = main(["validate", "--derivation", str(document), "--fmu", str(document), "--out", str(tmp_path)])
    assert status == 2
    assert f"{document}:116: cannot parse the equation" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# Campaigns
# ---------------------------------------------------------------------------------------------

def audit_campaign(folder: Path, settings: str = ""):
    """An audit-only campaign file in ``folder`` with these ``[campaign]`` settings, loaded."""
    path = folder / "audit.toml"
    path.write_text(f'[campaign]\n{settings}\n\n[[scenarios]]\nname = "audit"\nchecks = ["audit"]\n')
    return load_campaign(path)


def test_a_campaign_audits_the_derivation_its_file_names(tmp_path):
    """``[campaign] derivation``, relative to the campaign file: a corrected copy gives no
    disagreement; without the key, the committed document gives its errata."""
    (tmp_path / "mine").mkdir()
    corrected = tmp_path / "mine" / "corrected.md"
    corrected.write_text(corrected_text())
    (scenario,) = audit_campaign(tmp_path, 'derivation = "mine/corrected.md"').scenarios
    audited = [r for r in execute_scenario(scenario).records if r.name == "audit"]
    assert audited and {r.extra["document"] for r in audited} == {str(corrected)}
    assert [(r.extra["line"], r.element) for r in audited if r.verdict is Verdict.FAIL] == []

    (default,) = audit_campaign(tmp_path).scenarios
    assert default.derivation.path == DEFAULT_DOCUMENT
    audited = [r for r in execute_scenario(default).records if r.name == "audit"]
    assert {(r.extra["line"], r.element) for r in audited if r.verdict is Verdict.FAIL} == ERRATA | set(CONSEQUENCES)


def test_an_edited_derivation_or_map_reruns_the_campaigns_audit(tmp_path):
    """The audit scenario's id (what a resumed campaign skips by) holds the document's and its
    map's content, not their path."""
    document = tmp_path / "mine.md"
    document.write_text(DOCUMENT_TEXT)
    settings = 'derivation = "mine.md"'
    first = audit_campaign(tmp_path, settings).scenarios[0].id
    assert first == audit_campaign(tmp_path, settings).scenarios[0].id
    document.write_text(corrected_text())
    corrected = audit_campaign(tmp_path, settings).scenarios[0].id
    document.with_suffix(".toml").write_text(DEFAULT_MAP.read_text() + "\n# its own map\n")
    own_map = audit_campaign(tmp_path, settings).scenarios[0].id
    assert len({first, corrected, own_map}) == 3


def test_a_campaign_naming_a_missing_derivation_is_refused_at_load(tmp_path):
    with pytest.raises(CampaignError) as raised:
        audit_campaign(tmp_path, 'derivation = "absent.md"')
    assert raised.value.problems == [f"audit.toml: campaign.derivation: file not found: {tmp_path / 'absent.md'}"]
