"""The ways a maneuver can be planned, each one strategy with the same call.

A strategy takes the validated :class:`ManeuverRequest` and returns a :class:`JointPlan` (joint
samples at the output rate, rest to rest, collision-free, inside the position limits), or raises
the domain error that says why it could not. :func:`.maneuver.plan_maneuver` tries them in order
(MoveIt's planning pipeline: planner, then request/response adapters) and the result names the
strategy that won.

- :class:`CMOptimal` (``"cm_optimal"``): the CM plan minimising the peak base force, mapped to
  joints (:mod:`.cm_mapping`) along a global null-space reference (the SCP joint path of
  :mod:`.joint_path`), collision-checked (certified between samples) and repaired with
  null-space way-points and CM vias (:mod:`.repair`).
- :class:`RetimedPath` (``"retimed_path"``): a fixed joint path, the one whose CM stays as close
  to the CM-optimal path as the joint limits allow (SCP), or the straight joint line, whichever
  re-timed gives the lower peak, timed to minimise the peak base force under the velocity and
  acceleration limits (:func:`.retiming.retime_min_peak_force`).
- :class:`SampledPathRetimed` (``"sampled_path"``; with boxes or self-collision pairs): collision-free joint paths
  from OMPL's RRTConnect (:func:`.sampling.sample_collision_free_path`) with up to :data:`SAMPLING_SEEDS`
  seeds within the sampling budget (up to :data:`SAMPLING_MAX_SEEDS` while every path found is too
  long for the duration), each shortened beyond OMPL's simplification (towards the locally shortest
  path around the boxes, which the force-minimal timing runs with less force) and timed the same way;
  the lowest peak base force wins.
- :class:`ClearPathRetimed` (``"clear_path"``; not in the order, a rescue after the sampled strategy, see
  :func:`.maneuver.plan_maneuver`): the straight joint line pushed clear of the boxes and of the robot
  itself by SCP (:func:`.clear_path.clear_joint_path`), re-timed, certified and smoothed as a sampled path.

A strategy that does not apply to a request (the re-timing ones with caller-given CM vias or a CM
jerk limit) raises :class:`NotApplicable`. With ``minimum_time`` the re-timing strategies time their
paths for the shortest duration within the force limit (:func:`.path_minimum_time.minimum_time_retiming`)
and the shortest wins (no smoothing of the sampled path: it lowers the peak at a fixed duration).
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from peakforce_ros.cm_planner import CMProblem, minimum_time, plan
from peakforce_ros.errors import (
    GoalUnreachableError,
    InfeasibleError,
    InvalidGoalError,
    InvalidRequestError,
    InvalidStartError,
    NoCollisionFreePlanError,
    PlanningInterruptedError,
    PlanningTimeoutError,
)
from peakforce_ros.robot.cm_mapping import TwoJointPlanarMapping
from peakforce_ros.robot.clear_path import INTERVALS as CLEAR_PATH_INTERVALS
from peakforce_ros.robot.clear_path import clear_joint_path
from peakforce_ros.robot.cm_trajectory import SmoothedCMTrajectory
from peakforce_ros.robot.joint_path import (
    CM_PATH_TOLERANCE,
    DEFAULT_INTERVALS,
    LIMIT_MARGIN,
    optimise_joint_path,
    straight_joint_line,
)
from peakforce_ros.robot.interpolation import cubic_spline
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.path_minimum_time import minimum_time_retiming
from peakforce_ros.robot.path_smoothing import smooth_for_peak_force
from peakforce_ros.robot.repair import Collision, CollisionRepair, via_key
from peakforce_ros.robot.retiming import joint_path, retime_min_peak_force, shortest_duration
from peakforce_ros.robot.sampling import (SampledPath, certified_path, polyline_length, sample_collision_free_path,
                                          straight_line_blocked, straight_line_screen)
from peakforce_ros.robot.sampling_workers import default_worker_count, workers_for
from peakforce_ros.robot.wrench import base_wrench

#: Wall time (s) the sampling planner may take to find a collision-free joint path.
SAMPLING_BUDGET_S = 5.0
#: At most this many sampling-planner seeds (0, 1, ...) are tried within SAMPLING_BUDGET_S; each
#: collision-free path is re-timed and the lowest peak base force wins (RRTConnect's path, and so the
#: force, depends on its random draws).
SAMPLING_SEEDS = 5
#: While every collision-free path sampled so far is too long for the duration under the joint
#: limits, further seeds (up to this many in all) are tried within the sampling budget: RRTConnect's
#: detours differ from draw to draw (on a UR5 box scene the first three need 3.4-5.1 s, the fifth 2.5 s).
SAMPLING_MAX_SEEDS = 12
#: A sampling failure that took at least this fraction of its share of the budget counts as RRTConnect
#: finding nothing in time (no further seed); a quicker one (no clear spline through its path) does not.
SAMPLING_EXHAUSTED = 0.9
#: Time (s) per sampled path for shortening it before the re-timing (see :mod:`.sampling`).
SAMPLING_SHORTEN_S = 0.3
#: A further seed is tried only with at least this much (s) of the sampling budget and of the call's left.
SAMPLING_MIN_SHARE_S = 0.5
#: s: how long the planning process waits for a certified check made in a sampling worker before it makes
#: the check itself (the worker has had the smoothing's time for it; on a busy machine it may have had no core).
CHECK_PATIENCE_S = 0.02
#: The shortest duration a refusal offers lies this fraction above the time-optimal one.
SHORTEST_DURATION_MARGIN = 0.01
#: How an infeasible CM plan's ``reason`` ends when its solver did not converge (neither an infeasible
#: problem nor a solution: never reported as unreachable or without collision-free plan).
CM_SOLVER_FAILED = "(solver status: failed)"
#: With boxes, the CM-optimal strategy repairs at most this many collisions (fewer if ``max_iterations``
#: says so) while the re-timing strategies can take over: on the random benchmark's 100 UR5 and 100
#: Panda box scenes, 3 of the 55 CM-optimal plans needed more (5-6), and the 12 repairs that ran
#: through all 8 iterations without a plan cost 330-450 ms CPU each before the fallback (the slowest scenes).
CM_REPAIRS_BEFORE_FALLBACK = 4
#: Pieces per segment of the optimised joint path handed to the re-timing (see :func:`_densified`).
DENSIFY_PIECES = 4
#: A fixed joint path is checked for collisions at this many points along it (at least) before it
#: is re-timed (see :func:`_blocked_way_point`).
SCREEN_POINTS = 60


class NotApplicable(Exception):
    """The strategy does not apply to this request (not a refusal: the pipeline skips it)."""


class Budget:
    """The wall-time budget (s) of one plan_maneuver call, and its cancellation: once ``cancelled`` (anything
    with ``is_set()``, e.g. a threading.Event; None: never) is set, the next check ends the call."""

    def __init__(self, timeout_s, cancelled=None):
        self.deadline = time.monotonic() + timeout_s
        self.timeout_s = timeout_s
        self.cancelled = cancelled

    def check(self, stage):
        if self.cancelled is not None and self.cancelled.is_set():
            raise PlanningInterruptedError(f"planning was cancelled ({stage})")
        if time.monotonic() > self.deadline:
            raise PlanningTimeoutError(f"planning took longer than the timeout of {self.timeout_s} s ({stage})")

    def remaining(self) -> float:
        return max(0.0, self.deadline - time.monotonic())


@dataclass
class ManeuverRequest:
    """A validated maneuver request and what every strategy shares (SI units, base frame).

    ``duration`` (s): the output duration (a first guess with ``options.minimum_time``);
    ``window`` (s): the CM averaging window 1/output rate; ``checker`` / ``strict_checker``: the
    boxes with the margin / with the extra clearance of derived configurations; ``mapping`` and
    ``branch`` (planar 2-joint arms: the CM-optimal motion's elbow branch, None when start and goal
    lie on different branches) from :func:`.cm_mapping.make_cm_mapping`; ``c_start``,
    ``c_goal`` (CM coordinates); ``gravity`` (3,) and ``gravity_cm`` (CM coordinates or None);
    ``user_vias``: the caller's CM vias in CM coordinates, or None; ``planner_options`` and
    ``cm_backend`` for every CM plan of the call; ``near_optimal_path``: way-points (K+1, nq) of
    the SCP joint path along the CM-optimal path without vias, once a strategy computed it;
    ``straight_blocked``: whether the straight joint line meets a box or the robot, once looked at;
    ``seed_draws``: the sampled strategy's draws begun in worker processes before the strategies
    ran (:meth:`SampledPathRetimed.begin_draws`), or None; ``timings`` (s) and ``diagnostics`` are filled in by the strategies.
    """

    robot: object
    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    boxes: tuple
    options: object
    window: float
    checker: object
    strict_checker: object
    mapping: object
    branch: float | None
    c_start: np.ndarray
    c_goal: np.ndarray
    gravity: np.ndarray
    gravity_cm: np.ndarray | None
    user_vias: tuple | None
    planner_options: object
    cm_backend: object
    budget: Budget
    near_optimal_path: np.ndarray | None = None
    too_short: bool = False
    straight_blocked: bool | None = None
    seed_draws: object = None
    timings: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)


@dataclass
class JointPlan:
    """A strategy's plan: output samples ``t`` (s), ``q``, ``qd``, ``qdd`` (rad, rad/s, rad/s^2),
    the CM plan behind it, the vias used (CM coordinates) with their output times (s) and the
    paper's via curve (output times, s; minimal peak CM acceleration, m/s^2)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    cm_plan: object
    vias: tuple
    via_times: tuple
    via_curve_times: np.ndarray
    via_curve_peak_accel: np.ndarray
    cm_control_correction: float = 0.0
    peak_force: float | None = None  # N, RNEA at the samples with the request's gravity, where known


