"""Audit of a hand derivation document against the first-principles truth.

The document (default: the suite's ``validation/derivations/hand-derivation.md``) is parsed
(:mod:`validation.derivation_document`) and its printed claims classified
(:mod:`validation.derivation_claims`); every printed element then gets one
:class:`~validation.records.CheckRecord`, carrying its line and printed text (``extra["line"]``,
``extra["source_text"]``):

* its **verdict** against the truth (:mod:`validation.truth`) at the parameters the element has
  fixed: PASS, FAIL with the differing term named, ERROR when nothing is printed to check or the
  element could not be classified (``"not audited"``);
* its **finding** (``extra["finding"]``), which keeps consequences apart from errata. Each element
  is also recomputed from the document's own earlier printed elements (its predecessors: the
  velocity from the printed position, ``dL/dthetadot`` from the printed ``L``, the matrix form from
  the printed equations, a MATLAB output from its command with the printed matrices, a prose
  claim from the rank or the eigenvalues printed above it, ...):

  ``erratum``
      wrong, and it does not follow from its predecessors: an actual mistake, counted once;
  ``consequence``
      wrong only because it follows from a wrong predecessor (``extra["consequence_of"]``: the
      lines of the errata it goes back to);
  ``agrees``
      right (``extra["does_not_follow_from"]`` lists a wrong predecessor it does not follow from:
      "right, does not follow from line N");
  ``restates``
      right and printed identically before (``extra["restates"]``): not counted again;
  ``state definition``
      a right entry of A or B that the choice of state fixes (the identity and zero blocks);
  ``not printed`` / ``not audited``
      the ERROR records.

  An erratum lists its consequences' lines in ``extra["consequences"]``.

Findings about the derivation never fail the FMU (``fmu_check=False``).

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
* Prose claims, read with their polarity (``controllable`` / ``not controllable``, ``unstable`` /
  ``stable``): against the exact rank of ``[B, AB, ..., A^5 B]`` (force column) and the sign of the
  largest real part of ``eig(A)``; ``expected`` and ``measured`` are the readings.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable

import lark
import numpy as np
import sympy as sp
from scipy.optimize import linear_sum_assignment

from validation import truth
from validation.derivation_claims import (CLAIM_READINGS, PLACEHOLDERS, Element, NotAudited, PrintedEquation, Quantity,
                                          derivation_elements, load_map, map_path_for, printed_symbols)
from validation.derivation_document import (DEFAULT_DOCUMENT, Document, PartialDerivative, TimeDerivative,
                                            read_document)
# the findings' names and counts live apart: the report reads them without loading sympy
from validation.audit_account import (AGREES, CHECK_NAME, CONSEQUENCE, ERRATUM, NOT_AUDITED, NOT_PRINTED, RESTATES,
                                      STATE_DEFINITION)
from validation.records import CheckRecord, Verdict

RANDOM_POINTS = 200
RANDOM_SEED = 20261213
RELATIVE_TOLERANCE = 1e-9
EXACT_RULE = "exact: difference reduces to 0 modulo sin^2 + cos^2 = 1"
NUMERIC_RULE = (f"relative {RELATIVE_TOLERANCE:g} at {RANDOM_POINTS} seeded random states "
                "(symbolic reduction not applicable)")
FULL_RANK = 6


class _NoPredecessor(LookupError):
    """The document prints nothing this element can be recomputed from."""


# ---------------------------------------------------------------------------------------------
# Translation helpers
# ---------------------------------------------------------------------------------------------

def _fixed_values(model: truth.SymbolicModel, element: Element) -> dict:
    return {model.parameters[name]: sp.Rational(value) for name, value in element.parameters.items()}


def _evaluate_operators(expr: sp.Expr, model: truth.SymbolicModel) -> sp.Expr:
    """Carry out the printed ``\\partial`` and ``d/dt`` once their arguments are known."""
    expr = expr.replace(PartialDerivative, lambda function, variable: sp.diff(function, variable))
    return expr.replace(TimeDerivative, lambda inner: truth.total_time_derivative(
        inner, model.q, model.qdot, model.qddot))


def _resolve(printed: Any, model: truth.SymbolicModel, element: Element,
             placeholder_value: Callable[[sp.Symbol], sp.Expr]) -> Any:
    """The printed content with its placeholders replaced and its operators evaluated, at the
    element's fixed parameters."""
    if isinstance(printed, PrintedEquation):
        return PrintedEquation(*(_resolve(side, model, element, placeholder_value)
                                 for side in (printed.lhs, printed.rhs)))
    if isinstance(printed, tuple):
        return tuple(_resolve(part, model, element, placeholder_value) for part in printed)
    expr = sp.sympify(printed)
    present = [s for s in expr.free_symbols if s in PLACEHOLDERS]
    expr = expr.xreplace({s: placeholder_value(s) for s in present})
    return _evaluate_operators(expr, model).xreplace(_fixed_values(model, element))


def _resolve_from_truth(element: Element) -> Any:
    """The element's printed content with its placeholders taken from the truth (cached)."""
    return _truth_resolved(element.printed, element.configuration, tuple(sorted(element.parameters.items())))


@lru_cache(maxsize=None)
def _truth_resolved(printed: Any, configuration: str, parameters: tuple) -> Any:
    model = truth.symbolic_model(configuration)
    fixed = {model.parameters[name]: sp.Rational(value) for name, value in parameters}

    def at_parameters(part):
        if isinstance(part, PrintedEquation):
            return PrintedEquation(at_parameters(part.lhs), at_parameters(part.rhs))
        if isinstance(part, tuple):
            return tuple(at_parameters(p) for p in part)
        expr = sp.sympify(part)
        placeholder = _truth_placeholder(model)
        expr = expr.xreplace({s: placeholder(s) for s in expr.free_symbols if s in PLACEHOLDERS})
        return _evaluate_operators(expr, model).xreplace(fixed)
    return at_parameters(printed)


