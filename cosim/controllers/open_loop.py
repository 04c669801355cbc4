"""Open-loop force FMU: zero, step or chirp force, ignoring the measurements.

One FMU with an integer ``mode`` parameter (0 zero, 1 step, 2 chirp) rather than three, so a
scenario switches excitation by a parameter, not by file.
"""
from __future__ import annotations

import math

if __package__:  # imported as part of cosim (documentation, tests)
    from .controller_base import PendulumController
else:  # inside the FMU: resources/ holds the modules top-level
    from controller_base import PendulumController

ZERO, STEP, CHIRP = 0, 1, 2


class OpenLoopController(PendulumController):
    """Excitation force ``F(t)``.

    - zero: ``F = 0``;
    - step: ``F = amplitude`` from ``step_time`` on;
    - chirp: ``F = amplitude sin(2 pi (f0 t + (f1 - f0) t² / (2 T)))`` for ``0 <= t < T``,
      a linear sweep from ``f0`` to ``f1`` Hz over ``T = chirp_duration`` s, zero afterwards.
    """

    description = "Open-loop excitation force: zero, step or chirp"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.register_parameter("mode", ZERO, "0 zero, 1 step, 2 chirp", integer=True)
        self.register_parameter("amplitude", 1.0, "force amplitude [N]")
        self.register_parameter("step_time", 0.0, "time of the step [s]")
        self.register_parameter("chirp_f0", 0.1, "chirp start frequency [Hz]")
        self.register_parameter("chirp_f1", 2.0, "chirp end frequency [Hz]")
        self.register_parameter("chirp_duration", 10.0, "chirp duration [s]")

    def configure(self) -> None:
        if self.mode not in (ZERO, STEP, CHIRP):
            raise ValueError(f"OpenLoopController: mode must be 0, 1 or 2, got {self.mode}")

    def force(self, time: float) -> float:
        if self.mode == STEP:
            return self.amplitude if time >= self.step_time else 0.0
        if self.mode == CHIRP and 0.0 <= time < self.chirp_duration:
            sweep_rate = (self.chirp_f1 - self.chirp_f0) / self.chirp_duration  # Hz/s
            return self.amplitude * math.sin(2.0 * math.pi * (self.chirp_f0 * time + 0.5 * sweep_rate * time**2))
        return 0.0
