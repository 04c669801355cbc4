"""Shared interface and linear design of the suite's controller FMUs (pythonfmu, FMI 2.0 CS).

Every controller measures the plant state ``x, theta1, theta2, v, omega1, omega2`` (m, rad,
rad, m/s, rad/s, rad/s), takes a cart set-point ``x_ref`` (m) and commands the cart force ``F``
(N). Tuning values are FMU parameters. The force is computed in each step from the inputs at the
start of the step and held over it (zero-order hold).

Inside a controller FMU this module sits top-level in ``resources/`` next to the controller's
module, so it depends only on numpy (no scipy: its import would cost every start), never on the
``cosim`` package.
"""
from __future__ import annotations

import json
from abc import abstractmethod
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

#: Measured states, in the order of the state vector of every gain (SI: m, rad, rad, m/s, rad/s, rad/s).
STATE_NAMES = ("x", "theta1", "theta2", "v", "omega1", "omega2")
#: The plant input the controllers command.
FORCE_INPUT = "F"
#: Resource file holding the plant linearisation a gain is designed on.
LINEARISATION_FILE = "linearisation.json"


def load_linearisation(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read ``A`` (6x6) and the force column ``b`` (6x1) of a plant linearisation file,
    reordered to :data:`STATE_NAMES`.

    The file holds ``A``, ``B``, ``state_names`` and ``input_names`` as written by
    ``cosim.controllers.linearisation_json``.
    """
    data = json.loads(Path(path).read_text())
    return force_model(data["A"], data["B"], data["state_names"], data["input_names"])


def force_model(a, b, state_names, input_names) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and the force column ``b`` of a linearisation with states ``state_names`` and
    inputs ``input_names``, reordered to :data:`STATE_NAMES`.

    Raises
    ------
    ValueError
        When a state of :data:`STATE_NAMES` or the force input is missing: the controllers are
        designed for the cart double pendulum.
    """
    missing = [name for name in STATE_NAMES if name not in state_names]
    missing += [FORCE_INPUT] if FORCE_INPUT not in input_names else []
    if missing:
        raise ValueError(f"the plant has no {', '.join(missing)} (states {', '.join(state_names) or 'none'}; inputs "
                         f"{', '.join(input_names) or 'none'}): the gain is designed for the cart double pendulum")
    order = [list(state_names).index(name) for name in STATE_NAMES]
    a = np.asarray(a, dtype=float)[np.ix_(order, order)]
    b = np.asarray(b, dtype=float)[order][:, [list(input_names).index(FORCE_INPUT)]]
    return a, b


def lqr_gain(a: np.ndarray, b: np.ndarray, state_weights, force_weight: float) -> np.ndarray:
    """Continuous-time LQR gain ``K`` (1x6) minimising the integral of ``s'Qs + R F²``.

    Parameters
    ----------
    a, b : numpy.ndarray
        Linearisation ``ds/dt = A s + b F``.
    state_weights : sequence of float
        Diagonal of ``Q``, in :data:`STATE_NAMES` order.
    force_weight : float
        ``R`` in 1/N².
    """
    weights = np.asarray(state_weights, dtype=float)
    # Q >= 0 and R > 0 make the cost bounded below; otherwise the Riccati solution, when scipy
    # finds one, gives a gain that need not stabilise anything
    refused = [f"q_{name} = {weight:g}" for name, weight in zip(STATE_NAMES, weights) if not weight >= 0]
    if not float(force_weight) > 0:
        refused.append(f"r_F = {float(force_weight):g}")
    if refused:
        raise ValueError(f"LQR weights: expected q_<state> >= 0 and r_F > 0, got {', '.join(refused)}")
    q, r = np.diag(weights), np.array([[float(force_weight)]])
    p = stabilising_riccati_solution(a, b, q, r)
    return np.linalg.solve(r, b.T @ p)


def stabilising_riccati_solution(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``P`` solving ``A'P + PA - P b R^-1 b' P + Q = 0`` with ``A - b R^-1 b' P`` stable, with
    numpy alone.

    Importing scipy costs a controller FMU, and with it every ``dipc simulate``, 0.2 s, against
    2 ms for this solve. The sign function of the Hamiltonian (Newton's iteration with
    determinant scaling) gives ``P`` from its stable invariant subspace; Newton-Kleinman steps
    (one Lyapunov equation each, solved as a Kronecker system: 36 unknowns) then refine it to
    round-off. Agrees with ``scipy.linalg.solve_continuous_are`` to 1e-12 (tests).

    Raises
    ------
    ValueError
        When the Hamiltonian has eigenvalues on (or too near) the imaginary axis: no stabilising
        solution exists for these weights (an unweighted, unstabilisable or undetectable mode).
    """
    n = a.shape[0]
    hamiltonian = np.block([[a, -b @ np.linalg.solve(r, b.T)], [-q, -a.T]])
    sign, converged = hamiltonian, False
    for _ in range(100):
        try:
            inverse = np.linalg.inv(sign)
        except np.linalg.LinAlgError:
            break
        scale = abs(np.linalg.det(sign)) ** (-1.0 / (2 * n))
        following = (scale * sign + inverse / scale) / 2
        converged = np.linalg.norm(following - sign, 1) <= 1e-13 * np.linalg.norm(following, 1)
        sign = following
        if converged:
            break
    if not converged:
        raise ValueError("the Riccati equation has no stabilising solution: the Hamiltonian has eigenvalues on "
                         "the imaginary axis (a mode neither weighted in Q nor stabilised by the force?)")
    identity = np.eye(n)
    p = np.linalg.lstsq(np.vstack([sign[:n, n:], sign[n:, n:] + identity]),
                        -np.vstack([sign[:n, :n] + identity, sign[n:, :n]]), rcond=None)[0]
    p = (p + p.T) / 2
    for _ in range(10):
        gain = np.linalg.solve(r, b.T @ p)
        closed_loop = a - b @ gain
        lyapunov = np.kron(identity, closed_loop.T) + np.kron(closed_loop.T, identity)
        refined = np.linalg.solve(lyapunov, -(q + gain.T @ r @ gain).reshape(-1)).reshape(n, n)
        refined = (refined + refined.T) / 2
        settled = np.abs(refined - p).max() <= 1e-15 * np.abs(refined).max()
        p = refined
        if settled:
            break
    return p


def pole_placement_gain(a: np.ndarray, b: np.ndarray, poles) -> np.ndarray:
    """Gain ``K`` (1xn) placing the eigenvalues of ``A - bK`` at the distinct real ``poles`` (1/s),
    with numpy alone.

    Importing scipy.signal costs a controller FMU, and with it every ``dipc simulate``, 0.6 s.
    With one input the gain is unique, and this is how ``scipy.signal.place_poles`` computes it
    for one input (Kautsky, Nichols and Van Dooren 1985, whose iteration only acts with several
    inputs): with ``b = [U0 U1] [z; 0]``, the closed-loop eigenvector of pole ``p`` spans the
    kernel of ``U1'(A - pI)``; from the eigenvectors ``X``, ``A - bK = X diag(poles) X^-1``
    gives ``K``. Agrees with ``place_poles`` to 1e-10 relative (tests).

    Raises
    ------
    ValueError
        When a pole is not negative or repeats (one input places each pole once), or the poles
        cannot be placed (the eigenvectors are dependent: a mode the force does not reach).
    """
    poles = np.asarray(poles, dtype=float)
    unstable = [f"pole{index} = {pole:g}" for index, pole in enumerate(poles, start=1) if not pole < 0]
    if unstable:
        raise ValueError(f"closed-loop poles must be negative (a stable loop), got {', '.join(unstable)} [1/s]")
    repeated = sorted({f"{pole:g}" for pole in poles if np.count_nonzero(poles == pole) > 1})
    if repeated:
        raise ValueError(f"closed-loop poles must be distinct (one input places each once), got "
                         f"{', '.join(repeated)} [1/s] more than once")
    basis, triangle = np.linalg.qr(b, mode="complete")
    complement = basis[:, 1:]
    eigenvectors = []
    for pole in poles:
        # the last column of the complete QR of M' spans the kernel of M (n-1 rows)
        kernel = np.linalg.qr((complement.T @ (a - pole * np.eye(a.shape[0]))).T, mode="complete")[0][:, -1]
        eigenvectors.append(kernel)
    eigenvectors = np.column_stack(eigenvectors)
    try:
        closed_loop = np.linalg.solve(eigenvectors.T, np.diag(poles) @ eigenvectors.T).T
    except np.linalg.LinAlgError as error:
        raise ValueError("the poles cannot be placed: their closed-loop eigenvectors are dependent "
                         "(a mode the force does not reach?)") from error
    return np.linalg.solve(triangle[:1, :], basis[:, :1].T @ (a - closed_loop))


class PendulumController(Fmi2Slave):
    """Base of the controller FMUs: the common inputs, output and step logic.

    Subclasses register their tuning parameters in ``__init__`` (with
    :meth:`register_parameter`), prepare themselves in :meth:`configure` once parameters are
    final, and compute the force in :meth:`force`.
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.start_time = 0.0  # s; FMI 2 passes it in setup_experiment
        units = dict(zip(STATE_NAMES, ("m", "rad", "rad", "m/s", "rad/s", "rad/s")))
        for name in STATE_NAMES:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        description=f"measured {name} [{units[name]}]"))
        self.x_ref = 0.0
        self.register_variable(Real("x_ref", causality=Fmi2Causality.input, description="cart set-point [m]"))
        self.F = 0.0
        self.register_variable(Real("F", causality=Fmi2Causality.output, description="cart force [N]"))
        # The master exchanges these every communication step: value reference -> attribute.
        self._exchanged_attributes = {vr: variable.local_name for vr, variable in self.vars.items()}

    def register_parameter(self, name: str, value: float, description: str, integer: bool = False) -> None:
        """Register a fixed tuning parameter ``name`` with default ``value``."""
        setattr(self, name, int(value) if integer else float(value))
        variable_type = Integer if integer else Real
        self.register_variable(variable_type(name, causality=Fmi2Causality.parameter,
                                             variability=Fmi2Variability.fixed, description=description))

    def set_real(self, vrs, values) -> None:
        """Set real variables; the per-step inputs by plain attribute writes.

        pythonfmu's generic version type-checks each variable and calls a setter closure,
        which costs as much as the control law itself; parameters still go through it.
        """
        attributes = self._exchanged_attributes
        try:
            for vr, value in zip(vrs, values):
                setattr(self, attributes[vr], value)
        except KeyError:  # a parameter: pythonfmu checks it (setting again what was set is harmless)
            super().set_real(vrs, values)

    def get_real(self, vrs) -> list[float]:
        """Get real variables; the per-step inputs and output by plain attribute reads."""
        attributes = self._exchanged_attributes
        try:
            return [getattr(self, attributes[vr]) for vr in vrs]
        except KeyError:
            return super().get_real(vrs)

    def linearisation(self) -> tuple[np.ndarray, np.ndarray]:
        """``A`` and the force column ``b`` of the plant linearisation shipped in the FMU."""
        return load_linearisation(Path(self.resources) / LINEARISATION_FILE)

    def setup_experiment(self, start_time: float, stop_time, tolerance) -> None:
        self.start_time = start_time

    # An exception must never reach PythonFMU 0.7: its error path corrupts the interpreter that
    # hosts the FMU. A failure is logged instead and every step then returns False (Discard).

    def exit_initialization_mode(self) -> None:
        self._failure = None
        try:
            self.configure()
            # The first output already acts on the initial measurement the master passed in.
            self.F = float(self.force(self.start_time))
        except Exception as error:
            self._failure = f"leaving initialisation failed: {type(error).__name__}: {error}"
            self.log(f"{type(self).__name__}: {self._failure}", status=Fmi2Status.error)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failure is None:
            try:
                self.F = float(self.force(current_time))
                return True
            except Exception as error:
                self._failure = f"the force at t = {current_time:.6g} s failed: {type(error).__name__}: {error}"
        self.log(f"{type(self).__name__}: {self._failure}", status=Fmi2Status.error)
        return False

    def configure(self) -> None:
        """Prepare from the final parameter values (called once, leaving initialisation)."""

    @abstractmethod
    def force(self, time: float) -> float:
        """Cart force in N from the current inputs at ``time`` (s)."""


