"""Comparison of the project's planner with what a ROS user would otherwise use.

Peers (each ``peer(robot, q_start, q_goal, duration, ...) -> PeerTrajectory``):

- :func:`~peakforce_ros.compare.min_jerk.min_jerk_trajectory`: quintic rest-to-rest joint
  interpolation over the same duration.
- :func:`~peakforce_ros.compare.ruckig_peer.ruckig_trajectory`: time-synchronised jerk-limited
  profiles, kinematic limits scaled by bisection until the motion takes the duration.
- :func:`~peakforce_ros.compare.toppra_peer.toppra_trajectory`: TOPP-RA time-optimal retiming of a
  fixed joint path under ``|F_base| <= F``, bisection on ``F`` until the motion takes the duration.

:mod:`~peakforce_ros.compare.yardstick` measures every method the same way (RNEA at 1 kHz on the
quintic interpolation of its samples, coal collision check at the same rate), and
:mod:`~peakforce_ros.compare.harness` runs the maneuvers and prints the table.
"""

from peakforce_ros.compare.trajectory import PeerTrajectory

__all__ = ["PeerTrajectory"]