def _truth_placeholder(model: truth.SymbolicModel) -> Callable[[sp.Symbol], sp.Expr]:
    def value(symbol: sp.Symbol) -> sp.Expr:
        quantity, key = PLACEHOLDERS[symbol]
        if quantity is Quantity.LAGRANGIAN:
            return model.lagrangian
        return (model.positions if quantity is Quantity.POSITION else model.velocities)[key]
    return value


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
    return _shorthand_string(sp.sympify(expr), model.configuration)


@lru_cache(maxsize=None)
def _shorthand_string(expr: sp.Expr, configuration: str) -> str:
    return str(_term(expr, truth.symbolic_model(configuration)))


# ---------------------------------------------------------------------------------------------
# The truth's counterpart of each printed quantity
# ---------------------------------------------------------------------------------------------

def _zero_state(model: truth.SymbolicModel) -> dict:
    return {symbol: 0 for symbol in model.q + model.qdot}


def _first_order_part(expr: sp.Expr, model: truth.SymbolicModel) -> sp.Expr:
    """Taylor expansion of ``expr`` to first order in the state about the zero state."""
    zero = _zero_state(model)
    state = model.q + model.qdot
    return sp.sympify(expr).subs(zero) + sum(sp.diff(expr, s).subs(zero) * s for s in state)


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
    Quantity.COORDINATE_GRADIENT: lambda model, index: sp.diff(model.lagrangian, model.q[index[0]]),
    Quantity.LAGRANGE_EQUATION: lambda model, index: model.lagrange_residuals[index[0]],
    Quantity.MASS_MATRIX: lambda model, index: model.mass_matrix[index],
    Quantity.VELOCITY_VECTOR: lambda model, index: model.velocity_vector[index[0]],
    Quantity.GRAVITY_VECTOR: lambda model, index: model.gravity_vector[index[0]],
    Quantity.INPUT_VECTOR: lambda model, index: model.inputs[index[0]],
    Quantity.LINEARISED_MASS_MATRIX: lambda model, index: model.mass_matrix[index].subs(_zero_state(model)),
    Quantity.LINEARISED_GRAVITY_VECTOR: lambda model, index: _first_order_part(model.gravity_vector[index[0]],
                                                                               model),
    Quantity.GRAVITY_STIFFNESS: _gravity_stiffness,
    Quantity.ACCELERATION_STIFFNESS: lambda model, index: model.A[3 + index[0], index[1]],
    Quantity.FORCE_GAIN: lambda model, index: model.B[3 + index[0], index[1]],
    Quantity.STATE_MATRIX: lambda model, index: model.A[index],
    Quantity.FORCE_INPUT_MATRIX: lambda model, index: model.B[index],
}


@lru_cache(maxsize=None)
def _truth_expression_cached(quantity: Quantity, index, configuration: str, parameters: tuple) -> sp.Expr:
    model = truth.symbolic_model(configuration)
    fixed = {model.parameters[name]: sp.Rational(value) for name, value in parameters}
    return sp.sympify(_TRUTH_OF[quantity](model, index)).xreplace(fixed)


def _truth_expression(element: Element) -> sp.Expr:
    """The truth's expression for what ``element`` claims to be, at its fixed parameters."""
    return _truth_expression_cached(element.quantity, element.index, element.configuration,
                                    tuple(sorted(element.parameters.items())))


def _numeric_plant(element: Element) -> truth.PlantParameters:
    return truth.PlantParameters(**{name: float(value) for name, value in element.parameters.items()},
                                 configuration=element.configuration)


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


def _vanishes_at_random_states(expected: sp.Expr, measured: sp.Expr, model: truth.SymbolicModel) -> bool:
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


@lru_cache(maxsize=None)
def _agrees(expected: sp.Expr, measured: sp.Expr, configuration: str) -> tuple[bool, str]:
    """Whether two expressions are identical, and the rule that decided it (cached)."""
    model = truth.symbolic_model(configuration)
    try:
        return _reduces_to_zero(measured - expected, model), EXACT_RULE
    except sp.PolynomialError:
        return _vanishes_at_random_states(expected, measured, model), NUMERIC_RULE


def _describe_difference(expected: sp.Expr, measured: sp.Expr, model: truth.SymbolicModel) -> str:
    return _difference_text(sp.sympify(expected), sp.sympify(measured), model.configuration)


@lru_cache(maxsize=None)
def _difference_text(expected: sp.Expr, measured: sp.Expr, configuration: str) -> str:
    """Name the terms by which ``measured`` differs from ``expected``, in the shorthand.

    Each monomial of the expanded difference is classified against the expected expression:
    a sign flip (difference = -2 x expected term), a missing term (= -expected term) or an
    extra term; terms of one class are factored together (``-s12*(th1d + th2d)**2``).
    """
    model = truth.symbolic_model(configuration)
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


@lru_cache(maxsize=None)
def _normalised_residual(equation: PrintedEquation, input_symbol: sp.Symbol) -> sp.Expr | None:
    """``LHS - RHS`` scaled so that the input has coefficient -1 (None if it is absent).

    The printed grouping is kept (no expansion) so that the measured term stays readable.
    """
    coefficient = sp.diff(sp.expand(equation.residual), input_symbol)
    if coefficient == 0 or coefficient.free_symbols:
        return None
    return -equation.residual / coefficient


def _rounding_tolerance(decimals: int) -> float:
    return 0.5 * 10.0 ** (-decimals)


# ---------------------------------------------------------------------------------------------
# The document's own predecessors of an element
# ---------------------------------------------------------------------------------------------

