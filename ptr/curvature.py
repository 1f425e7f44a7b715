"""The quadratic part of the subproblem: curvature of the Lagrangian and the trust-region metric.

**Curvature.** The subproblem's linear model of the dynamics (eq. 23) and of
the non-convex constraints and costs knows their slopes, not their
curvature. Without it PTR converges only linearly along directions whose
optimum is set by second-order effects (where the nodes sit along a path, how
a window's duration splits between its intervals), at the pace the trust
region allows. Given the multipliers ``y`` of the linearized rows (the
previous subproblem's duals), the Lagrangian of the non-convex part,

    L(z_hat) = sum_k y_k . x_hat_next(z_hat_k)            (eq. 23, scaled rows)
             + sum_c y_c . g_hat_c(z_hat)                 (non-convex constraints)
             + sum_j phi_j(z_hat)                          (non-convex costs)

has one Hessian block per interval, over the packed ``(x_k, u_k, u_{k+1},
s_k, p)``, and one per node, over ``(x_k, u_k, p)``; only the columns some
linearization is not affine in (:mod:`ptr.structure`, from the jaxpr) are
differentiated. The dynamics' and the node functions' blocks are exact; a
constraint imposed at points inside an interval contributes its Gauss-Newton
part ``W^T (y . d2g/dw2) W``, ``W`` the sensitivities of the state and input
at its points (the flow's own curvature weighted by the constraint's slope is
left out: it would cost a second derivative of the flow per point).
Constraints sharing a kernel (:class:`ptr.linearize.SharedKernel`, e.g. one
rendezvous-path constraint per window) are differentiated as one function,
vmapped over all their intervals, so that it is traced once. Each block is
projected onto the positive semidefinite cone (negative eigenvalues set to
zero) and factored, ``H_k+ = R_k^T R_k``, so that the subproblem adds
``0.5 ||R_k (z_hat_k - z_hat_ref_k)||^2``: convex, DPP, compiled once like the
dynamics rows. This is SQP's second-order term with PTR's soft trust region
as the safeguard.

**Metric.** The trust region ``w_tr * ||z_hat - z_hat_ref||_M^2`` measures the
step in ``M = diag(J^T J) + eps I``, ``J`` the Jacobian of the scaled
dynamics rows (a Gauss-Newton metric): each variable is weighed by how far it
moves the states the intervals end in. An input acting over a one-second
interval is then free to move where one acting over ten minutes is held back,
and the dilation ``s_k`` gets a trust term of its own, ``|f|^2`` in effect.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ptr.integrate import foh_flow, foh_flow_points
from ptr.linearize import KernelFamily, kernel_families
from ptr.problem import Problem
from ptr.scaling import AffineScaling

#: ``eps`` of the metric, relative to the typical (median) weight of a state.
METRIC_FLOOR = 1e-3


def curvature_substeps(rk4_substeps: int) -> int:
    """RK4 steps per interval for the Hessian: a quarter of the dynamics' (at
    least 2). The curvature only shapes the step; the linearization and the
    defect that decide feasibility keep every substep."""
    return max(2, rk4_substeps // 4)


class Multipliers(NamedTuple):
    """Multipliers of the subproblem's linearized rows, in its objective's units.

    Attributes:
        dynamics: ``[N, nx]`` of the scaled dynamics rows (eq. 23).
        between: one ``[N, R_c]`` per non-convex constraint: its rows inside
            each interval (``R_c = M_c * m_c`` points times outputs, ``m_c``
            for a ``per_interval`` one; zero where it is not imposed).
        nodes: one ``[N + 1, m_c]`` per non-convex constraint at the nodes
            (zero where it is not imposed).
    """

    dynamics: np.ndarray
    between: tuple[np.ndarray, ...]
    nodes: tuple[np.ndarray, ...]


class Curvature(NamedTuple):
    """Hessian blocks of the Lagrangian in scaled variables, over the active
    columns: ``interval[N, a, a]`` and ``node[N+1, b, b]`` (symmetric, not projected)."""

    interval: jax.Array
    node: jax.Array


def hess(fn: Callable[..., jax.Array]) -> Callable[..., jax.Array]:
    """The Hessian of a scalar ``fn`` in its first argument, forward over
    forward (through the RK4 loop it compiles about twice as fast as forward
    over reverse, for a few more flops)."""
    return jax.jacfwd(jax.jacfwd(fn))


def make_lagrangian_hessian(
    problem: Problem,
    scaling: AffineScaling,
    substeps: int,
    interval_columns: np.ndarray,
    node_columns: np.ndarray,
    own_columns: Mapping[str | int, np.ndarray] | None = None,
) -> Callable[..., Curvature]:
    """A jitted ``(X, U, s, p, c, y: Multipliers) -> Curvature`` for ``problem``,
    differentiating only ``interval_columns`` of the packed interval
    variables and ``node_columns`` of the packed node variables.

    ``own_columns`` narrows each interval function to the columns it is not
    affine in itself (``"dynamics"``, and constraint ``i`` by its index;
    absent: all ``interval_columns``): its Hessian is zero outside them, and
    a forward-over-reverse Hessian costs one pass per column (the UGV's
    dynamics vary in 9 of the 27 columns its rendezvous budgets add)."""
    nx, nu, N = problem.nx, problem.nu, problem.N
    at = {int(col): i for i, col in enumerate(np.asarray(interval_columns))}

    def positions(key: str | int) -> np.ndarray:
        """Where a function's own columns sit among ``interval_columns``."""
        cols = interval_columns if own_columns is None or key not in own_columns else own_columns[key]
        return np.array(sorted(at[int(col)] for col in cols if int(col) in at), int)

    def embed(H_own: jax.Array, pos: np.ndarray) -> jax.Array:
        """The ``[a, a]`` block with ``H_own`` at rows and columns ``pos``."""
        a = len(at)
        if pos.size == a:
            return H_own
        return jnp.zeros((a, a), H_own.dtype).at[pos[:, None], pos[None, :]].set(H_own)
    sx = jnp.asarray(scaling.x_scale)
    Dz = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.u_scale),
                          jnp.array([scaling.s_scale]), jnp.asarray(scaling.p_scale)])
    Dn = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.p_scale)])
    ia, na = jnp.asarray(interval_columns), jnp.asarray(node_columns)
    cons = problem.nonconvex_constraints
    # Constraints inside the intervals, grouped by their number of points (0:
    # per interval) and their intervals: one integration to the points per group;
    # constraints sharing a kernel (:class:`ptr.linearize.SharedKernel`): one
    # group per family, whatever their intervals, the kernel traced once.
    families = kernel_families(problem)
    in_family = {i: f for f, family in enumerate(families) for i in family.members}
    groups: dict[tuple, list[int]] = {}
    for i, con in enumerate(cons):
        idx = tuple(int(k) for k in problem.interval_indices(con))
        if i in in_family:
            groups.setdefault(("family", in_family[i]), []).append(i)
        elif idx and (con.per_interval or con.between_nodes > 0):
            groups.setdefault((0 if con.per_interval else con.between_nodes, idx), []).append(i)
    cost_masks = []
    for cost in problem.nonconvex_costs:
        mask = np.zeros(N + 1)
        mask[problem.node_indices(cost)] = 1.0
        cost_masks.append(jnp.asarray(mask))

    dyn_pos = positions("dynamics")
    dyn_cols = ia[jnp.asarray(dyn_pos)] if dyn_pos.size else ia[:0]

    def dynamics_lagrangian(za: jax.Array, z0: jax.Array, y_dyn: jax.Array, c: Mapping[str, Any]) -> jax.Array:
        z = z0.at[dyn_cols].set(za)
        x_k, u_k, u_next = z[:nx], z[nx:nx + nu], z[nx + nu:nx + 2 * nu]
        s_k, p_ = z[nx + 2 * nu], z[nx + 2 * nu + 1:]
        return jnp.sum(y_dyn * foh_flow(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps) / sx)

    def point_arguments(za: jax.Array, z0: jax.Array, cols: jax.Array, M: int, c: Mapping[str, Any]) -> jax.Array:
        """``[M, nx + nu]``: the state and the FOH input at the ``M`` points of
        an interval, as functions of its columns ``cols``."""
        z = z0.at[cols].set(za)
        x_k, u_k, u_next = z[:nx], z[nx:nx + nu], z[nx + nu:nx + 2 * nu]
        s_k, p_ = z[nx + 2 * nu], z[nx + 2 * nu + 1:]
        states = foh_flow_points(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps, M)
        taus = jnp.array([(i + 1) / (M + 1) for i in range(M)])
        return jnp.concatenate([states, u_k[None, :] + taus[:, None] * (u_next - u_k)[None, :]], axis=1)

    def group_hessian(M: int, members: list[int], z: jax.Array, ys: tuple, c: Mapping[str, Any]) -> jax.Array:
        """The block of a group of constraints on one interval: exact for
        ``per_interval`` constraints (``M = 0``); Gauss-Newton through the flow
        for those imposed at ``M`` points, ``W' (y . d2g/dw2) W`` with ``W``
        the sensitivities of the state and input ``w`` at the points (the
        flow's own curvature weighted by the constraints' slopes, and their
        curvature in ``p``, are left out)."""
        pos = np.array(sorted(set().union(*(positions(i).tolist() for i in members))), int)
        if not pos.size:
            return jnp.zeros((len(at), len(at)), z.dtype)
        cols = ia[jnp.asarray(pos)]
        if M == 0:

            def g(za):
                zz = z.at[cols].set(za)
                total = jnp.zeros(())
                for i, y in zip(members, ys, strict=True):
                    value = cons[i].fn(zz[:nx], zz[nx:nx + nu], zz[nx + nu:nx + 2 * nu], zz[nx + 2 * nu],
                                       zz[nx + 2 * nu + 1:], c)
                    total = total + jnp.sum(y * jnp.atleast_1d(value)) / cons[i].scale
                return total

            return embed(hess(g)(z[cols]), pos)
        p_ = z[nx + 2 * nu + 1:]
        W = jax.jacfwd(point_arguments)(z[cols], z, cols, M, c)  # [M, nx + nu, a_own]
        w = point_arguments(z[cols], z, cols, M, c)

        def gw(wp, yps):
            total = jnp.zeros(())
            for i, yp in zip(members, yps, strict=True):
                total = total + jnp.sum(yp * jnp.atleast_1d(cons[i].fn(wp[:nx], wp[nx:], p_, c))) / cons[i].scale
            return total

        Hw = jax.vmap(hess(gw))(w, tuple(y.reshape(M, -1) for y in ys))  # [M, nx + nu, nx + nu]
        return embed(jnp.einsum("pia,pij,pjb->ab", W, Hw, W), pos)

    def family_columns(family: KernelFamily) -> tuple[np.ndarray, np.ndarray]:
        """Per row of ``family`` (one member's interval), its own columns
        padded to the family's widest: ``pos`` into the ``[a, a]`` block (out
        of range on the padding) and ``cols`` into the packed row extended by
        as many unused slots."""
        own = [positions(i) for i in family.members]
        width = max(pos.size for pos in own)
        nz, a = int(Dz.shape[0]), len(at)
        pos_rows, col_rows = [], []
        for idx, pos in zip(family.intervals, own, strict=True):
            pad = width - pos.size
            padded_cols = np.concatenate([np.asarray(interval_columns, int)[pos], nz + np.arange(pad)])
            pos_rows.append(np.broadcast_to(np.concatenate([pos, np.full(pad, a)]), (idx.size, width)))
            col_rows.append(np.broadcast_to(padded_cols, (idx.size, width)))
        return np.concatenate(pos_rows).astype(int), np.concatenate(col_rows).astype(int)

    family_cols = [family_columns(family) for family in families]
    family_scales = [jnp.asarray(np.concatenate([np.full(idx.size, float(cons[i].scale)) for i, idx in
                                                 zip(family.members, family.intervals, strict=True)]))
                     for family in families]

    def family_multipliers(family: KernelFamily, y_between: tuple) -> jax.Array:
        """``[R, width]``: per row of ``family``, its member's multipliers on
        the kernel's outputs that are the member's (zero on the others)."""
        return jnp.concatenate([jnp.zeros((idx.size, family.width)).at[:, r].set(y_between[i][idx])
                                for i, idx, r in zip(family.members, family.intervals, family.rows, strict=True)])

    def family_hessian(family: KernelFamily, z: jax.Array, d: Any, y_row: jax.Array, scale: jax.Array,
                       pos: jax.Array, cols: jax.Array, c: Mapping[str, Any]) -> jax.Array:
        """The exact block of one member of ``family`` on one interval (its
        own columns ``cols``, padded with unused ones), embedded at ``pos``."""
        zx = jnp.concatenate([z, jnp.zeros(cols.shape[0], z.dtype)])

        def g(za):
            return jnp.sum(y_row * family.values(d, zx.at[cols].set(za)[:z.shape[0]], nx, nu, c)) / scale

        a = len(at)
        return jnp.zeros((a, a), z.dtype).at[pos[:, None], pos[None, :]].set(hess(g)(zx[cols]), mode="drop")

    def node_lagrangian(za: jax.Array, z0: jax.Array, y_nodes: tuple, k: jax.Array,
                        c: Mapping[str, Any]) -> jax.Array:
        z = z0.at[na].set(za)
        x, u, p_ = z[:nx], z[nx:nx + nu], z[nx + nu:]
        total = jnp.zeros(())
        for con, y in zip(cons, y_nodes, strict=True):
            if con.on_nodes:
                total = total + jnp.sum(y * jnp.atleast_1d(con.fn(x, u, p_, c))) / con.scale
        for cost, mask in zip(problem.nonconvex_costs, cost_masks, strict=True):
            total = total + mask[k] * jnp.sum(cost.fn(x, u, p_, c))
        return total

    def run(X, U, s, p, c, y: Multipliers) -> Curvature:
        Z = jnp.concatenate([X[:-1], U[:-1], U[1:], s[:, None], jnp.broadcast_to(p, (N, p.shape[0]))], axis=1)
        Zn = jnp.concatenate([X, U, jnp.broadcast_to(p, (N + 1, p.shape[0]))], axis=1)

        def h_dynamics(z, y_dyn):
            if not dyn_pos.size:
                return jnp.zeros((len(at), len(at)), z.dtype)
            return embed(hess(dynamics_lagrangian)(z[dyn_cols], z, y_dyn, c), dyn_pos)

        def h_node(zn, y_nodes, k):
            H = hess(node_lagrangian)(zn[na], zn, y_nodes, k, c)
            return H * Dn[na][:, None] * Dn[na][None, :]

        if ia.size:
            interval = jax.vmap(h_dynamics)(Z, y.dynamics)
            # Each group of constraints on the intervals where it is imposed only.
            for key, members in groups.items():
                if key[0] == "family":  # all its members at once, on all their intervals
                    family, (pos, cols) = families[key[1]], family_cols[key[1]]
                    if pos.shape[1]:
                        blocks = jax.vmap(lambda z, d, yy, sc, pos, cols, family=family: family_hessian(
                            family, z, d, yy, sc, pos, cols, c))(
                                Z[family.all_intervals], jax.tree_util.tree_map(jnp.asarray, family.data),
                                family_multipliers(family, tuple(y.between)), family_scales[key[1]],
                                jnp.asarray(pos), jnp.asarray(cols))
                        interval = interval.at[family.all_intervals].add(blocks)
                    continue
                M, idx = key
                rows = np.asarray(idx)
                blocks = jax.vmap(lambda z, ys, M=M, members=members: group_hessian(M, members, z, ys, c))(
                    Z[rows], tuple(y.between[i][rows] for i in members))
                interval = interval.at[rows].add(blocks)
            interval = interval * Dz[ia][None, :, None] * Dz[ia][None, None, :]
        else:
            interval = jnp.zeros((N, 0, 0))
        node = jax.vmap(h_node)(Zn, tuple(y.nodes), jnp.arange(N + 1)) if na.size else jnp.zeros((N + 1, 0, 0))
        return Curvature(interval, node)

    return jax.jit(run)


