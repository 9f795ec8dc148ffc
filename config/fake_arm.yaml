# Parameters of the simulated arm `fake_arm`: the paper's two-link arm at the start of its maneuver.
fake_arm:
  ros__parameters:
    robot_description: ""
    robot_name: ""
    urdf_path: ""
    # locked_joints: [panda_finger_joint1, panda_finger_joint2]   # joints held fixed (names); unset = none
    robot_description_from_topic: false   # true: the robot from /robot_description (see planner.yaml)
    robot_description_timeout: 30.0
    # Publish this arm's URDF on /robot_description, as robot_state_publisher does.
    publish_robot_description: false
    # Joints come from the robot model; initial positions (rad) in that order.
    initial_positions: [0.2389, -2.2374]
    # Rate of /joint_states (Hz).
    publish_rate: 100.0
    # Command topic it listens on, as ros2_control's JointTrajectoryController does.
    controller_topic: /joint_trajectory_controller/joint_trajectory
    # A trajectory whose first point is farther than this from the arm's state is refused (rad).
    start_tolerance: 0.01
