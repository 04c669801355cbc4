"""Audit of the hand derivation against the first-principles truth.

Every printed element of :func:`validation.derivation.hand_derivation_stages` gets one
:class:`~validation.records.CheckRecord`: PASS when it agrees with the truth
(:mod:`validation.truth`) at the parameters the derivation has fixed at that stage, FAIL with the
differing term named otherwise, ERROR when the derivation prints nothing to check. Findings about
the derivation never fail the FMU (``fmu_check=False``).

How elements are compared
-------------------------
* Symbolic elements: exactly. The difference is expanded into sines and cosines of ``theta1`` and
  ``theta2`` and reduced modulo ``sin^2 + cos^2 = 1``; that remainder is a canonical form (each
  sine appears at most linearly), so it is zero exactly when the difference vanishes
  identically. Should the reduction not apply (a non-polynomial expression), the difference is
  evaluated at 200 seeded random states and parameter values instead (relative tolerance 1e-9:
  far above double-precision round-off of these O(1-100) expressions, far below any real term).
* Equations printed as ``LHS = RHS``: the residual ``LHS - RHS`` is scaled so that the input
  (F, T1 or T2) has coefficient -1 and compared with the truth's Lagrange residual
  ``d/dt(dL/dqdot_i) - dL/dq_i - Q_i``. This treats alike the lines that *are* the Lagrange
  expression (``T1 = ...``) and the rearranged ones (``M qdd = T1 + C + G``).
* MATLAB numbers, printed to 4 decimals: ``|printed - truth| <= 0.5e-4``.
* Eigenvalues: printed and true eigenvalues are paired by minimum total distance, then compared
  like other MATLAB numbers (real and imaginary parts).
"""
from __future__ import annotations

from collections import Counter
from typing import Any, Iterable

import numpy as np
import sympy as sp
from scipy.optimize import linear_sum_assignment

from validation import derivation, truth
from validation.derivation import Element, PrintedEquation, Quantity, Stage
from validation.records import CheckRecord, Verdict

CHECK_NAME = "audit"
RANDOM_POINTS = 200
RANDOM_SEED = 20261213
RELATIVE_TOLERANCE = 1e-9
EXACT_RULE = "exact: difference reduces to 0 modulo sin^2 + cos^2 = 1"
NUMERIC_RULE = (f"relative {RELATIVE_TOLERANCE:g} at {RANDOM_POINTS} seeded random states "
                "(symbolic reduction not applicable)")
FULL_RANK = 6


# ---------------------------------------------------------------------------------------------
# Translation between the derivation's notation and the truth's
# ---------------------------------------------------------------------------------------------

def _exact(value: float) -> sp.Rational:
    """A printed decimal as the exact rational it denotes (9.8 -> 49/5)."""
    return sp.Rational(str(value))


def _fixed_values(model: truth.SymbolicModel, stage: Stage) -> dict:
    return {model.parameters[name]: _exact(value) for name, value in stage.fixed_parameters.items()}


def _to_truth_symbols(expr: Any, model: truth.SymbolicModel, stage: Stage) -> sp.Expr:
    """Rewrite a printed expression in the truth's symbols, at the stage's fixed parameters."""
    s = derivation.SYMBOLS
    mapping = dict(zip(s.q + s.qdot + s.qddot + s.inputs, model.q + model.qdot + model.qddot
                       + model.inputs))
    mapping.update({getattr(s, name): model.parameters[name] for name in ("m1", "m2", "m3", "g")})
    known = {**model.positions, **model.velocities}
    mapping.update({symbol: known[key] for symbol, key in stage.placeholders.items()})
    return sp.sympify(expr).xreplace(mapping).xreplace(_fixed_values(model, stage))


def _shorthand(model: truth.SymbolicModel) -> dict:
    """The derivation's shorthand (s1, c12, th1d, ...) for the truth's functions and symbols."""
    th1, th2 = model.q[1:]
    trig = {sp.sin(th1): "s1", sp.cos(th1): "c1", sp.sin(th2): "s2", sp.cos(th2): "c2",
            sp.sin(th1 + th2): "s12", sp.cos(th1 + th2): "c12"}
    names = dict(zip(model.q + model.qdot + model.qddot,
                     ("x", "th1", "th2", "xd", "th1d", "th2d", "xdd", "th1dd", "th2dd")))
    return {key: sp.Symbol(value) for key, value in {**trig, **names}.items()}


def _term(expr: sp.Expr, model: truth.SymbolicModel) -> sp.Expr:
    return sp.sympify(expr).xreplace(_shorthand(model))


