"""The joint splines of the CM mapping and the SCP warm start: scipy's CubicSpline, bit for bit."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from peakforce_ros.robot.interpolation import cubic_spline


@pytest.mark.parametrize("ends", ["clamped", "not-a-knot"])
def test_cubic_spline_is_scipys_bit_for_bit(ends):
    rng = np.random.default_rng(7)
    for count in (2, 3, 4, 5, 17, 19, 400):
        t = np.cumsum(rng.uniform(0.002, 0.2, count))
        y = rng.normal(size=(count, 6))
        expected, spline = CubicSpline(t, y, axis=0, bc_type=ends), cubic_spline(t, y, ends)
        np.testing.assert_array_equal(spline.c, expected.c)
        np.testing.assert_array_equal(spline.x, expected.x)
        times = np.concatenate([t, rng.uniform(t[0] - 0.05, t[-1] + 0.05, 40)])
        for derivative in range(3):
            np.testing.assert_array_equal(spline(times, derivative), expected(times, derivative))


def test_clamped_spline_rests_at_both_ends():
    t = np.array([0.0, 0.3, 0.5, 1.2])
    y = np.array([[0.0, 1.0], [0.4, -0.2], [0.1, 0.3], [1.0, 0.0]])
    spline = cubic_spline(t, y, "clamped")
    np.testing.assert_allclose(spline(t), y, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(spline(t[[0, -1]], 1), 0.0, atol=1e-13)
