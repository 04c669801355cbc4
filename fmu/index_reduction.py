"""Index reduction: Pantelides' algorithm and dummy derivatives on CasADi residual equations.

A model written from components (a ``Flange`` connector, ``v_rel = der(s_rel)`` in a damper,
point masses tied by rigid links) declares more states than it has degrees of freedom: the
constraints between them hold no highest derivative, so the equations cannot be matched to
``der(x)`` and the algebraic variables. Pantelides' algorithm (1988) finds the minimal sets of
equations to differentiate, and the dummy-derivative method (Mattsson and Söderlind, 1993)
turns as many derivatives into algebraic unknowns ("dummies") as equations were added, so
that the augmented system is an index-1 DAE that the block sorting of :mod:`fmu.symbolic`
solves like any other.

Which derivatives become dummies follows the ``stateSelect`` of the variable a dummy would take
out of the states (``never`` and ``avoid`` first, ``prefer`` last, ``always`` never; second
and higher derivatives as ``avoid``), then the higher derivative first, then numerical
pivoting on the Jacobian at the start values. The selection is static: it holds
while that Jacobian stays regular along the motion (e.g. a pendulum in Cartesian coordinates
keeps x as state while it swings less than 90° from the bottom).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from typing import Callable

import casadi as ca
import numpy as np
import pymoca.ast
import pymoca.tree
import pymoca.tree._flattening as _pymoca_flattening

from .errors import UnsupportedModelError, describe_equations

#: Ordinals of Modelica's StateSelect enumeration (never = 1 … always = 5).
STATE_SELECT_NEVER, STATE_SELECT_AVOID, STATE_SELECT_DEFAULT, STATE_SELECT_PREFER, STATE_SELECT_ALWAYS = 1, 2, 3, 4, 5


def _keep_state_select(convert):
    """pymoca 0.12 resolves ``stateSelect`` modifications but drops them when converting the
    instance tree back to ast symbols; this keeps the resolved enumeration literal."""

    def converted(instance_symbol):
        symbol = convert(instance_symbol)
        selected = vars(instance_symbol).get("stateSelect")
        if selected is not None:
            symbol.stateSelect = selected
        return symbol

    converted.keeps_state_select = True
    return converted


if not getattr(_pymoca_flattening._instance_to_ast_symbol, "keeps_state_select", False):
    _pymoca_flattening._instance_to_ast_symbol = _keep_state_select(_pymoca_flattening._instance_to_ast_symbol)


def state_selects(package, model_name: str) -> dict[str, int]:
    """StateSelect ordinal of every variable of the flattened model that declares one."""
    flat = pymoca.tree.flatten(package.tree, pymoca.ast.ComponentRef.from_string(model_name))
    ordinals = {}
    for name, symbol in flat.classes[model_name].symbols.items():
        selected = getattr(symbol, "stateSelect", None)
        ordinal = getattr(getattr(selected, "ast_ref", selected), "ordinal", None)
        if ordinal is not None:
            ordinals[name] = int(ordinal)
    return ordinals


@dataclass(frozen=True)
class ReducedSystem:
    """The index-1 system after index reduction.

    Attributes
    ----------
    residual : ca.SX
        Original equations, then the differentiated ones.
    equation_texts : list[str]
        One text per residual entry, for error messages.
    state_variables, states, derivatives : list
        The states chosen (fmu.symbolic.Variable), their symbols and those of their derivatives.
    algebraic_variables, algebraics : list
        The model variables that are no longer states or were algebraic, with their symbols.
    internal : list[ca.SX]
        Further unknowns the model does not name (derivatives of algebraic variables, dummy
        derivatives): solved with the rest, not exported.
    """

    residual: ca.SX
    equation_texts: list[str]
    state_variables: list
    states: list[ca.SX]
    derivatives: list[ca.SX]
    algebraic_variables: list
    algebraics: list[ca.SX]
    internal: list[ca.SX]

    def unknowns(self) -> list[ca.SX]:
        """Unknowns in the order the model needs them: derivatives, algebraics, internal."""
        return self.derivatives + self.algebraics + self.internal


def _derivative_name(name: str) -> str:
    return f"der({name})"


class _Unknowns:
    """Every variable of the model at each derivative level, as CasADi symbols."""

    def __init__(self, names: list[str], levels: list[list[ca.SX]], declared_states: int):
        self.names = names  # base variable names: the declared states first
        self.declared_states = declared_states
        self.symbols: list[ca.SX] = []
        self.base: list[int] = []
        self.level: list[int] = []
        self.derivative: list[int | None] = []  # index of the next derivative, if created
        self.index_of: dict[str, int] = {}
        for base, chain in enumerate(levels):
            for level, symbol in enumerate(chain):
                self._add(symbol, base, level)
                if level:
                    self.derivative[-2] = len(self.symbols) - 1

    def _add(self, symbol: ca.SX, base: int, level: int) -> int:
        self.symbols.append(symbol)
        self.base.append(base)
        self.level.append(level)
        self.derivative.append(None)
        self.index_of[symbol.name()] = len(self.symbols) - 1
        return len(self.symbols) - 1

    def differentiate(self, index: int) -> int:
        """Index of the time derivative of variable ``index``, created when new."""
        if self.derivative[index] is None:
            symbol = ca.SX.sym(_derivative_name(self.symbols[index].name()))
            self.derivative[index] = self._add(symbol, self.base[index], self.level[index] + 1)
        return self.derivative[index]

    def highest(self, index: int) -> bool:
        return self.derivative[index] is None

    def name(self, index: int) -> str:
        return self.symbols[index].name()


def reduce_index(state_selects_of: Callable[[], dict[str, int]], model_name: str, residual: ca.SX, equation_texts: list[str], time: ca.SX,
                 state_variables: list, states: list[ca.SX], derivatives: list[ca.SX],
                 algebraic_variables: list, algebraics: list[ca.SX], inputs: list[ca.SX],
                 parameter_variables: list) -> ReducedSystem | None:
    """Reduce residual(t, x, der(x), z, u, p) = 0 to index 1, or return None when it already is.

    Parameters
    ----------
    state_selects_of : callable
        Gives the ``stateSelect`` ordinal of every variable that declares one (by scalar name);
        called only when a dummy derivative must be chosen.
    model_name : str
        Fully qualified name, also for messages.
    residual, equation_texts
        The equations and their texts.
    time, states, derivatives, algebraics, inputs
        Symbols of time (s), the states x declared by ``der()``, der(x), the algebraic
        variables z and the inputs u.
    state_variables, algebraic_variables, parameter_variables : list[fmu.symbolic.Variable]
        The variables of x, z and of the parameters (whose symbols carry their names); their
        start values are where the dummy selection evaluates the constraint Jacobians.

    Raises
    ------
    UnsupportedModelError
        When the equations are structurally singular whatever is differentiated (naming the
        over- and under-determined equations and variables), when an input would have to be
        differentiated, or when no regular dummy selection exists at the start values.
    """
    n_equations = residual.numel()
    if n_equations != len(derivatives) + len(algebraics):
        return None  # the balance check of the sorting reports it
    unknowns = _Unknowns([v.name for v in state_variables + algebraic_variables],
                         [[x, dx] for x, dx in zip(states, derivatives)] + [[z] for z in algebraics], len(states))
    equations = [residual[i] for i in range(n_equations)]
    incidence = [_incidence(e, unknowns) for e in equations]
    if len(_maximum_matching(incidence, unknowns.highest)) == n_equations:
        return None
    _check_structurally_nonsingular(model_name, incidence, unknowns, equation_texts)

    input_names = {u.name() for u in inputs}
    texts = list(equation_texts)
    parent: list[int | None] = [None] * n_equations  # the equation this one is the derivative of
    child: list[int | None] = [None] * n_equations
    assignment: dict[int, int] = {}  # variable -> equation, over the highest derivatives

    def differentiate_equation(index: int) -> int:
        for name in (s.name() for s in ca.symvar(equations[index])):
            if name in input_names:
                raise UnsupportedModelError(
                    f"{model_name}: index reduction must differentiate #{index + 1} [{texts[index]} = 0], "
                    f"which uses input {name!r}; the derivative of an input is not available (move the "
                    "input out of the constraint, e.g. through a first-order filter)")
        appearing = sorted(incidence[index])
        rates = [unknowns.symbols[unknowns.differentiate(j)] for j in appearing]
        symbols = ca.vertcat(time, *[unknowns.symbols[j] for j in appearing])
        derivative = ca.jtimes(equations[index], symbols, ca.vertcat(1, *rates))
        equations.append(derivative)
        texts.append(f"d/dt({texts[index]})")
        incidence.append(_incidence(derivative, unknowns))
        parent.append(index)
        child.append(None)
        child[index] = len(equations) - 1
        return len(equations) - 1

    limit = n_equations * (len(unknowns.symbols) + 1)
    for equation in range(n_equations):
        current = equation
        while True:
            colored_equations: set[int] = set()
            colored_variables: set[int] = set()
            if _augment(current, incidence, unknowns, assignment, colored_equations, colored_variables):
                break
            if len(equations) > limit:  # cannot happen for a structurally nonsingular system
                raise UnsupportedModelError(f"{model_name}: index reduction did not terminate")
            for j in colored_variables:
                unknowns.differentiate(j)
            for i in sorted(colored_equations):
                differentiate_equation(i)
            for j in colored_variables:
                assignment[unknowns.derivative[j]] = child[assignment.pop(j)]
            current = child[current]

    known_values = {v.name: v.start for v in state_variables + algebraic_variables + parameter_variables}
    dummies = _select_dummies(model_name, equations, texts, parent, child, unknowns, known_values,
                              state_selects_of())
    return _partition(equations, texts, unknowns, dummies, state_variables + algebraic_variables)


def _incidence(expression: ca.SX, unknowns: _Unknowns) -> set[int]:
    return {unknowns.index_of[s.name()] for s in ca.symvar(expression) if s.name() in unknowns.index_of}


def _augment(equation: int, incidence, unknowns: _Unknowns, assignment: dict[int, int],
             colored_equations: set[int], colored_variables: set[int]) -> bool:
    """Pantelides' augmenting path from ``equation`` over the highest derivatives."""
    colored_equations.add(equation)
    candidates = [j for j in sorted(incidence[equation]) if unknowns.highest(j)]
    for j in candidates:
        if j not in assignment:
            assignment[j] = equation
            return True
    for j in candidates:
        if j not in colored_variables:
            colored_variables.add(j)
            if _augment(assignment[j], incidence, unknowns, assignment, colored_equations, colored_variables):
                assignment[j] = equation
                return True
    return False