def _term_string(expr: sp.Expr, model: truth.SymbolicModel) -> str:
    return str(_term(expr, model))


# ---------------------------------------------------------------------------------------------
# The truth's counterpart of each printed quantity
# ---------------------------------------------------------------------------------------------

def _zero_state(model: truth.SymbolicModel) -> dict:
    return {symbol: 0 for symbol in model.q + model.qdot}


def _first_order_part(expr: sp.Expr, model: truth.SymbolicModel) -> sp.Expr:
    """Taylor expansion of ``expr`` to first order in the state about the zero state."""
    scale = sp.Dummy("scale")
    scaled = expr.subs({symbol: scale * symbol for symbol in model.q + model.qdot},
                       simultaneous=True)
    return sp.series(scaled, scale, 0, 2).removeO().subs(scale, 1)


def _gravity_stiffness(model: truth.SymbolicModel, index: tuple) -> sp.Expr:
    return sp.diff(model.gravity_vector[index[0]], model.q[index[1]]).subs(_zero_state(model))


#: For each printed quantity, the truth's expression (all parameters symbolic) at an index.
_TRUTH_OF = {
    Quantity.POSITION: lambda model, key: model.positions[key],
    Quantity.VELOCITY: lambda model, key: model.velocities[key],
    Quantity.KINETIC_ENERGY: lambda model, _: model.kinetic_energy,
    Quantity.POTENTIAL_ENERGY: lambda model, _: model.potential_energy,
    Quantity.LAGRANGIAN: lambda model, _: model.lagrangian,
    Quantity.MOMENTUM: lambda model, index: sp.diff(model.lagrangian, model.qdot[index[0]]),
    Quantity.COORDINATE_GRADIENT: lambda model, index: sp.diff(model.lagrangian,
                                                               model.q[index[0]]),
    Quantity.LAGRANGE_EQUATION: lambda model, index: model.lagrange_residuals[index[0]],
    Quantity.MASS_MATRIX: lambda model, index: model.mass_matrix[index],
    Quantity.VELOCITY_VECTOR: lambda model, index: model.velocity_vector[index[0]],
    Quantity.GRAVITY_VECTOR: lambda model, index: model.gravity_vector[index[0]],
    Quantity.INPUT_VECTOR: lambda model, index: model.inputs[index[0]],
    Quantity.LINEARISED_MASS_MATRIX: lambda model, index: model.mass_matrix[index].subs(
        _zero_state(model)),
    Quantity.LINEARISED_GRAVITY_VECTOR: lambda model, index: _first_order_part(
        model.gravity_vector[index[0]], model),
    Quantity.GRAVITY_STIFFNESS: _gravity_stiffness,
    Quantity.ACCELERATION_STIFFNESS: lambda model, index: model.A[3 + index[0], index[1]],
    Quantity.FORCE_GAIN: lambda model, index: model.B[3 + index[0], 0],
    Quantity.STATE_MATRIX: lambda model, index: model.A[index],
    Quantity.FORCE_INPUT_MATRIX: lambda model, index: model.B[index[0], 0],
}


def _truth_expression(model: truth.SymbolicModel, element: Element, stage: Stage) -> sp.Expr:
    """The truth's expression for what ``element`` claims to be, at the stage's parameters."""
    return sp.sympify(_TRUTH_OF[element.quantity](model, element.index)).xreplace(
        _fixed_values(model, stage))


# ---------------------------------------------------------------------------------------------
# Deciding whether a difference vanishes
# ---------------------------------------------------------------------------------------------

def _reduces_to_zero(difference: sp.Expr, model: truth.SymbolicModel) -> bool:
    """Exact zero test: canonical remainder modulo sin^2 + cos^2 = 1 of both angles.

    Raises
    ------
    sympy.PolynomialError
        If the difference is not a polynomial in sines and cosines of theta1 and theta2 (with
        coefficients rational in the other symbols).
    """
    expanded = sp.expand(sp.expand_trig(difference))
    if expanded == 0:
        return True
    sines, cosines = sp.symbols("sine1 sine2"), sp.symbols("cosine1 cosine2")
    trig = {}
    for angle, sine, cosine in zip(model.q[1:], sines, cosines):
        trig[sp.sin(angle)] = sine
        trig[sp.cos(angle)] = cosine
    numerator = sp.numer(sp.together(expanded.xreplace(trig)))
    if numerator.atoms(sp.sin, sp.cos):
        raise sp.PolynomialError("trigonometric terms beyond sin/cos of theta1, theta2")
    for sine, cosine in zip(sines, cosines):
        numerator = sp.rem(numerator, sine ** 2 + cosine ** 2 - 1, sine)
    return sp.expand(numerator) == 0


