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
