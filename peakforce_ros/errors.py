"""Error types shared by every layer.

Each error carries ``code``, the name of the matching ``PlanManeuver`` response constant
(``peakforce_interfaces/srv/PlanManeuver``), so that the ROS layer maps any error to one
error code without knowing where it was raised. Messages name the problem and the value.
"""


class PeakforceError(Exception):
    """Base class of all errors the project raises on purpose."""

    code = "INTERNAL_ERROR"


class InvalidRequestError(PeakforceError, ValueError):
    """A malformed request: duration, options, via constraints, mass, resolutions."""

    code = "INVALID_REQUEST"


class InvalidObstacleError(InvalidRequestError):
    """An obstacle box that cannot be used: bad size, orientation or frame."""

    code = "INVALID_OBSTACLE"


class InvalidStartError(PeakforceError, ValueError):
    """The start joint state is malformed, outside the joint limits or not at rest."""

    code = "INVALID_START"


class InvalidGoalError(PeakforceError, ValueError):
    """The goal joint state is malformed, outside the joint limits or not at rest."""

    code = "INVALID_GOAL"


class GoalUnreachableError(PeakforceError):
    """The goal (or a CM path towards it) lies outside the robot's reachable set."""

    code = "GOAL_UNREACHABLE"


class StartInCollisionError(PeakforceError):
    """The start configuration meets an obstacle box (with the safety margin)."""

    code = "START_IN_COLLISION"


class GoalInCollisionError(PeakforceError):
    """The goal configuration meets an obstacle box (with the safety margin)."""

    code = "GOAL_IN_COLLISION"


class InfeasibleError(PeakforceError):
    """The CM-space problem has no solution (for example a via that cannot be met)."""

    code = "INFEASIBLE"


class NoCollisionFreePlanError(PeakforceError):
    """No collision-free plan was found within the iteration and time budget."""

    code = "NO_COLLISION_FREE_PLAN"


class PlanningTimeoutError(PeakforceError):
    """Planning did not finish within the planning timeout."""

    code = "TIMED_OUT"
