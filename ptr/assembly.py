"""The linearization rows of the subproblem, assembled straight into Clarabel's data.

The discretized dynamics (eq. 23) and the linearized non-convex constraints
are rows ``sum_j C[r, j] z[col(r, j)] + sum_t sign_t z[unit_t(r)] + offset[r]``
(``= 0``, or ``<= 0`` for an inequality whose buffer is one of the unit
terms), whose coefficients ``C`` and offsets change every iteration. Written
as CVXPY parameters, CVXPY's compilation of them costs memory and time
proportional to (variables) x (parameter entries) twice over (the dense
objective coefficients in ``coeff_extractor``, the restructuring of the
second-order-cone rows in ``ConicSolver.format_constraints``): 12 GB and 86 s
for the UGV problem at twice the reference layout, out of memory at four
times. Here these rows are kept out of the CVXPY problem: CVXPY compiles the
rest (costs, penalties, trust region, bounds, the plugin's convex
constraints) once, and each solve stacks this module's rows, whose sparsity
pattern is fixed at build time and whose values are copied in, on top of
CVXPY's conic data ``A x + s = b, s in K``: equalities at the head of the
zero cone, inequalities at the head of the non-negative cone. The problem
Clarabel sees is the same one the CVXPY path builds (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.sparse as sp


class Values:
    """A named array slot filled each iteration (the direct rows' stand-in for a
    ``cvxpy.Parameter``: same ``shape``, ``size``, ``name`` and ``value``)."""

    def __init__(self, shape: tuple[int, ...], name: str) -> None:
        self.shape = tuple(shape)
        self.size = int(np.prod(self.shape))
        self.name = name
        self.value: np.ndarray | None = None


@dataclass
class RowBlock:
    """One block of rows: ``coeff[R, a]`` times the variable entries named by
    ``ref_slot[R, a]`` (which of ``ref_vars``) and ``ref_flat[R, a]`` (the flat,
    column-major index into it, the way CVXPY lays a variable out in its
    solution vector), plus the fixed unit terms ``units``, plus ``offset[R]``.
    """

    name: str
    equality: bool
    coeff: Values
    offset: Values
    ref_vars: list[cp.Variable]
    ref_slot: np.ndarray  # [R, a] index into ref_vars
    ref_flat: np.ndarray  # [R, a] flat (Fortran-order) index into that variable
    units: list[tuple[cp.Variable, np.ndarray, float]] = field(default_factory=list)  # (var, flat[R], sign)

    @property
    def rows(self) -> int:
        return int(self.offset.size)


def fortran_index(shape: tuple[int, ...], row: np.ndarray, col: np.ndarray | int) -> np.ndarray:
    """Flat column-major index of entry ``(row, col)`` of a 2-D variable (or ``row`` of a 1-D one)."""
    if len(shape) == 1:
        return np.asarray(row, int)
    return np.asarray(row, int) + np.asarray(col, int) * shape[0]


@dataclass
class _Part:
    """The equality or the inequality rows, bound: the CSC pattern, the order
    of its entries among the values, the values (unit signs filled once) and
    where each block's coefficients go in them."""

    matrix: sp.csc_array
    order: np.ndarray
    values: np.ndarray
    slots: list[tuple[RowBlock, int]]  # (block, first value index of its coefficients)


