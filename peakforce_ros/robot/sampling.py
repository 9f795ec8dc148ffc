"""A collision-free joint path from a sampling planner (OMPL RRTConnect), joined by a C2 spline.

What a MoveIt user runs: RRTConnect in the joint space (the position limits as bounds), every
state checked with the project's coal collision checker, edges checked every ``resolution``
(a fraction of the space's extent; OMPL's default of 1 % is about 0.3 rad on a UR5 and misses
thin boxes), then OMPL's path simplification. The simplified waypoints are joined by the
natural cubic spline of :func:`.retiming.joint_path`; a spline through few waypoints can swing
out of the limits or into a box, so it is checked (position limits on a fine grid, collisions
certified by :meth:`.obstacles.CollisionChecker.motion_collision_run` along the path
parameter), and where it fails the straight segments between the waypoints are cut into
pieces of at most ``refit_step`` rad and the spline is fitted through those (then half that,
and so on), so that it hugs the collision-free polyline.

With ``shorten_s`` > 0 (the planner's sampled strategy; the OMPL peer of the benchmarks keeps
0, what a MoveIt user gets) the simplified path is then shortened further, towards the locally
shortest path around the boxes: rounds of OMPL's partial (per-joint-subset) and rope
shortcutting and vertex reduction on the path densified to at least
``SHORTEN_STATES`` states, until a round gains less than ``SHORTEN_MIN_GAIN`` of the length or
the time is up. Those shortcuts are checked against the boxes with ``clearance`` m on top of the
checker's margin (against the robot itself with its own margin: neighbouring links of a robot at
rest are often closer than that), so that the spline rounding the corners of the
shortened polyline stays clear (a shortcut hugging a box at the plain margin leaves the spline
no room, and the refit through short pieces then keeps sharp corners). A shorter path, with
fewer and gentler turns, is one that the force-minimal re-timing can run with less CM
acceleration: an RRTConnect path of 5-12 rad from a random draw comes down to 2-4 rad. Where
no spline through the shortened path stays clear, the simplified one is used.

Deterministic for a given ``seed`` as long as neither the planning nor the simplification runs
out of time: OMPL's random generators are seeded for each call (``ompl.util.RNG.setSeed``;
not thread safe: one sampling call at a time per process).
"""

from __future__ import annotations

import collections
import dataclasses
import math
import operator
import threading
import time
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from peakforce_ros.errors import InvalidRequestError, NoCollisionFreePlanError, PlanningInterruptedError
from peakforce_ros.robot.joint_limits import JointLimits
from peakforce_ros.robot.retiming import joint_path, path_limit_violation

ou.setLogLevel(ou.LogLevel.LOG_WARN)

#: OMPL's edge-checking resolution, a fraction of the joint space's extent.
EDGE_RESOLUTION = 0.002
#: Longest straight piece (rad) of the polyline a refitted spline is put through, and how often it is halved.
REFIT_STEP = 0.1
REFITS = 5
#: Path-parameter samples per rad for the collision check of the spline (its certified check
#: fills in between at 1000 per rad where the swept-distance bound does not clear them).
PATH_CHECK_SAMPLES_PER_RAD = 50.0
#: Shortening (``shorten_s`` > 0): states the path is densified to before each round, a round's
#: smallest relative length gain to go on, at most this many rounds, and the extra clearance (m)
#: of its shortcuts from the boxes on top of the checker's margin (start and goal keep more than
#: that: the benchmarks' scenes keep them 3 cm clear at the default margin of 1 cm). The rounds
#: after one gaining under 3 % gain little (on 80 UR5 and 80 Panda box scenes of the random
#: benchmark, going on down to 1 % cost 10-15 % more planning CPU and gave no lower peaks against the
#: OMPL peer: as many scenes above it, median ours/peer 0.29-0.31 vs 0.28-0.29 (UR5), 0.52-0.60 vs
#: 0.50-0.56 (Panda)).
SHORTEN_STATES = 20
SHORTEN_MIN_GAIN = 0.03
SHORTEN_ROUNDS = 6
SHORTEN_CLEARANCE = 0.015
#: The straight joint line is first looked at in this many configurations (one in contact: blocked,
#: no certified check needed) by :func:`straight_line_blocked`.
STRAIGHT_SCREEN_POINTS = 60
#: One OMPL draw at a time per process (see :func:`sample_collision_free_path`).
_OMPL_DRAW = threading.Lock()
#: Joints without position limits (continuous joints, equal URDF limits) get finite sampling bounds
#: this far (rad) below the lower and above the higher of start and goal.
UNLIMITED_SPAN = 2.0 * math.pi