def _vanishes_at_random_states(expected: sp.Expr, measured: sp.Expr,
                               model: truth.SymbolicModel) -> bool:
    """Numeric zero test at seeded random states and positive parameter values."""
    free = sorted(expected.free_symbols | measured.free_symbols, key=str)
    rng = np.random.default_rng(RANDOM_SEED)
    # Parameters are positive; states, accelerations and inputs take either sign, and angles
    # cover the full circle, so that no sign-dependent term can hide.
    low = np.array([0.2 if symbol.is_positive else -3.0 for symbol in free])
    samples = rng.uniform(low, 3.0, size=(RANDOM_POINTS, len(free)))
    angle_columns = [k for k, symbol in enumerate(free) if symbol in model.q[1:]]
    samples[:, angle_columns] = rng.uniform(-np.pi, np.pi, size=(RANDOM_POINTS, len(angle_columns)))
    evaluate_expected = sp.lambdify(free, expected, "numpy")
    evaluate_measured = sp.lambdify(free, measured, "numpy")
    for point in samples:
        e, m = complex(evaluate_expected(*point)), complex(evaluate_measured(*point))
        if abs(e - m) > RELATIVE_TOLERANCE * max(1.0, abs(e), abs(m)):
            return False
    return True


def _agrees(expected: sp.Expr, measured: sp.Expr, model: truth.SymbolicModel) -> tuple[bool, str]:
    """Whether two expressions are identical, and the rule that decided it."""
    try:
        return _reduces_to_zero(measured - expected, model), EXACT_RULE
    except sp.PolynomialError:
        return _vanishes_at_random_states(expected, measured, model), NUMERIC_RULE


def _describe_difference(expected: sp.Expr, measured: sp.Expr, model: truth.SymbolicModel) -> str:
    """Name the terms by which ``measured`` differs from ``expected``, in the shorthand.

    Each monomial of the expanded difference is classified against the expected expression:
    a sign flip (difference = -2 x expected term), a missing term (= -expected term) or an
    extra term; terms of one class are factored together (``-s12*(th1d + th2d)**2``).
    """
    expected_terms = sp.expand(_term(expected, model)).as_coefficients_dict()
    difference = sp.expand(_term(measured, model) - _term(expected, model))
    templates = {"flipped": "sign of the term {} flipped", "missing": "term {} missing",
                 "extra": "extra term {}"}
    classes = {label: [] for label in templates}
    for monomial, coefficient in difference.as_coefficients_dict().items():
        in_expected = expected_terms.get(monomial, 0)
        if in_expected != 0 and coefficient == -2 * in_expected:
            classes["flipped"].append(in_expected * monomial)
        elif in_expected != 0 and coefficient == -in_expected:
            classes["missing"].append(in_expected * monomial)
        else:
            classes["extra"].append(coefficient * monomial)
    parts = [templates[label].format(sp.factor(sp.Add(*terms)))
             for label, terms in classes.items() if terms]
    return "; ".join(parts) + f" (measured - expected = {sp.factor(difference)})"


# ---------------------------------------------------------------------------------------------
# Records
# ---------------------------------------------------------------------------------------------

def _record(stage: Stage, element: Element, expected: Any, measured: Any, tolerance: Any,
            verdict: Verdict, message: str, extra: dict | None = None) -> CheckRecord:
    return CheckRecord(
        name=CHECK_NAME, stage=stage.name, element=element.name, expected=expected,
        measured=measured, tolerance=tolerance, verdict=verdict, message=message,
        fmu_check=False,
        extra={"location": stage.location, "parameters": stage.parameter_note,
               "configuration": stage.configuration, "quantity": element.quantity.value,
               **({"note": element.note} if element.note else {}), **(extra or {})})


def _normalised_residual(equation: PrintedEquation, input_symbol: sp.Symbol) -> sp.Expr | None:
    """``LHS - RHS`` scaled so that the input has coefficient -1 (None if it is absent).

    The printed grouping is kept (no expansion) so that the measured term stays readable.
    """
    coefficient = sp.diff(sp.expand(equation.residual), input_symbol)
    if coefficient == 0 or coefficient.free_symbols:
        return None
    return -equation.residual / coefficient


def _comparison_record(stage: Stage, element: Element, model: truth.SymbolicModel,
                       expected: sp.Expr, measured: sp.Expr, extra: dict | None = None
                       ) -> CheckRecord:
    agrees, rule = _agrees(expected, measured, model)
    if agrees:
        message = "agrees with the truth"
    else:
        message = _describe_difference(expected, measured, model)
        if element.note:
            message += f"; {element.note}"
    return _record(stage, element, _term_string(expected, model), _term_string(measured, model),
                   rule, Verdict.PASS if agrees else Verdict.FAIL, message, extra)


