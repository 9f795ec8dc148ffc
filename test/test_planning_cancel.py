"""A cancelled plan stops planning: ManeuverOptions.cancelled ends plan_maneuver at its next budget check."""

import threading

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
