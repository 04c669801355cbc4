"""Gantry controller FMU: moves the cart to ``x_ref`` with little residual sway.

The same LQR design as :mod:`lqr`, on the linearisation of the gantry (hanging) configuration,
with weights that favour damping the sway over speed of the cart.
"""
from __future__ import annotations

if __package__:  # imported as part of cosim (documentation, tests)
    from .lqr import LqrController
else:  # inside the FMU: resources/ holds the modules top-level
    from lqr import LqrController

#: Q diagonal and R for a crane: the cart error dominates, the angles are damped through their
#: rates; a larger force weight keeps the motion gentle (less sway excited).
GANTRY_STATE_WEIGHTS = (10.0, 10.0, 10.0, 1.0, 10.0, 10.0)
GANTRY_FORCE_WEIGHT = 1.0


class GantryController(LqrController):
    """LQR on the gantry linearisation: cart to set-point with damped sway."""

    description = "Cart to set-point with little residual sway (gantry crane LQR)"
    state_weight_defaults = GANTRY_STATE_WEIGHTS
    force_weight_default = GANTRY_FORCE_WEIGHT
