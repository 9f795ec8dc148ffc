# The paper's two-link arm (links 4 m, point masses 0.5 kg at 2 m, planar, no gravity) moving its
# CM from (2.5, -0.2) m to (3.45, 1.2) m in 5 s, rest to rest, with a table that the straight CM
# motion would sweep link 2 through: the arm has to reach over the table's near edge (x = 6.2 m,
# top y = 0). The goal puts the tip at (7.04, 0.52) m above the table. The vias are derived from
# the box by the robot layer (no d_obs/h_obs given); add `cm_vias: [{position: [2.82, 1.3]}]` to
# plan with the paper's own CM-space obstacle instead.
# `peakforce-plan config/scenarios/paper_two_link.yaml`
name: paper_two_link
description: Two-link manipulator reaching over a table (paper, section 4), boxes in Cartesian space
robot: {urdf_path: config/urdf/two_link.urdf}
duration: 5.0                  # s
gravity: [0.0, 0.0, 0.0]       # m/s^2, base frame
start: {joint1: 0.2389, joint2: -2.2374}   # rad; CM (2.5, -0.2) m, tip (2.2272, -2.6931) m
goal: {joint1: 0.5641, joint2: -0.9799}    # rad; CM (3.45, 1.2) m, tip (7.0394, 0.5228) m
boxes:
  - {id: table, center: [7.6, -1.0, 0.0], size: [2.8, 2.0, 1.0], quaternion: [0.0, 0.0, 0.0, 1.0]}
maneuver:
  output_rate_hz: 100.0
  collision_margin: 0.01       # m
planner:
  method: exact
  circle_segments: 5
  paper: {via_samples: 14}     # the paper's 14 intervals
  lp: {via_samples: 14}
