"""TOPP-RA peer: time-optimal retiming of a fixed joint path under a base-force bound.

The retiming itself is the robot layer's (:func:`peakforce_ros.robot.retiming.min_force_timing`:
TOPP-RA with the base force as a second-order constraint, ``|F| <= F_max`` as a circumscribing
polytope, the bound searched until the time-optimal duration is the requested one). This peer is
what a TOPP-RA user gets without the planner: toppra's own output parametrisations of that
timing, sampled at the output rate, no joint limits except a loose speed bound that conditions
TOPP-RA, no averaging window; the yardstick measures the motion as executed.
"""

from __future__ import annotations

import time

import numpy as np
import toppra

from peakforce_ros.compare.trajectory import PeerTrajectory, sample_times
from peakforce_ros.errors import InfeasibleError
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.retiming import force_directions, joint_path, joint_path_from_samples, min_force_timing

__all__ = ["PARAMETRIZERS", "force_directions", "joint_path_from_samples", "straight_joint_path",
           "toppra_trajectories", "toppra_trajectory"]


def straight_joint_path(q_start, q_goal) -> toppra.SplineInterpolator:
    """The straight joint-space line from ``q_start`` to ``q_goal`` (see :func:`joint_path`)."""
    return joint_path([np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)])


PARAMETRIZERS = ("ParametrizeSpline", "ParametrizeConstAccel")


def toppra_trajectory(robot, q_start, q_goal, duration, path=None, parametrizer="ParametrizeSpline",
                      **options) -> PeerTrajectory:
    """One TOPP-RA retiming (see :func:`toppra_trajectories`) with toppra's output ``parametrizer``."""
    return toppra_trajectories(robot, q_start, q_goal, duration, path, parametrizers=(parametrizer,),
                               **options)[parametrizer]


def toppra_trajectories(
    robot,
    q_start,
    q_goal,
    duration,
    path=None,
    gravity=(0.0, 0.0, 0.0),
    sample_rate_hz=100.0,
    gridpoints=200,
    polygon_edges=64,
    sphere_directions=200,
    rel_tol=1e-4,
    max_steps=100,
    parametrizers=PARAMETRIZERS,
    discretization="auto",
    joint_speed_bound=1e3,
) -> dict:
    """TOPP-RA retiming of ``path`` (default: the straight joint line) rest to rest in ``duration`` s.

    ``path``: a toppra geometric path from ``q_start`` to ``q_goal`` (see
    :func:`joint_path_from_samples`). ``gravity`` (3,) m/s^2, base frame. ``gridpoints``: TOPP-RA
    stages, uniform in s. The force bound F (N) is searched until the time-optimal duration is
    within ``rel_tol * duration`` below the target (see :func:`min_force_timing`); that timing,
    slowed down to the target, is returned, sampled at ``sample_rate_hz``, as ``{parametrizer:
    PeerTrajectory}`` for each of toppra's output ``parametrizers`` (one solution, two ways of
    turning it into a joint trajectory; each planning time includes the whole search):

    - ``"ParametrizeSpline"`` (toppra's default): a cubic spline through the stage times; it rings
      for a few milliseconds at a bang-bang switch.
    - ``"ParametrizeConstAccel"``: constant path acceleration per stage, the exact solution; its
      samples peak at the bound, but the controller's quintic interpolation of 100 Hz samples
      overshoots at each jump of acceleration.

    Which one the arm executes with the lower peak depends on the maneuver and the sample rate.

    ``discretization``: TOPP-RA's ``"interpolation"`` or ``"collocation"`` scheme; ``"auto"``
    (default) uses interpolation and falls back to collocation if interpolation cannot reach the
    duration (seen on the double pendulum's planner path before ``joint_speed_bound`` was added;
    not needed on the shipped maneuvers since). ``joint_speed_bound`` (rad/s or m/s, every joint):
    a loose joint velocity constraint for conditioning only; without any bound on the path speed,
    TOPP-RA's seidel solver reported "not controllable" at every force bound on the Panda planner
    path, whose early stretch is mostly null-space motion (the CM moving little per radian). It must
    not bind: RuntimeError if the motion comes within 10 % of it. InfeasibleError when no bound
    gives the duration. ``info``: ``force_bound`` (N), ``toppra_runs``, ``gridpoints``,
    ``discretization``, ``parametrizer``.
    """
    started = time.perf_counter()
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    q_start = np.asarray(q_start, dtype=float)
    q_goal = np.asarray(q_goal, dtype=float)
    if path is None:
        path = straight_joint_path(q_start, q_goal)
    s0, s1 = path.path_interval
    if np.max(np.abs(path(s0) - q_start)) > 1e-6 or np.max(np.abs(path(s1) - q_goal)) > 1e-6:
        raise ValueError("the path must run from q_start to q_goal")
    if discretization == "auto":
        try:
            return toppra_trajectories(robot, q_start, q_goal, duration, path, gravity, sample_rate_hz, gridpoints,
                                       polygon_edges, sphere_directions, rel_tol, max_steps, parametrizers,
                                       "interpolation", joint_speed_bound)
        except InfeasibleError:
            trajectories = toppra_trajectories(robot, q_start, q_goal, duration, path, gravity, sample_rate_hz,
                                               gridpoints, polygon_edges, sphere_directions, rel_tol, max_steps,
                                               parametrizers, "collocation", joint_speed_bound)
            for trajectory in trajectories.values():
                trajectory.planning_time_s = time.perf_counter() - started
            return trajectories
    unknown = [name for name in parametrizers if name not in PARAMETRIZERS]
    if unknown or not parametrizers:
        raise ValueError(f"parametrizers must be some of {PARAMETRIZERS}, got {parametrizers!r}")
    n = robot.model.nv
    speed = np.full(n, float(joint_speed_bound))
    conditioning = JointLimits(tuple(robot.joint_names), np.full(n, -np.inf), np.full(n, np.inf), speed,
                               np.full(n, np.inf))
    timing = min_force_timing(robot, path, duration, gravity, conditioning, gridpoints, rel_tol, max_steps,
                              discretization, velocity_scale=1.0, polygon_edges=polygon_edges,
                              sphere_directions=sphere_directions)
    results = {}
    planning_time = time.perf_counter() - started
    for name in parametrizers:
        trajectory = getattr(toppra, name)(path, timing.gridpoints, timing.speeds)
        t = sample_times(float(trajectory.duration), sample_rate_hz)
        positions = trajectory(t)
        velocities = trajectory(t, 1)
        accelerations = trajectory(t, 2)
        if np.abs(velocities).max() > 0.9 * joint_speed_bound:
            raise RuntimeError(f"TOPP-RA motion reaches the conditioning joint speed bound {joint_speed_bound} rad/s")
        results[name] = PeerTrajectory(
            t=t,
            positions=positions,
            velocities=velocities,
            accelerations=accelerations,
            planning_time_s=planning_time,
            info={"force_bound": timing.force_bound, "toppra_runs": timing.runs, "gridpoints": gridpoints,
                  "discretization": discretization, "parametrizer": name},
        )
    return results
