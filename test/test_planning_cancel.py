"""A cancelled plan stops planning: ManeuverOptions.cancelled ends plan_maneuver at its next budget check, or
inside the CM solver call it is in."""

import threading
import time

import pytest

from peakforce_ros.errors import PlanningInterruptedError
from peakforce_ros.robot import ManeuverOptions, RobotModel, plan_maneuver
from peakforce_ros.scenarios.paper import PAPER_DURATION, PAPER_Q_GOAL, PAPER_Q_START


@pytest.fixture(scope="module")
def two_link():
    return RobotModel.paper_two_link()


def test_a_plan_cancelled_after_its_first_cm_plan_stops_there(two_link):
    cancelled = threading.Event()
    iterations = []

    def progress(iteration, peak_force):
        iterations.append(iteration)
        cancelled.set()  # e.g. the action's cancel arrives while the first CM plan is mapped to joints

    options = ManeuverOptions(progress=progress, cancelled=cancelled)
    with pytest.raises(PlanningInterruptedError, match="cancelled"):
        plan_maneuver(two_link, PAPER_Q_START, PAPER_Q_GOAL, PAPER_DURATION, options=options)
    assert iterations == [1]  # nothing planned after the cancel


def test_an_unset_cancel_changes_nothing(two_link):
    reference = plan_maneuver(two_link, PAPER_Q_START, PAPER_Q_GOAL, PAPER_DURATION)
    result = plan_maneuver(two_link, PAPER_Q_START, PAPER_Q_GOAL, PAPER_DURATION,
                           options=ManeuverOptions(cancelled=threading.Event()))
    assert result.peak_base_force == reference.peak_base_force


def test_a_plan_cancelled_inside_a_long_cm_solve_stops_there(two_link):
    """One CM program of the lp method at 500 steps and 64 segments is a single HiGHS call of more than 10 s on
    this project's machine: a cancel half a second in ends the plan within a few seconds, not at the solve's end."""
    cancelled = threading.Event()
    cancelled_at = []

    def cancel():
        cancelled_at.append(time.monotonic())
        cancelled.set()

    options = ManeuverOptions(method="lp", time_steps=500, circle_segments=64, via_samples=1, timeout_s=60.0,
                              cancelled=cancelled)
    timer = threading.Timer(0.5, cancel)
    timer.start()
    try:
        with pytest.raises(PlanningInterruptedError, match="cancelled"):
            plan_maneuver(two_link, PAPER_Q_GOAL, PAPER_Q_START, PAPER_DURATION, options=options)
        stopped = time.monotonic()
    finally:
        timer.cancel()
    assert stopped - cancelled_at[0] < 5.0
