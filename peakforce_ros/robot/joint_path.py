"""A joint path optimised over the whole maneuver, whose CM follows a given CM path.

Sequential convex programming (TrajOpt-style) over the way-points ``q_0 .. q_K`` at times
``t_0 .. t_K`` of the maneuver:

    minimise    sum_k |q_{k+1} - q_k|^2  +  w  sum_k |c(q_k) - c_k|_1
    subject to  q_k fixed for the fixed way-points (start, goal, and any pinned ones),
                lower + margin <= q_k <= upper - margin,

with ``c(q_k)`` the CM (CM coordinates) linearised at the current iterate by
``pin.jacobianCenterOfMass`` and the CM error an exact (L1) penalty, so every subproblem is
feasible and, where the CM path is reachable within the limits, the solution meets it. Each
subproblem is a QP in the steps ``dq_k`` with a trust region ``|dq_k|_inf <= rho``, solved by
Clarabel; a step is kept when it lowers the true merit, else the trust region shrinks.

The result is the global null-space reference of :class:`.cm_mapping.RedundantMapping`: its
way-points lie on the CM path and inside the limits, and the path runs from the start to the
goal, so the dense CM-exact projection arrives at the goal and stays inside the limits. Where
the CM path is not reachable, the result is the joint path whose CM stays as close to it as the
limits allow (in the L1 sense), the path the re-timing strategy times.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import clarabel
import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from peakforce_ros.cm_planner.backends import ClarabelMatrix

#: Joint limit margin (rad or m) kept by the way-points (less where start or goal is closer).
LIMIT_MARGIN = 0.02
#: Way-points of the optimised path (intervals; the fixed ones come on top).
DEFAULT_INTERVALS = 16
#: Weight of the CM error (per metre) against the squared joint path length (rad^2).
CM_ERROR_WEIGHT = 100.0
#: CM error (m) of a way-point counted as on the CM path (the dense CM-exact projection of
#: :class:`.cm_mapping.RedundantMapping` starts from it and removes the rest).
CM_PATH_TOLERANCE = 1e-5
#: Trust region (rad, largest joint step per way-point): first, largest, smallest.
TRUST_FIRST, TRUST_MAX, TRUST_MIN = 0.3, 1.0, 1e-7
#: The iteration stops once on the CM path and a step gains less than this fraction of the merit.
RELATIVE_GAIN = 1e-3
#: The iteration also stops when the largest CM error has not fallen below this fraction of its
#: value this many accepted steps ago.
STALL_FACTOR, STALL_ITERATIONS = 0.5, 4
#: rad: on the CM path, the iteration also stops after a step (not bounded by the trust region) whose
#: size s, after an unbounded step of size s_prev, predicts a next step s^2 / s_prev below this (the
#: steps shrink at least linearly, at rate s / s_prev, where they are Newton steps of the subproblem):
#: the path it saves moves by about that much (UR5 and Panda box scenes: 2e-8 and 6e-7 rad)
SETTLED_STEP = 1e-5


@dataclass(frozen=True)
class JointPath:
    """Way-points ``q`` (K+1, nq; rad) at ``times`` (K+1,; s) of the maneuver, their CM errors
    ``cm_error`` (K+1,; m) from the targets, and the SCP's ``iterations`` and ``solve_s`` (s)."""

    times: np.ndarray
    q: np.ndarray
    cm_error: np.ndarray
    iterations: int
    solve_s: float

    @property
    def on_cm_path(self) -> bool:
        """True if every way-point's CM is on the target CM path (within CM_PATH_TOLERANCE)."""
        return bool(np.all(self.cm_error <= CM_PATH_TOLERANCE))


def straight_joint_line(times, q_start, q_goal):
    """Way-points on the straight joint line, spaced by the fraction of the duration (K+1, nq)."""
    s = (np.asarray(times, dtype=float) - times[0]) / (times[-1] - times[0])
    line = q_start[None, :] + s[:, None] * (q_goal - q_start)[None, :]
    line[0], line[-1] = q_start, q_goal
    return line


def _cm_and_jacobians(robot, q):
    return robot.cm_jacobians(q)


def _cm(robot, q):
    model, data, basis_t = robot.model, robot.data, robot.cm_basis.T
    return np.array([basis_t @ pin.centerOfMass(model, data, qk, False) for qk in q])