@dataclass
class _History:
    """The elements printed so far, and the MATLAB session as far as the document has shown it."""

    model_of: Callable[[str], truth.SymbolicModel]
    elements: list = field(default_factory=list)
    #: Results computed once per audit for all entries of a printed matrix (a MATLAB command's
    #: value, an inverse), keyed by what they were computed from.
    memo: dict = field(default_factory=dict)

    def once(self, key: tuple, compute: Callable[[], Any]) -> Any:
        if key not in self.memo:
            try:
                self.memo[key] = (compute(), None)
            except _NoPredecessor as reason:
                self.memo[key] = (None, reason)
        value, reason = self.memo[key]
        if reason is not None:
            raise reason
        return value

    def latest(self, quantity: Quantity, index, configuration: str | None, *, symbolic_only: bool = False) -> Element:
        """The last printed element claiming ``quantity[index]`` (in any configuration for None)."""
        for element in reversed(self.elements):
            if element.quantity is quantity and element.index == index and element.printed is not None \
                    and configuration in (None, element.configuration) \
                    and not (symbolic_only and element.decimals is not None):
                return element
        raise _NoPredecessor(f"no printed {quantity.value} {index}")

    def latest_of(self, candidates: list[tuple[Quantity, Any]], configuration: str) -> Element:
        found = []
        for quantity, index in candidates:
            try:
                found.append(self.latest(quantity, index, configuration, symbolic_only=True))
            except _NoPredecessor:
                pass
        if not found:
            raise _NoPredecessor("no printed predecessor")
        return max(found, key=lambda e: (e.line, self.elements.index(e)))

    def printed_value(self, element: Element, at: Element) -> Any:
        """``element``'s content with its placeholders taken from the document (before ``at``)."""
        model = self.model_of(at.configuration)

        def value(symbol: sp.Symbol) -> sp.Expr:
            quantity, key = PLACEHOLDERS[symbol]
            if quantity is Quantity.LAGRANGIAN:
                raise _NoPredecessor("Lagrange's equation stated for L in general")
            source = self.latest(quantity, key, at.configuration, symbolic_only=True)
            return self.printed_value(source, at)
        placeholders = sorted(printed_symbols(element.printed) & PLACEHOLDERS.keys(), key=str)
        if any(PLACEHOLDERS[s][0] is Quantity.LAGRANGIAN for s in placeholders):
            raise _NoPredecessor("Lagrange's equation stated for L in general")
        # The same content resolved from the same printed sources is computed once per audit.
        sources = tuple(id(self.latest(*PLACEHOLDERS[s], at.configuration, symbolic_only=True))
                        for s in placeholders)
        key = ("printed", id(element), at.configuration, tuple(sorted(at.parameters.items())), sources)
        return self.once(key, lambda: _resolve(element.printed, model, at, value))

    def matrix(self, quantity: Quantity, shape: tuple, at: Element, configuration: str | None = "") -> sp.Matrix:
        """The last printed matrix of ``quantity`` (of ``at``'s configuration unless given)."""
        configuration = at.configuration if configuration == "" else configuration
        return sp.Matrix(*shape, lambda i, j: self.printed_value(
            self.latest(quantity, (i, j), configuration, symbolic_only=True), at))


def _equation_residual(equation: PrintedEquation, k: int, model: truth.SymbolicModel) -> sp.Expr:
    residual = _normalised_residual(equation, model.inputs[k])
    if residual is None:
        raise _NoPredecessor("its input does not appear with a constant coefficient")
    return residual


def _matrix_form_parts(residual: sp.Expr, model: truth.SymbolicModel) -> dict:
    """M row, C, G and T of one printed Lagrange equation ``M qdd - C - G - T = 0``."""
    expanded = sp.expand(residual)
    mass_row = [sp.diff(expanded, a) for a in model.qddot]
    rest = expanded - sum(m * a for m, a in zip(mass_row, model.qddot))
    inputs = -sum(sp.diff(rest, u) * u for u in model.inputs)
    rest = rest + inputs
    gravity = -rest.subs({v: 0 for v in model.qdot})
    velocity = -(rest + gravity)
    return {"mass": mass_row, "velocity": velocity, "gravity": gravity, "inputs": inputs}


