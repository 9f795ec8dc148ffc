"""Execution without ROS: what a joint trajectory controller does with the trajectories it receives
(:mod:`.trajectory_controller`). Numpy and SciPy only, so the fake arm, the MuJoCo arm and the
planner share one definition of it."""
