# Parameters of the reaction checker node `reaction_checker` (executable checker_node).
reaction_checker:
  ros__parameters:
    robot_description: ""
    robot_name: ""
    urdf_path: ""
    # locked_joints: [panda_finger_joint1, panda_finger_joint2]   # joints held fixed (names); unset = none
    robot_description_from_topic: false   # true: the robot from /robot_description (see planner.yaml)
    robot_description_timeout: 30.0
    # Frame of the recomputed wrench profiles, a link fixed to the robot's root (empty: the root link);
    # a planned profile is checked in the frame it names.
    base_frame: ""
    # Gravity in base_frame (m/s^2), rotated into the root frame for the recomputation.
    gravity: [0.0, 0.0, 0.0]
    # Rate of the quintic interpolation and the wrench recomputation (Hz, >= 1000).
    check_rate: 1000.0
    # Relative peak-force error: OK up to warn_tolerance, WARN up to error_tolerance, else ERROR.
    warn_tolerance: 0.01
    error_tolerance: 0.05
    # Largest drift between integrated and commanded positions for OK (rad or m).
    drift_tolerance: 0.001
    # The same for an executed motion, differentiated from /joint_states.
    executed_warn_tolerance: 0.05
    executed_error_tolerance: 0.15
    # Wait this long after a trajectory should have ended before checking its execution (s).
    settle_time: 0.5
    check_executed: true
