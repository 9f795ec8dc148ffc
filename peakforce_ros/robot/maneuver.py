"""Robot maneuvers: joint start/goal + obstacle boxes -> CM plan -> joint trajectory + base wrench.

Pipeline of :func:`plan_maneuver`:

1. Validate the input (joint vectors, duration, boxes, options); start or goal closer than the
   margin to a box -> StartInCollisionError / GoalInCollisionError.
2. Plan the CM motion (``cm_planner``, ZOH) for ``T - w`` and average it over ``w = 1 /
   output_rate_hz`` (see :mod:`.cm_trajectory`): an acceleration-continuous CM trajectory of
   duration ``T`` whose peak never exceeds the plan's.
3. Map it to joints (:mod:`.cm_mapping`): closed form for planar 2-joint arms, null-space
   projection for the others.
4. Collision check of the controller's quintic interpolation of the output: each sample
   interval certified by a swept-distance bound, or checked at ``collision_check_rate_hz``
   (1 kHz default) where the bound is not met.
5. On a collision, take the middle of the first colliding run of samples (time t_c, CM c_c):
   a. redundant arms first try the free lever: a configuration with the same CM
      (null-space motion, no change in base force) that is clear of the boxes with an extra
      clearance; it becomes a way-point of the null-space reference at t_c and the mapping
      is redone with the same CM plan;
   b. otherwise (planar 2-joint arms, or no such configuration), if the collision lies within
      ``STRENGTHEN_WINDOW * T`` of a via derived earlier, that via is pushed further out along
      its direction (two search steps) and the CM is re-planned;
   c. else a new CM via is derived: points ``c_c + r d`` for directions d orthogonal to the CM
      path (2-D: both normals; 3-D: eight) and growing r, ordered by how far d points away
      from the colliding box; the first point with a collision-free configuration (extra
      clearance ``DERIVED_CLEARANCE``) gives ``ViaConstraint(c_c + r d, kind="at_least",
      direction=d)`` (the paper's d_obs/h_obs, generalised: the CM must cross the ray from
      that point along d). It is inserted in time order; earlier derived vias are frozen at
      the times the last plan gave them, the new one's time is searched between them (one
      1-D via-time search per re-plan), and the CM is re-planned;
   repeated up to ``max_iterations`` times within ``timeout_s``. Given ``cm_vias`` (the
   paper's form), no vias are derived, but boxes are still checked (and null-space
   way-points still used). The collision check is certified between samples (see
   :meth:`.obstacles.CollisionChecker.motion_collision_run`).
6. Base wrench by RNEA on the output samples (:func:`.wrench.base_wrench`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, minimum_time, plan
from peakforce_ros.cm_planner.methods import make_backend
from peakforce_ros.cm_planner.problem import as_positive_float
from peakforce_ros.errors import (
    GoalInCollisionError,
    InfeasibleError,
    InvalidGoalError,
    InvalidRequestError,
    InvalidStartError,
    NoCollisionFreePlanError,
    PlanningTimeoutError,
    StartInCollisionError,
)
from peakforce_ros.robot.cm_mapping import RedundantMapping, TwoJointPlanarMapping, make_cm_mapping
from peakforce_ros.robot.cm_trajectory import SmoothedCMTrajectory
from peakforce_ros.robot.interpolation import JointTrajectorySamples
from peakforce_ros.robot.obstacles import CollisionChecker, validate_boxes
from peakforce_ros.robot.wrench import WrenchProfile, base_wrench

#: Extra clearance (m, added to the margin) demanded of configurations derived for vias and
#: way-points, as a fraction of the robot's size (``RobotModel.reach_scale``).
DERIVED_CLEARANCE = 0.0125
#: Radial step (fraction of the robot's size) and number of steps of the via search in CM space.
VIA_SEARCH_STEP = 0.025
VIA_SEARCH_STEPS = 40
#: A collision within this fraction of the duration of a derived via pushes that via further out
#: (two search steps along its direction) instead of adding another via.
STRENGTHEN_WINDOW = 0.1
#: Null-space search: perturbation sizes (rad) and samples per size.
NULL_SPACE_SCALES = (0.15, 0.3, 0.6, 1.2)
NULL_SPACE_SAMPLES = 8
#: Repulsive null-space walk: step (rad, largest joint) and number of steps.
NULL_SPACE_WALK_STEP = 0.08
NULL_SPACE_WALK_STEPS = 25


@dataclass(frozen=True)
class ManeuverOptions:
    """Options of :func:`plan_maneuver`.

    ``method``, ``circle_segments``, ``time_steps``, ``via_samples``, ``jerk_limit`` (m/s^3): the
    CM planner's (see ``cm_planner.PlannerOptions``). ``gravity`` (m/s^2, base frame, 3 values).
    ``output_rate_hz``: at least this many joint samples per second (>= 1; also sets the
    averaging window 1/rate). ``collision_margin`` (m, >= 0). ``collision_check_rate_hz``:
    rate of the dense check of the interpolated motion. ``timeout_s``: wall-time budget of the
    whole call. ``max_iterations``: collision-repair iterations. ``cm_vias``: expert CM vias
    (``ViaConstraint``, base frame; planar arms accept CM coordinates or 3-D points) instead of
    derived ones. ``minimum_time`` with ``peak_force_limit`` (N): shortest maneuver within the
    limit (``duration`` is then a first guess).
    """

    method: str = "exact"
    circle_segments: int = 5
    time_steps: int | None = None
    via_samples: int | None = None
    gravity: tuple = (0.0, 0.0, 0.0)
    output_rate_hz: float = 100.0
    collision_margin: float = 0.01
    timeout_s: float = 10.0
    max_iterations: int = 8
    cm_vias: tuple | None = None
    minimum_time: bool = False
    peak_force_limit: float | None = None
    jerk_limit: float | None = None
    collision_check_rate_hz: float = 1000.0

    def validated(self) -> "ManeuverOptions":
        def positive(name, value, minimum=0.0, strict=True):
            try:
                number = float(value)
            except (TypeError, ValueError) as exc:
                raise InvalidRequestError(f"{name} must be a number, got {value!r}") from exc
            ok = number > minimum if strict else number >= minimum
            if not math.isfinite(number) or not ok:
                raise InvalidRequestError(f"{name} must be finite and {'>' if strict else '>='} {minimum}, got {value!r}")
            return number

        positive("output_rate_hz", self.output_rate_hz, 1.0, strict=False)
        positive("collision_check_rate_hz", self.collision_check_rate_hz, 1.0, strict=False)
        positive("collision_margin", self.collision_margin, 0.0, strict=False)
        positive("timeout_s", self.timeout_s)
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) or self.max_iterations < 0:
            raise InvalidRequestError(f"max_iterations must be an integer >= 0, got {self.max_iterations!r}")
        gravity = np.array(self.gravity, dtype=float).reshape(-1)
        if gravity.size != 3 or not np.all(np.isfinite(gravity)):
            raise InvalidRequestError(f"gravity must be 3 finite numbers (m/s^2, base frame), got {self.gravity!r}")
        if self.minimum_time:
            if self.peak_force_limit is None:
                raise InvalidRequestError("minimum_time needs peak_force_limit (N)")
            positive("peak_force_limit", self.peak_force_limit)
        if self.cm_vias is not None:
            for index, via in enumerate(self.cm_vias):
                if not isinstance(via, ViaConstraint):
                    raise InvalidRequestError(f"cm_vias[{index}] must be a ViaConstraint, got {type(via).__name__}")
        # the planner validates the rest
        PlannerOptions(method=self.method, circle_segments=self.circle_segments, time_steps=self.time_steps,
                       via_samples=self.via_samples)
        return self


@dataclass
class ManeuverResult:
    """Result of :func:`plan_maneuver` (SI units; base frame; times from the maneuver start).

    ``trajectory``: joint samples (every ``1/output_rate_hz`` s or closer) from q_start to
    q_goal, at rest at both ends. ``cm_plan``: the planner's plan (duration ``duration - w``,
    CM coordinates). ``base_wrench``: RNEA wrench the arm exerts on the base at the samples.
    ``peak_base_force`` (N) / ``peak_base_torque`` (N m): maxima over the samples.
    ``via_times`` (s, output time), ``via_curve_times`` (s) and ``via_curve_peak_force`` (N):
    the paper's curve for the first via. ``cm_vias``: the vias used, in CM coordinates.
    ``timings`` (s) and ``diagnostics`` (iterations, collision_checks, ...).
    """

    joint_names: list
    trajectory: JointTrajectorySamples
    cm_plan: object
    base_wrench: WrenchProfile
    peak_base_force: float
    peak_base_torque: float
    via_times: tuple
    via_curve_times: np.ndarray
    via_curve_peak_force: np.ndarray
    cm_vias: tuple
    duration: float
    timings: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)

    @property
    def peak_cm_acceleration(self) -> float:
        return float(self.cm_plan.peak_accel)


def _configuration(robot, q, role):
    error = InvalidStartError if role == "start" else InvalidGoalError
    try:
        q = np.array(q, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise error(f"{role} configuration must be numbers: {exc}") from exc
    if q.size != robot.nq:
        raise error(f"{role} configuration has {q.size} values, robot '{robot.name}' has {robot.nq} joints")
    return robot.joint_vector(robot.joint_names, q, role=role)


def _via_in_cm(robot, via):
    position = robot.cm_from_base_frame(via.position)
    direction = None if via.direction is None else robot.cm_from_base_frame(via.direction)
    if direction is not None and np.linalg.norm(direction) < 1e-9:
        raise InvalidRequestError(f"via direction {via.direction.tolist()} has no component in the arm's plane")
    return ViaConstraint(position, via.kind, direction, via.earliest, via.latest)


def _orthogonal_directions(tangent, count3d=8):
    tangent = tangent / np.linalg.norm(tangent)
    if tangent.size == 2:
        normal = np.array([-tangent[1], tangent[0]])
        return [normal, -normal]
    helper = np.eye(3)[int(np.argmin(np.abs(tangent)))]
    e1 = np.cross(tangent, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(tangent, e1)
    angles = 2 * np.pi * np.arange(count3d) / count3d
    return [np.cos(a) * e1 + np.sin(a) * e2 for a in angles]


class _Budget:
    def __init__(self, timeout_s):
        self.deadline = time.monotonic() + timeout_s
        self.timeout_s = timeout_s

    def check(self, stage):
        if time.monotonic() > self.deadline:
            raise PlanningTimeoutError(f"planning took longer than the timeout of {self.timeout_s} s ({stage})")


def plan_maneuver(robot, q_start, q_goal, duration, boxes=(), options=ManeuverOptions()) -> ManeuverResult:
    """Plan a rest-to-rest maneuver from q_start to q_goal (rad, ``robot.joint_names`` order) in
    ``duration`` s that minimises the peak base force and keeps every collision geometry of the
    robot at least ``options.collision_margin`` from every box. See the module docstring.

    Raises InvalidStartError, InvalidGoalError, InvalidObstacleError, InvalidRequestError,
    StartInCollisionError, GoalInCollisionError, GoalUnreachableError, InfeasibleError,
    NoCollisionFreePlanError, PlanningTimeoutError.
    """
    started = time.perf_counter()
    if not isinstance(options, ManeuverOptions):
        raise InvalidRequestError(f"options must be ManeuverOptions, got {type(options).__name__}")
    options = options.validated()
    budget = _Budget(float(options.timeout_s))
    timings = {"cm_plan_s": 0.0, "mapping_s": 0.0, "collision_s": 0.0, "repair_s": 0.0}
    diagnostics = {"iterations": 0, "cm_plans": 0, "derived_vias": 0, "strengthened_vias": 0, "null_space_waypoints": 0}

    q_start = _configuration(robot, q_start, "start")
    q_goal = _configuration(robot, q_goal, "goal")
    if options.minimum_time:
        guess = 1.0 if duration is None else float(duration)
        if not math.isfinite(guess) or guess <= 0.0:
            guess = 1.0
        duration = guess
    else:
        duration = as_positive_float(duration, "duration (s)")
    window = 1.0 / float(options.output_rate_hz)
    if not options.minimum_time and duration <= 2.0 * window:
        raise InvalidRequestError(
            f"duration {duration} s is too short for the output rate {options.output_rate_hz} Hz (needs > {2 * window} s)"
        )
    boxes = validate_boxes(boxes, robot.base_frame)
    checker = CollisionChecker(robot, boxes, options.collision_margin)
    derived_clearance = DERIVED_CLEARANCE * robot.reach_scale
    strict_checker = CollisionChecker(robot, boxes, options.collision_margin + derived_clearance)
    for q, role, error in ((q_start, "start", StartInCollisionError), (q_goal, "goal", GoalInCollisionError)):
        pairs = checker.colliding_pairs(q)
        if pairs:
            details = ", ".join(f"'{geom}' meets box '{box}'" for geom, box in pairs[:4])
            raise error(
                f"{role} configuration {np.round(q, 6).tolist()} rad is within the margin "
                f"{options.collision_margin} m of an obstacle: {details}"
            )

    mapping = make_cm_mapping(robot)
    branch = mapping.check_branches(q_start, q_goal) if isinstance(mapping, TwoJointPlanarMapping) else None
    c_start, c_goal = robot.cm_position(q_start), robot.cm_position(q_goal)
    gravity3 = np.array(options.gravity, dtype=float)
    gravity_cm = robot.cm_basis.T @ gravity3 if np.any(gravity3 != 0.0) else None
    user_vias = None if options.cm_vias is None else tuple(_via_in_cm(robot, v) for v in options.cm_vias)
    vias = list(user_vias or ())
    derived_ids = set()
    via_configurations = {}  # id(via) -> configuration found for it (redundant arms' reference)
    time_waypoints = []  # (fraction of the duration, configuration)
    planner_options = PlannerOptions(
        method=options.method, circle_segments=options.circle_segments, time_steps=options.time_steps,
        via_samples=options.via_samples, discretisation="zoh", deadline=budget.deadline,
    )
    checker.checks = strict_checker.checks = 0
    # one solver backend for all re-plans of this maneuver: the solvers set up for a sparsity
    # pattern (same time steps, same via kinds) are reused when only the via data change
    cm_backend = make_backend(planner_options)

    cm_plan = trajectory = None
    planned_vias = None
    collision_free = False
    last_problem = ""
    for iteration in range(options.max_iterations + 1):
        diagnostics["iterations"] = iteration + 1
        budget.check("before planning the CM motion")
        if planned_vias != _via_key(vias):
            tick = time.perf_counter()
            problem = CMProblem(
                start=c_start, goal=c_goal, duration=duration - (0.0 if options.minimum_time else window),
                vias=tuple(vias), mass=robot.total_mass, gravity=gravity_cm, jerk_limit=options.jerk_limit,
            )
            if options.minimum_time:
                cm_plan = minimum_time(problem, options.peak_force_limit, planner_options, cm_backend)
            else:
                cm_plan = plan(problem, planner_options, cm_backend)
            diagnostics["cm_plans"] += 1
            timings["cm_plan_s"] += time.perf_counter() - tick
            if not cm_plan.feasible:
                if len(vias) > len(user_vias or ()):
                    raise NoCollisionFreePlanError(
                        f"the CM via constraints derived from the boxes cannot be met: {cm_plan.reason}; "
                        f"derived vias {[np.round(v.position, 4).tolist() for v in vias]}"
                    )
                raise InfeasibleError(f"the CM-space problem has no solution: {cm_plan.reason}")
            planned_vias = _via_key(vias)
            trajectory = SmoothedCMTrajectory(cm_plan, c_start, c_goal, window)
            t_out = trajectory.output_times(options.output_rate_hz)
            c, cd, cdd = trajectory.sample(t_out)
        total = trajectory.duration
        via_times_out = [float(x) for x in trajectory.plan_to_output_time(np.array(cm_plan.via_times, dtype=float))]

        tick = time.perf_counter()
        if isinstance(mapping, TwoJointPlanarMapping):
            q, qd, qdd = mapping.joint_trajectory(t_out, c, cd, cdd, q_start, q_goal, branch)
        else:
            waypoints = [(0.0, q_start), (total, q_goal)]
            waypoints += [(fraction * total, qw) for fraction, qw in time_waypoints]
            for via, t_via in zip(vias, via_times_out):
                if id(via) in via_configurations and 0.0 < t_via < total:
                    waypoints.append((t_via, via_configurations[id(via)]))
            q, qd, qdd = mapping.joint_trajectory(t_out, c, cd, cdd, q_start, q_goal, _distinct(waypoints))
        timings["mapping_s"] += time.perf_counter() - tick
        budget.check("after mapping the CM motion to joints")

        tick = time.perf_counter()
        run = checker.motion_collision_run(t_out, q, qd, qdd, options.collision_check_rate_hz)
        timings["collision_s"] += time.perf_counter() - tick
        if run is None:
            collision_free = True
            break
        t_run, q_run, first, last = run
        middle_time = 0.5 * (t_run[first] + t_run[last])
        k_mid = int(np.clip(np.searchsorted(t_out, middle_time), 0, len(t_out) - 1))
        pairs = checker.colliding_pairs(q_run[(first + last) // 2])
        last_problem = (
            f"collision from t = {t_run[first]:.4g} s to {t_run[last]:.4g} s"
            + (f" ({', '.join(f'{g} with box {b}' for g, b in pairs[:3])})" if pairs else "")
        )
        if iteration == options.max_iterations:
            break
        budget.check("before repairing a collision")
        tick = time.perf_counter()
        box_centers = [robot.cm_from_base_frame(box.center) for box in boxes if not pairs or box.id in {b for _, b in pairs}]
        repaired = False
        if isinstance(mapping, RedundantMapping):
            q_free = _null_space_configuration(mapping, strict_checker, c[k_mid], q[k_mid], budget, seed=iteration)
            if q_free is not None:
                time_waypoints.append((t_out[k_mid] / total, q_free))
                diagnostics["null_space_waypoints"] += 1
                repaired = True
        if not repaired and user_vias is None and derived_ids:
            # a collision close in time to a derived via: push that via further out instead of adding one
            near = [(abs(t_via - t_out[k_mid]), index) for index, (via, t_via) in enumerate(zip(vias, via_times_out))
                    if id(via) in derived_ids]
            gap, index = min(near)
            if gap < STRENGTHEN_WINDOW * total:
                old = vias[index]
                step = VIA_SEARCH_STEP * robot.reach_scale
                stronger = dataclasses.replace(old, position=old.position + 2.0 * step * old.direction)
                q_via = mapping.configuration_for(stronger.position, q[k_mid], branch)
                if q_via is not None:
                    vias[index] = stronger
                    derived_ids.discard(id(old))
                    derived_ids.add(id(stronger))
                    via_configurations.pop(id(old), None)
                    if isinstance(mapping, RedundantMapping):
                        via_configurations[id(stronger)] = q_via
                    diagnostics["strengthened_vias"] += 1
                    repaired = True
        if not repaired and user_vias is None:
            derived = _derive_via(robot, mapping, strict_checker, c[k_mid], cd[k_mid], c_goal - c_start, q[k_mid],
                                  branch, box_centers, budget, iteration)
            if derived is not None:
                via, q_via = derived
                # Earlier derived vias keep the times the last plan gave them; the new via's time
                # is searched between its neighbours (one 1-D via-time search per re-plan).
                position = sum(1 for t_via in via_times_out if t_via < t_out[k_mid])
                plan_times = [float(x) for x in cm_plan.via_times]
                for index, old in enumerate(vias):
                    if id(old) in derived_ids:
                        frozen = dataclasses.replace(old, earliest=plan_times[index], latest=plan_times[index])
                        derived_ids.discard(id(old))
                        derived_ids.add(id(frozen))
                        if id(old) in via_configurations:
                            via_configurations[id(frozen)] = via_configurations.pop(id(old))
                        vias[index] = frozen
                low = plan_times[position - 1] if position > 0 else None
                high = plan_times[position] if position < len(plan_times) else None
                via = dataclasses.replace(via, earliest=low, latest=high)
                vias.insert(position, via)
                derived_ids.add(id(via))
                if isinstance(mapping, RedundantMapping):
                    via_configurations[id(via)] = q_via
                diagnostics["derived_vias"] += 1
                repaired = True
        timings["repair_s"] += time.perf_counter() - tick
        if not repaired:
            raise NoCollisionFreePlanError(
                f"no collision-free maneuver: {last_problem}, and no clear configuration was found nearby "
                f"({'CM vias are given by the caller, so none is derived' if user_vias is not None else 'via search exhausted'})"
            )
    if not collision_free:
        raise NoCollisionFreePlanError(
            f"no collision-free maneuver within {options.max_iterations} repair iterations: {last_problem}"
        )

    _check_velocity_limits(robot, qd, total)
    tick = time.perf_counter()
    wrench = base_wrench(robot, t_out, q, qd, qdd, gravity3)
    timings["wrench_s"] = time.perf_counter() - tick
    diagnostics["collision_checks"] = checker.checks + strict_checker.checks
    diagnostics["output_samples"] = len(t_out)
    diagnostics["max_joint_speed"] = float(np.abs(qd).max())  # rad/s (checked against the limits, not planned)
    diagnostics["max_joint_acceleration"] = float(np.abs(qdd).max())  # rad/s^2
    diagnostics["collision_check_rate_hz"] = float(options.collision_check_rate_hz)
    diagnostics["averaging_window_s"] = window
    diagnostics["cm_control_correction"] = trajectory.correction
    diagnostics["cm_solver_calls"] = int(cm_plan.solver_calls)
    if branch is not None:
        diagnostics["elbow_branch"] = branch
    timings["total_s"] = time.perf_counter() - started
    return ManeuverResult(
        joint_names=list(robot.joint_names),
        trajectory=JointTrajectorySamples(t_out, q, qd, qdd),
        cm_plan=cm_plan,
        base_wrench=wrench,
        peak_base_force=wrench.peak_force,
        peak_base_torque=wrench.peak_torque,
        via_times=tuple(via_times_out),
        via_curve_times=np.asarray(trajectory.plan_to_output_time(np.asarray(cm_plan.via_curve_times, dtype=float))),
        via_curve_peak_force=robot.total_mass * np.asarray(cm_plan.via_curve_peak_accel, dtype=float),
        cm_vias=tuple(vias),
        duration=float(total),
        timings=timings,
        diagnostics=diagnostics,
    )


def _check_velocity_limits(robot, qd, duration: float) -> None:
    """Refuse a joint trajectory that a controller would reject: a joint faster than its URDF limit.

    Joint speed limits are not constraints of the CM plan; a plan that breaks one is reported as
    infeasible with the joint, its speed, its limit and a duration that would scale the motion
    under the limit (rest-to-rest speeds scale as 1/T).
    """
    ratios = np.abs(qd).max(axis=0) / robot.velocity_limits
    worst = int(np.argmax(ratios))
    if ratios[worst] > 1.0:
        name = robot.joint_names[worst]
        raise InfeasibleError(
            f"joint '{name}' would move at {np.abs(qd[:, worst]).max():.4g} rad/s, above its velocity limit "
            f"{robot.velocity_limits[worst]:.4g} rad/s; a duration of at least {duration * ratios[worst]:.3g} s "
            f"(instead of {duration:.3g} s) keeps it within the limit"
        )


def _via_key(vias):
    """A value key of a via list (to tell whether the CM must be re-planned)."""
    return tuple(
        (v.position.tobytes(), v.kind, None if v.direction is None else v.direction.tobytes(), v.earliest, v.latest)
        for v in vias
    )


def _distinct(waypoints, min_gap=1e-6):
    waypoints = sorted(waypoints, key=lambda w: w[0])
    kept = [waypoints[0]]
    for w in waypoints[1:]:
        if w[0] - kept[-1][0] > min_gap:
            kept.append(w)
    # keep the goal (last) exactly
    if kept[-1][0] != waypoints[-1][0]:
        kept[-1] = waypoints[-1]
    return kept


def _push_direction(robot, contacts, q):
    """Joint-space direction (nq,) that moves the robot's contact points away from the boxes."""
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    direction = np.zeros(robot.nq)
    for joint, _, point, normal in contacts:
        if joint == 0:
            continue
        jac = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        lever = point - data.oMi[joint].translation
        point_jac = jac[:3] - _skew(lever) @ jac[3:]  # v_point = v_joint + omega x lever
        direction -= point_jac.T @ normal
    return direction


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _cm_null_space_projector(robot, q):
    """Projector onto the joint motions at ``q`` that leave the CM where it is (I - J^+ J)."""
    _, jac = robot.cm_jacobian(q)
    return np.eye(robot.nq) - np.linalg.pinv(jac) @ jac


