"""The tests' own design model of the upright plant and its LQR gain, independent of the
controller FMUs (which compute theirs inside the FMU)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fmu.linearise import linearise
from validation import truth

#: The weights LqrController documents as its defaults: Q diagonal in the state order, and R.
LQR_DEFAULT_STATE_WEIGHTS = (10.0, 100.0, 100.0, 1.0, 1.0, 1.0)
LQR_DEFAULT_FORCE_WEIGHT = 0.1


def force_model(plant_fmu: Path, parameters: dict[str, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A (6x6) and the force column b (6x1) of the plant FMU's linearisation at the zero state,
    in :data:`validation.truth.STATE_NAMES` order."""
    linearisation = linearise(plant_fmu, parameters)
    order = [linearisation.state_names.index(s) for s in truth.STATE_NAMES]
    return (linearisation.A[np.ix_(order, order)],
            linearisation.B[order][:, [linearisation.input_names.index("F")]])


def lqr_gain(a: np.ndarray, b: np.ndarray, state_weights=LQR_DEFAULT_STATE_WEIGHTS,
             force_weight: float = LQR_DEFAULT_FORCE_WEIGHT) -> np.ndarray:
    """K (1x6) minimising the integral of s'Qs + R F².

    Designed independently of the controllers' scipy ``solve_continuous_are`` (QZ on the extended
    pencil): P = Y X^-1 from the eigenvectors [X; Y] of the Hamiltonian matrix
    [[A, -b R^-1 b'], [-Q, -A']] that belong to its eigenvalues in the left half-plane.
    """
    q, r = np.diag(np.asarray(state_weights, dtype=float)), np.array([[float(force_weight)]])
    n = a.shape[0]
    hamiltonian = np.block([[a, -b @ np.linalg.solve(r, b.T)], [-q, -a.T]])
    eigenvalues, vectors = np.linalg.eig(hamiltonian)
    stable = vectors[:, eigenvalues.real < 0]
    if stable.shape[1] != n:
        raise ValueError(f"the Hamiltonian has {stable.shape[1]} stable eigenvalues; expected {n}")
    riccati = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    return np.linalg.solve(r, b.T @ (riccati + riccati.T) / 2)
