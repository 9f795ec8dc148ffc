"""The force-minimal timing of a fixed joint path in a given duration, as one second-order cone program.

Along the path (grid ``s_0 .. s_N``, the same stages as TOPP-RA's) the variables are the squared
path speeds ``x_i = sd_i^2`` and the peak force ``F``; the path acceleration of stage i is
``u_i = (x_{i+1} - x_i) / (2 ds_i)`` (constant per stage, as in TOPP-RA). With the base force
affine in ``(u, x)`` (:mod:`.path_dynamics`) the program is (Verscheure et al. 2009)::

    minimise F
    subject to  |A_k u_i + B_k x_k + C| <= F   at both ends k = i, i+1 of every stage i
                x_i <= min_j (v_j / |q'_j(s_i)|)^2           (joint velocity limits)
                |q'(s_k) u_i + q''(s_k) x_k| <= a            at both ends of every stage (acceleration)
                w_i^2 <= x_i,  z_i (w_i + w_{i+1}) >= 2 ds_i,  sum z_i <= T
                x_0 = x_N = 0                                 (rest to rest)

``z_i`` bounds the time of stage i, ``2 ds_i / (sd_i + sd_{i+1})``, so the motion takes at most T.
This is TOPP-RA's discretisation (its "interpolation" scheme) with the force ball itself in place
of TOPP-RA's circumscribing polytope, so its peak is at most the TOPP-RA search's (which may
exceed its bound by the polytope's radial error) and it is found in one solve (Clarabel) instead
of a search over the bound.
"""

from __future__ import annotations

import collections
import math
import threading

import clarabel
import numpy as np
import scipy.sparse as sp

from peakforce_ros.errors import InfeasibleError, InvalidRequestError
from peakforce_ros.robot.path_dynamics import path_force, squared_speed_bound
from peakforce_ros.robot.path_timing import PathTiming, timing_duration

#: Clarabel statuses whose solution is used.
SOLVED = ("Solved", "AlmostSolved")
INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible")


class ConeSolverError(RuntimeError):
    """Clarabel stopped without a solution or a proof of infeasibility (the caller may fall back)."""


#: Clarabel solvers kept per thread for the programs' sparsity patterns last seen (see :func:`_fast_solver`).
KEPT_SOLVERS = 8
_KEPT = threading.local()


def _fast_solver(matrix, rhs, cones, objective, layout):
    """A Clarabel solver of the program (zero quadratic term, ``objective``, ``matrix``, ``rhs``,
    ``cones``; ``layout``: what fixes the cones besides the matrix's shape) with the fast settings:
    without iterative refinement and equilibration (about 40 % less time on these programs, the
    optimum unchanged to 1e-7) and without presolve (it finds no row to drop here: the same answers
    bit for bit). A solver set up for the same sparsity pattern (the same grid length and limited
    points: every smoothing step of a path, most paths of one robot) is reused with the new data
    (``update``): its set-up, about a fifth of a re-timing's CPU time, is not repeated, and its
    answers are those of a new solver bit for bit."""
    kept = getattr(_KEPT, "solvers", None)
    if kept is None:
        kept = _KEPT.solvers = collections.OrderedDict()
    key = (matrix.shape, layout, matrix.indptr.tobytes(), matrix.indices.tobytes())
    solver = kept.get(key)
    if solver is not None:
        kept.move_to_end(key)
        solver.update(A=matrix, b=rhs)
        return solver
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.iterative_refinement_enable = False
    settings.equilibrate_enable = False
    settings.presolve_enable = False
    variables = matrix.shape[1]
    solver = clarabel.DefaultSolver(sp.csc_matrix((variables, variables)), objective, matrix, rhs, cones, settings)
    kept[key] = solver
    while len(kept) > KEPT_SOLVERS:
        kept.popitem(last=False)
    return solver


def _rows(count, width):
    """Row indices of ``count`` blocks of ``width`` consecutive rows, shape (count, width)."""
    return np.arange(count * width).reshape(count, width)


