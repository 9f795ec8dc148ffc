"""Error types shared by every layer: what went wrong, in the domain's terms.

Messages name the problem and the value. The ROS layer maps each type to one
``PlanManeuver`` response code (:mod:`peakforce_ros.ros.error_codes`).
"""


class PeakforceError(Exception):
    """Base class of all errors the project raises on purpose."""


class InvalidRequestError(PeakforceError, ValueError):
    """A malformed request: duration, options, via constraints, mass, resolutions."""


class InvalidObstacleError(InvalidRequestError):
    """An obstacle box that cannot be used: bad size, orientation or frame."""


class InvalidStartError(PeakforceError, ValueError):
    """The start joint state is malformed, outside the joint limits or not at rest."""


class InvalidGoalError(PeakforceError, ValueError):
    """The goal joint state is malformed, outside the joint limits or not at rest."""


class GoalUnreachableError(PeakforceError):
    """The goal (or a CM path towards it) lies outside the robot's reachable set."""


class StartInCollisionError(PeakforceError):
    """The start configuration meets an obstacle box (within the collision margin, m), the robot
    itself (two links of an SRDF's pairs), or has a geometry wholly inside a link's closed mesh."""


class GoalInCollisionError(PeakforceError):
    """The goal configuration meets an obstacle box (within the collision margin, m), the robot
    itself (two links of an SRDF's pairs), or has a geometry wholly inside a link's closed mesh."""


class InfeasibleError(PeakforceError):
    """No plan meets the constraints: the CM-space problem has no solution (a via or jerk limit that
    cannot be met), the duration is too short for the joint limits (the message gives the shortest
    that fits, s), or a local solver on the CM-optimal path did not converge."""


class NoCollisionFreePlanError(PeakforceError):
    """No collision-free plan was found within the iteration and time budget."""


class PlanningTimeoutError(PeakforceError):
    """Planning did not finish within the planning timeout."""


class StartNotCurrentError(PeakforceError):
    """A trajectory to execute does not start at the arm's current state (execution refused, nothing moves)."""


class PlanningInterruptedError(PeakforceError):
    """The planner was stopped (SIGINT, shutdown) before the plan finished."""
