"""Timing along a fixed joint path that minimises the peak base force (TOPP-RA under a force bound).

The force the arm exerts on its base is ``F = -m (a_cm - g)``; along a path ``q(s)`` the CM
acceleration is ``J_cm q' sdd + (J_cm q'' + Jdot_cm q') sd^2``, so ``m (a_cm - g)`` is
``a(s) sdd + b(s) sd^2 + c(s)``: TOPP-RA's second-order constraint
(:class:`toppra.constraint.SecondOrderConstraint`, coefficients from three CM-acceleration
evaluations per grid point). ``|F| <= F_max`` is replaced by a polytope circumscribing the ball
(a regular polygon in the CM plane for planar arms, else outward normals spread over the
sphere), so the timing may exceed ``F_max`` by the polytope's radial error (about 0.1 % for 64
edges, 1.3 % for 300 sphere directions). Joint velocity and acceleration limits are TOPP-RA's
:class:`~toppra.constraint.JointVelocityConstraint` and
:class:`~toppra.constraint.JointAccelerationConstraint`.

The smallest bound whose time-optimal motion takes the requested duration is found by a
safeguarded secant search on ``log F`` against ``log T`` (without gravity and with only the
force binding, ``T`` scales exactly as ``1/sqrt(F)``, so the first step lands on it).

The output is made acceleration-continuous, as a joint trajectory controller's quintic
interpolation needs (a step in acceleration between two samples overshoots by up to 75 %):
TOPP-RA's solution ``s*(t)`` (constant path acceleration per stage) is planned for ``T - h``
(h: the output sample period), put on the sample grid (path speed joined linearly between the
samples) and averaged over a window h (see :func:`averaged_samples`). The averaged motion takes
``T``, starts and ends at rest, and its path parameter is a cubic in t between samples. The
reported peak is RNEA on the output samples (what the arm is asked to do), not the bound.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.constraint import DiscretizationType, LinearConstraint

from peakforce_ros.cm_planner.problem import as_positive_float
from peakforce_ros.errors import InfeasibleError, InvalidRequestError
from peakforce_ros.robot.interpolation import JointTrajectorySamples
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.wrench import base_wrench

logging.getLogger("toppra").setLevel(logging.ERROR)

#: TOPP-RA stages (uniform in the path parameter) of :func:`retime_min_peak_force`.
DEFAULT_GRIDPOINTS = 200
#: Edges of the force polygon for planar arms, and normals of the force polytope for spatial ones.
POLYGON_EDGES = 64
SPHERE_DIRECTIONS = 300
#: A joint speed bound (rad/s or m/s) for joints without a velocity limit: it conditions TOPP-RA
#: (without any bound on the path speed its seidel solver reports "not controllable" on paths
#: whose CM barely moves over a stretch) and must never bind.
CONDITIONING_SPEED = 1e3
#: Velocity and acceleration limits are imposed on TOPP-RA scaled by this factor; the averaged
#: output is checked against the unscaled limits (and re-timed with a smaller factor if needed).
LIMIT_SAFETY = 0.995


def joint_path(waypoints) -> toppra.SplineInterpolator:
    """The C2 path (natural cubic spline) through joint ``waypoints`` (K, nq), K >= 2, rad.

    The path parameter s is the cumulative joint-space chord length (rad) of the waypoints, so
    ``|q'(s)|`` is about 1. Two waypoints give the straight joint line. Repeated waypoints are
    dropped.
    """
    waypoints = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if waypoints.ndim != 2 or len(waypoints) < 2 or not np.all(np.isfinite(waypoints)):
        raise InvalidRequestError(f"a joint path needs at least two finite waypoints (K, nq), got shape {waypoints.shape}")
    steps = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-12])
    waypoints = waypoints[keep]
    if len(waypoints) < 2:
        raise InvalidRequestError("the joint path has zero length (all waypoints coincide)")
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    if len(waypoints) == 2:
        arc = np.array([0.0, 0.5 * arc[1], arc[1]])
        waypoints = np.vstack([waypoints[0], 0.5 * (waypoints[0] + waypoints[1]), waypoints[1]])
    return toppra.SplineInterpolator(arc, waypoints, bc_type="natural")


def joint_path_from_samples(positions, knots=80) -> toppra.SplineInterpolator:
    """The geometric path of a sampled joint motion (N, nq), through ``knots`` points equally
    spaced in joint arc length (linear interpolation between samples); the timing is discarded."""
    positions = np.asarray(positions, dtype=float)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] <= 0.0:
        raise InvalidRequestError("the sampled joint path has zero length")
    keep = np.concatenate([[True], steps > 1e-12 * arc[-1]])
    arc, positions = arc[keep], positions[keep]
    s = np.linspace(0.0, arc[-1], knots)
    waypoints = np.column_stack([np.interp(s, arc, positions[:, j]) for j in range(positions.shape[1])])
    return toppra.SplineInterpolator(s, waypoints, bc_type="natural")


def as_joint_path(path):
    """``path`` if it is already a toppra geometric path, else :func:`joint_path` of its waypoints."""
    if hasattr(path, "path_interval") and callable(path):
        return path
    return joint_path(path)


def force_directions(robot, gravity, polygon_edges=POLYGON_EDGES, sphere_directions=SPHERE_DIRECTIONS) -> np.ndarray:
    """Outward unit normals (k, 3) of a polytope circumscribing the unit ball of base forces.

    Planar arms whose gravity lies in the CM plane: a regular polygon in that plane (the force
    has no out-of-plane part). Otherwise a Fibonacci sphere of ``sphere_directions`` points.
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


