"""Pole-placement controller FMU: closed-loop eigenvalues as parameters.

The gain comes from :func:`controller_base.pole_placement_gain` (numpy; equal to
scipy.signal.place_poles) on the plant linearisation shipped in the FMU's resources; the six
poles must be real, negative and distinct (a real gain needs conjugate pairs, and the
parameters are scalars).
"""
from __future__ import annotations

if __package__:  # imported as part of cosim (documentation, tests)
    from .controller_base import StateFeedbackController, pole_placement_gain
else:  # inside the FMU: resources/ holds the modules top-level
    from controller_base import StateFeedbackController, pole_placement_gain

#: Default closed-loop poles (1/s): slowest 1.5 /s, settling in a few seconds.
DEFAULT_POLES = (-1.5, -2.0, -2.5, -3.0, -3.5, -4.0)


class PolePlacementController(StateFeedbackController):
    """State feedback placing the closed-loop poles at ``pole1`` ... ``pole6``."""

    description = "Pole placement about the upright equilibrium of the cart double pendulum"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for index, pole in enumerate(DEFAULT_POLES, start=1):
            self.register_parameter(f"pole{index}", pole, f"closed-loop pole {index} [1/s]")

    def design_gain(self):
        a, b = self.linearisation()
        return pole_placement_gain(a, b, [getattr(self, f"pole{i}") for i in range(1, len(DEFAULT_POLES) + 1)])
