"""First-principles truth for the cart with a double pendulum (DIPC / double-pendulum gantry crane).

Everything here is derived by sympy from two ingredients only: the positions of the three point
masses and the masses themselves. Kinetic and potential energy give the Lagrangian, Lagrange's
equations give the mass matrix ``M``, the velocity (Coriolis/centrifugal) vector ``C``, the
gravity vector ``G`` and the linearisation ``(A, B)`` about the all-zero equilibrium. Nothing is
read from the Modelica model or from the hand derivation, so this module can judge both.

Conventions (shared by the whole suite)
---------------------------------------
* Coordinates ``q = (x, theta1, theta2)``: cart position [m] (horizontal), angle of link 1 from
  the vertical [rad], angle of link 2 *relative to link 1* [rad].
* State ``(x, theta1, theta2, v, omega1, omega2)`` with ``v = dx/dt`` [m/s] and
  ``omega_i = dtheta_i/dt`` [rad/s].
* Inputs ``(F, T1, T2)``: force on the cart [N], torque at joint 1 [N m], torque at joint 2
  [N m]; they are the generalised forces of ``x``, ``theta1``, ``theta2``.
* Equations of motion in the hand derivation's sign convention ``M qdd = C + G + T``: ``C`` and
  ``G`` stand on the right-hand side.
* Positions: horizontal ``x``, vertical ``z`` (the hand derivation calls them y and x). The rail
  is at ``z = 0``. ``configuration="inverted"`` puts the masses above the rail (angles from the
  upward vertical, ``up = +1``); ``"gantry"`` hangs them below it (angles from the downward
  vertical, ``up = -1``). Gravity always points down (``-z``), which makes the gantry exactly
  the hand derivation's "reverse gravity" (``g -> -g``).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from functools import cached_property, lru_cache
from types import MappingProxyType
from typing import Callable, Mapping, Union

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from .conventions import CONFIGURATIONS, STATE_NAMES  # noqa: F401 (re-exported: the suite reads them here)
#: Sign of the vertical coordinate of the links for each configuration.
UP_SIGN = {"inverted": 1, "gantry": -1}
INPUT_NAMES = ("F", "T1", "T2")
PARAMETER_NAMES = ("m1", "m2", "m3", "l1", "l2", "g")
POSITION_NAMES = ("xm1", "zm1", "xm2", "zm2", "xm3", "zm3")

InputSpec = Union[np.ndarray, "list[float]", Callable[[float], np.ndarray], None]


class ParameterError(ValueError):
    """A plant parameter is out of range; the message names the field and its value."""


@dataclass(frozen=True)
class PlantParameters:
    """Physical parameters of the plant.

    Parameters
    ----------
    m1 : float
        Mass of the cart [kg].
    m2 : float
        Point mass at the tip of link 1 [kg].
    m3 : float
        Point mass at the tip of link 2 [kg].
    l1 : float
        Length of the massless link 1 [m].
    l2 : float
        Length of the massless link 2 [m].
    g : float
        Gravitational acceleration, pointing down [m/s^2].
    configuration : str
        ``"inverted"`` (masses above the rail) or ``"gantry"`` (masses below the rail).

    Raises
    ------
    ParameterError
        If a numeric field is not a finite positive number or the configuration is unknown.
    """

    m1: float = 1.0
    m2: float = 1.0
    m3: float = 1.0
    l1: float = 1.0
    l2: float = 1.0
    g: float = 9.8
    configuration: str = "inverted"

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name == "configuration":
                if value not in CONFIGURATIONS:
                    raise ParameterError(
                        f"PlantParameters.configuration must be one of {CONFIGURATIONS}, "
                        f"got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                    or not math.isfinite(value) or value <= 0:
                raise ParameterError(
                    f"PlantParameters.{item.name} must be a finite positive number, got {value!r}")

    def values(self) -> tuple[float, ...]:
        """Numeric values in the order of :data:`PARAMETER_NAMES` (m1, m2, m3, l1, l2, g)."""
        return tuple(float(getattr(self, name)) for name in PARAMETER_NAMES)


@dataclass(frozen=True)
class SymbolicModel:
    """Symbols and expressions of the first-principles derivation for one configuration.

    All expressions are symbolic in the parameters ``m1, m2, m3, l1, l2, g``. Time
    dependence is carried by separate symbols for coordinates, velocities and accelerations;
    :func:`total_time_derivative` takes the derivative along a motion.

    Attributes
    ----------
    configuration : str
        ``"inverted"`` or ``"gantry"``.
    parameters : mapping of str to sympy.Symbol
        ``m1, m2, m3, l1, l2, g``.
    q, qdot, qddot : tuple[sympy.Symbol, ...]
        Coordinates ``(x, theta1, theta2)``, their velocities and accelerations.
    inputs : tuple[sympy.Symbol, ...]
        ``(F, T1, T2)``.
    positions, velocities : mapping of str to sympy.Expr
        ``xm1, zm1, ...`` and ``vxm1, vzm1, ...`` (x horizontal, z vertical, rail at z = 0).
    kinetic_energy, potential_energy, lagrangian : sympy.Expr
        ``KE``, ``PE`` (zero at the rail height) and ``L = KE - PE``.
    lagrange_residuals : tuple[sympy.Expr, ...]
        ``d/dt(dL/dqdot_i) - dL/dq_i - Q_i`` for each coordinate; zero along a motion.
    mass_matrix, velocity_vector, gravity_vector : sympy.Matrix
        ``M`` (3x3), ``C`` (3x1), ``G`` (3x1) with ``M qdd = C + G + T``.
    A, B : sympy.Matrix
        Linearisation about the zero state: ``A`` (6x6), ``B`` (6x3, columns F, T1, T2).
    state_derivative : sympy.Matrix
        The nonlinear ODE (see the property).
    """

    configuration: str
    parameters: Mapping[str, sp.Symbol]
    q: tuple
    qdot: tuple
    qddot: tuple
    inputs: tuple
    positions: Mapping[str, sp.Expr]
    velocities: Mapping[str, sp.Expr]
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    lagrangian: sp.Expr
    lagrange_residuals: tuple
    mass_matrix: sp.Matrix
    velocity_vector: sp.Matrix
    gravity_vector: sp.Matrix
    A: sp.Matrix
    B: sp.Matrix

    @property
    def state(self) -> tuple:
        """State symbols in the suite's order ``(x, theta1, theta2, v, omega1, omega2)``."""
        return self.q + self.qdot

    @property
    def parameter_symbols(self) -> tuple:
        """Parameter symbols in the order of :data:`PARAMETER_NAMES`."""
        return tuple(self.parameters[name] for name in PARAMETER_NAMES)

    @cached_property
    def state_derivative(self) -> sp.Matrix:
        """Nonlinear ODE right-hand side ``(qdot, M^-1 (C + G + T))`` (6x1, unsimplified).

        The inputs ``F, T1, T2`` appear as the symbols :attr:`inputs`. Computed on first use:
        the symbolic inverse is large, and the numerics solve ``M qdd = C + G + T`` instead.
        """
        forcing = self.velocity_vector + self.gravity_vector + sp.Matrix(self.inputs)
        return sp.Matrix.vstack(sp.Matrix(self.qdot), self.mass_matrix.LUsolve(forcing))


