"""From pymoca's CasADi DAE to an explicit ODE with exact Jacobians.

pymoca gives the model as implicit residual equations r(t, x, der(x), z, u, p) = 0 in CasADi MX.
The unknowns are the state derivatives der(x) and the algebraic variables z. This module sorts
the equations into block lower triangular form (CasADi's ``btf``), solves each block for its
unknowns — every block must be linear in its own unknowns, which holds for mechanical models
written in terms of accelerations — and gives the explicit form

    der(x) = f(t, x, u, p),     z = h(t, x, u, p)

on SX symbols, so that CasADi can differentiate it exactly and generate self-contained C.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from .errors import UnsupportedModelError
from .events import EventSystem, build_event_system, event_symbols, generate_model
from .frontend import ModelicaPackage
from .index_reduction import reduce_index


@dataclass(frozen=True)
class Variable:
    """A scalar model variable with the metadata the FMU carries."""

    name: str
    start: float
    unit: str = ""
    description: str = ""
    fixed: bool = False
    type_name: str = "Real"  # Real, Integer or Boolean
    minimum: float | None = None
    maximum: float | None = None
    nominal: float | None = None
    quantity: str = ""
    display_unit: str = ""
    final: bool = False  # final parameter: fixed at build time, not settable


@dataclass
class ExplicitModel:
    """The model as an explicit ODE on SX symbols.

    Attributes
    ----------
    name : str
        Fully qualified Modelica name.
    time : ca.SX
        Independent variable (s).
    states, inputs, parameters, algebraics : list[Variable]
        Variables in model order; ``outputs`` names those with ``output`` causality.
    x, u, p : ca.SX
        Column vectors of the state, input and parameter symbols.
    state_derivatives : ca.SX
        f(t, x, u, p), one entry per state.
    algebraic_values : ca.SX
        h(t, x, u, p), one entry per algebraic variable.
    """

    name: str
    description: str
    time: ca.SX
    states: list[Variable]
    inputs: list[Variable]
    parameters: list[Variable]
    algebraics: list[Variable]
    outputs: set[str]
    x: ca.SX
    u: ca.SX
    p: ca.SX
    state_derivatives: ca.SX
    algebraic_values: ca.SX
    equation_texts: list[str] = field(default_factory=list)
    events: EventSystem | None = None

    @property
    def p_and_d(self) -> ca.SX:
        """The ``p`` argument of the generated functions: the parameters, then the discrete
        variables (the FMU lays them out contiguously; both are constant between events)."""
        return ca.vertcat(self.p, self.events.d) if self.events else self.p

    def unknowns(self) -> ca.SX:
        """[der(x); z] as expressions of (t, x, u, p)."""
        return ca.vertcat(self.state_derivatives, self.algebraic_values)

    def jacobian_wrt(self, knowns: ca.SX) -> ca.SX:
        """Exact Jacobian of [der(x); z] with respect to ``knowns``."""
        return ca.jacobian(self.unknowns(), knowns)

    def derivatives_function(self, name: str = "model_derivatives") -> ca.Function:
        """CasADi Function (t, x, u, p) -> der(x): what an integrator needs, nothing more."""
        return ca.Function(name, [self.time, self.x, self.u, self.p_and_d], [self.state_derivatives],
                           ["t", "x", "u", "p"], ["xdot"])

    def evaluation_function(self, name: str = "model_evaluate") -> ca.Function:
        """CasADi Function (t, x, u, p) -> (der(x), z)."""
        return ca.Function(
            name,
            [self.time, self.x, self.u, self.p_and_d],
            [self.state_derivatives, self.algebraic_values],
            ["t", "x", "u", "p"],
            ["xdot", "z"],
        )

    def jacobian_function(self, name: str = "model_jacobian") -> ca.Function:
        """CasADi Function (t, x, u, p) -> dense d[der(x); z]/d[x; u], column-major."""
        jacobian = ca.densify(self.jacobian_wrt(ca.vertcat(self.x, self.u)))
        return ca.Function(
            name, [self.time, self.x, self.u, self.p_and_d], [jacobian], ["t", "x", "u", "p"], ["J"]
        )


def explicit_model(package: ModelicaPackage, model_name: str) -> ExplicitModel:
    """Translate ``model_name`` of ``package`` into an :class:`ExplicitModel`.

    Raises
    ------
    UnsupportedModelError
        When the model is unbalanced, structurally singular, has a block that is nonlinear in
        its unknowns, or uses features outside the supported subset (discrete variables,
        delays); the message names the equations and variables concerned.
    """
    package.model_class(model_name)  # a clear ModelNotFoundError before pymoca's own
    try:
        dae, hybrid = generate_model(package.tree, model_name, {"check_balanced": False})
    except Exception as error:  # pymoca raises bare Exceptions for semantic errors
        raise UnsupportedModelError(f"{model_name}: pymoca could not flatten the model: {error}") from error
    descriptions = package.descriptions(model_name)
    finals = package.final_names(model_name)
    if dae.delay_states:
        raise UnsupportedModelError(f"{model_name}: delay() is not supported")

    def variables(pymoca_variables) -> list[Variable]:
        result = []
        for variable in pymoca_variables:
            name = variable.symbol.name()
            result.append(
                Variable(
                    name=name,
                    start=_as_float(variable.value if "parameter" in variable.prefixes else variable.start, name),
                    unit=getattr(variable, "unit", None) or "",  # absent when undeclared
                    description=descriptions.get(name, ""),
                    fixed=bool(variable.fixed),
                    type_name=_TYPE_NAMES.get(variable.python_type, "Real"),
                    minimum=_finite_or_none(variable.min),
                    maximum=_finite_or_none(variable.max),
                    nominal=_finite_or_none(variable.nominal) or None,  # pymoca's 0 means none given
                    quantity=getattr(variable, "quantity", None) or "",
                    display_unit=getattr(variable, "displayUnit", None) or "",
                    final=name in finals,
                )
            )
        return result

    states = variables(dae.states)
    algebraics = variables(dae.alg_states)
    inputs = variables([v for v in dae.inputs if v.symbol.name() not in hybrid.event_input_names])
    parameters = variables(dae.parameters)
    for discrete in [v for v in dae.alg_states + dae.states if v.python_type is not float]:
        raise UnsupportedModelError(
            f"{model_name}: variable {discrete.symbol.name()!r} is {discrete.python_type.__name__}; "
            "only Real variables are supported"
        )

    def symbols(group: list[Variable]) -> list[ca.SX]:
        return [ca.SX.sym(v.name) for v in group]

    time = ca.SX.sym("time")
    x_symbols, dx_symbols = symbols(states), [ca.SX.sym(f"der({v.name})") for v in states]
    z_symbols, u_symbols, p_symbols = symbols(algebraics), symbols(inputs), symbols(parameters)
    constants = [ca.DM(c.value) for c in dae.constants]
    residual_function = dae.dae_residual_function
    event_inputs, model_inputs = event_symbols(hybrid, dae.inputs), iter(u_symbols)
    residual_inputs = [
        time, ca.vertcat(*x_symbols), ca.vertcat(*dx_symbols), ca.vertcat(*z_symbols),
        ca.vertcat(*[event_inputs[v.symbol.name()] if v.symbol.name() in event_inputs else next(model_inputs)
                     for v in dae.inputs]),
        ca.vertcat(*constants), ca.vertcat(*p_symbols),
    ]
    residual = residual_function(*residual_inputs)
    equation_texts = [str(e) for e in dae.equations]
    unknown_symbols = dx_symbols + z_symbols
    reduced = reduce_index(package, model_name, residual, equation_texts, time, states, x_symbols, dx_symbols,
                           algebraics, z_symbols, u_symbols, parameters)
    if reduced is not None:  # constraints between declared states: solve the index-1 system instead
        states, algebraics, x_symbols = reduced.state_variables, reduced.algebraic_variables, reduced.states
        residual, equation_texts, unknown_symbols = reduced.residual, reduced.equation_texts, reduced.unknowns()
    unknown_names = [str(s) for s in unknown_symbols]
    solution = _solve_sorted(model_name, residual, unknown_symbols, unknown_names, equation_texts)

    n_states = len(states)
    events = None if hybrid.empty else build_event_system(
        model_name, hybrid, dae, event_inputs, residual_inputs, ca.vertcat(*unknown_symbols), ca.vertcat(*solution),
        x_symbols, [v.name for v in states], time,
        sorted(variables([v for v in dae.inputs if v.symbol.name() in hybrid.discrete]),
               key=lambda v: hybrid.discrete.index(v.name)))
    algebraic_values = solution[n_states:n_states + len(algebraics)]
    if events is not None:  # between events, the flags and samples are false
        solution = [ca.substitute(value, events.quiet, ca.SX.zeros(events.quiet.shape)) for value in solution]
        algebraic_values = solution[n_states:n_states + len(algebraics)]
        # the indicators as variables too: FMI 3 names each event indicator by a value reference
        indicators = [events.indicators[i] for i in range(events.indicators.numel())]
        algebraics = algebraics + [Variable(name=f"eventIndicator[{i + 1}]", start=0.0,
                                            description=f"Event indicator: {indicator}")
                                   for i, indicator in enumerate(indicators)]
        algebraic_values = algebraic_values + indicators
    return ExplicitModel(
        name=model_name,
        description=package.model_description_text(model_name),
        time=time,
        states=states,
        inputs=inputs,
        parameters=parameters,
        algebraics=algebraics,
        outputs=set(dae.outputs),
        x=ca.vertcat(*x_symbols),
        u=ca.vertcat(*u_symbols),
        p=ca.vertcat(*p_symbols),
        state_derivatives=ca.vertcat(*solution[:n_states]),
        algebraic_values=ca.vertcat(*algebraic_values),
        equation_texts=equation_texts,
        events=events,
    )


_TYPE_NAMES = {float: "Real", int: "Integer", bool: "Boolean"}


def _finite_or_none(value) -> float | None:
    """A min/max/nominal attribute as a number; None when absent, infinite or not a literal."""
    try:
        number = float(value)
    except (TypeError, ValueError, RuntimeError):
        return None
    return number if np.isfinite(number) else None


def _as_float(value, name: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise UnsupportedModelError(
            f"variable {name!r}: start or binding value {value!r} is not a number "
            "(parameter expressions must be literal here)"
        ) from None


def _solve_sorted(model_name, residual: ca.SX, unknowns: list[ca.SX], unknown_names, equation_texts) -> list[ca.SX]:
    """Solve residual(unknowns) = 0 block by block; return the unknowns' expressions in order."""
    n_equations, n_unknowns = residual.numel(), len(unknowns)
    if n_equations != n_unknowns:
        raise UnsupportedModelError(
            f"{model_name}: unbalanced model: {n_equations} equations for {n_unknowns} unknowns "
            f"({', '.join(unknown_names)})"
        )
    unknown_vector = ca.vertcat(*unknowns)
    incidence = ca.jacobian(residual, unknown_vector).sparsity()
    _check_structurally_regular(model_name, incidence, unknown_names, equation_texts)
    _, row_perm, col_perm, row_block, col_block, _, _ = incidence.btf()

    solved: dict[int, ca.SX] = {}
    substituted_from: list[ca.SX] = []
    substituted_to: list[ca.SX] = []
    for block in range(len(row_block) - 1):
        rows = row_perm[row_block[block]:row_block[block + 1]]
        cols = col_perm[col_block[block]:col_block[block + 1]]
        block_unknowns = ca.vertcat(*[unknowns[c] for c in cols])
        block_residual = ca.vertcat(*[residual[r] for r in rows])
        if substituted_from:
            block_residual = ca.substitute(
                block_residual, ca.vertcat(*substituted_from), ca.vertcat(*substituted_to)
            )
        values = _solve_block(model_name, block_residual, block_unknowns, rows, cols, unknown_names, equation_texts)
        for position, c in enumerate(cols):
            solved[c] = values[position]
            substituted_from.append(unknowns[c])
            substituted_to.append(values[position])
    return [solved[i] for i in range(n_unknowns)]


