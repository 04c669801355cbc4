"""Test controller FMU whose control law raises from ``fail_time`` on (a bug in a user's
controller): the step must fail with the exception's message, and the host must stay sound."""
from controller_base import PendulumController


class RaisingController(PendulumController):
    """Zero force until ``fail_time``, then ``ZeroDivisionError``."""

    description = "Raises in its control law from fail_time on"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.register_parameter("fail_time", 0.05, "time from which the control law raises [s]")

    def force(self, time: float) -> float:
        return 0.0 if time < self.fail_time else 1.0 / 0.0