def total_time_derivative(expr: sp.Expr, q, qdot, qddot) -> sp.Expr:
    """Time derivative of ``expr(q, qdot)`` along a motion (chain rule).

    Parameters
    ----------
    expr : sympy.Expr
        Expression in the coordinates ``q`` and velocities ``qdot`` (and constants).
    q, qdot, qddot : sequence of sympy.Symbol
        Coordinates, their velocities and their accelerations.

    Returns
    -------
    sympy.Expr
        ``sum_i dexpr/dq_i * qdot_i + dexpr/dqdot_i * qddot_i``.
    """
    return sum(sp.diff(expr, qi) * qdi + sp.diff(expr, qdi) * qddi
               for qi, qdi, qddi in zip(q, qdot, qddot))


def _fold_trig(expr: sp.Expr, theta1: sp.Symbol, theta2: sp.Symbol) -> sp.Expr:
    """Expand ``expr`` and fold the two identities a squared speed produces.

    ``sin^2 + cos^2 = 1`` for the angles ``theta1`` and ``theta1 + theta2``, and
    ``sin(theta1) sin(theta1 + theta2) = cos(theta2) - cos(theta1) cos(theta1 + theta2)``.
    Exact rewrites followed by expansion are much faster than ``sympy.simplify`` and leave the
    kinetic energy in the readable form every later expression inherits.
    """
    absolute2 = theta1 + theta2
    rules = (
        (sp.sin(theta1) ** 2, 1 - sp.cos(theta1) ** 2),
        (sp.sin(absolute2) ** 2, 1 - sp.cos(absolute2) ** 2),
        (sp.sin(theta1) * sp.sin(absolute2), sp.cos(theta2) - sp.cos(theta1) * sp.cos(absolute2)),
    )
    expr = sp.expand(expr)
    for pattern, replacement in rules:
        expr = sp.expand(expr.subs(pattern, replacement))
    return expr


