"""Solver backends behind one small interface: ``backend.solve(program) -> BackendSolution``.

- :class:`ClarabelBackend`: interior-point conic solver (equalities, inequalities, second-order
  cones), used by the exact method.
- :class:`HighsBackend`: HiGHS through ``scipy.optimize.linprog`` (linear programs only), used by
  the paper and lp methods.

A backend knows nothing about CM problems; a method never builds solver-specific data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from peakforce_ros.cm_planner.transcription import ConvexProgram


def _block_data(block) -> np.ndarray:
    """Values of a block in CSC order (a dense block is stored with its full pattern)."""
    return block.T.ravel() if isinstance(block, np.ndarray) else block.data


def _block_coordinates(block, row_offset):
    """Row and column of every entry of a block, in the order of :func:`_block_data`."""
    if isinstance(block, np.ndarray):  # column-major, every entry (zeros too)
        count, columns = block.shape
        return np.tile(np.arange(count), columns) + row_offset, np.repeat(np.arange(columns), count)
    return block.indices + row_offset, np.repeat(np.arange(block.shape[1]), np.diff(block.indptr))


def _block_pattern(block):
    return ("dense", block.shape) if isinstance(block, np.ndarray) else block.indices


@dataclass
class BackendSolution:
    """``status``: "optimal", "infeasible" or "failed"; ``x`` the solution (None unless optimal)."""

    status: str
    x: np.ndarray | None
    objective: float
    message: str = ""
    eq_duals: np.ndarray | None = None
    ub_duals: np.ndarray | None = None

    @property
    def optimal(self) -> bool:
        return self.status == "optimal"


def _same_pattern(a, b) -> bool:
    if isinstance(a, tuple) or isinstance(b, tuple):
        return a == b if isinstance(a, tuple) and isinstance(b, tuple) else False
    return np.array_equal(a, b)


class ClarabelBackend:
    """Clarabel (conic interior point). Finite variable bounds become inequality rows.

    With ``reuse`` the backend keeps one solver per sparsity pattern and, when a later program
    has the same pattern (only values changed, as when a via time moves), updates its data in
    place instead of setting up a new solver.
    """

    name = "clarabel"

    def __init__(self, tolerance: float = 1e-9, reuse: bool = True):
        self.tolerance = tolerance
        self.reuse = reuse
        self._solvers = {}

    def _settings(self, time_limit: float | None = None):
        import clarabel

        settings = clarabel.DefaultSettings()
        if time_limit is not None:
            settings.time_limit = float(time_limit)
        settings.verbose = False
        settings.tol_gap_abs = self.tolerance
        settings.tol_gap_rel = self.tolerance
        settings.tol_feas = self.tolerance
        # presolve would drop rows and forbid in-place data updates
        settings.presolve_enable = False
        return settings

    @staticmethod
    def _blocks(program: ConvexProgram):
        n = program.num_variables
        bound_rows, bound_b = [], []
        if program.lower is not None:
            finite = np.flatnonzero(np.isfinite(program.lower))
            bound_rows.append(sp.csc_matrix((-np.ones(finite.size), (np.arange(finite.size), finite)), shape=(finite.size, n)))
            bound_b.append(-program.lower[finite])
        if program.upper is not None:
            finite = np.flatnonzero(np.isfinite(program.upper))
            bound_rows.append(sp.csc_matrix((np.ones(finite.size), (np.arange(finite.size), finite)), shape=(finite.size, n)))
            bound_b.append(program.upper[finite])
        A_eq = program.A_eq if isinstance(program.A_eq, np.ndarray) else program.A_eq.tocsc()
        blocks = [A_eq, program.A_ub.tocsc()] + bound_rows
        b_parts = [program.b_eq, program.b_ub] + bound_b
        if program.soc_A is not None and program.soc_A.shape[0]:
            blocks.append(program.soc_A.tocsc())
            b_parts.append(program.soc_b)
        return blocks, np.concatenate(b_parts), sum(block.shape[0] for block in blocks[1:-1 if program.soc_dims else None])

    def solve(self, program: ConvexProgram, time_limit: float | None = None) -> BackendSolution:
        """Solve ``program``; Clarabel stops after ``time_limit`` seconds (None: no limit)."""
        import clarabel

        n = program.num_variables
        blocks, b, inequality_count = self._blocks(program)
        signature = (
            n,
            tuple(block.shape[0] for block in blocks),
            tuple(block.size if isinstance(block, np.ndarray) else block.nnz for block in blocks),
            tuple(program.soc_dims),
        )
        cached = self._solvers.get(signature) if self.reuse else None
        if cached is not None and all(
            _same_pattern(_block_pattern(block), pattern) for block, pattern in zip(blocks, cached["patterns"])
        ):
            data = np.concatenate([_block_data(block) for block in blocks])[cached["permutation"]]
            solver = cached["solver"]
            # send only the entries that changed since the solver's last data (a moved via
            # time changes a few columns of the via rows): Clarabel rescales just those
            update = {}
            for name, values, key in (("q", program.c, "c"), ("A", data, "data"), ("b", b, "b")):
                changed = np.flatnonzero(values != cached[key])
                if changed.size:
                    update[name] = (changed, values[changed]) if 2 * changed.size < values.size else values
                    cached[key] = values.copy()
            solver.update(**update, settings=self._settings(time_limit))
        else:
            patterns = [_block_pattern(block) for block in blocks]
            patterns = [p if isinstance(p, tuple) else p.copy() for p in patterns]
            # stack once with entry numbers as values: the numbers give, for every entry of the
            # stacked matrix, its place in the blocks' concatenated data (for in-place updates)
            offsets = np.cumsum([0] + [block.shape[0] for block in blocks])
            rows, cols = zip(*(_block_coordinates(block, offset) for block, offset in zip(blocks, offsets)))
            rows, cols = np.concatenate(rows), np.concatenate(cols)
            values = np.concatenate([_block_data(block) for block in blocks])
            numbers = np.arange(1, values.size + 1, dtype=np.float64)
            A = sp.csc_matrix((numbers, (rows, cols)), shape=(offsets[-1], n))
            permutation = A.data.astype(np.int64) - 1
            A.data = values[permutation]
            cones = [clarabel.ZeroConeT(program.A_eq.shape[0])]
            if inequality_count:
                cones.append(clarabel.NonnegativeConeT(inequality_count))
            cones.extend(clarabel.SecondOrderConeT(size) for size in program.soc_dims)
            solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), program.c, A, b, cones, self._settings(time_limit))
            if self.reuse:
                self._solvers[signature] = {
                    "solver": solver,
                    "permutation": permutation,
                    "patterns": patterns,
                    "c": program.c.copy(),
                    "data": A.data.copy(),
                    "b": b.copy(),
                }
        result = solver.solve()
        status = str(result.status)
        if status in ("Solved", "AlmostSolved"):
            x = np.asarray(result.x)
            z = np.asarray(result.z)
            m_eq = program.A_eq.shape[0]
            m_ub = program.A_ub.shape[0]
            solution = BackendSolution("optimal", x, float(program.c @ x), status)
            solution.eq_duals = z[:m_eq]
            solution.ub_duals = z[m_eq : m_eq + m_ub]
            return solution
        if "Infeasible" in status:
            return BackendSolution("infeasible", None, np.inf, status)
        return BackendSolution("failed", None, np.inf, status)


class HighsBackend:
    """HiGHS via ``scipy.optimize.linprog(method="highs")``; rejects cone constraints."""

    name = "highs"

    def solve(self, program: ConvexProgram, time_limit: float | None = None) -> BackendSolution:
        """Solve ``program``; HiGHS stops after ``time_limit`` seconds (None: no limit)."""
        from scipy.optimize import linprog

        if program.soc_A is not None and program.soc_A.shape[0]:
            raise ValueError("HighsBackend solves linear programs only; the program has cone constraints")
        n = program.num_variables
        lower = program.lower if program.lower is not None else np.full(n, -np.inf)
        upper = program.upper if program.upper is not None else np.full(n, np.inf)
        bounds = np.column_stack([lower, upper])
        result = linprog(
            program.c,
            A_ub=program.A_ub if program.A_ub.shape[0] else None,
            b_ub=program.b_ub if program.A_ub.shape[0] else None,
            A_eq=program.A_eq,
            b_eq=program.b_eq,
            bounds=bounds,
            method="highs",
            options={} if time_limit is None else {"time_limit": float(time_limit)},
        )
        if result.status == 0:
            return BackendSolution("optimal", np.asarray(result.x), float(result.fun), result.message)
        if result.status == 2:
            return BackendSolution("infeasible", None, np.inf, result.message)
        return BackendSolution("failed", None, np.inf, result.message)
