# Parameters of the planner node `peakforce_planner` (executable planner_node).
# Load with: ros2 run peakforce_ros planner_node --ros-args --params-file config/planner.yaml
# Units: seconds, metres, Hz, m/s^2. Every value here can also be set at run time
# (except the read-only robot selection, base_frame, max_concurrent_plans and sampling_workers); invalid values
# are refused.
peakforce_planner:
  ros__parameters:
    # Robot: at most one of robot_description (URDF text), robot_name (example-robot-data) or
    # urdf_path; all empty = the paper's planar two-link arm.
    robot_description: ""
    robot_name: ""
    urdf_path: ""
    # locked_joints: [panda_finger_joint1, panda_finger_joint2]   # joints held fixed (names); unset = none
    # Take the robot from /robot_description (std_msgs/String, transient local, as robot_state_publisher
    # publishes it) instead of the three above; wait at most robot_description_timeout (s) for it.
    robot_description_from_topic: false
    robot_description_timeout: 30.0
    # Frame (a link fixed to the robot's root: world, base_link, a fixed table link) of boxes without a
    # frame_id, of wrench profiles and markers; values are transformed into it. Empty = the root link.
    base_frame: ""
    # exact (cone program), paper (LP bisection as in the paper), lp (one LP per via time).
    method: exact
    # Polygon segments per quadrant (paper and lp methods), 1..64.
    circle_segments: 5
    # Transcription time steps, 0 = the method's default, else 4..5000.
    time_steps: 0
    # Via-time grid intervals, 0 = the method's default, else 1..1000.
    via_samples: 0
    # Gravity in base_frame (m/s^2); the paper's setting is zero.
    gravity: [0.0, 0.0, 0.0]
    # Sample rate of the returned trajectory and wrench profile (Hz).
    output_rate: 100.0
    # Clearance kept from every obstacle box (m).
    collision_margin: 0.01
    # Wall-time budget of one request (s); later answers are TIMED_OUT.
    planning_timeout: 10.0
    # Collision-repair iterations of the robot layer.
    max_iterations: 8
    # MoveIt-style joint_limits.yaml (per joint: has_velocity_limits, max_velocity,
    # has_acceleration_limits, max_acceleration); empty: the URDF's limits, no acceleration limits.
    joint_limits_file: ""
    # An empty request start uses /joint_states only if younger than this (s).
    joint_state_timeout: 1.0
    # Requests planned at the same time; more wait in the queue.
    max_concurrent_plans: 2
    # Worker processes drawing the sampled strategy's RRTConnect seeds beside the planner (read-only):
    # -1 one per further core (at most 4), 0 none. The same plans either way, in less wall time.
    sampling_workers: -1
    # Command topic of the joint trajectory controller that executes plans (requests with execute: true).
    controller_topic: /joint_trajectory_controller/joint_trajectory
    # Execution needs the arm (/joint_states) within this distance of the plan's start (rad or m).
    start_tolerance: 0.01
    # A start whose joints are all slower than this counts as at rest (rad/s); a real driver at rest is noisy.
    start_velocity_tolerance: 0.01
    # A start or goal this far outside a joint limit counts as on the limit (rad).
    joint_limit_tolerance: 0.001
    # Deceleration of the stop sent when a plan_and_execute goal is cancelled while the arm moves (rad/s^2).
    stop_deceleration: 2.0
