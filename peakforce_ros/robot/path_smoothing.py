"""A collision-free joint path reshaped for a lower re-timed peak base force.

The re-timing (:mod:`.retiming`) finds the force-minimal timing along a *fixed* joint path; which
path it is given decides most of the peak. Without gravity the force is ``-m a_cm``, and along a
timed path the CM acceleration ``a(t) = d^2/dt^2 c(q(t))`` depends on the path's shape. This
module moves the path's way-points so that the peak drops, by sequential convex programming
alternating with the re-timing:

1. Along the current plan (the path ``q(s)``, a natural cubic spline through way-points ``W``
   at fixed path parameters, those of the first path's chord lengths, and its force-minimal
   timing ``s(t)``), a change ``dW`` of the free way-points changes the joint motion by
   ``dq(t) = B(s(t)) dW`` exactly (``B``: the spline's cardinal functions) and the CM by
   ``J_cm(q(t)) dq(t)`` to first order (``pin.jacobianCenterOfMass``), so the CM acceleration by
   the second time difference of that at the samples (``h`` apart, rest at both ends). One
   second-order cone program (Clarabel)

       minimise    F + w |dW|^2
       subject to  |m (a_i + da_i(dW) - g)| <= F                 at the samples i,
                   joint velocities (and accelerations) within the limits at the same timing,
                   positions within the limits less :data:`.joint_path.LIMIT_MARGIN`,
                   d_p(q_k) + grad d_p . dq_k >= min(d_p(q_k), margin_p + CLEARANCE)
                                                  for the robot/box and self-collision pairs p
                                                  that a step can bring that close, at twice
                                                  the force samples' density,
                   |dW|_inf <= rho  (trust region)

   gives the step: a path along which the *same* timing would run with peak ``F``. The
   distances ``d_p`` and their gradients come from coal (nearest points on the two geometries,
   their velocities from Pinocchio's joint Jacobians), for the pairs of the plan's
   :class:`.obstacles.CollisionChecker`: on the links' convex hulls (fast, and never farther
   than the meshes), on the meshes where the hulls come near; a bounding-sphere test skips the
   pairs far apart, and rows that no step within the trust region can reach are left out.
2. The stepped path is re-timed and checked by the caller's ``evaluate`` (the same re-timing,
   the certified collision check and the limit check as any candidate plan); it is accepted
   only when it is collision-free and within the limits and its re-timed peak (RNEA on the
   output samples, the real objective) is lower. Then the trust region grows and the next
   step is linearised along the new timing; otherwise it shrinks. With a separate
   ``collision_free`` check (the caller's ``evaluate`` then leaves the certified collision check
   out, and looks at the output samples only), the certified check is made lazily: the steps are accepted on their peak and limits, and at the
   end the last accepted plan is checked, then, where it collides, the one before, and so on
   (the plan given is clear). The distance rows keep the stepped paths clear (to first order,
   with CLEARANCE to spare), and a step in contact at an output sample is rejected by
   ``evaluate`` at once (the paper arm's steps often reach into its table: taken lazily, the
   next steps build on a colliding path and all are dropped in the end, which put one more
   two-link box scene of the random benchmark above the OMPL peer), so the last accepted plan is
   almost always clear. One certified check per maneuver instead of one per accepted step (each
   15-30 ms of CPU on a UR5 or Panda box scene); the same plans on 40 UR5 and 40 Panda box
   scenes and on the 33 two-link box scenes that RRTConnect solves in 0.5 s.

It stops after :data:`MAX_EVALUATIONS` re-timings (a count, so the result does not depend on the
machine's speed), when no step within the smallest trust region predicts a gain, or, as safety
nets, once ``cpu_budget_s`` of this thread's CPU time is spent or at a deadline (checked before
each step). The result is never worse than
the plan it started from (which it returns unchanged when no step is accepted).
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass

import clarabel
import numpy as np
import pinocchio as pin
import scipy.sparse as sp
import toppra
from scipy.interpolate import CubicSpline

from peakforce_ros.robot.geometric_path import as_joint_path
from peakforce_ros.robot.joint_path import LIMIT_MARGIN
from peakforce_ros.robot.obstacles import approach_rate, bounding_spheres, geometry_sweep_radii, hull_geometry
from peakforce_ros.robot.path_dynamics import LIMIT_SAFETY

#: Samples of the plan (equally spaced in time) at which the cone program bounds the force.
FORCE_SAMPLES = 24
#: Pairs whose distance is within what a step can move them (at most this fraction of the robot's
#: size, ``RobotModel.reach_scale``) of their margin plus CLEARANCE get a linearised distance row.
ACTIVATION = 0.2
#: m: the clearance (on top of a pair's margin) the rows ask of a pair that has it; the spline
#: between the samples and the re-timed samples between them need some room.
CLEARANCE = 0.01
#: m: where a pair's convex hulls come closer than this (above its margin), the distance is the meshes'.
MESH_DISTANCE = 2 * CLEARANCE
#: rad: the trust region on every way-point coordinate: first, largest, smallest.
TRUST_FIRST, TRUST_MAX, TRUST_MIN = 0.1, 0.4, 0.01
#: Weight of the squared step (per rad^2) as a fraction of the current peak (N).
STEP_WEIGHT = 1e-3
#: A step is tried only if the cone program predicts at least this relative gain, and accepted
#: only if the re-timed peak drops by at least this fraction.
MIN_GAIN = 2e-3
#: At most this many stepped paths are re-timed (each costs a cone program, a re-timing and a
#: collision check: 40-90 ms of CPU on a UR5 or Panda box scene). A count, not a time, so that the
#: plan does not depend on the machine's speed or load.
MAX_EVALUATIONS = 3
#: CPU time (s, this thread) after which no further step starts: a safety net, above what
#: MAX_EVALUATIONS steps take.
CPU_BUDGET_S = 0.5


@dataclass(frozen=True)
class SmoothedPath:
    """Result of :func:`smooth_for_peak_force`.

    ``path`` (toppra spline, rad) the plan follows, ``plan`` (what ``evaluate`` returned, or the
    plan given), ``peak`` (N, its re-timed peak), ``initial_peak`` (N),
    ``evaluations`` (stepped paths re-timed), ``accepted`` (steps kept), ``cpu_s`` (this
    thread's CPU time, s), ``stopped`` (why it ended).
    """

    path: object
    plan: object
    peak: float
    initial_peak: float
    evaluations: int
    accepted: int
    cpu_s: float
    stopped: str


def smooth_for_peak_force(robot, checker, path, plan, peak, gravity, limits, evaluate,
                          cpu_budget_s=CPU_BUDGET_S, deadline=None, max_evaluations=MAX_EVALUATIONS,
                          cancelled=None, collision_free=None) -> SmoothedPath:
    """Reshape the joint ``path`` for a lower re-timed peak base force.

    ``path``: way-points (K, nq; rad, start to goal) joined by :func:`.geometric_path.joint_path`,
    or such a spline itself (a natural cubic toppra spline). ``plan``: the current timing of that
    path (``t``, ``q``, ``qd``, ``qdd``: samples from rest to rest, s, rad, rad/s, rad/s^2) and
    ``peak`` (N) its peak base force. ``checker``: the :class:`.obstacles.CollisionChecker` the plan must
    stay clear with. ``gravity`` (3,) m/s^2 (base frame); ``limits``: :class:`.joint_limits.JointLimits`.
    ``evaluate(path, below)`` re-times a stepped ``path`` (a toppra spline) and returns
    ``(peak, plan)``, or None when the plan is not acceptable (collides, breaks a limit, no
    timing fits) or its peak is not below ``below`` (N; it may skip the checks then). ``cpu_budget_s``: this
    thread's CPU time (s) after which no further step starts; ``deadline``: a ``time.monotonic()``
    value, and ``cancelled`` (anything with ``is_set()``, e.g. a threading.Event), with the same
    effect. ``collision_free(plan)``: True when a plan that ``evaluate`` returned is clear of the
    boxes and the robot itself; given, ``evaluate`` need not check collisions and the accepted
    plans are checked lazily (see the module docstring). See the module docstring.
    """
    started = time.thread_time()
    path = as_joint_path(path)
    knots = np.array(path.ss_waypoints, dtype=float)  # kept: a step moves the way-points, not their parameters
    W = np.array(path.waypoints[1], dtype=float)  # duplicates dropped
    current = (W, plan, float(peak), _spline(knots, W))  # way-points, plan, peak (N), their spline
    initial = float(peak)
    rho = TRUST_FIRST
    evaluations = accepted = 0
    chain = []  # the iterates before the current one, in order, with the accepted steps
    stopped = "evaluations"
    linearised = None
    while evaluations < max_evaluations:
        if time.thread_time() - started > cpu_budget_s:
            stopped = "cpu budget"
            break
        if deadline is not None and time.monotonic() > deadline:
            stopped = "deadline"
            break
        if cancelled is not None and cancelled.is_set():
            stopped = "cancelled"
            break
        W, plan_now, peak_now, path_now = current
        if linearised is None:
            linearised = _ConeStep(robot, checker, knots, W, plan_now, gravity, limits, peak_now, rho, path_now)
        step, predicted = linearised.solve(rho)
        if step is None or predicted > peak_now * (1.0 - MIN_GAIN):
            rho *= 0.5
            if rho < TRUST_MIN:
                stopped = "no predicted gain" if step is not None else "no cone solution"
                break
            continue
        trial = W + step
        trial_path = _spline(knots, trial)
        evaluations += 1
        result = evaluate(trial_path, peak_now * (1.0 - MIN_GAIN))
        if result is not None and result[0] < peak_now * (1.0 - MIN_GAIN):
            chain.append(current)
            current = (trial, result[1], float(result[0]), trial_path)
            linearised = None
            accepted += 1
            rho = min(TRUST_MAX, 2.0 * rho)
        else:
            rho *= 0.5
            if rho < TRUST_MIN:
                stopped = "trust region"
                break
    if collision_free is not None:
        while chain and not collision_free(current[1]):  # the last clear one (chain[0]: the plan given)
            current = chain.pop()
            accepted -= 1
            stopped += ", collided"
    _, plan_now, peak_now, path_now = current
    return SmoothedPath(path_now, plan_now, peak_now, initial, evaluations, accepted, time.thread_time() - started, stopped)


def _spline(knots, waypoints):
    """The natural cubic spline through ``waypoints`` (K, nq) at path parameters ``knots`` (K,): the
    :func:`.geometric_path.joint_path` of the first iterate, its way-points moved."""
    return toppra.SplineInterpolator(knots, waypoints, bc_type="natural")


def _path_parameters(path, q):
    """Path parameters (M,) of configurations ``q`` (M, nq) that lie on ``path``, in order: the
    samples' arc length matched to the path's, then one projection step."""
    s0, s1 = path.path_interval
    fine = np.linspace(s0, s1, 2001)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path(fine), axis=0), axis=1))])
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    s = np.interp(along * (arc[-1] / max(along[-1], 1e-300)), arc, fine)
    tangent = path(s, 1)
    s = s + np.einsum("ij,ij->i", q - path(s), tangent) / np.maximum(np.einsum("ij,ij->i", tangent, tangent), 1e-300)
    return np.clip(s, s0, s1)


def _resampled(plan, path, count):
    """The plan at ``count + 1`` equally spaced times: (s (count+1,) path parameters, q, qd, qdd, h s);
    between the plan's samples the path parameter and the rates are interpolated linearly."""
    s_plan = _path_parameters(path, plan.q)
    t = np.linspace(plan.t[0], plan.t[-1], count + 1)
    s = np.interp(t, plan.t, s_plan)
    qd = np.column_stack([np.interp(t, plan.t, column) for column in plan.qd.T])
    qdd = np.column_stack([np.interp(t, plan.t, column) for column in plan.qdd.T])
    return s, path(s), qd, qdd, float(t[1] - t[0])


def _local_spline_rows(knots, s):
    """The natural cubic spline through way-points ``W`` (K, nq) at ``knots`` (K,) on the knot interval
    of each path parameter ``s`` (M,): ``q(s) = a W_i + b W_i+1 + c m_i + d m_i+1`` (``m``: the
    spline's second derivatives at the knots). Returns (the interval's knots i, i + 1 (M, 2); the
    coefficients (3, M, 4) of W_i, W_i+1, m_i, m_i+1 in q, dq/ds and d2q/ds2)."""
    i = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, len(knots) - 2)
    gap = knots[i + 1] - knots[i]
    a = (knots[i + 1] - s) / gap
    b = (s - knots[i]) / gap
    value = np.column_stack([a, b, (a**3 - a) * gap**2 / 6.0, (b**3 - b) * gap**2 / 6.0])
    slope = np.column_stack([-1.0 / gap, 1.0 / gap, -(3.0 * a**2 - 1.0) * gap / 6.0, (3.0 * b**2 - 1.0) * gap / 6.0])
    bend = np.column_stack([np.zeros_like(a), np.zeros_like(a), a, b])
    return np.column_stack([i, i + 1]), np.stack([value, slope, bend])