@lru_cache(maxsize=None)
def symbolic_model(configuration: str = "inverted") -> SymbolicModel:
    """Derive the equations of motion symbolically from the mass positions (cached).

    Parameters
    ----------
    configuration : str
        ``"inverted"`` or ``"gantry"``.

    Returns
    -------
    SymbolicModel
        Symbols and expressions, symbolic in ``m1, m2, m3, l1, l2, g``.
    """
    if configuration not in CONFIGURATIONS:
        raise ParameterError(f"configuration must be one of {CONFIGURATIONS}, got {configuration!r}")
    up = UP_SIGN[configuration]
    m1, m2, m3, l1, l2, g = params = sp.symbols("m1 m2 m3 l1 l2 g", positive=True)
    x, th1, th2 = q = sp.symbols("x theta1 theta2", real=True)
    qdot = sp.symbols("v omega1 omega2", real=True)
    qddot = sp.symbols("a alpha1 alpha2", real=True)
    inputs = sp.symbols("F T1 T2", real=True)

    positions = {
        "xm1": x, "zm1": sp.Integer(0),
        "xm2": x + l1 * sp.sin(th1), "zm2": up * l1 * sp.cos(th1),
    }
    positions["xm3"] = positions["xm2"] + l2 * sp.sin(th1 + th2)
    positions["zm3"] = positions["zm2"] + up * l2 * sp.cos(th1 + th2)
    # Velocities depend on the coordinates only through the positions: chain rule with qddot
    # absent (positions do not depend on velocities).
    velocities = {"v" + name: total_time_derivative(expr, q, qdot, qddot)
                  for name, expr in positions.items()}

    masses = {"1": m1, "2": m2, "3": m3}
    kinetic = _fold_trig(
        sum(mass * (velocities[f"vxm{k}"] ** 2 + velocities[f"vzm{k}"] ** 2)
            for k, mass in masses.items()) / 2, th1, th2)
    # Gravity points down (-z) in both configurations; PE is zero at the rail height.
    potential = g * sum(mass * positions[f"zm{k}"] for k, mass in masses.items())
    lagrangian = kinetic - potential

    euler_lagrange = [sp.expand(total_time_derivative(sp.diff(lagrangian, qdi), q, qdot, qddot)
                                - sp.diff(lagrangian, qi))
                      for qi, qdi in zip(q, qdot)]
    residuals = tuple(el - u for el, u in zip(euler_lagrange, inputs))

    mass_matrix = sp.Matrix(3, 3, lambda i, j: sp.factor(sp.diff(euler_lagrange[i], qddot[j])))
    gravity = sp.Matrix([sp.factor(-sp.diff(potential, qi)) for qi in q])
    # Euler-Lagrange = M qdd + (velocity terms) + dPE/dq; C is minus the velocity terms so
    # that M qdd = C + G + T.
    velocity = sp.Matrix([
        sp.factor(-sp.expand(euler_lagrange[i]
                             - sum(sp.diff(euler_lagrange[i], qddot[j]) * qddot[j]
                                   for j in range(3))
                             + gravity[i]))
        for i in range(3)])

    # Linearisation of qdd = M^-1 (C + G + T) at the zero state: the term from differentiating
    # M^-1 multiplies C + G + T, which vanishes at the equilibrium with zero input, so the exact
    # Jacobian is M(0)^-1 times the Jacobian of C + G.
    zero = {s: 0 for s in q + qdot}
    m_zero_inv = mass_matrix.subs(zero).inv()
    forcing_jacobian = (velocity + gravity).jacobian(q + qdot).subs(zero)
    lower = (m_zero_inv * forcing_jacobian).applyfunc(sp.factor)
    a_matrix = sp.zeros(6, 6)
    a_matrix[0:3, 3:6] = sp.eye(3)
    a_matrix[3:6, :] = lower
    b_matrix = sp.zeros(6, 3)
    b_matrix[3:6, :] = m_zero_inv.applyfunc(sp.factor)

    return SymbolicModel(
        configuration=configuration,
        # Read-only views: the cached model is shared by every caller.
        parameters=MappingProxyType(dict(zip(PARAMETER_NAMES, params))),
        q=q, qdot=qdot, qddot=qddot, inputs=inputs,
        positions=MappingProxyType(positions), velocities=MappingProxyType(velocities),
        kinetic_energy=kinetic, potential_energy=potential, lagrangian=lagrangian,
        lagrange_residuals=residuals,
        mass_matrix=mass_matrix, velocity_vector=velocity, gravity_vector=gravity,
        A=a_matrix, B=b_matrix,
    )


