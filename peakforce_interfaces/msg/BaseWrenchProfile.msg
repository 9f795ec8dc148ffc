# The wrench that the arm exerts on its base over a maneuver.

# Frame of every wrench (the robot's base frame); stamp is the trajectory start.
std_msgs/Header header
# Id of the plan this profile belongs to (PlanManeuver response plan_id); empty if none.
string plan_id
# Sample times from the start of the maneuver.
builtin_interfaces/Duration[] time_from_start
# Wrench on the base at each sample (force in N, torque in N m about the base-frame origin).
geometry_msgs/Wrench[] wrench
# Largest force magnitude over the samples (N).
float64 peak_force
# Largest torque magnitude over the samples (N m).
float64 peak_torque
