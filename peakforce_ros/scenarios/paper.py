"""The paper's two-link maneuver (docs/method.md), written once.

Joint configurations in rad (``joint1``, ``joint2`` of ``config/urdf/two_link.urdf``), the
duration in s, the CM via (d_obs, h_obs) in m in the base frame. The CM moves from
(2.5, -0.2) m to (3.45, 1.2) m; without gravity. ``config/scenarios/paper_two_link.yaml`` and
``config/fake_arm.yaml`` repeat these numbers in YAML; a test ties them to this module.
"""

PAPER_JOINT_NAMES = ("joint1", "joint2")
PAPER_Q_START = (0.2389, -2.2374)
PAPER_Q_GOAL = (0.5641, -0.9799)
PAPER_DURATION = 5.0
PAPER_CM_VIA = (2.82, 1.3)
