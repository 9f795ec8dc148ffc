# UR5 (example-robot-data) swinging its shoulder by 1.5 rad over 3 s, rest to rest, no gravity,
# with a post that the straight CM motion would put under the forearm and wrist. The UR5's
# null space (wrist motion) cannot clear it, so the robot layer derives a CM via.
# `peakforce-plan config/scenarios/ur5_box.yaml`
name: ur5_box
description: UR5 swing past a post (one box); repaired with a derived CM via
robot: {name: ur5}
duration: 3.0                  # s
gravity: [0.0, 0.0, 0.0]
start: [0.0, -1.2, 1.4, -1.7, -1.57, 0.0]    # rad, in joint order (shoulder_pan ... wrist_3)
goal: [1.5, -1.0, 1.0, -1.5, -1.57, 0.0]
boxes:
  - {id: post, center: [0.36, 0.33, 0.2], size: [0.15, 0.15, 0.3]}
maneuver: {collision_margin: 0.01}
planner: {method: exact}