def min_force_timing_cone(robot, path, duration, gravity, velocity_bound, acceleration_bound, grid) -> PathTiming:
    """The timing of ``path`` (a toppra geometric path) in at most ``duration`` s with the smallest
    peak base force (N), rest to rest.

    ``velocity_bound`` (nq,) rad/s, finite; ``acceleration_bound`` (nq,) rad/s^2 or None (the
    bounds as imposed, already scaled). ``grid``: the stages' ends, increasing path parameters from
    the start to the end of the path (see :func:`.path_timing.timing_grid`).
    Raises InfeasibleError when no timing within the bounds takes ``duration``, ConeSolverError
    when Clarabel ends otherwise without a solution.
    """
    if not math.isfinite(duration) or duration <= 0.0:
        raise InvalidRequestError(f"duration must be a positive number of seconds, got {duration!r}")
    grid = np.asarray(grid, dtype=float)
    n = len(grid) - 1
    ds = np.diff(grid)
    force = path_force(robot, path, grid, gravity)
    x_max = squared_speed_bound(path, grid, velocity_bound)
    # variables: x_1 .. x_{N-1}, w_1 .. w_{N-1}, z_0 .. z_{N-1}, F   (x_0 = x_N = w_0 = w_N = 0)
    inner = n - 1
    col_x = np.full(n + 1, -1)
    col_x[1:n] = np.arange(inner)
    col_w = np.full(n + 1, -1)
    col_w[1:n] = inner + np.arange(inner)
    col_z = 2 * inner + np.arange(n)
    col_f = 2 * inner + n
    variables = col_f + 1
    entries_r, entries_c, entries_v = [], [], []
    rhs = []
    offset = 0

    def add(rows, cols, values):
        """Entries of the constraint matrix (broadcast together); columns -1 (fixed zeros) dropped."""
        rows, cols, values = np.broadcast_arrays(rows, cols, values)
        keep = cols >= 0
        entries_r.append(rows[keep] + offset)
        entries_c.append(cols[keep])
        entries_v.append(values[keep])

    # linear rows (s = b - A v >= 0): joint velocity, the duration, joint accelerations
    limited = np.isfinite(x_max[1:n])
    points = np.arange(1, n)[limited]
    add(np.arange(len(points)), col_x[points], 1.0)
    rhs.append(x_max[points])
    offset += len(points)
    add(np.zeros(n, dtype=int), col_z, 1.0)
    rhs.append([float(duration)])
    offset += 1
    stage = np.arange(n)
    half = 0.5 / ds
    if acceleration_bound is not None:
        bound = np.asarray(acceleration_bound, dtype=float)
        nq = len(bound)
        for end in (stage, stage + 1):
            dq, ddq = path(grid[end], 1), path(grid[end], 2)  # (N, nq)
            # q'(s_k) u_i + q''(s_k) x_k, k = end, in x_i and x_{i+1}
            on_first = -dq * half[:, None] + np.where((end == stage)[:, None], ddq, 0.0)
            on_second = dq * half[:, None] + np.where((end == stage + 1)[:, None], ddq, 0.0)
            for sign in (1.0, -1.0):
                rows = _rows(n, nq)
                add(rows, col_x[stage][:, None], sign * on_first)
                add(rows, col_x[stage + 1][:, None], sign * on_second)
                rhs.append(np.tile(bound, n))
                offset += n * nq
    linear_rows = offset
    # force cones (F, A_k u_i + B_k x_k + C): s = b - A v, so the rows carry minus the coefficients
    for end in (stage, stage + 1):
        a_end, b_end = force.A[end], force.B[end]  # (N, 3)
        on_first = -a_end * half[:, None] + np.where((end == stage)[:, None], b_end, 0.0)
        on_second = a_end * half[:, None] + np.where((end == stage + 1)[:, None], b_end, 0.0)
        rows = _rows(n, 4)
        add(rows[:, 0], col_f, -1.0)
        add(rows[:, 1:], col_x[stage][:, None], -on_first)
        add(rows[:, 1:], col_x[stage + 1][:, None], -on_second)
        block = np.zeros((n, 4))
        block[:, 1:] = force.C
        rhs.append(block.reshape(-1))
        offset += 4 * n
    # w_i^2 <= x_i as (x_i + 1, x_i - 1, 2 w_i) in the second-order cone
    rows = _rows(inner, 3)
    points = np.arange(1, n)
    add(rows[:, 0], col_x[points], -1.0)
    add(rows[:, 1], col_x[points], -1.0)
    add(rows[:, 2], col_w[points], -2.0)
    rhs.append(np.tile([1.0, -1.0, 0.0], inner))
    offset += 3 * inner
    # z_i (w_i + w_{i+1}) >= 2 ds_i as (z_i + r_i, z_i - r_i, 2 sqrt(2 ds_i)), r_i = w_i + w_{i+1}
    rows = _rows(n, 3)
    add(rows[:, 0], col_z, -1.0)
    add(rows[:, 1], col_z, -1.0)
    for point in (stage, stage + 1):
        add(rows[:, 0], col_w[point], -1.0)
        add(rows[:, 1], col_w[point], 1.0)
    block = np.zeros((n, 3))
    block[:, 2] = 2.0 * np.sqrt(2.0 * ds)
    rhs.append(block.reshape(-1))
    offset += 3 * n
    matrix = sp.csc_matrix((np.concatenate(entries_v), (np.concatenate(entries_r), np.concatenate(entries_c))),
                           shape=(offset, variables))
    cones = ([clarabel.NonnegativeConeT(linear_rows)] + [clarabel.SecondOrderConeT(4)] * (2 * n)
             + [clarabel.SecondOrderConeT(3)] * (inner + n))
    objective = np.zeros(variables)
    objective[col_f] = 1.0
    rhs = np.concatenate([np.asarray(r, dtype=float) for r in rhs])
    for fast in (True, False):
        if fast:
            solver = _fast_solver(matrix, rhs, cones, objective, (linear_rows, n))
        else:  # the default settings are the second try when the fast ones end without an answer
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            solver = clarabel.DefaultSolver(sp.csc_matrix((variables, variables)), objective, matrix, rhs, cones,
                                            settings)
        solution = solver.solve()
        status = str(solution.status)
        if status in SOLVED or status in INFEASIBLE:
            break
    if status in INFEASIBLE:
        raise InfeasibleError(f"no timing of the joint path within its joint limits takes {duration:.6g} s")
    if status not in SOLVED:
        raise ConeSolverError(f"Clarabel ended with status {status} on the force-minimal timing")
    values = np.asarray(solution.x)
    x = np.zeros(n + 1)
    x[1:n] = np.maximum(values[col_x[1:n]], 0.0)
    speeds = np.sqrt(x)
    took = timing_duration(grid, speeds)
    if not math.isfinite(took):
        raise ConeSolverError("the cone program's timing does not move along the path")
    return PathTiming(grid, speeds, float(values[col_f]), took, 1, "interpolation")