class DirectRows:
    """The blocks of rows kept out of the CVXPY problem, bound to its column layout."""

    def __init__(self, blocks: list[RowBlock]) -> None:
        self.blocks = blocks
        self.n_eq = sum(b.rows for b in blocks if b.equality)
        self.n_ineq = sum(b.rows for b in blocks if not b.equality)
        self._parts: dict[bool, _Part] = {}

    @property
    def parameter_entries(self) -> int:
        return sum(b.coeff.size + b.offset.size for b in self.blocks)

    def bind(self, var_id_to_col: dict[int, int], n_cols: int) -> None:
        """Fix the sparsity pattern against CVXPY's variable columns (once, at compile)."""
        #: Per direct inequality row, its buffer's column (the block's one unit
        #: term of sign -1), else -1; and the columns of the scaled X, U, s, p.
        self.buffer_col = np.full(self.n_ineq, -1)
        self.ref_cols = np.zeros(n_cols, bool)
        for b in self.blocks:
            for v in b.ref_vars:
                start = self._column(var_id_to_col, v, b.name)
                self.ref_cols[start:start + v.size] = True
        row0 = 0
        for b in (b for b in self.blocks if not b.equality):
            if len(b.units) == 1 and b.units[0][2] == -1.0:
                var, flat, _sign = b.units[0]
                self.buffer_col[row0:row0 + b.rows] = self._column(var_id_to_col, var, b.name) + np.asarray(flat, int)
            row0 += b.rows
        for equality in (True, False):
            rows_l, cols_l, vals_l, slots = [], [], [], []
            row0 = n_values = 0
            for b in (b for b in self.blocks if b.equality is equality):
                R = b.rows
                starts = np.array([self._column(var_id_to_col, v, b.name) for v in b.ref_vars], int)
                cols = starts[b.ref_slot] + b.ref_flat
                rows_l.append(np.repeat(np.arange(R), cols.shape[1]) + row0)
                cols_l.append(cols.ravel())
                vals_l.append(np.zeros(cols.size))
                slots.append((b, n_values))
                n_values += cols.size
                for var, flat, sign in b.units:
                    rows_l.append(np.arange(R) + row0)
                    cols_l.append(self._column(var_id_to_col, var, b.name) + np.asarray(flat, int))
                    vals_l.append(np.full(R, float(sign)))
                    n_values += R
                row0 += R
            rows = np.concatenate(rows_l) if rows_l else np.zeros(0, int)
            cols = np.concatenate(cols_l) if cols_l else np.zeros(0, int)
            if cols.size and (cols.min() < 0 or cols.max() >= n_cols):
                raise RuntimeError("direct rows: a variable column lies outside CVXPY's variable vector")
            # Build once with the value slot (1-based) as data to learn CSC's
            # order of the entries; each assembly then only permutes values.
            pattern = sp.csc_array((np.arange(1.0, n_values + 1), (rows, cols)), shape=(row0, n_cols))
            pattern.sum_duplicates()
            if pattern.nnz != n_values:
                raise RuntimeError("direct rows: two terms of one row name the same variable entry")
            values = np.concatenate(vals_l) if vals_l else np.zeros(0)
            self._parts[equality] = _Part(pattern, pattern.data.astype(np.int64) - 1, values, slots)
        # A buffer column that any other direct row reads cannot be left out with its row.
        uses = sum(np.bincount(p.matrix.tocoo().col, minlength=n_cols)
                   for p in self._parts.values())
        self.buffer_col[(self.buffer_col >= 0) & (uses[np.maximum(self.buffer_col, 0)] != 1)] = -1

    @staticmethod
    def _column(var_id_to_col: dict[int, int], var: cp.Variable, block: str) -> int:
        try:
            return int(var_id_to_col[var.id])
        except KeyError:
            raise RuntimeError(
                f"direct rows of {block!r}: variable {var.name()!r} is not in CVXPY's compiled problem"
            ) from None

    def assemble(self) -> tuple[sp.csc_array, np.ndarray, sp.csc_array, np.ndarray]:
        """``(M_eq, b_eq, M_ineq, b_ineq)`` in Clarabel's form ``M z + s = b``."""
        assert self._parts, "bind() first"
        out: list = []
        for equality in (True, False):
            part = self._parts[equality]
            for b, start in part.slots:
                part.values[start:start + b.coeff.size] = np.asarray(b.coeff.value, float).ravel()
            part.matrix.data = part.values[part.order]
            out += [part.matrix, self._offsets(part)]
        return out[0], out[1], out[2], out[3]

    def offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """``(b_eq, b_ineq)`` alone: the right-hand sides when only the offsets
        changed since :meth:`assemble` (the second-order correction)."""
        assert self._parts, "bind() first"
        return self._offsets(self._parts[True]), self._offsets(self._parts[False])

    @staticmethod
    def _offsets(part: _Part) -> np.ndarray:
        offsets = [-np.asarray(b.offset.value, float).ravel() for b, _ in part.slots]
        return np.concatenate(offsets) if offsets else np.zeros(0)


# -- Row screening ------------------------------------------------------------
#: A direct inequality row is left out of a solve when, at the reference, it is
#: below zero by more than ``sum_j |a_rj| delta_j`` (``a_r`` its coefficients on
#: the scaled ``X, U, s, p``): a step with ``|dz_j| <= delta_j`` cannot reach it,
#: the row being linear in ``z`` and its buffer only lowering it. ``delta`` is
#: this factor times the last step's ``|dz|``, entry by entry, floored below (times the trust
#: region's growth since): a guess about the next step, not a bound on it; what
#: guarantees the solution is the check of every left-out row after the solve.
SCREEN_FACTOR = 2.0
#: ... and each entry's ``|dz_j|`` at least this fraction of the largest of its
#: component (one state or control over the nodes, ``s`` over the intervals).
SCREEN_FLOOR = 0.1


@dataclass
class ConicData:
    """One solve's conic data in full, before any row is left out: CVXPY's
    ``P`` (upper triangle), ``q``, ``A``, ``b`` with ``zero`` rows in the zero
    cone and ``nonneg`` in the non-negative cone, then its other ``cones``;
    and the direct rows ``M_eq``, ``M_in`` (their right-hand sides change
    alone in the second-order correction, so they are not kept here)."""

    P: sp.csc_array
    q: np.ndarray
    A: sp.csc_array
    b: np.ndarray
    zero: int
    nonneg: int
    cones: list
    M_eq: sp.csc_array
    M_in: sp.csr_array | sp.csc_array  # CSR when rows may be left out
    #: Per direct inequality row, the column of its buffer when that column can
    #: go with the row (no other entry than the row's and one CVXPY row
    #: ``-zeta <= 0`` of its own, nothing in ``P``), else -1; and that CVXPY row.
    buffer_col: np.ndarray
    buffer_row: np.ndarray


