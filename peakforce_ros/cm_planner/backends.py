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


@dataclass
class BackendSolution:
    """``status``: "optimal", "infeasible" or "failed"; ``x`` the solution (None unless optimal)."""

    status: str
    x: np.ndarray | None
    objective: float
    message: str = ""

    @property
    def optimal(self) -> bool:
        return self.status == "optimal"


class ClarabelBackend:
    """Clarabel (conic interior point). Finite variable bounds become inequality rows."""

    name = "clarabel"

    def __init__(self, tolerance: float = 1e-9):
        self.tolerance = tolerance

    def solve(self, program: ConvexProgram) -> BackendSolution:
        import clarabel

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
        A_ub = sp.vstack([program.A_ub] + bound_rows)
        b_ub = np.concatenate([program.b_ub] + bound_b)
        blocks = [program.A_eq, A_ub]
        b_parts = [program.b_eq, b_ub]
        cones = [clarabel.ZeroConeT(program.A_eq.shape[0])]
        if A_ub.shape[0]:
            cones.append(clarabel.NonnegativeConeT(A_ub.shape[0]))
        if program.soc_A is not None and program.soc_A.shape[0]:
            blocks.append(program.soc_A)
            b_parts.append(program.soc_b)
            cones.extend(clarabel.SecondOrderConeT(size) for size in program.soc_dims)
        A = sp.vstack(blocks).tocsc()
        b = np.concatenate(b_parts)
        P = sp.csc_matrix((n, n))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = self.tolerance
        settings.tol_gap_rel = self.tolerance
        settings.tol_feas = self.tolerance
        solver = clarabel.DefaultSolver(P, program.c, A, b, cones, settings)
        result = solver.solve()
        status = str(result.status)
        if status in ("Solved", "AlmostSolved"):
            x = np.asarray(result.x)
            return BackendSolution("optimal", x, float(program.c @ x), status)
        if "Infeasible" in status:
            return BackendSolution("infeasible", None, np.inf, status)
        return BackendSolution("failed", None, np.inf, status)


class HighsBackend:
    """HiGHS via ``scipy.optimize.linprog(method="highs")``; rejects cone constraints."""

    name = "highs"

    def solve(self, program: ConvexProgram) -> BackendSolution:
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
        )
        if result.status == 0:
            return BackendSolution("optimal", np.asarray(result.x), float(result.fun), result.message)
        if result.status == 2:
            return BackendSolution("infeasible", None, np.inf, result.message)
        return BackendSolution("failed", None, np.inf, result.message)