class CMOptimal:
    """The CM-optimal plan, mapped to joints, with collision repair by null-space way-points and CM vias."""

    name = "cm_optimal"

    def __call__(self, request: ManeuverRequest) -> JointPlan:
        robot, options, mapping, budget = request.robot, request.options, request.mapping, request.budget
        timings, diagnostics = request.timings, request.diagnostics
        if isinstance(mapping, TwoJointPlanarMapping):
            self._check_planar_ends(request)
        repair = CollisionRepair(robot, mapping, request.strict_checker, request.boxes, request.branch, budget,
                                 request.user_vias, diagnostics)
        cm_plan = trajectory = None
        planned_vias = None
        last_path = None
        last_problem = ""
        timings.setdefault("joint_path_s", 0.0)
        repairs = self._repair_budget(request)
        for iteration in range(repairs + 1):
            diagnostics["iterations"] = iteration + 1
            budget.check("before planning the CM motion")
            vias = repair.constraints()
            if planned_vias != via_key(vias):
                tick = time.perf_counter()
                cm_plan = self._plan_cm(request, vias)
                diagnostics["cm_plans"] += 1
                timings["cm_plan_s"] += time.perf_counter() - tick
                if not cm_plan.feasible:
                    if cm_plan.reason.endswith(CM_SOLVER_FAILED):
                        raise InfeasibleError(f"the CM solver did not converge: {cm_plan.reason}")
                    if repair.derived_count:
                        raise NoCollisionFreePlanError(
                            f"the CM via constraints derived from the boxes cannot be met: {cm_plan.reason}; "
                            f"derived vias {[np.round(v.position, 4).tolist() for v in vias]}"
                        )
                    raise InfeasibleError(f"the CM-space problem has no solution: {cm_plan.reason}")
                planned_vias = via_key(vias)
                if options.progress is not None:
                    options.progress(iteration + 1, float(cm_plan.peak_force))
                trajectory = SmoothedCMTrajectory(cm_plan, request.c_start, request.c_goal, request.window)
                t_out = trajectory.output_times(options.output_rate_hz)
                c, cd, cdd = trajectory.sample(t_out)
            total = trajectory.duration
            via_times_out = [float(x) for x in trajectory.plan_to_output_time(np.array(cm_plan.via_times, dtype=float))]

            tick = time.perf_counter()
            if isinstance(mapping, TwoJointPlanarMapping):
                q, qd, qdd = mapping.joint_trajectory(t_out, c, cd, cdd, request.q_start, request.q_goal, request.branch)
            else:
                waypoints = repair.reference_waypoints(total, via_times_out, request.q_start, request.q_goal)
                tick_path = time.perf_counter()
                reference, last_path = self._global_reference(request, trajectory, waypoints, repair, last_path)
                timings["joint_path_s"] += time.perf_counter() - tick_path
                q, qd, qdd = mapping.joint_trajectory(t_out, c, cd, cdd, request.q_start, request.q_goal, reference)
            timings["mapping_s"] += time.perf_counter() - tick
            budget.check("after mapping the CM motion to joints")

            tick = time.perf_counter()
            collision = self._first_collision(request, t_out, q, qd, qdd, c, cd)
            timings["collision_s"] += time.perf_counter() - tick
            if collision is None:
                return JointPlan(
                    t_out, q, qd, qdd, cm_plan, vias, tuple(via_times_out),
                    np.asarray(trajectory.plan_to_output_time(np.asarray(cm_plan.via_curve_times, dtype=float))),
                    np.asarray(cm_plan.via_curve_peak_accel, dtype=float), trajectory.correction,
                )
            last_problem = collision.description
            if iteration == repairs:
                break
            budget.check("before repairing a collision")
            tick = time.perf_counter()
            repaired = repair.repair(collision, total, via_times_out, cm_plan.via_times, request.c_goal - request.c_start)
            timings["repair_s"] += time.perf_counter() - tick
            if not repaired:
                raise NoCollisionFreePlanError(
                    f"no collision-free maneuver: {last_problem}, and no clear configuration was found nearby "
                    f"({'via search exhausted' if repair.derive else 'CM vias are given by the caller, so none is derived'})"
                )
        shortened = (f" (of max_iterations {options.max_iterations}: {CM_REPAIRS_BEFORE_FALLBACK} while the "
                     f"re-timing strategies can take over)") if repairs < options.max_iterations else ""
        raise NoCollisionFreePlanError(
            f"no collision-free maneuver within {repairs} repair iterations{shortened}: {last_problem}"
        )

    @staticmethod
    def _repair_budget(request) -> int:
        """Collision repairs allowed: ``max_iterations``, at most :data:`CM_REPAIRS_BEFORE_FALLBACK`
        with boxes while the re-timing strategies apply to the request (they plan what is left)."""
        repairs = request.options.max_iterations
        if not request.boxes:
            return repairs
        try:
            _check_retiming_applies(request, "the re-timing strategies")
        except NotApplicable:
            return repairs
        return min(repairs, CM_REPAIRS_BEFORE_FALLBACK)

    @staticmethod
    def _check_planar_ends(request):
        """A planar 2-joint arm's start or goal at the elbow singularity, or start and goal on different
        elbow branches: no CM-optimal motion joins them, so InfeasibleError / GoalUnreachableError let
        the re-timing strategies plan a joint path (it may cross the singular boundary); when those do
        not apply to the request, InvalidStartError / InvalidGoalError / GoalUnreachableError saying why
        (no strategy can plan it)."""
        mapping = request.mapping
        singular = mapping.singular_ends(request.q_start, request.q_goal)
        if singular:
            role, q, shape, kappa = singular[0]
            reason = (f"{role} configuration {np.round(q, 6).tolist()} rad is at the elbow singularity (arm {shape}, "
                      f"cos(q2 + {mapping.beta:.4g}) = {kappa:.9f}): the CM cannot move radially from there at "
                      f"rest, so no CM-optimal motion {'starts' if role == 'start' else 'ends'} there")
            fallback, refusal = InfeasibleError, InvalidStartError if role == "start" else InvalidGoalError
            excluded = "and {}; choose a configuration with the elbow bent"
        elif request.branch is None:
            reason = mapping.branch_switch(request.q_start, request.q_goal)
            fallback = refusal = GoalUnreachableError
            excluded = ("and switching branches needs the joint-path strategies, which this request excludes ({}); "
                        "use that goal, plan through an intermediate configuration, or drop the CM-only options")
        else:
            return
        try:
            _check_retiming_applies(request, "the joint-path strategies", minimum_time=True)
        except NotApplicable as exc:
            raise refusal(f"{reason}, {excluded.format(exc)}") from None
        raise fallback(reason)

    @staticmethod
    def _global_reference(request, trajectory, waypoints, repair, last_path):
        """The null-space reference way-points: the SCP joint path (:mod:`.joint_path`) along this
        CM trajectory, through the repair's way-points that lie on it. InfeasibleError when
        no joint path within the limits follows the CM path (the re-timing strategy takes over).

        Returns (way-points, the SCP path for the next warm start)."""
        robot, total = request.robot, trajectory.duration
        grid = np.linspace(0.0, total, DEFAULT_INTERVALS + 1)
        extra = np.array([w[0] for w in waypoints[1:-1]], dtype=float)
        if extra.size:
            keep = np.min(np.abs(grid[1:-1, None] - extra[None, :]), axis=1) > 0.25 * total / DEFAULT_INTERVALS
            grid = np.sort(np.concatenate([grid[:1], grid[1:-1][keep], extra, grid[-1:]]))
        targets = trajectory.sample(grid)[0]
        if last_path is not None:
            spline = cubic_spline(last_path.times, last_path.q, "not-a-knot")
            q_init = spline(np.clip(grid, last_path.times[0], last_path.times[-1]))
        else:
            q_init = straight_joint_line(grid, request.q_start, request.q_goal)
        q_init[0], q_init[-1] = request.q_start, request.q_goal
        fixed = [0, len(grid) - 1]
        for t_w, q_w in waypoints[1:-1]:
            k = int(np.argmin(np.abs(grid - t_w)))
            q_init[k] = q_w
            if np.linalg.norm(robot.cm_position(q_w) - targets[k]) <= CM_PATH_TOLERANCE:
                fixed.append(k)
        path = optimise_joint_path(robot, grid, targets, q_init, fixed, deadline=request.budget.deadline)
        if len(waypoints) == 2 and not repair.vias:
            request.near_optimal_path = path.q
        request.diagnostics["joint_path_iterations"] = request.diagnostics.get("joint_path_iterations", 0) + path.iterations
        if not path.on_cm_path:
            k = int(np.argmax(path.cm_error))
            raise InfeasibleError(
                f"no joint path of robot '{robot.name}' within its joint limits (margin {LIMIT_MARGIN} rad) was found "
                f"whose CM follows the CM path: at t = {grid[k]:.4g} s the closest one the SCP found (a local method) "
                f"keeps the CM {path.cm_error[k]:.3g} m from the target {np.round(targets[k], 6).tolist()} m"
            )
        return list(zip(path.times, path.q)), path

    @staticmethod
    def _plan_cm(request, vias):
        options = request.options
        problem = CMProblem(
            start=request.c_start, goal=request.c_goal,
            duration=request.duration - (0.0 if options.minimum_time else request.window),
            vias=tuple(vias), mass=request.robot.total_mass, gravity=request.gravity_cm, jerk_limit=options.jerk_limit,
        )
        if options.minimum_time:
            cm_plan = minimum_time(problem, options.peak_force_limit, request.planner_options, request.cm_backend)
            if cm_plan.feasible:
                # the next plan's first guess: the vias a repair derives from this plan have their
                # windows on its time line (a window past the first guess is an invalid problem)
                request.duration = float(cm_plan.duration)
            return cm_plan
        return plan(problem, request.planner_options, request.cm_backend)

    @staticmethod
    def _first_collision(request, t_out, q, qd, qdd, c, cd):
        checker = request.checker
        run = checker.first_collision_span(t_out, q, qd, qdd, request.options.collision_check_rate_hz)
        if run is None:
            return None
        t_first, t_last, q_mid = run
        middle_time = 0.5 * (t_first + t_last)
        k_mid = int(np.clip(np.searchsorted(t_out, middle_time), 0, len(t_out) - 1))
        pairs = checker.colliding_pairs(q_mid)
        named = checker.describe_contacts(q_mid)
        description = f"collision from t = {t_first:.4g} s to {t_last:.4g} s" + (
            f" ({named})" if named else "")
        return Collision(float(t_out[k_mid]), k_mid, c[k_mid], cd[k_mid], q[k_mid], tuple({b for _, b in pairs}),
                         description)


