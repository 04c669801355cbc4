"""Tolerance tubes: is a simulated signal close enough to its reference?

The rule follows csv-compare (the comparison tool of the Modelica Association's regression tests)
and the FMI cross-check, reduced to what a model-against-truth comparison needs.

The tube rule
-------------
For a reference signal ``r(t_k)`` sampled at times ``t_k`` [s] and a :class:`TubeTolerance`
``(rel, abs_floor, time_window, nominal)``:

1. **Half-height** (one number per signal)::

       h = max(rel * (max r - min r), abs_floor * nominal)

   ``nominal`` defaults to ``max(1, max |r|)``. The ``rel`` term scales with the signal's range,
   so a large swing tolerates a proportionally larger error; the ``abs_floor`` term keeps the
   tube open for a signal that hardly moves (a position that stays at 0 would otherwise get a
   tube of zero height and fail on round-off).
2. **Time tolerance**: around each sample, the tube spans the reference's extremes within
   ``|t - t_k| <= time_window``::

       lower_k = min{r(t_j) : |t_j - t_k| <= time_window} - h
       upper_k = max{r(t_j) : |t_j - t_k| <= time_window} + h

   so a signal that is right but slightly early or late passes (csv-compare's tube in time).
   With ``time_window = 0`` the tube is simply ``r -+ h``.
3. The signal **passes** when ``lower_k <= y(t_k) <= upper_k`` at every sample. The record states
   the largest deviation ``max |y - r|`` and, on failure, the first time the signal leaves the
   tube and the largest violation (distance outside the tube).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from validation.records import CheckRecord, Verdict


@dataclass(frozen=True)
class TubeTolerance:
    """Tube parameters of one signal (see the module docstring for the rule).

    Parameters
    ----------
    rel : float
        Half-height relative to the reference's range ``max r - min r`` [1].
    abs_floor : float
        Least half-height, relative to ``nominal`` [1].
    time_window : float
        Time tolerance [s]: the tube spans the reference's min and max within this window.
    nominal : float or None
        Magnitude ``abs_floor`` refers to, in the signal's unit; None means ``max(1, max |r|)``.
    """

    rel: float
    abs_floor: float
    time_window: float = 0.0
    nominal: float | None = None

    def __post_init__(self) -> None:
        problems = [f"{name} = {getattr(self, name)!r} must be >= 0"
                    for name in ("rel", "abs_floor", "time_window")
                    if not getattr(self, name) >= 0]
        if self.nominal is not None and not self.nominal > 0:
            problems.append(f"nominal = {self.nominal!r} must be > 0")
        if problems:
            raise ValueError("TubeTolerance: " + "; ".join(problems))


@dataclass(frozen=True)
class Tube:
    """A reference signal and its tube, sampled at ``time``; arrays of shape (n,)."""

    time: np.ndarray
    reference: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    half_height: float


@dataclass(frozen=True)
class TubeComparison:
    """Verdict of one signal against its tube, with the arrays to plot it.

    ``measured`` is None when the signal is missing (the record is then an ERROR).
    """

    record: CheckRecord
    tube: Tube
    measured: np.ndarray | None


def _window_extremes(time: np.ndarray, values: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """Running min and max of ``values`` over ``|t - t_k| <= window`` (any increasing grid)."""
    if window == 0:
        return values.copy(), values.copy()
    first = np.searchsorted(time, time - window, side="left")
    last = np.searchsorted(time, time + window, side="right")
    lowest = np.array([values[i:j].min() for i, j in zip(first, last)])
    highest = np.array([values[i:j].max() for i, j in zip(first, last)])
    return lowest, highest


def make_tube(time, reference, tolerance: TubeTolerance) -> Tube:
    """Build the tube around ``reference``.

    Parameters
    ----------
    time : array_like, shape (n,)
        Increasing sample times [s].
    reference : array_like, shape (n,)
        Reference signal, in its own unit.
    tolerance : TubeTolerance
        Tube parameters.

    Returns
    -------
    Tube
        Reference, lower and upper bounds at ``time`` and the half-height (the signal's unit).
    """
    time = np.asarray(time, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if time.shape != reference.shape or time.ndim != 1 or time.size == 0:
        raise ValueError(f"time {time.shape} and reference {reference.shape} must be equal, non-empty 1-D")
    nominal = tolerance.nominal if tolerance.nominal is not None else max(1.0, float(np.abs(reference).max()))
    half_height = max(tolerance.rel * float(np.ptp(reference)), tolerance.abs_floor * nominal)
    lowest, highest = _window_extremes(time, reference, tolerance.time_window)
    return Tube(time, reference, lowest - half_height, highest + half_height, half_height)


def compare_to_tube(signal: str, time, reference, measured, tolerance: TubeTolerance, *,
                    unit: str = "", name: str = "trajectory", stage: str = "fmu:trajectory",
                    scenario: str = "") -> TubeComparison:
    """Compare one signal with the tube around its reference.

    Parameters
    ----------
    signal : str
        Signal name, the record's ``element`` (e.g. ``"theta1"``).
    time : array_like, shape (n,)
        Increasing sample times [s], shared by reference and measurement.
    reference : array_like, shape (n,)
        The independent truth.
    measured : array_like of shape (n,), or None
        The signal under test; None when it is missing, which gives an ERROR record.
    tolerance : TubeTolerance
        Tube parameters.
    unit : str
        Unit of the signal for messages (``"rad"``, ``"m/s"``).
    name, stage, scenario : str
        Passed to the :class:`~validation.records.CheckRecord`.

    Returns
    -------
    TubeComparison
        The record (``measured`` = max deviation ``|y - r|``; ``tolerance`` = the tolerance with
        its half-height; on failure ``extra`` holds ``first_violation_time`` [s] and
        ``max_violation``) and the arrays for plotting.
    """
    tube = make_tube(time, reference, tolerance)
    rule = {**asdict(tolerance), "half_height": tube.half_height}
    suffix = f" {unit}" if unit else ""

    def record(verdict: Verdict, deviation, message: str, **extra) -> CheckRecord:
        return CheckRecord(name=name, stage=stage, element=signal, expected="inside tube",
                           measured=deviation, tolerance=rule, verdict=verdict, message=message,
                           scenario=scenario, extra=extra)

    if measured is None:
        return TubeComparison(record(Verdict.ERROR, None, f"{signal} is missing from the result"), tube, None)
    values = np.asarray(measured, dtype=float)
    if values.shape != tube.reference.shape:
        return TubeComparison(record(Verdict.ERROR, None,
                                     f"{signal} has {values.shape} samples, the reference {tube.reference.shape}"),
                              tube, None)
    if not np.all(np.isfinite(values)):
        first = float(tube.time[np.argmax(~np.isfinite(values))])
        return TubeComparison(record(Verdict.FAIL, None, f"{signal} is not finite from t = {first:.4g} s",
                                     first_violation_time=first), tube, values)
    deviation = float(np.abs(values - tube.reference).max())
    violation = np.maximum(values - tube.upper, tube.lower - values)
    if np.all(violation <= 0):
        return TubeComparison(record(Verdict.PASS, deviation,
                                     f"{signal} stays inside the tube (max deviation {deviation:.3g}{suffix}, "
                                     f"half-height {tube.half_height:.3g}{suffix})"), tube, values)
    first = float(tube.time[np.argmax(violation > 0)])
    worst = int(np.argmax(violation))
    return TubeComparison(record(
        Verdict.FAIL, deviation,
        f"{signal} leaves the tube at t = {first:.4g} s by {violation[np.argmax(violation > 0)]:.2g}{suffix}; "
        f"worst {violation[worst]:.2g}{suffix} outside at t = {tube.time[worst]:.4g} s "
        f"(half-height {tube.half_height:.2g}{suffix})",
        first_violation_time=first, max_violation=float(violation[worst])), tube, values)
