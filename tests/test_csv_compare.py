"""csv-compare's tube against its definition: the region a rectangle of half-width X and
half-height Y sweeps as its centre runs along the reference polyline.

The independent truth here is brute force: the polyline sampled at many centres, each centre's
rectangle taken as it is. With ``CENTRES_PER_SEGMENT`` centres per segment the brute-force
envelope is low by at most |slope| * (segment length / CENTRES_PER_SEGMENT); the curves below
rise by at most 2 per segment (2 in 1 s, 2 in 0.5 s), so 2 * 2 / 4000 = 1e-3 bounds that error.
"""
import numpy as np
import pytest

from validation.csv_compare import compare, compare_signal, tube

CENTRES_PER_SEGMENT = 4001
BRUTE_FORCE_ERROR = 2 * 2.0 / (CENTRES_PER_SEGMENT - 1)  # a rise of 2 per segment, a factor 2 of margin


def brute_force_bounds(x, y, half_width, half_height, times):
    """The envelopes of the rectangles around densely sampled centres of the polyline."""
    centres_x = np.concatenate([np.linspace(x[k], x[k + 1], CENTRES_PER_SEGMENT) for k in range(len(x) - 1)])
    centres_y = np.concatenate([np.linspace(y[k], y[k + 1], CENTRES_PER_SEGMENT) for k in range(len(x) - 1)])
    lower, upper = [], []
    for t in times:
        near = np.abs(centres_x - t) <= half_width
        lower.append(centres_y[near].min() - half_height)
        upper.append(centres_y[near].max() + half_height)
    return np.array(lower), np.array(upper)


# time 0..4 s: constant 0 on [0, 1], a jump to 1 at t = 1, constant 1 to a kink at t = 2, rising
# with slope 2 to 3 at t = 3, falling to 1 at t = 3.5, constant 1 to t = 4: time range 4 s and
# value range 3, so X = 8e-3 s and Y = 6e-3
JUMP_KINK_CONSTANT = (np.array([0.0, 1.0, 1.0, 2.0, 3.0, 3.5, 4.0]), np.array([0.0, 0.0, 1.0, 1.0, 3.0, 1.0, 1.0]))


def test_the_tube_size_is_relative_to_the_ranges_of_time_and_signal():
    x, y = JUMP_KINK_CONSTANT
    built = tube(x, y)
    assert built.half_width == pytest.approx(2e-3 * 4.0, rel=1e-12)
    assert built.half_height == pytest.approx(2e-3 * 3.0, rel=1e-12)
    # a constant curve: csv-compare's base is |max|; zero throughout: the floor TubeYMin
    assert tube(x, np.full(7, 5.0)).half_height == pytest.approx(2e-3 * 5.0, rel=1e-12)
    assert tube(x, np.zeros(7)).half_height == 2e-15


def test_bounds_match_the_swept_rectangles_near_a_jump_a_kink_and_a_constant_segment():
    x, y = JUMP_KINK_CONSTANT
    built = tube(x, y)
    times = np.concatenate([np.linspace(0.5, 1.5, 401), np.linspace(1.9, 2.1, 201), np.linspace(2.9, 4.0, 301)])
    lower, upper = built.bounds(times)
    want_lower, want_upper = brute_force_bounds(x, y, built.half_width, built.half_height, times)
    np.testing.assert_allclose(lower, want_lower, atol=BRUTE_FORCE_ERROR, rtol=0)
    np.testing.assert_allclose(upper, want_upper, atol=BRUTE_FORCE_ERROR, rtol=0)


def test_bounds_by_hand_at_the_jump_kink_and_constant_segment():
    x, y = JUMP_KINK_CONSTANT
    built = tube(x, y)
    X, Y = built.half_width, built.half_height
    lower, upper = built.bounds([1 - X / 2, 1 - 2 * X, 2 + X / 2, 2 + 2 * X, 3.75])
    # within X before the jump the tube already spans the whole jump
    assert (lower[0], upper[0]) == pytest.approx((0 - Y, 1 + Y), abs=1e-15)
    # beyond X before it, only the constant 0 counts
    assert (lower[1], upper[1]) == pytest.approx((-Y, Y), abs=1e-15)
    # just after the kink at (2, 1): the lower curve still holds the flat part's 1 - Y (the
    # rectangle at the kink), the upper is the rising line reached X later: 1 + 2 (X/2 + X) + Y
    assert lower[2] == pytest.approx(1 - Y, abs=1e-12)
    assert upper[2] == pytest.approx(1 + 2 * (X / 2 + X) + Y, abs=1e-12)
    assert lower[3] == pytest.approx(1 + 2 * (2 * X - X) - Y, abs=1e-12)
    # constant segment: exactly +- Y
    assert (lower[4], upper[4]) == pytest.approx((1 - Y, 1 + Y), abs=1e-15)


def test_a_sample_past_the_span_is_not_judged_and_nan_fails_where_it_stands():
    t = np.linspace(0, 1, 11)
    assert compare_signal("y", t, t, np.append(t, 5.0), np.append(t, 99.0)).passed  # t = 5 is past the tube
    with_nan = t.copy()
    with_nan[3] = np.nan
    verdict = compare_signal("y", t, t, t, with_nan)
    assert not verdict.passed and verdict.first_violation_time == pytest.approx(0.3)
    assert verdict.max_violation == np.inf


def test_outside_the_span_nothing_is_judged():
    x, y = JUMP_KINK_CONSTANT
    built = tube(x, y)
    lower, upper = built.bounds([-1.0, 4.0 + 2 * built.half_width])
    assert np.isnan(lower).all() and np.isnan(upper).all()


def test_a_curve_late_by_less_than_the_half_width_passes_a_later_one_fails_at_the_jump():
    x, y = JUMP_KINK_CONSTANT
    X = tube(x, y).half_width
    times = np.linspace(0, 4, 4001)
    for delay, passes in ((0.5 * X, True), (3 * X, False)):
        late = np.interp(times - delay, x, y)  # the reference delayed (np.interp takes the jump at t = 1)
        result = compare_signal("y", x, y, times, late)
        assert result.passed is passes, result.message
    # the late curve first leaves the tube where it still holds 0 after the jump, beyond X
    assert result.first_violation_time == pytest.approx(1 + X, abs=1.5e-3)


def test_an_offset_larger_than_the_half_height_fails_on_the_constant_segment():
    x, y = JUMP_KINK_CONSTANT
    Y = tube(x, y).half_height
    times = np.array([0.2, 0.4, 3.6, 3.8])
    inside = compare_signal("y", x, y, times, np.interp(times, x, y) + 0.9 * Y)
    outside = compare_signal("y", x, y, times, np.interp(times, x, y) + np.array([0, 0, 1.1 * Y, 0]))
    assert inside.passed and not outside.passed
    assert outside.first_violation_time == 3.6
    assert outside.max_violation == pytest.approx(0.1 * Y, rel=1e-9)


def test_compare_reports_each_signal_and_a_missing_one():
    x, y = JUMP_KINK_CONSTANT
    results = compare(x, {"a": y, "b": 2 * y}, x, {"a": y})
    assert [(r.signal, r.passed) for r in results] == [("a", True), ("b", None)]
    assert "b is missing" in results[1].message
    with pytest.raises(KeyError, match="'c' is not a signal of the reference"):
        compare(x, {"a": y}, x, {"a": y}, signals=["c"])


def test_unusable_reference_curves_are_refused():
    with pytest.raises(ValueError, match="times decrease at t = 2"):
        tube([0, 2, 1], [0, 0, 0])
    with pytest.raises(ValueError, match="non-empty"):
        tube([], [])
