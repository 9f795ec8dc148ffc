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


#: Clarabel solvers kept per thread for the programs' sparsity patterns last seen (see :func:`_kept_program`),
#: about 2 MB each on a 200-stage grid. The 489 programs of the first 50 UR5 and 50 Panda box scenes of
#: seed 1 have 19 patterns (the grid's length: 200 stages plus the knots kept); 8 kept set up 67 solvers,
#: 24 set up 19 (2.6 ms of CPU each).
KEPT_SOLVERS = 24
_KEPT = threading.local()


def _fast_settings():
    """Clarabel's settings for these programs: without iterative refinement and equilibration (about
    40 % less time, the optimum unchanged to 1e-7) and without presolve (it finds no row to drop here:
    the same answers bit for bit; a solver with presolve could not take new data)."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.iterative_refinement_enable = False
    settings.equilibrate_enable = False
    settings.presolve_enable = False
    return settings


def _rows(count, width):
    """Row indices of ``count`` blocks of ``width`` consecutive rows, shape (count, width)."""
    return np.arange(count * width).reshape(count, width)


class _ProgramPattern:
    """The sparsity pattern of the cone program on a grid of ``n`` stages, the squared path speed
    bounded at the inner grid points ``points`` (indices 1 .. n-1, the velocity-limited ones), with
    acceleration rows for ``nq`` joints (0: none), and the Clarabel solver kept for it.

    The constraint matrix is stored as CSC (columns: the variables, see :func:`min_force_timing_cone`)
    once per pattern: its entries that do not depend on the path (the velocity, duration and timing
    rows) are kept, and ``slots`` says where in the CSC values each block of the path's coefficients
    goes (the acceleration and force rows, entries on the fixed zeros ``x_0 = x_N = 0`` left out).
    The right-hand side is kept the same way (``rhs``, the path's parts filled in per program)."""

    def __init__(self, n, points, nq):
        inner = n - 1
        self.n, self.nq = n, nq
        self.col_x = col_x = np.full(n + 1, -1)
        col_x[1:n] = np.arange(inner)
        col_w = np.full(n + 1, -1)
        col_w[1:n] = inner + np.arange(inner)
        col_z = 2 * inner + np.arange(n)
        self.col_f = col_f = 2 * inner + n
        self.variables = variables = col_f + 1
        entries_r, entries_c, entries_v = [], [], []
        slots = {}
        offset, count = 0, 0

        def add(rows, cols, values, slot=None):
            """Entries (broadcast together) in the order of the rows built; columns -1 (fixed zeros)
            dropped. ``slot``: a name for entries whose values come with each program (``values`` a
            placeholder of their shape)."""
            nonlocal count
            rows, cols, values = np.broadcast_arrays(rows, cols, values)
            keep = cols >= 0
            entries_r.append(rows[keep] + offset)
            entries_c.append(cols[keep])
            entries_v.append(values[keep].astype(float))
            kept = int(keep.sum())
            if slot is not None:
                slots[slot] = (keep, np.arange(count, count + kept))
            count += kept

        stage = np.arange(n)
        self.velocity_rows = len(points)
        add(np.arange(len(points)), col_x[points], 1.0)
        offset += len(points)
        add(np.zeros(n, dtype=int), col_z, 1.0)
        offset += 1
        self.acceleration_rows = offset
        if nq:
            for end in (0, 1):
                for sign in (0, 1):
                    rows = _rows(n, nq)
                    add(rows, col_x[stage][:, None], np.zeros((n, nq)), ("acceleration", end, sign, 0))
                    add(rows, col_x[stage + 1][:, None], np.zeros((n, nq)), ("acceleration", end, sign, 1))
                    offset += n * nq
        self.linear_rows = offset
        self.force_rows = offset
        for end in (0, 1):
            rows = _rows(n, 4)
            add(rows[:, 0], col_f, -1.0)
            add(rows[:, 1:], col_x[stage][:, None], np.zeros((n, 3)), ("force", end, 0))
            add(rows[:, 1:], col_x[stage + 1][:, None], np.zeros((n, 3)), ("force", end, 1))
            offset += 4 * n
        rows = _rows(inner, 3)
        inner_points = np.arange(1, n)
        add(rows[:, 0], col_x[inner_points], -1.0)
        add(rows[:, 1], col_x[inner_points], -1.0)
        add(rows[:, 2], col_w[inner_points], -2.0)
        self.speed_rows = offset
        offset += 3 * inner
        rows = _rows(n, 3)
        add(rows[:, 0], col_z, -1.0)
        add(rows[:, 1], col_z, -1.0)
        for point in (stage, stage + 1):
            add(rows[:, 0], col_w[point], -1.0)
            add(rows[:, 1], col_w[point], 1.0)
        self.time_rows = offset
        offset += 3 * n
        self.shape = (offset, variables)
        entries_r, entries_c = np.concatenate(entries_r), np.concatenate(entries_c)
        order = np.lexsort((entries_r, entries_c))  # CSC: by column, rows increasing within one
        position = np.empty_like(order)
        position[order] = np.arange(len(order))
        self.indices = entries_r[order].astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(entries_c, minlength=variables))]).astype(np.int32)
        self.values = np.concatenate(entries_v)[order]
        self.slots = {name: (keep, position[where]) for name, (keep, where) in slots.items()}
        rhs = np.zeros(offset)
        rhs[self.speed_rows:self.time_rows] = np.tile([1.0, -1.0, 0.0], inner)
        self.rhs = rhs
        self.cones = ([clarabel.NonnegativeConeT(self.linear_rows)] + [clarabel.SecondOrderConeT(4)] * (2 * n)
                      + [clarabel.SecondOrderConeT(3)] * (inner + n))
        self.objective = np.zeros(variables)
        self.objective[col_f] = 1.0
        self.solver = None

    def fill(self, values, name, block):
        """Put ``block`` (the slot's full shape, entries on fixed zeros included) into ``values``."""
        keep, where = self.slots[name]
        values[where] = block[keep]

    def matrix(self, values):
        """The constraint matrix (scipy CSC) with the CSC ``values``."""
        return sp.csc_matrix((values, self.indices, self.indptr), shape=self.shape)

    def solve(self, values, rhs):
        """Clarabel's solution with the fast settings (:func:`_fast_settings`): the solver kept for this
        pattern takes the new values (``update``); its set-up, about a fifth of a re-timing's CPU time,
        is not repeated, and its answers are those of a new solver bit for bit."""
        if self.solver is None:
            self.solver = clarabel.DefaultSolver(sp.csc_matrix((self.variables, self.variables)),
                                                 self.objective.tolist(), self.matrix(values), rhs.tolist(), self.cones,
                                                 _fast_settings())
        else:  # (lists: Clarabel reads them in about half the time of arrays, the same numbers)
            self.solver.update(A=values.tolist(), b=rhs.tolist())
        return self.solver.solve()


