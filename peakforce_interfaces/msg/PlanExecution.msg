# A plan sent to the controller for execution (published by the planner on ~/execution).

# stamp: the time the trajectory was sent (the controller starts on receipt); frame_id: the base frame.
std_msgs/Header header
# Id of the plan (PlanManeuver response plan_id).
string plan_id
# The controller command topic it was sent to.
string controller_topic
# Duration of the trajectory (s from its start).
builtin_interfaces/Duration duration