def free_curvature_entries(problem: Problem, interval_cols: np.ndarray,
                           node_cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(interval[N, a, a], node[N + 1, b, b])`` masks, 1 where both of an
    entry's columns are free variables of the subproblem and 0 where one is
    fixed by a boundary value (``initial_state`` in interval 0 and node 0,
    ``final_state`` in node N).

    The Hessian is projected onto the PSD cone *after* this restriction: the
    projection of an indefinite block couples its columns, so projecting
    first would put curvature on a free input through a fixed state (the
    bilinear ``x_0 u_0`` term of a block whose ``x_0`` cannot move becomes a
    positive ``u_0^2`` term that no function has)."""
    N, nx = problem.N, problem.nx

    def fixed(state: np.ndarray | None) -> np.ndarray:
        if state is None:
            return np.zeros(nx, bool)
        return np.isfinite(np.asarray(state, float))

    def masks(cols: np.ndarray, count: int, fixed_at: dict[int, np.ndarray]) -> np.ndarray:
        free = np.ones((count, cols.size))
        for k, fixed_x in fixed_at.items():
            is_state = cols < nx
            free[k, is_state] = ~fixed_x[cols[is_state]]
        return free[:, :, None] * free[:, None, :]

    first, last = fixed(problem.initial_state), fixed(problem.final_state)
    return masks(interval_cols, N, {0: first}), masks(node_cols, N + 1, {0: first, N: last})


def psd_factor(H: np.ndarray) -> np.ndarray:
    """Rows ``R[..., a, a]`` with ``R^T R`` the projection of the symmetric
    blocks ``H[..., a, a]`` onto the positive semidefinite cone (zero for a
    block with a non-finite entry)."""
    H = np.asarray(H, float)
    if H.shape[-1] == 0:
        return H
    H = 0.5 * (H + np.swapaxes(H, -1, -2))
    finite = np.all(np.isfinite(H), axis=(-2, -1))
    H = np.where(finite[..., None, None], H, 0.0)  # a non-finite block (a NaN multiplier) adds nothing
    w, V = np.linalg.eigh(H)
    return np.sqrt(np.maximum(w, 0.0))[..., :, None] * np.swapaxes(V, -1, -2)


def dynamics_metric(problem: Problem, dyn_coeff: np.ndarray) -> tuple[np.ndarray, ...]:
    """The trust-region metric ``diag(J^T J) + eps I`` of the scaled dynamics
    rows (``dyn_coeff[N*nx, nz]``, packed columns), per variable:
    ``(Wx[N+1, nx], Wu[N+1, nu], Ws[N], Wp[np])``."""
    N, nx, nu = problem.N, problem.nx, problem.nu
    col = np.sum(np.asarray(dyn_coeff, float).reshape(N, nx, -1) ** 2, axis=1)  # [N, nz]
    Wx = np.zeros((N + 1, nx))
    Wu = np.zeros((N + 1, nu))
    Wx[:-1] += col[:, :nx]
    Wx[1:] += 1.0  # x_{k+1} enters row k with coefficient -1
    Wu[:-1] += col[:, nx:nx + nu]
    Wu[1:] += col[:, nx + nu:nx + 2 * nu]
    Ws = col[:, nx + 2 * nu].copy()
    Wp = col[:, nx + 2 * nu + 1:].sum(axis=0)
    eps = METRIC_FLOOR * float(np.median(Wx))
    return Wx + eps, Wu + eps, Ws + eps, Wp + eps


def with_dilation_term(metric: tuple[np.ndarray, ...], s_ref: np.ndarray, s_scale: float,
                       weight: float) -> tuple[np.ndarray, ...]:
    """``metric`` (``(Wx, Wu, Ws, Wp)``) with the time dilation's own trust
    term added: ``weight * ((s_k - s_ref_k) / s_bar)^2`` per interval, with
    ``s_bar`` the reference's mean dilation ``t_f / N`` (per-interval time
    dilation, eq. 19), written on the scaled ``s_hat = (s - s_c) / s_scale``.

    The linearization of the dilated dynamics ``s f(x, u)`` errs by
    ``ds * df``: how far it can be trusted depends on the step in ``s``
    relative to the mission's own time scale, not on the width of the
    dilation's bounds, which sets its scaling (a bound of ten times the
    guess makes a halving of the final time look like a small scaled step).
    The mean rather than each interval's own dilation, so that an interval
    free to shrink to zero (``TimeMode.FREE_PER_INTERVAL``) is not frozen."""
    Wx, Wu, Ws, Wp = metric
    s_bar = max(float(np.mean(np.abs(np.asarray(s_ref, float)))), 1e-12)
    return Wx, Wu, np.asarray(Ws, float) + weight * (s_scale / s_bar) ** 2, Wp


def final_time_weight(s_ref: np.ndarray, s_scale: float, weight: float) -> float:
    """The weight ``c`` of the final time's trust term ``c * (sum_k s_hat_k
    - sum_k s_hat_ref_k)^2`` on the scaled dilations: ``weight * N * (dT /
    T_ref)^2`` with ``T_ref = sum_k s_ref_k`` (eq. 19), the charge
    :func:`with_dilation_term` makes for a change of every interval by the
    same fraction, on the total alone. A rank-one term: time moved between
    intervals at a fixed final time is not charged."""
    s_ref = np.asarray(s_ref, float)
    total = max(float(np.sum(np.abs(s_ref))), 1e-12)
    return weight * s_ref.size * (s_scale / total) ** 2