def joint_limits_of(request):
    """The request's joint limits (``options.joint_limits``, default the URDF's, no acceleration limits)."""
    limits = request.options.joint_limits
    return JointLimits.from_robot(request.robot) if limits is None else limits


def _straight_blocked(request) -> bool:
    """Whether the straight joint line from start to goal meets a box or the robot (looked at once per request)."""
    if request.straight_blocked is None:
        request.straight_blocked = straight_line_blocked(request.checker, request.q_start, request.q_goal)
    return request.straight_blocked


def _retimed_plan(request, waypoints, label, check=True, peak_bar=None):
    """``waypoints`` (K, nq) re-timed force-minimally and checked against the boxes: a JointPlan,
    or NoCollisionFreePlanError naming the collision (InfeasibleError from the re-timing).
    ``check`` False leaves the collision check to the caller (:func:`_collision_of`). ``peak_bar``
    (N): the caller refuses a plan whose peak is not below it (the re-timing may then report the
    output samples' peak alone, see :func:`.retiming.retime_min_peak_force`)."""
    options = request.options
    path = waypoints if hasattr(waypoints, "path_interval") else np.asarray(waypoints, dtype=float)
    if options.minimum_time:  # the shortest timing within the force limit (RetimedPath only)
        retimed = minimum_time_retiming(request.robot, path, options.peak_force_limit, request.gravity,
                                        joint_limits_of(request), options.output_rate_hz,
                                        check=lambda: request.budget.check("re-timing a joint path for minimum time"))
    else:
        retimed = retime_min_peak_force(request.robot, path, request.duration,
                                        request.gravity, joint_limits_of(request), options.output_rate_hz,
                                        peak_bar=peak_bar)
    joint_plan = _joint_plan_of(retimed)
    if check:
        collision = _collision_of(request, joint_plan, label)
        if collision is not None:
            raise collision
    return joint_plan