class _FixedConstraint(LinearConstraint):
    """A TOPP-RA linear constraint with coefficients computed once; ``scale`` multiplies its bound g."""

    def __init__(self, params, discretization_type):
        super().__init__()
        self.discretization_type = discretization_type
        self._params = params
        self.scale = 1.0

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        a, b, c, F, g, ubound, xbound = self._params
        return a, b, c, F, None if g is None else g * self.scale, ubound, xbound


@dataclass(frozen=True)
class PathTiming:
    """TOPP-RA's time-optimal timing of a path under the force bound ``force_bound`` (N).

    ``gridpoints`` (N+1,) path parameters, ``speeds`` (N+1,) path speeds ``sd`` at them (constant
    path acceleration per stage), ``duration`` (s) of that timing. ``runs``: TOPP-RA solves.
    """

    gridpoints: np.ndarray
    speeds: np.ndarray
    force_bound: float
    duration: float
    runs: int
    discretization: str


_SCHEMES = {"interpolation": DiscretizationType.Interpolation, "collocation": DiscretizationType.Collocation}


class _TimingProblem:
    """The constraints of one path, set up once; ``solve(F)`` is one TOPP-RA run at bound F (N)."""

    def __init__(self, robot, path, gravity, limits, gridpoints, discretization, velocity_scale=LIMIT_SAFETY,
                 acceleration_scale=LIMIT_SAFETY, polygon_edges=POLYGON_EDGES, sphere_directions=SPHERE_DIRECTIONS,
                 with_force=True):
        if discretization not in _SCHEMES:
            raise InvalidRequestError(f"discretization must be 'interpolation' or 'collocation', got {discretization!r}")
        scheme = _SCHEMES[discretization]
        self.path = path
        self.discretization = discretization
        model = robot.model
        nv = model.nv
        s0, s1 = path.path_interval
        self.grid = np.linspace(s0, s1, int(gridpoints) + 1)
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        self.mass = float(robot.total_mass)
        velocity = np.where(np.isfinite(limits.velocity), limits.velocity * velocity_scale, CONDITIONING_SPEED)
        self.conditioning = ~np.isfinite(limits.velocity)
        constraints = [toppra.constraint.JointVelocityConstraint(np.column_stack([-velocity, velocity]))]
        self.velocity_bound = velocity
        self.acceleration_bound = None
        if limits.has_acceleration_limits:
            acceleration = np.where(np.isfinite(limits.acceleration), limits.acceleration * acceleration_scale, 1e12)
            self.acceleration_bound = acceleration
            constraints.append(toppra.constraint.JointAccelerationConstraint(
                np.column_stack([-acceleration, acceleration]), discretization_scheme=scheme))
        self.force = None
        if with_force:
            data = model.createData()
            mass, g = self.mass, self.gravity

            def base_force(q, qd, qdd):
                pin.centerOfMass(model, data, q, qd, qdd, False)
                return mass * (np.array(data.acom[0]) - g)

            directions = force_directions(robot, g, polygon_edges, sphere_directions)
            ones = np.ones(len(directions))
            second_order = toppra.constraint.SecondOrderConstraint(
                base_force, lambda q: directions, lambda q: ones, nv, discretization_scheme=scheme)
            self.force = _FixedConstraint(second_order.compute_constraint_params(path, self.grid), scheme)
            constraints.append(self.force)
        self.constraints = constraints
        self.runs = 0

    def touches_limits(self, grid, speeds, tolerance=1e-3) -> bool:
        """Whether a timing comes within ``tolerance`` (relative) of a joint velocity or acceleration bound."""
        x = speeds**2
        dq = self.path(grid, 1)
        if np.any(np.abs(dq) * speeds[:, None] >= (1.0 - tolerance) * self.velocity_bound[None, :]):
            return True
        if self.acceleration_bound is None:
            return False
        u = np.diff(x) / (2.0 * np.diff(grid))
        ddq = self.path(grid, 2)
        for index, stage in ((slice(0, -1), u), (slice(1, None), u)):
            acceleration = dq[index] * stage[:, None] + ddq[index] * x[index][:, None]
            if np.any(np.abs(acceleration) >= (1.0 - tolerance) * self.acceleration_bound[None, :]):
                return True
        return False

    def solve(self, force_bound=None):
        """(duration s, gridpoints, speeds) of the time-optimal timing, or (inf, None, None)."""
        self.runs += 1
        if self.force is not None:
            self.force.scale = float(force_bound)
        instance = toppra.algorithm.TOPPRA(self.constraints, self.path, gridpoints=self.grid,
                                           solver_wrapper="seidel", parametrizer="ParametrizeConstAccel")
        instance.compute_parameterization(0.0, 0.0)
        data = instance.problem_data
        if data.return_code != toppra.algorithm.ParameterizationReturnCode.Ok or data.sd_vec is None:
            return math.inf, None, None
        grid = np.array(data.gridpoints)
        speeds = np.maximum(np.array(data.sd_vec), 0.0)
        duration = float(np.sum(2.0 * np.diff(grid) / np.maximum(speeds[1:] + speeds[:-1], 1e-300)))
        if not math.isfinite(duration):
            return math.inf, None, None
        return duration, grid, speeds