class _ConeStep:
    """The cone program of one iterate (see the module docstring), for trust regions up to ``rho`` (rad):
    the limit and distance rows that no step within ``rho`` can reach are left out.

    The plan is resampled at ``2 FORCE_SAMPLES + 1`` equally spaced times (the path between two
    force samples can swing closer to a box: the limit and distance rows are at all of them, the
    force cones at every second one). Variables ``x = (dW, dm, dq, F)``: the free way-points' steps
    (free * nq), the steps of the spline's second derivatives there (rad per unit of s^2: the natural
    spline's moments, tied to dW by its tridiagonal continuity equations), the joint changes at the
    samples (``dq_k = B_k dW``, written with the four terms of the sample's knot interval, so that the
    distance and force rows stay sparse and every row of the KKT system is local in time: the same
    program as with ``B_k`` itself, a quarter less solver time on UR5 and Panda box scenes) and the
    peak F (N)."""

    def __init__(self, robot, checker, knots, W, plan, gravity, limits, peak, rho, path=None):
        self.shape = W.shape
        K, nq = W.shape
        free = K - 2
        self.ready = free >= 1  # else nothing to move
        if not self.ready:
            return
        path = _spline(knots, W) if path is None else path
        s, q, qd, qdd, h = _resampled(plan, path, 2 * FORCE_SAMPLES)
        spline = CubicSpline(knots, np.eye(K), bc_type="natural")
        basis = [spline(s, order)[:, 1:-1] for order in (0, 1, 2)]  # (M, free): dq, dq/ds, d2q/ds2 per dW
        tangent, curvature = path(s, 1), path(s, 2)
        norm2 = np.maximum(np.einsum("ij,ij->i", tangent, tangent), 1e-300)
        sd = np.einsum("ij,ij->i", qd, tangent) / norm2
        sdd = np.einsum("ij,ij->i", qdd - curvature * (sd**2)[:, None], tangent) / norm2
        M = len(s)
        n_w, n_q = free * nq, M * nq
        self.n_w, self.col_f = n_w, 2 * n_w + n_q
        rows, cols, values, rhs = [], [], [], []
        closed = [0]  # rows closed so far

        def entries(local_rows, columns, coefficients):
            """Entries (broadcast together) of the rows about to be closed by :func:`close`; columns -1
            (the fixed start and goal) dropped."""
            local_rows, columns, coefficients = np.broadcast_arrays(local_rows, columns, coefficients)
            keep = columns.reshape(-1) >= 0
            rows.append(local_rows.reshape(-1)[keep] + closed[0])
            cols.append(columns.reshape(-1)[keep])
            values.append(coefficients.reshape(-1)[keep])

        def close(right):
            rhs.append(np.asarray(right, dtype=float).reshape(-1))
            closed[0] += len(rhs[-1])

        # columns per way-point (K, nq) of its step dW and of the step dm of the spline's second
        # derivative there, -1 at the start and the goal (fixed; a natural spline's ends have none)
        w_col = np.full((K, nq), -1)
        w_col[1:-1] = np.arange(n_w).reshape(free, nq)
        m_col = np.full((K, nq), -1)
        m_col[1:-1] = n_w + np.arange(n_w).reshape(free, nq)
        q_col = 2 * n_w + np.arange(n_q).reshape(M, nq)  # column of dq[k, j]
        # zero cone: dq_k from the way-points and second derivatives of its knot interval (dq = B dW,
        # but each row with four entries instead of one per free way-point: a sparser KKT system)
        knot, local = _local_spline_rows(knots, s)
        tie = np.arange(n_q).reshape(M, nq)
        entries(tie, q_col, 1.0)
        entries(tie[:, :, None], np.concatenate([w_col[knot], m_col[knot]], axis=1).transpose(0, 2, 1),
                -local[0][:, None, :])
        close(np.zeros(n_q))
        # zero cone: the natural spline's second derivatives at the inner way-points (continuity of
        # the first derivative there)
        gap = np.diff(knots)
        inner = np.arange(1, K - 1)
        moment_rows = np.arange(n_w).reshape(free, nq)
        left, right = gap[inner - 1][:, None, None], gap[inner][:, None, None]
        neighbours = np.stack([inner - 1, inner, inner + 1], axis=1)  # (free, 3) knots
        entries(moment_rows[:, :, None], m_col[neighbours].transpose(0, 2, 1),
                np.concatenate([left / 6.0, (left + right) / 3.0, right / 6.0], axis=2))
        entries(moment_rows[:, :, None], w_col[neighbours].transpose(0, 2, 1),
                np.concatenate([-1.0 / left, 1.0 / left + 1.0 / right, -1.0 / right], axis=2))
        close(np.zeros(n_w))
        # linear rows (s = b - A x >= 0): a value beyond its bound already may not go further; only
        # the rows that a step within rho can reach
        velocity = limits.velocity * LIMIT_SAFETY
        acceleration = limits.acceleration * LIMIT_SAFETY
        lower, upper = limits.lower + LIMIT_MARGIN, limits.upper - LIMIT_MARGIN
        reach_q = rho * np.abs(basis[0]).sum(axis=1)  # (M,) the largest joint change at each sample
        speed_block = basis[1] * sd[:, None]  # (M, free): the joint speed's change per dW
        acceleration_block = basis[2] * (sd**2)[:, None] + basis[1] * sdd[:, None]
        # room (nq, 6, M) per joint, kind (position above and below, speed, acceleration: each up and
        # down) and sample; rows in that order (joint, kind, sample), where a step within rho can use it up
        room = np.stack([upper[:, None] - q.T, q.T - lower[:, None], velocity[:, None] - qd.T, velocity[:, None] + qd.T,
                         acceleration[:, None] - qdd.T, acceleration[:, None] + qdd.T], axis=1)
        change = np.stack([reach_q, reach_q] + [rho * np.abs(speed_block).sum(axis=1)] * 2
                          + [rho * np.abs(acceleration_block).sum(axis=1)] * 2)  # (6, M)
        bounded = np.column_stack([np.ones((nq, 2), dtype=bool), np.repeat(np.isfinite(velocity)[:, None], 2, 1),
                                   np.repeat(np.isfinite(acceleration)[:, None], 2, 1)])  # (nq, 6)
        near = (room <= change[None]) & bounded[:, :, None]
        joint, kind, sample = np.nonzero(near)
        limit_rows = np.arange(len(joint))
        sign = np.where(kind % 2 == 0, 1.0, -1.0)
        position = kind < 2
        entries(limit_rows[position], q_col[sample[position], joint[position]], sign[position])
        rate = ~position
        # the joint speed's change sd dq' and acceleration's sd^2 dq'' + sdd dq', on the four local columns
        at, on = sample[rate], joint[rate]
        local_speed = local[1][at] * sd[at, None]
        local_acceleration = local[2][at] * (sd[at] ** 2)[:, None] + local[1][at] * sdd[at, None]
        block = np.where((kind[rate] < 4)[:, None], local_speed, local_acceleration)
        entries(limit_rows[rate][:, None], np.concatenate([w_col[knot[at]], m_col[knot[at]]], axis=1)[np.arange(len(at)), :, on],
                sign[rate][:, None] * block)
        close(np.maximum(room[near], 0.0))
        self.trust_start = closed[0]
        for sign in (1.0, -1.0):  # trust region |dW| <= rho
            entries(np.arange(n_w), np.arange(n_w), sign)
            close(np.full(n_w, rho))
        if not checker.empty:
            samples, gradients, slack = _distance_rows(robot, checker, q, basis[0], rho)
            entries(np.arange(len(samples))[:, None], q_col[samples], -gradients)
            close(slack)
        linear_rows = closed[0] - n_q - n_w
        # force cones at every second sample: (F, m (a_i - g) + m (J dq)''_i), the CM change's second
        # differences (rest at both ends: even reflection)
        model, data = robot.model, robot.data
        mass = float(robot.total_mass)
        gravity = np.asarray(gravity, dtype=float).reshape(3)
        force_at = np.arange(0, M, 2)
        # (C, 3, nq): the CM Jacobians at the force samples
        jacobians = np.array([np.array(pin.jacobianCenterOfMass(model, data, q[k], False)) for k in force_at])
        accelerations = []
        for i in force_at:
            pin.centerOfMass(model, data, q[i], qd[i], qdd[i], False)
            accelerations.append(np.array(data.acom[0]))
        # per cone: its row 0 holds -F, rows 1-3 the second difference of J dq at (i - 2, i, i + 2)
        # (reflected at both ends), in the order the rows were once added one cone at a time
        count = len(force_at)
        neighbours = np.column_stack([np.where(force_at == 0, 2, force_at - 2), force_at,
                                      np.where(force_at == M - 1, M - 3, force_at + 2)])  # (C, 3) samples
        weights = np.array([1.0, -2.0, 1.0])
        base = closed[0] + 4 * np.arange(count)
        cone_rows = np.broadcast_to(base[:, None, None, None] + np.arange(1, 4)[None, None, :, None], (count, 3, 3, nq))
        cone_cols = np.broadcast_to(q_col[neighbours][:, :, None, :], (count, 3, 3, nq))
        cone_values = -mass * weights[None, :, None, None] / (2.0 * h) ** 2 * jacobians[neighbours // 2]
        rows.append(np.column_stack([base, cone_rows.reshape(count, -1)]).reshape(-1))
        cols.append(np.column_stack([np.full(count, self.col_f), cone_cols.reshape(count, -1)]).reshape(-1))
        values.append(np.column_stack([np.full(count, -1.0), cone_values.reshape(count, -1)]).reshape(-1))
        close(np.column_stack([np.zeros(count), mass * (np.array(accelerations) - gravity)]))
        total = closed[0]
        self.A = sp.csc_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(total, self.col_f + 1))
        self.b = np.concatenate(rhs)
        # a non-finite coefficient (a degenerate sample) would stop the solver: no step from this iterate
        self.ready = bool(np.all(np.isfinite(self.A.data)) and np.all(np.isfinite(self.b)))
        self.cones = ([clarabel.ZeroConeT(n_q + n_w), clarabel.NonnegativeConeT(linear_rows)]
                      + [clarabel.SecondOrderConeT(4)] * len(force_at))
        weight = STEP_WEIGHT * max(peak, 1e-9)
        diagonal = np.arange(n_w)  # the step's weight on dW alone (built as CSC: a fifth of sp.diags' time)
        self.P = sp.csc_matrix((np.full(n_w, 2.0 * weight), diagonal, np.concatenate([diagonal, np.full(n_w + n_q + 2, n_w)])),
                               shape=(self.col_f + 1, self.col_f + 1))
        self.c = np.zeros(self.col_f + 1)
        self.c[self.col_f] = 1.0
        self.rho = float(rho)

    def solve(self, rho):
        """(dW (K, nq), zero rows at start and goal; predicted peak N) for the trust region ``rho`` (rad,
        at most the one the rows were chosen for), or (None, inf)."""
        if not self.ready:
            return None, np.inf
        b = self.b.copy()
        b[self.trust_start:self.trust_start + 2 * self.n_w] = min(float(rho), self.rho)
        for fast in (True, False):
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            settings.iterative_refinement_enable = not fast  # a third less time; the default settings next
            solution = clarabel.DefaultSolver(self.P, self.c, self.A, b, self.cones, settings).solve()
            if str(solution.status) in ("Solved", "AlmostSolved"):
                break
        else:
            return None, np.inf
        x = np.asarray(solution.x)
        step = np.zeros(self.shape)
        step[1:-1] = x[:self.n_w].reshape(self.shape[0] - 2, self.shape[1])
        return step, float(x[self.col_f])


