"""From pymoca's CasADi DAE to an explicit ODE with exact Jacobians.

pymoca gives the model as implicit residual equations r(t, x, der(x), z, u, p) = 0 in CasADi MX.
The unknowns are the state derivatives der(x) and the algebraic variables z. This module sorts
the equations into block lower triangular form (CasADi's ``btf``), solves each block for its
unknowns — symbolically when it is linear in them, which holds for mechanical models written in
terms of accelerations; otherwise, after tearing, as an algebraic loop that the generated code
solves by Newton — and gives the explicit form

    der(x) = f(t, x, u, p, w),     z = h(t, x, u, p, w),     0 = g(t, x, u, p, w)

on SX symbols (w: the unknowns of the algebraic loops, none for most models), so that CasADi
can differentiate it exactly and generate self-contained C. Parameters bound to expressions,
assertions and the initialisation problem are translated alongside.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

from . import pymoca_compat
from .errors import UnsupportedModelError, describe_equations
from .events import EventSystem, build_event_system, event_symbols, generate_model
from .frontend import ModelicaPackage
from .index_reduction import reduce_index, state_selects

pymoca_compat.apply()


@dataclass(frozen=True)
class VariableAttributes:
    """What the model description says of a variable besides its name, start value and group:
    declared once here for the model's :class:`Variable` and the FMU's variable table
    (:class:`fmu.variables.TableEntry`)."""

    unit: str = ""
    description: str = ""
    type_name: str = "Real"  # Real, Integer or Boolean
    minimum: float | None = None
    maximum: float | None = None
    nominal: float | None = None
    quantity: str = ""
    display_unit: str = ""
    final: bool = False  # final parameter: fixed at build time, not settable


@dataclass(frozen=True)
class Variable:
    """A scalar model variable with the metadata the FMU carries."""

    name: str
    start: float
    attributes: VariableAttributes = VariableAttributes()
    fixed: bool = False  # the start value holds at initialisation (Modelica's fixed)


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
        Column vectors of the state, input and (tunable) parameter symbols.
    state_derivatives : ca.SX
        f(t, x, u, p), one entry per state.
    algebraic_values : ca.SX
        h(t, x, u, p), one entry per algebraic variable.
    calculated_parameters : list[Variable]
        Parameters bound to expressions; ``calculated_parameter_values`` gives them in p.
    assertions : list[tuple[ca.SX, str]]
        (condition in t, x, u, p; message) of each ``assert``: the condition is nonzero when it holds.
    initialisation : Initialisation or None
        How the states get their initial values, when not simply from their start values.
    loops : list[AlgebraicLoop]
        Nonlinear algebraic loops, in solution order: the expressions above may contain their
        unknowns, which the generated functions solve for by Newton.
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
    calculated_parameters: list[Variable] = field(default_factory=list)
    calculated_parameter_values: ca.SX = field(default_factory=lambda: ca.SX(0, 1))
    assertions: list[tuple[ca.SX, str]] = field(default_factory=list)
    initialisation: "Initialisation | None" = None
    loops: list["AlgebraicLoop"] = field(default_factory=list)

    @property
    def p_and_d(self) -> ca.SX:
        """The ``p`` argument of the generated functions: the parameters, then the discrete
        variables (the FMU lays them out contiguously; both are constant between events)."""
        return ca.vertcat(self.p, self.events.d) if self.events else self.p

    def unknowns(self) -> ca.SX:
        """[der(x); z] as expressions of (t, x, u, p)."""
        return ca.vertcat(self.state_derivatives, self.algebraic_values)

    def jacobian_wrt(self, knowns: ca.SX) -> ca.SX:
        """Exact Jacobian of [der(x); z] with respect to ``knowns``; through the algebraic loops
        by the implicit function theorem (in terms of the loops' unknowns, at their solution)."""
        return self.total_jacobian(self.unknowns(), knowns)

    def total_jacobian(self, expression: ca.SX, knowns: ca.SX) -> ca.SX:
        """d expression / d knowns, the loops' unknowns w depending on the knowns through
        residual(w, knowns) = 0: dw/dk = -(dr/dw)^-1 (dr/dk + dr/dw_earlier dw_earlier/dk)."""
        jacobian = ca.jacobian(expression, knowns)
        earlier, sensitivities = [], []
        for loop in self.loops:
            direct = ca.jacobian(loop.residual, knowns)
            if earlier:
                direct = direct + ca.mtimes(ca.jacobian(loop.residual, ca.vertcat(*earlier)), ca.vertcat(*sensitivities))
            sensitivities.append(-ca.solve(ca.jacobian(loop.residual, loop.unknowns), direct))
            earlier.append(loop.unknowns)
        if earlier:
            jacobian = jacobian + ca.mtimes(ca.jacobian(expression, ca.vertcat(*earlier)), ca.vertcat(*sensitivities))
        return jacobian

    def function(self, name: str, outputs: list[ca.SX], output_names: list[str],
                 loop_residuals: bool = False) -> ca.Function:
        """CasADi Function (t, x, u, p) -> ``outputs``, the algebraic loops solved by Newton
        (CasADi's fast_newton, code-generated) from their start values; with ``loop_residuals``
        a last output holds each loop equation's residual at the solution found."""
        knowns, names = [self.time, self.x, self.u, self.p_and_d], ["t", "x", "u", "p"]
        extra_names = ["loop_residual"] if loop_residuals else []
        if not self.loops:
            return ca.Function(name, knowns, outputs + ([ca.SX(0, 1)] if loop_residuals else []), names,
                               output_names + extra_names)
        arguments = [ca.MX.sym(n, k.numel()) for n, k in zip(names, knowns)]
        known_symbols = ca.vertcat(*knowns)
        earlier, solved, residuals = [], [], []
        for index, loop in enumerate(self.loops):
            residual = ca.Function(f"{name}_loop{index + 1}", [loop.unknowns, ca.vertcat(known_symbols, *earlier)],
                                   [loop.residual])
            newton = ca.rootfinder(f"{name}_loop{index + 1}_newton", "fast_newton", residual,
                                   {"abstol": NEWTON_TOLERANCE, "max_iter": NEWTON_ITERATIONS, "error_on_fail": False})
            parameters = ca.vertcat(*arguments, *solved)
            unknowns = newton(ca.DM(loop.guesses), parameters)
            residuals.append(residual(unknowns, parameters))
            solved.append(unknowns)
            earlier.append(loop.unknowns)
        explicit = ca.Function(f"{name}_explicit", knowns + [ca.vertcat(*earlier)], outputs)
        values = explicit(*arguments, ca.vertcat(*solved))
        values = list(values) if isinstance(values, (list, tuple)) else [values]
        return ca.Function(name, arguments, values + ([ca.vertcat(*residuals)] if loop_residuals else []), names,
                           output_names + extra_names)

    def loop_equation_texts(self) -> list[str]:
        """The equation of each entry of the ``loop_residual`` output."""
        return [text for loop in self.loops for text in loop.texts]

    def derivatives_function(self, name: str = "model_derivatives") -> ca.Function:
        """CasADi Function (t, x, u, p) -> (der(x), loop residuals): what an integrator needs."""
        return self.function(name, [self.state_derivatives], ["xdot"], loop_residuals=True)

    def evaluation_function(self, name: str = "model_evaluate") -> ca.Function:
        """CasADi Function (t, x, u, p) -> (der(x), z, calculated parameters, loop residuals)."""
        return self.function(name, [self.state_derivatives, self.algebraic_values, self.calculated_parameter_values],
                             ["xdot", "z", "pc"], loop_residuals=True)

    def checks_function(self, name: str = "model_checks") -> ca.Function:
        """CasADi Function (t, x, u, p) -> one entry per assertion, nonzero where it holds."""
        conditions = _column([ca.if_else(condition, 1, 0) for condition, _ in self.assertions])
        return self.function(name, [conditions], ["holds"])

    def jacobian_function(self, name: str = "model_jacobian") -> ca.Function:
        """CasADi Function (t, x, u, p) -> d[der(x); z]/d[x; u], sparse (the C glue scatters it)."""
        return self.function(name, [self.jacobian_wrt(ca.vertcat(self.x, self.u))], ["J"])


#: Newton (algebraic loops, initialisation) stops at this residual (inf-norm, in the equations'
#: own units) or after NEWTON_ITERATIONS; the generated C accepts a solution only below
#: NEWTON_ACCEPTED, so that a stalled iteration is reported rather than used.
NEWTON_TOLERANCE = 1e-12
NEWTON_ACCEPTED = 1e-9
NEWTON_ITERATIONS = 50


@dataclass(frozen=True)
class AlgebraicLoop:
    """A block of equations nonlinear in its unknowns, after tearing: solved by Newton.

    Attributes
    ----------
    unknowns : ca.SX
        The symbols of the variables Newton iterates on (the tearing variables).
    residual : ca.SX
        Zero at the solution; in (t, x, u, p) and the unknowns of earlier loops.
    guesses : list[float]
        Newton's first guess: the variables' start values.
    texts : list[str]
        The equation of each residual entry, for messages.
    """

    unknowns: ca.SX
    residual: ca.SX
    guesses: list[float]
    texts: list[str]


@dataclass
class Initialisation:
    """The initialisation problem, solved at exitInitializationMode.

    Attributes
    ----------
    free : list[int]
        Indices of the states solved for; their current values are Newton's first guess.
    residual : ca.SX
        Zero at the solution, in (t, x, u, p): the initial equations (der(x) and algebraics
        replaced by their explicit expressions) and ``z = start`` for every fixed algebraic.
    residual_texts : list[str]
        The equation each residual entry comes from, for messages.
    start_values : dict[int, ca.SX]
        States fixed to a start value given by an expression of the parameters.
    """

    free: list[int]
    residual: ca.SX
    residual_texts: list[str]
    start_values: dict[int, ca.SX]


def explicit_model(package: ModelicaPackage, model_name: str) -> ExplicitModel:
    """Translate ``model_name`` of ``package`` into an :class:`ExplicitModel`.

    Raises
    ------
    UnsupportedModelError
        When the model is unbalanced, structurally singular, has a block that is nonlinear in
        its unknowns, its initialisation is under- or over-determined, or it uses features
        outside the supported subset (discrete variables, delays); the message names the
        equations and variables concerned.
    """
    package.model_class(model_name)  # a clear ModelNotFoundError before pymoca's own
    try:
        dae, hybrid = generate_model(package.tree, model_name, {"check_balanced": False, "expand_vectors": True})
    except Exception as error:  # pymoca raises bare Exceptions for semantic errors
        raise UnsupportedModelError(f"{model_name}: pymoca could not flatten the model: {error}") from error
    descriptions = package.descriptions(model_name)
    finals = package.final_names(model_name)
    if dae.delay_states:
        raise UnsupportedModelError(f"{model_name}: delay() is not supported")
    for discrete in [v for v in dae.alg_states + dae.states if v.python_type is not float]:
        raise UnsupportedModelError(
            f"{model_name}: variable {discrete.symbol.name()!r} is {discrete.python_type.__name__}; "
            "only Real variables are supported"
        )
    event_inputs = event_symbols(hybrid, dae.inputs)
    translation = _SxTranslation(model_name, dae, event_inputs)

    def variables(pymoca_variables, values=None) -> list[Variable]:
        result = []
        values = [v.start for v in pymoca_variables] if values is None else values
        for variable, value in zip(pymoca_variables, values):
            name = variable.symbol.name()
            result.append(
                Variable(
                    name=name,
                    start=translation.default_value(value, name),
                    attributes=VariableAttributes(
                        unit=getattr(variable, "unit", None) or "",  # absent when undeclared
                        description=descriptions.get(name, ""),
                        type_name=_TYPE_NAMES.get(variable.python_type, "Real"),
                        minimum=_finite_or_none(variable.min),
                        maximum=_finite_or_none(variable.max),
                        nominal=_finite_or_none(variable.nominal) or None,  # pymoca's 0 means none given
                        quantity=getattr(variable, "quantity", None) or "",
                        display_unit=getattr(variable, "displayUnit", None) or "",
                        final=name in finals,
                    ),
                    fixed=_is_true(variable.fixed),
                )
            )
        return result

    states = variables(dae.states, translation.state_starts)
    algebraics = variables(dae.alg_states)
    inputs = variables([v for v in dae.inputs if v.symbol.name() not in hybrid.event_input_names])
    parameters = variables(translation.tunable, [v.value for v in translation.tunable])
    calculated = [replace(v, attributes=replace(v.attributes, final=True)) for v in
                  variables(translation.calculated, [v.value for v in translation.calculated])]

    time, x_symbols, dx_symbols = translation.time, translation.x, translation.dx
    residual = translation.call(dae.dae_residual_function)
    equation_texts = [str(e) for e in dae.equations]
    unknown_symbols = dx_symbols + translation.z
    reduced = reduce_index(lambda: state_selects(package, model_name), model_name, residual, equation_texts, time, states, x_symbols, dx_symbols,
                           algebraics, translation.z, translation.u, parameters)
    if reduced is not None:  # constraints between declared states: solve the index-1 system instead
        states, algebraics, x_symbols = reduced.state_variables, reduced.algebraic_variables, reduced.states
        residual, equation_texts, unknown_symbols = reduced.residual, reduced.equation_texts, reduced.unknowns()
    unknown_names = [str(s) for s in unknown_symbols]
    loops: list[AlgebraicLoop] = []
    solution = _solve_sorted(model_name, residual, unknown_symbols, unknown_names, equation_texts,
                             {v.name: v.start for v in algebraics}, loops)
    if loops and not hybrid.empty:
        raise UnsupportedModelError(f"{model_name}: nonlinear algebraic loops are not supported together with events "
                                    f"(loop: {'; '.join(loops[0].texts)})")
    to_explicit = translation.explicit_substitution(unknown_symbols, solution)

    n_states = len(states)
    events = None if hybrid.empty else build_event_system(
        model_name, hybrid, dae, event_inputs, translation.residual_inputs,
        ca.vertcat(*unknown_symbols, *translation.p_calculated), ca.vertcat(*solution, *translation.calculated_values),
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
                                            attributes=VariableAttributes(description=f"Event indicator: {indicator}"))
                                   for i, indicator in enumerate(indicators)]
        algebraic_values = algebraic_values + indicators
    model = ExplicitModel(
        name=model_name,
        description=package.model_description_text(model_name),
        time=time,
        states=states,
        inputs=inputs,
        parameters=parameters,
        algebraics=algebraics,
        outputs=set(dae.outputs),
        x=_column(x_symbols),
        u=_column(translation.u),
        p=_column(translation.p_tunable),
        state_derivatives=_column(solution[:n_states]),
        algebraic_values=_column(algebraic_values),
        equation_texts=equation_texts,
        events=events,
        calculated_parameters=calculated,
        calculated_parameter_values=_column(translation.calculated_values),
        assertions=[(to_explicit(translation.expression(condition)), message)
                    for condition, message in getattr(dae, "assertions", [])],
        loops=loops,
    )
    if reduced is not None or events is not None:
        if dae.initial_equations or any(not _is_number(start) for start in translation.state_starts):
            raise UnsupportedModelError(
                f"{model_name}: initial equations and start values given by expressions are not supported in a "
                "model with events or one that needs index reduction")
    else:
        fixed_algebraics = [(index, translation.expression(variable.start), f"{variable.symbol.name()} = {variable.start}")
                            for index, variable in enumerate(dae.alg_states) if _is_true(variable.fixed)]
        model.initialisation = initialisation_problem(
            model, ca.vertsplit(translation.call(dae.initial_residual_function)),
            [f"{e} = 0" for e in dae.initial_equations], fixed_algebraics,
            [translation.expression(value) for value in translation.state_starts], to_explicit)
    if loops and model.initialisation and ca.depends_on(
            model.initialisation.residual, ca.vertcat(*[loop.unknowns for loop in loops])):
        raise UnsupportedModelError(f"{model_name}: initial equations that involve the nonlinear algebraic loop "
                                    f"({'; '.join(loops[0].texts)}) are not supported")
    return model