def min_force_timing(robot, path, duration, gravity=(0.0, 0.0, 0.0), limits=None, gridpoints=DEFAULT_GRIDPOINTS,
                     rel_tol=1e-4, max_runs=60, discretization="interpolation", velocity_scale=LIMIT_SAFETY,
                     acceleration_scale=LIMIT_SAFETY, polygon_edges=POLYGON_EDGES,
                     sphere_directions=SPHERE_DIRECTIONS) -> PathTiming:
    """The timing of ``path`` in exactly ``duration`` s with the smallest force bound (N).

    ``path``: a toppra geometric path (see :func:`joint_path`). ``limits``: :class:`JointLimits`
    (default: none; joints without a velocity limit get :data:`CONDITIONING_SPEED`), imposed
    scaled by ``velocity_scale`` / ``acceleration_scale``.

    The time-optimal timing at a bound F takes T(F), decreasing in F; the answer is the bound
    with T(F) = ``duration``. A time-optimal timing slowed down uniformly by k >= 1 stays within
    the velocity and acceleration limits, and without gravity its force shrinks by 1/k^2; so
    without gravity, once a timing is fast enough and touches no joint limit (then the limits
    play no part in it), its slowed-down copy is the answer. Otherwise (gravity, or a binding
    limit) a safeguarded secant on log F against log T brings T within ``rel_tol * duration``
    below ``duration``, and that timing is slowed down to ``duration``. Raises InfeasibleError
    when no bound reaches the duration (the joint limits make it too short).
    """
    if not math.isfinite(duration) or duration <= 0.0:
        raise InvalidRequestError(f"duration must be a positive number of seconds, got {duration!r}")
    if limits is None:
        n = path.dof
        limits = JointLimits(tuple(range(n)), np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf),
                             np.full(n, np.inf))
    problem = _TimingProblem(robot, path, gravity, limits, gridpoints, discretization, velocity_scale,
                             acceleration_scale, polygon_edges, sphere_directions)
    weight = problem.mass * float(np.linalg.norm(problem.gravity))
    s0, s1 = path.path_interval
    model, data = robot.model, robot.model.createData()
    c_start = np.array(pin.centerOfMass(model, data, path(s0), False))
    c_goal = np.array(pin.centerOfMass(model, data, path(s1), False))
    # bang-bang on the CM chord (a lower bound of the peak), four times: usually fast enough at once
    chord_bound = problem.mass * max(4.0 * float(np.linalg.norm(c_goal - c_start)) / duration**2, 1e-9)
    guess = weight + 4.0 * chord_bound
    slow = None  # (F, T) with T > duration (or infeasible: T = inf)
    fast = None  # (F, T, grid, speeds) with T <= duration
    bound = guess
    scaled = False
    while problem.runs < max_runs:
        took, grid, speeds = problem.solve(bound)
        if took <= duration:
            fast = (bound, took, grid, speeds)
            if duration - took <= rel_tol * duration:
                break
            if weight == 0.0 and not problem.touches_limits(grid, speeds):
                scaled = True
                break
        else:
            slow = (bound, took)
        if slow is not None and fast is not None and fast[0] <= slow[0] * (1.0 + rel_tol):
            break  # the bound is found; T(F) is flat there (a joint limit binds)
        if fast is None:
            if math.isfinite(took):
                # scale rule T ~ 1/sqrt(F - weight), aimed slightly past the target; at least doubling
                # (the rule under-predicts where a joint limit binds)
                bound = weight + (bound - weight) * (took / duration) ** 2 * 1.05
                bound = max(bound, weight + 2.0 * (slow[0] - weight))
            else:
                bound = weight + 4.0 * (bound - weight)
            if bound > 1e9 * guess:
                break
            continue
        if slow is None:
            # the scale rule, aimed slightly short of the target; at least halving the excess over the
            # weight (T(F) is flat where a joint limit binds)
            bound = weight + (fast[0] - weight) * min((fast[1] / duration) ** 2 * 0.98, 0.5)
            if bound <= weight or bound < 1e-12 * guess:
                break
            continue
        lo, hi = slow[0], fast[0]
        if problem.runs % 3 and math.isfinite(slow[1]) and fast[1] > 0.0 and slow[1] != fast[1]:
            # secant on log F against log T, kept well inside the bracket
            x0, x1 = math.log(lo), math.log(hi)
            y0, y1 = math.log(slow[1]), math.log(fast[1])
            x = x1 + (math.log(duration) - y1) * (x1 - x0) / (y1 - y0)
            x = min(max(x, x0 + 0.1 * (x1 - x0)), x1 - 0.1 * (x1 - x0))
            bound = math.exp(x)
        else:
            bound = math.sqrt(lo * hi)
    if fast is None:
        raise InfeasibleError(
            f"TOPP-RA cannot time the joint path in {duration:.6g} s under its joint limits "
            f"(force bounds up to {bound:.6g} N tried)"
        )
    force_bound, took, grid, speeds = fast
    bracketed = slow is not None and force_bound <= slow[0] * (1.0 + rel_tol)
    if not scaled and not bracketed and duration - took > rel_tol * duration:
        raise InfeasibleError(
            f"TOPP-RA did not match the duration {duration:.6g} s: closest {took:.6g} s at force bound "
            f"{force_bound:.6g} N after {problem.runs} runs"
        )
    stretch = duration / took
    if weight == 0.0:
        force_bound /= stretch**2
    return PathTiming(grid, speeds / stretch, float(force_bound), float(duration), problem.runs, discretization)