def _equation_record(stage: Stage, element: Element, model: truth.SymbolicModel) -> CheckRecord:
    equation = PrintedEquation(_to_truth_symbols(element.printed.lhs, model, stage),
                               _to_truth_symbols(element.printed.rhs, model, stage))
    printed_line = {"printed_line": f"{_term_string(equation.lhs, model)} = "
                                    f"{_term_string(equation.rhs, model)}"}
    expected = _truth_expression(model, element, stage)
    input_symbol = model.inputs[element.index[0]]
    measured = _normalised_residual(equation, input_symbol)
    if measured is None:
        return _record(stage, element, _term_string(expected, model),
                       _term_string(equation.residual, model), EXACT_RULE, Verdict.FAIL,
                       f"the input {input_symbol} does not appear with a constant coefficient",
                       printed_line)
    return _comparison_record(stage, element, model, expected, measured, printed_line)


def _symbolic_record(stage: Stage, element: Element, model: truth.SymbolicModel) -> CheckRecord:
    if element.quantity is Quantity.LAGRANGE_EQUATION:
        return _equation_record(stage, element, model)
    if element.quantity is Quantity.SMALL_ANGLE_RULE:
        # The truth of an approximation rule is the first-order Taylor part of its exact side.
        exact, approximation = (_to_truth_symbols(part, model, stage) for part in element.printed)
        return _comparison_record(stage, element, model, _first_order_part(exact, model),
                                  approximation)
    return _comparison_record(stage, element, model, _truth_expression(model, element, stage),
                              _to_truth_symbols(element.printed, model, stage))


def _rounding_tolerance(decimals: int) -> float:
    return 0.5 * 10.0 ** (-decimals)


def _numeric_record(stage: Stage, element: Element, model: truth.SymbolicModel) -> CheckRecord:
    expected = float(_truth_expression(model, element, stage))
    measured = float(element.printed)
    tolerance = _rounding_tolerance(element.decimals)
    agrees = abs(measured - expected) <= tolerance
    if agrees:
        message = f"agrees with the truth to the {element.decimals} printed decimals"
    elif expected != 0 and abs(measured + expected) <= tolerance:
        message = f"sign flipped: printed {measured:g}, truth {expected:.6g}"
    else:
        message = f"printed {measured:g}, truth {expected:.6g} (difference {measured - expected:+.4g})"
    return _record(stage, element, expected, measured,
                   f"|printed - truth| <= {tolerance:g} (printed to {element.decimals} decimals)",
                   Verdict.PASS if agrees else Verdict.FAIL, message)


def _numeric_plant(stage: Stage) -> truth.PlantParameters:
    return truth.PlantParameters(**stage.fixed_parameters, configuration=stage.configuration)


def _eigenvalue_records(stage: Stage, elements: list[Element]) -> list[CheckRecord]:
    """Pair printed and true eigenvalues by minimum total distance, then compare each pair."""
    a_matrix, _ = truth.linearisation(_numeric_plant(stage))
    true_values = np.linalg.eigvals(a_matrix)
    printed = np.array([complex(element.printed) for element in elements])
    rows, columns = linear_sum_assignment(np.abs(printed[:, None] - true_values[None, :]))
    records = []
    for row, column in zip(rows, columns):
        element, expected = elements[row], true_values[column]
        # The double zero eigenvalue comes out exactly 0 here (the x column of A is zero); any
        # Jordan-block splitting would in any case be far inside the printed resolution.
        tolerance = _rounding_tolerance(element.decimals)
        difference = printed[row] - expected
        agrees = max(abs(difference.real), abs(difference.imag)) <= tolerance
        message = ("agrees with the truth to the printed decimals" if agrees
                   else f"printed {printed[row]:.4f}, nearest unpaired true eigenvalue "
                        f"{expected:.6f}")
        records.append(_record(stage, element, f"{expected:.6f}", f"{printed[row]:.4f}",
                               f"|re|, |im| of printed - truth <= {tolerance:g}",
                               Verdict.PASS if agrees else Verdict.FAIL, message))
    return records


def _force_controllability_rank(stage: Stage, model: truth.SymbolicModel) -> int:
    """Exact rank of [B, AB, ..., A^5 B] with B the force column, in rational arithmetic."""
    fixed = _fixed_values(model, stage)
    a_matrix, b_column = model.A.xreplace(fixed), model.B[:, 0].xreplace(fixed)
    blocks = [b_column]
    for _ in range(5):
        blocks.append(a_matrix * blocks[-1])
    return sp.Matrix.hstack(*blocks).rank()


