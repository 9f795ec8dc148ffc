# The paper's general problem in CM space (Table 1): rest to rest from (0, 0) to (1, 0) m in 1 s,
# through the obstacle top (d_obs, h_obs) = (0.5, 0.5) m at a free time. No gravity.
# `peakforce-plan config/scenarios/paper_general.yaml --method paper --circle-segments 5`
# reproduces the paper's n = 5 row (18 intervals).
name: paper_general
description: General maneuver in CM space with one obstacle (paper, Table 1)
duration: 1.0          # s
mass: 1.0              # kg
start: {position: [0.0, 0.0], velocity: [0.0, 0.0]}     # m, m/s
goal: {position: [1.0, 0.0], velocity: [0.0, 0.0]}
vias:
  - {position: [0.5, 0.5], kind: equality}              # obstacle top, m
planner:
  method: exact
  circle_segments: 5
  paper: {via_samples: 18}   # the paper's 18 intervals of [T_0, T_f]
  lp: {via_samples: 18}