def _predecessors(element: Element, history: _History, commands: tuple) -> tuple[Any, list[Element]]:
    """What the element would be if derived from the document's own earlier printed elements,
    and those elements. Raises :class:`_NoPredecessor` when there is none."""
    q = element.quantity
    c = element.configuration
    model = history.model_of(c)
    index = element.index

    def value(source: Element) -> Any:
        return history.printed_value(source, element)

    if q in (Quantity.CONTROLLABLE_CLAIM, Quantity.UNSTABLE_CLAIM):
        return _claim_predecessor(element, history, commands)
    if element.decimals is not None or q is Quantity.CONTROLLABILITY_RANK:
        return _matlab_predecessor(element, history, commands)
    if q is Quantity.POSITION:
        source = history.latest(q, index, c, symbolic_only=True)
        return value(source), [source]
    if q is Quantity.VELOCITY:
        source = history.latest_of([(q, index), (Quantity.POSITION, index[1:])], c)
        derived = value(source)
        if source.quantity is Quantity.POSITION:
            derived = truth.total_time_derivative(derived, model.q, model.qdot, model.qddot)
        return derived, [source]
    if q in (Quantity.KINETIC_ENERGY, Quantity.POTENTIAL_ENERGY):
        source = history.latest(q, (), c)
        return value(source), [source]
    if q is Quantity.LAGRANGIAN:
        try:
            source = history.latest(q, (), c)
            return value(source), [source]
        except _NoPredecessor:
            kinetic = history.latest(Quantity.KINETIC_ENERGY, (), c)
            potential = history.latest(Quantity.POTENTIAL_ENERGY, (), c)
            return value(kinetic) - value(potential), [kinetic, potential]
    if q in (Quantity.MOMENTUM, Quantity.COORDINATE_GRADIENT):
        source = history.latest(Quantity.LAGRANGIAN, (), c)
        variable = (model.qdot if q is Quantity.MOMENTUM else model.q)[index[0]]
        return sp.diff(value(source), variable), [source]
    if q is Quantity.LAGRANGE_EQUATION:
        if element.printed.rhs.has(PartialDerivative) or element.printed.lhs.has(PartialDerivative):
            raise _NoPredecessor("Lagrange's equation stated for L in general")
        k = index[0]
        candidates = [e for e in history.elements if e.configuration == c and e.index == (k,) and (
            (e.quantity is q and not e.printed.rhs.has(PartialDerivative))
            or e.quantity in (Quantity.MOMENTUM, Quantity.COORDINATE_GRADIENT))]
        if not candidates:
            raise _NoPredecessor("no earlier printed equation of this coordinate")
        source = candidates[-1]
        if source.quantity is q:
            return _equation_residual(value(source), k, model), [source]
        momentum = history.latest(Quantity.MOMENTUM, (k,), c)
        gradient = history.latest(Quantity.COORDINATE_GRADIENT, (k,), c)
        derived = (truth.total_time_derivative(value(momentum), model.q, model.qdot, model.qddot)
                   - value(gradient) - model.inputs[k])
        return derived, [momentum, gradient]
    if q in (Quantity.MASS_MATRIX, Quantity.VELOCITY_VECTOR, Quantity.GRAVITY_VECTOR, Quantity.INPUT_VECTOR):
        source = history.latest_of([(q, index), (Quantity.LAGRANGE_EQUATION, index[:1])], c)
        if source.quantity is q:
            return value(source), [source]
        parts = _matrix_form_parts(_equation_residual(value(source), index[0], model), model)
        derived = {Quantity.MASS_MATRIX: lambda: parts["mass"][index[1]] if len(index) > 1 else None,
                   Quantity.VELOCITY_VECTOR: lambda: parts["velocity"],
                   Quantity.GRAVITY_VECTOR: lambda: parts["gravity"],
                   Quantity.INPUT_VECTOR: lambda: parts["inputs"]}[q]()
        return derived, [source]
    if q is Quantity.LINEARISED_MASS_MATRIX:
        source = history.latest_of([(q, index), (Quantity.MASS_MATRIX, index)], c)
        derived = value(source)
        return (derived if source.quantity is q else derived.subs(_zero_state(model))), [source]
    if q is Quantity.LINEARISED_GRAVITY_VECTOR:
        source = history.latest_of([(q, index), (Quantity.GRAVITY_VECTOR, index)], c)
        derived = value(source)
        return (derived if source.quantity is q else _first_order_part(derived, model)), [source]
    if q is Quantity.GRAVITY_STIFFNESS:
        source = history.latest_of([(q, index), (Quantity.LINEARISED_GRAVITY_VECTOR, index[:1])], c)
        derived = value(source)
        return (derived if source.quantity is q else sp.diff(derived, model.q[index[1]])), [source]
    if q in (Quantity.ACCELERATION_STIFFNESS, Quantity.FORCE_GAIN):
        try:
            source = history.latest(q, index, c, symbolic_only=True)
            return value(source), [source]
        except _NoPredecessor:
            pass
        sources = [history.latest(Quantity.LINEARISED_MASS_MATRIX, (i, j), c) for i in range(3) for j in range(3)]
        if q is Quantity.ACCELERATION_STIFFNESS:
            sources += [history.latest(Quantity.GRAVITY_STIFFNESS, (i, j), c) for i in range(3) for j in range(3)]
        derived = history.once((q, c, tuple(map(id, sources))), lambda: (
            history.matrix(Quantity.LINEARISED_MASS_MATRIX, (3, 3), element).inv()
            * (history.matrix(Quantity.GRAVITY_STIFFNESS, (3, 3), element) if q is Quantity.ACCELERATION_STIFFNESS
               else sp.eye(3))).applyfunc(sp.simplify))
        return derived[index], sources
    if q in (Quantity.STATE_MATRIX, Quantity.FORCE_INPUT_MATRIX):
        i, j = index
        if _fixed_by_the_state(element):
            raise _NoPredecessor("fixed by the choice of state (the identity and zero blocks)")
        source_quantity = Quantity.ACCELERATION_STIFFNESS if q is Quantity.STATE_MATRIX else Quantity.FORCE_GAIN
        source = history.latest(source_quantity, (i - 3, j), c)
        return value(source), [source]
    raise _NoPredecessor(f"{q.value} is not derived from earlier printed elements")


# ---------------------------------------------------------------------------------------------
# The MATLAB session, evaluated with the document's printed matrices
# ---------------------------------------------------------------------------------------------