def _null_space_configuration(mapping, checker, cm_target, q_collide, budget, seed, walk_steps=None, random_search=True):
    """A configuration with CM cm_target, within limits, clear of the boxes (checker's margin); or None.

    First a repulsive walk: steps along the contact points' push direction projected into the
    null space of the CM Jacobian, each followed by a projection back onto the CM constraint;
    then random null-space perturbations of growing size.
    """
    robot = mapping.robot
    q = np.array(q_collide, dtype=float)
    for _ in range(NULL_SPACE_WALK_STEPS if walk_steps is None else walk_steps):
        budget.check("moving the links clear of the boxes in the null space")
        contacts = checker.contacts(q)
        if not contacts:
            return q
        step = _cm_null_space_projector(robot, q) @ _push_direction(robot, contacts, q)
        size = float(np.abs(step).max())
        if size < 1e-9:
            break
        seed_q = np.clip(q + step * (NULL_SPACE_WALK_STEP / size), robot.lower_limits, robot.upper_limits)
        q, error = mapping.project(cm_target, seed_q, seed_q)
        if error > 1e-8 or not robot.within_limits(q):
            break
    if not random_search:
        return None
    null = _cm_null_space_projector(robot, q_collide)
    rng = np.random.default_rng(1000 + seed)
    for scale in NULL_SPACE_SCALES:
        budget.check("searching a collision-free configuration in the null space")
        for _ in range(NULL_SPACE_SAMPLES):
            delta = null @ rng.normal(size=robot.nq)
            size = float(np.abs(delta).max())
            if size < 1e-12:
                continue
            seed_q = np.clip(q_collide + delta * (scale / size), robot.lower_limits, robot.upper_limits)
            q, error = mapping.project(cm_target, seed_q, seed_q)
            if error > 1e-8 or not robot.within_limits(q):
                continue
            if not checker.in_collision(q):
                return q
    return None


