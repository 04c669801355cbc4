"""LQR controller FMU: holds the double pendulum upright, the cart at ``x_ref``.

The gain is solved from the Riccati equation when the FMU leaves initialisation, for the weight
parameters and the plant linearisation shipped in the FMU's resources (computed from the plant
FMU at build time), so no gain is ever typed in.
"""
from __future__ import annotations

if __package__:  # imported as part of cosim (documentation, tests)
    from .controller_base import STATE_NAMES, StateFeedbackController, lqr_gain
else:  # inside the FMU: resources/ holds the modules top-level
    from controller_base import STATE_NAMES, StateFeedbackController, lqr_gain

#: Default diagonal of Q (1/m², 1/rad², 1/rad², s²/m², s²/rad², s²/rad²) and R (1/N²): angles
#: weigh most so the links stay near upright while the cart returns.
DEFAULT_STATE_WEIGHTS = (10.0, 100.0, 100.0, 1.0, 1.0, 1.0)
DEFAULT_FORCE_WEIGHT = 0.1


class LqrController(StateFeedbackController):
    """LQR state feedback with weights ``q_<state>`` and ``r_F`` as parameters."""

    description = "LQR about the upright equilibrium of the cart double pendulum"
    state_weight_defaults = DEFAULT_STATE_WEIGHTS
    force_weight_default = DEFAULT_FORCE_WEIGHT

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, weight in zip(STATE_NAMES, self.state_weight_defaults):
            self.register_parameter(f"q_{name}", weight, f"LQR state weight on {name} [1/SI unit²]")
        self.register_parameter("r_F", self.force_weight_default, "LQR force weight [1/N²]")

    def design_gain(self):
        a, b = self.linearisation()
        weights = [getattr(self, f"q_{name}") for name in STATE_NAMES]
        return lqr_gain(a, b, weights, self.r_F)