@dataclass(frozen=True)
class SampledPath:
    """A collision-free joint path from :func:`sample_collision_free_path`.

    ``waypoints`` (K, nq) rad from the start to the goal; ``path`` the C2 spline through them
    (toppra geometric path, parameter = chord length in rad), inside the position limits and
    clear of the boxes. ``simplified_waypoints``: OMPL's simplified solution (before any refit),
    shortened when ``shortened``. ``refits``: how often the pieces were refined. Times (s):
    ``solve_s``, ``simplify_s`` (including the shortening), ``total_s``; ``validity_checks``:
    states checked for OMPL (a segment's states once: its answer is remembered, see
    :class:`_RememberedMotions`). ``simplified_length`` / ``length`` (rad): Euclidean joint-space
    length of OMPL's simplified polyline and of the polyline the spline follows. ``polylines``:
    OMPL's simplified polyline, then the shortened one if any. ``certified`` False (from
    ``certify=False``): ``path`` is the spline through the last polyline, not yet checked against
    the limits and the boxes (:func:`certified_path` does that).
    """

    waypoints: np.ndarray
    path: object
    simplified_waypoints: np.ndarray
    refits: int
    solve_s: float
    simplify_s: float
    total_s: float
    validity_checks: int
    shortened: bool = False
    simplified_length: float = 0.0
    length: float = 0.0
    polylines: tuple = ()
    certified: bool = True


def path_collision(checker, path, samples_per_rad=PATH_CHECK_SAMPLES_PER_RAD):
    """None if the geometric ``path`` is clear of the checker's boxes everywhere, else the path
    parameter (rad) of its first contact. Certified between samples as the motion check is (the
    path parameter stands in for time)."""
    if checker.empty:
        return None
    s0, s1 = path.path_interval
    s = np.linspace(s0, s1, max(2, int(math.ceil((s1 - s0) * samples_per_rad)) + 1))
    run = checker.motion_collision_run(s, path(s), path(s, 1), path(s, 2), 1000.0)
    if run is None:
        return None
    t_fine, _, first, _ = run
    return float(t_fine[first])


def _pieces(waypoints, step):
    """The polyline through ``waypoints`` with every segment cut into pieces of at most ``step`` rad."""
    points = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        count = max(1, int(math.ceil(np.max(np.abs(b - a)) / step)))
        for k in range(1, count + 1):
            points.append(a + (b - a) * (k / count))
    return np.array(points)


def polyline_length(waypoints) -> float:
    """Euclidean joint-space length (rad) of the polyline through ``waypoints`` (K, nq)."""
    return float(np.sum(np.linalg.norm(np.diff(np.asarray(waypoints, dtype=float), axis=0), axis=1)))


def _contacts_in_the_way(checker, q_start, q_goal, samples=60):
    """What the straight joint line from q_start to q_goal meets: "box '<id>'" for each box,
    "'<link>' with '<link>' (self-collision)" for each self-colliding pair, in order of first contact."""
    names = []
    for fraction in np.linspace(0.0, 1.0, samples):
        q = q_start + fraction * (q_goal - q_start)
        found = [f"box '{box}'" for _, box in checker.colliding_pairs(q)]
        found += [f"'{a}' with '{b}' (self-collision)" for a, b in checker.self_colliding_pairs(q)]
        names.extend(name for name in found if name not in names)
    return names


def straight_line_blocked(checker, q_start, q_goal, screen_points=STRAIGHT_SCREEN_POINTS) -> bool:
    """True if the straight joint line from ``q_start`` to ``q_goal`` (rad) meets the checker's boxes
    or the robot itself: one of ``screen_points`` configurations along it in contact
    (:func:`straight_line_screen`), else its certified check (:func:`path_collision`, as
    :func:`sample_collision_free_path` checks it)."""
    if straight_line_screen(checker, q_start, q_goal, screen_points):
        return True
    if checker.empty:
        return False
    return path_collision(checker, joint_path(np.array([q_start, q_goal]))) is not None