class _MatlabEvaluator(lark.visitors.Interpreter):
    """Evaluates a command's tree in exact arithmetic over a session of named matrices."""

    def __init__(self, session: dict):
        self.session = session

    def number(self, tree):
        return sp.Rational(str(tree.children[0]))

    def name(self, tree):
        name = str(tree.children[0])
        if name not in self.session:
            raise _NoPredecessor(f"the MATLAB variable {name} is not defined by the document")
        return self.session[name]

    def add(self, tree):
        left, right = self.visit_children(tree)
        return left + right

    def subtract(self, tree):
        left, right = self.visit_children(tree)
        return left - right

    def multiply(self, tree):
        left, right = self.visit_children(tree)
        return left * right

    def negate(self, tree):
        return -self.visit_children(tree)[0]

    def power(self, tree):
        base, exponent = self.visit_children(tree)
        return base ** int(exponent)

    def matrix(self, tree):
        rows = [row for row in tree.children if isinstance(row, lark.Tree)]
        blocks = [[sp.Matrix([[entry]]) if not isinstance(entry, sp.MatrixBase) else sp.Matrix(entry)
                   for entry in self.visit_children(row)] for row in rows]
        return sp.Matrix.vstack(*(sp.Matrix.hstack(*row) for row in blocks))

    def call(self, tree):
        name = str(tree.children[0])
        arguments = [self.visit(child) for child in tree.children[1:] if child is not None]
        functions = {"zeros": lambda rows, cols=None: sp.zeros(int(rows), int(cols if cols is not None else rows)),
                     "eye": lambda rows, cols=None: sp.eye(int(rows), int(cols if cols is not None else rows)),
                     "inv": lambda matrix: matrix.inv(),
                     "rank": lambda matrix: matrix.rank(),
                     "eig": lambda matrix: np.linalg.eigvals(np.array(matrix.evalf(), dtype=float))}
        if name not in functions:
            raise _NoPredecessor(f"the MATLAB function {name} is not known to the audit")
        return functions[name](*arguments)


def _matlab_session(element: Element, history: _History, commands: tuple) -> tuple[dict, dict]:
    """The session's variables when ``element``'s command runs, and the printed elements each
    stands for: the map's M and G from the printed matrices, each earlier printed output as
    printed, every other earlier assignment evaluated."""
    session, sources = {}, {}
    g = sp.Rational(element.parameters["g"])
    # One session: its M and G are the document's last printed ones, whatever configuration the
    # command then builds from them (the gantry's A = [Z, I; -inv(M)*G*9.8, Z]).
    try:
        session["M"] = history.matrix(Quantity.LINEARISED_MASS_MATRIX, (3, 3), element, None)
        session["G"] = history.matrix(Quantity.GRAVITY_STIFFNESS, (3, 3), element, None) / g
        sources["M"] = [history.latest(Quantity.LINEARISED_MASS_MATRIX, (i, j), None)
                        for i in range(3) for j in range(3)]
        sources["G"] = [history.latest(Quantity.GRAVITY_STIFFNESS, (i, j), None)
                        for i in range(3) for j in range(3)]
    except _NoPredecessor:
        session.pop("M", None)
    outputs: dict[int, list[Element]] = {}
    for earlier in history.elements:
        if earlier.command is not None and earlier.command.target and earlier.printed is not None:
            outputs.setdefault(earlier.command.line, []).append(earlier)
    for command in commands:
        if command.line >= element.command.line:
            break
        if command.line in outputs:
            entries = {e.index: e.printed for e in outputs[command.line]}
            rows, columns = 1 + max(i for i, _ in entries), 1 + max(j for _, j in entries)
            session[command.target] = sp.Matrix(rows, columns, lambda i, j: sp.Rational(str(entries[(i, j)])))
            sources[command.target] = outputs[command.line]
        elif command.target:
            try:
                session[command.target] = _MatlabEvaluator(session).visit(command.expression)
                sources[command.target] = [e for name in _names_in(command.expression) for e in sources.get(name, [])]
            except _NoPredecessor:
                session.pop(command.target, None)
    return session, sources


def _names_in(tree: lark.Tree) -> list[str]:
    return list(dict.fromkeys(str(node.children[0]) for node in tree.find_data("name")))


def _matlab_predecessor(element: Element, history: _History, commands: tuple) -> tuple[Any, list[Element]]:
    """The element's command evaluated in the session the document shows (exact arithmetic)."""
    if element.command is None:
        raise _NoPredecessor("no MATLAB command")

    def evaluate():
        session, sources = _matlab_session(element, history, commands)
        return (_MatlabEvaluator(session).visit(element.command.expression),
                [e for name in _names_in(element.command.expression) for e in sources.get(name, [])])
    # Every entry of one output comes from the same command in the same session.
    value, used = history.once(("matlab", element.command.line, element.configuration), evaluate)
    if element.quantity in (Quantity.EIGENVALUE, Quantity.CONTROLLABILITY_RANK):
        return value, used
    if isinstance(value, sp.MatrixBase):
        return value[element.index], used
    raise _NoPredecessor("the command does not give a matrix")


def _claim_predecessor(element: Element, history: _History, commands: tuple) -> tuple[bool, list[Element]]:
    """What the MATLAB output a prose claim refers to says: the last rank of the claim's
    configuration printed before it (when the document shows the command without its output,
    the command evaluated in the session) or the last eigenvalue list printed before it."""
    refers_to = (Quantity.CONTROLLABILITY_RANK if element.quantity is Quantity.CONTROLLABLE_CLAIM
                 else Quantity.EIGENVALUE)
    earlier = [e for e in history.elements if e.quantity is refers_to and e.configuration == element.configuration]
    if not earlier:
        raise _NoPredecessor(f"no {refers_to.value} printed before the claim")
    last = earlier[-1]
    if refers_to is Quantity.CONTROLLABILITY_RANK:
        if last.printed is not None:
            return last.printed == FULL_RANK, [last]
        rank, sources = _matlab_predecessor(last, history, commands)
        return rank == FULL_RANK, sources
    eigenvalues = [e for e in earlier if e.command is last.command]
    # A real part within the printed resolution of 0 (the gantry's 0.0000 and -0.0000) has no sign.
    return any(complex(e.printed).real > _rounding_tolerance(e.decimals) for e in eigenvalues), eigenvalues


# ---------------------------------------------------------------------------------------------
# Verdicts against the truth, and against the predecessors
# ---------------------------------------------------------------------------------------------

@dataclass
class _Outcome:
    """One element's verdict against the truth and whether it follows from its predecessors."""

    element: Element | NotAudited
    verdict: Verdict
    expected: Any
    measured: Any
    tolerance: Any
    message: str
    follows: bool | None = None
    sources: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    finding: str = ""
    consequence_of: list = field(default_factory=list)


