"""Time-optimal TOPP-RA timing of a fixed joint path under a base-force bound, and the force-minimal
timing for a given duration by a secant search on that bound.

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
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.constraint import DiscretizationType, LinearConstraint
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

from peakforce_ros.errors import InfeasibleError, InvalidRequestError
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.path_dynamics import (CONDITIONING_SPEED, LIMIT_SAFETY, imposed_joint_bounds, path_force,
                                                  squared_speed_bound)
from peakforce_ros.robot.path_timing import PathTiming, timing_duration, uniform_grid

logging.getLogger("toppra").setLevel(logging.ERROR)

#: TOPP-RA stages (uniform in the path parameter) of :func:`retime_min_peak_force`.
DEFAULT_GRIDPOINTS = 200
#: Edges of the force polygon for planar arms, and normals of the force polytope for spatial ones.
POLYGON_EDGES = 64
SPHERE_DIRECTIONS = 300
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
        self.grid = uniform_grid(path, gridpoints)
        self.gravity = np.asarray(gravity, dtype=float).reshape(3)
        self.mass = float(robot.total_mass)
        velocity, acceleration = imposed_joint_bounds(limits, velocity_scale, acceleration_scale)
        self.conditioning = ~np.isfinite(limits.velocity)
        constraints = [toppra.constraint.JointVelocityConstraint(np.column_stack([-velocity, velocity]))]
        self.velocity_bound = velocity
        self.acceleration_bound = acceleration
        if acceleration is not None:
            constraints.append(toppra.constraint.JointAccelerationConstraint(
                np.column_stack([-acceleration, acceleration]), discretization_scheme=scheme))
        self.force = None
        self.directions = None
        if with_force:
            # SecondOrderConstraint's canonical form, F (A u + B x + C) <= 1 at every grid point, with
            # the coefficients from one CM pass per point
            force = path_force(robot, path, self.grid, self.gravity)
            directions = self.directions = force_directions(robot, self.gravity, polygon_edges, sphere_directions)
            count = len(self.grid)
            params = (force.A, force.B, np.tile(force.C, (count, 1)), np.repeat(directions[None], count, axis=0),
                      np.ones((count, len(directions))), None, None)
            if scheme == DiscretizationType.Interpolation:
                params = canlinear_colloc_to_interpolate(*params, self.grid)
            self.force = _FixedConstraint(params, scheme)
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
        duration = timing_duration(grid, speeds)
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
    # the smallest bound that holds the arm at rest: the polytope circumscribes the ball, so it lies below
    # the weight, by at most the polytope's radial error (weight / (1 + error) <= rest_bound <= weight);
    # slow maneuvers with gravity need bounds between the two
    rest_bound = weight * float(np.max(problem.directions @ problem.gravity)) / float(np.linalg.norm(problem.gravity)) \
        if weight > 0.0 else 0.0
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
            # bound at rest (T(F) is flat where a joint limit binds)
            bound = rest_bound + (fast[0] - rest_bound) * min((fast[1] / duration) ** 2 * 0.98, 0.5)
            if bound <= rest_bound or bound < 1e-12 * guess:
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


def time_optimal_duration(robot, path, limits, gridpoints=DEFAULT_GRIDPOINTS) -> float:
    """The time-optimal duration (s) of ``path`` under the joint velocity and acceleration ``limits``
    alone (imposed scaled by :data:`LIMIT_SAFETY`; no force bound, so gravity plays no part), on
    TOPP-RA's grid; InfeasibleError when TOPP-RA finds no timing.

    Without acceleration limits the path speed is unconstrained between the grid points, so the
    time-optimal timing runs at the velocity bound at every inner grid point, from rest and to rest
    at the ends (TOPP-RA's answer, in closed form); with them it is one TOPP-RA run.
    """
    if not limits.has_acceleration_limits:
        grid = uniform_grid(path, gridpoints)
        velocity, _ = imposed_joint_bounds(limits)
        x_max = squared_speed_bound(path, grid, velocity)
        x_max[0] = x_max[-1] = 0.0
        fastest = timing_duration(grid, np.sqrt(x_max))
    else:
        problem = _TimingProblem(robot, path, (0.0, 0.0, 0.0), limits, gridpoints, "interpolation",
                                 velocity_scale=LIMIT_SAFETY, acceleration_scale=LIMIT_SAFETY, with_force=False)
        fastest, _, _ = problem.solve()
    if not math.isfinite(fastest):
        raise InfeasibleError("TOPP-RA finds no timing of the joint path within its velocity and acceleration limits")
    return fastest
