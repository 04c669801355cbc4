"""Tests of the encoded hand derivation (validation/derivation.py) and its audit
(validation/audit.py).

The known disagreements are confirmed twice: by the audit (symbolic, element by element) and
here, independently, with the truth's numeric API or a hand computation at m = 1 kg, l = 1 m.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import sympy as sp

from validation import audit, derivation, truth
from validation.derivation import Quantity
from validation.records import CheckRecord, Verdict
from validation.truth import PlantParameters

#: (stage, element, fragment of the message naming the difference), as confirmed by the truth.
KNOWN_DISAGREEMENTS = [
    pytest.param("L_restated_T2", "L_restated_T2", "extra term -g*s12", id="L_restated_T2-gs12"),
    pytest.param("T2_definition", "T2_definition", "extra term c12*g",
                 id="T2_definition-follows-from-L_restated_T2"),
    pytest.param("rearranged", "F_rearranged", "sign of the term -s12*(th1d + th2d)**2 flipped",
                 id="F_rearranged-s12-sign"),
    pytest.param("matrix_form", "C[0]", "sign of the term s12*(th1d + th2d)**2 flipped", id="C0-s12-sign"),
    pytest.param("matrix_form", "C[2]", "term -s2*th1d**2 missing", id="C2-wrong-terms"),
    pytest.param("linearised_solved", "invM_G[1][2]", "sign of the term -g flipped", id="invMG12-sign"),
    pytest.param("state_space", "A[4][2]", "sign of the term -g flipped", id="A42-sign"),
]
KNOWN_FAILURES = {tuple(case.values[:2]) for case in KNOWN_DISAGREEMENTS}
#: The inverted case's controllability rank is not printed (the command is shown without output).
KNOWN_ERRORS = {("matlab_inverted", "rank")}


@pytest.fixture(scope="module")
def stages() -> tuple:
    return derivation.hand_derivation_stages()


@pytest.fixture(scope="module")
def audit_records() -> list[CheckRecord]:
    return audit.audit_derivation()


@pytest.fixture(scope="module")
def record_of(audit_records):
    """Look up the single record of (stage, element)."""
    table = {(r.stage, r.element): r for r in audit_records}
    assert len(table) == len(audit_records), "one record per element"
    return lambda stage, element: table[(stage, element)]


@pytest.fixture(scope="module")
def unit_plant() -> PlantParameters:
    """The derivation's plant: m1 = m2 = m3 = 1 kg, l1 = l2 = 1 m, g = 9.8 m/s^2."""
    return PlantParameters()


def _stage(stages, name: str) -> derivation.Stage:
    return next(stage for stage in stages if stage.name == name)


def _with_printed(stage: derivation.Stage, element_name: str, printed) -> derivation.Stage:
    """A copy of ``stage`` with one element's printed content replaced."""
    elements = tuple(dataclasses.replace(e, printed=printed) if e.name == element_name else e
                     for e in stage.elements)
    return dataclasses.replace(stage, elements=elements)


# ---------------------------------------------------------------------------------------------
# Coverage and record shape
# ---------------------------------------------------------------------------------------------

def test_every_printed_element_has_exactly_one_verdict(stages, audit_records):
    printed = [(stage.name, element.name) for stage in stages for element in stage.elements]
    audited = [(record.stage, record.element) for record in audit_records]
    assert sorted(audited) == sorted(printed)
    assert len(set(printed)) == len(printed)


def test_every_stage_has_location_and_parameter_note(stages):
    for stage in stages:
        assert stage.location and stage.elements, stage.name
        assert "l1 = 1 m" in stage.parameter_note, stage.name
    assert "symbolic: m1, m2, m3, g" in _stage(stages, "KE_definition").parameter_note
    assert "m1 = 1 kg" in _stage(stages, "matrix_form").parameter_note
    assert "symbolic: g" in _stage(stages, "state_space").parameter_note
    assert "g = 9.8 m/s^2; symbolic: none" in _stage(stages, "matlab_inverted").parameter_note
    assert _stage(stages, "matlab_gantry").configuration == "gantry"


def test_records_are_derivation_findings_and_serialisable(audit_records):
    for record in audit_records:
        assert record.name == "audit" and record.fmu_check is False and record.scenario == ""
        assert CheckRecord.from_json(json.loads(json.dumps(record.to_json()))) == record


# ---------------------------------------------------------------------------------------------
# Verdicts
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("stage, element, symptom", KNOWN_DISAGREEMENTS)
def test_known_disagreement_is_a_fail_at_that_element(record_of, stage, element, symptom):
    record = record_of(stage, element)
    assert record.verdict is Verdict.FAIL
    assert symptom in record.message
    assert record.expected != record.measured