def _symbolic_outcome(element: Element, expected: sp.Expr, measured: sp.Expr, extra: dict | None = None) -> _Outcome:
    model = truth.symbolic_model(element.configuration)
    agrees, rule = _agrees(sp.sympify(expected), sp.sympify(measured), element.configuration)
    message = "agrees with the truth" if agrees else _describe_difference(expected, measured, model)
    return _Outcome(element, Verdict.PASS if agrees else Verdict.FAIL, _term_string(expected, model),
                    _term_string(measured, model), rule, message, extra=extra or {})


def _equation_outcome(element: Element) -> _Outcome:
    model = truth.symbolic_model(element.configuration)
    equation = _resolve_from_truth(element)
    printed_line = {"printed_line": f"{_term_string(equation.lhs, model)} = {_term_string(equation.rhs, model)}"}
    expected = _truth_expression(element)
    input_symbol = model.inputs[element.index[0]]
    measured = _normalised_residual(equation, input_symbol)
    if measured is None:
        return _Outcome(element, Verdict.FAIL, _term_string(expected, model), _term_string(equation.residual, model),
                        EXACT_RULE, f"the input {input_symbol} does not appear with a constant coefficient",
                        extra=printed_line)
    return _symbolic_outcome(element, expected, measured, printed_line)


def _numeric_outcome(element: Element) -> _Outcome:
    expected = float(_truth_expression(element))
    measured = float(element.printed)
    tolerance = _rounding_tolerance(element.decimals)
    agrees = abs(measured - expected) <= tolerance
    if agrees:
        message = f"agrees with the truth to the {element.decimals} printed decimals"
    elif expected != 0 and abs(measured + expected) <= tolerance:
        message = f"sign flipped: printed {measured:g}, truth {expected:.6g}"
    else:
        message = f"printed {measured:g}, truth {expected:.6g} (difference {measured - expected:+.4g})"
    return _Outcome(element, Verdict.PASS if agrees else Verdict.FAIL, expected, measured,
                    f"|printed - truth| <= {tolerance:g} (printed to {element.decimals} decimals)", message)


def _force_controllability_rank(element: Element) -> int:
    """Exact rank of [B, AB, ..., A^5 B] with B the force column, in rational arithmetic."""
    model = truth.symbolic_model(element.configuration)
    fixed = _fixed_values(model, element)
    a_matrix, b_column = model.A.xreplace(fixed), model.B[:, 0].xreplace(fixed)
    blocks = [b_column]
    for _ in range(5):
        blocks.append(a_matrix * blocks[-1])
    return sp.Matrix.hstack(*blocks).rank()


def _claim_outcome(element: Element) -> _Outcome:
    if element.quantity is Quantity.UNSTABLE_CLAIM:
        a_matrix, _ = truth.linearisation(_numeric_plant(element))
        largest_real_part = float(np.max(np.linalg.eigvals(a_matrix).real))
        true_claim = truth.has_unstable_mode(a_matrix)
        detail = f"largest real part of eig(A) = {largest_real_part:.4f}"
    else:
        rank = _force_controllability_rank(element)
        true_claim = rank == FULL_RANK
        detail = f"rank of [B, AB, ..., A^5 B] (force column) = {rank}"
    agrees = true_claim == element.printed
    claimed, opposite = CLAIM_READINGS[element.quantity]
    said, true = (claimed if element.printed else opposite), (claimed if true_claim else opposite)
    return _Outcome(element, Verdict.PASS if agrees else Verdict.FAIL, true, said, "exact",
                    (f"says {said}: claim holds, " if agrees else f"says {said}, the truth is {true}: ") + detail)


def _rank_outcome(element: Element) -> _Outcome:
    rank = _force_controllability_rank(element)
    if element.printed is None:
        return _Outcome(element, Verdict.ERROR, rank, None, "exact",
                        f"not printed ({element.note}); the truth's rank is {rank}", finding=NOT_PRINTED)
    agrees = int(element.printed) == rank
    return _Outcome(element, Verdict.PASS if agrees else Verdict.FAIL, rank, int(element.printed), "exact",
                    "agrees with the truth" if agrees else f"printed {element.printed}, truth {rank}")


def _truth_outcome(element: Element) -> _Outcome:
    q = element.quantity
    if q is Quantity.CONTROLLABILITY_RANK:
        return _rank_outcome(element)
    if q in (Quantity.CONTROLLABLE_CLAIM, Quantity.UNSTABLE_CLAIM):
        return _claim_outcome(element)
    if element.decimals is not None:
        return _numeric_outcome(element)
    if q is Quantity.LAGRANGE_EQUATION:
        return _equation_outcome(element)
    model = truth.symbolic_model(element.configuration)
    if q is Quantity.SMALL_ANGLE_RULE:
        # The truth of an approximation rule is the first-order Taylor part of its exact side.
        exact, approximation = _resolve_from_truth(element)
        return _symbolic_outcome(element, _first_order_part(exact, model), approximation)
    return _symbolic_outcome(element, _truth_expression(element), _resolve_from_truth(element))