def _claim_record(stage: Stage, element: Element, model: truth.SymbolicModel) -> CheckRecord:
    if element.quantity is Quantity.UNSTABLE_CLAIM:
        a_matrix, _ = truth.linearisation(_numeric_plant(stage))
        largest_real_part = float(np.max(np.linalg.eigvals(a_matrix).real))
        true_claim = truth.has_unstable_mode(a_matrix)
        detail = f"largest real part of eig(A) = {largest_real_part:.4f}"
    else:
        rank = _force_controllability_rank(stage, model)
        true_claim = rank == FULL_RANK
        detail = f"rank of [B, AB, ..., A^5 B] (force column) = {rank}"
    agrees = true_claim == element.printed
    return _record(stage, element, true_claim, element.printed, "exact",
                   Verdict.PASS if agrees else Verdict.FAIL,
                   ("claim holds: " if agrees else "claim is false: ") + detail)


def _rank_record(stage: Stage, element: Element, model: truth.SymbolicModel) -> CheckRecord:
    rank = _force_controllability_rank(stage, model)
    if element.printed is None:
        return _record(stage, element, rank, None, "exact", Verdict.ERROR,
                       f"not printed ({element.note}); the truth's rank is {rank}")
    agrees = int(element.printed) == rank
    return _record(stage, element, rank, int(element.printed), "exact",
                   Verdict.PASS if agrees else Verdict.FAIL,
                   "agrees with the truth" if agrees else f"printed {element.printed}, truth {rank}")


def _error_record(stage: Stage, element: Element, error: Exception) -> CheckRecord:
    return _record(stage, element, None, repr(element.printed), None, Verdict.ERROR,
                   f"could not be evaluated: {error!r}")


def _element_record(stage: Stage, element: Element, model: truth.SymbolicModel) -> CheckRecord:
    if element.quantity is Quantity.CONTROLLABILITY_RANK:
        return _rank_record(stage, element, model)
    if element.quantity in (Quantity.CONTROLLABLE_CLAIM, Quantity.UNSTABLE_CLAIM):
        return _claim_record(stage, element, model)
    if element.decimals is not None:
        return _numeric_record(stage, element, model)
    return _symbolic_record(stage, element, model)


def _stage_records(stage: Stage) -> list[CheckRecord]:
    model = truth.symbolic_model(stage.configuration)
    records = []
    # One bad element must not hide the verdicts of the others: failures to evaluate become
    # ERROR records.
    for element in stage.elements:
        if element.quantity is Quantity.EIGENVALUE:
            continue
        try:
            records.append(_element_record(stage, element, model))
        except Exception as error:
            records.append(_error_record(stage, element, error))
    eigenvalues = [e for e in stage.elements if e.quantity is Quantity.EIGENVALUE]
    if eigenvalues:
        try:
            records.extend(_eigenvalue_records(stage, eigenvalues))
        except Exception as error:
            records.extend(_error_record(stage, element, error) for element in eigenvalues)
    return records


def audit_derivation(stages: Iterable[Stage] | None = None) -> list[CheckRecord]:
    """Check every printed element of the hand derivation against the truth.

    Parameters
    ----------
    stages : iterable of Stage, optional
        Stages to audit; by default all of :func:`validation.derivation.hand_derivation_stages`.

    Returns
    -------
    list of CheckRecord
        One record per printed element, in the derivation's order (eigenvalues after the other
        elements of their stage), with ``name="audit"`` and ``fmu_check=False``. ``expected``
        is the truth's term and ``measured`` the printed one, as strings in the derivation's
        shorthand (s1, c12, th1d, ...) or as numbers for the MATLAB blocks.
    """
    if stages is None:
        stages = derivation.hand_derivation_stages()
    return [record for stage in stages for record in _stage_records(stage)]


def audit_summary(records: Iterable[CheckRecord]) -> dict[str, dict[str, int]]:
    """Count audit records by stage and verdict.

    Parameters
    ----------
    records : iterable of CheckRecord
        Records from :func:`audit_derivation`.

    Returns
    -------
    dict
        ``{stage: {"pass": n, "fail": n, "error": n}}`` in the order stages first appear, plus
        ``"total"`` over all stages.
    """
    counts: dict[str, Counter] = {}
    for record in records:
        counts.setdefault(record.stage, Counter())[record.verdict.value] += 1
    total = sum(counts.values(), Counter())
    return {stage: {verdict.value: counter[verdict.value] for verdict in Verdict}
            for stage, counter in {**counts, "total": total}.items()}
