# Parameters of the simulated arm `fake_arm`: the paper's two-link arm at the start of its maneuver.
fake_arm:
  ros__parameters:
    robot_description: ""
    robot_name: ""
    urdf_path: ""
    # locked_joints: [panda_finger_joint1, panda_finger_joint2]   # joints held fixed (names); unset = none
    # Joints come from the robot model; initial positions (rad) in that order.
    initial_positions: [0.2389, -2.2374]
    # Rate of /joint_states (Hz).
    publish_rate: 100.0
