# sim_arm: the arm in MuJoCo behind an effort-controlled joint trajectory controller, with a base F/T
# sensor (peakforce_ros/ros/sim_arm.py documents every parameter; these are the defaults).
sim_arm:
  ros__parameters:
    robot_description: ""
    robot_name: ""
    urdf_path: ""
    gravity: [0.0, 0.0, 0.0]          # m/s^2, base frame
    controller_topic: /joint_trajectory_controller/joint_trajectory
    start_tolerance: 0.01             # rad or m
    joint_state_rate: 100.0           # Hz: /joint_states, ~/base_pose, ~/base_twist
    wrench_topic: /base_ft_sensor/wrench
    wrench_batch_topic: /base_ft_sensor/wrench_batch   # the same samples, one message per 10 ms tick
    wrench_rate: 1000.0               # Hz
    timestep: 0.001                   # s
    mount: fixed                      # fixed | compliant | floating
    mount_stiffness: [20000.0, 20000.0, 20000.0, 20000.0, 20000.0, 20000.0]   # N/m x3, N m/rad x3
    mount_damping: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]                       # N s/m x3, N m s/rad x3
    platform_mass: 10.0               # kg (compliant, floating)
    platform_inertia: [1.0, 1.0, 1.0] # kg m^2
    joint_damping: 0.0                # N m s/rad
    joint_friction: 0.0               # N m
    controller: computed_torque       # computed_torque | pd_feedforward
    kp: 400.0
    kd: 40.0
    force_noise: 0.0                  # N
    torque_noise: 0.0                 # N m
    sensor_bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    noise_seed: 0