def _joint_plan_of(retimed) -> JointPlan:
    """The JointPlan of a re-timing (:class:`.retiming.Retiming`): its samples and their RNEA peak."""
    samples = retimed.trajectory
    empty = np.zeros(0)
    return JointPlan(samples.t, samples.positions, samples.velocities, samples.accelerations, None, (), (),
                     empty, empty, peak_force=retimed.peak_base_force)  # RNEA on these samples


def _collision_of(request, joint_plan, label):
    """None if ``joint_plan`` (its controller interpolation, certified between the fine samples) is
    clear of the boxes and the robot itself, else the NoCollisionFreePlanError naming the collision."""
    run = request.checker.first_collision_span(joint_plan.t, joint_plan.q, joint_plan.qd, joint_plan.qdd,
                                               request.options.collision_check_rate_hz)
    return _collision_from_run(request, run, label)


def _collision_from_run(request, run, label):
    """None for ``run`` None, else the NoCollisionFreePlanError naming the collision of a re-timed path
    (``run``: ``(t_first, t_last, q_middle)`` of :meth:`.obstacles.CollisionChecker.first_collision_span`)."""
    if run is None:
        return None
    t_first, t_last, q_middle = run
    named = request.checker.describe_contacts(q_middle)
    return NoCollisionFreePlanError(
        f"the re-timed {label} collides from t = {t_first:.4g} s to {t_last:.4g} s"
        + (f": {named}" if named else "")
    )


def peak_base_force(request, joint_plan) -> float:
    """Peak base force (N, RNEA) of ``joint_plan`` at its samples (the re-timing's, where it computed it)."""
    if joint_plan.peak_force is not None:
        return float(joint_plan.peak_force)
    return base_wrench(request.robot, joint_plan.t, joint_plan.q, joint_plan.qd, joint_plan.qdd,
                       request.gravity).peak_force


def _densified(waypoints, pieces=DENSIFY_PIECES):
    """The polyline through ``waypoints`` (K, nq) with every segment cut into ``pieces`` equal
    pieces: the re-timing's spline through it hugs the polyline, so it keeps inside the limit
    margin that the way-points keep."""
    waypoints = np.asarray(waypoints, dtype=float)
    index = np.arange(len(waypoints))
    fine = np.linspace(0.0, len(waypoints) - 1.0, pieces * (len(waypoints) - 1) + 1)
    return np.column_stack([np.interp(fine, index, waypoints[:, j]) for j in range(waypoints.shape[1])])


