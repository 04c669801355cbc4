"""Closed-loop metrics (validation.metrics) against analytic responses, and the Parquet record
table (validation.record_table) against the records written into it."""
from __future__ import annotations

import numpy as np
import pytest

from validation.metrics import (METRIC_DEFINITIONS, METRIC_LABELS, METRIC_UNITS, closed_loop_metrics, controller_force,
                                disturbance_force, overshoot, settling_time)
from validation.record_table import BATCH_RECORDS, RecordTableWriter, read_record_table
from validation.records import CheckRecord, Verdict

#: Sample step of the analytic signals [s]: the metrics read samples, so the settling time is
#: exact to one step and the trapezoidal integral to O(step^2).
STEP = 1e-4


def test_overshoot_of_a_second_order_step_response():
    """x(t) = 1 - e^(-zeta w t) (cos wd t + zeta/sqrt(1-zeta^2) sin wd t) overshoots its set-point
    by exp(-pi zeta / sqrt(1 - zeta^2)) of the step (a textbook result)."""
    zeta, omega = 0.3, 2.0
    damped = omega * np.sqrt(1 - zeta ** 2)
    time = np.arange(0.0, 20.0, STEP)
    x = 1 - np.exp(-zeta * omega * time) * (np.cos(damped * time) + zeta / np.sqrt(1 - zeta ** 2)
                                             * np.sin(damped * time))
    expected = 100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2))
    # The peak is at t = pi / wd; sampling it at STEP misses it by O((w STEP)^2), far below 1e-6 %.
    assert overshoot(x, 1.0) == pytest.approx(expected, abs=1e-6)
    assert overshoot(np.full(5, 1.0), 1.0) is None  # no offset, nothing to overshoot


def test_settling_time_force_metrics_and_final_error_of_a_decay():
    """A state e^(-t) settles into a band of 1e-2 at t = ln 100; a force F = 3 e^(-t) has peak
    3 N and integral of F^2 = 9 (1 - e^(-2T)) / 2 N^2 s."""
    stop = 8.0
    time = np.arange(0.0, stop + STEP / 2, STEP)
    state = np.exp(-time)
    force = 3 * np.exp(-time)
    metrics = closed_loop_metrics(time, {"theta1": state, "x": np.zeros_like(time)}, {"theta1": 0.0, "x": 0.0},
                                  force, tolerance=1e-2)
    assert metrics["settling_time"] == pytest.approx(np.log(100), abs=STEP)
    assert metrics["peak_force"] == pytest.approx(3.0, rel=1e-12)
    # Trapezoidal error (STEP^2 / 12) * max|f''| * stop = 9e-8 * 4 / 12 * 8: below 1e-7.
    assert metrics["force_integral"] == pytest.approx(9 * (1 - np.exp(-2 * stop)) / 2, abs=1e-7)
    assert metrics["final_error"] == pytest.approx(np.exp(-stop), rel=1e-9)
    assert metrics["overshoot_signal"] == "theta1" and metrics["overshoot"] == 0.0
    # A last sample outside the band: it never settled. A NaN force sample (a modified input
    # at the last row) is left out rather than spoiling the force metrics.
    assert settling_time(time, np.array([1 - state]), 1e-2) is None
    force[-1] = np.nan
    assert np.isfinite(closed_loop_metrics(time, {"x": state}, {"x": 0.0}, force, 1e-2)["force_integral"])


def test_record_table_round_trip(tmp_path):
    records = [CheckRecord(name="trajectory", stage="fmu:trajectory", element=f"x{k}", expected="inside tube",
                           measured=k * 1e-9 if k % 3 else None,
                           tolerance={"rel": 1e-6, "abs_floor": 1e-6, "half_height": 2e-6} if k % 2 else 1e-3,
                           verdict=Verdict.FAIL if k % 5 == 0 else Verdict.PASS, message=f"message {k}",
                           scenario="sweep/m2=1", fmu_check=k % 7 != 0, extra={"fmu": "a.fmu", "k": [k, k + 1]})
               for k in range(BATCH_RECORDS + 17)]  # more than one batch
    path = tmp_path / "records.parquet"
    writer = RecordTableWriter(path)
    for record in records:
        writer.add(record.to_json())
    writer.close()
    assert [CheckRecord.from_json(r) for r in read_record_table(path)] == records
    assert [p.name for p in tmp_path.iterdir()] == ["records.parquet"]  # no partial file left


def test_the_force_metrics_measure_the_controllers_command_not_the_disturbance():
    """A 0.5 N·s impulse in one 1 ms step adds 500 N to the plant's input: the controller's
    force, which the metrics measure, stays the commanded one; the disturbance is their difference."""
    time = np.arange(0.0, 1.001, 0.001)
    commanded = 2.0 * np.sin(np.pi * time)
    applied = commanded.copy()
    applied[100] += 500.0
    columns = {"time": time, "controller.F": commanded, "plant.F": applied}
    force = controller_force(columns, len(time))
    np.testing.assert_array_equal(force, commanded)
    disturbance = disturbance_force(columns)
    assert np.flatnonzero(disturbance).tolist() == [100] and disturbance[100] == pytest.approx(500.0)
    metrics = closed_loop_metrics(time, {"theta1": np.zeros_like(time)}, {"theta1": 0.0}, force, 1e-3)
    assert metrics["peak_force"] == pytest.approx(2.0, rel=1e-6)  # max of 2 sin(pi t) on [0, 1]
    assert metrics["force_integral"] == pytest.approx(2.0, rel=1e-5)  # ∫ 4 sin²(pi t) dt = 2
    assert disturbance_force({"plant.F": applied}) is None
    np.testing.assert_array_equal(controller_force({"plant.F": applied}, 3), np.zeros(3))  # no controller


def test_every_metric_has_a_label_and_a_definition():
    assert set(METRIC_LABELS) == set(METRIC_DEFINITIONS) == set(METRIC_UNITS)
    assert "F_controller" in METRIC_LABELS["peak_force"] and "disturbance" in METRIC_DEFINITIONS["peak_force"]
