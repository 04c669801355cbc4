"""Closed-loop performance metrics of one co-simulated run.

Every metric is in SI units and computed from the recorded samples (trapezoidal rule for the
integral); what each means is stated in :func:`closed_loop_metrics`.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

#: Metric names with their units, in the order the report shows them.
METRIC_UNITS = {"settling_time": "s", "overshoot": "%", "peak_force": "N", "force_integral": "N²·s",
                "final_error": "SI"}
#: Each metric's label and definition, the one source of what the report's tables and figures
#: call a metric and of the hover text and footnote that say what it means.
METRIC_LABELS = {"settling_time": "settling time", "overshoot": "overshoot", "peak_force": "peak |F_controller|",
                 "force_integral": "∫F_controller² dt", "final_error": "final error"}
METRIC_DEFINITIONS = {
    "settling_time": "when every state has entered its band (the closed_loop tolerance) for good; "
                     "never: still outside it at stop time",
    "overshoot": "of the cart when it is moved, else of θ1: its largest excursion past the set-point, as a "
                 "share of its initial offset",
    "peak_force": "the largest |F| the controller commands (its output: a disturbance added to the plant's "
                  "input is not the controller's doing and is shown as an event)",
    "force_integral": "∫ F_controller² dt over the run (trapezoidal rule): the control effort, without the "
                      "disturbance",
    "final_error": "the largest |state − set-point| at stop time, each state in its SI unit",
}
#: The controller's force as it commands it, and as the plant's input receives it (with the
#: disturbances added and the saturation applied).
CONTROLLER_FORCE_COLUMN = "controller.F"
APPLIED_FORCE_COLUMN = "plant.F"
#: Signals whose overshoot is measured, in order of preference: the cart when it is moved,
#: else the first link.
OVERSHOOT_SIGNALS = ("x", "theta1")


def controller_force(columns: Mapping[str, np.ndarray], length: int) -> np.ndarray:
    """The force the controller commands [N] (:data:`CONTROLLER_FORCE_COLUMN`), what the force
    metrics measure; zeros of ``length`` samples when there is no controller (an open plant)."""
    if CONTROLLER_FORCE_COLUMN in columns:
        return np.asarray(columns[CONTROLLER_FORCE_COLUMN], dtype=float)
    return np.zeros(length)


def disturbance_force(columns: Mapping[str, np.ndarray]) -> np.ndarray | None:
    """What reaches the plant's force input besides the controller's command [N]: applied minus
    commanded (a disturbance, or a saturation's cut); None unless both are recorded."""
    if CONTROLLER_FORCE_COLUMN not in columns or APPLIED_FORCE_COLUMN not in columns:
        return None
    return np.asarray(columns[APPLIED_FORCE_COLUMN], dtype=float) - np.asarray(columns[CONTROLLER_FORCE_COLUMN],
                                                                               dtype=float)


def settling_time(time: np.ndarray, errors: np.ndarray, tolerance: float) -> float | None:
    """First time after which every error stays within ``tolerance``; None if the last sample
    is outside (the run did not settle).

    Parameters
    ----------
    time : ndarray, shape (n,)
        s.
    errors : ndarray, shape (k, n)
        Deviation of each of k signals from its set-point.
    tolerance : float
        Band half-width, in the signals' units.
    """
    outside = np.any(np.abs(errors) > tolerance, axis=0)
    if outside[-1]:
        return None
    if not outside.any():
        return float(time[0])
    return float(time[np.flatnonzero(outside)[-1] + 1])


def overshoot(signal: np.ndarray, target: float) -> float | None:
    """Largest excursion past the set-point, opposite the initial offset, as a percentage of
    that offset; None when the signal starts at its set-point."""
    offset = signal[0] - target
    if offset == 0:
        return None
    beyond = -(signal - target) * np.sign(offset)
    return float(100.0 * max(0.0, beyond.max()) / abs(offset))


def closed_loop_metrics(time, states: Mapping[str, np.ndarray], set_point: Mapping[str, float], force,
                        tolerance: float) -> dict:
    """Settling time, overshoot, peak force, integral of the squared force, final error.

    Parameters
    ----------
    time : array_like, shape (n,)
        Sample times [s].
    states : mapping of str to array_like
        The plant's states (x [m], theta1, theta2 [rad], v [m/s], omega1, omega2 [rad/s]).
    set_point : mapping of str to float
        Target of each state.
    force : array_like, shape (n,)
        The force the controller commands [N] (:func:`controller_force`), not the plant's input:
        a disturbance added there would dominate the peak and the integral; samples without a
        value (NaN) are left out.
    tolerance : float
        Band half-width of the settling time (the closed_loop tolerance, SI units).

    Returns
    -------
    dict
        ``settling_time`` [s]: when every state has entered its band for good (None: never);
        ``overshoot`` [%]: of the cart if its set-point differs from its start by more than the
        tolerance, else of theta1 (``overshoot_signal`` names it; None without offset);
        ``peak_force`` [N]: max |F_controller|; ``force_integral`` [N²·s]: ∫ F_controller² dt;
        ``final_error`` [SI]: max over the states of |state - set-point| at the last sample.
    """
    time = np.asarray(time, dtype=float)
    names = [name for name in states if name in set_point]
    errors = np.array([np.asarray(states[name], dtype=float) - set_point[name] for name in names]
                      ).reshape(len(names), len(time))
    force = np.asarray(force, dtype=float)
    applied = np.isfinite(force)  # an input has no value at the last sample when it is modified
    primary = next((name for name in OVERSHOOT_SIGNALS if name in names
                    and abs(errors[names.index(name)][0]) > tolerance), None)
    if primary is None:
        primary = next((name for name in OVERSHOOT_SIGNALS if name in names), None)
    return {
        "settling_time": settling_time(time, errors, tolerance),
        "overshoot": None if primary is None else overshoot(np.asarray(states[primary], dtype=float),
                                                           set_point[primary]),
        "overshoot_signal": primary,
        "peak_force": float(np.abs(force[applied]).max(initial=0.0)),
        "force_integral": float(np.trapezoid(force[applied] ** 2, time[applied])),
        "final_error": float(np.abs(errors[:, -1]).max(initial=0.0)),
    }