def buffer_pairs(data_A: sp.csc_array, b: np.ndarray, P: sp.csc_array, q: np.ndarray, zero: int, nonneg: int,
                 buffer_col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(col, row)`` per direct inequality row: its buffer's column and the
    CVXPY row ``-zeta <= 0`` alone on it, when the two can be left out with the
    row (the buffer then is 0: its cost is ``w_vb zeta``, it appears nowhere
    else); ``(-1, -1)`` otherwise."""
    col = np.asarray(buffer_col, int).copy()
    row = np.full(col.size, -1)
    if data_A.nnz == 0:
        return np.full(col.size, -1), row
    ok = col >= 0
    c = np.where(ok, col, 0)
    ok &= np.diff(data_A.indptr)[c] == 1
    first = data_A.indptr[c]
    j = np.where(ok, data_A.indices[np.minimum(first, data_A.nnz - 1)], 0)
    row_nnz = np.bincount(data_A.indices, minlength=data_A.shape[0])
    ok &= (j >= zero) & (j < zero + nonneg) & (row_nnz[j] == 1)
    ok &= np.where(ok, data_A.data[np.minimum(first, data_A.nnz - 1)], 0.0) < 0
    ok &= b[j] == 0
    p_cols = np.diff(P.indptr)[c] == 0
    p_rows = np.bincount(P.indices, minlength=P.shape[0])[c] == 0
    ok &= p_cols & p_rows & (q[c] >= 0)  # alone, zeta >= 0 with a cost q_c >= 0 is 0 at the optimum
    col[~ok], row[~ok] = -1, -1
    row[ok] = j[ok]
    if np.unique(col[ok]).size != int(ok.sum()):  # two rows on one buffer entry: keep the columns
        col[:], row[:] = -1, -1
    return col, row


@dataclass
class Reduced:
    """The conic data Clarabel is given with some direct inequality rows left
    out: ``P, q, A, cones``; ``cols``, the columns kept (``None``: all);
    ``b_index``, where each kept row's right-hand side is in the full stack
    ``[b_eq, b[:zero], b_in, b[zero:]]``; the kept direct inequality rows."""

    P: sp.csc_array
    q: np.ndarray
    A: sp.csc_array
    cones: list
    cols: np.ndarray | None
    b_index: np.ndarray
    kept_in: np.ndarray
    n_zero: int


def reduce(data: ConicData, keep_in: np.ndarray | None) -> Reduced:
    """The conic data with the direct inequality rows ``~keep_in`` left out
    (and their buffers with them where :func:`buffer_pairs` allows); all
    rows with ``keep_in`` ``None``."""
    import clarabel

    n_eq, n_in = data.M_eq.shape[0], data.M_in.shape[0]
    n_zero = data.zero + n_eq
    if keep_in is None or bool(np.all(keep_in)):
        keep_in = np.ones(n_in, bool)
        A_all = sp.vstack([data.M_eq, data.A[:data.zero], data.M_in, data.A[data.zero:]], format="csc")
        n_nonneg = data.nonneg + n_in
        b_index = np.arange(A_all.shape[0])
        P, q, cols = data.P, data.q, None
    else:
        dropped = ~keep_in
        pair = dropped & (data.buffer_col >= 0)
        cvx_keep = np.ones(data.A.shape[0], bool)
        cvx_keep[data.buffer_row[pair]] = False
        col_keep = np.ones(data.A.shape[1], bool)
        col_keep[data.buffer_col[pair]] = False
        rows_in = np.flatnonzero(keep_in)
        cvx_rows = np.flatnonzero(cvx_keep)
        A_cvx = sp.csr_array(data.A)[cvx_rows] if not cvx_keep.all() else data.A
        zero = data.zero  # the buffer rows are all non-negative ones
        A_all = sp.vstack([data.M_eq, A_cvx[:zero], data.M_in[rows_in], A_cvx[zero:]], format="csc")
        n_nonneg = data.nonneg - int(pair.sum()) + rows_in.size
        b_index = np.concatenate([np.arange(n_eq), n_eq + cvx_rows[:zero], n_zero + rows_in,
                                  n_zero + n_in + cvx_rows[zero:] - zero])
        if col_keep.all():
            P, q, cols = data.P, data.q, None
        else:
            cols = np.flatnonzero(col_keep)
            A_all = A_all[:, cols]
            P = sp.csc_array(sp.csc_array(data.P[cols])[:, cols])
            q = data.q[cols]
    cones = ([clarabel.ZeroConeT(n_zero)] if n_zero else []) + (
        [clarabel.NonnegativeConeT(n_nonneg)] if n_nonneg else []) + data.cones
    return Reduced(P, q, sp.csc_array(A_all), cones, cols, b_index, keep_in, n_zero)