_TYPE_NAMES = {float: "Real", int: "Integer", bool: "Boolean"}


def _finite_or_none(value) -> float | None:
    """A min/max/nominal attribute as a number; None when absent, infinite or not a literal."""
    try:
        number = float(value)
    except (TypeError, ValueError, RuntimeError):
        return None
    return number if np.isfinite(number) else None


def initialisation_problem(model: ExplicitModel, initial_residuals: list[ca.SX], initial_texts: list[str],
                           fixed_algebraics: list[tuple[int, ca.SX, str]], state_starts: list[ca.SX],
                           to_explicit) -> Initialisation | None:
    """The initialisation problem of ``model``, or None when every state starts at a number.

    ``initial_residuals`` (with ``initial_texts``) are the initial equations in (t, x, der(x), z,
    u, p); ``fixed_algebraics`` (index into the algebraics, start value, text) the algebraic
    variables with ``fixed = true``; ``state_starts`` the states' start values in p;
    ``to_explicit`` takes an expression of (t, x, der(x), z, u, p) to one of (t, x, u, p).

    Without initial equations and fixed algebraics every state starts at its start value
    (``fixed=true`` or not, as tools do for an ODE). Otherwise the states without ``fixed=true``
    are the unknowns of the initial equations, and the counts must match exactly.
    """
    name = model.name
    residuals = [to_explicit(e) for e in initial_residuals]
    texts = list(initial_texts)
    for index, start, text in fixed_algebraics:
        residuals.append(model.algebraic_values[index] - to_explicit(start))
        texts.append(f"{text} (fixed = true)")
    states = model.states
    free = [i for i, v in enumerate(states) if residuals and not v.fixed]
    start_values = {i: to_explicit(value) for i, value in enumerate(state_starts)
                    if i not in free and not value.is_constant()}
    if not residuals and not start_values:
        return None
    residual = ca.vertcat(*residuals)
    free_symbols = ca.vertcat(*[model.x[i] for i in free])
    incidence = ca.jacobian(residual, free_symbols).sparsity() if free else ca.Sparsity(len(residuals), 0)
    rows, cols = incidence.get_triplet()
    graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=incidence.shape)
    match_of_row = maximum_bipartite_matching(graph, perm_type="column") if free else -np.ones(len(residuals), int)
    matched = {c for c in match_of_row if c >= 0}
    undetermined = [states[free[c]].name for c in range(len(free)) if c not in matched]
    unused = [texts[r] for r, c in enumerate(match_of_row) if c < 0]
    if undetermined:
        raise UnsupportedModelError(
            f"{name}: under-determined initialisation: {len(residuals)} initial equations for {len(free)} states "
            f"without fixed=true; not determined: {', '.join(undetermined)} (give each an initial equation or "
            "fixed=true)")
    if unused:
        raise UnsupportedModelError(
            f"{name}: over-determined initialisation: {len(residuals)} initial equations for {len(free)} states "
            f"without fixed=true; no state left for: {'; '.join(unused)} (fixed=true on "
            f"{', '.join(v.name for v in states if v.fixed) or 'no state'})")
    return Initialisation(free=free, residual=residual, residual_texts=texts, start_values=start_values)


