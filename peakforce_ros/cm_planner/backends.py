"""Solver backends behind one small interface: ``backend.solve(program) -> BackendSolution``.

- :class:`ClarabelBackend`: interior-point conic solver (equalities, inequalities, second-order
  cones), used by the exact method.
- :class:`HighsBackend`: HiGHS through ``highspy`` (linear programs only), used by the paper and
  lp methods; :meth:`HighsBackend.load` keeps a program in HiGHS for warm-started re-solves.

A backend knows nothing about CM problems; a method never builds solver-specific data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from peakforce_ros.cm_planner.transcription import ConvexProgram, dense_rows_as_sparse


class ClarabelMatrix:
    """A CSC matrix (``shape``; ``data``, row ``indices`` and column starts ``indptr``) in the form Clarabel's
    Python binding reads, with lists in place of scipy's arrays. The binding takes the five attributes below
    from any object and reads each array element by element through the sequence protocol, a numpy scalar
    per element; a list costs a third of that (a solver for the fine CM program, about 3100 entries, sets up
    in 0.44 ms instead of 0.64 ms). ``has_canonical_format``: sorted row indices without duplicates, as
    scipy's matrices built from coordinates have them."""

    __slots__ = ("shape", "data", "indices", "indptr", "has_canonical_format")

    def __init__(self, shape, data, indices, indptr, has_canonical_format=True):
        self.shape = (int(shape[0]), int(shape[1]))
        self.data, self.indices, self.indptr = (part if isinstance(part, list) else part.tolist()
                                                for part in (data, indices, indptr))
        self.has_canonical_format = bool(has_canonical_format)

    @classmethod
    def of(cls, matrix) -> "ClarabelMatrix":
        """A scipy sparse matrix's CSC form as lists."""
        matrix = matrix.tocsc()
        return cls(matrix.shape, matrix.data, matrix.indices, matrix.indptr, matrix.has_canonical_format)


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
    if a is b:  # the same rows (shared via-independent parts)
        return True
    if isinstance(a, tuple) or isinstance(b, tuple):
        return a == b if isinstance(a, tuple) and isinstance(b, tuple) else False
    return np.array_equal(a, b)


#: signature -> [(patterns, permutation, indices, indptr), ...]: the stacked constraint matrices'
#: structures met so far (a fresh solver per maneuver, but the same few structures for all of them)
_STACKED_STRUCTURES: dict = {}
#: Structures kept per signature (programs of one shape but other patterns are rare).
STRUCTURES_PER_SIGNATURE = 4


