"""An LQR gain for state_feedback.py's parameters, designed on a plant FMU's linearisation.

    python examples/own_controller/design_gain.py build/fmus/fmi2/InvertedDoublePendulum.fmu

prints the gain as ``--set`` options for ``dipc simulate`` and as a campaign ``parameters``
table. Weights: Q = diag(STATE_WEIGHTS) (1/SI unit^2), R = FORCE_WEIGHT (1/N^2).
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.linalg import solve_continuous_are

from fmu.linearise import linearise

STATES = ("x", "theta1", "theta2", "v", "omega1", "omega2")
STATE_WEIGHTS = (10.0, 100.0, 100.0, 1.0, 1.0, 1.0)
FORCE_WEIGHT = 0.1


def lqr_gain(plant_fmu: str) -> dict[str, float]:
    """``{"k_x": ..., ..., "k_omega2": ...}``: K = R^-1 b' P with P from the Riccati equation
    of the plant's linearisation about its zero state (N per SI unit)."""
    linearisation = linearise(plant_fmu)
    order = [list(linearisation.state_names).index(name) for name in STATES]
    a = np.asarray(linearisation.A)[np.ix_(order, order)]
    b = np.asarray(linearisation.B)[order][:, [list(linearisation.input_names).index("F")]]
    p = solve_continuous_are(a, b, np.diag(STATE_WEIGHTS), np.array([[FORCE_WEIGHT]]))
    gain = (b.T @ p / FORCE_WEIGHT).ravel()
    return {f"k_{state}": float(value) for state, value in zip(STATES, gain)}


if __name__ == "__main__":
    gain = lqr_gain(sys.argv[1])
    print(" ".join(f"--set controller.{name}={value!r}" for name, value in gain.items()))
    print("parameters = { " + ", ".join(f"{name} = {value!r}" for name, value in gain.items()) + " }")