def _constraint_matrix(m, nq, d):
    """The constraint matrix of the SCP subproblem (CSC) and the places of the CM Jacobian
    entries in its data (filled in per iteration).

    Variables: steps dq (m * nq), then CM-error slacks s+ and s- (m * d each). Rows: the
    linearised CM path ``J dq - s+ + s- = c_target - c(q)`` (m * d, zero cone); ``dq <= room up``,
    ``-dq <= room down`` (trust region and limits); ``-s+ <= 0``, ``-s- <= 0``.
    """
    rows, cols, slot = [], [], []
    for i in range(m):
        for r in range(d):
            for j in range(nq):
                rows.append(i * d + r)
                cols.append(i * nq + j)
                slot.append(1)
    n_steps, n_slack = m * nq, m * d
    eq_rows = np.arange(n_slack)
    step_rows = np.arange(n_steps)
    slack_cols = np.arange(2 * n_slack)
    rows = np.concatenate([rows, eq_rows, eq_rows, n_slack + step_rows, n_slack + n_steps + step_rows,
                           n_slack + 2 * n_steps + slack_cols])
    cols = np.concatenate([cols, n_steps + eq_rows, n_steps + n_slack + eq_rows, step_rows, step_rows,
                           n_steps + slack_cols])
    values = np.concatenate([np.zeros(len(slot)), -np.ones(n_slack), np.ones(n_slack), np.ones(n_steps),
                             -np.ones(n_steps), -np.ones(2 * n_slack)])
    numbers = np.arange(1, values.size + 1, dtype=float)
    matrix = sp.csc_matrix((numbers, (rows, cols)), shape=(n_slack + 2 * n_steps + 2 * n_slack, n_steps + 2 * n_slack))
    order = matrix.data.astype(np.int64) - 1  # entry of the stacked data -> index into values
    matrix.data = values[order]
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    return matrix, inverse[: len(slot)]


@functools.lru_cache(maxsize=32)
def _subproblem_structure(n_points, free, nq, d):
    """What the SCP subproblems of a path with ``n_points`` way-points, the ``free`` ones (indices)
    optimised, share whatever the data: the transpose of the first-difference matrix of the whole
    path restricted to the free way-points' steps, the constraint matrix with zero CM-Jacobian entries
    and their places in its data (see :func:`_constraint_matrix`), the cones, and the upper triangle of
    the QP's Hessian and the constraint matrix's row indices and column starts as Clarabel reads them
    (:class:`.cm_planner.backends.ClarabelMatrix`). Built once per shape and kept (read only:
    callers copy the constraint matrix's data)."""
    m = len(free)
    rows, cols, vals = [], [], []
    position = {k: i for i, k in enumerate(free)}
    for k in range(n_points - 1):
        for sign, point in ((-1.0, k), (1.0, k + 1)):
            if point in position:
                for j in range(nq):
                    rows.append(k * nq + j)
                    cols.append(position[point] * nq + j)
                    vals.append(sign)
    difference = sp.csc_matrix((vals, (rows, cols)), shape=((n_points - 1) * nq, m * nq))
    hessian = sp.block_diag([2.0 * (difference.T @ difference) + 1e-9 * sp.eye(m * nq),
                             sp.csc_matrix((2 * m * d, 2 * m * d))], format="csc")
    constraints, jacobian_slots = _constraint_matrix(m, nq, d)
    cones = [clarabel.ZeroConeT(m * d), clarabel.NonnegativeConeT(2 * m * nq + 2 * m * d)]
    for matrix in (difference, constraints):
        for array in (matrix.data, matrix.indices, matrix.indptr):
            array.flags.writeable = False
    clarabel_hessian = ClarabelMatrix.of(sp.triu(hessian, format="csc"))
    constraint_pattern = (constraints.indices.tolist(), constraints.indptr.tolist(), constraints.has_canonical_format)
    return difference.T, constraints, jacobian_slots, cones, clarabel_hessian, constraint_pattern


def solved_step(solution, shape) -> np.ndarray | None:
    """The step of an SCP subproblem, Clarabel's primal solution's first ``shape[0] * shape[1]`` entries
    as an array of ``shape`` (way-points, joints; rad), or None when the solver did not report it solved
    (the caller then shrinks its trust region)."""
    if str(solution.status) not in ("Solved", "AlmostSolved"):
        return None
    return np.fromiter(solution.x, dtype=np.float64, count=shape[0] * shape[1]).reshape(shape)