def _stacked_structure(blocks, signature):
    """``(patterns, permutation, indices, indptr)`` of the blocks stacked into one CSC matrix: the
    blocks' patterns, for every entry of the stacked matrix its place in the blocks' concatenated
    data, and the stacked matrix's row indices and column starts. Built once per structure and kept
    (read only; :data:`_STACKED_STRUCTURES`)."""
    known = _STACKED_STRUCTURES.get(signature, ())
    for entry in known:
        if all(_same_pattern(_block_pattern(block), pattern) for block, pattern in zip(blocks, entry[0])):
            return entry
    patterns = [_block_pattern(block) for block in blocks]
    # a read-only pattern (a transcription's shared rows) is kept itself: the same rows then match at once
    patterns = [p if isinstance(p, tuple) or not p.flags.writeable else p.copy() for p in patterns]
    # stack once with entry numbers as values: the numbers give, for every entry of the
    # stacked matrix, its place in the blocks' concatenated data (for in-place updates)
    offsets = np.cumsum([0] + [block.shape[0] for block in blocks])
    rows, cols = zip(*(_block_coordinates(block, offset) for block, offset in zip(blocks, offsets)))
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    numbers = np.arange(1, rows.size + 1, dtype=np.float64)
    stacked = sp.csc_matrix((numbers, (rows, cols)), shape=(offsets[-1], blocks[0].shape[1]))
    entry = (patterns, stacked.data.astype(np.int64) - 1, stacked.indices, stacked.indptr)
    for array in entry[1:] + tuple(p for p in patterns if not isinstance(p, tuple)):
        array.flags.writeable = False
    _STACKED_STRUCTURES[signature] = (tuple(known) + (entry,))[-STRUCTURES_PER_SIGNATURE:]
    return entry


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

    def _settings(self, time_limit: float | None = None, tolerance: float | None = None):
        import clarabel

        settings = clarabel.DefaultSettings()
        if time_limit is not None:
            settings.time_limit = float(time_limit)
        settings.verbose = False
        tolerance = self.tolerance if tolerance is None else float(tolerance)
        settings.tol_gap_abs = tolerance
        settings.tol_gap_rel = tolerance
        settings.tol_feas = tolerance
        # presolve would drop rows and forbid in-place data updates
        settings.presolve_enable = False
        # the stopping tolerances above hold without it; on these small, well-scaled systems it only
        # costs time (a quarter of the exact plan; M moves by 1e-10 relative at most, 20 to 5000 steps)
        settings.iterative_refinement_enable = False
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
        A_ub = program.A_ub if isinstance(program.A_ub, np.ndarray) else program.A_ub.tocsc()
        blocks = [A_eq, A_ub] + bound_rows
        b_parts = [program.b_eq, program.b_ub] + bound_b
        if program.soc_A is not None and program.soc_A.shape[0]:
            blocks.append(program.soc_A.tocsc())
            b_parts.append(program.soc_b)
        return blocks, np.concatenate(b_parts), sum(block.shape[0] for block in blocks[1:-1 if program.soc_dims else None])

    def load(self, program: ConvexProgram) -> "ProgramModel":
        """``program`` for repeated solves with changed variable bounds (each an in-place update)."""
        return ProgramModel(self, program)

    def solve(self, program: ConvexProgram, time_limit: float | None = None, interrupt=None,
              tolerance: float | None = None) -> BackendSolution:
        """Solve ``program``; Clarabel stops after ``time_limit`` seconds (None: no limit), or at the
        first iteration at which ``interrupt()`` (a callable, or None) returns True. ``tolerance``: the
        stopping tolerances (gap and feasibility) of this solve (None: the backend's)."""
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
            # time changes a few columns of the via rows): Clarabel rescales just those. Handed over
            # as lists: Clarabel's binding reads a numpy array element by element through the
            # sequence protocol (a numpy scalar each), a list of floats at about half that cost
            update = {}
            for name, values, key in (("q", program.c, "c"), ("A", data, "data"), ("b", b, "b")):
                changed = np.flatnonzero(values != cached[key])
                if changed.size:
                    update[name] = ((changed.tolist(), values[changed].tolist()) if 2 * changed.size < values.size
                                    else values.tolist())
                    cached[key] = values.copy()
            solver.update(**update, settings=self._settings(time_limit, tolerance))
        else:
            patterns, permutation, indices, indptr = _stacked_structure(blocks, signature)
            data = np.concatenate([_block_data(block) for block in blocks])[permutation]
            # the stacked structure comes from coordinates (scipy sorts and merges them): canonical
            A = ClarabelMatrix((sum(block.shape[0] for block in blocks), n), data, indices, indptr)
            cones = [clarabel.ZeroConeT(program.A_eq.shape[0])]
            if inequality_count:
                cones.append(clarabel.NonnegativeConeT(inequality_count))
            cones.extend(clarabel.SecondOrderConeT(size) for size in program.soc_dims)
            solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), program.c.tolist(), A, b.tolist(), cones,
                                            self._settings(time_limit, tolerance))
            if self.reuse:
                self._solvers[signature] = {
                    "solver": solver,
                    "permutation": permutation,
                    "patterns": patterns,
                    "c": program.c.copy(),
                    "data": data,
                    "b": b.copy(),
                }
        if interrupt is None:
            solver.unset_termination_callback()
        else:
            solver.set_termination_callback(lambda _info: bool(interrupt()))
        result = solver.solve()
        status = str(result.status)
        if status in ("Solved", "AlmostSolved"):
            # Clarabel hands x and z over as lists: fromiter reads them a third of np.asarray's time, and of
            # z only the equality and via rows' duals (the via-time gradient's), not the cones'
            x = np.fromiter(result.x, dtype=np.float64, count=n)
            m_eq = program.A_eq.shape[0]
            m_ub = program.A_ub.shape[0]
            z = np.fromiter(result.z, dtype=np.float64, count=m_eq + m_ub)
            solution = BackendSolution("optimal", x, float(program.c @ x), status)
            solution.eq_duals = z[:m_eq]
            solution.ub_duals = z[m_eq:]
            return solution
        if "Infeasible" in status:
            return BackendSolution("infeasible", None, np.inf, status)
        return BackendSolution("failed", None, np.inf, status)


