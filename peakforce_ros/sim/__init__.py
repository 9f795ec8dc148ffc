"""Physics layer: the arm in MuJoCo on a fixed, compliant or floating base, tracked by an effort
controller, with a force/torque sensor under the base (no ROS).

Public API::

    BaseMount, EffortController, ForceTorqueSensor, SimulatedArm, BaseSamples,
    build_mujoco_arm, track_trajectory, SimulationRecord
"""

from peakforce_ros.sim.arm import BaseSamples, EffortController, ForceTorqueSensor, SimulatedArm
from peakforce_ros.sim.model import BaseMount, MujocoArm, build_mujoco_arm, moving_mass
from peakforce_ros.sim.tracking import SimulationRecord, track_trajectory

__all__ = [
    "BaseSamples",
    "BaseMount",
    "EffortController",
    "ForceTorqueSensor",
    "MujocoArm",
    "SimulatedArm",
    "SimulationRecord",
    "build_mujoco_arm",
    "moving_mass",
    "track_trajectory",
]
