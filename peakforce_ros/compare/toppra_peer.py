"""TOPP-RA peer: time-optimal retiming of a fixed joint path under a base-force bound.

The constrained quantity is the force the arm exerts on its base,
``w = m (a_cm - g) = m (J_cm(q) qdd + Jdot_cm(q, qd) qd - g)`` (N, base frame), which along a path
``q(s)`` is ``a(s) sdd + b(s) sd^2 + c(s)``: TOPP-RA's second-order constraint
(:class:`toppra.constraint.SecondOrderConstraint`, with "inverse dynamics" ``w(q, qd, qdd)``
from Pinocchio's CM acceleration). ``|w| <= F`` is replaced by a polytope circumscribing the ball
(a polygon with ``polygon_edges`` edges in the CM plane for planar arms, else ``sphere_directions``
outward normals spread over the sphere), so the retimed motion may exceed ``F`` by the polytope's
radial error (about 0.1 % for 64 edges, 1 to 2 % for 200 sphere directions); the yardstick
measures the motion as executed anyway. The bound ``F`` is bisected until the time-optimal
duration matches the requested one.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.constraint import DiscretizationType, LinearConstraint

from peakforce_ros.compare.trajectory import PeerTrajectory, sample_times

logging.getLogger("toppra").setLevel(logging.ERROR)


def straight_joint_path(q_start, q_goal) -> toppra.SplineInterpolator:
    """The straight joint-space line from ``q_start`` to ``q_goal``, path parameter s in [0, 1]."""
    q_start = np.asarray(q_start, dtype=float)
    q_goal = np.asarray(q_goal, dtype=float)
    s = np.linspace(0.0, 1.0, 3)
    return toppra.SplineInterpolator(s, q_start + np.outer(s, q_goal - q_start), bc_type="natural")


def joint_path_from_samples(positions, knots=80) -> toppra.SplineInterpolator:
    """The geometric path of a sampled joint motion, parametrised by joint-space arc length (rad).

    The samples (N, nq) are re-spaced at ``knots`` points equally spaced in arc length (linear
    interpolation between samples) and joined by a cubic spline; the timing of the samples is
    discarded (that is what TOPP-RA re-times).
    """
    positions = np.asarray(positions, dtype=float)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0.0:
        raise ValueError("the sampled joint path has zero length")
    keep = np.concatenate([[True], steps > 1e-12 * arc[-1]])
    arc, positions = arc[keep], positions[keep]
    s = np.linspace(0.0, arc[-1], knots)
    waypoints = np.column_stack([np.interp(s, arc, positions[:, j]) for j in range(positions.shape[1])])
    return toppra.SplineInterpolator(s, waypoints, bc_type="natural")


def force_directions(robot, gravity, polygon_edges=64, sphere_directions=200) -> np.ndarray:
    """Outward unit normals (k, 3) of a polytope circumscribing the unit ball of base forces.

    Planar arms whose gravity lies in the CM plane: a regular polygon in that plane. Otherwise a
    Fibonacci sphere of ``sphere_directions`` points.
    """
    gravity = np.asarray(gravity, dtype=float).reshape(3)
    normal = getattr(robot, "plane_normal", None)
    if getattr(robot, "cm_dim", 3) == 2 and normal is not None and abs(float(normal @ gravity)) < 1e-12:
        angles = 2.0 * np.pi * np.arange(polygon_edges) / polygon_edges
        return np.column_stack([np.cos(angles), np.sin(angles)]) @ robot.cm_basis.T
    k = np.arange(sphere_directions) + 0.5
    z = 1.0 - 2.0 * k / sphere_directions
    phi = np.pi * (1.0 + 5.0**0.5) * k
    r = np.sqrt(1.0 - z**2)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


class _ScaledForceBound(LinearConstraint):
    """The base-force constraint ``D w <= F`` with coefficients computed once for every bound F."""

    def __init__(self, params, discretization_type):
        super().__init__()
        self.discretization_type = discretization_type
        self._params = params
        self.force_bound = 1.0

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        a, b, c, F, g, ubound, xbound = self._params
        return a, b, c, F, g * self.force_bound, ubound, xbound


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
    stages, uniform in s. The force bound F (N) is bisected (geometrically) until the duration is
    within ``rel_tol * duration`` of the target; the solution of the last bound that is fast enough
    (duration <= target) is returned, sampled at ``sample_rate_hz``, as ``{parametrizer:
    PeerTrajectory}`` for each of toppra's output ``parametrizers`` (one solution, two ways of
    turning it into a joint trajectory; each planning time includes the whole bisection):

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
    not bind: RuntimeError if the motion comes within 10 % of it. RuntimeError also when no bound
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
    model = robot.model
    data = model.createData()
    mass = float(robot.total_mass)
    gravity = np.asarray(gravity, dtype=float).reshape(3)

    def base_force(q, qd, qdd):
        pin.centerOfMass(model, data, q, qd, qdd, False)
        return mass * (np.array(data.acom[0]) - gravity)

    if discretization == "auto":
        try:
            return toppra_trajectories(robot, q_start, q_goal, duration, path, gravity, sample_rate_hz, gridpoints,
                                       polygon_edges, sphere_directions, rel_tol, max_steps, parametrizers,
                                       "interpolation", joint_speed_bound)
        except RuntimeError:
            trajectories = toppra_trajectories(robot, q_start, q_goal, duration, path, gravity, sample_rate_hz,
                                               gridpoints, polygon_edges, sphere_directions, rel_tol, max_steps,
                                               parametrizers, "collocation", joint_speed_bound)
            for trajectory in trajectories.values():
                trajectory.planning_time_s = time.perf_counter() - started
            return trajectories
    schemes = {"interpolation": DiscretizationType.Interpolation, "collocation": DiscretizationType.Collocation}
    if discretization not in schemes:
        raise ValueError(f"discretization must be 'auto', 'interpolation' or 'collocation', got {discretization!r}")
    scheme = schemes[discretization]
    directions = force_directions(robot, gravity, polygon_edges, sphere_directions)
    ones = np.ones(len(directions))
    second_order = toppra.constraint.SecondOrderConstraint(
        base_force, lambda q: directions, lambda q: ones, model.nv,
        discretization_scheme=scheme,
    )
    speed_limits = np.column_stack([-np.full(model.nv, joint_speed_bound), np.full(model.nv, joint_speed_bound)])
    speed_constraint = toppra.constraint.JointVelocityConstraint(speed_limits)
    grid = np.linspace(s0, s1, gridpoints + 1)
    constraint = _ScaledForceBound(
        second_order.compute_constraint_params(path, grid), scheme
    )
    runs = 0

    unknown = [name for name in parametrizers if name not in PARAMETRIZERS]
    if unknown or not parametrizers:
        raise ValueError(f"parametrizers must be some of {PARAMETRIZERS}, got {parametrizers!r}")

    def retime(force_bound):
        """(duration, TOPP-RA solution: gridpoints and path speeds) for one force bound (N)."""
        nonlocal runs
        runs += 1
        constraint.force_bound = force_bound
        instance = toppra.algorithm.TOPPRA([constraint, speed_constraint], path, gridpoints=grid,
                                           solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        trajectory = instance.compute_trajectory(0.0, 0.0)
        if trajectory is None:
            return np.inf, None
        data = instance.problem_data
        return float(trajectory.duration), (np.array(data.gridpoints), np.array(data.sd_vec))

    # Bracket the bound: lo too slow (or infeasible), hi fast enough.
    c_start = np.array(pin.centerOfMass(model, data, q_start, False))
    c_goal = np.array(pin.centerOfMass(model, data, q_goal, False))
    guess = mass * max(4.0 * np.linalg.norm(c_goal - c_start) / duration**2, 1e-9) + mass * np.linalg.norm(gravity)
    lo, hi = guess, guess
    hi_duration, hi_trajectory = retime(hi)
    while hi_duration > duration:
        lo = hi
        hi *= 2.0
        hi_duration, hi_trajectory = retime(hi)
        if runs > max_steps or hi > 1e6 * guess:
            raise RuntimeError(
                f"TOPP-RA ({discretization}) cannot reach duration {duration} s with force bounds up to {hi:.6g} N"
            )
    if lo == hi:
        while True:
            lo *= 0.5
            lo_duration, lo_trajectory = retime(lo)
            if lo_duration > duration:
                break
            hi, hi_duration, hi_trajectory = lo, lo_duration, lo_trajectory
            if runs > max_steps:
                raise RuntimeError("TOPP-RA duration does not grow as the force bound shrinks")
    while duration - hi_duration > rel_tol * duration and runs < max_steps:
        mid = np.sqrt(lo * hi)
        mid_duration, mid_trajectory = retime(mid)
        if mid_duration > duration:
            lo = mid
        else:
            hi, hi_duration, hi_trajectory = mid, mid_duration, mid_trajectory
    if not duration - hi_duration <= rel_tol * duration:
        raise RuntimeError(
            f"TOPP-RA ({discretization}) did not match duration {duration} s: closest {hi_duration:.6g} s "
            f"at force bound {hi:.6g} N after {runs} runs"
        )
    results = {}
    planning_time = time.perf_counter() - started
    for name in parametrizers:
        trajectory = getattr(toppra, name)(path, *hi_trajectory)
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
            info={"force_bound": float(hi), "toppra_runs": runs, "gridpoints": gridpoints,
                  "discretization": discretization, "parametrizer": name},
        )
    return results