def _maximum_matching(incidence: list[set[int]], allowed) -> dict[int, int]:
    """{equation: variable} of a maximum matching (augmenting paths)."""
    owner: dict[int, int] = {}

    def augment(equation: int, visited: set[int]) -> bool:
        for j in sorted(incidence[equation]):
            if allowed(j) and j not in visited:
                visited.add(j)
                if j not in owner or augment(owner[j], visited):
                    owner[j] = equation
                    return True
        return False

    for equation in range(len(incidence)):
        augment(equation, set())
    return {equation: j for j, equation in owner.items()}


def _check_structurally_nonsingular(model_name: str, incidence, unknowns: _Unknowns, texts: list[str]) -> None:
    """Raise when no differentiation can help: the equations do not even match the variables.

    The message names the Dulmage–Mendelsohn parts: the equations that over-determine a set of
    variables, and the variables that no equation determines, each found along alternating
    paths from what a maximum matching leaves unmatched (not an arbitrary unmatched unknown).
    """
    n_bases = len(unknowns.names)
    base_incidence = [{unknowns.base[j] for j in row} for row in incidence]
    matching = _maximum_matching(base_incidence, lambda b: True)
    if len(matching) == len(incidence):
        return
    equation_of = {b: e for e, b in matching.items()}
    over_equations, over_variables = set(), set()
    frontier = [e for e in range(len(incidence)) if e not in matching]
    while frontier:
        e = frontier.pop()
        if e in over_equations:
            continue
        over_equations.add(e)
        for b in base_incidence[e]:
            over_variables.add(b)
            if b in equation_of:
                frontier.append(equation_of[b])
    under_variables, under_equations = set(), set()
    frontier_variables = [b for b in range(n_bases) if b not in equation_of]
    while frontier_variables:
        b = frontier_variables.pop()
        if b in under_variables:
            continue
        under_variables.add(b)
        for e, row in enumerate(base_incidence):
            if b in row:
                under_equations.add(e)
                if e in matching:
                    frontier_variables.append(matching[e])
    parts = []
    if over_equations:
        parts.append(f"equations {describe_equations(sorted(over_equations), texts)} over-determine "
                     f"{_names(over_variables, unknowns)} ({len(over_equations)} equations for "
                     f"{len(over_variables)} unknowns)")
    if under_variables:
        where = (f"in {len(under_equations)} equations: {describe_equations(sorted(under_equations), texts)}"
                 if under_equations else "in no equation")
        parts.append(f"{_names(under_variables, unknowns)} under-determined ({len(under_variables)} unknowns {where})")
    raise UnsupportedModelError(f"{model_name}: structurally singular: " + "; ".join(parts))