@dataclass(frozen=True)
class _NumericModel:
    """Lambdified expressions of one configuration; arguments ``(*state, *parameters)``."""

    mass_matrix: Callable
    velocity_vector: Callable
    gravity_vector: Callable
    linearisation: Callable
    energies: Callable
    positions: Callable


@lru_cache(maxsize=None)
def _numeric_model(configuration: str) -> _NumericModel:
    model = symbolic_model(configuration)
    args = model.state + model.parameter_symbols
    return _NumericModel(
        mass_matrix=sp.lambdify(args, model.mass_matrix, "numpy"),
        velocity_vector=sp.lambdify(args, model.velocity_vector, "numpy"),
        gravity_vector=sp.lambdify(args, model.gravity_vector, "numpy"),
        linearisation=sp.lambdify(model.parameter_symbols, (model.A, model.B), "numpy"),
        energies=sp.lambdify(args, (model.kinetic_energy, model.potential_energy), "numpy"),
        positions=sp.lambdify(args, [model.positions[name] for name in POSITION_NAMES], "numpy"),
    )


def _state_from(q, qdot=(0.0, 0.0, 0.0)) -> tuple[float, ...]:
    return tuple(float(value) for value in np.concatenate([np.ravel(q), np.ravel(qdot)]))


def mass_matrix(q, p: PlantParameters) -> np.ndarray:
    """Mass matrix ``M(q)``.

    Parameters
    ----------
    q : array_like, shape (3,)
        ``(x [m], theta1 [rad], theta2 [rad])``.
    p : PlantParameters
        Plant parameters.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        Symmetric positive definite mass matrix [kg, kg m, kg m^2 by entry].
    """
    return np.asarray(_numeric_model(p.configuration).mass_matrix(*_state_from(q), *p.values()),
                      dtype=float)


def velocity_vector(q, qdot, p: PlantParameters) -> np.ndarray:
    """Velocity (Coriolis/centrifugal) vector ``C(q, qdot)``, right-hand side of ``M qdd = C + G + T``.

    Parameters
    ----------
    q : array_like, shape (3,)
        ``(x [m], theta1 [rad], theta2 [rad])``.
    qdot : array_like, shape (3,)
        ``(v [m/s], omega1 [rad/s], omega2 [rad/s])``.
    p : PlantParameters
        Plant parameters.

    Returns
    -------
    numpy.ndarray, shape (3,)
        Generalised forces [N, N m, N m].
    """
    return np.asarray(_numeric_model(p.configuration).velocity_vector(*_state_from(q, qdot),
                                                                      *p.values()),
                      dtype=float).reshape(3)


def gravity_vector(q, p: PlantParameters) -> np.ndarray:
    """Gravity vector ``G(q) = -dPE/dq``, right-hand side of ``M qdd = C + G + T``.

    Parameters
    ----------
    q : array_like, shape (3,)
        ``(x [m], theta1 [rad], theta2 [rad])``.
    p : PlantParameters
        Plant parameters.

    Returns
    -------
    numpy.ndarray, shape (3,)
        Generalised forces [N, N m, N m].
    """
    return np.asarray(_numeric_model(p.configuration).gravity_vector(*_state_from(q),
                                                                     *p.values()),
                      dtype=float).reshape(3)


def _input_function(inputs: InputSpec) -> Callable[[float], np.ndarray]:
    if inputs is None:
        return lambda t: np.zeros(3)
    if callable(inputs):
        return lambda t: np.asarray(inputs(t), dtype=float).reshape(3)
    constant = np.asarray(inputs, dtype=float).reshape(3)
    return lambda t: constant


def _derivative_function(p: PlantParameters, inputs: InputSpec) -> Callable:
    numeric = _numeric_model(p.configuration)
    values = p.values()
    input_at = _input_function(inputs)

    def derivative(t: float, state: np.ndarray) -> np.ndarray:
        args = (*state, *values)
        forcing = (np.ravel(numeric.velocity_vector(*args)) + np.ravel(numeric.gravity_vector(*args))
                   + input_at(t))
        acceleration = np.linalg.solve(np.asarray(numeric.mass_matrix(*args), dtype=float), forcing)
        return np.concatenate([state[3:6], acceleration])

    return derivative


def state_derivative(t: float, state, inputs: InputSpec, p: PlantParameters) -> np.ndarray:
    """Right-hand side of the nonlinear ODE, in the signature scipy expects after binding.

    Parameters
    ----------
    t : float
        Time [s] (used only by callable inputs).
    state : array_like, shape (6,)
        ``(x [m], theta1 [rad], theta2 [rad], v [m/s], omega1 [rad/s], omega2 [rad/s])``.
    inputs : array_like of shape (3,), callable ``t -> array (3,)``, or None
        ``(F [N], T1 [N m], T2 [N m])``; None means zero input.
    p : PlantParameters
        Plant parameters.

    Returns
    -------
    numpy.ndarray, shape (6,)
        ``(v, omega1, omega2, dv/dt, domega1/dt, domega2/dt)``.
    """
    return _derivative_function(p, inputs)(t, np.asarray(state, dtype=float))


