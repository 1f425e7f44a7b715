"""The convex subproblem of PTR, built once as a parametrized (DPP) CVXPY problem.

In scaled variables ``z_hat`` (see :mod:`ptr.scaling`) and about a reference
``z_hat_ref`` it reads

    minimize    J_convex(z) + sum_i L_i(z_hat)                 (linearized costs)
                + 0.5 sum_k ||R_k (z_hat_k - z_hat_ref_k)||^2  (curvature, ptr.curvature)
                + sigma w_vc ||nu||_1                          (virtual control)
                + sigma w_vb (sum(zeta_ineq) + ||zeta_eq||_1)  (virtual buffers)
                + sigma w_tr ||z_hat - z_hat_ref||_M^2         (soft trust region)
                + sigma w_tr c_T (sum_k (s_hat_k - s_hat_ref_k))^2
                                               (the final time's, free time only)
    subject to  x_hat_{k+1} = M_k z_hat_k + w_hat_k + nu_k     (eq. 23, scaled)
                G z_hat + g_offset <= zeta_ineq,  zeta_ineq >= 0
                H z_hat + h_offset  = zeta_eq
                bounds, boundary values, time mesh, plugin's convex constraints.

``sigma`` is the solve's cost scale (:attr:`ptr.result.Result.cost_scale`):
the penalties and the trust region are weighed in units of the cost, so that
their weights mean the same on every problem. With Clarabel
(``Settings.direct_rows``, the default) the rows that change every iteration
(eq. 23, the linearized constraints, the curvature rows) are not CVXPY
parameters: they are kept as :class:`ptr.assembly.RowBlock` and stacked onto
CVXPY's conic data at each solve (:mod:`ptr.assembly` says why). Otherwise
every product of a parameter with a variable is a single elementwise
``multiply`` of a parameter matrix with a row-gathered variable matrix, so the
whole problem is vectorized (no per-node Python loop). Either way only values
change between iterations and between solves. With the direct rows, the
linearized inequality rows a step cannot reach from the reference may be left
out of a solve (``Settings.screen_rows``): every one of them is checked at the
solution, and put back if violated, so the solution is the full subproblem's.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, NamedTuple

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from ptr.assembly import (
    SCREEN_FACTOR,
    SCREEN_FLOOR,
    ConicData,
    DirectRows,
    RowBlock,
    Values,
    buffer_pairs,
    fortran_index,
    reduce,
)
from ptr.curvature import Multipliers
from ptr.cvx_values import ExpressionValues
from ptr.linearize import Model, constraint_output_sizes
from ptr.problem import ConstraintKind, Guess, Problem, TimeMode, Variables
from ptr.scaling import AffineScaling
from ptr.settings import ConvexSolver, Settings
from ptr.status import SubproblemStatus, map_cvxpy_status
from ptr.structure import Columns, Structure, dense_columns, interval_labels, node_labels


class StructureError(ValueError):
    """A linearization became non-zero in a column the subproblem left out
    (see :mod:`ptr.structure`): the structural analysis missed a dependence."""


@dataclass(frozen=True)
class SubproblemSolution:
    """One subproblem's outcome, in scaled variables (``None`` when unusable).

    Attributes:
        status, message: the backend's outcome, mapped explicitly.
        Xh, Uh, sh, ph, extra: the solution (scaled; ``extra`` physical).
        cost: the model's cost, convex terms plus linearized non-convex ones.
        convex_cost: the convex terms alone (exact at the solution).
        curvature: the curvature term ``0.5 ||R (z - z_ref)||^2``.
        vc_l1, vc_max, vb_l1, vb_max: norms of the virtual control and buffers.
        tr_term: the trust-region term (with the cost scale).
        nu: ``[N, nx]`` the scaled virtual control.
        solver_time: seconds inside the backend.
    """

    status: SubproblemStatus
    Xh: np.ndarray | None
    Uh: np.ndarray | None
    sh: np.ndarray | None
    ph: np.ndarray | None
    extra: dict[str, np.ndarray]
    cost: float
    convex_cost: float
    vc_l1: float
    vb_l1: float
    tr_term: float
    solver_time: float
    message: str = ""
    nu: np.ndarray | None = None
    curvature: float = 0.0
    vc_max: float = float("nan")
    vb_max: float = float("nan")

    @property
    def scaled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(Xh, Uh, sh, ph)``."""
        return self.Xh, self.Uh, self.sh, self.ph


def _scaled_bounds(
    Xh: cp.Expression, bounds: tuple | None, shape: tuple[int, int], scale: np.ndarray, center: np.ndarray
) -> list:
    if bounds is None:
        return []
    lo = (np.broadcast_to(np.asarray(bounds[0], dtype=float), shape) - center) / scale
    hi = (np.broadcast_to(np.asarray(bounds[1], dtype=float), shape) - center) / scale
    out = []
    lo_mask, hi_mask = np.isfinite(lo), np.isfinite(hi)
    if lo_mask.any():
        out.append(Xh[lo_mask] >= lo[lo_mask])
    if hi_mask.any():
        out.append(Xh[hi_mask] <= hi[hi_mask])
    return out


def _assign(slot: cp.Parameter | Values, value: Any) -> None:
    """``slot.value = value``, skipping CVXPY's check of a parameter's value
    where it cannot fail: a float64 array of the parameter's shape with no
    NaN (and no negative entry for a ``nonneg`` one, the only attribute the
    subproblem's parameters carry) is stored as it is by CVXPY's setter too
    (it converts nothing, its projection changes nothing), so ``save_value``
    stores the same object. Anything else goes through the setter, and its
    error, as before."""
    if (isinstance(slot, cp.Parameter) and type(value) is np.ndarray and value.dtype == np.float64
            and value.shape == slot.shape and slot.sparse_idx is None
            and not any(v for k, v in slot.attributes.items() if k != "nonneg")
            and not np.isnan(value).any() and (not slot.attributes["nonneg"] or bool((value >= 0).all()))):
        slot.save_value(value)
    else:
        slot.value = value


def _set_if_changed(param: cp.Parameter, value: Any) -> None:
    """``param.value = value`` unless it holds the same values already: the
    runtime constants and the penalty weights stay the same through a solve,
    and CVXPY's check of a new value costs more than this comparison."""
    old, new = param.value, np.asarray(value, dtype=float)
    if old is None or sp.issparse(old):
        _assign(param, value)
        return
    old = np.asarray(old)
    # Bit for bit (0.0 and -0.0 differ, an unchanged NaN does not).
    if old.dtype != new.dtype or old.shape != new.shape or old.tobytes() != new.tobytes():
        _assign(param, value)


