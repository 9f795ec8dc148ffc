"""Robot layer: joints <-> CM space with Pinocchio, base wrench by RNEA, collision-free maneuvers.

Public API::

    RobotModel, ObstacleBox, ManeuverOptions, ManeuverResult, plan_maneuver,
    JointTrajectorySamples, WrenchProfile, base_wrench, interpolated_base_wrench, quintic_resample
"""

from peakforce_ros.robot.interpolation import JointTrajectorySamples, quintic_resample
from peakforce_ros.robot.maneuver import ManeuverOptions, ManeuverResult, plan_maneuver
from peakforce_ros.robot.model import RobotModel
from peakforce_ros.robot.obstacles import CollisionChecker, ObstacleBox
from peakforce_ros.robot.wrench import WrenchProfile, base_wrench, interpolated_base_wrench

__all__ = [
    "CollisionChecker",
    "JointTrajectorySamples",
    "ManeuverOptions",
    "ManeuverResult",
    "ObstacleBox",
    "RobotModel",
    "WrenchProfile",
    "base_wrench",
    "interpolated_base_wrench",
    "plan_maneuver",
    "quintic_resample",
]
