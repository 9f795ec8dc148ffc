"""The F/T-sensor comparison: a measured base force record against the planned profile."""

import numpy as np
import pytest

from peakforce_ros.errors import InvalidRequestError
from peakforce_ros.robot.sensor_check import compare_sensor_wrench


def planned_profile():
    t = np.linspace(0.0, 2.0, 201)
    force = np.column_stack([np.sin(np.pi * t), 0.5 * np.sin(2 * np.pi * t), np.zeros_like(t)])
    return t, force


def test_a_delayed_noisy_record_is_aligned_and_compared():
    t, force = planned_profile()
    delay = 0.0374
    measured_t = np.arange(-0.1, 2.5, 0.001)
    rng = np.random.default_rng(1)
    local = measured_t - delay
    measured = np.column_stack([np.interp(local, t, force[:, i], left=0.0, right=0.0) for i in range(3)])
    measured = measured + 0.002 * rng.standard_normal(measured.shape)
    result = compare_sensor_wrench(t, force, measured_t, measured)
    assert result.shift == pytest.approx(delay, abs=2e-4)
    assert result.planned_peak_force == pytest.approx(np.linalg.norm(force, axis=1).max())
    assert result.relative_peak_error < 0.01
    assert result.rms_error == pytest.approx(0.002 * np.sqrt(3), rel=0.1)
    assert result.peak_error < 0.002 * 6
    assert result.coverage == pytest.approx(1.0, abs=2e-3)
    assert result.samples == pytest.approx(2001, abs=2)


def test_a_stronger_motion_shows_as_peak_and_rms_error():
    t, force = planned_profile()
    result = compare_sensor_wrench(t, force, t, 1.2 * force)
    assert result.shift == pytest.approx(0.0, abs=1e-4)
    assert result.relative_peak_error == pytest.approx(0.2, rel=1e-3)
    assert result.peak_error == pytest.approx(0.2 * np.linalg.norm(force, axis=1).max(), rel=1e-2)
    assert result.relative_rms_error > 0.05


def test_bias_is_removed_before_comparing():
    t, force = planned_profile()
    result = compare_sensor_wrench(t, force, t, force + [0.3, 0.0, -0.1], bias=(0.3, 0.0, -0.1))
    assert result.rms_error < 1e-12


@pytest.mark.parametrize("measured_t, measured_force, match", [
    (np.array([5.0, 6.0]), np.zeros((2, 3)), "no sensor sample"),
    (np.array([0.0, 1.0, 2.0]), np.zeros((2, 3)), "3 sensor stamps but 2 forces"),
    (np.array([0.0, 1.0]), np.array([[0.0, np.nan, 0.0], [0.0, 0.0, 0.0]]), "not all finite"),
])
def test_bad_records_are_refused_by_name(measured_t, measured_force, match):
    t, force = planned_profile()
    with pytest.raises(InvalidRequestError, match=match):
        compare_sensor_wrench(t, force, measured_t, measured_force)


def test_samples_lost_in_the_middle_lower_the_coverage():
    t, force = planned_profile()
    measured_t = np.arange(0.0, 2.0005, 0.001)
    lost = (measured_t > 0.5) & (measured_t < 0.5 + 0.0035)  # 3 samples lost: a gap of 4 periods, accepted
    kept = measured_t[~lost]
    measured = np.column_stack([np.interp(kept, t, force[:, i]) for i in range(3)])
    result = compare_sensor_wrench(t, force, kept, measured, max_shift=0.0)
    assert result.samples == 2001 - 3
    assert result.coverage == pytest.approx((2001 - 3) * 0.001 / 2.0, abs=1e-9)


def test_a_record_with_a_gap_is_refused_naming_the_gap_and_where():
    t, force = planned_profile()
    measured_t = np.arange(0.0, 2.0005, 0.001)
    kept = measured_t[(measured_t < 0.8) | (measured_t > 1.1)]  # the peak region of |F| lost: 0.3 s
    measured = np.column_stack([np.interp(kept, t, force[:, i]) for i in range(3)])
    with pytest.raises(InvalidRequestError, match=r"gap of 30\d\.\d ms .* from 0\.[78]\d\d\d s to 1\.10\d\d s"):
        compare_sensor_wrench(t, force, kept, measured, max_shift=0.0)


def test_a_transient_at_the_start_does_not_pull_the_alignment():
    """A sensor ringing for 0.1 s after the start (an impact, a loose mount) is part of every offset's score: no
    offset can leave it out of the maneuver, so the record is aligned where it matches the plan, at zero delay."""
    t, force = planned_profile()
    measured_t = np.arange(-0.1, 2.5, 0.001)
    measured = np.column_stack([np.interp(measured_t, t, force[:, i]) for i in range(3)])
    ringing = (measured_t >= 0.0) & (measured_t < 0.1)
    measured[ringing, 0] += 3.0 * np.sin(2 * np.pi * 50.0 * measured_t[ringing])
    result = compare_sensor_wrench(t, force, measured_t, measured)
    assert result.shift == pytest.approx(0.0, abs=2e-4)
    assert result.peak_error == pytest.approx(3.0, rel=0.02)


def test_a_record_that_starts_late_is_refused_naming_the_missing_start():
    """A rest-to-rest plan's peak is often at its start: a record missing its first 0.3 s cannot confirm it."""
    t, force = planned_profile()
    measured_t = np.arange(0.3, 2.5, 0.001)
    measured = np.column_stack([np.interp(measured_t, t, force[:, i]) for i in range(3)])
    with pytest.raises(InvalidRequestError, match=r"gap of 30\d\.\d ms .* from 0\.0000 s to 0\.30\d\d s"):
        compare_sensor_wrench(t, force, measured_t, measured, max_shift=0.0)
