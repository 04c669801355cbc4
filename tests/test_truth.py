"""Independent checks of the first-principles truth (validation/truth.py).

Each test compares the truth against something computed another way (closed forms worked out
by hand, conservation laws, a limiting case with a textbook model, symmetry), never against a
copy of the truth's own output.

Tolerances
----------
* Exact-arithmetic comparisons (sympy) must give exactly zero.
* Pure evaluation of closed forms in double precision: 1e-12 relative (a few ulps of O(10)
  numbers, with margin).
* Eigenvalues: 1e-10 for the simple non-zero ones; 1e-6 for the double zero eigenvalue, which
  belongs to a Jordan block (x' = v, v' = ...) and is therefore only computed to about
  sqrt(machine epsilon) * |A|.
* Trajectories from DOP853 at rtol = atol = 1e-12: 1e-9 on energies (local error 1e-12 per
  step, a few thousand steps); see each test for the scale.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from validation import truth
from validation.truth import ParameterError, PlantParameters

DEFAULT_G = 9.8


@pytest.fixture(scope="module")
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="module")
def random_states(rng) -> np.ndarray:
    """States with angles over the full circle and moderate velocities."""
    states = rng.uniform(-1.0, 1.0, size=(50, 6))
    states[:, 1:3] *= np.pi
    states[:, 3:6] *= 3.0
    return states


@pytest.fixture(scope="module")
def odd_parameters() -> PlantParameters:
    """Non-default values so that no coefficient coincidentally equals 1."""
    return PlantParameters(m1=2.3, m2=0.7, m3=1.4, l1=0.8, l2=1.3, g=9.81)


def _hand_mass_matrix(state, p: PlantParameters) -> np.ndarray:
    """M = sum_k m_k J_k^T J_k, with the position Jacobians J_k written out by hand."""
    _, th1, th2 = state[:3]
    up = truth.UP_SIGN[p.configuration]
    s1, c1, s12, c12 = np.sin(th1), np.cos(th1), np.sin(th1 + th2), np.cos(th1 + th2)
    jacobian_cart = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    jacobian_m2 = np.array([[1.0, p.l1 * c1, 0.0], [0.0, -up * p.l1 * s1, 0.0]])
    jacobian_m3 = np.array([[1.0, p.l1 * c1 + p.l2 * c12, p.l2 * c12],
                            [0.0, -up * (p.l1 * s1 + p.l2 * s12), -up * p.l2 * s12]])
    return sum(m * j.T @ j for m, j in ((p.m1, jacobian_cart), (p.m2, jacobian_m2),
                                        (p.m3, jacobian_m3)))


def _hand_holding_inputs(state, p: PlantParameters) -> np.ndarray:
    """Inputs that hold the links still: each joint torque cancels the gravity moment of the
    masses outboard of it about that joint; the rail takes the vertical load, so F = 0."""
    _, th1, th2 = state[:3]
    up = truth.UP_SIGN[p.configuration]
    # Inverted: gravity tips the links further (moment +g m l sin); gantry: it restores them.
    moment_joint2 = up * p.g * p.m3 * p.l2 * np.sin(th1 + th2)
    moment_joint1 = up * p.g * (p.m2 * p.l1 * np.sin(th1)
                                + p.m3 * (p.l1 * np.sin(th1) + p.l2 * np.sin(th1 + th2)))
    return np.array([0.0, -moment_joint1, -moment_joint2])


# ---------------------------------------------------------------------------------------------
# Linearisation
# ---------------------------------------------------------------------------------------------

def _closed_form_pendulum_rates(g: sp.Expr) -> list[sp.Expr]:
    """mu = s^2 for the defaults, from det(mu M0 - K) = 0 with M0 and K built by hand.

    At zero angles every mass moves horizontally: v2 = v + l1 w1, v3 = v + (l1 + l2) w1 + l2 w2,
    so M0 = m1 e e^T + m2 j2 j2^T + m3 j3 j3^T. The small-angle potential is
    PE = const - g/2 [(m2 + m3) l1 th1^2 + m3 l2 (th1 + th2)^2], whose negative Hessian is K.
    """
    mu = sp.Symbol("mu")
    e, j2, j3 = sp.Matrix([1, 0, 0]), sp.Matrix([1, 1, 0]), sp.Matrix([1, 2, 1])
    m0 = e * e.T + j2 * j2.T + j3 * j3.T
    stiffness = g * sp.Matrix([[0, 0, 0], [0, 2 + 1, 1], [0, 1, 1]])
    polynomial = sp.factor((mu * m0 - stiffness).det())
    return [root for root in sp.solve(polynomial, mu) if root != 0]


def test_closed_form_pendulum_rates_are_g_three_plus_minus_root_three():
    g = sp.Symbol("g", positive=True)
    rates = _closed_form_pendulum_rates(g)
    expected = [g * (3 - sp.sqrt(3)), g * (3 + sp.sqrt(3))]
    assert sorted(sp.simplify(r / g) for r in rates) == sorted(sp.simplify(e / g) for e in expected)


@pytest.mark.parametrize("configuration", ["inverted", "gantry"], ids=["inverted", "gantry"])
def test_eigenvalues_match_closed_form(configuration):
    g = sp.Symbol("g", positive=True)
    rates = [r.subs(g, sp.Rational(str(DEFAULT_G))) for r in _closed_form_pendulum_rates(g)]
    # Inverted: s^2 = +mu (real pairs); gantry is gravity reversed: s^2 = -mu (imaginary pairs).
    sign = 1 if configuration == "inverted" else -1
    closed_form = [complex(sp.sqrt(sign * r).evalf(30)) * k for r in rates for k in (1, -1)]
    a_matrix, _ = truth.linearisation(PlantParameters(configuration=configuration))
    eigenvalues = np.linalg.eigvals(a_matrix)
    zero_eigenvalues = sorted(eigenvalues, key=abs)[:2]
    nonzero = sorted(sorted(eigenvalues, key=abs)[2:], key=lambda z: (z.imag, z.real))
    closed_form.sort(key=lambda z: (z.imag, z.real))
    np.testing.assert_allclose(np.abs(zero_eigenvalues), 0.0, atol=1e-6)
    np.testing.assert_allclose(nonzero, closed_form, rtol=1e-10)
    assert np.isclose(abs(closed_form[-1]), 6.8099, atol=5e-5)


def test_gantry_is_inverted_with_gravity_reversed():
    inverted, gantry = truth.symbolic_model("inverted"), truth.symbolic_model("gantry")
    g = inverted.parameters["g"]
    reversed_gravity = {g: -g}
    for name in ("mass_matrix", "velocity_vector", "gravity_vector", "A", "B"):
        difference = getattr(gantry, name) - getattr(inverted, name).subs(reversed_gravity)
        assert sp.simplify(difference) == sp.zeros(*difference.shape), name


def test_single_pendulum_limit_linearisation():
    """m3 -> 0 leaves the textbook cart-pendulum: x'' = -(m g / M) th + F / M,
    th'' = (M + m) g / (M l) th - F / (M l) + T (M + m) / (M m l^2)."""
    cart, bob, length, g = 2.0, 0.5, 0.7, 9.81
    p = PlantParameters(m1=cart, m2=bob, m3=1e-9, l1=length, l2=1.1, g=g)
    a_matrix, b_matrix = truth.linearisation(p)
    expected_a = np.array([[0.0, -bob * g / cart], [0.0, (cart + bob) * g / (cart * length)]])
    expected_b = np.array([[1 / cart, -1 / (cart * length)],
                           [-1 / (cart * length), (cart + bob) / (cart * bob * length ** 2)]])
    # Rows v, omega1; columns x, theta1 of A and F, T1 of B. The neglected coupling is
    # O(m3 / m2) = 2e-9.
    np.testing.assert_allclose(a_matrix[3:5, 0:2], expected_a, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(b_matrix[3:5, 0:2], expected_b, rtol=1e-7, atol=1e-7)


def test_single_pendulum_limit_nonlinear_trajectory():
    """Nonlinear cart with a hanging pendulum (m3 -> 0):
    (M + m) x'' + m l cos(th) th'' - m l sin(th) th'^2 = F,
    cos(th) x'' + l th'' + g sin(th) = 0 (angle from the downward vertical)."""
    cart, bob, length, g, force = 2.0, 0.5, 0.7, 9.81, 0.3
    p = PlantParameters(m1=cart, m2=bob, m3=1e-9, l1=length, l2=1.1, g=g,
                        configuration="gantry")

    def cart_pendulum(t, y):
        _, th, v, w = y
        mass = np.array([[cart + bob, bob * length * np.cos(th)], [np.cos(th), length]])
        rhs = np.array([force + bob * length * np.sin(th) * w ** 2, -g * np.sin(th)])
        return np.concatenate([[v, w], np.linalg.solve(mass, rhs)])

    times = np.linspace(0.0, 5.0, 51)
    reference = solve_ivp(cart_pendulum, (0.0, 5.0), [0.1, 1.2, 0.0, 0.5], method="DOP853",
                          t_eval=times, rtol=1e-12, atol=1e-12).y.T
    states = truth.simulate(p, [0.1, 1.2, 0.3, 0.0, 0.5, 0.0], times, inputs=[force, 0.0, 0.0])
    # Bounded (gantry) motion; the difference is the O(m3 / m2) coupling plus 1e-12 solver error.
    np.testing.assert_allclose(states[:, [0, 1, 3, 4]], reference, atol=1e-7)


# ---------------------------------------------------------------------------------------------
# Mass matrix, generalised forces
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("configuration", ["inverted", "gantry"], ids=["inverted", "gantry"])
def test_mass_matrix_symmetric_positive_definite_and_equal_to_jacobian_form(
        configuration, odd_parameters, random_states):
    p = PlantParameters(**{**odd_parameters.__dict__, "configuration": configuration})
    for state in random_states:
        m = truth.mass_matrix(state[:3], p)
        np.testing.assert_array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0
        np.testing.assert_allclose(m, _hand_mass_matrix(state, p), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("configuration", ["inverted", "gantry"], ids=["inverted", "gantry"])
def test_holding_torques_give_static_equilibrium(configuration, odd_parameters, random_states):
    p = PlantParameters(**{**odd_parameters.__dict__, "configuration": configuration})
    for state in random_states:
        at_rest = np.concatenate([state[:3], np.zeros(3)])
        derivative = truth.state_derivative(0.0, at_rest, _hand_holding_inputs(at_rest, p), p)
        # the holding torques are accelerations of O(10) in size solved back to zero: a few
        # hundred roundings of 1e-16 relative, far below 1e-11
        np.testing.assert_allclose(derivative, 0.0, atol=1e-11)


def test_velocity_vector_vanishes_at_rest_and_is_quadratic(odd_parameters, random_states):
    for state in random_states:
        q, qdot = state[:3], state[3:]
        np.testing.assert_array_equal(truth.velocity_vector(q, np.zeros(3), odd_parameters), 0.0)
        np.testing.assert_allclose(truth.velocity_vector(q, 2.0 * qdot, odd_parameters),
                                   4.0 * truth.velocity_vector(q, qdot, odd_parameters),
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("configuration", ["inverted", "gantry"], ids=["inverted", "gantry"])
def test_velocity_vector_from_christoffel_symbols_of_mass_matrix(configuration, odd_parameters,
                                                                random_states):
    """C_i = -sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qdot_j qdot_k, with dM/dq by central
    differences of the hand-built mass matrix (step 1e-5: truncation ~1e-10, round-off ~1e-11)."""
    p = PlantParameters(**{**odd_parameters.__dict__, "configuration": configuration})
    step = 1e-5
    for state in random_states[:10]:
        derivatives = []
        for k in range(3):
            shift = np.zeros(6)
            shift[k] = step
            derivatives.append((_hand_mass_matrix(state + shift, p)
                                - _hand_mass_matrix(state - shift, p)) / (2 * step))
        dm = np.stack(derivatives, axis=-1)  # dm[i, j, k] = dM_ij / dq_k
        qdot = state[3:]
        christoffel = dm - 0.5 * np.transpose(dm, (2, 0, 1))  # [i,j,k]: dM_ij/dq_k - dM_jk/dq_i/2
        expected = -np.einsum("ijk,j,k->i", christoffel, qdot, qdot)
        np.testing.assert_allclose(truth.velocity_vector(state[:3], qdot, p), expected, atol=1e-8)


def test_symbolic_ode_matches_numeric_state_derivative(odd_parameters, random_states):
    model = truth.symbolic_model("inverted")
    ode = sp.lambdify(model.state + model.inputs + model.parameter_symbols,
                      model.state_derivative, "numpy")
    inputs = np.array([0.4, -0.2, 0.1])
    for state in random_states[:5]:
        np.testing.assert_allclose(
            np.ravel(ode(*state, *inputs, *odd_parameters.values())),
            # two evaluations of one expression (lambdified vs solved M qdd = b): they differ by
            # rounding only, which 1e-10 bounds with room for the solve's conditioning
            truth.state_derivative(0.0, state, inputs, odd_parameters), rtol=1e-10, atol=1e-10)


def test_callable_and_constant_inputs_agree(odd_parameters, random_states):
    inputs = np.array([0.4, -0.2, 0.1])
    for state in random_states[:5]:
        np.testing.assert_array_equal(
            truth.state_derivative(1.0, state, inputs, odd_parameters),
            truth.state_derivative(1.0, state, lambda t: inputs, odd_parameters))


# ---------------------------------------------------------------------------------------------
# Positions and energies
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("configuration", ["inverted", "gantry"], ids=["inverted", "gantry"])
def test_positions_and_energies_by_hand(configuration, odd_parameters):
    p = PlantParameters(**{**odd_parameters.__dict__, "configuration": configuration})
    up = truth.UP_SIGN[configuration]
    x, th1, th2, v, w1, w2 = state = np.array([0.3, 0.4, -1.1, 0.5, -0.6, 0.7])
    positions = truth.mass_positions(state, p)
    expected = {
        "xm1": x, "zm1": 0.0,
        "xm2": x + p.l1 * np.sin(th1), "zm2": up * p.l1 * np.cos(th1),
        "xm3": x + p.l1 * np.sin(th1) + p.l2 * np.sin(th1 + th2),
        "zm3": up * (p.l1 * np.cos(th1) + p.l2 * np.cos(th1 + th2)),
    }
    assert positions == pytest.approx(expected, rel=1e-12, abs=1e-12)
    # Speeds squared from the planar velocity of each mass.
    speed2 = (v + p.l1 * np.cos(th1) * w1) ** 2 + (p.l1 * np.sin(th1) * w1) ** 2
    vx3 = v + p.l1 * np.cos(th1) * w1 + p.l2 * np.cos(th1 + th2) * (w1 + w2)
    vz3 = p.l1 * np.sin(th1) * w1 + p.l2 * np.sin(th1 + th2) * (w1 + w2)
    kinetic = 0.5 * (p.m1 * v ** 2 + p.m2 * speed2 + p.m3 * (vx3 ** 2 + vz3 ** 2))
    potential = p.g * (p.m2 * expected["zm2"] + p.m3 * expected["zm3"])
    assert truth.energies(state, p) == pytest.approx((kinetic, potential, kinetic + potential),
                                                     rel=1e-12)


def test_positions_and_energies_accept_trajectories(odd_parameters, random_states):
    positions = truth.mass_positions(random_states, odd_parameters)
    assert all(value.shape == (len(random_states),) for value in positions.values())
    kinetic, potential, total = truth.energies(random_states, odd_parameters)
    assert kinetic.shape == potential.shape == total.shape == (len(random_states),)
    np.testing.assert_allclose(positions["zm1"], 0.0)


# ---------------------------------------------------------------------------------------------
# Trajectories
# ---------------------------------------------------------------------------------------------

ENERGY_CASES = [
    pytest.param("inverted", [0.0, 2.5, -1.0, 0.3, 0.0, 1.0], id="inverted-large-swing"),
    pytest.param("gantry", [0.2, 1.0, 1.5, -0.4, 2.0, -1.0], id="gantry-large-swing"),
]


@pytest.mark.parametrize("configuration, initial_state", ENERGY_CASES)
def test_energy_conserved_without_input(configuration, initial_state, odd_parameters):
    p = PlantParameters(**{**odd_parameters.__dict__, "configuration": configuration})
    states = truth.simulate(p, initial_state, np.linspace(0.0, 5.0, 201))
    kinetic, potential, total = truth.energies(states, p)
    scale = np.max(np.abs(kinetic) + np.abs(potential))
    assert np.max(np.abs(total - total[0])) < 1e-9 * scale


@pytest.mark.parametrize("configuration, initial_state", ENERGY_CASES)
def test_work_of_constant_inputs_equals_energy_change(configuration, initial_state,
                                                      odd_parameters):
    """With constant generalised forces the work is F dx + T1 dth1 + T2 dth2 exactly."""
    p = PlantParameters(**{**odd_parameters.__dict__, "configuration": configuration})
    inputs = np.array([1.5, -0.8, 0.4])
    states = truth.simulate(p, initial_state, np.linspace(0.0, 3.0, 121), inputs=inputs)
    kinetic, potential, total = truth.energies(states, p)
    work = (states[:, :3] - states[0, :3]) @ inputs
    scale = np.max(np.abs(kinetic) + np.abs(potential) + np.abs(work))
    np.testing.assert_allclose(total - total[0], work, atol=1e-9 * scale)


@pytest.mark.parametrize("configuration", ["inverted", "gantry"], ids=["inverted", "gantry"])
def test_mirror_symmetry(configuration, odd_parameters):
    """Reflecting the plant about the vertical negates x, both angles and F, T1, T2."""
    p = PlantParameters(**{**odd_parameters.__dict__, "configuration": configuration})
    initial_state = np.array([0.1, 0.3, -0.5, 0.2, -0.4, 0.6])
    inputs = np.array([0.5, 0.2, -0.1])
    times = np.linspace(0.0, 2.0, 41)
    forward = truth.simulate(p, initial_state, times, inputs=inputs)
    mirrored = truth.simulate(p, -initial_state, times, inputs=-inputs)
    np.testing.assert_allclose(mirrored, -forward, atol=1e-10)


# ---------------------------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    "overrides, pattern",
    [({"m2": -1.0}, r"m2 .*-1\.0"), ({"l1": 0.0}, r"l1 .*0\.0"), ({"g": float("nan")}, r"g .*nan"),
     ({"m1": "1"}, r"m1 .*'1'"), ({"configuration": "upside"}, r"configuration .*'upside'")],
    ids=["negative-mass", "zero-length", "nan-gravity", "string-mass", "unknown-configuration"])
def test_bad_parameters_are_rejected(overrides, pattern):
    with pytest.raises(ParameterError, match=pattern):
        PlantParameters(**overrides)
    assert issubclass(ParameterError, ValueError)
