"""Tolerance tubes (validation.tubes) on signals whose distance from the reference is known by
construction, so every expected verdict and violation time follows from the documented rule."""
import numpy as np
import pytest

from validation.records import Verdict
from validation.tubes import TubeTolerance, compare_to_tube, make_tube

TIME = np.round(np.linspace(0.0, 3.0, 301), 12)  # 0.01 s grid [s]
REFERENCE = 2.0 * np.sin(2.0 * TIME)  # range 4, max |r| 2
TOLERANCE = TubeTolerance(rel=1e-3, abs_floor=1e-6)  # half-height 1e-3 * 4 = 4e-3


def half_height(reference, **tolerance):
    return make_tube(TIME, reference, TubeTolerance(**tolerance)).half_height


def test_half_height_is_the_larger_of_range_and_floor_terms():
    # range term: 1e-3 * 4; max |r| on the grid is 2 to 1e-4 relative
    assert half_height(REFERENCE, rel=1e-3, abs_floor=1e-6) == pytest.approx(4e-3, rel=1e-4)
    # floor term: abs_floor * max(1, max |r|) = 0.01 * 2
    assert half_height(REFERENCE, rel=1e-3, abs_floor=1e-2) == pytest.approx(2e-2, rel=1e-4)
    # an explicit nominal replaces max(1, max |r|)
    assert half_height(REFERENCE, rel=0, abs_floor=1e-2, nominal=10.0) == pytest.approx(0.1)
    # a small signal: the nominal is floored at 1
    assert half_height(1e-3 * REFERENCE, rel=0, abs_floor=1e-2) == pytest.approx(1e-2)


def test_signal_inside_the_tube_passes_and_reports_its_deviation():
    comparison = compare_to_tube("theta1", TIME, REFERENCE, REFERENCE + 2e-3 * np.cos(TIME), TOLERANCE, unit="rad")
    record = comparison.record
    assert record.verdict is Verdict.PASS
    assert record.element == "theta1" and record.stage == "fmu:trajectory"
    assert record.measured == pytest.approx(2e-3, rel=1e-12)  # max |cos| = 1 at t = 0
    assert record.tolerance["half_height"] == pytest.approx(4e-3, rel=1e-4)
    np.testing.assert_allclose(comparison.tube.upper - comparison.tube.reference, record.tolerance["half_height"])
    np.testing.assert_allclose(comparison.tube.reference - comparison.tube.lower, record.tolerance["half_height"])


def test_bump_outside_the_tube_fails_at_its_first_sample():
    bump = np.where((TIME >= 1.23) & (TIME <= 1.5), 0.05, 0.0)  # 0.05 rad, far above 4e-3
    record = compare_to_tube("theta1", TIME, REFERENCE, REFERENCE + bump, TOLERANCE, unit="rad",
                             scenario="bumpy").record
    assert record.verdict is Verdict.FAIL
    assert record.scenario == "bumpy"
    assert record.extra["first_violation_time"] == pytest.approx(1.23)
    half_height = record.tolerance["half_height"]
    assert record.extra["max_violation"] == pytest.approx(0.05 - half_height, rel=1e-9)
    assert record.message.startswith("theta1 leaves the tube at t = 1.23 s by 0.046 rad")


def test_near_zero_signal_passes_thanks_to_the_floor():
    """A signal that should be 0 (zm1, or x of an unforced symmetric motion) and carries round-off."""
    reference = np.zeros_like(TIME)
    measured = 1e-12 * np.sin(37 * TIME)
    assert compare_to_tube("zm1", TIME, reference, measured, TubeTolerance(rel=1e-6, abs_floor=1e-9)).record.verdict \
        is Verdict.PASS
    # without the floor the tube has zero height and round-off fails it: the floor is what saves it
    assert compare_to_tube("zm1", TIME, reference, measured, TubeTolerance(rel=1e-6, abs_floor=0.0)).record.verdict \
        is Verdict.FAIL


def test_time_window_tolerates_a_small_shift_only():
    """A smooth step 20 ms late: outside a tube without time tolerance, inside one with 30 ms."""
    reference = np.tanh((TIME - 1.0) / 0.1)
    late = np.tanh((TIME - 1.02) / 0.1)
    tight = TubeTolerance(rel=1e-6, abs_floor=1e-6)
    assert compare_to_tube("x", TIME, reference, late, tight).record.verdict is Verdict.FAIL
    assert compare_to_tube("x", TIME, reference, late, TubeTolerance(rel=1e-6, abs_floor=1e-6, time_window=0.03)) \
        .record.verdict is Verdict.PASS
    assert compare_to_tube("x", TIME, reference, np.tanh((TIME - 1.05) / 0.1),
                           TubeTolerance(rel=1e-6, abs_floor=1e-6, time_window=0.03)).record.verdict is Verdict.FAIL


def test_time_window_tube_spans_the_reference_extremes_in_the_window():
    tube = make_tube(TIME, REFERENCE, TubeTolerance(rel=0, abs_floor=1e-3, time_window=0.05))
    k = 100  # t = 1 s; window [0.95, 1.05] s holds samples 95..105
    assert tube.upper[k] == pytest.approx(REFERENCE[95:106].max() + tube.half_height)
    assert tube.lower[k] == pytest.approx(REFERENCE[95:106].min() - tube.half_height)
    assert tube.lower[0] == pytest.approx(REFERENCE[0:6].min() - tube.half_height)  # clipped at the start


def test_missing_signal_is_an_error_not_a_pass():
    comparison = compare_to_tube("totalEnergy", TIME, REFERENCE, None, TOLERANCE, unit="J")
    assert comparison.record.verdict is Verdict.ERROR
    assert comparison.record.measured is None and comparison.measured is None
    assert "totalEnergy is missing" in comparison.record.message
    assert comparison.tube.reference is not None  # the reference can still be plotted


def test_wrong_length_and_non_finite_signals_do_not_pass():
    assert compare_to_tube("x", TIME, REFERENCE, REFERENCE[:-1], TOLERANCE).record.verdict is Verdict.ERROR
    blown_up = np.where(TIME >= 2.0, np.nan, REFERENCE)
    record = compare_to_tube("x", TIME, REFERENCE, blown_up, TOLERANCE).record
    assert record.verdict is Verdict.FAIL and "not finite from t = 2 s" in record.message


def test_negative_tolerances_are_rejected_all_at_once():
    with pytest.raises(ValueError, match="rel = -1.*abs_floor = -2"):
        TubeTolerance(rel=-1, abs_floor=-2)