def _names(bases, unknowns: _Unknowns) -> str:
    return ", ".join(sorted(unknowns.names[b] for b in bases))


def _select_dummies(model_name, equations, texts, parent, child, unknowns: _Unknowns,
                    known_values: dict[str, float], state_select: dict[str, int]) -> set[int]:
    """Mattsson and Söderlind's selection of dummy derivatives.

    The differentiated equations form groups G_1 (the highest derivatives of every equation that
    was differentiated), G_2 (those of them that are themselves derivatives, once integrated),
    and so on; group k chooses as many dummies as it has equations among the candidates
    C_k (the highest derivatives, integrated k - 1 times), such that its Jacobian with respect
    to them is regular, and the choice of group k + 1, differentiated, is part of group k's.
    The groups choose from the lowest (the constraints on positions, where the choice decides
    which positions stay states) up, each extending the derivatives of the one below.
    """
    integral_of = {rate: j for j, rate in enumerate(unknowns.derivative) if rate is not None}
    groups = []
    group = [i for i in range(len(equations)) if parent[i] is not None and child[i] is None]
    while group:
        groups.append(group)
        group = [parent[i] for i in group if parent[parent[i]] is not None]
    candidates = [j for j in range(len(unknowns.symbols)) if unknowns.highest(j) and unknowns.level[j] > 0]
    candidate_levels = [sorted(candidates)]
    for _ in groups[1:]:
        candidates = [integral_of[j] for j in candidates if unknowns.level[integral_of[j]] > 0]
        candidate_levels.append(sorted(candidates))
    dummies: set[int] = set()
    below: list[int] = []
    for group, candidates in reversed(list(zip(groups, candidate_levels))):
        required = [unknowns.derivative[j] for j in below]
        below = _regular_columns(model_name, [equations[i] for i in group], [texts[i] for i in group],
                                 candidates, required, unknowns, known_values, state_select)
        dummies.update(below)
    return dummies