def straight_line_screen(checker, q_start, q_goal, screen_points=STRAIGHT_SCREEN_POINTS) -> bool:
    """True if one of ``screen_points`` configurations along the straight joint line from ``q_start``
    to ``q_goal`` (rad) is in contact (a quick look: False does not mean the line is clear)."""
    if checker.empty:
        return False
    q_start = np.asarray(q_start, dtype=float).reshape(-1)
    q_goal = np.asarray(q_goal, dtype=float).reshape(-1)
    fractions = np.linspace(0.0, 1.0, max(2, int(screen_points)))
    return checker.first_collision(q_start[None, :] + fractions[:, None] * (q_goal - q_start)[None, :]) >= 0


def sample_collision_free_path(robot, checker, q_start, q_goal, budget_s=5.0, seed=0, limits=None,
                               resolution=EDGE_RESOLUTION, simplify_s=1.0, refit_step=REFIT_STEP, shorten_s=0.0,
                               clearance=SHORTEN_CLEARANCE, certify=True, cancelled=None,
                               straight_blocked=None) -> SampledPath:
    """A collision-free C2 joint path from ``q_start`` to ``q_goal`` (rad, ``robot.joint_names`` order).

    ``checker``: a :class:`.obstacles.CollisionChecker` (its margin counts as contact).
    ``budget_s``: OMPL RRTConnect's planning time; ``simplify_s``: at most this much (and not
    more than the budget left) for OMPL's simplification. ``seed`` (int >= 0): OMPL's random
    seed. ``limits``: :class:`JointLimits` (default: the URDF's) give the sampling bounds.
    ``shorten_s``: at most this much (s, and not past the budget) for the further shortening
    with ``clearance`` (m) described in the module docstring; 0 leaves OMPL's simplified path.
    ``certify`` False skips the spline's check (the caller checks the timed motion instead, and
    calls :func:`certified_path` only where that motion collides): ``path`` is then the spline
    through the last polyline, which may leave the limits or clip a box. ``cancelled``: anything
    with ``is_set()`` (e.g. a threading.Event), or None; once it is set RRTConnect stops at its next
    iteration and the call raises PlanningInterruptedError. ``straight_blocked``: whether the straight
    joint line from start to goal meets a box or the robot (:func:`straight_line_blocked`; the
    caller knows it when it samples several seeds), None: checked here. Where it is clear, it is
    the path.

    Raises InvalidRequestError for a start or goal outside the limits, NoCollisionFreePlanError
    (naming the boxes and self-colliding link pairs on the straight line) when no path is found within the budget or no
    spline through it stays clear.

    One draw at a time per process (OMPL seeds its generators from one process-wide sequence, so two
    threads drawing at once would get each other's random numbers): a second thread waits for the
    first, its budget starting once it draws.
    """
    while not _OMPL_DRAW.acquire(timeout=0.02):
        if cancelled is not None and cancelled.is_set():
            raise PlanningInterruptedError("planning was cancelled (while waiting to sample a collision-free joint path)")
    try:
        return _sample(robot, checker, q_start, q_goal, budget_s, seed, limits, resolution, simplify_s, refit_step,
                       shorten_s, clearance, certify, cancelled, straight_blocked)
    finally:
        _OMPL_DRAW.release()