def _solve_block(model_name, residual: ca.SX, unknowns: ca.SX, rows, cols, unknown_names, equation_texts) -> ca.SX:
    """Solve one block, linear in its unknowns, for them.

    Unknowns with a constant coefficient in some equation (kinematic definitions such as
    a = der(v)) are torn off first and substituted back afterwards, so that only the truly
    coupled core (for a mechanism, the mass-matrix system) goes through a symbolic linear
    solve: that keeps the generated code small and fast.
    """
    coefficients = ca.jacobian(residual, unknowns)
    if ca.depends_on(coefficients, unknowns):
        raise UnsupportedModelError(
            f"{model_name}: equations {_describe(rows, equation_texts)} are nonlinear in "
            f"{', '.join(unknown_names[c] for c in cols)}; only blocks linear in their unknowns are supported"
        )
    equations = [residual[i] for i in range(residual.numel())]
    remaining = [unknowns[j] for j in range(unknowns.numel())]
    torn: list[tuple[ca.SX, ca.SX]] = []  # (unknown, its expression in the unknowns not yet torn)
    while len(remaining) > 1:
        pivot = next(((i, j) for i, equation in enumerate(equations) for j, unknown in enumerate(remaining)
                      if _constant_nonzero(ca.jacobian(equation, unknown))), None)
        if pivot is None:
            break
        i, j = pivot
        unknown = remaining.pop(j)
        equation = equations.pop(i)
        expression = -ca.substitute(equation, unknown, 0) / ca.jacobian(equation, unknown)
        equations = [ca.substitute(e, unknown, expression) for e in equations]
        torn.append((unknown, expression))
    core_unknowns = ca.vertcat(*remaining)
    core = ca.vertcat(*equations)
    core_coefficients = ca.jacobian(core, core_unknowns)
    offset = ca.substitute(core, core_unknowns, ca.SX.zeros(core_unknowns.shape))
    core_values = -offset / core_coefficients if len(remaining) == 1 else ca.solve(core_coefficients, -offset)
    solved = {str(u): core_values[k] for k, u in enumerate(remaining)}
    known_symbols, known_values = list(remaining), [core_values[k] for k in range(len(remaining))]
    for unknown, expression in reversed(torn):
        value = ca.substitute(expression, ca.vertcat(*known_symbols), ca.vertcat(*known_values))
        solved[str(unknown)] = value
        known_symbols.append(unknown)
        known_values.append(value)
    return ca.vertcat(*[solved[str(unknowns[j])] for j in range(unknowns.numel())])


def _constant_nonzero(coefficient: ca.SX) -> bool:
    return coefficient.is_constant() and float(coefficient) != 0.0


def _check_structurally_regular(model_name, incidence: ca.Sparsity, unknown_names, equation_texts) -> None:
    """Raise naming the equations and unknowns left unmatched by a maximum matching."""
    rows, cols = incidence.get_triplet()
    graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=incidence.shape)
    match_of_row = maximum_bipartite_matching(graph, perm_type="column")
    unmatched_rows = [r for r, c in enumerate(match_of_row) if c < 0]
    if not unmatched_rows:
        return
    matched_cols = {c for c in match_of_row if c >= 0}
    unmatched_cols = [c for c in range(incidence.shape[1]) if c not in matched_cols]
    raise UnsupportedModelError(
        f"{model_name}: structurally singular: equations {_describe(unmatched_rows, equation_texts)} "
        f"cannot be matched to an unknown; unmatched unknowns: "
        f"{', '.join(unknown_names[c] for c in unmatched_cols)}"
    )


def _describe(rows, equation_texts) -> str:
    return "; ".join(f"#{r + 1} [{equation_texts[r]} = 0]" for r in rows)
