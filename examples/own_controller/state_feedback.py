"""A controller FMU of one's own for dipc-suite: state feedback F = -K (state - set-point).

Build it with pythonfmu (FMI 2.0 Co-Simulation):

    python -m pythonfmu build -f examples/own_controller/state_feedback.py -d build/fmus/controllers

It connects to the suite's plants by name: inputs ``x theta1 theta2 v omega1 omega2`` (m, rad,
rad, m/s, rad/s, rad/s) are the plant's outputs of the same names, ``x_ref`` (m) is the cart
set-point, the output ``F`` (N) drives the plant's input ``F``. The gain ``k_x ... k_omega2`` and
the force limit ``F_max`` are parameters, set per run (``--set controller.k_x=...``) or per
campaign (``parameters = { k_x = ... }``); ``design_gain.py`` computes an LQR gain for them.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

STATES = ("x", "theta1", "theta2", "v", "omega1", "omega2")
UNITS = ("m", "rad", "rad", "m/s", "rad/s", "rad/s")


class StateFeedback(Fmi2Slave):
    """F = -(k_x (x - x_ref) + k_theta1 theta1 + ... + k_omega2 omega2), limited to +-F_max."""

    author = "dipc-suite example"
    description = "state feedback F = -K (state - set-point) for the cart with a double pendulum"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for state, unit in zip(STATES, UNITS):
            setattr(self, state, 0.0)
            self.register_variable(Real(state, causality=Fmi2Causality.input, description=f"measured {state} [{unit}]"))
            setattr(self, f"k_{state}", 0.0)
            self.register_variable(Real(f"k_{state}", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable,
                                        description=f"gain on {state} [N per {unit}]"))
        self.x_ref = 0.0
        self.register_variable(Real("x_ref", causality=Fmi2Causality.input, description="cart set-point [m]"))
        self.F_max = 1e3
        self.register_variable(Real("F_max", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable,
                                    description="largest force magnitude [N]"))
        self.F = 0.0
        self.register_variable(Real("F", causality=Fmi2Causality.output, description="cart force [N]"))

    def exit_initialization_mode(self):
        self.F = self._force()  # the first force acts on the initial state already

    def do_step(self, current_time, step_size):
        # The force from the inputs at the start of the step, held over it (zero-order hold).
        # Keep this code from raising: pythonfmu 0.7 crashes its host on an exception here.
        self.F = self._force()
        return True

    def _force(self) -> float:
        error = [self.x - self.x_ref, *(getattr(self, state) for state in STATES[1:])]
        force = -sum(getattr(self, f"k_{state}") * value for state, value in zip(STATES, error))
        return max(-self.F_max, min(self.F_max, force))
