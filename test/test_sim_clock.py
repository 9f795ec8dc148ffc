"""The sim_arm clock benchmark's arithmetic (peakforce_ros.ros.sim_clock.clock_drift), without ROS processes."""

import numpy as np
import pytest

from peakforce_ros.ros.sim_clock import clock_drift

SENT = 1000.0  # s, wall clock
DURATION = 10.0


def test_a_simulation_on_time_has_no_drift_and_its_delivery_delay_as_lag():
    stamps = SENT + 1e-3 * np.arange(10001)
    drift = clock_drift(stamps + 0.005, stamps, SENT, DURATION, plans=3)
    assert drift.messages == drift.expected + 1 == 10001
    assert drift.lag_start == pytest.approx(0.005) and drift.lag_end == pytest.approx(0.005)
    assert drift.drift == pytest.approx(0.0, abs=1e-12) and drift.plans == 3


def test_a_simulation_at_99_percent_speed_drifts_by_its_lag_growth():
    stamps = SENT + 1e-3 * np.arange(10001)
    arrivals = SENT + (stamps - SENT) / 0.99  # each step arrives later and later
    drift = clock_drift(arrivals, stamps, SENT, DURATION, plans=0)
    # smallest lag in the last 0.5 s is at t = 9.5 s: 9.5 (1/0.99 - 1) s
    assert drift.drift == pytest.approx(9.5 * (1 / 0.99 - 1) / DURATION, rel=1e-3)
    assert drift.max_lag == pytest.approx(DURATION * (1 / 0.99 - 1), rel=1e-6)


def test_no_message_at_the_end_is_refused_saying_how_many_arrived():
    stamps = SENT + 1e-3 * np.arange(5000)  # the record stops halfway
    with pytest.raises(RuntimeError, match=r"no sensor message in the last 0.5 s of the 10 s maneuver \(5000 of 5000"):
        clock_drift(stamps, stamps, SENT, DURATION, plans=0)
    with pytest.raises(RuntimeError, match="first 0.5 s"):
        clock_drift([], [], SENT, DURATION, plans=0)
