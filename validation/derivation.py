"""The user's hand derivation (/work/shared/hand-derivation.md), encoded as printed.

Every equation, vector and matrix printed in the derivation is one :class:`Stage`; each printed
entry or scalar equation of it is one :class:`Element`. Everything is transcribed *as printed,
typos included*: nothing here is corrected, so that :mod:`validation.audit` can judge each line
against the first-principles truth (:mod:`validation.truth`).

Notation of the derivation
--------------------------
* The derivation calls the horizontal axis **y** and the vertical axis **x**: ``y_k`` is the
  horizontal and ``x_k`` the vertical position of mass k (the suite's ``xm_k`` and ``zm_k``). The
  cart coordinate is still called ``x``.
* ``s1 = sin(theta1)``, ``c12 = cos(theta1 + theta2)`` and so on; here they are spelled out as
  sympy functions so that sympy can differentiate them.
* The derivation fixes ``m1 = m2 = m3 = 1 kg`` and ``l1 = l2 = 1 m`` from the start (the positions
  are written with unit link lengths); only the two definitions ``KE = sum 1/2 m_k (...)`` and
  ``PE = sum m_k g x_k`` keep the masses symbolic. ``g`` stays symbolic wherever it is printed as
  ``g``; the MATLAB blocks use ``g = 9.8 m/s^2``. Each stage records what it fixes in
  :attr:`Stage.fixed_parameters`.
* Equations of motion are written ``M qdd = C + G + T``, with C and G on the right-hand side.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from functools import lru_cache
from typing import Any, Mapping

import sympy as sp

from validation.truth import total_time_derivative


class Quantity(str, Enum):
    """What a printed element claims to be; :mod:`validation.audit` maps each to the truth."""

    POSITION = "position"                          # index: truth key "xm2", "zm3", ...
    VELOCITY = "velocity"                          # index: truth key "vxm2", ...
    KINETIC_ENERGY = "kinetic_energy"
    POTENTIAL_ENERGY = "potential_energy"
    LAGRANGIAN = "lagrangian"
    MOMENTUM = "momentum"                          # dL/dqdot_i, index (i,)
    COORDINATE_GRADIENT = "coordinate_gradient"    # dL/dq_i, index (i,)
    LAGRANGE_EQUATION = "lagrange_equation"        # printed as PrintedEquation, index (i,)
    MASS_MATRIX = "mass_matrix"                    # M[i][j]
    VELOCITY_VECTOR = "velocity_vector"            # C[i]
    GRAVITY_VECTOR = "gravity_vector"              # G[i]
    INPUT_VECTOR = "input_vector"                  # T[i] = (F, T1, T2)[i]
    SMALL_ANGLE_RULE = "small_angle_rule"          # printed as (exact, approximation)
    LINEARISED_MASS_MATRIX = "linearised_mass_matrix"          # M(0)[i][j]
    LINEARISED_GRAVITY_VECTOR = "linearised_gravity_vector"    # first-order part of G[i]
    GRAVITY_STIFFNESS = "gravity_stiffness"                    # dG_i/dq_j at 0
    ACCELERATION_STIFFNESS = "acceleration_stiffness"          # (M(0)^-1 dG/dq)[i][j]
    FORCE_GAIN = "force_gain"                                  # (M(0)^-1)[i][0]
    STATE_MATRIX = "state_matrix"                              # A[i][j]
    FORCE_INPUT_MATRIX = "force_input_matrix"                  # B[i][0] (F column)
    EIGENVALUE = "eigenvalue"                                  # of A, printed complex
    CONTROLLABILITY_RANK = "controllability_rank"              # rank with the F column only
    CONTROLLABLE_CLAIM = "controllable_claim"                  # printed as a bool
    UNSTABLE_CLAIM = "unstable_claim"                          # printed as a bool


@dataclass(frozen=True)
class PrintedEquation:
    """A printed scalar equation ``lhs = rhs``."""

    lhs: sp.Expr
    rhs: sp.Expr

    @property
    def residual(self) -> sp.Expr:
        """``lhs - rhs``."""
        return self.lhs - self.rhs


@dataclass(frozen=True)
class Element:
    """One printed entry or scalar equation.

    Parameters
    ----------
    name : str
        Element name as the derivation writes it: ``"M[0][1]"``, ``"C[2]"``, ``"T1_expanded"``.
    quantity : Quantity
        What the element claims to be.
    printed : Any
        The printed content: a sympy expression, a :class:`PrintedEquation`, a tuple
        ``(exact, approximation)`` for a small-angle rule, a number, a bool for a claim in the
        text, or None when the derivation shows a command without its output.
    index : tuple or str
        Position in the truth quantity: ``(i, j)``, ``(i,)``, ``()`` or a truth key (``"xm2"``).
    decimals : int or None
        Number of decimals a numeric value is printed with (None: exact).
    note : str
        How the element was read from the derivation, where that needs saying.
    """

    name: str
    quantity: Quantity
    printed: Any
    index: Any = ()
    decimals: int | None = None
    note: str = ""


@dataclass(frozen=True)
class Stage:
    """One printed equation, vector or matrix of the derivation.

    Parameters
    ----------
    name : str
        Stage name, e.g. ``"matrix_form"``.
    location : str
        Section heading of the derivation and a short quote of the printed line.
    elements : tuple of Element
        The printed entries, in the derivation's order.
    fixed_parameters : mapping of str to float
        Parameters the derivation has fixed at this stage (SI units); the others are symbolic.
    configuration : str
        ``"inverted"``, or ``"gantry"`` for the reversed-gravity blocks.
    placeholders : mapping of sympy.Symbol to str
        Symbols that stand for a quantity defined on an earlier line (``x_2`` for the vertical
        position of mass 2), mapped to the truth key of that quantity.
    """

    name: str
    location: str
    elements: tuple
    fixed_parameters: Mapping[str, float]
    configuration: str = "inverted"
    placeholders: Mapping[sp.Symbol, str] = field(default_factory=dict)

    @property
    def parameter_note(self) -> str:
        """Human-readable statement of what is fixed and what is symbolic."""
        units = {"m1": "kg", "m2": "kg", "m3": "kg", "l1": "m", "l2": "m", "g": "m/s^2"}
        fixed = ", ".join(f"{name} = {value:g} {units[name]}"
                          for name, value in self.fixed_parameters.items())
        symbolic = ", ".join(name for name in units if name not in self.fixed_parameters)
        return f"fixed: {fixed}; symbolic: {symbolic or 'none'}"

    def element(self, name: str) -> Element:
        """The element called ``name``."""
        for candidate in self.elements:
            if candidate.name == name:
                return candidate
        raise KeyError(f"stage {self.name!r} has no element {name!r}")


@dataclass(frozen=True)
class DerivationSymbols:
    """The derivation's symbols (its notation, not the truth's)."""

    x: sp.Symbol
    theta1: sp.Symbol
    theta2: sp.Symbol
    xdot: sp.Symbol
    thetadot1: sp.Symbol
    thetadot2: sp.Symbol
    xddot: sp.Symbol
    thetaddot1: sp.Symbol
    thetaddot2: sp.Symbol
    m1: sp.Symbol
    m2: sp.Symbol
    m3: sp.Symbol
    g: sp.Symbol
    F: sp.Symbol
    T1: sp.Symbol
    T2: sp.Symbol

    @property
    def q(self) -> tuple:
        """Coordinates ``(x, theta1, theta2)``."""
        return (self.x, self.theta1, self.theta2)

    @property
    def qdot(self) -> tuple:
        """Velocities ``(xdot, thetadot1, thetadot2)``."""
        return (self.xdot, self.thetadot1, self.thetadot2)

    @property
    def qddot(self) -> tuple:
        """Accelerations ``(xddot, thetaddot1, thetaddot2)``."""
        return (self.xddot, self.thetaddot1, self.thetaddot2)

    @property
    def inputs(self) -> tuple:
        """Generalised forces ``(F, T1, T2)``."""
        return (self.F, self.T1, self.T2)


SYMBOLS = DerivationSymbols(
    *sp.symbols("x theta1 theta2 xdot thetadot1 thetadot2 xddot thetaddot1 thetaddot2", real=True),
    *sp.symbols("m1 m2 m3 g", positive=True),
    *sp.symbols("F T1 T2", real=True),
)

UNIT_LENGTHS = {"l1": 1.0, "l2": 1.0}
UNIT_MASSES_AND_LENGTHS = {"m1": 1.0, "m2": 1.0, "m3": 1.0, **UNIT_LENGTHS}
MATLAB_NUMBERS = {**UNIT_MASSES_AND_LENGTHS, "g": 9.8}
#: MATLAB prints its matrices with format short: 4 decimals.
MATLAB_DECIMALS = 4

# Placeholders for quantities the derivation defines on an earlier line and then refers to by
# name: y_k / x_k are the horizontal / vertical positions of mass k, ydot_k / xdot_k their
# velocities. Each maps to the truth key of the same quantity.
HORIZONTAL_POSITION = {k: sp.Symbol(f"y_{k}", real=True) for k in (1, 2, 3)}
VERTICAL_POSITION = {k: sp.Symbol(f"x_{k}", real=True) for k in (1, 2, 3)}
HORIZONTAL_VELOCITY = {k: sp.Symbol(f"ydot_{k}", real=True) for k in (1, 2, 3)}
VERTICAL_VELOCITY = {k: sp.Symbol(f"xdot_{k}", real=True) for k in (1, 2, 3)}
PLACEHOLDER_KEYS = {
    **{symbol: f"xm{k}" for k, symbol in HORIZONTAL_POSITION.items()},
    **{symbol: f"zm{k}" for k, symbol in VERTICAL_POSITION.items()},
    **{symbol: f"vxm{k}" for k, symbol in HORIZONTAL_VELOCITY.items()},
    **{symbol: f"vzm{k}" for k, symbol in VERTICAL_VELOCITY.items()},
}


def _matrix_elements(name: str, quantity: Quantity, rows, decimals: int | None = None) -> tuple:
    return tuple(Element(f"{name}[{i}][{j}]", quantity, value, (i, j), decimals)
                 for i, row in enumerate(rows) for j, value in enumerate(row))


def _vector_elements(name: str, quantity: Quantity, values, decimals: int | None = None) -> tuple:
    return tuple(Element(f"{name}[{i}]", quantity, value, (i,), decimals)
                 for i, value in enumerate(values))


def _dt_line_elements(name: str, coordinate: int, momentum: sp.Expr, gradient: sp.Expr) -> tuple:
    """A printed ``Q = d/dt(momentum) - (gradient)`` line: its two brackets and the whole line."""
    s = SYMBOLS
    line = PrintedEquation(s.inputs[coordinate],
                           total_time_derivative(momentum, s.q, s.qdot, s.qddot) - gradient)
    return (Element(f"{name}.momentum", Quantity.MOMENTUM, momentum, (coordinate,)),
            Element(f"{name}.gradient", Quantity.COORDINATE_GRADIENT, gradient, (coordinate,)),
            Element(name, Quantity.LAGRANGE_EQUATION, line, (coordinate,)))


def _definition_element(name: str, coordinate: int, lagrangian: sp.Expr) -> Element:
    """A printed ``Q = d/dt(dL/dqdot) - dL/dq`` line, applied to the L printed just above it."""
    s = SYMBOLS
    momentum = sp.diff(lagrangian, s.qdot[coordinate])
    line = PrintedEquation(s.inputs[coordinate],
                           total_time_derivative(momentum, s.q, s.qdot, s.qddot)
                           - sp.diff(lagrangian, s.q[coordinate]))
    return Element(name, Quantity.LAGRANGE_EQUATION, line, (coordinate,),
                   note="Lagrange's equation applied literally to the Lagrangian printed above it")


@lru_cache(maxsize=None)
def hand_derivation_stages() -> tuple[Stage, ...]:
    """All printed stages of the hand derivation, in the order they are printed (cached).

    Returns
    -------
    tuple of Stage
        One stage per printed equation, vector or matrix; see the module docstring for the
        notation and the fixed parameters.
    """
    s = SYMBOLS
    x, th1, th2 = s.q
    xd, th1d, th2d = s.qdot
    xdd, th1dd, th2dd = s.qddot
    g, F, T1, T2 = s.g, s.F, s.T1, s.T2
    s1, c1, s2, c2 = sp.sin(th1), sp.cos(th1), sp.sin(th2), sp.cos(th2)
    s12, c12 = sp.sin(th1 + th2), sp.cos(th1 + th2)
    w12 = th1d + th2d          # the derivation's recurring (thetadot1 + thetadot2)
    w12dd = th1dd + th2dd      # and (thetaddot1 + thetaddot2)
    y, x_vertical = HORIZONTAL_POSITION, VERTICAL_POSITION
    ydot, xdot = HORIZONTAL_VELOCITY, VERTICAL_VELOCITY

    # The simplified KE, which every restated Lagrangian repeats before its PE terms.
    kinetic_printed = (sp.Rational(3, 2) * xd ** 2 + th1d ** 2 + w12 ** 2 / 2
                          + 2 * c1 * xd * th1d + c2 * th1d * w12 + c12 * xd * w12)
    lagrangian_correct_pe = kinetic_printed - 2 * g * c1 - g * c12
    # Printed under "Torque on Q2": the last term reads -g s12 (the other two read -g c12).
    lagrangian_under_t2 = kinetic_printed - 2 * g * c1 - g * s12

    f_expanded = (3 * xdd + 2 * c1 * th1dd - 2 * s1 * th1d ** 2 + c12 * w12dd
                  - s12 * w12 ** 2)
    t1_expanded = (2 * th1dd + w12dd - 2 * s1 * xd * th1d + 2 * c1 * xdd - s2 * w12 * th2d
                   + c2 * w12dd - s2 * th1d * th2d + c2 * th1dd - s12 * xd * w12 + c12 * xdd
                   + 2 * s1 * xd * th1d + s12 * xd * w12 - 2 * g * s1 - g * s12)
    t2_expanded = (w12dd - s2 * th1d * th2d + c2 * th1dd - s12 * xd * w12 + c12 * xdd
                   + s2 * th1d * w12 + s12 * xd * w12 - g * s12)

    printed_m = [[3, 2 * c1 + c12, c12],
                 [2 * c1 + c12, 3 + 2 * c2, 1 + c2],
                 [c12, 1 + c2, 1]]
    linearised_m = [[3, 3, 1], [3, 5, 2], [1, 2, 1]]
    inputs = (F, T1, T2)

    heading_positions = "Dynamics of a Double Pendulum: position of each mass"
    heading_ke = "Determine the kinetic energy of the system"
    heading_pe = "Determine the potential energy of the system"
    heading_matrix = "Nonlinear Dynamics: 'Placing the dynamics in this form' / 'matrix form'"
    heading_linear = "Linearized Dynamics"
    heading_matlab = "Linearized Dynamics: 'Checking the controllability of the system'"
    heading_gantry = "Linearized Dynamics: 'If you reverse gravity, this is a double gantry system'"

    stages = [
        Stage("positions", f"{heading_positions}: 'y2 = y1 + sin(theta1), x2 = x1 + cos(theta1)'",
              (Element("y1", Quantity.POSITION, x, "xm1"),
               Element("x1", Quantity.POSITION, sp.Integer(0), "zm1"),
               Element("y2", Quantity.POSITION, y[1] + sp.sin(th1), "xm2"),
               Element("x2", Quantity.POSITION, x_vertical[1] + sp.cos(th1), "zm2"),
               Element("y3", Quantity.POSITION, y[2] + sp.sin(th1 + th2), "xm3"),
               Element("x3", Quantity.POSITION, x_vertical[2] + sp.cos(th1 + th2), "zm3")),
              UNIT_LENGTHS, placeholders=PLACEHOLDER_KEYS),
        Stage("positions_shorthand", f"{heading_positions}: 'Simplifying and using shorthand "
              "notation: y3 = x + s1 + s12, x3 = c1 + c12'",
              (Element("y1", Quantity.POSITION, x, "xm1"),
               Element("x1", Quantity.POSITION, sp.Integer(0), "zm1"),
               Element("y2", Quantity.POSITION, x + s1, "xm2"),
               Element("x2", Quantity.POSITION, c1, "zm2"),
               Element("y3", Quantity.POSITION, x + s1 + s12, "xm3"),
               Element("x3", Quantity.POSITION, c1 + c12, "zm3")),
              UNIT_LENGTHS),
        Stage("velocities", f"{heading_ke}: 'Take the derivatives'",
              (Element("ydot1", Quantity.VELOCITY, xd, "vxm1"),
               Element("xdot1", Quantity.VELOCITY, sp.Integer(0), "vzm1"),
               Element("ydot2", Quantity.VELOCITY, xd + c1 * th1d, "vxm2"),
               Element("xdot2", Quantity.VELOCITY, -s1 * th1d, "vzm2"),
               Element("ydot3", Quantity.VELOCITY, xd + c1 * th1d + c12 * w12, "vxm3"),
               Element("xdot3", Quantity.VELOCITY, -s1 * th1d - s12 * w12, "vzm3")),
              UNIT_LENGTHS),
        Stage("KE_definition", f"{heading_ke}: 'KE = 1/2 m1 (xdot1^2 + ydot1^2) + ...'",
              (Element("KE_definition", Quantity.KINETIC_ENERGY,
                       sum(m * (xdot[k] ** 2 + ydot[k] ** 2) / 2
                           for k, m in zip((1, 2, 3), (s.m1, s.m2, s.m3)))),),
              UNIT_LENGTHS, placeholders=PLACEHOLDER_KEYS),
        Stage("KE_expanded", f"{heading_ke}: 'KE = 1/2 (xdot^2) + 1/2 ((xdot + c1 thetadot1)^2 "
              "+ ...'",
              (Element("KE_expanded", Quantity.KINETIC_ENERGY,
                       xd ** 2 / 2 + ((xd + c1 * th1d) ** 2 + (-s1 * th1d) ** 2) / 2
                       + ((xd + c1 * th1d + c12 * w12) ** 2
                          + (-s1 * th1d - s12 * w12) ** 2) / 2),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("KE_simplified", f"{heading_ke}: 'Simplifying: KE = 3/2 xdot^2 + thetadot1^2 + ...'",
              (Element("KE_simplified", Quantity.KINETIC_ENERGY, kinetic_printed),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("PE_definition", f"{heading_pe}: 'PE = m1 g x1 + m2 g x2 + m3 g x3'",
              (Element("PE_definition", Quantity.POTENTIAL_ENERGY,
                       s.m1 * g * x_vertical[1] + s.m2 * g * x_vertical[2]
                       + s.m3 * g * x_vertical[3]),),
              UNIT_LENGTHS, placeholders=PLACEHOLDER_KEYS),
        Stage("PE_substituted", f"{heading_pe}: 'PE = g c1 + g(c1 + c12)'",
              (Element("PE_substituted", Quantity.POTENTIAL_ENERGY, g * c1 + g * (c1 + c12)),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("PE_simplified", f"{heading_pe}: 'PE = 2g c1 + g c12'",
              (Element("PE_simplified", Quantity.POTENTIAL_ENERGY, 2 * g * c1 + g * c12),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("L_restated_F", "Force on the Mass #1: 'Form the LaGrangian: L = ... - 2gc1 - gc12'",
              (Element("L_restated_F", Quantity.LAGRANGIAN, lagrangian_correct_pe),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("F_definition", "Force on the Mass #1: 'F = d/dt(dL/dxdot) - dL/dx'",
              (_definition_element("F_definition", 0, lagrangian_correct_pe),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("F_dt_line", "Force on the Mass #1: 'F = d/dt(3xdot + 2c1 thetadot1 + "
              "c12(thetadot1 + thetadot2)) - 0'",
              _dt_line_elements("F_dt_line", 0, 3 * xd + 2 * c1 * th1d + c12 * w12,
                                sp.Integer(0)),
              UNIT_MASSES_AND_LENGTHS),
        Stage("F_expanded", "Force on the Mass #1: 'F = 3xddot + 2c1 thetaddot1 - 2s1 thetadot1^2 "
              "+ ...'",
              (Element("F_expanded", Quantity.LAGRANGE_EQUATION, PrintedEquation(F, f_expanded),
                       (0,)),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("L_restated_T1", "Torque on Q1: 'L = ... - 2gc1 - gc12'",
              (Element("L_restated_T1", Quantity.LAGRANGIAN, lagrangian_correct_pe),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("T1_definition", "Torque on Q1: 'T1 = d/dt(dL/dthetadot1) - dL/dtheta1'",
              (_definition_element("T1_definition", 1, lagrangian_correct_pe),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("T1_dt_line", "Torque on Q1: 'T1 = d/dt(2thetadot1 + (thetadot1 + thetadot2) + "
              "2c1 xdot + ...) - (-2s1 xdot thetadot1 - ...)'",
              _dt_line_elements("T1_dt_line", 1,
                                2 * th1d + w12 + 2 * c1 * xd + c2 * w12 + c2 * th1d + c12 * xd,
                                -2 * s1 * xd * th1d - s12 * xd * w12 + 2 * g * s1 + g * s12),
              UNIT_MASSES_AND_LENGTHS),
        Stage("T1_expanded", "Torque on Q1: 'T1 = 2thetaddot1 + (thetaddot1 + thetaddot2) - "
              "2s1 xdot thetadot1 + ...'",
              (Element("T1_expanded", Quantity.LAGRANGE_EQUATION,
                       PrintedEquation(T1, t1_expanded), (1,)),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("L_restated_T2", "Torque on Q2: 'L = ... - 2gc1 - gs12'",
              (Element("L_restated_T2", Quantity.LAGRANGIAN, lagrangian_under_t2),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("T2_definition", "Torque on Q2: 'T2 = d/dt(dL/dthetadot2) - dL/dtheta2'",
              (_definition_element("T2_definition", 2, lagrangian_under_t2),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("T2_dt_line", "Torque on Q2: 'T2 = d/dt((thetadot1 + thetadot2) + c2 thetadot1 + "
              "c12 xdot) - (...)'",
              _dt_line_elements("T2_dt_line", 2, w12 + c2 * th1d + c12 * xd,
                                -s2 * th1d * w12 - s12 * xd * w12 + g * s12),
              UNIT_MASSES_AND_LENGTHS),
        Stage("T2_expanded", "Torque on Q2: 'T2 = (thetaddot1 + thetaddot2) - s2 thetadot1 "
              "thetadot2 + ...'",
              (Element("T2_expanded", Quantity.LAGRANGE_EQUATION,
                       PrintedEquation(T2, t2_expanded), (2,)),),
              UNIT_MASSES_AND_LENGTHS),
        Stage("nonlinear_dynamics", "Nonlinear Dynamics of a Double Pendulum: F = ..., T1 = ..., "
              "T2 = ...",
              (Element("F_nonlinear", Quantity.LAGRANGE_EQUATION, PrintedEquation(F, f_expanded),
                       (0,)),
               Element("T1_nonlinear", Quantity.LAGRANGE_EQUATION,
                       PrintedEquation(T1, t1_expanded), (1,)),
               Element("T2_nonlinear", Quantity.LAGRANGE_EQUATION,
                       PrintedEquation(T2, t2_expanded), (2,))),
              UNIT_MASSES_AND_LENGTHS),
        Stage("rearranged", f"{heading_matrix}: '3xddot + 2c1 thetaddot1 + c12(...) = F + "
              "2s1 thetadot1^2 - s12(thetadot1 + thetadot2)^2' and the T1, T2 rows",
              (Element("F_rearranged", Quantity.LAGRANGE_EQUATION, PrintedEquation(
                  3 * xdd + 2 * c1 * th1dd + c12 * w12dd,
                  F + 2 * s1 * th1d ** 2 - s12 * w12 ** 2), (0,)),
               Element("T1_rearranged", Quantity.LAGRANGE_EQUATION, PrintedEquation(
                   2 * th1dd + w12dd + 2 * c1 * xdd + c2 * w12dd + c2 * th1dd + c12 * xdd,
                   T1 + 2 * s1 * xd * th1d + s2 * w12 * th2d + s2 * th1d * th2d
                   + s12 * xd * w12 - 2 * s1 * xd * th1d - s12 * xd * w12
                   + 2 * g * s1 + g * s12), (1,)),
               Element("T2_rearranged", Quantity.LAGRANGE_EQUATION, PrintedEquation(
                   w12dd + c2 * th1dd + c12 * xdd,
                   T2 + s2 * th1d * th2d + s12 * xd * w12 - s2 * th1d * w12 - s12 * xd * w12
                   + g * s12), (2,))),
              UNIT_MASSES_AND_LENGTHS),
        Stage("matrix_form", f"{heading_matrix}: 'Placing in matrix form: M qdd = C + g[...] + T'",
              _matrix_elements("M", Quantity.MASS_MATRIX, printed_m)
              + _vector_elements("C", Quantity.VELOCITY_VECTOR, [
                  2 * s1 * th1d ** 2 - s12 * w12 ** 2,
                  2 * s1 * xd * th1d + s2 * w12 * th2d + s2 * th1d * th2d - 2 * s1 * xd * th1d,
                  s2 * th1d * th2d - s12 * xd * w12])
              + _vector_elements("G", Quantity.GRAVITY_VECTOR, [0, g * (2 * s1 + s12), g * s12])
              + _vector_elements("T", Quantity.INPUT_VECTOR, inputs),
              UNIT_MASSES_AND_LENGTHS),
        Stage("small_angle", f"{heading_linear}: 'For small angles c1 ~ 1, s1 ~ theta1, "
              "thetadot1 thetadot2 ~ 0'",
              (Element("c1", Quantity.SMALL_ANGLE_RULE, (c1, sp.Integer(1))),
               Element("s1", Quantity.SMALL_ANGLE_RULE, (s1, th1)),
               Element("thetadot1*thetadot2", Quantity.SMALL_ANGLE_RULE,
                       (th1d * th2d, sp.Integer(0)))),
              UNIT_MASSES_AND_LENGTHS),
        Stage("linearised_matrix_form", f"{heading_linear}: '[3 3 1; 3 5 2; 1 2 1] qdd = "
              "g[0; 2theta1 + theta1 + theta2; theta1 + theta2] + T'",
              _matrix_elements("M", Quantity.LINEARISED_MASS_MATRIX, linearised_m)
              + _vector_elements("G", Quantity.LINEARISED_GRAVITY_VECTOR,
                                 [0, g * (2 * th1 + th1 + th2), g * (th1 + th2)])
              + _vector_elements("T", Quantity.INPUT_VECTOR, inputs),
              UNIT_MASSES_AND_LENGTHS),
        Stage("linearised_gravity_matrix", f"{heading_linear}: 'If the only input is the force "
              "on the base: ... = g[0 0 0; 0 3 1; 0 1 1] q + T'",
              _matrix_elements("M", Quantity.LINEARISED_MASS_MATRIX, linearised_m)
              + _matrix_elements("G", Quantity.GRAVITY_STIFFNESS,
                                 [[0, 0, 0], [0, 3 * g, g], [0, g, g]])
              + _vector_elements("T", Quantity.INPUT_VECTOR, inputs),
              UNIT_MASSES_AND_LENGTHS),
        Stage("linearised_solved", f"{heading_linear}: 'qdd = g[0 -2 0; 0 3 1; 0 -3 3] q + "
              "[1; -1; 1] F' (inv(M)*G and inv(M)*[1;0;0])",
              _matrix_elements("invM_G", Quantity.ACCELERATION_STIFFNESS,
                               [[0, -2 * g, 0], [0, 3 * g, g], [0, -3 * g, 3 * g]])
              + _vector_elements("invM_F", Quantity.FORCE_GAIN, [1, -1, 1]),
              UNIT_MASSES_AND_LENGTHS),
        Stage("state_space", f"{heading_linear}: 'In State-Space form: s X = A X + B F'",
              _matrix_elements("A", Quantity.STATE_MATRIX, [
                  [0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1],
                  [0, -2 * g, 0, 0, 0, 0], [0, 3 * g, g, 0, 0, 0], [0, -3 * g, 3 * g, 0, 0, 0]])
              + _vector_elements("B", Quantity.FORCE_INPUT_MATRIX, [0, 0, 0, 1, -1, 1]),
              UNIT_MASSES_AND_LENGTHS),
        Stage("matlab_inverted", f"{heading_matlab}: 'A = [Z,I ; inv(M)*G*9.8,Z]', 'B = "
              "[0;0;0;1;-1;1]', 'eig(A)'; the rank command is shown without its output",
              _matrix_elements("A", Quantity.STATE_MATRIX, [
                  [0, 0, 0, 1.0, 0, 0], [0, 0, 0, 0, 1.0, 0], [0, 0, 0, 0, 0, 1.0],
                  [0, -19.6, -0.0, 0, 0, 0], [0, 29.4, -9.8, 0, 0, 0], [0, -29.4, 29.4, 0, 0, 0]],
                  MATLAB_DECIMALS)
              + _vector_elements("B", Quantity.FORCE_INPUT_MATRIX, [0, 0, 0, 1, -1, 1])
              + _vector_elements("eig", Quantity.EIGENVALUE,
                                 [0, 0, -6.8099, -3.5250, 6.8099, 3.5250], MATLAB_DECIMALS)
              + (Element("rank", Quantity.CONTROLLABILITY_RANK, None,
                         note="'rank([B,A*B,...,A^5*B])' is shown without its output"),
                 Element("controllable", Quantity.CONTROLLABLE_CLAIM, True,
                         note="'Surprisingly, the system is controllable from the force input.'"),
                 Element("unstable", Quantity.UNSTABLE_CLAIM, True,
                         note="'The open-loop system is unusable [read: unstable] as it should "
                              "be. If you turn it off, it will fall.'")),
              MATLAB_NUMBERS),
        Stage("matlab_gantry", f"{heading_gantry}: 'A = [Z, I ; -inv(M)*G*9.8, Z]', eig(A), "
              "'rank(...) ans = 6', 'This too is controllable'",
              _matrix_elements("A", Quantity.STATE_MATRIX, [
                  [0, 0, 0, 1.0, 0, 0], [0, 0, 0, 0, 1.0, 0], [0, 0, 0, 0, 0, 1.0],
                  [0, 19.6, 0.0, 0, 0, 0], [0, -29.4, 9.8, 0, 0, 0], [0, 29.4, -29.4, 0, 0, 0]],
                  MATLAB_DECIMALS)
              + _vector_elements("B", Quantity.FORCE_INPUT_MATRIX, [0, 0, 0, 1, -1, 1])
              + _vector_elements("eig", Quantity.EIGENVALUE,
                                 [0, 0, 6.8099j, -6.8099j, 3.5250j, -3.5250j], MATLAB_DECIMALS)
              + (Element("rank", Quantity.CONTROLLABILITY_RANK, 6),
                 Element("controllable", Quantity.CONTROLLABLE_CLAIM, True,
                         note="'This too is controllable from the force input.'")),
              MATLAB_NUMBERS, configuration="gantry"),
    ]
    return tuple(stages)