def _regular_columns(model_name, rows: list[ca.SX], row_texts, candidates: list[int], required: list[int],
                     unknowns: _Unknowns, known_values: dict[str, float], state_select: dict[str, int]) -> list[int]:
    """Extend ``required`` to len(rows) candidate columns whose Jacobian is regular at the start values.

    Candidates go by the stateSelect of the variable a dummy would take out of the states
    (never first, always not at all; a variable the model never differentiates as avoid,
    unless it says otherwise; a higher derivative, which would make an unnamed state, as avoid),
    then the higher derivative first; within one class, the column with the largest part
    orthogonal to those already chosen (Gram-Schmidt pivoting), so that the selection stays
    regular as far from the start as it can.
    """
    present = set().union(*(_incidence(row, unknowns) for row in rows))
    candidates = [j for j in candidates if j in present or j in required]
    columns = ca.vertcat(*[unknowns.symbols[j] for j in candidates])
    jacobian = ca.densify(ca.jacobian(ca.vertcat(*rows), columns))
    free = ca.symvar(jacobian)
    evaluate = ca.Function("dummy_jacobian", free, [jacobian])
    values = evaluate.call([known_values.get(s.name(), 0.0) for s in free])[0].full()

    def priority(k: int) -> tuple[int, int]:
        j = candidates[k]
        if unknowns.level[j] > 1:
            return STATE_SELECT_AVOID, -unknowns.level[j]
        base = unknowns.base[j]
        default = STATE_SELECT_DEFAULT if base < unknowns.declared_states else STATE_SELECT_AVOID
        return state_select.get(unknowns.names[base], default), -unknowns.level[j]

    chosen: list[int] = []
    basis = np.zeros((len(rows), 0))
    tolerance = 1e-10 * max(np.abs(values).max(initial=0.0), 1.0)

    def orthogonal_part(k: int) -> np.ndarray:
        return values[:, k] - basis @ (basis.T @ values[:, k])

    for j in required:
        part = orthogonal_part(candidates.index(j))
        if np.linalg.norm(part) <= tolerance:
            break
        chosen.append(j)
        basis = np.column_stack([basis, part / np.linalg.norm(part)])
    if len(chosen) == len(required):
        free_columns = [k for k in range(len(candidates)) if candidates[k] not in required]
        for key in sorted({priority(k) for k in free_columns}):
            same = [k for k in free_columns if priority(k) == key]
            while same and len(chosen) < len(rows):
                best = max(same, key=lambda k: np.linalg.norm(orthogonal_part(k)))
                part = orthogonal_part(best)
                if np.linalg.norm(part) <= tolerance:
                    break
                if key[0] == STATE_SELECT_ALWAYS:
                    raise UnsupportedModelError(
                        f"{model_name}: index reduction must make {unknowns.name(candidates[best])} a dummy "
                        "derivative, but its variable has stateSelect = always")
                chosen.append(candidates[best])
                basis = np.column_stack([basis, part / np.linalg.norm(part)])
                same.remove(best)
    if len(chosen) < len(rows):
        raise UnsupportedModelError(
            f"{model_name}: no regular choice of dummy derivatives at the start values for the "
            f"constraints {'; '.join(t + ' = 0' for t in row_texts)} among "
            f"{', '.join(unknowns.name(j) for j in candidates)}; give start values that satisfy the "
            "constraints away from a singular configuration")
    return chosen


