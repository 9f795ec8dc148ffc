# An obstacle box that no part of the robot may touch.

# Identifier of the box, unique within a request (used for markers and error messages).
string id
# Frame of `pose`; an empty frame_id means the robot's base frame.
std_msgs/Header header
# Box centre and orientation in header.frame_id (metres; quaternion must be unit length).
geometry_msgs/Pose pose
# Full edge lengths along the box's own x, y, z axes (metres, each > 0).
geometry_msgs/Vector3 size
