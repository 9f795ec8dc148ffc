"""peakforce_ros: plan robot-arm maneuvers that minimise the peak reaction force on the base.

Layers (dependencies point one way; a part imports only lower ones, ``test/test_layering.py``):

- ``errors``: the domain error types;
- ``cm_planner``: the CM-space planner, pure numerics (numpy, scipy, clarabel);
- ``robot``: robot models, CM mapping, base wrench, collisions, the maneuver pipeline (Pinocchio, coal);
- ``sim``: simulation of the arm on its base (MuJoCo, no ROS);
- ``scenarios``: scenario files and the paper's constants;
- ``compare`` (peers and the yardstick), ``viz`` (figures of given data);
- ``ros``: thin rclpy nodes over the layers above;
- ``bench`` (benchmarks), ``cli`` (entry points); ``demo`` (``make demo``).
"""

__version__ = "0.1.0"