def _stage_profile(grid, speeds, stretch=1.0):
    """Knot times (s) and per-stage (s_i, sd_i, sdd_i, P_i) of a constant-acceleration timing,
    slowed down uniformly by ``stretch`` >= 1; ``P(t) = int_0^t (s(tau) - s_0) dtau``."""
    ds = np.diff(grid)
    sd = speeds / stretch
    dt = 2.0 * ds / np.maximum(sd[1:] + sd[:-1], 1e-300)
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds)
    knots = np.concatenate([[0.0], np.cumsum(dt)])
    rel = grid[:-1] - grid[0]
    p_increments = rel * dt + sd[:-1] * dt**2 / 2.0 + sdd * dt**3 / 6.0
    P = np.concatenate([[0.0], np.cumsum(p_increments)])
    return knots, rel, sd[:-1], sdd, P


def _evaluate_profile(profile, span, t):
    """(s - s_0, sd, P) of the timing at times t (extended at rest before 0 and after the end)."""
    knots, rel, sd, sdd, P = profile
    end = knots[-1]
    t = np.asarray(t, dtype=float)
    stage = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(rel) - 1)
    tau = np.clip(t, 0.0, end) - knots[stage]
    s = rel[stage] + sd[stage] * tau + 0.5 * sdd[stage] * tau**2
    v = sd[stage] + sdd[stage] * tau
    p = P[stage] + rel[stage] * tau + sd[stage] * tau**2 / 2.0 + sdd[stage] * tau**3 / 6.0
    before, after = t <= 0.0, t >= end
    s = np.where(before, 0.0, np.where(after, span, s))
    v = np.where(before | after, 0.0, v)
    p = np.where(before, 0.0, np.where(after, P[-1] + span * (t - end), p))
    return s, v, p