def simulate(p: PlantParameters, initial_state, t_eval, inputs: InputSpec = None,
             rtol: float = 1e-12, atol: float = 1e-12) -> np.ndarray:
    """Integrate the nonlinear ODE with scipy's DOP853.

    Parameters
    ----------
    p : PlantParameters
        Plant parameters.
    initial_state : array_like, shape (6,)
        State at ``t_eval[0]`` in the suite's order and SI units.
    t_eval : array_like, shape (n,)
        Increasing output times [s]; integration runs from ``t_eval[0]`` to ``t_eval[-1]``.
    inputs : array_like of shape (3,), callable ``t -> array (3,)``, or None
        ``(F [N], T1 [N m], T2 [N m])``; None (default) means zero input.
    rtol, atol : float
        Integrator tolerances.

    Returns
    -------
    numpy.ndarray, shape (n, 6)
        States at ``t_eval``.

    Raises
    ------
    RuntimeError
        If the integrator fails.
    """
    t_eval = np.asarray(t_eval, dtype=float)
    solution = solve_ivp(_derivative_function(p, inputs), (t_eval[0], t_eval[-1]),
                         np.asarray(initial_state, dtype=float), method="DOP853",
                         t_eval=t_eval, rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(f"solve_ivp failed: {solution.message}")
    return solution.y.T


def has_unstable_mode(a_matrix: np.ndarray) -> bool:
    """True when ``A`` has an eigenvalue whose real part is positive beyond rounding (1e-6 of
    max |A|): the gantry's purely imaginary pairs come out with real parts of about 1e-16."""
    largest_real_part = float(np.max(np.linalg.eigvals(a_matrix).real))
    return largest_real_part > 1e-6 * max(1.0, float(np.abs(a_matrix).max()))


def linearisation(p: PlantParameters) -> tuple[np.ndarray, np.ndarray]:
    """Linearisation about the zero state (the upright or hanging equilibrium).

    Parameters
    ----------
    p : PlantParameters
        Plant parameters.

    Returns
    -------
    A : numpy.ndarray, shape (6, 6)
        State matrix [1/s, 1/s^2 by entry].
    B : numpy.ndarray, shape (6, 3)
        Input matrix, columns ``F, T1, T2``.
    """
    a_matrix, b_matrix = _numeric_model(p.configuration).linearisation(*p.values())
    return np.asarray(a_matrix, dtype=float), np.asarray(b_matrix, dtype=float)


def _evaluate_on_states(function: Callable, state, p: PlantParameters) -> list[np.ndarray]:
    """Evaluate a lambdified function on a state of shape (6,) or (n, 6), broadcasting constants."""
    state = np.asarray(state, dtype=float)
    columns = [state[..., i] for i in range(6)]
    return [np.broadcast_to(np.asarray(value, dtype=float), state.shape[:-1]).copy()
            for value in function(*columns, *p.values())]


def energies(state, p: PlantParameters):
    """Kinetic, potential and total energy.

    Parameters
    ----------
    state : array_like, shape (6,) or (n, 6)
        State(s) in the suite's order and SI units.
    p : PlantParameters
        Plant parameters.

    Returns
    -------
    kinetic, potential, total : float or numpy.ndarray of shape (n,)
        Energies [J]; the potential energy is zero at the rail height.
    """
    kinetic, potential = _evaluate_on_states(_numeric_model(p.configuration).energies, state, p)
    if kinetic.ndim == 0:
        return float(kinetic), float(potential), float(kinetic + potential)
    return kinetic, potential, kinetic + potential


def mass_positions(state, p: PlantParameters) -> dict:
    """Positions of the three masses.

    Parameters
    ----------
    state : array_like, shape (6,) or (n, 6)
        State(s) in the suite's order and SI units.
    p : PlantParameters
        Plant parameters.

    Returns
    -------
    dict[str, float or numpy.ndarray]
        ``xm1, zm1, xm2, zm2, xm3, zm3`` [m]: x horizontal, z vertical (up), rail at z = 0.
    """
    values = _evaluate_on_states(_numeric_model(p.configuration).positions, state, p)
    return {name: (float(value) if value.ndim == 0 else value)
            for name, value in zip(POSITION_NAMES, values)}