def _partition(equations, texts, unknowns: _Unknowns, dummies: set[int], variables: list) -> ReducedSystem:
    """States are the variables whose derivative exists and is no dummy; everything else is unknown.

    ``variables`` are the model's variables in base order; a derivative that becomes a state
    (rare: a derivative of an algebraic variable kept by stateSelect) is named der(name).
    """
    state_variables, states, derivatives = [], [], []
    algebraic_variables, algebraics, internal = [], [], []
    for j, symbol in enumerate(unknowns.symbols):
        rate = unknowns.derivative[j]
        if rate is not None and rate not in dummies:
            base = variables[unknowns.base[j]]
            state_variables.append(base if unknowns.level[j] == 0 else dataclasses.replace(
                base, name=symbol.name(), start=0.0, fixed=False,
                attributes=dataclasses.replace(base.attributes, description=f"Time derivative of {base.name}")))
            states.append(symbol)
            derivatives.append(unknowns.symbols[rate])
    taken = {s.name() for s in states} | {d.name() for d in derivatives}
    for j, symbol in enumerate(unknowns.symbols):
        if symbol.name() in taken:
            continue
        if unknowns.level[j] == 0:
            algebraic_variables.append(variables[unknowns.base[j]])
            algebraics.append(symbol)
        else:
            internal.append(symbol)
    return ReducedSystem(
        residual=ca.vertcat(*equations), equation_texts=list(texts), state_variables=state_variables,
        states=states, derivatives=derivatives, algebraic_variables=algebraic_variables, algebraics=algebraics,
        internal=internal)