class _PairGeometry:
    """The checker's collision pairs as the distance rows see them, made once per checker (a request's
    smoothing builds several cone programs on it): the hull geometry (:func:`.obstacles.hull_geometry`;
    each call makes its own data), per pair its two objects, their parent joints (0: a box, fixed to the
    base), whether it is a robot/box pair, its margin (m), the sum of its two bounding spheres' radii (m),
    its sweep radius (m per rad of each joint, :func:`.obstacles.geometry_sweep_radii`; a box does not
    move), and per joint the velocity variables that move it (``carried_by``, (njoints, nv) of 0 and 1)."""

    def __init__(self, robot, checker):
        self.geometry = geometry = hull_geometry(robot, checker)
        objects = geometry.geometryObjects
        self.first = np.array([int(p.first) for p in geometry.collisionPairs], dtype=int)
        self.second = np.array([int(p.second) for p in geometry.collisionPairs], dtype=int)
        self.is_box = np.array([objects[int(b)].name.startswith("box:") for b in self.second], dtype=bool)
        self.margins = np.where(self.is_box, checker.margin, checker.self_margin)
        self.centres_local, radii = bounding_spheres(geometry)
        self.radius = radii[self.first] + radii[self.second]
        carried = geometry_sweep_radii(robot)
        self.pair_radii = np.array([carried[a] + (carried[b] if b < len(carried) else 0.0)
                                    for a, b in zip(self.first, self.second)]).reshape(len(self.first), robot.nq)
        self.joint_first = np.array([int(objects[int(a)].parentJoint) for a in self.first], dtype=int)
        self.joint_second = np.where(self.is_box, 0, [int(objects[int(b)].parentJoint) for b in self.second])
        # (njoints, nv): 1 where the velocity variable moves the joint (its chain to the base), 0 for the base
        model = robot.model
        self.carried_by = np.zeros((model.njoints, model.nv))
        for joint in range(1, model.njoints):
            for ancestor in model.supports[joint]:
                if ancestor > 0:
                    start, width = model.joints[ancestor].idx_v, model.joints[ancestor].nv
                    self.carried_by[joint, start:start + width] = 1.0


