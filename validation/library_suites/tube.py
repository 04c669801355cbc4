"""The tube of the Modelica Association's csv-compare tool, for comparing with reference results.

csv-compare (its "rectangle" algorithm) puts a rectangle of half-width ``dx`` (time) and
half-height ``dy`` (value) around every point of the reference curve, joins the rectangles along
the reference's straight segments, and takes the upper and lower edges of that band as the tube.
The band is the reference polyline swept by the rectangle, so at time ``t``::

    upper(t) = max{ r(s) : |s - t| <= dx } + dy
    lower(t) = min{ r(s) : |s - t| <= dx } - dy

with ``r`` the reference linearly interpolated between its samples (at a jump, two samples at
one time, both values count). A result is in the tube when every one of its samples within the
tube's time span ``[t0 - dx, tN + dx]`` lies between lower and upper; csv-compare does not
extrapolate the tube, so samples outside that span are not judged.

Tube size (csv-compare's defaults, as the MSL regression tests use them): ``dx = 2e-3`` of the
reference's time range, ``dy = 2e-3`` of the signal's range; for a constant signal the range is
replaced by its magnitude ``|r|``. The absolute floors :data:`TUBE_X_MIN` and :data:`TUBE_Y_MIN`
keep the tube open around a signal that is identically zero.

This is the runner's own copy of the rule; it should merge with ``validation/csv_compare.py``
when that module lands (one tube for the suite).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: csv-compare's ToleranceX and ToleranceY: the tube's half-width and half-height relative to the
#: reference's time range and value range.
RELATIVE_TOLERANCE_X = 2e-3
RELATIVE_TOLERANCE_Y = 2e-3
#: Least half-width [s]: far below any sample interval of the MSL references (>= 1e-4 s), so it
#: only matters for a reference of zero duration.
TUBE_X_MIN = 1e-12
#: Least half-height [the signal's unit]: a signal whose reference is exactly zero (a sensor
#: reading nothing) is simulated as round-off of order 1e-15..1e-13 on O(1) models; 1e-10 passes
#: that and fails any real deviation.
TUBE_Y_MIN = 1e-10


class TubeVerdict(NamedTuple):
    """Whether a result lies in the reference's tube.

    ``first_violation_time`` is the time of the first sample outside (None when in the tube);
    ``worst_deviation`` is the largest distance of a sample outside the tube, in the signal's
    unit (0.0 when in the tube; inf for a NaN sample).
    """

    ok: bool
    first_violation_time: float | None
    worst_deviation: float


def tube_size(ref_t, ref_y) -> tuple[float, float]:
    """The tube's half-width ``dx`` [s] and half-height ``dy`` [the signal's unit] (module docstring)."""
    ref_t = np.asarray(ref_t, dtype=float)
    ref_y = np.asarray(ref_y, dtype=float)
    time_range = float(ref_t.max() - ref_t.min()) or abs(float(ref_t.max())) or 1.0
    value_range = float(ref_y.max() - ref_y.min()) or abs(float(ref_y.max()))
    return (max(RELATIVE_TOLERANCE_X * time_range, TUBE_X_MIN),
            max(RELATIVE_TOLERANCE_Y * value_range, TUBE_Y_MIN))


def tube_bounds(ref_t, ref_y, t) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper edge of the tube around the reference ``(ref_t, ref_y)`` at the times ``t``.

    ``ref_t`` must be non-decreasing (equal times mark a jump); ``t`` is any array of times within
    ``[ref_t[0] - dx, ref_t[-1] + dx]``.
    """
    ref_t = np.asarray(ref_t, dtype=float)
    ref_y = np.asarray(ref_y, dtype=float)
    t = np.asarray(t, dtype=float)
    dx, dy = tube_size(ref_t, ref_y)
    window_start = np.clip(t - dx, ref_t[0], ref_t[-1])
    window_end = np.clip(t + dx, ref_t[0], ref_t[-1])
    # the extremes of a polyline over a window: at the window's ends or at a sample inside it
    at_start, at_end = np.interp(window_start, ref_t, ref_y), np.interp(window_end, ref_t, ref_y)
    first_inside = np.searchsorted(ref_t, window_start, side="left")
    last_inside = np.searchsorted(ref_t, window_end, side="right") - 1
    inner_min, inner_max = _range_extremes(ref_y, first_inside, last_inside)
    lower = np.minimum(np.minimum(at_start, at_end), inner_min) - dy
    upper = np.maximum(np.maximum(at_start, at_end), inner_max) + dy
    return lower, upper


def signal_in_tube(ref_t, ref_y, t, y) -> TubeVerdict:
    """Is the result ``(t, y)`` inside csv-compare's tube around the reference ``(ref_t, ref_y)``?

    Parameters
    ----------
    ref_t, ref_y : array_like, shape (n,)
        The reference: non-decreasing times [s] (a repeated time is a jump) and values.
    t, y : array_like, shape (m,)
        The result's sample times [s] and values; samples outside the tube's time span are not
        judged (module docstring).
    """
    ref_t = np.asarray(ref_t, dtype=float)
    ref_y = np.asarray(ref_y, dtype=float)
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if ref_t.shape != ref_y.shape or ref_t.ndim != 1 or ref_t.size < 2:
        raise ValueError(f"reference times {ref_t.shape} and values {ref_y.shape} must be equal 1-D, >= 2 samples")
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"result times {t.shape} and values {y.shape} must be equal 1-D")
    if np.any(np.diff(ref_t) < 0):
        raise ValueError("reference times must be non-decreasing")
    dx, _ = tube_size(ref_t, ref_y)
    judged = (t >= ref_t[0] - dx) & (t <= ref_t[-1] + dx)
    t, y = t[judged], y[judged]
    lower, upper = tube_bounds(ref_t, ref_y, t)
    outside = np.where(np.isnan(y), np.inf, np.maximum(lower - y, y - upper))
    violating = np.flatnonzero(outside > 0)
    if violating.size == 0:
        return TubeVerdict(True, None, 0.0)
    return TubeVerdict(False, float(t[violating[0]]), float(outside[violating].max()))


def _range_extremes(values: np.ndarray, first: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of ``values[first[k]:last[k] + 1]`` for every k (+inf/-inf where empty), by a
    sparse table: O(n log n) once, then O(1) per query, so long results cost no Python loop."""
    minima, maxima = [values], [values]
    span = 1
    while 2 * span <= values.size:
        minima.append(np.minimum(minima[-1][:-span], minima[-1][span:]))
        maxima.append(np.maximum(maxima[-1][:-span], maxima[-1][span:]))
        span *= 2
    empty = last < first
    length = np.where(empty, 1, last - first + 1)
    level = np.floor(np.log2(length)).astype(int)
    start = np.where(empty, 0, first)
    end = np.where(empty, 0, last - (1 << level) + 1)
    low = np.empty(first.shape)
    high = np.empty(first.shape)
    for k in np.unique(level):  # one vectorised lookup per table level
        chosen = level == k
        low[chosen] = np.minimum(minima[k][start[chosen]], minima[k][end[chosen]])
        high[chosen] = np.maximum(maxima[k][start[chosen]], maxima[k][end[chosen]])
    low[empty], high[empty] = np.inf, -np.inf
    return low, high