def test_no_other_element_fails(audit_records):
    failures = {(r.stage, r.element) for r in audit_records if r.verdict is Verdict.FAIL}
    errors = {(r.stage, r.element) for r in audit_records if r.verdict is Verdict.ERROR}
    assert failures == KNOWN_FAILURES
    assert errors == KNOWN_ERRORS


@pytest.mark.parametrize("stage, element", [
    ("positions", "x3"), ("velocities", "xdot3"), ("KE_definition", "KE_definition"),
    ("KE_simplified", "KE_simplified"), ("PE_simplified", "PE_simplified"),
    ("L_restated_F", "L_restated_F"), ("T1_expanded", "T1_expanded"),
    ("T2_dt_line", "T2_dt_line.gradient"), ("rearranged", "T2_rearranged"),
    ("matrix_form", "M[0][0]"), ("matrix_form", "M[1][1]"), ("matrix_form", "C[1]"),
    ("matrix_form", "G[1]"), ("small_angle", "s1"), ("linearised_gravity_matrix", "G[1][1]"),
    ("matlab_inverted", "A[4][2]"), ("matlab_inverted", "eig[2]"),
    ("matlab_inverted", "controllable"), ("matlab_inverted", "unstable"),
    ("matlab_gantry", "A[3][1]"), ("matlab_gantry", "eig[4]"), ("matlab_gantry", "rank"),
], ids=lambda value: value)
def test_correct_element_passes(record_of, stage, element):
    assert record_of(stage, element).verdict is Verdict.PASS


def test_unprinted_rank_is_reported_not_guessed(record_of):
    record = record_of("matlab_inverted", "rank")
    assert record.verdict is Verdict.ERROR
    assert record.measured is None and record.expected == 6
    assert "not printed" in record.message


def test_summary_counts_by_stage_and_verdict(audit_records):
    summary = audit.audit_summary(audit_records)
    assert summary["matrix_form"] == {"pass": 16, "fail": 2, "error": 0}
    assert summary["total"] == {"pass": len(audit_records) - len(KNOWN_FAILURES) - 1,
                                "fail": len(KNOWN_FAILURES), "error": 1}
    assert sum(sum(counts.values()) for stage, counts in summary.items()
               if stage != "total") == len(audit_records)


# ---------------------------------------------------------------------------------------------
# Independent confirmation of the disagreements
# ---------------------------------------------------------------------------------------------

def test_truth_confirms_state_space_row_omega1(unit_plant):
    """inv(M0) K by hand: M0 = [[3,3,1],[3,5,2],[1,2,1]] has det 1 and adjugate
    [[1,-1,1],[-1,2,-3],[1,-3,6]]; K = g [[0,0,0],[0,3,1],[0,1,1]]; row 1 = g [0, 3, -1]."""
    g = unit_plant.g
    inverse = np.array([[1, -1, 1], [-1, 2, -3], [1, -3, 6]])
    stiffness = g * np.array([[0, 0, 0], [0, 3, 1], [0, 1, 1]])
    a_matrix, b_matrix = truth.linearisation(unit_plant)
    np.testing.assert_allclose(a_matrix[3:6, 0:3], inverse @ stiffness, atol=1e-12)
    np.testing.assert_allclose(b_matrix[3:6, :], inverse, atol=1e-12)
    assert a_matrix[4, 2] == pytest.approx(-g)


def test_truth_confirms_velocity_vector_terms(unit_plant, stages):
    """Hand computation at theta1 = 0, theta2 = pi/2, thetadot1 = 1, all else 0.

    The links turn rigidly about joint 1: m2 at (0, 1) and m3 at (1, 1) relative to it have
    centripetal accelerations (0, -1) and (-1, -1). With zero accelerations of the coordinates,
    C = -(inertial generalised forces): C[0] = -(sum of m a_x) = +1, and
    C[2] = -(m3 a3 . dr3/dtheta2) = -((-1, -1) . (0, -1)) = -1.
    The printed C[0] = 2 s1 th1d^2 - s12 (th1d + th2d)^2 gives -1 and the printed
    C[2] = s2 th1d th2d - s12 xd (th1d + th2d) gives 0.
    """
    c = truth.velocity_vector([0.0, 0.0, np.pi / 2], [0.0, 1.0, 0.0], unit_plant)
    assert c[0] == pytest.approx(1.0, abs=1e-12)
    assert c[2] == pytest.approx(-1.0, abs=1e-12)
    symbols = derivation.SYMBOLS
    point = {symbols.x: 0, symbols.theta1: 0, symbols.theta2: sp.pi / 2, symbols.xdot: 0,
             symbols.thetadot1: 1, symbols.thetadot2: 0}
    printed = _stage(stages, "matrix_form")
    printed_c0, printed_c2 = (float(printed.element(name).printed.subs(point)) for name in ("C[0]", "C[2]"))
    assert (printed_c0, printed_c2) == (pytest.approx(-1.0, abs=1e-12), pytest.approx(0.0, abs=1e-12))
    assert printed_c0 != pytest.approx(c[0]) and printed_c2 != pytest.approx(c[2])