def sample_step(duration, rate_hz) -> float:
    """The output sample period (s): ``duration`` split into ``ceil(duration * rate_hz)`` (>= 2) equal steps."""
    return duration / max(2, int(math.ceil(duration * rate_hz - 1e-9)))


def averaged_samples(path, timing: PathTiming, duration, rate_hz):
    """Joint samples of ``timing``, made acceleration-continuous and aligned with the samples.

    With ``h = duration / ceil(duration * rate_hz)`` (at most ``1 / rate_hz``): the timing is
    slowed down to ``duration - h``; its path speed at the multiples of h is joined linearly
    (constant path acceleration on each sample interval, the interval's mean of the timing's;
    the path parameter rescaled by about 1e-5 so that it ends exactly at the goal) and the
    result is averaged over a window h. The path parameter is then a cubic in t on every sample
    interval, so a controller's quintic interpolation of the samples follows it. Returns
    (t, q, qd, qdd): ``t`` = multiples of h on [0, duration]; rest at both ends.
    """
    h = sample_step(duration, rate_hz)
    steps = int(round(duration / h))
    profile = _stage_profile(timing.gridpoints, timing.speeds, (duration - h) / timing.duration)
    s0, s1 = path.path_interval
    span = s1 - s0
    knots = h * np.arange(steps)  # 0 .. duration - h
    _, speed, _ = _evaluate_profile(profile, span, knots)
    speed[0] = speed[-1] = 0.0
    position = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * h)])
    scale = span / position[-1]
    speed = speed * scale
    position = position * scale
    # knot -1 (before the start) and knot `steps` (after the end): at rest
    position = np.concatenate([[0.0], position, [span]])
    speed = np.concatenate([[0.0], speed, [0.0]])
    acceleration = np.diff(speed) / h  # on the intervals between the extended knots
    integral = position[:-1] * h + speed[:-1] * h**2 / 2.0 + acceleration * h**3 / 6.0
    s = np.clip(integral / h, 0.0, span) + s0
    sd = np.diff(position) / h
    sdd = np.diff(speed) / h
    s[0], s[-1] = s0, s1
    t = h * np.arange(steps + 1)
    t[-1] = duration
    dq = path(s, 1)
    q = path(s)
    qd = dq * sd[:, None]
    qdd = path(s, 2) * (sd**2)[:, None] + dq * sdd[:, None]
    return t, q, qd, qdd


@dataclass(frozen=True)
class Retiming:
    """Result of :func:`retime_min_peak_force`.

    ``trajectory``: joint samples (rest to rest, ``duration`` s). ``peak_base_force`` (N): RNEA
    on those samples, with the given gravity. ``force_bound`` (N): the TOPP-RA bound that gave
    them. ``max_velocity_ratio`` / ``max_acceleration_ratio``: largest ``|qd_j| / v_max_j`` and
    ``|qdd_j| / a_max_j`` over the samples (0 where no joint is limited). ``toppra_runs``.
    """

    trajectory: JointTrajectorySamples
    peak_base_force: float
    force_bound: float
    duration: float
    max_velocity_ratio: float
    max_acceleration_ratio: float
    toppra_runs: int


def _largest_ratio(values, limits):
    limited = np.isfinite(limits)
    if not limited.any():
        return 0.0
    return float(np.max(np.abs(values[:, limited]) / limits[limited]))


def path_limit_violation(path, limits: JointLimits, samples=2000):
    """None if the path stays inside the position limits, else (joint index, s, value)."""
    s0, s1 = path.path_interval
    s = np.linspace(s0, s1, samples + 1)
    q = path(s)
    below = q < limits.lower[None, :] - 1e-9
    above = q > limits.upper[None, :] + 1e-9
    bad = below | above
    if not bad.any():
        return None
    k, j = np.argwhere(bad)[0]
    return int(j), float(s[k]), float(q[k, j])


