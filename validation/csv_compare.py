"""The tube of csv-compare, the Modelica Association's result comparison (MSL and MAP-LIB
regression tests, the FMI cross-check), written from its definition.

The tube rule
-------------
A reference curve is the polyline through its samples ``(x_k, y_k)`` (time ``x`` [s], values in
the signal's unit; two samples at one time are a jump). Around every point of it stands a
rectangle of half-width ``X`` and half-height ``Y``::

    X = max(tolerance_x * base_x, tube_x_min)      base_x = max x - min x
    Y = max(tolerance_y * base_y, tube_y_min)      base_y = max y - min y

(a curve without range uses ``|max|`` as its base, and a curve that is zero throughout
``1e-17``, as csv-compare does). The tube is the region the rectangle sweeps as its centre
runs along the polyline; its upper curve is the upper envelope of the swept rectangles, its
lower curve the lower envelope. A jump therefore opens the tube over ``[t_jump - X, t_jump + X]``
to the whole jump, a kink is rounded off by the rectangle's corners, and a constant segment
gets a band of exactly ``+- Y``.

A curve under test passes when each of its samples inside the tube's time span
``[x_0 - X, x_last + X]`` lies between the lower and upper curve at its own time; samples
outside that span are not judged (csv-compare does the same). The defaults are the MSL's:
``tolerance_x = tolerance_y = 2e-3`` and floors of ``2e-15`` (those of the FMI cross-check).

:func:`tube` builds the tube of one curve, :func:`compare` judges every signal of a result
against a reference result.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

#: The MSL's regression-test tolerances (relative to the ranges of time and of the signal).
DEFAULT_TOLERANCE_X = 2e-3
DEFAULT_TOLERANCE_Y = 2e-3
#: Absolute least half-width [s] and half-height; csv-compare's TubeXMin and TubeYMin as the FMI
#: cross-check sets them: they only keep a tube of a constant curve from having zero height.
DEFAULT_TUBE_X_MIN = 2e-15
DEFAULT_TUBE_Y_MIN = 2e-15
#: csv-compare's base of a curve that is zero throughout (its "rare special case").
ZERO_CURVE_BASE = 1e-17


def _base(values: np.ndarray) -> float:
    """Range of ``values``, else ``|max|``, else :data:`ZERO_CURVE_BASE`."""
    spread = float(values.max() - values.min())
    return spread or abs(float(values.max())) or ZERO_CURVE_BASE


@dataclass(frozen=True)
class CsvCompareTube:
    """The tube around one reference curve (see the module docstring).

    ``half_width`` [s] and ``half_height`` (the signal's unit) are the rectangle's ``X`` and ``Y``.
    """

    time: np.ndarray
    values: np.ndarray
    half_width: float
    half_height: float

    @property
    def span(self) -> tuple[float, float]:
        """The time span the tube judges: ``[x_0 - X, x_last + X]``."""
        return float(self.time[0]) - self.half_width, float(self.time[-1]) + self.half_width

    def bounds(self, times) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper tube curve at ``times`` [s]; NaN outside :attr:`span`."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        x0, x1 = self.time[:-1], self.time[1:]
        y0, y1 = self.values[:-1], self.values[1:]
        width = self.half_width
        lower = np.full(times.shape, np.inf)
        upper = np.full(times.shape, -np.inf)
        if len(self.time) == 1:  # a single point: one rectangle
            inside = np.abs(times - self.time[0]) <= width
            lower[inside], upper[inside] = self.values[0], self.values[0]
        else:
            # segments whose swept rectangles reach t: x1 >= t - X and x0 <= t + X (x increasing)
            first = np.searchsorted(x1, times - width, side="left")
            last = np.searchsorted(x0, times + width, side="right")
            for offset in range(int((last - first).max(initial=0))):
                segment = first + offset
                reaching = segment < last
                k = segment[reaching]
                low, high = _swept_segment(times[reaching], x0[k], y0[k], x1[k], y1[k], width)
                lower[reaching] = np.minimum(lower[reaching], low)
                upper[reaching] = np.maximum(upper[reaching], high)
        outside = ~np.isfinite(upper)
        lower, upper = lower - self.half_height, upper + self.half_height
        lower[outside] = upper[outside] = np.nan
        return lower, upper


def _swept_segment(t, x0, y0, x1, y1, width) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest centre height, at times ``t``, of a rectangle of half-width ``width``
    whose centre runs from ``(x0, y0)`` to ``(x1, y1)``: the centres within ``|x - t| <= width``
    of the segment, whose heights are linear in x (a vertical segment spans its whole jump)."""
    from_x, to_x = np.maximum(x0, t - width), np.minimum(x1, t + width)
    run = x1 - x0
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(run > 0, (y1 - y0) / np.where(run > 0, run, 1.0), 0.0)
    at_from = np.where(run > 0, y0 + slope * (from_x - x0), y0)
    at_to = np.where(run > 0, y0 + slope * (to_x - x0), y1)
    return np.minimum(at_from, at_to), np.maximum(at_from, at_to)


def tube(reference_t: Sequence[float], reference_y: Sequence[float], tolerance_x: float = DEFAULT_TOLERANCE_X,
         tolerance_y: float = DEFAULT_TOLERANCE_Y, tube_x_min: float = DEFAULT_TUBE_X_MIN,
         tube_y_min: float = DEFAULT_TUBE_Y_MIN) -> CsvCompareTube:
    """csv-compare's tube around the reference curve ``(reference_t, reference_y)``.

    Parameters
    ----------
    reference_t : array_like, shape (n,)
        Non-decreasing times [s]; a time given twice is a jump.
    reference_y : array_like, shape (n,)
        The reference signal.
    tolerance_x, tolerance_y : float
        Half-width and half-height relative to the ranges of time and of the signal, in [0, 1].
    tube_x_min, tube_y_min : float
        Least half-width [s] and half-height (the signal's unit), >= 0.

    Raises
    ------
    ValueError
        For arrays of different or zero length, decreasing or non-finite times, non-finite
        values, or a tolerance outside [0, 1] or negative floor.
    """
    time, values = np.asarray(reference_t, dtype=float), np.asarray(reference_y, dtype=float)
    if time.ndim != 1 or time.shape != values.shape or time.size == 0:
        raise ValueError(f"reference time {time.shape} and values {values.shape} must be equal, non-empty 1-D")
    if not (np.all(np.isfinite(time)) and np.all(np.isfinite(values))):
        raise ValueError("the reference curve holds non-finite times or values")
    if np.any(np.diff(time) < 0):
        raise ValueError(f"reference times decrease at t = {time[np.argmax(np.diff(time) < 0)]:.6g} s")
    if not (0 <= tolerance_x <= 1 and 0 <= tolerance_y <= 1 and tube_x_min >= 0 and tube_y_min >= 0):
        raise ValueError(f"tolerances ({tolerance_x}, {tolerance_y}) must lie in [0, 1] and floors "
                         f"({tube_x_min}, {tube_y_min}) be >= 0")
    return CsvCompareTube(time, values, max(tolerance_x * _base(time), tube_x_min),
                          max(tolerance_y * _base(values), tube_y_min))


@dataclass(frozen=True)
class SignalComparison:
    """One signal of a result against the tube of its reference.

    ``passed`` is None when the signal is missing from the result (``message`` says so);
    ``first_violation_time`` [s] is the first sample outside the tube, ``max_violation`` the
    largest distance outside it (the signal's unit), at ``max_violation_time`` [s].
    """

    signal: str
    passed: bool | None
    first_violation_time: float | None
    max_violation: float
    max_violation_time: float | None
    half_height: float
    half_width: float
    message: str


def compare_signal(signal: str, reference_t, reference_y, actual_t, actual_y, **tolerances) -> SignalComparison:
    """Judge one curve ``(actual_t, actual_y)`` against the tube of ``(reference_t, reference_y)``
    (``tolerances``: the keyword arguments of :func:`tube`)."""
    reference_tube = tube(reference_t, reference_y, **tolerances)
    times, values = np.asarray(actual_t, dtype=float), np.asarray(actual_y, dtype=float)
    if times.shape != values.shape:
        raise ValueError(f"{signal}: {times.shape} times but {values.shape} values")
    start, end = reference_tube.span
    judged = (times >= start) & (times <= end)
    if not judged.any():
        return SignalComparison(signal, False, None, np.inf, None, reference_tube.half_height,
                                reference_tube.half_width,
                                f"{signal}: no sample inside the reference's time span [{start:.6g}, {end:.6g}] s")
    times, values = times[judged], values[judged]
    lower, upper = reference_tube.bounds(times)
    violation = np.where(np.isfinite(values), np.maximum(values - upper, lower - values), np.inf)
    outside = violation > 0
    if not outside.any():
        return SignalComparison(signal, True, None, 0.0, None, reference_tube.half_height, reference_tube.half_width,
                                f"{signal} stays inside the tube (half-height {reference_tube.half_height:.3g})")
    first, worst = int(np.argmax(outside)), int(np.argmax(violation))
    return SignalComparison(
        signal, False, float(times[first]), float(violation[worst]), float(times[worst]),
        reference_tube.half_height, reference_tube.half_width,
        f"{signal} leaves the tube at t = {times[first]:.6g} s; worst {violation[worst]:.3g} outside at "
        f"t = {times[worst]:.6g} s (half-height {reference_tube.half_height:.3g}, "
        f"half-width {reference_tube.half_width:.3g} s)")


def compare(reference_t, reference: Mapping[str, Sequence[float]], actual_t, actual: Mapping[str, Sequence[float]],
            signals: Sequence[str] | None = None, **tolerances) -> list[SignalComparison]:
    """Judge each signal of ``actual`` (sampled at ``actual_t``) against ``reference`` (at
    ``reference_t``), as csv-compare does; ``signals`` defaults to every reference signal.

    A signal missing from ``actual`` gives ``passed=None``; ``tolerances`` are :func:`tube`'s
    keyword arguments. The comparisons come in the order of ``signals``.
    """
    results = []
    for signal in signals if signals is not None else list(reference):
        if signal not in reference:
            raise KeyError(f"{signal!r} is not a signal of the reference")
        if signal not in actual:
            results.append(SignalComparison(signal, None, None, np.inf, None, np.nan, np.nan,
                                            f"{signal} is missing from the result"))
            continue
        results.append(compare_signal(signal, reference_t, reference[signal], actual_t, actual[signal], **tolerances))
    return results