def _is_true(value) -> bool:
    try:
        return bool(float(value))
    except (TypeError, ValueError):
        return False


class _SxTranslation:
    """pymoca's MX symbols replaced by SX symbols of (t, x, der(x), z, u, p), constants by values.

    Parameters whose binding is a number are tunable (the FMU's parameters); those bound to an
    expression are calculated parameters, replaced everywhere by their expression in the
    tunable ones, so that the model's functions take the tunable parameters only.
    """

    def __init__(self, model_name: str, dae, event_inputs: dict[str, ca.SX]):
        self.model_name = model_name
        self.time = ca.SX.sym("time")
        self.x = [ca.SX.sym(v.symbol.name()) for v in dae.states]
        self.dx = [ca.SX.sym(f"der({v.symbol.name()})") for v in dae.states]
        self.z = [ca.SX.sym(v.symbol.name()) for v in dae.alg_states]
        # pymoca's inputs: the model's inputs u, and the event machinery's variables (fmu.events)
        self.input_arguments = [event_inputs[v.symbol.name()] if v.symbol.name() in event_inputs
                                else ca.SX.sym(v.symbol.name()) for v in dae.inputs]
        self.u = [s for s in self.input_arguments if s.name() not in event_inputs]
        self.p_all = [ca.SX.sym(v.symbol.name()) for v in dae.parameters]
        self._mx = [dae.time, *[v.symbol for v in dae.states], *[v.symbol for v in dae.der_states],
                    *[v.symbol for v in dae.alg_states], *[v.symbol for v in dae.inputs],
                    *[v.symbol for v in dae.parameters]]
        self._sx = [self.time, *self.x, *self.dx, *self.z, *self.input_arguments, *self.p_all]
        self._constants_mx = [c.symbol for c in dae.constants]
        self._constants = self._constant_values(dae.constants)
        self.tunable = [v for v in dae.parameters if _is_number(v.value)]
        self.calculated = [v for v in dae.parameters if not _is_number(v.value)]
        tunable_names = {v.symbol.name() for v in self.tunable}
        self.p_tunable = [s for s in self.p_all if s.name() in tunable_names]
        self.p_calculated = [s for s in self.p_all if s.name() not in tunable_names]
        self.calculated_values = resolve_bindings(model_name, self.p_calculated,
                                                  [self.expression(v.value) for v in self.calculated])
        self.defaults = ca.DM([_number(v.value) for v in self.tunable])
        self.state_starts = [v.start for v in dae.states]
        self.dae = dae

    def _constant_values(self, constants) -> list[ca.DM]:
        values = [c.value for c in constants]
        for _ in range(len(values) + 1):  # constants bound to expressions of other constants
            if all(_is_number(v) for v in values):
                return [ca.DM(_number(v)) for v in values]
            values = [v if _is_number(v) else ca.substitute(ca.MX(v), ca.vertcat(*self._constants_mx),
                                                             ca.vertcat(*map(ca.MX, values)))
                      for v in values]
        raise UnsupportedModelError(f"{self.model_name}: constants {self._constants_mx} are not constant")

    def expression(self, value) -> ca.SX:
        """An MX expression (or number) of pymoca's symbols as SX in this translation's symbols."""
        if _is_number(value):
            return ca.SX(_number(value))
        function = ca.Function("translate", self._mx + self._constants_mx, [ca.MX(value)])
        return function(*self._sx, *self._constants)

    @property
    def residual_inputs(self) -> list[ca.SX]:
        """The arguments (t, x, der(x), z, u, constants, p) of pymoca's functions, as SX."""
        return [self.time, _column(self.x), _column(self.dx), _column(self.z), _column(self.input_arguments),
                _column(self._constants), _column(self.p_all)]

    def call(self, function: ca.Function) -> ca.SX:
        """A pymoca function of (t, x, der(x), z, u, constants, p), on this translation's symbols,
        the calculated parameters replaced by their values."""
        if function.n_out() == 0:
            return ca.SX(0, 1)
        return self.with_tunable_parameters(function(*self.residual_inputs))

    def with_tunable_parameters(self, expression: ca.SX) -> ca.SX:
        """``expression`` with every calculated parameter replaced by its value."""
        if not self.p_calculated:
            return expression
        return ca.substitute(expression, ca.vertcat(*self.p_calculated), ca.vertcat(*self.calculated_values))

    def explicit_substitution(self, unknowns: list[ca.SX], solution: list[ca.SX]):
        """A function taking an expression of (t, x, der(x), z, u, p) to one of (t, x, u, p),
        ``unknowns`` replaced by their ``solution``."""
        unknowns, values = _column(unknowns), _column(solution)

        def to_explicit(expression: ca.SX) -> ca.SX:
            expression = self.with_tunable_parameters(expression)
            return ca.substitute(expression, unknowns, values) if unknowns.numel() else expression

        return to_explicit

    def default_value(self, value, name: str) -> float:
        """The number a binding or start value takes with the tunable parameters' defaults."""
        expression = self.with_tunable_parameters(self.expression(value))
        parameters = ca.vertcat(*self.p_tunable)
        if ca.depends_on(expression, ca.vertcat(self.time, *self.x, *self.dx, *self.z, *self.input_arguments)):
            raise UnsupportedModelError(
                f"{self.model_name}: variable {name!r}: start or binding value {value} depends on "
                "variables; it may use parameters and constants only")
        evaluate = ca.Function("default", [parameters], [expression])
        return float(evaluate(self.defaults))