def _stacked_columns(A_eq, A_ub):
    """``[A_eq; A_ub]`` in compressed-column form ``(starts, rows, values)`` without a scipy stack.

    ``A_eq`` and ``A_ub`` dense or sparse; zeros of a dense ``A_eq`` are dropped, those of a dense
    ``A_ub`` (via rows) kept.
    """
    m_eq, n = A_eq.shape
    if isinstance(A_eq, np.ndarray):
        eq_cols, eq_rows = np.nonzero(A_eq.T)  # column-major order
        eq_values = A_eq[eq_rows, eq_cols]
    else:
        A_eq = A_eq.tocsc()
        eq_rows, eq_values = A_eq.indices, A_eq.data
        eq_cols = np.repeat(np.arange(n), np.diff(A_eq.indptr))
    A_ub = dense_rows_as_sparse(A_ub) if isinstance(A_ub, np.ndarray) else A_ub.tocsc()
    ub_cols = np.repeat(np.arange(n), np.diff(A_ub.indptr))
    columns = np.concatenate([eq_cols, ub_cols])
    order = np.argsort(columns, kind="stable")  # equality rows first within each column
    rows = np.concatenate([eq_rows, A_ub.indices + m_eq])[order]
    values = np.concatenate([eq_values, A_ub.data])[order]
    starts = np.concatenate([[0], np.cumsum(np.bincount(columns, minlength=n))])
    return starts.astype(np.int32), rows.astype(np.int32), values.astype(np.float64)


class ProgramModel:
    """A loaded program that the backend solves afresh each time (:meth:`HighsBackend.load` keeps
    the solver's state instead). ``set_variable_bounds`` changes one variable's bounds."""

    def __init__(self, backend, program: ConvexProgram):
        self.backend = backend
        self.program = program
        n = program.num_variables
        if program.lower is None:
            program.lower = np.full(n, -np.inf)
        if program.upper is None:
            program.upper = np.full(n, np.inf)

    def set_variable_bounds(self, index: int, lower: float, upper: float) -> None:
        self.program.lower[index] = lower
        self.program.upper[index] = upper

    def solve(self, time_limit: float | None = None, interrupt=None) -> BackendSolution:
        return self.backend.solve(self.program, time_limit=time_limit, interrupt=interrupt)


