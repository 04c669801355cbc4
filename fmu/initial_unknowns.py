"""The initial unknowns of an FMU and their exact Jacobian with respect to the knowns of
Initialization Mode.

In Initialization Mode the knowns are the tunable parameters p, the inputs u and the start values
of the states with ``initial = "exact"``. The initial unknowns follow from them:

* the calculated parameters pc(p);
* the states x0: an exact state is its start value, a state fixed to a start expression takes
  its value, the free states solve the initial equations R(x0, u, p) = 0 (by Newton, in C);
* the state derivatives and algebraic variables [der(x); z] = F(t, x0, u, p), through the
  nonlinear algebraic loops.

Their Jacobian with respect to k = [x; u; p], at the initialisation's solution:

    d x0_given / dk = d start / dk                 (exact states: the identity; expressions: in p)
    d x0_free / dk = -(dR/dx_free)^-1 (dR/dx_given  d x0_given/dk + dR/d[u; p])
                                                     (implicit function theorem, R = 0 at x0)
    d F / dk = dF/dx  d x0/dk + dF/d[u; p]         (through the loops: ExplicitModel.jacobian_wrt)
    d pc / dk = d pc / dp

An unknown that an initial equation pins — der(x) = 0 of a steady state, a fixed algebraic
z = start — takes the derivative of the value it is pinned to instead: the formula above would
give it a dependency that only cancels numerically (for der(x) = u - x^3 at x0 = u^(1/3):
1 - 3 x0^2 / (3 x0^2)), which the model description must not declare. Entries that simplify to
the constant 0 are dropped for the same reason.

Its sparsity is the exact structure the model description declares as InitialUnknowns
dependencies; the FMU evaluates it for fmi2GetDirectionalDerivative, fmi3GetDirectionalDerivative
and fmi3GetAdjointDerivative in Initialization Mode.
"""
from __future__ import annotations

import casadi as ca

from .symbolic import ExplicitModel


def initial_knowns(model: ExplicitModel) -> ca.SX:
    """The columns of :func:`initial_jacobian`: [x; u; p] (only the exact states' columns can be
    nonzero; the other states' start values are a guess or overwritten)."""
    return ca.vertcat(model.x, model.u, model.p)


def initial_unknowns(model: ExplicitModel) -> ca.SX:
    """The rows of :func:`initial_jacobian`: [pc; x; der(x); z], the order of the value
    references (calculated parameters, states, derivatives, algebraics)."""
    return ca.vertcat(model.calculated_parameter_values, model.x, model.unknowns())


def initial_jacobian(model: ExplicitModel) -> ca.SX:
    """d[pc; x0; der(x); z]/d[x; u; p] in Initialization Mode, an expression of (t, x, u, p) to be
    evaluated with x at the initialisation's solution (and the loops' unknowns at theirs)."""
    knowns = initial_knowns(model)
    n_states = model.x.numel()
    state_sensitivity = _initial_state_sensitivity(model, knowns)
    unknowns_jacobian = model.jacobian_wrt(knowns)
    # [der(x); z] depend on the knowns directly (the u and p columns) and through x0
    direct = ca.horzcat(ca.SX(unknowns_jacobian.size1(), n_states), unknowns_jacobian[:, n_states:])
    through_states = ca.mtimes(unknowns_jacobian[:, :n_states], state_sensitivity)
    rows = through_states + direct
    for index, value in _pinned_unknowns(model).items():
        rows[index, :] = ca.jacobian(value, knowns)
    return ca.sparsify(ca.vertcat(ca.jacobian(model.calculated_parameter_values, knowns), state_sensitivity, rows))


def _pinned_unknowns(model: ExplicitModel) -> dict[int, ca.SX]:
    """{row of [der(x); z]: its value at the start} for the unknowns F_i that an initial equation
    R_j pins: R_j - F_i does not vary with the states and the loops' unknowns, so that at the
    solution (R_j = 0) F_i = F_i - R_j, an expression of the knowns only."""
    if model.initialisation is None:
        return {}
    unknowns, residual = model.unknowns(), model.initialisation.residual
    varying = ca.vertcat(model.x, *[loop.unknowns for loop in model.loops])
    pinned: dict[int, ca.SX] = {}
    for j in range(residual.numel()):
        for i in range(unknowns.numel()):
            value = unknowns[i] - residual[j]
            if i not in pinned and ca.jacobian(value, varying).is_zero():
                pinned[i] = value
                break
    return pinned


def _initial_state_sensitivity(model: ExplicitModel, knowns: ca.SX) -> ca.SX:
    """d x0/d[x; u; p]: the given states by differentiating their start, the free ones by the
    implicit function theorem through the initial equations."""
    n_states = model.x.numel()
    initialisation = model.initialisation
    if initialisation is None:  # every state starts at its (set) start value
        return ca.jacobian(model.x, knowns)
    free = initialisation.free
    given = [i for i in range(n_states) if i not in free]
    starts = [initialisation.start_values.get(i, model.x[i]) for i in range(n_states)]
    rows: dict[int, ca.SX] = {i: ca.jacobian(starts[i], knowns) for i in given}
    if free:
        residual = initialisation.residual
        given_states = ca.vertcat(*[model.x[i] for i in given]) if given else ca.SX(0, 1)
        given_sensitivity = ca.vertcat(*[rows[i] for i in given]) if given else ca.SX(0, knowns.numel())
        # R's own dependence on the knowns: u and p only; its x columns come through the given states
        direct = ca.jacobian(residual, knowns)
        direct = ca.horzcat(ca.SX(direct.size1(), n_states), direct[:, n_states:])
        total = direct + ca.mtimes(ca.jacobian(residual, given_states), given_sensitivity)
        free_sensitivity = -ca.solve(ca.jacobian(residual, ca.vertcat(*[model.x[i] for i in free])), total)
        rows.update({index: free_sensitivity[position, :] for position, index in enumerate(free)})
    return ca.vertcat(*[rows[i] for i in range(n_states)]) if n_states else ca.SX(0, knowns.numel())