def resolve_bindings(model_name: str, symbols: list[ca.SX], values: list[ca.SX]) -> list[ca.SX]:
    """``values`` (the bindings of ``symbols``) with every one of ``symbols`` replaced by its own
    binding until none is left: bindings may refer to each other in any order.

    Raises
    ------
    UnsupportedModelError
        When the bindings depend on each other in a cycle (naming the variables).
    """
    if not values:
        return []
    bound, resolved = ca.vertcat(*symbols), ca.vertcat(*values)
    for _ in range(len(values) + 1):
        if not ca.depends_on(resolved, bound):
            return [resolved[i] for i in range(len(values))]
        resolved = ca.substitute(resolved, bound, resolved)
    raise UnsupportedModelError(f"{model_name}: the bindings of {', '.join(s.name() for s in symbols)} depend on "
                                "each other in a cycle")


def _column(entries: list[ca.SX]) -> ca.SX:
    """The entries as an SX column, also when there are none (vertcat() would give a DM)."""
    return ca.vertcat(*entries) if entries else ca.SX(0, 1)


def _number(value) -> float:
    return float(ca.evalf(value)) if isinstance(value, ca.MX) else float(value)


def _is_number(value) -> bool:
    if isinstance(value, (ca.MX, ca.SX)):
        return value.is_constant()
    try:
        float(value)
        return True
    except (TypeError, ValueError):
        return False


