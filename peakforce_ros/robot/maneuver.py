"""Robot maneuvers: joint start/goal + obstacle boxes -> joint trajectory + base wrench.

:func:`plan_maneuver` is a short pipeline:

1. Validate the input (joint vectors, duration, boxes, options); start or goal closer than the
   margin to a box, in self-collision, or with a geometry wholly inside a link's collision mesh
   (:mod:`.enclosure`) -> StartInCollisionError / GoalInCollisionError. A planar 2-joint arm's goal
   on the other elbow branch is left to the joint-path strategies (no CM-optimal motion switches
   branches); GoalUnreachableError when only the CM-optimal strategy may serve the request.
2. Try the strategies of :data:`STRATEGIES` in order (see :mod:`.strategies`); the first that
   returns a joint plan wins, except that with boxes a re-timed fixed path competes with the
   sampled paths (:data:`COMPETING_WITH_BOXES`: the lower peak base force wins), and where the sampled
   strategy's plan is poor (more than :data:`CLEAR_PATH_RESCUE_FACTOR` above the gravity-free CM lower
   bound, or none) the clear joint path competes too (:func:`_clear_path_rescue`). The CM motion behind the CM-optimal plan is planned for ``T - w``
   and averaged over ``w = 1 / output_rate_hz`` (see :mod:`.cm_trajectory`): an
   acceleration-continuous CM trajectory of duration ``T`` whose peak never exceeds the plan's.
3. Velocity and acceleration limits on the controller's quintic interpolation of the samples
   at 1 kHz (a plan that breaks one lets the next strategy try), then the base wrench by RNEA on the output samples (:func:`.wrench.base_wrench`).
   The result names the strategy that won.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from peakforce_ros.cm_planner import CMProblem, PlannerOptions, ViaConstraint, minimum_time, plan
from peakforce_ros.cm_planner.methods import make_backend
from peakforce_ros.cm_planner.problem import as_positive_float
from peakforce_ros.errors import (
    GoalInCollisionError,
    GoalUnreachableError,
    InfeasibleError,
    InvalidGoalError,
    InvalidRequestError,
    InvalidStartError,
    NoCollisionFreePlanError,
    PlanningTimeoutError,
    StartInCollisionError,
)
from peakforce_ros.robot.cm_mapping import TwoJointPlanarMapping, make_cm_mapping
from peakforce_ros.robot.enclosure import enclosed_pairs
from peakforce_ros.robot.interpolation import (CONTROLLER_RATE_HZ, JointTrajectorySamples, quintic_rate_bounds,
                                              quintic_resample)
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.obstacles import CollisionChecker, validate_boxes
from peakforce_ros.robot.repair import DERIVED_CLEARANCE
from peakforce_ros.robot.strategies import (
    Budget,
    ClearPathRetimed,
    CMOptimal,
    ManeuverRequest,
    NotApplicable,
    RetimedPath,
    SampledPathRetimed,
    cm_lower_bound,
    joint_limits_of,
    peak_base_force,
)
from peakforce_ros.robot.wrench import WrenchProfile, base_wrench

#: The strategies, tried in order; the first that returns a plan within the limits wins (but see
#: COMPETING_WITH_BOXES).
STRATEGIES = (CMOptimal(), RetimedPath(), SampledPathRetimed())
#: With boxes, a plan of these strategies is not final: the next strategies run too (the sampled
#: paths, shortened, often need less force than the fixed path near the CM-optimal one) and the
#: lowest peak base force wins.
COMPETING_WITH_BOXES = (RetimedPath.name,)
#: With boxes and without gravity, when the plan after the sampled strategy has a peak base force more
#: than this factor above the CM-space lower bound (:func:`.strategies.cm_lower_bound`), or there is
#: none, the clear joint path (:class:`.strategies.ClearPathRetimed`) is planned too and the lower peak
#: wins (see :func:`_clear_path_rescue`).
CLEAR_PATH_RESCUE_FACTOR = 3.5
CLEAR_PATH_RESCUE = ClearPathRetimed()
#: A strategy failing with one of these lets the next one try; when all fail, the error of the
#: last one tried (the most general) is raised. Input errors and timeouts end the call at once.
FALLBACK_ERRORS = (GoalUnreachableError, InfeasibleError, NoCollisionFreePlanError)


@dataclass(frozen=True)
class ManeuverOptions:
    """Options of :func:`plan_maneuver`.

    ``method``, ``circle_segments``, ``time_steps``, ``via_samples``, ``jerk_limit`` (m/s^3): the
    CM planner's (see ``cm_planner.PlannerOptions``). ``gravity`` (m/s^2, base frame, 3 values).
    ``output_rate_hz``: at least this many joint samples per second (>= 1; also sets the
    averaging window 1/rate). ``collision_margin`` (m, >= 0). ``collision_check_rate_hz``:
    rate of the dense check of the interpolated motion. ``timeout_s``: wall-time budget of the
    whole call. ``max_iterations``: collision-repair iterations of the CM-optimal strategy (with boxes,
    while the re-timing strategies can take over, at most ``strategies.CM_REPAIRS_BEFORE_FALLBACK``). ``cm_vias``: expert CM vias
    (``ViaConstraint``, base frame; planar arms accept CM coordinates or 3-D points) instead of
    derived ones. ``minimum_time`` with ``peak_force_limit`` (N): shortest maneuver within the
    limit (``duration`` is then a first guess). ``joint_limits``: a ``JointLimits`` (see
    :mod:`.joint_limits`; e.g. from a MoveIt joint_limits.yaml) with the velocity and
    acceleration limits the plan must meet; default the URDF's (no acceleration limits).
    ``progress``: called as ``progress(iteration,
    peak_force)`` (repair iteration from 1, the peak base force of that iteration's CM plan in N)
    from the planning thread after each CM plan, e.g. to report progress; it must be quick.
    ``cancelled``: anything with ``is_set()`` (e.g. a threading.Event), or None; once it is set the call
    ends at its next budget check (between CM plans, mappings, repairs and re-timings; inside a CM
    solver call at the solver's next iteration) with
    PlanningInterruptedError, so a cancelled request stops using the CPU.
    ``sampling_workers``: worker processes that draw the sampled strategy's RRTConnect seeds beside
    the planning process (:mod:`.sampling_workers`; the same paths as drawn one after the other), 0
    for none, None (default) for one per further core, at most ``strategies.SAMPLING_SEEDS - 1``.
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
    joint_limits: JointLimits | None = None
    minimum_time: bool = False
    peak_force_limit: float | None = None
    jerk_limit: float | None = None
    collision_check_rate_hz: float = 1000.0
    sampling_workers: int | None = None
    progress: object = field(default=None, compare=False, repr=False)
    cancelled: object = field(default=None, compare=False, repr=False)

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
        workers = self.sampling_workers
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
            raise InvalidRequestError(f"sampling_workers must be an integer >= 0 or None, got {workers!r}")
        try:
            gravity = np.array(self.gravity, dtype=float)
        except (TypeError, ValueError):
            gravity = None
        if gravity is None or gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
            raise InvalidRequestError(f"gravity must be 3 finite numbers (m/s^2, base frame), got {self.gravity!r}")
        if self.minimum_time:
            if self.peak_force_limit is None:
                raise InvalidRequestError("minimum_time needs peak_force_limit (N)")
            positive("peak_force_limit", self.peak_force_limit)
        if self.cm_vias is not None:
            for index, via in enumerate(self.cm_vias):
                if not isinstance(via, ViaConstraint):
                    raise InvalidRequestError(f"cm_vias[{index}] must be a ViaConstraint, got {type(via).__name__}")
        if self.joint_limits is not None and not isinstance(self.joint_limits, JointLimits):
            raise InvalidRequestError(f"joint_limits must be JointLimits, got {type(self.joint_limits).__name__}")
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
    ``strategy``: the name of the strategy that produced the plan (see :mod:`.strategies`).
    ``discretisation``: of the CM dynamics, ``"zoh"`` for every method (``cm_plan.method``).
    ``peak_force_lower_bound`` (N): the CM-space optimum without joint constraints (no derived
    vias, no joint limits) for the whole duration, a lower bound on any plan's peak base force.
    For the re-timing strategies ``cm_plan`` is that optimum (their joint motion does not follow it).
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
    strategy: str = "cm_optimal"
    peak_force_lower_bound: float = float("nan")
    timings: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)

    @property
    def peak_cm_acceleration(self) -> float:
        """Peak CM acceleration (m/s^2) of the joint motion: the CM plan's for ``cm_optimal``,
        else the largest |a_cm| over the output samples."""
        if self.strategy == "cm_optimal":
            return float(self.cm_plan.peak_accel)
        return float(self.diagnostics["peak_cm_acceleration"])

    @property
    def discretisation(self) -> str:
        """Discretisation of the CM dynamics behind the plan: always ``"zoh"`` here (see :func:`_request`)."""
        return self.cm_plan.discretisation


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


def _refuse_in_collision(robot, checker, q, role, error):
    """Raise ``error`` naming the links (self-collision) or the boxes that ``q`` meets, or the
    geometry that lies wholly inside a link's collision mesh (see :mod:`.enclosure`)."""
    srdf = os.path.basename(robot.srdf_path or "")
    for pairs, pattern, what in (
        (lambda: checker.self_colliding_pairs(q), "'{}' meets '{}'",
         f"in self-collision (link pairs the SRDF {srdf} does not exempt)"),
        (lambda: checker.colliding_pairs(q), "'{}' meets box '{}'", f"within the margin {checker.margin} m of an obstacle"),
        (lambda: enclosed_pairs(checker, q), "'{}' is inside '{}'",
         "in collision: a geometry lies wholly inside a link's closed collision mesh, which no collision-free "
         "motion can enter or leave"),
    ):
        found = pairs()
        if found:
            details = ", ".join(pattern.format(first, second) for first, second in found[:4])
            raise error(f"{role} configuration {np.round(q, 6).tolist()} rad is {what}: {details}")


def _request(robot, q_start, q_goal, duration, boxes, options) -> ManeuverRequest:
    """The validated request (raises the input errors of :func:`plan_maneuver`)."""
    if not isinstance(options, ManeuverOptions):
        raise InvalidRequestError(f"options must be ManeuverOptions, got {type(options).__name__}")
    options = options.validated()
    budget = Budget(float(options.timeout_s), options.cancelled)
    q_start = _configuration(robot, q_start, "start")
    q_goal = _configuration(robot, q_goal, "goal")
    if options.minimum_time:
        guess = 1.0 if duration is None else float(duration)
        duration = guess if math.isfinite(guess) and guess > 0.0 else 1.0
    else:
        duration = as_positive_float(duration, "duration (s)")
    window = 1.0 / float(options.output_rate_hz)
    if not options.minimum_time and duration <= 2.0 * window:
        raise InvalidRequestError(
            f"duration {duration} s is too short for the output rate {options.output_rate_hz} Hz (needs > {2 * window} s)"
        )
    boxes = validate_boxes(boxes, robot)
    checker = CollisionChecker(robot, boxes, options.collision_margin)
    strict_checker = CollisionChecker(robot, boxes, options.collision_margin + DERIVED_CLEARANCE * robot.reach_scale)
    for q, role, error in ((q_start, "start", StartInCollisionError), (q_goal, "goal", GoalInCollisionError)):
        _refuse_in_collision(robot, checker, q, role, error)
    mapping = make_cm_mapping(robot)
    branch = mapping.check_branches(q_start, q_goal) if isinstance(mapping, TwoJointPlanarMapping) else None
    gravity = np.array(options.gravity, dtype=float)
    # Zero-order hold for every method, "paper" included: the joints follow the CM motion in continuous
    # time, so its acceleration must really be piecewise constant (forward Euler's positions lag a step
    # behind its velocities). The result and the service response report it (``discretisation``).
    planner_options = PlannerOptions(
        method=options.method, circle_segments=options.circle_segments, time_steps=options.time_steps,
        via_samples=options.via_samples, discretisation="zoh", deadline=budget.deadline, cancelled=options.cancelled,
    )
    checker.checks = strict_checker.checks = 0
    return ManeuverRequest(
        robot=robot, q_start=q_start, q_goal=q_goal, duration=duration, boxes=boxes, options=options, window=window,
        checker=checker, strict_checker=strict_checker, mapping=mapping, branch=branch,
        c_start=robot.cm_position(q_start), c_goal=robot.cm_position(q_goal), gravity=gravity,
        gravity_cm=robot.cm_basis.T @ gravity if np.any(gravity != 0.0) else None,
        user_vias=None if options.cm_vias is None else tuple(_via_in_cm(robot, v) for v in options.cm_vias),
        planner_options=planner_options,
        # one solver backend for all re-plans of this maneuver: the solvers set up for a sparsity
        # pattern (same time steps, same via kinds) are reused when only the via data change
        cm_backend=make_backend(planner_options),
        budget=budget,
        timings={"cm_plan_s": 0.0, "mapping_s": 0.0, "collision_s": 0.0, "repair_s": 0.0},
        diagnostics={"iterations": 0, "cm_plans": 0, "derived_vias": 0, "strengthened_vias": 0,
                     "null_space_waypoints": 0},
    )


def plan_maneuver(robot, q_start, q_goal, duration, boxes=(), options=ManeuverOptions()) -> ManeuverResult:
    """Plan a rest-to-rest maneuver from q_start to q_goal (rad, ``robot.joint_names`` order) in
    ``duration`` s that minimises the peak base force and keeps every collision geometry of the
    robot at least ``options.collision_margin`` from every box. See the module docstring.

    Raises InvalidStartError, InvalidGoalError, InvalidObstacleError, InvalidRequestError,
    StartInCollisionError, GoalInCollisionError, GoalUnreachableError, InfeasibleError,
    NoCollisionFreePlanError, PlanningTimeoutError.
    """
    started = time.perf_counter()
    request = _request(robot, q_start, q_goal, duration, boxes, options)
    timings, diagnostics = request.timings, request.diagnostics
    limits = joint_limits_of(request)
    failures = []
    best = None
    if request.boxes:  # the sampled strategy's seeds are drawn in the workers while the others try
        request.seed_draws = SampledPathRetimed.begin_draws(request)
    try:
        for strategy in STRATEGIES:
            tried = strategy
            try:
                joint_plan = strategy(request)
                _check_joint_limits(robot, limits, joint_plan)
            except NotApplicable:
                continue
            except FALLBACK_ERRORS as exc:
                failures.append((strategy, exc))
                continue
            except PlanningTimeoutError:
                if best is None:
                    raise
                break  # the competing strategies ran out of time: the plan found stands
            competing = bool(request.boxes) and strategy.name in COMPETING_WITH_BOXES
            peak = 0.0
            if competing or best is not None:  # minimum time: the shorter plan within the limit wins
                peak = float(joint_plan.t[-1]) if request.options.minimum_time else peak_base_force(request, joint_plan)
            if best is None or peak < best[0]:
                best = (peak, strategy, joint_plan)
            if not competing:
                break
        if request.boxes and tried is STRATEGIES[-1]:  # the sampled strategy ran: won, lost or failed
            best = _clear_path_rescue(request, limits, best)
    finally:
        if request.seed_draws is not None:  # the sampled strategy did not run: its draws stop
            request.seed_draws.close()
    if best is None:
        # the last strategy tried is the most general one: its reason is the answer
        raise failures[-1][1]
    _, strategy, joint_plan = best
    diagnostics["failed_strategies"] = {s.name: str(exc) for s, exc in failures}
    t, q, qd, qdd = joint_plan.t, joint_plan.q, joint_plan.qd, joint_plan.qdd
    total = float(t[-1])
    tick = time.perf_counter()
    wrench = base_wrench(robot, t, q, qd, qdd, request.gravity)
    timings["wrench_s"] = time.perf_counter() - tick
    diagnostics["collision_checks"] = request.checker.checks + request.strict_checker.checks
    diagnostics["output_samples"] = len(t)
    diagnostics["max_joint_speed"] = float(np.abs(qd).max())  # rad/s
    diagnostics["max_joint_acceleration"] = float(np.abs(qdd).max())  # rad/s^2
    diagnostics["collision_check_rate_hz"] = float(request.options.collision_check_rate_hz)
    diagnostics["averaging_window_s"] = request.window
    diagnostics["cm_control_correction"] = joint_plan.cm_control_correction
    cm_plan = joint_plan.cm_plan
    if cm_plan is None and request.options.minimum_time:
        # a path re-timed for minimum time: the CM-space minimum-time optimum (no joint constraints) gives
        # the shortest duration any plan within the limit can have; the force bound is the limit itself
        cm_plan = _unconstrained_cm_plan(request, minimum_time_limit=request.options.peak_force_limit)
        lower_bound = float(wrench.peak_force)
        diagnostics["minimum_duration_lower_bound_s"] = float(cm_plan.duration)
        diagnostics["peak_cm_acceleration"] = _peak_cm_acceleration(robot, q, qd, qdd)
    elif cm_plan is None:  # a re-timed path: report the CM-space optimum it was measured against
        cm_plan = _unconstrained_cm_plan(request)
        lower_bound = float(cm_plan.peak_force)
        diagnostics["peak_cm_acceleration"] = _peak_cm_acceleration(robot, q, qd, qdd)
    else:
        lower_bound = _lower_bound(request, joint_plan)
    diagnostics["cm_solver_calls"] = int(cm_plan.solver_calls)
    if request.branch is not None:
        diagnostics["elbow_branch"] = request.branch
    timings["total_s"] = time.perf_counter() - started
    return ManeuverResult(
        joint_names=list(robot.joint_names),
        trajectory=JointTrajectorySamples(t, q, qd, qdd),
        cm_plan=cm_plan,
        base_wrench=wrench,
        peak_base_force=wrench.peak_force,
        peak_base_torque=wrench.peak_torque,
        via_times=joint_plan.via_times,
        via_curve_times=joint_plan.via_curve_times,
        via_curve_peak_force=robot.total_mass * joint_plan.via_curve_peak_accel,
        cm_vias=joint_plan.vias,
        duration=total,
        strategy=strategy.name,
        peak_force_lower_bound=lower_bound,
        timings=timings,
        diagnostics=diagnostics,
    )


def _clear_path_rescue(request, limits, best):
    """``best`` ((peak N, strategy, joint plan) of the strategies, or None) or the clear joint path's
    plan (:class:`.strategies.ClearPathRetimed`) where its peak base force is lower.

    Called once the sampled strategy has run (won or failed) on a box request. Without gravity, at a
    fixed duration, the rescue runs when there is no plan or when the plan's peak is more than
    :data:`CLEAR_PATH_RESCUE_FACTOR` times the CM-space lower bound ``m 4 |c_goal - c_start| / T^2`` (N):
    there, RRTConnect's draws have re-timed poorly and the straight line pushed clear often needs less.
    A rescue that fails (no clear SCP path, no timing, a contact at the certified check, the budget
    spent) leaves ``best`` as it was. Diagnostics ``clear_path_rescue``: ``applied``, ``lower_bound``
    (N), ``factor`` (the plan's peak over the bound; None without a plan), ``won``, ``failure``.
    """
    if np.any(request.gravity != 0.0) or request.options.minimum_time or request.user_vias is not None:
        return best
    bound = cm_lower_bound(request)
    peak = None
    if best is not None:
        peak = peak_base_force(request, best[2])
        best = (peak, best[1], best[2])
    rescue = request.diagnostics["clear_path_rescue"] = {
        "applied": False, "lower_bound": bound,
        "factor": None if peak is None else peak / bound if bound > 0.0 else math.inf,
        "won": False, "failure": ""}
    if peak is not None and peak <= CLEAR_PATH_RESCUE_FACTOR * bound:
        return best
    rescue["applied"] = True
    try:
        joint_plan = CLEAR_PATH_RESCUE(request)
        _check_joint_limits(request.robot, limits, joint_plan)
    except (NotApplicable, PlanningTimeoutError, *FALLBACK_ERRORS) as exc:
        rescue["failure"] = f"{type(exc).__name__}: {exc}"
        return best
    rescue_peak = peak_base_force(request, joint_plan)
    if best is None or rescue_peak < peak:
        rescue["won"] = True
        return (rescue_peak, CLEAR_PATH_RESCUE, joint_plan)
    return best


def _check_joint_limits(robot, limits, joint_plan) -> None:
    """Refuse a joint plan that a controller would reject: a joint faster than its velocity
    limit, or accelerating harder than its acceleration limit (``limits``: JointLimits), on what
    the controller executes: the quintic interpolation of the samples (:func:`.interpolation.quintic_resample`)
    at :data:`.interpolation.CONTROLLER_RATE_HZ`, whose speeds between samples can exceed the
    samples' when the accelerations at the samples are large.

    The CM-optimal plan does not take these limits as constraints; when it breaks one the next
    strategy (re-timing under the limits) is tried. The message names the joint, the value, the
    limit and the duration to which this same motion, slowed down uniformly, would fit (speeds
    scale as 1/T, accelerations as 1/T^2).
    """
    duration = float(joint_plan.t[-1])
    # every 1 kHz sample lies within the segments' Bernstein hulls: within the limits there, it passes
    velocity_hull, acceleration_hull = quintic_rate_bounds(joint_plan.t, joint_plan.q, joint_plan.qd, joint_plan.qdd)
    if np.all(velocity_hull <= limits.velocity) and np.all(acceleration_hull <= limits.acceleration):
        return
    _, _, qd, qdd = quintic_resample(joint_plan.t, joint_plan.q, joint_plan.qd, joint_plan.qdd, CONTROLLER_RATE_HZ)
    for values, bound, kind, what, unit, power in (
        (qd, limits.velocity, "velocity", "move at", "rad/s", 1.0),
        (qdd, limits.acceleration, "acceleration", "accelerate at", "rad/s^2", 0.5),
    ):
        ratios = np.abs(values).max(axis=0) / bound
        worst = int(np.argmax(ratios))
        if ratios[worst] > 1.0:
            name = robot.joint_names[worst]
            raise InfeasibleError(
                f"joint '{name}' would {what} {np.abs(values[:, worst]).max():.4g} {unit} (interpolated at "
                f"{CONTROLLER_RATE_HZ:.0f} Hz), above its {kind} limit {bound[worst]:.4g} {unit}; slowed down uniformly "
                f"to a duration of at least {duration * ratios[worst] ** power:.3g} s (instead of {duration:.3g} s) "
                f"this motion keeps within it"
            )


def _peak_cm_acceleration(robot, q, qd, qdd) -> float:
    """Largest |a_cm| (m/s^2, CM coordinates) over the joint samples."""
    model, data, basis_t = robot.model, robot.data, robot.cm_basis.T
    peak = 0.0
    for k in range(len(q)):
        pin.centerOfMass(model, data, q[k], qd[k], qdd[k], False)
        peak = max(peak, float(np.linalg.norm(basis_t @ data.acom[0])))
    return peak


def _unconstrained_cm_plan(request, minimum_time_limit=None):
    """The CM-space optimum without joint constraints (the caller's CM vias only, no derived
    vias, no joint limits) for the whole duration: a CMPlan whose ``peak_force`` (N) bounds the
    peak base force of any plan from below. With ``minimum_time_limit`` (N): the shortest CM
    maneuver within that peak force instead, whose ``duration`` bounds any plan's from below."""
    options = request.options
    problem = CMProblem(
        start=request.c_start, goal=request.c_goal, duration=request.duration, vias=tuple(request.user_vias or ()),
        mass=request.robot.total_mass, gravity=request.gravity_cm, jerk_limit=options.jerk_limit,
    )
    tick = time.perf_counter()
    # no deadline: the plan is made by then, and the bound is reported with it
    unbounded = dataclasses.replace(request.planner_options, deadline=None)
    if minimum_time_limit is not None:
        lower = minimum_time(problem, minimum_time_limit, unbounded, request.cm_backend)
    else:
        lower = plan(problem, unbounded, request.cm_backend)
    request.timings["lower_bound_s"] = time.perf_counter() - tick
    return lower


def _lower_bound(request, joint_plan) -> float:
    """``peak_force`` (N) of :func:`_unconstrained_cm_plan`, for a CM-optimal ``joint_plan``: in
    closed form without gravity, vias or jerk limit (bang-bang along the straight line:
    ``m 4 |c_goal - c_start| / T^2``); rescaled from the plan with the caller's vias (see below);
    the plan's own peak for minimum-time plans (the duration is free, the force limit is the bound)."""
    options, cm_plan = request.options, joint_plan.cm_plan
    if options.minimum_time:
        return float(cm_plan.peak_force)
    if request.gravity_cm is None and request.user_vias is None and request.options.jerk_limit is None:
        chord = float(np.linalg.norm(request.c_goal - request.c_start))
        return request.robot.total_mass * 4.0 * chord / request.duration**2
    if request.gravity_cm is None and request.options.jerk_limit is None and not any(
        via.earliest is not None or via.latest is not None for via in request.user_vias or ()
    ):
        # Rest to rest without gravity or jerk limit, with the caller's vias only (as this plan has),
        # the problem scales with time: the optimum over T is this plan's (over T - w, the same steps)
        # times ((T - w) / T)^2, to the via-time search's tolerance; no second plan needed.
        return float(cm_plan.peak_force) * (float(cm_plan.duration) / request.duration) ** 2
    return float(_unconstrained_cm_plan(request).peak_force)