class StateFeedbackController(PendulumController):
    """``F = -K (s - s_ref)`` with ``s_ref`` the cart at ``x_ref`` and everything else zero.

    The designed gain is exposed as calculated parameters ``K_<state>`` (N per SI unit of the
    state), so users and tests can read what the FMU computed.
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = np.zeros(len(STATE_NAMES))
        for index, name in enumerate(STATE_NAMES):
            self.register_variable(Real(
                f"K_{name}", causality=Fmi2Causality.calculatedParameter, variability=Fmi2Variability.fixed,
                description=f"feedback gain on {name} [N per SI unit]",
                getter=lambda index=index: float(self.gain[index])))

    @abstractmethod
    def design_gain(self) -> np.ndarray:
        """Return ``K`` (6 entries, :data:`STATE_NAMES` order) from the parameters."""

    def configure(self) -> None:
        self.gain = np.asarray(self.design_gain(), dtype=float).reshape(len(STATE_NAMES))
        # Plain floats: for six terms Python arithmetic is several times faster than building
        # a numpy vector every step, and the controller dominates the cost of a step.
        self._gain_values = tuple(float(k) for k in self.gain)

    def force(self, time: float) -> float:
        k_x, k_theta1, k_theta2, k_v, k_omega1, k_omega2 = self._gain_values
        return -(k_x * (self.x - self.x_ref) + k_theta1 * self.theta1 + k_theta2 * self.theta2
                 + k_v * self.v + k_omega1 * self.omega1 + k_omega2 * self.omega2)