def _kept_program(n, points, nq):
    """The :class:`_ProgramPattern` for ``n`` stages, velocity-limited ``points`` and ``nq`` acceleration-limited
    joints (0: none), the last :data:`KEPT_SOLVERS` patterns seen on this thread kept with their solvers (every
    smoothing step of a path has its pattern, most paths of one robot share a few)."""
    kept = getattr(_KEPT, "solvers", None)
    if kept is None:
        kept = _KEPT.solvers = collections.OrderedDict()
    key = (n, nq, points.tobytes())
    pattern = kept.get(key)
    if pattern is not None:
        kept.move_to_end(key)
        return pattern
    pattern = kept[key] = _ProgramPattern(n, points, nq)
    while len(kept) > KEPT_SOLVERS:
        kept.popitem(last=False)
    return pattern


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
    points = np.arange(1, n)[np.isfinite(x_max[1:n])]
    bound = None if acceleration_bound is None else np.asarray(acceleration_bound, dtype=float)
    program = _kept_program(n, points, 0 if bound is None else len(bound))
    values = program.values.copy()
    rhs = program.rhs.copy()
    # linear rows (s = b - A v >= 0): joint velocity, the duration, joint accelerations
    rhs[:len(points)] = x_max[points]
    rhs[len(points)] = float(duration)
    stage = np.arange(n)
    half = 0.5 / ds
    if bound is not None:
        nq = len(bound)
        dq_all, ddq_all = path(grid, 1), path(grid, 2)
        for end in (0, 1):
            dq, ddq = dq_all[stage + end], ddq_all[stage + end]  # (N, nq)
            # q'(s_k) u_i + q''(s_k) x_k, k = i + end, in x_i and x_{i+1}
            on_first = -dq * half[:, None] + (ddq if end == 0 else 0.0)
            on_second = dq * half[:, None] + (ddq if end == 1 else 0.0)
            for sign in (0, 1):
                factor = 1.0 if sign == 0 else -1.0
                program.fill(values, ("acceleration", end, sign, 0), factor * on_first)
                program.fill(values, ("acceleration", end, sign, 1), factor * on_second)
        start = program.acceleration_rows
        rhs[start:program.linear_rows] = np.tile(bound, 4 * n)
    # force cones (F, A_k u_i + B_k x_k + C): s = b - A v, so the rows carry minus the coefficients
    for end in (0, 1):
        a_end, b_end = force.A[end:end + n], force.B[end:end + n]  # (N, 3)
        on_first = -a_end * half[:, None] + (b_end if end == 0 else 0.0)
        on_second = a_end * half[:, None] + (b_end if end == 1 else 0.0)
        program.fill(values, ("force", end, 0), -on_first)
        program.fill(values, ("force", end, 1), -on_second)
        block = rhs[program.force_rows + 4 * n * end:program.force_rows + 4 * n * (end + 1)].reshape(n, 4)
        block[:, 1:] = force.C
    # w_i^2 <= x_i as (x_i + 1, x_i - 1, 2 w_i) in the second-order cone: constant rows
    # z_i (w_i + w_{i+1}) >= 2 ds_i as (z_i + r_i, z_i - r_i, 2 sqrt(2 ds_i)), r_i = w_i + w_{i+1}
    rhs[program.time_rows + 2::3] = 2.0 * np.sqrt(2.0 * ds)
    col_x, col_f = program.col_x, program.col_f
    for fast in (True, False):
        if fast:
            solution = program.solve(values, rhs)
        else:  # the default settings are the second try when the fast ones end without an answer
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            variables = program.variables
            solution = clarabel.DefaultSolver(sp.csc_matrix((variables, variables)), program.objective,
                                              program.matrix(values), rhs, program.cones, settings).solve()
        status = str(solution.status)
        if status in SOLVED or status in INFEASIBLE:
            break
    if status in INFEASIBLE:
        raise InfeasibleError(f"no timing of the joint path within its joint limits takes {duration:.6g} s")
    if status not in SOLVED:
        raise ConeSolverError(f"Clarabel ended with status {status} on the force-minimal timing")
    answer = np.asarray(solution.x)
    x = np.zeros(n + 1)
    x[1:n] = np.maximum(answer[col_x[1:n]], 0.0)
    speeds = np.sqrt(x)
    took = timing_duration(grid, speeds)
    if not math.isfinite(took):
        raise ConeSolverError("the cone program's timing does not move along the path")
    return PathTiming(grid, speeds, float(answer[col_f]), took, 1, "interpolation")
