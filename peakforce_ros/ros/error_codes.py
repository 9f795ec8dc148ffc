"""Domain error -> ``PlanManeuver`` response code: the one table of it.

Every error type of :mod:`peakforce_ros.errors` has exactly one code; a subclass without an
entry of its own takes its nearest base's; anything else (a bug) is ``INTERNAL_ERROR``.
"""

from __future__ import annotations

from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros import errors

#: Error type -> name of its ``PlanManeuver.Response`` constant.
CODE_NAMES = {
    errors.PeakforceError: "INTERNAL_ERROR",
    errors.InvalidRequestError: "INVALID_REQUEST",
    errors.InvalidObstacleError: "INVALID_OBSTACLE",
    errors.InvalidStartError: "INVALID_START",
    errors.InvalidGoalError: "INVALID_GOAL",
    errors.GoalUnreachableError: "GOAL_UNREACHABLE",
    errors.StartInCollisionError: "START_IN_COLLISION",
    errors.GoalInCollisionError: "GOAL_IN_COLLISION",
    errors.InfeasibleError: "INFEASIBLE",
    errors.NoCollisionFreePlanError: "NO_COLLISION_FREE_PLAN",
    errors.PlanningTimeoutError: "TIMED_OUT",
    errors.StartNotCurrentError: "START_NOT_CURRENT",
    errors.PlanningInterruptedError: "INTERRUPTED",
}


def code_name(exc: BaseException) -> str:
    """The name of the response constant for ``exc`` (``INTERNAL_ERROR`` for anything unexpected)."""
    for cls in type(exc).__mro__:
        if cls in CODE_NAMES:
            return CODE_NAMES[cls]
    return "INTERNAL_ERROR"


def error_code(exc: BaseException) -> int:
    """The ``PlanManeuver.Response`` constant for an exception."""
    return int(getattr(PlanManeuver.Response, code_name(exc)))