_PAIR_GEOMETRY = weakref.WeakKeyDictionary()


def _pair_geometry(robot, checker) -> _PairGeometry:
    """The :class:`_PairGeometry` of ``checker`` (made on first use)."""
    pairs = _PAIR_GEOMETRY.get(checker)
    if pairs is None:
        pairs = _PAIR_GEOMETRY[checker] = _PairGeometry(robot, checker)
    return pairs


def _distance_rows(robot, checker, q, basis, rho):
    """Linearised distance rows ``-grad d_p(q_k) . dq_k <= d_p(q_k) - min(d_p(q_k), margin_p + CLEARANCE)``
    at the configurations ``q`` (M, nq) of the path, for the pairs within what a step within the
    trust region ``rho`` (rad) can move them (their geometries' sweep radii,
    :func:`.obstacles.geometry_sweep_radii`, times the largest joint change, at most ACTIVATION
    of the robot's size) of their margin plus CLEARANCE, and of those only the rows that
    the linearised distance can reach within ``rho``. Returns (index into q (R,), gradient (R, nq) m/rad,
    right-hand side (R,) m). ``basis`` (M, free): where its row is zero (start, goal) nothing moves.
    M is odd: a pair is looked at on an odd configuration only when its row binds on a neighbour.
    The distances are the convex hulls' (:func:`.obstacles.hull_geometry`: no more than the meshes', and GJK
    is fast on them), the meshes' where the hulls are within MESH_DISTANCE of the margin. The gradient
    is along the separating normal from the first geometry to the second (the nearest points' difference,
    coal's normal where the two overlap, the difference then pointing the other way)."""
    pairs = _pair_geometry(robot, checker)
    # fresh data per call: coal starts each pair's GJK from its last answer, so that the nearest points (not
    # unique between parallel faces) would otherwise depend on the calls before
    geometry, gdata = pairs.geometry, pairs.geometry.createData()
    model, mdata = robot.model, checker.model_data
    first, second, margins = pairs.first, pairs.second, pairs.margins
    margins_m = margins.tolist()
    centres_local, radius, pair_radii = pairs.centres_local, pairs.radius, pairs.pair_radii
    M, count = len(q), len(first)
    joint_change = rho * np.abs(basis).sum(axis=1)  # (M,) the largest change of any joint at each configuration
    # per pair, how far (m per rad of each joint) its two geometries can approach (the boxes do not move)
    reach = np.minimum(joint_change[:, None] * pair_radii.sum(axis=1)[None, :], ACTIVATION * robot.reach_scale)
    slack = np.full((M, count), np.inf)  # distance above margin + CLEARANCE, where the pair is near
    gradients = np.zeros((M, count, robot.nq))
    # the even configurations first, each pair skipped while a lower bound on its distance (the last
    # one found less the sweep since: radii times the joint motion) keeps it away; an odd
    # configuration only for the pairs near at a neighbour
    known = np.full(count, -np.inf)  # lower bound (m) on each pair's distance at the last even configuration
    previous = q[0]
    for parity in (0, 1):
        found = []  # per configuration with rows: (k, pairs, distances, witnesses, joint Jacobian)
        for k in range(parity, M, 2):
            active = margins + CLEARANCE + reach[k]
            if parity == 0:
                known = known - pair_radii @ np.abs(q[k] - previous)
                previous = q[k]
                candidates = known < active
            else:
                # only where a neighbour's row binds (its linearised distance can use up its slack)
                binds = [np.isfinite(slack[n]) & (slack[n] <= np.abs(gradients[n]).sum(axis=1) * joint_change[n])
                         for n in (k - 1, min(k + 1, M - 1))]
                candidates = binds[0] | binds[1]
            if not np.any(basis[k]) or not candidates.any():
                continue
            jacobian = pin.computeJointJacobians(model, mdata, q[k])  # and the joint placements
            pin.updateGeometryPlacements(model, mdata, geometry, gdata)
            centres = np.array([placement.act(c) for placement, c in zip(gdata.oMg, centres_local)])
            spheres = np.linalg.norm(centres[first] - centres[second], axis=1) - radius
            if parity == 0:
                known = np.where(candidates, spheres, known)
            meshes_placed = False
            near, distances, witnesses = [], [], []  # the pairs within reach, their distances, nearest points, normals
            active_m = active.tolist()
            for p in np.flatnonzero(candidates & (spheres < active)).tolist():
                result = pin.computeDistance(geometry, gdata, p)
                distance = result.min_distance
                if parity == 0:
                    known[p] = distance
                if distance > active_m[p]:
                    continue
                if distance < margins_m[p] + MESH_DISTANCE:  # near: the hull can be well off a concave mesh
                    if not meshes_placed:
                        pin.updateGeometryPlacements(model, mdata, checker.geometry, checker.geometry_data)
                        meshes_placed = True
                    result = pin.computeDistance(checker.geometry, checker.geometry_data, p)
                    distance = result.min_distance
                near.append(p)
                distances.append(distance)
                witnesses.append((result.getNearestPoint1(), result.getNearestPoint2(), result.normal))
            if near:
                found.append((k, near, distances, witnesses, jacobian.copy()))
        if found:
            at = np.concatenate([np.full(len(near), k) for k, near, _, _, _ in found])
            near = np.concatenate([near for _, near, _, _, _ in found])
            distances = np.concatenate([distances for _, _, distances, _, _ in found])
            witnesses = [w for _, _, _, ws, _ in found for w in ws]
            jacobians = np.repeat(np.array([j for _, _, _, _, j in found]), [len(f[1]) for f in found], axis=0)
            slack[at, near] = distances - (margins[near] + CLEARANCE)
            gradients[at, near] = _separation_rates(pairs, near, distances, witnesses, jacobians)
    # a row binds only if the linearised distance can fall by its slack within the trust region
    reachable = np.abs(gradients).sum(axis=2) * joint_change[:, None]
    rows, columns = np.nonzero(np.isfinite(slack) & (slack <= reachable))
    return rows, gradients[rows, columns], np.maximum(slack[rows, columns], 0.0)