def _solve_sorted(model_name, residual: ca.SX, unknowns: list[ca.SX], unknown_names, equation_texts,
                  guesses: dict[str, float] | None = None,
                  loops: list[AlgebraicLoop] | None = None) -> list[ca.SX]:
    """Solve residual(unknowns) = 0 block by block; return the unknowns' expressions in order.

    A block nonlinear in its unknowns is appended to ``loops`` (its unknowns then stay symbols in
    the expressions; ``guesses`` by unknown name, default 0); without ``loops`` it is refused.
    """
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
        values = _solve_block(model_name, block_residual, block_unknowns, rows, cols, unknown_names, equation_texts,
                              guesses or {}, loops)
        for position, c in enumerate(cols):
            solved[c] = values[position]
            substituted_from.append(unknowns[c])
            substituted_to.append(values[position])
    return [solved[i] for i in range(n_unknowns)]


def _solve_block(model_name, residual: ca.SX, unknowns: ca.SX, rows, cols, unknown_names, equation_texts,
                 guesses: dict[str, float], loops: list[AlgebraicLoop] | None) -> ca.SX:
    """Solve one block for its unknowns.

    Unknowns with a constant coefficient in some equation (kinematic definitions such as
    a = der(v)) are torn off first and substituted back afterwards, so that only the truly
    coupled core (for a mechanism, the mass-matrix system) goes through a symbolic linear
    solve: that keeps the generated code small and fast. A core nonlinear in its unknowns
    becomes an :class:`AlgebraicLoop` on them (the tearing variables), its unknowns left as
    symbols.
    """
    coefficients = ca.jacobian(residual, unknowns)
    if ca.depends_on(coefficients, unknowns) and loops is None:
        raise UnsupportedModelError(
            f"{model_name}: equations {describe_equations(rows, equation_texts)} are nonlinear in "
            f"{', '.join(unknown_names[c] for c in cols)}; only blocks linear in their unknowns are supported"
        )
    equations = [residual[i] for i in range(residual.numel())]
    equation_rows = list(rows)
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
        equation_rows.pop(i)
        expression = -ca.substitute(equation, unknown, 0) / ca.jacobian(equation, unknown)
        equations = [ca.substitute(e, unknown, expression) for e in equations]
        torn.append((unknown, expression))
    core_unknowns = ca.vertcat(*remaining)
    core = ca.vertcat(*equations)
    core_coefficients = ca.jacobian(core, core_unknowns)
    if ca.depends_on(core_coefficients, core_unknowns):
        loops.append(AlgebraicLoop(core_unknowns, core, [guesses.get(str(u), 0.0) for u in remaining],
                                   [f"{equation_texts[r]} = 0" for r in equation_rows]))
        core_values = core_unknowns
    else:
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
        f"{model_name}: structurally singular: equations {describe_equations(unmatched_rows, equation_texts)} "
        f"cannot be matched to an unknown; unmatched unknowns: "
        f"{', '.join(unknown_names[c] for c in unmatched_cols)}"
    )