# ---------------------------------------------------------------------------------------------
# The audit reacts to the printed content
# ---------------------------------------------------------------------------------------------

_TH1, _TH2 = derivation.SYMBOLS.theta1, derivation.SYMBOLS.theta2
_TH1D, _TH2D = derivation.SYMBOLS.thetadot1, derivation.SYMBOLS.thetadot2

#: (stage, element, change of the printed content, verdict after the change).
CORRUPTIONS = [
    pytest.param("matrix_form", "M[1][2]", lambda printed: printed + sp.cos(_TH2), Verdict.FAIL,
                 id="M12-coefficient"),
    pytest.param("KE_simplified", "KE_simplified",
                 lambda printed: printed - sp.cos(_TH2) * _TH1D * (_TH1D + _TH2D), Verdict.FAIL,
                 id="KE-term-dropped"),
    pytest.param("small_angle", "c1", lambda printed: (printed[0], sp.Integer(0)), Verdict.FAIL,
                 id="small-angle-cos"),
    pytest.param("matlab_gantry", "A[4][2]", lambda printed: printed + 0.1, Verdict.FAIL,
                 id="matlab-number"),
    pytest.param("matlab_inverted", "eig[2]", lambda printed: printed - 0.1, Verdict.FAIL,
                 id="matlab-eigenvalue"),
    pytest.param("state_space", "A[4][2]", lambda printed: -printed, Verdict.PASS,
                 id="typo-fixed-passes"),
]


@pytest.mark.parametrize("stage_name, element, change, verdict", CORRUPTIONS)
def test_changed_element_changes_only_its_verdict(stages, record_of, stage_name, element,
                                                  change, verdict):
    stage = _stage(stages, stage_name)
    changed = _with_printed(stage, element, change(stage.element(element).printed))
    by_element = {r.element: r for r in audit.audit_derivation([changed])}
    assert by_element[element].verdict is verdict
    assert by_element[element].verdict is not record_of(stage_name, element).verdict
    for name, record in by_element.items():
        if name != element:
            assert record.verdict is record_of(stage_name, name).verdict, name


def test_monkeypatched_derivation_is_audited(monkeypatch, stages):
    corrupted = _with_printed(_stage(stages, "matrix_form"), "M[0][0]", sp.Integer(2))
    monkeypatch.setattr(derivation, "hand_derivation_stages", lambda: (corrupted,))
    records = audit.audit_derivation()
    record = next(r for r in records if r.element == "M[0][0]")
    assert record.verdict is Verdict.FAIL
    assert (record.expected, record.measured) == ("3", "2")


def test_unevaluable_stage_gives_error_records(stages):
    """A MATLAB stage with an impossible gravity cannot build its plant: ERROR, naming g."""
    stage = _stage(stages, "matlab_gantry")
    broken = dataclasses.replace(stage, fixed_parameters={**stage.fixed_parameters, "g": -9.8})
    records = audit.audit_derivation([broken])
    eigen = [r for r in records if r.element.startswith("eig")]
    assert eigen and all(r.verdict is Verdict.ERROR for r in eigen)
    assert "PlantParameters.g" in eigen[0].message


def test_numeric_fallback_agrees_with_exact_reduction(monkeypatch, stages, record_of):
    """Forcing the random-state comparison everywhere must reproduce the exact verdicts."""
    def not_applicable(difference, model):
        raise sp.PolynomialError("forced numeric comparison")

    monkeypatch.setattr(audit, "_reduces_to_zero", not_applicable)
    chosen = [_stage(stages, name) for name in
              ("L_restated_T2", "T1_expanded", "rearranged", "matrix_form", "state_space")]
    for record in audit.audit_derivation(chosen):
        assert record.tolerance == audit.NUMERIC_RULE
        assert record.verdict is record_of(record.stage, record.element).verdict, record.element


def test_equation_normalisation_accepts_either_side():
    """'F = E' and 'E - F = 0' written as 'E = F' normalise to the same residual."""
    s = derivation.SYMBOLS
    expression = 3 * s.xddot + sp.sin(s.theta1)
    as_lagrange = derivation.PrintedEquation(s.F, expression)
    rearranged = derivation.PrintedEquation(expression, s.F)
    assert sp.simplify(audit._normalised_residual(as_lagrange, s.F)
                       - audit._normalised_residual(rearranged, s.F)) == 0
    assert audit._normalised_residual(derivation.PrintedEquation(expression, 0), s.F) is None


def test_quantities_of_the_printed_elements_are_all_handled(stages):
    used = {element.quantity for stage in stages for element in stage.elements}
    assert used == set(Quantity)