def optimise_joint_path(robot, times, cm_targets, q_init, fixed, limit_margin=LIMIT_MARGIN,
                        max_iterations=40, deadline=None) -> JointPath:
    """The SCP joint path (see the module docstring).

    ``times`` (K+1,; s) and ``cm_targets`` (K+1, cm_dim; m, CM coordinates): the CM path;
    ``q_init`` (K+1, nq): the warm start (e.g. :func:`straight_joint_line`); ``fixed``: indices
    of the way-points held at their ``q_init`` values (0 and K, and pinned way-points).
    ``deadline``: ``time.monotonic()`` value after which the iteration stops with what it has.
    """
    started = time.perf_counter()
    q = np.array(q_init, dtype=float)
    targets = np.asarray(cm_targets, dtype=float)
    n_points, nq = q.shape
    d = robot.cm_dim
    fixed = sorted(set(int(i) for i in fixed) | {0, n_points - 1})
    free = np.array([k for k in range(n_points) if k not in fixed])
    held = q[fixed]
    lower = np.minimum(robot.lower_limits + limit_margin, held.min(axis=0))
    upper = np.maximum(robot.upper_limits - limit_margin, held.max(axis=0))
    q[free] = np.minimum(np.maximum(q[free], lower), upper)
    if free.size == 0:
        return JointPath(np.asarray(times, dtype=float), q, np.linalg.norm(_cm(robot, q) - targets, axis=1), 0,
                         time.perf_counter() - started)
    m = free.size
    difference_t, constraint_template, jacobian_slots, cones, hessian, constraint_pattern = _subproblem_structure(
        n_points, tuple(int(k) for k in free), nq, d)
    constraint_data = constraint_template.data.copy()  # its Jacobian entries are filled in per iteration
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.presolve_enable = False  # keeps the rows, so the data can be updated in place
    # as for the CM plans (cm_planner.backends): these small, well-scaled subproblems meet the stopping
    # tolerances without it, and it costs a third of the solve time (the path moves by 1e-12 rad at most)
    settings.iterative_refinement_enable = False
    solver = None

    def merit(qq, com):
        return float(np.sum(np.diff(qq, axis=0) ** 2)) + CM_ERROR_WEIGHT * float(np.abs(com - targets).sum())

    com, jac = _cm_and_jacobians(robot, q)
    current = merit(q, com)
    rho = TRUST_FIRST
    iterations = 0
    history = []
    previous_size = None  # rad: the last accepted step's size, when the trust region did not bound it
    for iterations in range(1, max_iterations + 1):
        if deadline is not None and time.monotonic() > deadline:
            break
        constraint_data[jacobian_slots] = jac[free].reshape(-1)
        b = np.concatenate([(targets - com)[free].reshape(-1),
                            np.maximum(np.minimum(upper[None, :] - q[free], rho), 0.0).reshape(-1),
                            np.maximum(np.minimum(q[free] - lower[None, :], rho), 0.0).reshape(-1),
                            np.zeros(2 * m * d)])
        linear = np.concatenate([2.0 * (difference_t @ (np.diff(q, axis=0).reshape(-1))), np.full(2 * m * d, CM_ERROR_WEIGHT)])
        # lists, not arrays: Clarabel's binding reads an array element by element (see cm_planner.backends)
        if solver is None:
            constraints = ClarabelMatrix(constraint_template.shape, constraint_data, *constraint_pattern)
            solver = clarabel.DefaultSolver(hessian, linear.tolist(), constraints, b.tolist(), cones, settings)
        else:
            solver.update(q=linear.tolist(), A=constraint_data.tolist(), b=b.tolist())
        step = solved_step(solver.solve(), (m, nq))
        if step is None:
            rho *= 0.5
            if rho < TRUST_MIN:
                break
            continue
        trial = q.copy()
        trial[free] = np.minimum(np.maximum(q[free] + step, lower), upper)
        trial_com, trial_jac = _cm_and_jacobians(robot, trial)
        trial_merit = merit(trial, trial_com)
        size = float(np.abs(step).max())
        if trial_merit < current:
            gain = current - trial_merit
            q, com, jac, current = trial, trial_com, trial_jac, trial_merit
            bounded = size > 0.9 * rho
            rho = min(TRUST_MAX, 2.0 * rho) if bounded else rho
            worst = float(np.abs(com - targets).max())
            if worst <= CM_PATH_TOLERANCE and gain <= RELATIVE_GAIN * current:
                break
            if (worst <= CM_PATH_TOLERANCE and not bounded and previous_size is not None
                    and size * size <= SETTLED_STEP * previous_size):
                break  # settled: the next step would be shorter than SETTLED_STEP
            previous_size = None if bounded else size
            history.append(worst)
            if len(history) > STALL_ITERATIONS and worst > STALL_FACTOR * history[-1 - STALL_ITERATIONS]:
                break  # the CM error no longer shrinks: the CM path is out of reach within the limits
        else:
            rho = 0.5 * min(rho, size)
            if rho < TRUST_MIN:
                break
    error = np.linalg.norm(com - targets, axis=1)
    return JointPath(np.asarray(times, dtype=float), q, error, iterations, time.perf_counter() - started)