def _blocked_way_point(request, waypoints, label):
    """NoCollisionFreePlanError naming the contact where the polyline through ``waypoints`` (K, nq),
    cut into at least :data:`SCREEN_POINTS` pieces, is in collision at one of their ends, else None.
    The spline of the re-timing passes through every one of those points (and its timed motion
    does, to the interpolation's precision), so such a path need not be re-timed to be refused."""
    waypoints = np.asarray(waypoints, dtype=float)
    points = _densified(waypoints, max(1, -(-SCREEN_POINTS // max(1, len(waypoints) - 1))))
    index = request.checker.first_collision(points)
    if index < 0:
        return None
    named = request.checker.describe_contacts(points[index])
    return NoCollisionFreePlanError(
        f"the {label} is in collision at {100.0 * index / (len(points) - 1):.0f} % of its way-points"
        + (f": {named}" if named else "")
    )


def _check_retiming_applies(request, name, minimum_time=False):
    """NotApplicable for requests that constrain the CM plan itself; ``minimum_time`` True: the
    strategy also serves minimum-time requests (the shortest timing of its path within the force limit)."""
    options = request.options
    if options.minimum_time and not minimum_time:
        raise NotApplicable(f"{name}: minimum_time maneuvers are CM-optimal or along a fixed joint path only")
    if request.user_vias is not None:
        raise NotApplicable(f"{name}: the caller's CM vias constrain the CM plan only")
    if options.jerk_limit is not None:
        raise NotApplicable(f"{name}: the CM jerk limit constrains the CM plan only")


class RetimedPath:
    """A fixed joint path near the CM-optimal one, re-timed to minimise the peak base force."""

    name = "retimed_path"

    def __call__(self, request: ManeuverRequest) -> JointPlan:
        _check_retiming_applies(request, self.name, minimum_time=True)
        request.budget.check("before re-timing a joint path")
        tick = time.perf_counter()
        candidates = []
        if not isinstance(request.mapping, TwoJointPlanarMapping):
            if request.near_optimal_path is None:
                request.near_optimal_path = self._near_optimal_path(request)
            candidates.append((_densified(request.near_optimal_path), "joint path nearest the CM-optimal one"))
        candidates.append((np.vstack([request.q_start, request.q_goal]), "straight joint line"))
        best, failures = None, []
        for waypoints, label in candidates:
            request.budget.check("re-timing a joint path")
            blocked = _blocked_way_point(request, waypoints, label)
            if blocked is not None:  # the path itself meets a box: no timing of it is clear
                failures.append(blocked)
                continue
            try:
                joint_plan = _retimed_plan(request, waypoints, label)
            except (NoCollisionFreePlanError, InfeasibleError) as exc:
                failures.append(exc)
                continue
            except InvalidRequestError as exc:  # the path's spline leaves the position limits
                failures.append(NoCollisionFreePlanError(f"the {label} leaves the joint limits: {exc}"))
                continue
            # minimum time: the shortest within the force limit wins, else the lowest peak
            peak = float(joint_plan.t[-1]) if request.options.minimum_time else peak_base_force(request, joint_plan)
            if best is None or peak < best[0]:
                best = (peak, joint_plan, label)
        request.timings["retiming_s"] = request.timings.get("retiming_s", 0.0) + time.perf_counter() - tick
        if best is None:
            if request.options.minimum_time and any(isinstance(exc, InfeasibleError) for exc in failures):
                raise next(exc for exc in failures if isinstance(exc, InfeasibleError))  # the limit is out of reach
            if all(isinstance(exc, InfeasibleError) for exc in failures):
                options = request.options
                fastest = min(shortest_duration(request.robot, waypoints, joint_limits_of(request), options.output_rate_hz)
                              for waypoints, _ in candidates)
                request.too_short = True  # a longer sampled path would not fit either
                # at the time-optimal duration itself the force bound grows without limit: ask for a little more
                fastest = math.ceil(fastest * (1.0 + SHORTEST_DURATION_MARGIN) * 1000.0) / 1000.0
                raise InfeasibleError(
                    f"duration {request.duration:.6g} s is too short for the joint limits along the joint paths "
                    f"tried; the shortest that fits is {fastest:.3f} s ({100 * SHORTEST_DURATION_MARGIN:.0f} % above "
                    f"the time-optimal motion under the joint limits)"
                )
            raise next(exc for exc in failures if not isinstance(exc, InfeasibleError))
        request.diagnostics["retimed_path"] = best[2]
        return best[1]

    @staticmethod
    def _near_optimal_path(request):
        """SCP way-points whose CM follows the via-free CM-optimal path as closely as the limits allow."""
        grid = np.linspace(0.0, request.duration, DEFAULT_INTERVALS + 1)
        fraction = grid / request.duration
        # rest-to-rest bang-bang progress along the straight CM line (the via-free optimum without gravity)
        progress = np.where(fraction < 0.5, 2.0 * fraction**2, 1.0 - 2.0 * (1.0 - fraction) ** 2)
        targets = request.c_start[None, :] + progress[:, None] * (request.c_goal - request.c_start)[None, :]
        path = optimise_joint_path(request.robot, grid, targets, straight_joint_line(grid, request.q_start, request.q_goal),
                                   [0, DEFAULT_INTERVALS], deadline=request.budget.deadline)
        request.diagnostics["retimed_path_cm_error"] = float(path.cm_error.max())
        return path.q


def _smoothed_winner(request, pool, limits, smooth=True):
    """The pool's winner (:meth:`_CandidatePool.best`) and, with ``smooth``, its plan smoothed
    (:func:`_smoothed`): ``(winner or None, (plan, report, seconds) or None)``. With a sampling worker
    free, each candidate's certified check is made there while the smoothing of that candidate
    begins here (the lowest re-timed candidate is almost always clear: on the first 20 UR5 box scenes
    of the random benchmark every first one was); a candidate that collides has its smoothing dropped
    and the pool goes on as without the worker. The same winner and the same smoothed plan."""
    checks = _motion_checks(request) if smooth else None
    if checks is None:
        winner = pool.best()
        return winner, (None if winner is None or not smooth else
                        _smoothed(request, winner[0], winner[2], winner[4].path, limits))
    smoothed = None
    pool.tasks = checks  # the next waiting candidate's re-timing made in the worker meanwhile
    try:
        while True:
            candidate = pool.next_check()
            if candidate is None:
                break
            tick = time.perf_counter()
            key = checks.submit(request.checker, candidate[2].t, candidate[2].q, candidate[2].qd, candidate[2].qdd,
                                request.options.collision_check_rate_hz)
            request.timings["retiming_s"] = request.timings.get("retiming_s", 0.0) + time.perf_counter() - tick
            trial = _smoothed(request, candidate[0], candidate[2], candidate[4].path, limits, checks)
            tick = time.perf_counter()
            found, run = checks.answer(key, request.budget.cancelled, patience_s=CHECK_PATIENCE_S)
            collision = (_collision_from_run(request, run, pool.label) if found
                         else _collision_of(request, candidate[2], pool.label))
            request.timings["retiming_s"] = request.timings.get("retiming_s", 0.0) + time.perf_counter() - tick
            pool.settle(candidate, collision)
            if collision is None:
                smoothed = (candidate, trial)
    finally:
        pool.tasks = None
        checks.close()
    winner = pool.winner
    if winner is None:
        return None, None
    if smoothed is None or smoothed[0] is not winner:  # (not seen: the first clear candidate stands)
        return winner, _smoothed(request, winner[0], winner[2], winner[4].path, limits)
    return winner, smoothed[1]


def _sampling_workers(request):
    """The request's :class:`.sampling_workers.SamplingWorkers` (``options.sampling_workers``, None: one per
    further core), or None."""
    count = request.options.sampling_workers
    return workers_for(request.robot, default_worker_count(SAMPLING_SEEDS) if count is None else count)


def _motion_checks(request):
    """A :class:`.sampling_workers.MotionChecks` session on a free sampling worker, or None."""
    workers = _sampling_workers(request)
    return workers.motion_checks() if workers is not None else None


def _smoothed(request, peak, joint_plan, path, limits, checks=None):
    """The plan along ``path`` (a sampled joint path's spline) with the path reshaped for a lower
    re-timed peak base force (:func:`.path_smoothing.smooth_for_peak_force`); each stepped path is
    re-timed and limit-checked as the sampled ones are, and the plan returned is certified clear of
    the boxes (lazily: the last accepted step first), so it is never worse than ``joint_plan``. With a
    sampling worker free (:meth:`.sampling_workers.SamplingWorkers.motion_checks`) each accepted step's
    certified check is made there while the smoothing goes on (the same answers; here otherwise).
    Returns (plan, report, seconds): the smoothing's diagnostics (peaks before and after, evaluations,
    accepted steps, CPU, why it stopped, the rejected steps) and its wall time, for the caller to file."""
    from peakforce_ros.robot.maneuver import _check_joint_limits  # the pipeline's check (imports this module)

    rejected = {"peak": 0, "timing": 0, "collision": 0}
    own = checks is None  # a session of its own for the accepted steps' certified checks, or the caller's
    checks = _motion_checks(request) if own else checks
    submitted = {}  # id(plan) -> (plan, its check's key in the worker)

    def evaluate(path, below):
        try:
            plan = _retimed_plan(request, path, "smoothed joint path", check=False, peak_bar=below)
            peak = peak_base_force(request, plan)
            if peak >= below:
                rejected["peak"] += 1
                return None  # not worth the checks
            _check_joint_limits(request.robot, limits, plan)
        except (InfeasibleError, InvalidRequestError):
            rejected["timing"] += 1
            return None
        if request.checker.first_collision(plan.q) >= 0:
            # in contact at an output sample (a quick look; the certified check is made lazily): a
            # step into a box is rejected here, so that the trust region shrinks as for any collision
            rejected["collision"] += 1
            return None
        if checks is not None:  # accepted: its certified check starts in the worker now
            submitted[id(plan)] = (plan, checks.submit(request.checker, plan.t, plan.q, plan.qd, plan.qdd,
                                                       request.options.collision_check_rate_hz))
        return peak, plan

    def collision_free(plan):
        found, run = (checks.answer(submitted[id(plan)][1], request.budget.cancelled, patience_s=CHECK_PATIENCE_S)
                      if id(plan) in submitted else (False, None))
        collision = (_collision_from_run(request, run, "smoothed joint path") if found
                     else _collision_of(request, plan, "smoothed joint path"))
        if collision is None:
            return True
        rejected["collision"] += 1
        return False

    tick = time.perf_counter()
    try:
        smoothed = smooth_for_peak_force(request.robot, request.checker, path, joint_plan, peak, request.gravity,
                                         limits, evaluate, deadline=request.budget.deadline,
                                         cancelled=request.budget.cancelled, collision_free=collision_free)
    finally:
        if own and checks is not None:
            checks.close()
    cancelled = request.budget.cancelled
    if cancelled is not None and cancelled.is_set():  # (the smoothing stops at a cancel: the call ends here)
        raise PlanningInterruptedError("planning was cancelled (while smoothing the joint path)")
    seconds = time.perf_counter() - tick
    report = {"initial_peak": smoothed.initial_peak, "peak": smoothed.peak, "evaluations": smoothed.evaluations,
              "accepted": smoothed.accepted, "cpu_s": smoothed.cpu_s, "stopped": smoothed.stopped,
              "rejected": rejected}
    return smoothed.plan, report, seconds


class ClearPathRetimed:
    """The straight joint line pushed clear of the boxes and of the robot itself (:mod:`.clear_path`),
    re-timed and smoothed as a sampled path is, its winner certified clear at the check rate.

    Not in the strategies' order: :func:`.maneuver.plan_maneuver` runs it after :class:`SampledPathRetimed`
    as a rescue, only on gravity-free box requests whose sampled plan has a peak base force more than
    :data:`.maneuver.CLEAR_PATH_RESCUE_FACTOR` above :func:`cm_lower_bound` (or none), and the lower
    peak wins. Diagnostics ``clear_path``: the SCP's clearance (m), iterations and distance queries,
    the re-timed peak before smoothing and the final peak (N)."""

    name = "clear_path"

    def __call__(self, request: ManeuverRequest) -> JointPlan:
        _check_retiming_applies(request, self.name)
        if not request.boxes:
            raise NotApplicable(f"{self.name}: no boxes to push the straight joint line clear of")
        if np.any(request.gravity != 0.0):
            raise NotApplicable(f"{self.name}: its trigger bound is the gravity-free CM optimum")
        if request.options.minimum_time:
            raise NotApplicable(f"{self.name}: a rescue of the peak base force at a fixed duration")
        budget = request.budget
        budget.check("before pushing the straight joint line clear of the boxes")
        tick = time.perf_counter()
        line = straight_joint_line(np.linspace(0.0, 1.0, CLEAR_PATH_INTERVALS + 1), request.q_start, request.q_goal)
        path = clear_joint_path(request.robot, request.checker, line, deadline=budget.deadline)
        request.timings["clear_path_s"] = time.perf_counter() - tick
        found = request.diagnostics["clear_path"] = {"clearance": path.clearance, "iterations": path.iterations,
                                                     "distance_queries": path.distance_queries}
        if not path.clear:
            raise NoCollisionFreePlanError(
                f"the straight joint line pushed clear of the boxes by SCP still comes within "
                f"{-path.clearance:.3g} m past a pair's margin")
        limits = joint_limits_of(request)
        failures = []
        pool = _CandidatePool(request, limits, failures, [], label="clear joint path", peaks_key=None)
        length = polyline_length(path.q)
        pool.add(0, SampledPath(path.q, joint_path(path.q), path.q, 0, path.solve_s, 0.0, path.solve_s, 0,
                                simplified_length=length, length=length, polylines=(path.q,), certified=False))
        best, smoothing = _smoothed_winner(request, pool, limits)
        if best is None:  # e.g. clear at the SCP's check points, not at the certified check's
            raise failures[-1] if failures else NoCollisionFreePlanError("the clear joint path has no timing")
        peak = best[0]
        smoothed, found["smoothing"], seconds = smoothing
        request.timings["clear_path_s"] += seconds
        found["initial_peak"] = peak
        found["peak"] = peak_base_force(request, smoothed)
        return smoothed


def cm_lower_bound(request) -> float:
    """The CM-space lower bound (N) on the peak base force of any rest-to-rest plan of a gravity-free
    request without vias: bang-bang along the straight CM line, ``m 4 |c_goal - c_start| / T^2``."""
    chord = float(np.linalg.norm(request.c_goal - request.c_start))
    return float(request.robot.total_mass) * 4.0 * chord / float(request.duration) ** 2


class SampledPathRetimed:
    """Collision-free joint paths from a sampling planner (OMPL RRTConnect, a few seeds), each shortened
    (:data:`SAMPLING_SHORTEN_S`) and re-timed the same way; the lowest peak base force wins.

    The candidates are checked lazily: each seed's spline through its shortened polyline is re-timed
    first, and only the candidate with the lowest peak is checked against the boxes (its timed
    motion, certified); where it collides, the seed's certified spline (:func:`.sampling.certified_path`:
    refitted through shorter pieces, or through OMPL's simplified polyline) is re-timed instead and
    competes again. The winner is the lowest peak among the collision-free candidates, as if every
    candidate had been checked, at the price of checking about one."""

    name = "sampled_path"

    def __call__(self, request: ManeuverRequest) -> JointPlan:
        _check_retiming_applies(request, self.name, minimum_time=True)
        if request.checker.empty:
            raise NotApplicable(f"{self.name}: nothing to collide with (no boxes, no self-collision pairs)")
        if request.too_short:
            raise NotApplicable(f"{self.name}: the duration is too short for collision-free joint paths already tried")

        budget = request.budget
        budget.check("before sampling a collision-free joint path")
        started = time.perf_counter()
        limits = joint_limits_of(request)
        failures, too_long = [], []
        pool = _CandidatePool(request, limits, failures, too_long)
        request.diagnostics["sampled_seeds"] = 0
        # one look at the straight joint line for all seeds (where it is clear, it is every seed's path)
        straight_blocked = _straight_blocked(request)
        draws = request.seed_draws  # begun before the strategies ran, or now
        if draws is None and straight_blocked:
            draws = request.seed_draws = self.begin_draws(request)
        drawn = self._finished_draws(request, draws) if draws is not None else {}
        for seed in range(SAMPLING_MAX_SEEDS):
            if seed >= SAMPLING_SEEDS and (pool.best() is not None or not too_long):
                break  # further seeds only while every path found is too long for the duration
            if seed and not straight_blocked:
                break  # every seed's path is the clear straight joint line
            draw = drawn.pop(seed, None)
            if draw is not None:  # drawn beside the others (see begin_draws), the same path
                if draw.skipped:
                    break  # less than SAMPLING_MIN_SHARE_S was left for it
                request.diagnostics["sampled_seeds"] = seed + 1
                sampled, error, share, seconds = draw.sampled, draw.error, draw.share, draw.seconds
                if error is not None and not isinstance(error, NoCollisionFreePlanError):
                    raise error
                if sampled is not None and sampled.path is None:
                    sampled = dataclasses.replace(sampled, path=joint_path(sampled.waypoints))
            else:
                # the first seed has the whole sampling budget; further ones only what it left over
                share = SAMPLING_BUDGET_S - (time.perf_counter() - started) if seed else SAMPLING_BUDGET_S
                share = min(share, budget.remaining())
                if seed and (share < SAMPLING_MIN_SHARE_S or budget.remaining() < SAMPLING_MIN_SHARE_S):
                    break
                budget.check("before sampling a collision-free joint path")
                request.diagnostics["sampled_seeds"] = seed + 1
                tick = time.perf_counter()
                sampled = error = None
                try:
                    sampled = sample_collision_free_path(request.robot, request.checker, request.q_start,
                                                         request.q_goal, share, seed=seed, limits=limits,
                                                         shorten_s=SAMPLING_SHORTEN_S, certify=False,
                                                         cancelled=budget.cancelled, straight_blocked=straight_blocked)
                except NoCollisionFreePlanError as exc:
                    error = exc
                finally:
                    seconds = time.perf_counter() - tick
                    request.timings["sampling_s"] = request.timings.get("sampling_s", 0.0) + seconds
            if error is not None:
                failures.append(error)
                used_budget = seconds >= SAMPLING_EXHAUSTED * share
                if used_budget and not any(isinstance(e, InfeasibleError) for e in failures) and pool.best() is None:
                    break  # RRTConnect used its whole budget and found nothing: another seed would not either
                continue
            pool.add(seed, sampled)
        # the smoothing lowers the peak at a fixed duration (not for minimum time)
        best, smoothing = _smoothed_winner(request, pool, limits, smooth=not request.options.minimum_time)
        if best is None:
            if too_long:  # a collision-free path that is too slow says more than a sampling failure
                raise self._too_long(request, too_long, limits)
            raise failures[0]
        _, _, joint_plan, seed, sampled = best
        request.diagnostics["sampled_waypoints"] = len(sampled.waypoints)
        request.diagnostics["sampled_length"] = sampled.length  # rad, the polyline the spline follows
        request.diagnostics["sampled_seed"] = seed
        request.diagnostics["sampled_candidates_checked"] = pool.checked
        if smoothing is None:
            return joint_plan
        smoothed, request.diagnostics["smoothing"], request.timings["smoothing_s"] = smoothing
        return smoothed

    @classmethod
    def begin_draws(cls, request):
        """Begin the first SAMPLING_SEEDS seeds' draws in worker processes (:mod:`.sampling_workers`,
        ``options.sampling_workers``), where this strategy applies and the straight joint line is
        blocked (at one of the quick look's points, :func:`.sampling.straight_line_screen`; the full
        check is left to the strategy): the :class:`.sampling_workers.SeedDraws`, or None (no workers,
        or busy). Called before the strategies run (:func:`.maneuver.plan_maneuver`), the workers draw
        while the CM-optimal and fixed-path strategies try; the caller closes them when this strategy
        does not run. The sampling budget starts now."""
        try:
            _check_retiming_applies(request, cls.name, minimum_time=True)
        except NotApplicable:
            return None
        if request.checker.empty:
            return None
        if request.straight_blocked is None and straight_line_screen(request.checker, request.q_start, request.q_goal):
            request.straight_blocked = True  # (where the quick look finds no contact, the strategy looks closer)
        if not request.straight_blocked:
            return None
        workers = _sampling_workers(request)
        if workers is None:
            return None
        return workers.begin(request.checker, request.q_start, request.q_goal, range(SAMPLING_SEEDS),
                             SAMPLING_BUDGET_S, SAMPLING_MIN_SHARE_S, joint_limits_of(request), SAMPLING_SHORTEN_S,
                             request.budget.deadline)

    @staticmethod
    def _finished_draws(request, draws):
        """{seed: SeedDraw} of the begun ``draws`` (the seeds no worker took drawn here; they are closed
        then): the same paths as the loop draws one after the other."""
        tick = time.perf_counter()
        drawn = draws.finish(request.robot, request.checker, request.budget.cancelled)
        request.timings["sampling_s"] = request.timings.get("sampling_s", 0.0) + time.perf_counter() - tick
        request.diagnostics["sampling_workers"] = draws.workers
        request.diagnostics["sampling_worker_seeds"] = sum(draw.in_worker for draw in drawn)
        return {draw.seed: draw for draw in drawn}

    @staticmethod
    def _too_long(request, paths, limits):
        """InfeasibleError for collision-free sampled ``paths`` that are all too long for the duration:
        the duration in which the fastest of them fits (a shorter collision-free path may exist)."""
        options = request.options
        fastest = min(shortest_duration(request.robot, path, limits, options.output_rate_hz) for path in paths)
        fastest = math.ceil(fastest * (1.0 + SHORTEST_DURATION_MARGIN) * 1000.0) / 1000.0
        return InfeasibleError(
            f"duration {request.duration:.6g} s is too short for the joint limits along every collision-free joint "
            f"path found ({len(paths)} sampled by RRTConnect, {request.diagnostics['sampled_seeds']} seeds; the "
            f"straight joint line and the path nearest the CM-optimal one collide); the fastest of them fits in "
            f"{fastest:.3f} s ({100 * SHORTEST_DURATION_MARGIN:.0f} % above its time-optimal motion)"
        )


class _CandidatePool:
    """The sampled strategy's candidates (see :class:`SampledPathRetimed`): re-timed, limit-checked,
    ordered by peak; checked against the boxes only when they could win (:meth:`best`).

    Without gravity a candidate is re-timed only when it could win as well: each path added first gets
    a lower bound on its re-timed peak (:func:`_peak_lower_bound`), and the paths are re-timed in order
    of their bounds, until the lowest bound left is above the peak of the collision-free winner. The
    winner is the same as with every candidate re-timed."""

    def __init__(self, request, limits, failures, too_long, label="sampled joint path", peaks_key="sampled_peaks"):
        self.request, self.limits, self.failures, self.too_long = request, limits, failures, too_long
        self.label, self.peaks_key = label, peaks_key
        self.pending = []  # heap of (peak, order, joint plan, seed, SampledPath)
        self.waiting = []  # heap of (lower bound on the peak, order, seed, SampledPath): not yet re-timed
        self.winner = None  # the lowest collision-free candidate so far, same tuple as pending's
        self.checked = 0
        self._order = 0
        self.tasks = None  # a MotionChecks session: the next candidate's re-timing is made there meanwhile
        self._in_worker = {}  # order -> the key of its re-timing in the worker
        self._last_retiming_s = 0.05  # how long one took here: how long to wait for the worker's

    def add(self, seed, sampled):
        """Queue ``sampled`` (a SampledPath, certified or not) for its re-timing (:meth:`best` re-times
        the paths that could win)."""
        bound = 0.0 if self.request.options.minimum_time else _peak_lower_bound(self.request, sampled.path, self.limits)
        heapq.heappush(self.waiting, (bound, self._order, seed, sampled))
        self._order += 1

    def _retime_next_in_worker(self):
        """With a worker session (:attr:`tasks`), start the re-timing of the path that waits next (the
        one :meth:`next_check` may want after the one it re-times now) in the worker; the same timing
        as made here (:func:`.retiming.retime_min_peak_force` of the same spline)."""
        if self.tasks is None or not self.waiting or self.request.options.minimum_time:
            return
        _, order, _, sampled = self.waiting[0]
        if order in self._in_worker:
            return
        request = self.request
        key = self.tasks.submit_retiming(sampled.waypoints, request.duration, request.gravity,
                                         joint_limits_of(request), request.options.output_rate_hz)
        if key is not None:
            self._in_worker[order] = key

    def _retime(self, order, seed, sampled):
        """Re-time ``sampled`` and queue it: too long for the duration or breaking a limit on the
        controller's interpolation, it is a failure; an uncertified spline leaving the position limits
        is replaced by the certified one."""
        from peakforce_ros.robot.maneuver import _check_joint_limits  # the pipeline's check (imports this module)

        request = self.request
        tick = time.perf_counter()
        try:
            retimed = None
            if order in self._in_worker:  # begun there while the one before was re-timed here
                found, retimed = self.tasks.answer(self._in_worker.pop(order), request.budget.cancelled,
                                                   patience_s=self._last_retiming_s)
                if isinstance(retimed, Exception):
                    raise retimed
                retimed = retimed if found else None
            local = time.perf_counter()
            joint_plan = (_retimed_plan(request, sampled.path, self.label, check=False) if retimed is None
                          else _joint_plan_of(retimed))
            if retimed is None:
                self._last_retiming_s = time.perf_counter() - local
        except InfeasibleError as exc:
            self.failures.append(exc)  # too slow for the duration: another sampled path may not be
            if not request.options.minimum_time:  # (minimum time: the force limit is out of reach on this path)
                self.too_long.append(sampled.path)
            return
        except InvalidRequestError as exc:  # the spline leaves the position limits
            if sampled.certified:
                self.failures.append(NoCollisionFreePlanError(f"the {self.label} leaves the joint limits: {exc}"))
            else:
                self._certify(seed, sampled)
            return
        finally:
            request.timings["retiming_s"] = request.timings.get("retiming_s", 0.0) + time.perf_counter() - tick
        try:
            # the pipeline checks the winner on the controller's interpolation: a candidate whose
            # interpolation breaks a limit must not win over one that keeps them
            _check_joint_limits(request.robot, self.limits, joint_plan)
        except InfeasibleError as exc:
            self.failures.append(exc)
            return
        peak = peak_base_force(request, joint_plan)
        if self.peaks_key is not None:
            request.diagnostics.setdefault(self.peaks_key, []).append((seed, peak))
        # minimum time: the shortest within the force limit wins, else the lowest peak
        key = float(joint_plan.t[-1]) if request.options.minimum_time else peak
        heapq.heappush(self.pending, (key, order, joint_plan, seed, sampled))

    def _certify(self, seed, sampled):
        """Queue the certified spline of ``sampled`` instead (a failure when there is none)."""
        tick = time.perf_counter()
        try:
            certified = certified_path(self.request.robot, self.request.checker, sampled, self.limits, label=self.label)
        except NoCollisionFreePlanError as exc:
            self.failures.append(exc)  # e.g. no spline through this seed's path stays clear: another seed's may
            return
        finally:
            self.request.timings["sampling_s"] = self.request.timings.get("sampling_s", 0.0) + time.perf_counter() - tick
        self.add(seed, certified)

    def best(self):
        """The collision-free candidate with the lowest peak of those added, or None: the paths whose
        bound is below the winner so far are re-timed, the re-timed ones below it checked, lowest first."""
        while True:
            candidate = self.next_check()
            if candidate is None:
                return self.winner
            tick = time.perf_counter()
            collision = _collision_of(self.request, candidate[2], self.label)
            self.request.timings["retiming_s"] = (self.request.timings.get("retiming_s", 0.0)
                                                  + time.perf_counter() - tick)
            self.settle(candidate, collision)

    def next_check(self):
        """Re-time the paths that could win until the next step is a candidate's certified check: that
        candidate (taken out; :meth:`settle` gives its check's answer), or None when the winner stands."""
        while True:
            waiting = self.waiting[0][0] if self.waiting else math.inf
            pending = self.pending[0][0] if self.pending else math.inf
            if not self.waiting and not self.pending:
                return None
            if self.winner is not None and min(waiting, pending) >= self.winner[0]:
                return None  # (a bound equal to the winner's peak: its peak is not lower)
            if self.waiting and waiting <= pending:
                _, order, seed, sampled = heapq.heappop(self.waiting)
                self._retime_next_in_worker()
                self._retime(order, seed, sampled)
                continue
            self.checked += 1
            return heapq.heappop(self.pending)

    def settle(self, candidate, collision):
        """The answer of :meth:`next_check`'s ``candidate``'s certified check: None (clear: the winner so
        far) or its NoCollisionFreePlanError (its certified spline competes instead, if it has one)."""
        if collision is None:
            self.winner = candidate
            return
        self.failures.append(collision)
        _, _, _, seed, sampled = candidate
        if not sampled.certified:
            self._certify(seed, sampled)


#: Points of the joint path at which :func:`_peak_lower_bound` evaluates the CM path, the fraction of the
#: bound kept (the peak is RNEA's at the output samples, the bound one on the motion through these points)
#: and the relative tolerance of its bisection (the bound returned is the lower end). On the 799 sampled and
#: clear-path candidates of the random benchmark's 100 UR5 and 100 Panda box scenes (seed 1) the bound kept at
#: 0.95 is at most 0.92 of the candidate's re-timed peak (0.9 re-timed 441 of them, 0.95 re-times 372, the
#: same winners).
BOUND_POINTS = 101
BOUND_SAFETY = 0.95
BOUND_TOLERANCE = 1e-3


def _peak_lower_bound(request, path, limits=None) -> float:
    """A lower bound (N) on the peak base force of any rest-to-rest timing of the joint ``path`` (a
    toppra spline, rad) in the request's duration, without gravity (0 with it).

    At BOUND_POINTS points of the path (parameter s) Pinocchio's ``centerOfMass`` with ``q'(s)`` and
    ``q''(s)`` in place of the joint velocity and acceleration gives the CM's ``c``, ``c'`` and ``c''``
    (m, base frame). Any timing's CM acceleration has a tangential part ``d(v^2)/dsigma / 2`` (v the CM
    speed, sigma the arc length of the CM path, summed over its chords) and a normal part ``kappa v^2``
    (kappa = ``|c''_perp| / |c'|^2``, 1/m); a peak ``A`` (m/s^2) bounds both, and the joint velocity
    limits (``limits``, default the request's) bound v by ``|c'| min_j v_j / |q'_j|``. The fastest
    motion under those bounds (v^2 rising and falling by at most 2 A per metre, below
    ``min(joint ceiling, A / kappa)``, at rest at both ends) takes longer as A shrinks; the least A for
    which it takes at most T is found by bisection from ``4 l / T^2`` (the tangential part alone over
    the length l, what bounds a straight path), times the total mass, times BOUND_SAFETY. On 799 sampled
    and clear-path candidates of the random benchmark's UR5 and Panda box scenes the bound is 0.85 of the
    re-timed peak (median, at most 0.92); the tangential part alone gave about 0.5 of it (at most 0.8)."""
    if np.any(request.gravity != 0.0):
        return 0.0
    robot = request.robot
    limits = joint_limits_of(request) if limits is None else limits
    model, data = robot.model, robot.model.createData()
    s0, s1 = path.path_interval
    s = np.linspace(s0, s1, BOUND_POINTS)
    q, dq, ddq = path(s), path(s, 1), path(s, 2)
    c, c1, c2 = (np.empty((BOUND_POINTS, 3)) for _ in range(3))
    for i in range(BOUND_POINTS):
        pin.centerOfMass(model, data, q[i], dq[i], ddq[i], False)
        c[i], c1[i], c2[i] = data.com[0], data.vcom[0], data.acom[0]
    chords = np.linalg.norm(np.diff(c, axis=0), axis=1)
    sigma = np.concatenate(([0.0], np.cumsum(chords)))
    duration = float(request.duration)
    low = 4.0 * float(sigma[-1]) / duration**2  # m/s^2: the tangential part alone
    speed = np.linalg.norm(c1, axis=1)  # |c'|, m per unit of s
    moving = speed > 1e-9
    tangent = np.where(moving[:, None], c1 / np.where(moving, speed, 1.0)[:, None], 0.0)
    normal = np.linalg.norm(c2 - np.sum(c2 * tangent, axis=1)[:, None] * tangent, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(np.abs(dq) > 0.0, limits.velocity[None, :] / np.abs(dq), np.inf).min(axis=1)
        joint_ceiling = (speed * rate) ** 2  # (m/s)^2
        turn_ceiling = np.where(moving, np.where(normal > 0.0, speed**2 / normal, np.inf), 0.0)  # 1 / kappa, m

    def fastest(peak):
        """Duration (s) of the fastest motion along the CM path with both parts at most ``peak``."""
        ceiling = np.minimum(joint_ceiling, peak * turn_ceiling)
        ceiling[0] = ceiling[-1] = 0.0
        ramp = 2.0 * peak * sigma
        rising = ramp + np.minimum.accumulate(ceiling - ramp)
        falling = np.minimum.accumulate((ceiling + ramp)[::-1])[::-1] - ramp
        v = np.sqrt(np.maximum(np.minimum(rising, falling), 0.0))
        pace = v[:-1] + v[1:]
        with np.errstate(divide="ignore"):
            return float(np.sum(np.where(chords > 0.0, 2.0 * chords / pace, 0.0)))

    if not low > 0.0 or fastest(low) <= duration:
        return BOUND_SAFETY * robot.total_mass * low
    high = 2.0 * low
    for _ in range(40):
        if fastest(high) <= duration:
            break
        high *= 2.0
    else:  # no peak fits (a standstill of the CM on the way): the tangential part alone
        return BOUND_SAFETY * robot.total_mass * low
    while high - low > BOUND_TOLERANCE * high:
        middle = 0.5 * (low + high)
        if fastest(middle) > duration:
            low = middle
        else:
            high = middle
    return BOUND_SAFETY * robot.total_mass * low
