"""peakforce_ros: plan robot-arm maneuvers that minimise the peak reaction force on the base.

Layers (dependencies point one way, top to bottom):

- ``peakforce_ros.cm_planner``: the CM-space planner, pure numerics (numpy, scipy, clarabel).
- ``peakforce_ros.robot``: robot models, CM mapping, base wrench, collisions (Pinocchio, coal).
- ``peakforce_ros.ros``: thin rclpy nodes over the two layers above.
"""

__version__ = "0.1.0"