def _eigenvalue_outcomes(elements: list[Element], history: _History, commands: tuple) -> list[_Outcome]:
    """Pair printed and true eigenvalues by minimum total distance, then compare each pair; the
    same against the eigenvalues of the printed matrix the command names."""
    a_matrix, _ = truth.linearisation(_numeric_plant(elements[0]))
    printed = np.array([complex(element.printed) for element in elements])

    def paired(reference: np.ndarray) -> list[tuple[int, complex]]:
        rows, columns = linear_sum_assignment(np.abs(printed[:, None] - reference[None, :]))
        return sorted((int(row), complex(reference[column])) for row, column in zip(rows, columns))

    try:
        from_document, sources = _matlab_predecessor(elements[0], history, commands)
        document_pairs = dict(paired(np.asarray(from_document, dtype=complex)))
    except _NoPredecessor:
        document_pairs, sources = {}, []
    outcomes = []
    for row, expected in paired(np.linalg.eigvals(a_matrix)):
        element = elements[row]
        tolerance = _rounding_tolerance(element.decimals)

        def close(reference: complex) -> bool:
            difference = printed[row] - reference
            return max(abs(difference.real), abs(difference.imag)) <= tolerance

        # The double zero eigenvalue comes out exactly 0 here (the x column of A is zero); any
        # Jordan-block splitting would in any case be far inside the printed resolution.
        agrees = close(expected)
        message = ("agrees with the truth to the printed decimals" if agrees
                   else f"printed {printed[row]:.4f}, nearest unpaired true eigenvalue {expected:.6f}")
        outcome = _Outcome(element, Verdict.PASS if agrees else Verdict.FAIL, f"{expected:.6f}", f"{printed[row]:.4f}",
                           f"|re|, |im| of printed - truth <= {tolerance:g}", message)
        if row in document_pairs:
            outcome.follows, outcome.sources = close(document_pairs[row]), sources
        outcomes.append(outcome)
    return outcomes


def _fixed_by_the_state(element: Element) -> bool:
    """An entry of A or B that the choice of state (q, qdot) fixes, whatever the dynamics: the
    kinematic rows (d q / dt = qdot) and the velocity columns of the linearised accelerations."""
    if element.quantity not in (Quantity.STATE_MATRIX, Quantity.FORCE_INPUT_MATRIX):
        return False
    i, j = element.index
    return i < 3 or (element.quantity is Quantity.STATE_MATRIX and j >= 3)


def _same_printed(first: Element, second: Element) -> bool:
    def parts(element):
        printed = element.printed
        return (printed.lhs, printed.rhs) if isinstance(printed, PrintedEquation) else (printed,)
    return first.quantity is second.quantity and first.index == second.index and all(
        sp.sympify(a) == sp.sympify(b) for a, b in zip(parts(first), parts(second)))


def _follows(outcome: _Outcome, history: _History, commands: tuple) -> None:
    """Recompute the element from its printed predecessors; set ``follows`` and ``sources``."""
    element = outcome.element
    try:
        derived, sources = _predecessors(element, history, commands)
        model = history.model_of(element.configuration)
        if element.decimals is not None:
            outcome.follows = abs(float(element.printed) - float(sp.re(derived))) <= _rounding_tolerance(
                element.decimals)
        elif element.quantity in (Quantity.CONTROLLABILITY_RANK, Quantity.CONTROLLABLE_CLAIM,
                                  Quantity.UNSTABLE_CLAIM):
            outcome.follows = element.printed == derived
        else:
            printed = history.printed_value(element, element)
            if element.quantity is Quantity.LAGRANGE_EQUATION:
                printed = _equation_residual(printed, element.index[0], model)
            outcome.follows, _ = _agrees(sp.sympify(derived), sp.sympify(printed), element.configuration)
        outcome.sources = sources
    except _NoPredecessor as reason:
        outcome.extra["no_predecessor"] = str(reason)
    except (ValueError, TypeError, ZeroDivisionError, sp.PolynomialError, NotImplementedError) as error:
        outcome.extra["no_predecessor"] = f"could not be recomputed from the document: {error!r}"


def _classify(outcome: _Outcome, finding_of: dict) -> None:
    """Erratum, consequence, agrees or restates (see the module docstring)."""
    if outcome.verdict is Verdict.ERROR:
        outcome.finding = outcome.finding or NOT_AUDITED
        return
    source_lines = sorted({s.line for s in outcome.sources})
    wrong_sources = [s for s in outcome.sources if finding_of.get(id(s), (AGREES, []))[0] in (ERRATUM, CONSEQUENCE)]
    if outcome.verdict is Verdict.PASS:
        if outcome.follows is False:
            outcome.finding = AGREES
            lines = sorted({s.line for s in wrong_sources}) or source_lines
            outcome.extra["does_not_follow_from"] = lines
            outcome.message += f"; right, does not follow from line {', '.join(map(str, lines))}"
        elif _fixed_by_the_state(outcome.element):
            outcome.finding = STATE_DEFINITION  # right, but says nothing about the derivation
        elif outcome.follows and len(outcome.sources) == 1 and _same_printed(outcome.element, outcome.sources[0]):
            outcome.finding = RESTATES
            outcome.extra["restates"] = outcome.sources[0].line
            outcome.message += f" (restates line {outcome.sources[0].line})"
        else:
            outcome.finding = AGREES
        return
    if outcome.follows and wrong_sources:
        roots = sorted({line for s in wrong_sources for line in (
            [s.line] if finding_of[id(s)][0] == ERRATUM else finding_of[id(s)][1])})
        outcome.finding, outcome.consequence_of = CONSEQUENCE, roots
        outcome.message = (f"consequence of line {', '.join(map(str, roots))}: follows from line "
                           f"{', '.join(map(str, sorted({s.line for s in wrong_sources})))} as printed; "
                           + outcome.message)
        return
    outcome.finding = ERRATUM