def _sample(robot, checker, q_start, q_goal, budget_s, seed, limits, resolution, simplify_s, refit_step, shorten_s,
            clearance, certify, cancelled, straight_blocked) -> SampledPath:
    """:func:`sample_collision_free_path` (with the process's draw held)."""
    started = time.perf_counter()
    limits = JointLimits.from_robot(robot) if limits is None else limits
    q_start = np.asarray(q_start, dtype=float).reshape(-1)
    q_goal = np.asarray(q_goal, dtype=float).reshape(-1)
    n = robot.nq
    if q_start.size != n or q_goal.size != n:
        raise InvalidRequestError(f"start and goal need {n} joint positions, got {q_start.size} and {q_goal.size}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidRequestError(f"seed must be an integer >= 0, got {seed!r}")
    lower = np.where(np.isfinite(limits.lower), limits.lower, np.minimum(q_start, q_goal) - UNLIMITED_SPAN)
    upper = np.where(np.isfinite(limits.upper), limits.upper, np.maximum(q_start, q_goal) + UNLIMITED_SPAN)
    for role, q in (("start", q_start), ("goal", q_goal)):
        outside = np.flatnonzero((q < lower - 1e-9) | (q > upper + 1e-9))
        if outside.size:
            j = int(outside[0])
            raise InvalidRequestError(
                f"{role} joint '{robot.joint_names[j]}' = {q[j]:.6g} is outside its limits [{lower[j]:.6g}, {upper[j]:.6g}]")
    checks = 0
    simplified = np.array([q_start, q_goal])
    solve_s = simplify_s_used = 0.0
    polylines = [simplified]
    straight = None  # the spline of the straight joint line, made where it is needed
    if straight_blocked is None:
        straight = joint_path(simplified)
        straight_blocked = path_collision(checker, straight) is not None
    if straight_blocked:
        polylines, checks, solve_s, simplify_s_used = _rrt_connect(
            robot, checker, q_start, q_goal, lower, upper, budget_s, seed, resolution, simplify_s, started,
            shorten_s, clearance, cancelled)
    polyline = polylines[-1]  # the shortened one, when there is one
    path = straight if polyline is simplified and straight is not None else joint_path(polyline)
    sampled = SampledPath(polyline, path, polyline, 0,
                          solve_s, simplify_s_used, time.perf_counter() - started, checks,
                          shortened=polyline is not polylines[0], simplified_length=polyline_length(polylines[0]),
                          length=polyline_length(polyline), polylines=tuple(polylines), certified=False)
    if not certify:
        return sampled
    return certified_path(robot, checker, sampled, limits, refit_step, started)


def certified_path(robot, checker, sampled, limits=None, refit_step=REFIT_STEP, started=None,
                   label="sampled collision-free path") -> SampledPath:
    """``sampled`` (from :func:`sample_collision_free_path`) with a spline inside the position limits
    and certified clear of the boxes: through its last polyline, or through its segments cut into
    ever shorter pieces, else the same for OMPL's simplified polyline (when the last one is the
    shortened one). ``started``: the ``time.perf_counter()`` the sampling started at (for
    ``total_s``). NoCollisionFreePlanError when no such spline is found; its message calls the path ``label``."""
    if sampled.certified:
        return sampled
    limits = JointLimits.from_robot(robot) if limits is None else limits
    polylines = sampled.polylines
    polyline = polylines[-1]
    try:
        waypoints, path, refits = _clear_spline(robot, checker, polyline, limits, refit_step, label)
    except NoCollisionFreePlanError:
        if len(polylines) == 1:
            raise
        polyline = polylines[0]
        waypoints, path, refits = _clear_spline(robot, checker, polyline, limits, refit_step, label)
    total_s = sampled.total_s if started is None else time.perf_counter() - started
    return dataclasses.replace(sampled, waypoints=waypoints, path=path, simplified_waypoints=polyline, refits=refits,
                               total_s=total_s, shortened=polyline is not polylines[0],
                               length=polyline_length(polyline), certified=True)


def _clear_spline(robot, checker, simplified, limits, refit_step, label):
    """(waypoints, spline, refits): the C2 spline through ``simplified``, or through its segments
    cut into ever shorter pieces, that stays inside the limits and clear of the boxes."""
    waypoints = simplified
    refits = 0
    step = refit_step
    while True:
        path = joint_path(waypoints)
        if path_limit_violation(path, limits) is None and path_collision(checker, path) is None:
            return waypoints, path, refits
        if refits == REFITS:
            raise NoCollisionFreePlanError(
                f"no spline through the {label} of robot '{robot.name}' stays clear of "
                f"the boxes and inside the limits (pieces down to {step * 2:.3g} rad)")
        waypoints = _pieces(simplified, step)
        refits += 1
        step *= 0.5


def _rrt_connect(robot, checker, q_start, q_goal, lower, upper, budget_s, seed, resolution, simplify_s, started,
                 shorten_s=0.0, clearance=SHORTEN_CLEARANCE, cancelled=None):
    """OMPL RRTConnect + simplification (+ shortening with ``shorten_s`` > 0): ([simplified
    waypoints (K, nq), shortened waypoints if any], validity checks, solve s, simplify s)."""
    n = robot.nq
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for j in range(n):
        bounds.setLow(j, float(lower[j]))
        bounds.setHigh(j, float(upper[j]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    counter = [0]
    active = [checker.collision_test()]  # the shortening swaps in a checker with the extra clearance
    array = np.array
    values = _state_values(n)

    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(float(resolution))
    motions = _RememberedMotions(info, space, n, active, counter)

    def valid(state):
        # kept with the motion validator's answers: RRTConnect's goal tree tests a new state here,
        # then the motion back to it ends at that state
        key = values(state)
        answer = motions.states.get(key)
        if answer is None:
            counter[0] += 1
            answer = motions.states[key] = not active[0](array(key))
        return answer

    setup.setStateValidityChecker(valid)
    info.setMotionValidator(motions)
    start, goal = space.allocState(), space.allocState()
    for j in range(n):
        start[j] = float(q_start[j])
        goal[j] = float(q_goal[j])
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(og.RRTConnect(info))
    # OMPL's generators are created with the planner, after this seed (OMPL warns that seeding
    # again does not reseed generators that already exist: none of this call's do)
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) + 1)  # OMPL ignores a seed of 0
    finally:
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
    tick = time.perf_counter()
    if cancelled is None:
        setup.solve(float(budget_s))
    else:  # the same time budget, and a cancel ends the draw at RRTConnect's next iteration
        end = tick + float(budget_s)
        setup.solve(ob.PlannerTerminationCondition(lambda: cancelled.is_set() or time.perf_counter() >= end))
        if cancelled.is_set():
            raise PlanningInterruptedError("planning was cancelled (while sampling a collision-free joint path)")
    solve_s = time.perf_counter() - tick
    if not setup.haveExactSolutionPath():
        contacts = _contacts_in_the_way(checker, q_start, q_goal)
        raise NoCollisionFreePlanError(
            f"OMPL RRTConnect found no collision-free joint path for robot '{robot.name}' within {budget_s:.3g} s "
            f"(the straight joint line meets: {', '.join(contacts) or 'nothing at its samples'})")
    left = max(0.0, float(budget_s) - (time.perf_counter() - started))
    tick = time.perf_counter()
    if left > 0.0 and simplify_s > 0.0:  # (OMPL's simplifySolution(0) has no time limit)
        setup.simplifySolution(min(float(simplify_s), left))
    solution = setup.getSolutionPath()
    polylines = [_waypoints(solution, q_start, q_goal)]
    left = min(float(shorten_s), max(0.0, float(budget_s) - (time.perf_counter() - started)))
    if left > 0.0:
        motions.forget()  # the extra clearance gives other answers
        active[0] = checker.widened(clearance).collision_test()  # (kept with the checker for every seed)
        shortened = _shorten(og.PathSimplifier(info), solution, time.perf_counter() + left,
                             lambda: _waypoints(solution, q_start, q_goal))
        if polyline_length(shortened) < polyline_length(polylines[0]) * (1.0 - 1e-9):
            polylines.append(shortened)
    simplify_used = time.perf_counter() - tick
    return polylines, counter[0], solve_s, simplify_used


def _state_values(n):
    """A function giving an OMPL real vector state's ``n`` values as a tuple, in one C call (0.6 us
    for 7 joints; a list comprehension over ``state[j]`` takes 1.35 us, ``np.fromiter`` 3x that)."""
    return operator.itemgetter(*range(n)) if n > 1 else (lambda state: (state[0],))


def _bisection_fractions(count):
    """The fractions k / count (k = 1 .. count - 1) of a segment cut into ``count`` pieces, in the order
    OMPL's discrete motion validator checks them (the middle first, then the middles of the halves,
    breadth first), as an array (computed once per count)."""
    fractions = _BISECTION_FRACTIONS.get(count)
    if fractions is None:
        found, queue = [], collections.deque([(1, count - 1)])
        while queue:
            first, last = queue.popleft()
            middle = (first + last) // 2
            found.append(middle)
            if first < middle:
                queue.append((first, middle - 1))
            if last > middle:
                queue.append((middle + 1, last))
        fractions = _BISECTION_FRACTIONS[count] = np.array(found, dtype=float) / float(count)
    return fractions


_BISECTION_FRACTIONS = {}


class _RememberedMotions(ob.MotionValidator):
    """OMPL's discrete motion validation, with its answers, remembered.

    A segment between two states is valid when its end state and its states ``k / count`` of the
    way (k = 1 .. count - 1; ``count`` the space's ``validSegmentCount``; the start is taken as
    valid) are: the states OMPL's ``DiscreteMotionValidator`` checks, interpolated with the same
    arithmetic (``start + (end - start) * (k / count)``), in its order (only the first invalid one
    found differs where there are several, not the answer). The answer for a segment (its two end
    states' values) and each state's validity (the segments' end states, and the states OMPL asks
    about directly) are kept, so that the shortcutting's repeated
    questions cost a dictionary look-up: the rope shortcut starts its sweep again after every
    shortcut it takes and asks again for the segments it tried, the vertex reduction asks for
    segments the rope shortcut tried, a path's vertices end many segments. So RRTConnect, the
    simplification and the shortening get the same answers, and so take the same steps, as with
    OMPL's validator, for about a quarter less CPU on UR5 and Panda box scenes. ``active[0]`` is the
    validity test; :meth:`forget` must be called when it is swapped."""

    def __init__(self, info, space, n, active, counter):
        super().__init__(info)
        self.space, self.active, self.counter = space, active, counter
        self.values = _state_values(n)
        self.forget()

    def forget(self):
        """Drop the answers kept (the validity test changes)."""
        self.segments, self.states = {}, {}

    def checkMotion(self, first, second):
        start, end = self.values(first), self.values(second)  # tuples of floats: the keys
        key = (start, end)
        valid = self.segments.get(key)
        if valid is None:
            valid = self.segments[key] = self._segment_valid(first, second, start, end)
        return valid

    def _segment_valid(self, first, second, start, end):
        test = self.active[0]
        end_valid = self.states.get(end)
        if end_valid is None:
            self.counter[0] += 1
            end_valid = self.states[end] = not test(np.array(end))
        if not end_valid:
            return False
        count = self.space.validSegmentCount(first, second)
        if count < 2:
            return True
        q_start = np.array(start)
        states = q_start + (np.array(end) - q_start) * _bisection_fractions(count)[:, None]
        for k, q in enumerate(states):
            if test(q):
                self.counter[0] += k + 1
                return False
        self.counter[0] += len(states)
        return True


def _waypoints(solution, q_start, q_goal):
    """The states of an OMPL geometric path as (K, nq) rad, ending exactly at start and goal."""
    n = len(q_start)
    waypoints = np.array([[state[j] for j in range(n)] for state in solution.getStates()], dtype=float)
    waypoints[0], waypoints[-1] = q_start, q_goal
    return waypoints


def _shorten(simplifier, solution, deadline, waypoints):
    """Rounds of OMPL shortcutting on ``solution`` (in place) until a round gains less than
    SHORTEN_MIN_GAIN of the length, SHORTEN_ROUNDS are done or ``time.perf_counter()`` passes
    ``deadline``; the shortened waypoints (K, nq)."""
    length = polyline_length(waypoints())
    for _ in range(SHORTEN_ROUNDS):
        if time.perf_counter() > deadline:
            break
        solution.interpolate(max(SHORTEN_STATES, solution.getStateCount()))
        simplifier.partialShortcutPath(solution)
        simplifier.ropeShortcutPath(solution)
        simplifier.reduceVertices(solution)
        shorter = polyline_length(waypoints())
        gain = length - shorter
        length = shorter
        if gain < SHORTEN_MIN_GAIN * length:
            break
    return waypoints()