def pack(problem: Problem, ref_h: tuple[np.ndarray, ...]) -> dict[str, np.ndarray]:
    """The packed scaled interval rows ``(x_k, u_k, u_{k+1}, s_k, p)`` and node
    rows ``(x_k, u_k, p)`` of ``ref_h = (Xh, Uh, sh, ph)``."""
    Xh, Uh, sh, ph = (np.asarray(a, float) for a in ref_h)
    N = problem.N
    Z = np.concatenate([Xh[:-1], Uh[:-1], Uh[1:], sh[:, None], np.broadcast_to(ph, (N, ph.size))], axis=1)
    Zn = np.concatenate([Xh, Uh, np.broadcast_to(ph, (N + 1, ph.size))], axis=1)
    return {"intervals": Z, "nodes": Zn}


def _same_rows(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Whether two screenings keep the same rows (``None``: all)."""
    if a is None or b is None:
        return (a is None or bool(a.all())) and (b is None or bool(b.all()))
    return bool(np.array_equal(a, b))


def _active(coeff: np.ndarray, cols: Columns) -> np.ndarray:
    coeff = np.asarray(coeff)
    bad = cols.dropped_nonzero(coeff)
    if bad is not None:
        raise StructureError(
            f"{cols.name}: its linearization depends on {bad} here, outside the columns the analysis of its "
            "program found (ptr.sparsity: a bug, please report it); build the Solver with "
            "Settings(sparse_jacobians=False)"
        )
    return coeff if cols.dense else coeff[:, cols.active]


class CurvatureBlock(NamedTuple):
    """The curvature rows of one kind of block (``tag``: ``"intervals"`` or
    ``"nodes"``): variable ``r``, its coefficients and offsets, and the packed
    columns ``active`` they use."""

    tag: str
    r: cp.Variable
    coeff: Any
    offset: Any
    active: np.ndarray


class Subproblem:
    """The parametrized convex subproblem of one :class:`ptr.problem.Problem`."""

    #: Direct path: map a solution back to the variables alone (False: CVXPY's whole
    #: ``unpack_results``, duals and objective value too; the same variable values).
    primal_only_unpack: bool = True
    #: Row screening: check every left-out row at the solution and solve again
    #: with the violated ones (False only to show, in a test, what it guards).
    screen_check: bool = True

    def __init__(
        self,
        problem: Problem,
        scaling: AffineScaling,
        settings: Settings,
        structure: Structure | None = None,
        curvature_columns: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """``structure``: when given, each block of linearization rows gets
        parameters only for the columns it can depend on (:mod:`ptr.structure`);
        otherwise every column does.
        ``curvature_columns``: the packed interval and node columns the
        curvature blocks of :mod:`ptr.curvature` use (none: no curvature term)."""
        self.problem = problem
        self.scaling = scaling
        self.settings = settings
        #: The linearization rows go straight into Clarabel's data (:mod:`ptr.assembly`).
        self.direct = settings.direct_rows and settings.solver is ConvexSolver.CLARABEL
        nx, nu, N, n_p = problem.nx, problem.nu, problem.N, problem.n_params
        sc = scaling

        # Scaled decision variables.
        self.Xh = cp.Variable((N + 1, nx), name="x_hat")
        self.Uh = cp.Variable((N + 1, nu), name="u_hat")
        self.sh = cp.Variable(N, name="s_hat")
        self.ph = cp.Variable(n_p, name="p_hat") if n_p else None
        self.nu_vc = cp.Variable(N * nx, name="virtual_control")
        self.extra = {name: cp.Variable(shape, name=name) for name, shape in problem.extra_variables.items()}

        # Reference (scaled), premultiplied by the square root of each entry's
        # trust-region weight, so that the weights can change without a product
        # of two parameters (DPP).
        self.sqrt_w_x = cp.Parameter((N + 1, nx), nonneg=True, name="sqrt_w_x")
        self.sqrt_w_u = cp.Parameter((N + 1, nu), nonneg=True, name="sqrt_w_u")
        self.sqrt_w_s = cp.Parameter(N, nonneg=True, name="sqrt_w_s")
        self.sqrt_w_p = cp.Parameter(n_p, nonneg=True, name="sqrt_w_p") if n_p else None
        self.Xw_ref = cp.Parameter((N + 1, nx), name="x_hat_ref_w")
        self.Uw_ref = cp.Parameter((N + 1, nu), name="u_hat_ref_w")
        self.sw_ref = cp.Parameter(N, name="s_hat_ref_w")
        # The final time's rank-one trust term (TrustRegion.final_time), only
        # when the solver is built with it: a term of weight 0 would still
        # change Clarabel's problem, and its rounding, for every other solve.
        self.final_time_term = problem.time_mode is not TimeMode.FIXED and settings.trust_region.final_time > 0
        self.sqrt_w_T = cp.Parameter(nonneg=True, name="sqrt_w_T", value=0.0)
        self.Tw_ref = cp.Parameter(name="T_hat_ref_w", value=0.0)
        self.pw_ref = cp.Parameter(n_p, name="p_hat_ref_w") if n_p else None

        # The penalty weights times the cost scale.
        self.w_vc = cp.Parameter(nonneg=True, name="w_vc", value=settings.w_vc)
        self.w_vb = cp.Parameter(nonneg=True, name="w_vb", value=settings.w_vb)

        # Runtime constants as parameters, for the plugin's convex part.
        self.constants = {
            name: cp.Parameter(np.shape(val), name=f"c_{name}") for name, val in problem.constants.items()
        }

        # Physical-unit expressions handed to the plugin.
        X = cp.multiply(self.Xh, np.tile(sc.x_scale, (N + 1, 1))) + np.tile(sc.x_center, (N + 1, 1))
        U = cp.multiply(self.Uh, np.tile(sc.u_scale, (N + 1, 1))) + np.tile(sc.u_center, (N + 1, 1))
        s = sc.s_scale * self.sh + sc.s_center
        p = cp.multiply(self.ph, sc.p_scale) + sc.p_center if n_p else np.zeros(0)
        self.ref = Guess(
            X=cp.Parameter((N + 1, nx), name="x_ref"),
            U=cp.Parameter((N + 1, nu), name="u_ref"),
            s=cp.Parameter(N, name="s_ref"),
            p=cp.Parameter(n_p, name="p_ref") if n_p else np.zeros(0),
        )
        self.variables = Variables(
            X=X, U=U, s=s, p=p, tf=cp.sum(s), c=self.constants, extra=self.extra, ref=self.ref
        )

        # Packed scaled interval variables Z[N, nx+2nu+1+np] and node variables Zn[N+1, nx+nu+np].
        p_rows_n = (np.ones((N, 1)) @ cp.reshape(self.ph, (1, n_p), order="C")) if n_p else None
        p_rows_n1 = (np.ones((N + 1, 1)) @ cp.reshape(self.ph, (1, n_p), order="C")) if n_p else None
        Z_parts = [self.Xh[:-1], self.Uh[:-1], self.Uh[1:], cp.reshape(self.sh, (N, 1), order="C")]
        Zn_parts = [self.Xh, self.Uh]
        if n_p:
            Z_parts.append(p_rows_n)
            Zn_parts.append(p_rows_n1)
        Z = cp.hstack(Z_parts)
        Zn = cp.hstack(Zn_parts)
        z_labels, zn_labels = interval_labels(problem), node_labels(problem)
        ref_vars = [self.Xh, self.Uh, self.sh] + ([self.ph] if n_p else [])
        blocks: list[RowBlock] = []

        def refs(V: cp.Expression, rows: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Which variable entry each ``V[rows][:, active]`` is: (slot in ref_vars, flat index)."""
            k = np.broadcast_to(np.asarray(rows)[:, None], (rows.size, active.size))
            c = np.broadcast_to(active[None, :], k.shape)
            slot, flat = np.zeros(k.shape, int), np.zeros(k.shape, int)
            x_ = c < nx
            slot[x_], flat[x_] = 0, fortran_index((N + 1, nx), k[x_], c[x_])
            u_ = (c >= nx) & (c < nx + nu)
            slot[u_], flat[u_] = 1, fortran_index((N + 1, nu), k[u_], c[u_] - nx)
            if V is Zn:
                p_ = c >= nx + nu
                slot[p_], flat[p_] = 3, c[p_] - nx - nu
            else:
                u1 = (c >= nx + nu) & (c < nx + 2 * nu)
                slot[u1], flat[u1] = 1, fortran_index((N + 1, nu), k[u1] + 1, c[u1] - nx - nu)
                s_ = c == nx + 2 * nu
                slot[s_], flat[s_] = 2, k[s_]
                p_ = c > nx + 2 * nu
                slot[p_], flat[p_] = 3, c[p_] - nx - 2 * nu - 1
            return slot, flat

        def columns(name: str, field: str, index: int | None, labels: tuple[str, ...]) -> Columns:
            if structure is None:
                return dense_columns(name, labels)
            return structure.columns(name, field, index, labels)

        constraints: list = []
        #: Index in ``constraints`` of each row block's CVXPY constraint (parameter path), by block name.
        self.row_constraints: dict[str, int] = {}
        # Dynamics (eq. 23) with virtual control.
        self.dyn_cols = columns("dynamics", "dynamics", None, z_labels)
        rows = np.repeat(np.arange(N), nx)
        if self.direct:
            self.dyn_coeff = Values((N * nx, self.dyn_cols.active.size), "dyn_coeff")
            self.dyn_offset = Values((N * nx,), "dyn_offset")
            slot, flat = refs(Z, rows, self.dyn_cols.active)
            next_x = fortran_index((N + 1, nx), rows + 1, np.tile(np.arange(nx), N))
            blocks.append(RowBlock("dynamics", True, self.dyn_coeff, self.dyn_offset, ref_vars, slot, flat,
                                   [(self.nu_vc, np.arange(N * nx), 1.0), (self.Xh, next_x, -1.0)]))
        else:
            self.dyn_coeff = cp.Parameter((N * nx, self.dyn_cols.active.size), name="dyn_coeff")
            self.dyn_offset = cp.Parameter(N * nx, name="dyn_offset")
            self.row_constraints["dynamics"] = len(constraints)
            constraints.append(
                cp.sum(cp.multiply(self.dyn_coeff, Z[rows][:, self.dyn_cols.active]), axis=1) + self.dyn_offset
                + self.nu_vc
                == cp.reshape(self.Xh[1:], (N * nx,), order="C")
            )

        # Non-convex constraints, linearized, with virtual buffers: at the nodes
        # (against Zn) and between the nodes (against the interval variables Z).
        # Each group is (parameter G, parameter g0, which Model field, index).
        self.con_groups: list[tuple[cp.Parameter, cp.Parameter, str, int, Columns]] = []
        self.buffers: list[tuple[cp.Variable, ConstraintKind]] = []
        self.buffer_names: list[str] = []
        #: Outputs per point of each non-convex constraint.
        self.output_sizes = constraint_output_sizes(problem, scaling)
        for i, (con, m) in enumerate(zip(problem.nonconvex_constraints, self.output_sizes, strict=True)):
            parts = []
            if con.on_nodes:
                parts.append(("constraints", problem.node_indices(con), m, Zn, zn_labels, "nodes"))
            if con.on_intervals > 0 and problem.interval_indices(con).size:
                parts.append(
                    ("interval_constraints", problem.interval_indices(con), m * con.on_intervals, Z, z_labels,
                     "between")
                )
            for field_name, rows_of, per_row, V, labels, tag in parts:
                R = rows_of.size * per_row
                cols = columns(f"constraint {con.name!r} ({tag})", field_name, i, labels)
                inequality = con.kind is ConstraintKind.INEQUALITY
                block_rows = np.repeat(rows_of, per_row)
                if self.direct:
                    G = Values((R, cols.active.size), f"G_{con.name}_{tag}")
                    g0 = Values((R,), f"g0_{con.name}_{tag}")
                    # A plain variable (CVXPY would swap a nonneg one for a new one).
                    zeta = cp.Variable(R, name=f"buffer_{con.name}_{tag}")
                    if inequality:
                        constraints.append(zeta >= 0)
                    slot, flat = refs(V, block_rows, cols.active)
                    blocks.append(RowBlock(f"{con.name} ({tag})", not inequality, G, g0, ref_vars, slot, flat,
                                           [(zeta, np.arange(R), -1.0)]))
                else:
                    G = cp.Parameter((R, cols.active.size), name=f"G_{con.name}_{tag}")
                    g0 = cp.Parameter(R, name=f"g0_{con.name}_{tag}")
                    lin = cp.sum(cp.multiply(G, V[block_rows][:, cols.active]), axis=1) + g0
                    self.row_constraints[f"{con.name} ({tag})"] = len(constraints)
                    if inequality:
                        zeta = cp.Variable(R, nonneg=True, name=f"buffer_{con.name}_{tag}")
                        constraints.append(lin <= zeta)
                    else:
                        zeta = cp.Variable(R, name=f"buffer_{con.name}_{tag}")
                        constraints.append(lin == zeta)
                self.con_groups.append((G, g0, field_name, i, cols))
                self.buffers.append((zeta, con.kind))
                self.buffer_names.append(f"{con.name} ({tag})")

        # Bounds, boundary values, time mesh, the plugin's convex constraints:
        # every reference after the first step meets them.
        n_before = len(constraints)
        constraints += _scaled_bounds(self.Xh, problem.x_bounds, (N + 1, nx), sc.x_scale, sc.x_center)
        constraints += _scaled_bounds(self.Uh, problem.u_bounds, (N + 1, nu), sc.u_scale, sc.u_center)
        if n_p:
            constraints += _scaled_bounds(self.ph, problem.p_bounds, (n_p,), sc.p_scale, sc.p_center)
        for node, state in ((0, problem.initial_state), (N, problem.final_state)):
            if state is None:
                continue
            state = np.asarray(state, dtype=float)
            fixed = np.flatnonzero(np.isfinite(state))
            if fixed.size:
                target = (state[fixed] - sc.x_center[fixed]) / sc.x_scale[fixed]
                constraints.append(self.Xh[node, fixed] == target)
        if problem.time_mode is TimeMode.FIXED:
            constraints.append(self.sh == (problem.final_time / N - sc.s_center) / sc.s_scale)
        else:
            lo, hi = ((b - sc.s_center) / sc.s_scale for b in problem.s_bounds)
            constraints += [self.sh >= lo, self.sh <= hi]
            if problem.time_mode is TimeMode.FREE_SHARED and N > 1:
                constraints.append(cp.diff(self.sh) == 0)
        if problem.convex_constraints is not None:
            constraints += list(problem.convex_constraints(self.variables))
        self.convex_part = constraints[n_before:]

        # Cost.
        convex_cost = problem.convex_cost(self.variables) if problem.convex_cost is not None else cp.Constant(0.0)
        self.cost_coeff: list[cp.Parameter] = []
        self.cost_offset: list[cp.Parameter] = []
        self.cost_cols: list[Columns] = []
        lin_cost = cp.Constant(0.0)
        for j, cost in enumerate(problem.nonconvex_costs):
            nodes = problem.node_indices(cost)
            cols = columns(f"cost {cost.name!r}", "costs", j, zn_labels)
            Gc = cp.Parameter((nodes.size, cols.active.size), name=f"Gc_{cost.name}")
            c0 = cp.Parameter(nodes.size, name=f"c0_{cost.name}")
            lin_cost = lin_cost + cp.sum(cp.multiply(Gc, Zn[nodes][:, cols.active])) + cp.sum(c0)
            self.cost_cols.append(cols)
            self.cost_coeff.append(Gc)
            self.cost_offset.append(c0)
        # Curvature of the Lagrangian (ptr.curvature): rows r = R_k (z_hat_k - z_hat_ref_k)
        # over the columns its Hessian blocks can use, with 0.5 ||r||^2 in the objective.
        self.curvature_blocks: list[CurvatureBlock] = []
        curvature_terms = []
        for tag, V, act, n_blocks in zip(("intervals", "nodes"), (Z, Zn), curvature_columns or (), (N, N + 1),
                                         strict=False):
            act = np.asarray(act, int)
            if not act.size:
                continue
            R = n_blocks * act.size
            block_rows = np.repeat(np.arange(n_blocks), act.size)
            r = cp.Variable(R, name=f"curvature_{tag}")
            if self.direct:
                coeff, offset = Values((R, act.size), f"R_{tag}"), Values((R,), f"r0_{tag}")
                slot, flat = refs(V, block_rows, act)
                blocks.append(RowBlock(f"curvature ({tag})", True, coeff, offset, ref_vars, slot, flat,
                                       [(r, np.arange(R), -1.0)]))
            else:
                coeff = cp.Parameter((R, act.size), name=f"R_{tag}")
                offset = cp.Parameter(R, name=f"r0_{tag}")
                constraints.append(r == cp.sum(cp.multiply(coeff, V[block_rows][:, act]), axis=1) + offset)
            self.curvature_blocks.append(CurvatureBlock(tag, r, coeff, offset, act))
            curvature_terms.append(0.5 * cp.sum_squares(r))
        self.convex_cost_expr = convex_cost
        self.cost_expr = convex_cost + lin_cost
        self.vc_expr = cp.norm1(self.nu_vc)
        vb_terms = [cp.sum(z) if kind is ConstraintKind.INEQUALITY else cp.norm1(z) for z, kind in self.buffers]
        self.vb_expr = cp.sum(cp.hstack(vb_terms)) if vb_terms else cp.Constant(0.0)
        tr_terms = [
            cp.sum_squares(cp.multiply(self.sqrt_w_x, self.Xh) - self.Xw_ref),
            cp.sum_squares(cp.multiply(self.sqrt_w_u, self.Uh) - self.Uw_ref),
        ]
        if problem.time_mode is not TimeMode.FIXED:
            tr_terms.append(cp.sum_squares(cp.multiply(self.sqrt_w_s, self.sh) - self.sw_ref))
            if self.final_time_term:
                tr_terms.append(cp.square(self.sqrt_w_T * cp.sum(self.sh) - self.Tw_ref))
        if n_p:
            tr_terms.append(cp.sum_squares(cp.multiply(self.sqrt_w_p, self.ph) - self.pw_ref))
        self.tr_expr = sum(tr_terms[1:], tr_terms[0])
        self.curvature_expr = sum(curvature_terms, cp.Constant(0.0))
        objective = (self.cost_expr + self.w_vc * self.vc_expr + self.w_vb * self.vb_expr + self.tr_expr
                     + self.curvature_expr)
        self.cvx = cp.Problem(cp.Minimize(objective), constraints)
        #: The variables a solve sets, and the objective's pieces each solution reports (one pass, exact).
        self._variables = self.cvx.variables()
        self._objective_terms = ExpressionValues([self.cost_expr, self.convex_cost_expr, self.vc_expr, self.vb_expr,
                                                  self.tr_expr, self.curvature_expr])
        self.rows = DirectRows(blocks) if self.direct else None
        #: The last direct solve's conic data, and whether the next solve may reuse it
        #: (set by :meth:`shift_rows`, cleared by any other change of values).
        self._stacked: tuple | None = None
        #: How a solution maps to the variables (:meth:`_plain_primal_map`; ``[]``: by CVXPY's chain).
        self._primal_map: list | None = None
        self._offsets_only = False
        #: Row screening (``Settings.screen_rows``, direct rows only): the direct
        #: inequality rows the last solve kept (``None``: all), the conic data it
        #: gave Clarabel, the scaled reference as a primal vector, the last step's
        #: bound per entry (:meth:`_step_bound`) with its trust-region weight, and counts.
        self.screen = self.rows is not None and settings.screen_rows and self.rows.n_ineq > 0
        self._kept: np.ndarray | None = None
        self._ref_h: tuple[np.ndarray, ...] | None = None
        self._reduced = None
        self._x_ref: np.ndarray | None = None
        self._last_step: tuple[np.ndarray, float] | None = None
        self._w_tr = 1.0
        self.screen_stats = {"solves": 0, "re_solves": 0, "rows_left_out": 0}
        #: Clarabel's iterative refinement on demand (direct rows,
        #: ``Settings.refinement_on_demand``; unless ``Settings.solver_options``
        #: sets ``iterative_refinement_enable``):
        #: off, until a solve of this PTR solve ends other than ``Solved``; that
        #: solve is repeated with it, and it stays on to the solve's end.
        #: Counts: solves repeated so.
        self._refine = False
        self._refined_settings: Any = None
        self.refinement_stats = {"switched_on": 0}
        if not self.cvx.is_dpp():
            raise ValueError(
                f"Problem {problem.name!r}: the convex subproblem is not DPP; a plugin's convex cost or "
                "constraints multiply two parameters (precompute the product as one constant)"
            )

    @property
    def parameter_entries(self) -> int:
        """Scalar entries updated every iteration: CVXPY parameters and direct rows' values."""
        return sum(p.size for p in self.cvx.parameters()) + (self.rows.parameter_entries if self.rows else 0)

    def compile(self) -> None:
        """Canonicalize once now (CVXPY caches it), so solves start warm."""
        for param in self.cvx.parameters():
            if param.value is None:
                param.value = np.zeros(param.shape)
        data, _, _ = self.cvx.get_problem_data(self.settings.solver.value)
        if self.rows is not None:
            from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

            param_prog = data[cp.settings.PARAM_PROB]
            self.rows.bind(param_prog.var_id_to_col, param_prog.x.size)
            self._var_cols = dict(param_prog.var_id_to_col)
            options = dict(self.settings.solver_options)
            try:
                if not self.settings.refinement_on_demand or "iterative_refinement_enable" in options:
                    self._clarabel_settings = CLARABEL.parse_solver_opts(False, options)
                else:
                    self._clarabel_settings = CLARABEL.parse_solver_opts(
                        False, {**options, "iterative_refinement_enable": False})
                    self._refined_settings = CLARABEL.parse_solver_opts(
                        False, {**options, "iterative_refinement_enable": True})
            except TypeError as err:  # an unknown option or a wrong type, named by CVXPY
                raise ValueError(f"Settings.solver_options: {err}") from None

    def _plain_primal_map(self, chain: Any, inverse_data: list, var_id_to_col: dict[int, int],
                          n: int) -> list[tuple[cp.Variable, int, int]] | None:
        """``[(variable, offset, size)]`` when CVXPY's chain maps a primal
        vector ``x`` to every variable as the column-major reshape of
        ``x[offset:offset + size]`` (checked here on a probe vector: values,
        shape, dtype and strides), so that a solve can do just that; else
        ``None``, and each solve runs the chain's own inversion."""
        probe = np.arange(n, dtype=float) + 0.5
        solved = SimpleNamespace(x=probe, z=None, s=None, status="Solved", obj_val=0.0, solve_time=0.0, iterations=0)
        try:
            solution = chain.invert(solved, inverse_data)
        except Exception:  # any surprise: keep CVXPY's inversion
            return None
        if solution.status not in cp.settings.SOLUTION_PRESENT:
            return None
        out = []
        for var in self._variables:
            offset, size = var_id_to_col.get(var.id), int(np.prod(var.shape, dtype=int))
            theirs = solution.primal_vars.get(var.id)
            if offset is None or not isinstance(theirs, np.ndarray):
                return None
            ours = np.reshape(probe[offset:offset + size], var.shape, order="F")
            if (theirs.shape, theirs.dtype, theirs.strides) != (ours.shape, ours.dtype, ours.strides) or \
                    not np.array_equal(theirs, ours):
                return None
            out.append((var, offset, size))
        return out

    def update(
        self,
        model: Model,
        ref_h: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        constants: dict[str, np.ndarray],
        *,
        w_tr: float,
        w_vc: float,
        w_vb: float,
        metric: tuple[np.ndarray, ...] | None = None,
        curvature: dict[str, np.ndarray] | None = None,
        final_time: float = 0.0,
    ) -> None:
        """Load one iteration's values (no recompilation): the linearization
        ``model`` about the scaled reference ``ref_h = (Xh, Uh, sh, ph)``, the
        trust-region weight ``w_tr`` and per-entry ``metric`` (``(Wx, Wu, Ws,
        Wp)``, default the identity), the penalty weights ``w_vc`` and
        ``w_vb`` of the virtual control and buffers (all in the objective's
        units), the curvature factors ``{tag: R[n, a, a]}`` (default none),
        and ``final_time``, the weight ``c_T`` of the final time's trust term
        (:func:`ptr.curvature.final_time_weight`; free time only, default 0).

        Raises :class:`StructureError` when a left-out column is non-zero."""
        self._offsets_only = False
        _assign(self.dyn_coeff, _active(model.dyn_coeff, self.dyn_cols))
        _assign(self.dyn_offset, np.asarray(model.dyn_offset, float).copy())
        for G, g0, field_name, i, cols in self.con_groups:
            lin = getattr(model, field_name)[i]
            _assign(G, _active(lin.coeff, cols))
            _assign(g0, np.asarray(lin.offset, float).copy())
        for Gc, c0, lin, cols in zip(self.cost_coeff, self.cost_offset, model.costs, self.cost_cols, strict=True):
            _assign(Gc, _active(lin.coeff, cols))
            _assign(c0, np.asarray(lin.offset))
        _set_if_changed(self.w_vc, w_vc)
        _set_if_changed(self.w_vb, w_vb)
        self._set_trust_region(w_tr, ref_h, metric)
        root_T = np.sqrt(w_tr * final_time)
        _set_if_changed(self.sqrt_w_T, root_T)
        _set_if_changed(self.Tw_ref, root_T * float(np.sum(ref_h[2])))
        self._ref_h, self._w_tr = tuple(ref_h), float(w_tr)
        packed = pack(self.problem, ref_h)
        for block in self.curvature_blocks:
            a = block.active.size
            R = np.zeros((packed[block.tag].shape[0], a, a)) if curvature is None else np.asarray(curvature[block.tag])
            _assign(block.coeff, R.reshape(-1, a))
            _assign(block.offset, -np.einsum("kij,kj->ki", R, packed[block.tag][:, block.active]).reshape(-1))
        self._set_reference(ref_h, constants)

    def _set_reference(self, ref_h: tuple[np.ndarray, ...], constants: dict[str, np.ndarray]) -> None:
        """The parameters a plugin's convex terms may read: the reference in
        physical units (``v.ref``) and the runtime constants (``v.c``)."""
        self._offsets_only = False
        sc = self.scaling
        Xh_ref, Uh_ref, sh_ref, ph_ref = ref_h
        _assign(self.ref.X, Xh_ref * sc.x_scale + sc.x_center)
        _assign(self.ref.U, Uh_ref * sc.u_scale + sc.u_center)
        _assign(self.ref.s, sh_ref * sc.s_scale + sc.s_center)
        if isinstance(self.ref.p, cp.Parameter):
            _assign(self.ref.p, ph_ref * sc.p_scale + sc.p_center)
        for name, param in self.constants.items():
            _set_if_changed(param, constants[name])

    def _set_trust_region(
        self, w: float, ref_h: tuple[np.ndarray, ...], metric: tuple[np.ndarray, ...] | None
    ) -> None:
        """The trust region's per-entry weights ``w * metric`` (``w`` alone
        without a metric) and its centre, the scaled reference."""
        weights = metric if metric is not None else tuple(np.ones(np.shape(r)) for r in ref_h)
        for param, ref_param, weight, ref in zip(
            (self.sqrt_w_x, self.sqrt_w_u, self.sqrt_w_s, self.sqrt_w_p),
            (self.Xw_ref, self.Uw_ref, self.sw_ref, self.pw_ref), weights, ref_h, strict=True,
        ):
            if param is None:
                continue
            root = np.sqrt(w * np.asarray(weight, float))
            _assign(param, root)
            _assign(ref_param, root * ref)

    def evaluate_at(self, ref_h: tuple[np.ndarray, ...], model: Model, constants: dict[str, np.ndarray],
                    tol: float = 1e-6) -> tuple[float, bool]:
        """``(J, meets)`` at the scaled point ``ref_h`` with the runtime
        ``constants``: the true cost (convex terms plus the non-convex costs of
        ``model``, ``nan`` when the convex cost needs the plugin's extra
        variables) and whether the point meets the convex constraints (within
        ``tol``), i.e. can be a reference the merit function judges steps
        from. The constants and the reference are set first: the convex terms
        must not see the previous solve's (a solve is a function of its own
        inputs only). For the same reason row screening forgets the last step
        here (the Solver calls this once, at the start of every solve): the
        first subproblem of a solve is solved with every row (and, with
        ``Settings.refinement_on_demand``, without Clarabel's iterative refinement)."""
        self._last_step = None
        self._refine = False
        self._set_reference(ref_h, constants)
        for var, value in zip((self.Xh, self.Uh, self.sh, self.ph), ref_h, strict=True):
            if var is not None:
                var.value = np.asarray(value, float)
        for var in self.extra.values():
            var.value = None
        try:
            convex = self.convex_cost_expr.value
            meets = all(np.all(np.asarray(c.violation()) <= tol) for c in self.convex_part)
        except (TypeError, ValueError):  # an expression of a variable without a value
            convex, meets = None, False
        cost = float(convex) + sum(float(np.sum(lin.value)) for lin in model.costs) if convex is not None else np.nan
        return cost, bool(meets) and bool(np.isfinite(cost))

    def shift_rows(self, dynamics: np.ndarray, constraints: dict[int, np.ndarray]) -> None:
        """Add ``dynamics[N*nx]`` to the dynamics rows' offsets and
        ``constraints[group]`` to the linearized constraint groups' offsets
        (the second-order correction; the next :meth:`update` resets them)."""
        _assign(self.dyn_offset, self.dyn_offset.value + np.asarray(dynamics, float))
        for index, shift in constraints.items():
            g0 = self.con_groups[index][1]
            _assign(g0, g0.value + np.asarray(shift, float))
        # Only the direct rows' offsets moved: the next solve keeps the rest of its conic data.
        self._offsets_only = self.rows is not None and self._stacked is not None

    def multipliers(self) -> Multipliers:
        """The last solve's multipliers of its linearized rows, laid out for
        :mod:`ptr.curvature` (Lagrangian ``objective + y . row``, rows ``= 0``
        or ``<= 0``)."""
        pb = self.problem
        N, nx = pb.N, pb.nx
        duals = self.duals()
        between = [np.zeros((N, m * con.on_intervals)) for con, m in zip(pb.nonconvex_constraints,
                                                                            self.output_sizes, strict=True)]
        nodes = [np.zeros((N + 1, m)) for m in self.output_sizes]
        for name, (_G, _g0, field_name, i, _cols) in zip(self.buffer_names, self.con_groups, strict=True):
            y = duals[name]
            if field_name == "constraints":
                idx = pb.node_indices(pb.nonconvex_constraints[i])
                nodes[i][idx] = y.reshape(idx.size, -1)
            else:
                idx = pb.interval_indices(pb.nonconvex_constraints[i])
                between[i][idx] = y.reshape(idx.size, -1)
        return Multipliers(duals["dynamics"].reshape(N, nx), tuple(between), tuple(nodes))

    def duals(self) -> dict[str, np.ndarray]:
        """Multipliers of the last solve's linearization rows by block name
        (``"dynamics"``, ``"<constraint> (nodes)"``, ``"<constraint> (between)"``),
        with the Lagrangian ``objective + y . row`` (rows ``= 0`` or ``<= 0``)."""
        names = ["dynamics", *self.buffer_names]
        if self.rows is not None:
            return {name: self.row_duals[name] for name in names}
        out = {}
        for name in names:
            con = self.cvx.constraints[self.row_constraints[name]]
            # CVXPY: ``lhs == rhs`` and ``lhs <= rhs`` carry y with ``+ y (lhs - rhs)``.
            out[name] = np.asarray(con.dual_value, float).ravel()
        return out

    def _reference_vector(self, n: int) -> np.ndarray:
        """The scaled reference of the last :meth:`update` as CVXPY's primal
        vector (its buffers and every other variable 0)."""
        x = np.zeros(n)
        if self._ref_h is None:
            return x
        for var, value in zip((self.Xh, self.Uh, self.sh, self.ph), self._ref_h, strict=True):
            if var is not None:
                start = self._var_cols[var.id]
                x[start:start + var.size] = np.ravel(np.asarray(value, float), order="F")
        return x

    def _step_bound(self, dz: np.ndarray) -> np.ndarray:
        """Per entry of the scaled ``X, U, s`` (0 elsewhere): ``max(|dz_j|,
        SCREEN_FLOOR * the largest |dz| of the same component)``, the component
        a state or control over the nodes, ``s`` over the intervals (each
        parameter its own): a step moves about where the last one did, and each
        component at least a little everywhere."""
        out = np.zeros_like(dz)
        for var in (self.Xh, self.Uh, self.sh, self.ph):
            if var is None or not var.size:
                continue
            start = self._var_cols[var.id]
            block = dz[start:start + var.size]
            if var is self.ph:
                out[start:start + var.size] = block
                continue
            block = block.reshape((var.shape[0], -1), order="F")
            out[start:start + var.size] = np.maximum(block, SCREEN_FLOOR * block.max(axis=0)).ravel(order="F")
        return out

    def _screen(self, conic: ConicData, b_in: np.ndarray) -> np.ndarray | None:
        """The direct inequality rows to give Clarabel (``None``: all): those a
        step with ``|dz_j| <= delta_j`` for every entry could reach from the
        reference (see :data:`ptr.assembly.SCREEN_FACTOR`), ``delta`` from the
        last step's ``|dz|``; all of them for the first solve."""
        if self._last_step is None:
            return None
        step, w_last = self._last_step
        growth = max(1.0, w_last / self._w_tr) if self._w_tr > 0 else np.inf
        if not np.isfinite(growth) or step.size != self._x_ref.size:
            return None
        value = conic.M_in @ self._x_ref - b_in
        reach = abs(conic.M_in) @ (SCREEN_FACTOR * growth * step)
        keep = ~(value < -reach)  # NaN: kept
        return None if bool(keep.all()) else keep

    def _clarabel(self, conic: ConicData, b_all: np.ndarray, b_in: np.ndarray,
                  keep: np.ndarray | None) -> tuple[Any, np.ndarray, Any, float]:
        """Solve with the direct inequality rows ``keep`` (``None``: all); then,
        unless all were kept, evaluate every left-out row at the solution and,
        while one is violated, put it back (with the rows a step like this one
        could reach) and solve again; a solve that does not end ``Solved`` or
        ``AlmostSolved`` is repeated with every row. Returns Clarabel's
        solution, its primal vector over all of CVXPY's columns (a buffer left
        out with its row: 0), the data solved and the seconds of all solves."""
        import clarabel

        seconds = 0.0
        self.screen_stats["solves"] += 1
        while True:
            red = self._reduced if self._reduced is not None and _same_rows(self._reduced.kept_in, keep) else None
            if red is None:
                red = self._reduced = reduce(conic, keep)
            b_red = b_all[red.b_index]
            try:
                refined = self._refine and self._refined_settings is not None
                sol = clarabel.DefaultSolver(red.P, red.q, red.A, b_red, red.cones,
                                             self._refined_settings if refined else self._clarabel_settings).solve()
                if not refined and self._refined_settings is not None and str(sol.status) != "Solved":
                    # Without refinement the KKT solves were not accurate enough
                    # for this problem: again with it, and so to the solve's end.
                    seconds += sol.solve_time
                    self._refine = True
                    self.refinement_stats["switched_on"] += 1
                    sol = clarabel.DefaultSolver(red.P, red.q, red.A, b_red, red.cones,
                                                 self._refined_settings).solve()
            except Exception as err:  # Clarabel refuses the data (e.g. a non-finite entry)
                raise cp.error.SolverError(str(err)) from err
            seconds += sol.solve_time
            x = np.asarray(sol.x, float)
            if red.cols is not None:
                x = np.zeros(conic.A.shape[1])
                x[red.cols] = sol.x
            if keep is None or bool(keep.all()) or not self.screen_check:
                break
            if str(sol.status) not in ("Solved", "AlmostSolved"):
                keep = None  # whatever went wrong, the full problem decides, as without screening
            else:
                # Every row left out, at the solution: the solution stands only if it meets them all.
                out = np.flatnonzero(~keep)
                value = conic.M_in[out] @ x - b_in[out]
                if not bool((value > 0).any()):
                    break
                # Back in: the violated rows and those within reach of a step like this one.
                step = self._step_bound(np.abs(x - self._x_ref))
                reach = abs(conic.M_in[out]) @ (SCREEN_FACTOR * step)
                keep = keep.copy()
                keep[out[(value > 0) | (value > -reach)]] = True
            self.screen_stats["re_solves"] += 1
        self._kept = keep
        if self.screen:
            self._last_step = (self._step_bound(np.abs(x - self._x_ref)), self._w_tr)
            kept_rows = self.rows.n_ineq if keep is None else int(keep.sum())
            self.screen_stats["rows_left_out"] += self.rows.n_ineq - kept_rows
        return sol, x, red, seconds

    def _solve_direct(self) -> tuple[str, float | None]:
        """Stack the direct rows on CVXPY's conic data, solve with Clarabel and
        hand the solution back to CVXPY; return CVXPY's status and the solve time.

        With a solution, Clarabel's primal vector is mapped back to the
        variables as CVXPY's chain maps it (the same values
        :meth:`cvxpy.Problem.unpack_results` sets): by the reshapes
        :meth:`_plain_primal_map` found, or else by the chain's own inversion
        without the duals. Nothing else is done: the subproblem reads the
        variables only (its own rows' duals come from ``z`` here), so CVXPY's
        duals of the convex part, ``cvx.value`` and ``cvx.status`` are not
        updated. Without a solution (or with ``primal_only_unpack`` off) the
        full ``unpack_results`` runs, as before.

        With row screening (``Settings.screen_rows``) the direct inequality
        rows a step cannot reach are left out (:meth:`_screen`) and checked
        after the solve (:meth:`_clarabel`); a left-out row's dual is 0 and its
        slack is computed from the solution."""
        import clarabel
        from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

        if self._offsets_only:
            # The second-order correction: CVXPY's data and the rows' coefficients are
            # those of the last solve; only the right-hand side of the direct rows moved.
            conic, b, chain, inverse_data = self._stacked
            b_eq, b_in = self.rows.offsets()
            keep = self._kept
        else:
            data, chain, inverse_data = self.cvx.get_problem_data(
                ConvexSolver.CLARABEL.value, solver_opts=dict(self.settings.solver_options))
            dims = data[cp.reductions.solvers.conic_solvers.conic_solver.ConicSolver.DIMS]
            A, b, q = data[cp.settings.A], data[cp.settings.B], data[cp.settings.C]
            P = sp.triu(data[cp.settings.P]).tocsc() if cp.settings.P in data else sp.csc_array((q.size, q.size))
            M_eq, b_eq, M_in, b_in = self.rows.assemble()
            rest = [c for c in dims_to_solver_cones(dims)
                    if not isinstance(c, (clarabel.ZeroConeT, clarabel.NonnegativeConeT))]
            A = sp.csc_array(A)
            if self.screen:
                col, row = buffer_pairs(A, b, P, q, dims.zero, dims.nonneg, self.rows.buffer_col)
            else:
                col = row = np.full(self.rows.n_ineq, -1)
            conic = ConicData(P, q, A, b, dims.zero, dims.nonneg, rest, M_eq,
                              sp.csr_array(M_in) if self.screen else M_in, col, row)
            self._stacked = (conic, b, chain, inverse_data)
            self._reduced = None
            if self._primal_map is None:  # once, with the solves' own chain and inverse data
                param_prog = data[cp.settings.PARAM_PROB]
                self._primal_map = self._plain_primal_map(chain, inverse_data, param_prog.var_id_to_col,
                                                          param_prog.x.size) or []
            self._x_ref = self._reference_vector(A.shape[1])
            keep = self._screen(conic, b_in) if self.screen else None
        self._offsets_only = False
        z = conic.zero
        b_all = np.concatenate([b_eq, b[:z], b_in, b[z:]])
        sol, x, red, seconds = self._clarabel(conic, b_all, b_in, keep)
        n_zero = red.n_zero
        # Solution vectors over every row (a row left out: dual 0, slack b - A x).
        z_all, s_all = np.zeros(b_all.size), np.zeros(b_all.size)
        z_all[red.b_index], s_all[red.b_index] = sol.z, sol.s
        if red.b_index.size < b_all.size:
            gone = np.ones(b_all.size, bool)
            gone[red.b_index] = False
            idx = np.flatnonzero(gone)
            direct = idx[(idx >= n_zero) & (idx < n_zero + b_in.size)]
            s_all[direct] = b_in[direct - n_zero] - conic.M_in[direct - n_zero] @ x
            cvx_rows = idx[idx >= n_zero + b_in.size] - n_zero - b_in.size + z
            s_all[idx[idx >= n_zero + b_in.size]] = b[cvx_rows] - conic.A[cvx_rows] @ x
        # The direct rows' duals (Lagrangian + y . row), by block name.
        starts = {True: 0, False: n_zero}
        self.row_duals = {}
        for blk in self.rows.blocks:
            self.row_duals[blk.name] = z_all[starts[blk.equality]:starts[blk.equality] + blk.rows].copy()
            starts[blk.equality] += blk.rows
        # (InsufficientProgress: CVXPY's mapping of it depends on the duals.)
        if self.primal_only_unpack and self._primal_map and str(sol.status) != "InsufficientProgress":
            from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

            status = CLARABEL.STATUS_MAP.get(str(sol.status), cp.settings.SOLVER_ERROR)
            if status in cp.settings.SOLUTION_PRESENT:
                for var, offset, size in self._primal_map:  # what the chain's inversion gives (compile checks)
                    var.save_value(np.reshape(x[offset:offset + size], var.shape, order="F"))
                return status, seconds
        if self.primal_only_unpack and str(sol.status) != "InsufficientProgress":
            primal = SimpleNamespace(x=x, z=None, s=None, status=sol.status, obj_val=sol.obj_val,
                                     solve_time=seconds, iterations=sol.iterations)
            solution = chain.invert(primal, inverse_data)
            if solution.status in cp.settings.SOLUTION_PRESENT:
                for var in self._variables:
                    var.save_value(solution.primal_vars[var.id])
                return solution.status, solution.attr.get(cp.settings.SOLVE_TIME)
        # CVXPY's duals: its own rows only.
        theirs = np.r_[b_eq.size:b_eq.size + z, n_zero + b_in.size:b_all.size]
        ours = SimpleNamespace(
            x=x, z=z_all[theirs], s=s_all[theirs], status=sol.status,
            obj_val=sol.obj_val, solve_time=seconds, iterations=sol.iterations,
        )
        self.cvx.unpack_results(ours, chain, inverse_data)
        stats = self.cvx.solver_stats
        return self.cvx.status, stats.solve_time if stats is not None else None

    def solve(self) -> SubproblemSolution:
        """Solve with the configured backend; never raises a solver error."""
        # No warm start by default: CVXPY would reuse the backend's solver
        # object across calls, and repeated solves of one compiled Solver then
        # give different answers (seen on the UGV and a quadrotor problem).
        opts: dict[str, Any] = {"warm_start": False, **self.settings.solver_options}
        try:
            with warnings.catch_warnings():
                # CVXPY warns about inaccurate solutions; the status map below
                # reports them (OPTIMAL_INACCURATE) in the log instead.
                warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
                if self.rows is not None:
                    cvx_status, seconds = self._solve_direct()
                else:
                    self.cvx.solve(solver=self.settings.solver.value, **opts)
                    stats = self.cvx.solver_stats
                    cvx_status, seconds = self.cvx.status, stats.solve_time if stats is not None else None
            status = map_cvxpy_status(cvx_status)
            message = "" if status.usable else f"CVXPY status {cvx_status!r}"
        except cp.error.SolverError as err:
            status, message, seconds = SubproblemStatus.FAILED, f"{self.settings.solver.name}: {err}", None
        solver_time = float(seconds) if seconds is not None else float("nan")
        if not status.usable or self.Xh.value is None:
            if status.usable:
                status, message = SubproblemStatus.FAILED, "solver returned no primal solution"
            return SubproblemSolution(status, None, None, None, None, {}, np.nan, np.nan, np.nan, np.nan,
                                      np.nan, solver_time, message)
        cost, convex_cost, vc_l1, vb_l1, tr_term, curvature = self._objective_terms.values()
        return SubproblemSolution(
            status=status,
            Xh=np.array(self.Xh.value),
            Uh=np.array(self.Uh.value),
            sh=np.array(self.sh.value),
            ph=np.array(self.ph.value) if self.ph is not None else np.zeros(0),
            extra={name: np.array(var.value) for name, var in self.extra.items()},
            cost=float(cost),
            convex_cost=float(convex_cost),
            vc_l1=float(vc_l1),
            vb_l1=float(vb_l1),
            tr_term=float(tr_term),
            solver_time=solver_time,
            message=message,
            nu=np.array(self.nu_vc.value).reshape(self.problem.N, self.problem.nx),
            curvature=float(curvature),
            vc_max=float(np.max(np.abs(self.nu_vc.value))),
            vb_max=max((float(np.max(np.abs(z.value))) for z, _k in self.buffers), default=0.0),
        )