def _record(outcome: _Outcome, document: Document, consequences: dict) -> CheckRecord:
    element = outcome.element
    extra = {"line": element.line, "source_text": element.source_text, "finding": outcome.finding,
             "document": document.path, "document_sha256": document.sha256}
    if isinstance(element, Element):
        extra.update({"quantity": element.quantity.value, "configuration": element.configuration,
                      "parameters": element.parameter_note})
        if element.note:
            extra["note"] = element.note
    if outcome.sources:
        extra["follows_from"] = sorted({s.line for s in outcome.sources})
    if outcome.consequence_of:
        extra["consequence_of"] = outcome.consequence_of
    if id(element) in consequences:
        extra["consequences"] = consequences[id(element)]
    extra.update(outcome.extra)
    return CheckRecord(name=CHECK_NAME, stage=f"line {element.line}", element=element.name,
                       expected=outcome.expected, measured=outcome.measured, tolerance=outcome.tolerance,
                       verdict=outcome.verdict, message=outcome.message, fmu_check=False, extra=extra)


def audit_elements(elements: list, document: Document) -> list[CheckRecord]:
    """One record per element of :func:`validation.derivation_claims.derivation_elements`.

    Parameters
    ----------
    elements : list of Element and NotAudited
        The document's printed claims, in document order.
    document : Document
        The parsed document they come from (its MATLAB session and its identity).

    Returns
    -------
    list of CheckRecord
        In document order; see the module docstring for verdicts and findings.
    """
    history = _History(truth.symbolic_model)
    outcomes: list[_Outcome] = []
    finding_of: dict[int, tuple[str, list]] = {}
    position = 0
    while position < len(elements):
        element = elements[position]
        if isinstance(element, NotAudited):
            batch = [_Outcome(element, Verdict.ERROR, None, None, None, f"not audited: {element.reason}",
                              finding=NOT_AUDITED)]
        elif element.quantity is Quantity.EIGENVALUE:
            group = [e for e in elements[position:] if isinstance(e, Element) and e.command is element.command
                     and e.quantity is Quantity.EIGENVALUE]
            try:
                batch = _eigenvalue_outcomes(group, history, document.commands)
            except Exception as error:  # one bad block must not hide the other verdicts
                batch = [_Outcome(e, Verdict.ERROR, None, repr(e.printed), None,
                                  f"could not be evaluated: {error!r}") for e in group]
        else:
            try:
                outcome = _truth_outcome(element)
                _follows(outcome, history, document.commands)
            except Exception as error:  # one bad element must not hide the other verdicts
                outcome = _Outcome(element, Verdict.ERROR, None, repr(element.printed), None,
                                   f"could not be evaluated: {error!r}")
            batch = [outcome]
        for outcome in batch:
            _classify(outcome, finding_of)
            finding_of[id(outcome.element)] = (outcome.finding, outcome.consequence_of)
            if isinstance(outcome.element, Element):
                history.elements.append(outcome.element)
        outcomes.extend(batch)
        position += len(batch)
    consequences: dict[int, list] = {}
    by_line = {}
    for outcome in outcomes:
        if outcome.finding == ERRATUM:
            by_line.setdefault(outcome.element.line, []).append(id(outcome.element))
    for outcome in outcomes:
        for line in outcome.consequence_of:
            for erratum in by_line.get(line, []):
                consequences.setdefault(erratum, []).append(f"line {outcome.element.line} {outcome.element.name}")
    return [_record(outcome, document, consequences) for outcome in outcomes]


def audit_derivation(path: Path | str | None = None, *, text: str | None = None,
                     map_path: Path | str | None = None) -> list[CheckRecord]:
    """Audit a hand derivation document: one record per printed element.

    Parameters
    ----------
    path : Path or str, optional
        The Markdown document (default: the suite's, ``validation/derivations/hand-derivation.md``).
    text : str, optional
        The document's text, when not read from ``path``.
    map_path : Path or str, optional
        Its TOML map (default: :func:`validation.conventions.map_path_for`).

    Returns
    -------
    list of CheckRecord
        In document order, ``name="audit"``, ``fmu_check=False``; each with ``extra["line"]``,
        ``extra["source_text"]`` and ``extra["finding"]``. ``expected`` is the truth's term and
        ``measured`` the printed one, as strings in the derivation's shorthand (s1, c12, th1d, ...)
        or as numbers for the MATLAB blocks.

    Raises
    ------
    validation.derivation_document.DerivationSyntaxError
        The document cannot be parsed (file and line named).
    validation.derivation_claims.DerivationMapError
        Its map is unusable.
    """
    path = Path(path) if path is not None else DEFAULT_DOCUMENT
    document = read_document(path, text)
    derivation_map = load_map(map_path if map_path is not None else map_path_for(path))
    return audit_elements(derivation_elements(document, derivation_map), document)


@dataclass(frozen=True)
class PrintedEigenvalues:
    """Eigenvalues a document prints (a MATLAB ``eig`` output) and where."""

    line: int
    source_text: str
    plant: truth.PlantParameters
    values: np.ndarray
    decimals: int


def printed_eigenvalues(path: Path | str | None = None) -> list[PrintedEigenvalues]:
    """Every eigenvalue list the document prints (default: the suite's), with the plant it is
    printed for."""
    path = Path(path) if path is not None else DEFAULT_DOCUMENT
    map_path = map_path_for(path)
    return _printed_eigenvalues(str(path), path.read_text(encoding="utf-8"), map_path.read_text(encoding="utf-8"))


@lru_cache(maxsize=8)
def _printed_eigenvalues(path: str, text: str, map_text: str) -> list[PrintedEigenvalues]:
    elements = derivation_elements(read_document(path, text), load_map(map_path_for(path)))
    groups: dict[int, list[Element]] = {}
    for element in elements:
        if isinstance(element, Element) and element.quantity is Quantity.EIGENVALUE:
            groups.setdefault(element.command.line, []).append(element)
    return [PrintedEigenvalues(group[0].line, "\n".join(e.source_text for e in group), _numeric_plant(group[0]),
                               np.array([complex(e.printed) for e in group]), min(e.decimals for e in group))
            for group in groups.values()]