def retime_min_peak_force(robot, path, duration, gravity=(0.0, 0.0, 0.0), limits=None, output_rate_hz=100.0,
                          gridpoints=DEFAULT_GRIDPOINTS, rel_tol=1e-4) -> Retiming:
    """The timing of the fixed joint ``path`` that minimises the peak base force in ``duration`` s.

    ``path``: joint waypoints (K, nq) rad, joined by :func:`joint_path`, or a toppra geometric
    path; it runs from the start to the goal configuration. ``gravity`` (3,) m/s^2, base frame.
    ``limits``: :class:`JointLimits` (default: the robot's URDF limits, no acceleration limits);
    the path must stay inside the position limits. The output (rest to rest, samples at least
    every ``1 / output_rate_hz`` s) meets the velocity and acceleration limits at every sample.

    Raises InfeasibleError when ``duration`` is shorter than the limits allow (the message gives
    :func:`shortest_duration`), InvalidRequestError for a bad path or duration.
    """
    if limits is None:
        limits = JointLimits.from_robot(robot)
    duration = as_positive_float(duration, "duration (s)")
    path = as_joint_path(path)
    if path.dof != robot.nq:
        raise InvalidRequestError(f"the joint path has {path.dof} joints, robot '{robot.name}' has {robot.nq}")
    violation = path_limit_violation(path, limits)
    if violation is not None:
        j, s, value = violation
        raise InvalidRequestError(
            f"the joint path leaves the position limit [{limits.lower[j]:.6g}, {limits.upper[j]:.6g}] of joint "
            f"'{robot.joint_names[j]}' (value {value:.6g} at path parameter {s:.4g})"
        )
    window = sample_step(duration, float(output_rate_hz))
    shortest = shortest_duration(robot, path, limits, output_rate_hz=output_rate_hz, gridpoints=gridpoints)
    if duration < shortest:
        raise InfeasibleError(
            f"duration {duration:.6g} s is too short for the joint limits along this path; "
            f"the shortest that fits is {math.ceil(shortest * 1000.0) / 1000.0:.3f} s"
        )
    velocity_scale = acceleration_scale = LIMIT_SAFETY
    runs = 0
    for _ in range(4):
        timing = min_force_timing(robot, path, duration - window, gravity, limits, gridpoints, rel_tol,
                                  velocity_scale=velocity_scale, acceleration_scale=acceleration_scale)
        runs += timing.runs
        t, q, qd, qdd = averaged_samples(path, timing, duration, output_rate_hz)
        v_ratio = _largest_ratio(qd, limits.velocity)
        a_ratio = _largest_ratio(qdd, limits.acceleration)
        conditioning = np.abs(qd[:, ~np.isfinite(limits.velocity)])
        if conditioning.size and conditioning.max() > 0.9 * CONDITIONING_SPEED:
            raise InfeasibleError(
                f"the timing reaches the conditioning joint speed {CONDITIONING_SPEED} rad/s on joints without a limit"
            )
        if v_ratio <= 1.0 and a_ratio <= 1.0:
            break
        if v_ratio > 1.0:
            velocity_scale *= 0.995 / v_ratio
        if a_ratio > 1.0:
            acceleration_scale *= 0.995 / a_ratio
    else:
        raise InfeasibleError(
            f"the re-timed path keeps exceeding the joint limits after averaging (velocity ratio {v_ratio:.4g}, "
            f"acceleration ratio {a_ratio:.4g}); a longer duration than {duration:.6g} s may fit"
        )
    wrench = base_wrench(robot, t, q, qd, qdd, gravity)
    return Retiming(JointTrajectorySamples(t, q, qd, qdd), wrench.peak_force, timing.force_bound, duration,
                    v_ratio, a_ratio, runs)


def shortest_duration(robot, path, limits=None, output_rate_hz=100.0, gridpoints=DEFAULT_GRIDPOINTS) -> float:
    """The shortest duration (s) in which :func:`retime_min_peak_force` can time ``path`` within ``limits``.

    Time-optimal under the joint velocity and acceleration limits alone (no force bound, so
    gravity plays no part), plus the averaging window ``1 / output_rate_hz``; 0.1 % added for
    the discretisation. Without acceleration limits it is TOPP-RA's time at the velocity limit
    everywhere (the first and last stage take twice their time at the limit); it is approached
    only as the force bound grows without limit.
    """
    if limits is None:
        limits = JointLimits.from_robot(robot)
    path = as_joint_path(path)
    window = 1.0 / float(output_rate_hz)
    problem = _TimingProblem(robot, path, (0.0, 0.0, 0.0), limits, gridpoints, "interpolation",
                             velocity_scale=LIMIT_SAFETY, acceleration_scale=LIMIT_SAFETY, with_force=False)
    fastest, _, _ = problem.solve()
    if not math.isfinite(fastest):
        raise InfeasibleError("TOPP-RA finds no timing of the joint path within its velocity and acceleration limits")
    return fastest * 1.001 + window