def _separation_rates(pairs, near, distances, witnesses, jacobians):
    """(R, nq) m/rad: the rate of the distance of each pair ``near`` (R indices into ``pairs``, a
    :class:`_PairGeometry`), from its ``distances`` (R,) m, coal's ``witnesses`` (R of: nearest point on
    the first geometry, on the second, normal from the first to the second; base frame, m) and the
    joint Jacobians (R, 6, nv) at its configuration (``pin.computeJointJacobians``: world frame, the
    spatial velocity at the origin): the second point's velocity along the separating normal less the
    first's, per joint. The normal is the nearest points' difference, coal's own where the two overlap
    (the difference then points from the second into the first) or touch. A point ``p`` fixed to a
    joint moves at ``v_0 + w x p`` (``(v_0, w)``: the Jacobian's columns of the joints that carry it),
    so ``n . v = n . v_0 + (p x n) . w``; a box does not move."""
    points_first, points_second, coal_normals = (np.array(column, dtype=float) for column in zip(*witnesses))
    normals = points_second - points_first
    length = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    apart = (length > 1e-9) & (distances > 0.0)
    normals = np.where(apart[:, None], normals / np.where(apart, length, 1.0)[:, None], coal_normals)
    linear, angular = jacobians[:, :3], jacobians[:, 3:]
    carried = pairs.carried_by

    def moment(points):  # p x n per row
        return np.column_stack([points[:, 1] * normals[:, 2] - points[:, 2] * normals[:, 1],
                                points[:, 2] * normals[:, 0] - points[:, 0] * normals[:, 2],
                                points[:, 0] * normals[:, 1] - points[:, 1] * normals[:, 0]])

    along = np.einsum("ri,rin->rn", normals, linear)
    first = (along + np.einsum("ri,rin->rn", moment(points_first), angular)) * carried[pairs.joint_first[near]]
    second = (along + np.einsum("ri,rin->rn", moment(points_second), angular)) * carried[pairs.joint_second[near]]
    return second - first