class HighsModel:
    """One linear program held by HiGHS (``highspy``); variable bounds are changed in place and
    every solve starts from the basis the previous one ended with (a warm start of the simplex)."""

    def __init__(self, highs, num_variables: int):
        self._highs = highs
        self.num_variables = num_variables

    def set_variable_bounds(self, index: int, lower: float, upper: float) -> None:
        self._highs.changeColBounds(int(index), float(lower), float(upper))

    def solve(self, time_limit: float | None = None, interrupt=None) -> BackendSolution:
        """Solve from the current basis; HiGHS stops after ``time_limit`` seconds (None: no limit), or
        at the first simplex or interior-point interrupt check at which ``interrupt()`` (a callable, or
        None) returns True."""
        import highspy

        highs = self._highs
        highs.setOptionValue("time_limit", np.inf if time_limit is None else float(time_limit))
        kinds = highspy.cb.HighsCallbackType
        interrupts = (kinds.kCallbackSimplexInterrupt, kinds.kCallbackIpmInterrupt) if interrupt is not None else ()
        if interrupt is not None:
            def check(_kind, _message, _data_out, data_in, _user_data):
                if interrupt():
                    data_in.user_interrupt = True

            highs.setCallback(check, None)
            for kind in interrupts:
                highs.startCallback(kind)
        try:
            highs.run()
            status = highs.getModelStatus()
            if status == highspy.HighsModelStatus.kUnboundedOrInfeasible and highs.getOptionValue("presolve") != "off":
                # presolve cannot tell which; the simplex on the unreduced program can
                highs.setOptionValue("presolve", "off")
                highs.run()
                status = highs.getModelStatus()
        finally:
            for kind in interrupts:
                highs.stopCallback(kind)
        message = highs.modelStatusToString(status)
        if status == highspy.HighsModelStatus.kOptimal:
            x = np.asarray(highs.getSolution().col_value)
            return BackendSolution("optimal", x, float(highs.getInfo().objective_function_value), message)
        if status == highspy.HighsModelStatus.kInfeasible:
            return BackendSolution("infeasible", None, np.inf, message)
        return BackendSolution("failed", None, np.inf, message)


class HighsBackend:
    """HiGHS through ``highspy`` (linear programs only; rejects cone constraints).

    :meth:`load` passes a program to HiGHS once and returns a :class:`HighsModel` whose bounds
    can be changed between warm-started solves (the paper method's bisection on M); one backend
    holds one HiGHS instance, so loading a program replaces the previous one.
    """

    name = "highs"

    def __init__(self):
        self._highs = None

    def _instance(self):
        if self._highs is None:
            import highspy

            # the core class: highspy.Highs() also registers callbacks and prints a banner on stdout
            highs = highspy._Highs()
            highs.setOptionValue("output_flag", False)
            self._highs = highs
        return self._highs

    def load(self, program: ConvexProgram) -> HighsModel:
        """``program`` passed to HiGHS (constraints as rows ``b_eq = A_eq x``, ``A_ub x <= b_ub``)."""
        import highspy

        if program.soc_A is not None and program.soc_A.shape[0]:
            raise ValueError("HighsBackend solves linear programs only; the program has cone constraints")
        n = program.num_variables
        m_eq, m_ub = program.A_eq.shape[0], program.A_ub.shape[0]
        starts, rows, values = _stacked_columns(program.A_eq, program.A_ub)
        lower = program.lower if program.lower is not None else np.full(n, -np.inf)
        upper = program.upper if program.upper is not None else np.full(n, np.inf)
        row_lower = np.concatenate([program.b_eq, np.full(m_ub, -np.inf)])
        row_upper = np.concatenate([program.b_eq, program.b_ub])
        highs = self._instance()
        # the last program's basis, kept for one of the same shape (e.g. the next via time)
        basis = highs.getBasis() if highs.getNumCol() == n and highs.getNumRow() == m_eq + m_ub else None
        highs.setOptionValue("presolve", "choose")
        status = highs.passModel(
            n, m_eq + m_ub, values.size, int(highspy.MatrixFormat.kColwise), int(highspy.ObjSense.kMinimize), 0.0,
            np.asarray(program.c, dtype=np.float64), np.asarray(lower, dtype=np.float64),
            np.asarray(upper, dtype=np.float64), row_lower, row_upper, starts[:-1], rows, values,
            np.zeros(n, dtype=np.int32),
        )
        if status == highspy.HighsStatus.kError:
            raise ValueError(f"HiGHS refused the program ({n} variables, {m_eq + m_ub} rows)")
        if basis is not None and basis.valid:
            highs.setBasis(basis)
        return HighsModel(highs, n)

    def solve(self, program: ConvexProgram, time_limit: float | None = None, interrupt=None) -> BackendSolution:
        """Solve ``program`` once; HiGHS stops after ``time_limit`` seconds (None: no limit) or when
        ``interrupt()`` returns True (see :meth:`HighsModel.solve`)."""
        return self.load(program).solve(time_limit, interrupt)
