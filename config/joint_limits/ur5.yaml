# MoveIt-style joint limits of the UR5 (example-robot-data's model): the URDF's velocity limits,
# acceleration limits of 5 rad/s^2 on the three large joints and 8 rad/s^2 on the wrist.
# Planner node: `-p joint_limits_file:=config/joint_limits/ur5.yaml`; scenario key
# `joint_limits: config/joint_limits/ur5.yaml`.
joint_limits:
  shoulder_pan_joint: {has_velocity_limits: true, max_velocity: 3.15, has_acceleration_limits: true, max_acceleration: 5.0}
  shoulder_lift_joint: {has_velocity_limits: true, max_velocity: 3.15, has_acceleration_limits: true, max_acceleration: 5.0}
  elbow_joint: {has_velocity_limits: true, max_velocity: 3.15, has_acceleration_limits: true, max_acceleration: 5.0}
  wrist_1_joint: {has_velocity_limits: true, max_velocity: 3.2, has_acceleration_limits: true, max_acceleration: 8.0}
  wrist_2_joint: {has_velocity_limits: true, max_velocity: 3.2, has_acceleration_limits: true, max_acceleration: 8.0}
  wrist_3_joint: {has_velocity_limits: true, max_velocity: 3.2, has_acceleration_limits: true, max_acceleration: 8.0}
