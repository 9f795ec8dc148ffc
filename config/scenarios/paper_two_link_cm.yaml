# The paper's two-link manipulator, in CM space: links 4 m, point masses 0.5 kg at 2 m, planar,
# no gravity. CM from (2.5, -0.2) m to (3.45, 1.2) m in 5 s, rest to rest, over the CM-space
# obstacle top (d_obs, h_obs) = (2.82, 1.3) m. The paper used n = 5 and 14 intervals.
name: paper_two_link_cm
description: Two-link manipulator reaching over a table, in CM space (paper, Figs 6-8)
duration: 5.0          # s
mass: 1.0              # kg (m1 + m2)
start: {position: [2.5, -0.2], velocity: [0.0, 0.0]}
goal: {position: [3.45, 1.2], velocity: [0.0, 0.0]}
vias:
  - {position: [2.82, 1.3], kind: equality}
planner:
  method: exact
  circle_segments: 5
  paper: {via_samples: 14}
  lp: {via_samples: 14}
