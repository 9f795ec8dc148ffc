# Expert option: a via constraint on the centre of mass, in the robot's base frame.
# The CM must pass this constraint at a free time during the maneuver (the paper's d_obs/h_obs).

uint8 EQUALITY=0
uint8 AT_LEAST=1

# EQUALITY: the CM is at `position`.
# AT_LEAST: the CM equals `position` in the components orthogonal to `direction`
#           and its component along `direction` is at least that of `position`.
uint8 kind
# CM position (metres, base frame). Planar robots use x and y only.
geometry_msgs/Point position
# Unit direction for AT_LEAST (ignored for EQUALITY).
geometry_msgs/Vector3 direction
