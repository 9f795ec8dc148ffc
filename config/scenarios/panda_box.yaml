# Panda arm (7 joints, fingers locked) moving in 3 s, rest to rest, no gravity, past a small box
# that the straight CM motion would drive the hand into. The null space (4-D)
# moves the links clear at no cost in base force: the peak equals the box-free optimum.
# `peakforce-plan config/scenarios/panda_box.yaml`
name: panda_box
description: Panda past a box (one box); repaired in the null space of the CM Jacobian
robot: {name: panda, locked_joints: [panda_finger_joint1, panda_finger_joint2]}   # the gripper held fixed
duration: 3.0                  # s
gravity: [0.0, 0.0, 0.0]
start: {panda_joint1: 0.0, panda_joint2: -0.5, panda_joint3: 0.0, panda_joint4: -2.0, panda_joint5: 0.0, panda_joint6: 1.6, panda_joint7: 0.8}
goal: {panda_joint1: 1.2, panda_joint2: 0.3, panda_joint3: 0.0, panda_joint4: -1.6, panda_joint5: 0.0, panda_joint6: 1.9, panda_joint7: 0.8}
boxes:
  - {id: block, center: [0.45, 0.3, 0.45], size: [0.1, 0.1, 0.1]}
maneuver: {collision_margin: 0.01}
planner: {method: exact}
