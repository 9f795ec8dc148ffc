"""Transcription of a CM problem into a convex program over the piecewise-constant controls.

Decision vector ``x = [u_0, u_1, ..., u_{K-1}, M]``: the CM acceleration (m/s^2) held constant
on each of K equal steps of ``dt = T / K`` (``dim`` components each), then the peak bound M.
The states are not variables: the CM position and velocity at *any* time t are affine in the
controls, ``c(t) = c0 + v0 t + sum_k w_k(t) u_k``, so start and goal states, via constraints at
arbitrary (off-grid) times and the dynamics are all linear rows in ``x``. This keeps the program
small (K * dim + 1 variables) and every matrix is built with numpy, no Python loop over steps.

Two discretisations of the double integrator:

- ``"zoh"``: exact zero-order hold, the CM acceleration really is piecewise constant;
  ``w_k(t) = tau (t - s_k) - tau^2 / 2`` with ``tau = clip(t - s_k, 0, dt)``, ``s_k = k dt``.
- ``"euler"``: forward Euler, ``c_{k+1} = c_k + dt v_k``, ``v_{k+1} = v_k + dt u_k`` (the paper's
  fidelity mode); between grid points the position is linear, ``w_k(t) = dt max(t - s_{k+1}, 0)``.

A peak bound (:mod:`peakforce_ros.cm_planner.peak_bounds`) adds the rows that bound ``u_k - g``
by M; each via constraint adds its own rows. The result is a :class:`ConvexProgram` that any
backend (:mod:`peakforce_ros.cm_planner.backends`) can solve.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from peakforce_ros.cm_planner.problem import CMProblem, ViaConstraint

#: Via-independent rows of this many recent (problem, time grid, peak bound) combinations are kept
#: (read-only arrays; the re-plans of a maneuver differ in their vias only: its fine and coarse grids),
#: each only up to STATIC_CACHE_NONZEROS non-zeros (about 12 bytes each), so the cache stays small.
STATIC_CACHE_SIZE = 4
STATIC_CACHE_NONZEROS = 200_000
_STATIC_PARTS = OrderedDict()
_STATIC_LOCK = threading.Lock()


@dataclass
class ConvexProgram:
    """``minimise c.x`` s.t. ``A_eq x = b_eq``, ``A_ub x <= b_ub``, and second-order cones.

    ``A_eq`` is a dense array (few rows, each touching every step) or a sparse matrix, so is
    ``A_ub`` (dense when it holds via rows only); the other matrices are sparse.

    ``soc_A``, ``soc_b``, ``soc_dims``: ``soc_b - soc_A x`` stacked into cones of sizes
    ``soc_dims`` (each ``(t, z)`` with ``|z| <= t``). ``lower``, ``upper``: bounds on x
    (``None`` entries mean unbounded; LP backends use them, cone backends turn them into rows).
    """

    c: np.ndarray
    A_eq: np.ndarray | sp.csc_matrix
    b_eq: np.ndarray
    A_ub: np.ndarray | sp.csc_matrix
    b_ub: np.ndarray
    soc_A: sp.csc_matrix | None = None
    soc_b: np.ndarray | None = None
    soc_dims: list = field(default_factory=list)
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    via_rows: list = field(default_factory=list)

    @property
    def num_variables(self) -> int:
        return self.c.size


class Transcription:
    """The time grid and the affine maps from controls to CM position and velocity.

    ``time_steps`` K equal steps on ``[0, problem.duration]``; ``discretisation`` "zoh" or "euler".
    """

    def __init__(self, problem: CMProblem, time_steps: int, discretisation: str):
        self.problem = problem
        self.time_steps = int(time_steps)
        self.discretisation = discretisation
        self.dim = problem.dim
        self.duration = problem.duration
        self.dt = self.duration / self.time_steps
        steps = np.arange(self.time_steps + 1, dtype=np.float64)
        self.times = steps * self.duration / self.time_steps
        self.step_starts = self.times[:-1]
        self.step_ends = self.times[1:]
        self.num_controls = self.time_steps * self.dim
        self.num_variables = self.num_controls + 1
        self.peak_index = self.num_controls

    # --- affine maps, one scalar weight per step; the same weight applies to every component
    def position_weights(self, t) -> np.ndarray:
        """Weights ``w_k(t)`` (shape ``(len(t), K)``, s^2) of each step's control in ``c(t)``."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
        if self.discretisation == "zoh":
            since_start = t - self.step_starts[None, :]
            tau = np.minimum(np.maximum(since_start, 0.0), self.dt)  # np.clip's values without its wrapper
            return tau * since_start - 0.5 * tau**2
        return self.dt * np.maximum(t - self.step_ends[None, :], 0.0)

    def velocity_weights(self, t) -> np.ndarray:
        """Weights (shape ``(len(t), K)``, s) of each step's control in ``v(t)``."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
        if self.discretisation == "zoh":
            return np.minimum(np.maximum(t - self.step_starts[None, :], 0.0), self.dt)
        tolerance = 1e-12 * self.duration
        return np.where(t >= self.step_ends[None, :] - tolerance, self.dt, 0.0)

    def free_position(self, t) -> np.ndarray:
        """CM position (m) at times t with all controls zero: ``c0 + v0 t``, shape ``(len(t), dim)``."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
        return self.problem.start[None, :] + t * self.problem.start_velocity[None, :]

    def position_rows(self, t: float, projection: np.ndarray | None = None) -> np.ndarray:
        """Dense rows (``(rows, num_variables)``) giving ``projection @ (c(t) - c0 - v0 t)``.

        ``projection`` (``(rows, dim)``) defaults to the identity (all components).
        """
        projection = np.eye(self.dim) if projection is None else np.atleast_2d(projection)
        weights = self.position_weights(t)[0]
        rows = np.zeros((projection.shape[0], self.num_variables))
        # column k*dim + j carries w_k * projection[:, j]
        rows[:, : self.num_controls] = (weights[None, :, None] * projection[:, None, :]).reshape(
            projection.shape[0], -1
        )
        return rows

    def velocity_rows(self, t: float) -> np.ndarray:
        """Dense rows (``(dim, num_variables)``) giving ``v(t) - v0``."""
        weights = self.velocity_weights(t)[0]
        rows = np.zeros((self.dim, self.num_variables))
        rows[:, : self.num_controls] = np.kron(weights[None, :], np.eye(self.dim))
        return rows

    # --- constraint rows
    def boundary_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Goal position and velocity at t = T as equality rows ``(A, b)``."""
        problem = self.problem
        T = self.duration
        A = np.vstack([self.position_rows(T), self.velocity_rows(T)])
        b = np.concatenate(
            [
                problem.goal - problem.start - problem.start_velocity * T,
                problem.goal_velocity - problem.start_velocity,
            ]
        )
        return A, b

    def via_rows(self, via: ViaConstraint, via_time: float):
        """Rows of one via at ``via_time``: ``(A_eq, b_eq, A_ub, b_ub)`` (dense)."""
        offset = via.position - self.free_position(via_time)[0]
        if via.kind == "equality":
            A_eq = self.position_rows(via_time)
            return A_eq, offset, np.zeros((0, self.num_variables)), np.zeros(0)
        direction = via.direction
        orthogonal, projection = self._orthogonal_complement(direction)
        rows = self.position_rows(via_time, projection)  # the orthogonal rows, then the direction's
        A_eq = rows[:-1]
        b_eq = orthogonal @ offset
        # direction . c(t) >= direction . position  <=>  -direction . (c - c0 - v0 t) <= -direction . offset
        A_ub = -rows[-1:]
        b_ub = np.array([-direction @ offset])
        return A_eq, b_eq, A_ub, b_ub

    def _orthogonal_complement(self, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`orthogonal_complement` of a via direction, and it with the direction as its last row
        (the projection of all of a via's rows), computed once per direction."""
        cache = self.__dict__.setdefault("_orthogonal_cache", {})
        key = direction.tobytes()
        found = cache.get(key)
        if found is None:
            orthogonal = orthogonal_complement(direction)
            found = cache[key] = (orthogonal, np.vstack([orthogonal, direction[None, :]]))
        return found

    def jerk_rows(self) -> tuple[sp.csc_matrix, np.ndarray]:
        """``|u_{k+1,j} - u_{k,j}| <= jerk_limit * dt`` for every component j, as ``A_ub x <= b_ub``."""
        K, dim = self.time_steps, self.dim
        if self.problem.jerk_limit is None or K < 2:
            return sp.csc_matrix((0, self.num_variables)), np.zeros(0)
        difference = sp.diags([-np.ones(K - 1), np.ones(K - 1)], [0, 1], shape=(K - 1, K))
        D = sp.kron(difference, sp.identity(dim))
        D = sp.hstack([D, sp.csc_matrix((D.shape[0], 1))])
        A = sp.vstack([D, -D]).tocsc()
        b = np.full(A.shape[0], self.problem.jerk_limit * self.dt)
        return A, b

    def build(self, via_times, peak_bound) -> ConvexProgram:
        """The program for fixed via times (one per via, s) and a peak bound (see peak_bounds).

        The rows that depend on the via times (goal and via rows) are stored with a full, fixed
        sparsity pattern (explicit zeros kept), so a backend can update values in place when
        only the via times change. ``program.via_rows[i]`` holds the row slices of via i in
        ``A_eq`` and ``A_ub``.
        """
        static = self._static_parts(peak_bound)
        A_eq_parts, b_eq_parts = [static["boundary_A"]], [static["boundary_b"]]
        A_ub_parts, b_ub_parts = [], []
        via_rows = []
        eq_count, ub_count = static["boundary_A"].shape[0], 0
        for via, via_time in zip(self.problem.vias, via_times):
            A_e, b_e, A_u, b_u = self.via_rows(via, via_time)
            A_eq_parts.append(A_e)
            b_eq_parts.append(b_e)
            A_ub_parts.append(A_u)
            b_ub_parts.append(b_u)
            via_rows.append((slice(eq_count, eq_count + A_e.shape[0]), slice(ub_count, ub_count + A_u.shape[0])))
            eq_count += A_e.shape[0]
            ub_count += A_u.shape[0]
        A_eq = np.vstack(A_eq_parts)
        b_eq = np.concatenate(b_eq_parts)
        if ub_count:
            if static["A_ub"].shape[0]:
                A_ub = sp.vstack([dense_rows_as_sparse(np.vstack(A_ub_parts)), static["A_ub"]], format="csc")
            else:  # nothing to stack under the via rows (cone bound, no jerk limit): they stay dense
                A_ub = np.vstack(A_ub_parts)
            b_ub = np.concatenate(b_ub_parts + [static["b_ub"]])
        else:
            A_ub, b_ub = static["A_ub"], static["b_ub"]
        soc_A, soc_b, soc_dims = static["soc"]
        c = static["c"]
        lower = upper = None
        if soc_A is None:
            # M >= 0 (the cones imply it; a polygon alone does not)
            lower = np.full(self.num_variables, -np.inf)
            upper = np.full(self.num_variables, np.inf)
            lower[self.peak_index] = 0.0
        program = ConvexProgram(c, A_eq, b_eq, A_ub, b_ub, soc_A, soc_b, soc_dims, lower, upper)
        program.via_rows = via_rows
        return program

    def _static_parts(self, peak_bound) -> dict:
        """Rows that do not depend on the via times, built once per peak bound and problem data
        (shared by the transcriptions of the re-plans of one maneuver, which differ in their vias only)."""
        bound_key = (type(peak_bound).__name__, getattr(peak_bound, "circle_segments", None))
        parts = self.__dict__.setdefault("_parts_by_bound", {}).get(bound_key)
        if parts is not None:  # this transcription's own (its problem does not change)
            return parts
        parts = self._shared_static_parts(peak_bound, bound_key + self._static_key())
        self._parts_by_bound[bound_key] = parts
        return parts

    def _shared_static_parts(self, peak_bound, key) -> dict:
        """:meth:`_static_parts` from the cache shared by transcriptions of the same problem data, else built."""
        with _STATIC_LOCK:
            parts = _STATIC_PARTS.get(key)
            if parts is not None:
                _STATIC_PARTS.move_to_end(key)
                return parts
        boundary_A, boundary_b = self.boundary_rows()
        jerk_A, jerk_b = self.jerk_rows()
        bound_A, bound_b = peak_bound.linear_rows(self)
        c = np.zeros(self.num_variables)
        c[self.peak_index] = 1.0
        parts = {
            "boundary_A": boundary_A,
            "boundary_b": boundary_b,
            "A_ub": stack_rows([jerk_A, bound_A], self.num_variables),
            "b_ub": np.concatenate([jerk_b, bound_b]),
            "soc": peak_bound.cone_rows(self),
            "c": c,
        }
        soc_A = parts["soc"][0]
        sparse = (parts["A_ub"],) + (() if soc_A is None else (soc_A,))
        for array in (boundary_A, boundary_b, parts["b_ub"], c, parts["soc"][1]) + tuple(
                part for matrix in sparse for part in (matrix.data, matrix.indices, matrix.indptr)):
            if isinstance(array, np.ndarray):
                array.setflags(write=False)  # shared: a program built from them never changes them
        if parts["A_ub"].nnz + (0 if soc_A is None else soc_A.nnz) > STATIC_CACHE_NONZEROS:
            return parts
        with _STATIC_LOCK:
            _STATIC_PARTS[key] = parts
            while len(_STATIC_PARTS) > STATIC_CACHE_SIZE:
                _STATIC_PARTS.popitem(last=False)
        return parts

    def _static_key(self) -> tuple:
        """Everything the via-independent rows depend on (exact values)."""
        problem = self.problem
        vectors = (problem.start, problem.goal, problem.start_velocity, problem.goal_velocity, problem.gravity_vector)
        return (self.time_steps, self.discretisation, self.dim, float(self.duration), problem.jerk_limit) + tuple(
            np.asarray(v, dtype=np.float64).tobytes() for v in vectors)

    def via_time_gradient(self, via_times, x, eq_duals, ub_duals, via_rows) -> np.ndarray:
        """dM/d(via time) for each via (m/s^3), from the duals of the via rows (envelope theorem).

        The residual of a via row is ``P (c(t) - p)``; its rate in t is ``P v(t)``, so the
        optimal value moves by ``dual . P v(t)`` (Clarabel's sign convention, ``A x + s = b``).
        """
        gradient = np.zeros(len(via_times))
        controls = x[: self.num_controls].reshape(self.time_steps, self.dim)
        for index, (via, via_time) in enumerate(zip(self.problem.vias, via_times)):
            velocity = self.velocity_weights(via_time)[0] @ controls + self.problem.start_velocity
            eq_slice, ub_slice = via_rows[index]
            if via.kind == "equality":
                gradient[index] = eq_duals[eq_slice] @ velocity
            else:
                orthogonal, _ = self._orthogonal_complement(via.direction)
                gradient[index] = eq_duals[eq_slice] @ (orthogonal @ velocity) - ub_duals[ub_slice] @ (
                    via.direction[None, :] @ velocity
                )
        return gradient

    # --- trajectories from a solution
    def grid_states(self, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CM positions and velocities on the time grid (``(K+1, dim)`` each) for controls ``(K, dim)``."""
        problem = self.problem
        dt = self.dt
        velocities = np.vstack([problem.start_velocity, problem.start_velocity + dt * np.cumsum(controls, axis=0)])
        increments = dt * velocities[:-1]
        if self.discretisation == "zoh":
            increments = increments + 0.5 * dt**2 * controls
        positions = np.vstack([problem.start, problem.start + np.cumsum(increments, axis=0)])
        return positions, velocities


def stack_rows(blocks, columns: int) -> sp.csc_matrix:
    """Stack sparse row blocks vertically (CSC), skipping empty ones without a scipy round trip."""
    blocks = [block for block in blocks if block.shape[0]]
    if not blocks:
        return sp.csc_matrix((0, columns))
    if len(blocks) == 1:
        return blocks[0].tocsc()
    return sp.vstack(blocks, format="csc")


def dense_rows_as_sparse(rows: np.ndarray) -> sp.csc_matrix:
    """``rows`` as a CSC matrix keeping every entry (zeros too), so the pattern never changes."""
    count, columns = rows.shape
    indptr = np.arange(0, count * columns + 1, count) if count else np.zeros(columns + 1, dtype=int)
    indices = np.tile(np.arange(count), columns)
    return sp.csc_matrix((rows.T.ravel(), indices, indptr), shape=rows.shape)


def orthogonal_complement(direction: np.ndarray) -> np.ndarray:
    """An orthonormal basis (rows, ``(dim-1, dim)``) of the plane orthogonal to unit ``direction``."""
    _, _, vt = np.linalg.svd(direction[None, :])
    return vt[1:]