def _derive_via(robot, mapping, checker, c_mid, cd_mid, chord, q_mid, branch, box_centers, budget, iteration):
    """A CM via (at_least) from the first clear configuration beside the colliding one, or None."""
    tangent = cd_mid if np.linalg.norm(cd_mid) > 1e-9 else chord
    if np.linalg.norm(tangent) < 1e-12:
        return None
    directions = _orthogonal_directions(np.asarray(tangent, dtype=float))
    if box_centers:
        away = [min(float(d @ (bc - c_mid)) for bc in box_centers) for d in directions]
        directions = [d for _, d in sorted(zip(away, directions), key=lambda pair: pair[0])]
    step = VIA_SEARCH_STEP * robot.reach_scale
    redundant = isinstance(mapping, RedundantMapping)
    for i in range(1, VIA_SEARCH_STEPS + 1):
        budget.check("searching a CM via beside the collision")
        for d in directions:
            candidate = c_mid + i * step * d
            q = mapping.configuration_for(candidate, q_mid, branch)
            if q is None:
                continue
            if checker.in_collision(q):
                if not redundant:
                    continue
                # a short null-space walk only: the thorough search already failed at the colliding CM
                q = _null_space_configuration(mapping, checker, candidate, q, budget, seed=iteration * 97 + i,
                                              walk_steps=5, random_search=False)
                if q is None:
                    continue
            return ViaConstraint(candidate, "at_least", direction=d), q
    return None
