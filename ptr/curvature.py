"""Curvature of the Lagrangian: the second-order term SQP has and first-order SCP lacks.

The subproblem's linear model of the dynamics (eq. 23) and of the non-convex
constraints and costs knows their slopes but not their curvature. Without it,
PTR converges only linearly along directions whose optimum is fixed by
second-order effects (where nodes sit along a path, how a window's duration
splits between its intervals), at the pace the trust region allows. Given
multipliers ``y`` of the linearized rows (the subproblem's duals), the
Lagrangian of the non-convex part,

    L(z_hat) = sum_k y_k . phi_hat(z_hat_k)              (eq. 23, scaled rows)
             + sum y . g_hat(z_hat)                       (non-convex constraints)
             + w_J sum phi_J(z_hat)                        (non-convex costs)

has per-interval blocks ``H_k = d2L / dz_hat_k^2`` over the packed
``(x_k, u_k, u_{k+1}, s_k, p)`` and per-node blocks over ``(x_k, u_k, p)``.
Each block is projected onto the positive semidefinite cone (its negative
eigenvalues set to zero) and factored, ``H_k+ = R_k^T R_k``, so that the
subproblem can add ``0.5 ||R_k (z_hat_k - z_hat_ref_k)||^2`` as rows of an
auxiliary variable: a convex, DPP term, compiled once like the dynamics rows.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ptr.integrate import foh_flow, foh_flow_points
from ptr.problem import Problem
from ptr.scaling import AffineScaling


class Multipliers(NamedTuple):
    """Multipliers of the subproblem's linearized rows, in its objective's units.

    Attributes:
        dynamics: ``[N, nx]`` of the scaled dynamics rows (eq. 23).
        between: one ``[N, M_i * m_i]`` per non-convex constraint: its rows
            between the nodes (zero where it is not imposed; ``M_i = 1`` for a
            ``per_interval`` constraint).
        nodes: one ``[N + 1, m_i]`` per non-convex constraint at the nodes
            (zero where it is not imposed).
        cost: the weight of the non-convex costs in the subproblem's objective.
    """

    dynamics: np.ndarray
    between: tuple[np.ndarray, ...]
    nodes: tuple[np.ndarray, ...]
    cost: float


class Curvature(NamedTuple):
    """``interval[N, nz, nz]`` and ``node[N+1, nzn, nzn]`` Hessian blocks of the
    Lagrangian in scaled variables (symmetric, not yet projected)."""

    interval: jax.Array
    node: jax.Array


def make_lagrangian_hessian(problem: Problem, scaling: AffineScaling, substeps: int) -> Callable[..., Curvature]:
    """A jitted ``(X, U, s, p, c, y: Multipliers) -> Curvature`` for ``problem``."""
    nx, nu, N = problem.nx, problem.nu, problem.N
    sx = jnp.asarray(scaling.x_scale)
    Dz = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.u_scale),
                          jnp.array([scaling.s_scale]), jnp.asarray(scaling.p_scale)])
    Dn = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.p_scale)])
    cons = problem.nonconvex_constraints
    points = sorted({con.between_nodes for con in cons if con.between_nodes > 0 and not con.per_interval})
    cost_masks = []
    for cost in problem.nonconvex_costs:
        mask = np.zeros(N + 1)
        mask[problem.node_indices(cost)] = 1.0
        cost_masks.append(jnp.asarray(mask))

    def interval_lagrangian(z: jax.Array, y_dyn: jax.Array, y_between: tuple, c: Mapping[str, Any]) -> jax.Array:
        x_k, u_k, u_next = z[:nx], z[nx:nx + nu], z[nx + nu:nx + 2 * nu]
        s_k, p_ = z[nx + 2 * nu], z[nx + 2 * nu + 1:]
        total = jnp.sum(y_dyn * foh_flow(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps) / sx)
        interior = {
            M: foh_flow_points(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps, M) for M in points
        }
        for con, y in zip(cons, y_between, strict=True):
            if con.per_interval:
                g = jnp.atleast_1d(con.fn(x_k, u_k, u_next, s_k, p_, c))
            elif con.between_nodes > 0:
                M = con.between_nodes
                taus = jnp.array([(i + 1) / (M + 1) for i in range(M)])
                Um = u_k[None, :] + taus[:, None] * (u_next - u_k)[None, :]
                g = jax.vmap(lambda x, u: jnp.atleast_1d(con.fn(x, u, p_, c)))(interior[M], Um).reshape(-1)
            else:
                continue
            total = total + jnp.sum(y * g) / con.scale
        return total

    def node_lagrangian(zn: jax.Array, y_nodes: tuple, w_cost: jax.Array, k: jax.Array,
                        c: Mapping[str, Any]) -> jax.Array:
        x, u, p_ = zn[:nx], zn[nx:nx + nu], zn[nx + nu:]
        total = jnp.zeros(())
        for con, y in zip(cons, y_nodes, strict=True):
            if con.on_nodes:
                total = total + jnp.sum(y * jnp.atleast_1d(con.fn(x, u, p_, c))) / con.scale
        for cost, mask in zip(problem.nonconvex_costs, cost_masks, strict=True):
            total = total + w_cost * mask[k] * jnp.sum(cost.fn(x, u, p_, c))
        return total

    def run(X, U, s, p, c, y: Multipliers) -> Curvature:
        Z = jnp.concatenate([X[:-1], U[:-1], U[1:], s[:, None], jnp.broadcast_to(p, (N, p.shape[0]))], axis=1)
        Zn = jnp.concatenate([X, U, jnp.broadcast_to(p, (N + 1, p.shape[0]))], axis=1)

        def h_interval(z, y_dyn, y_between):
            H = jax.hessian(interval_lagrangian)(z, y_dyn, y_between, c)
            return H * Dz[:, None] * Dz[None, :]

        def h_node(zn, y_nodes, k):
            H = jax.hessian(node_lagrangian)(zn, y_nodes, y.cost, k, c)
            return H * Dn[:, None] * Dn[None, :]

        interval = jax.vmap(h_interval)(Z, y.dynamics, tuple(y.between))
        node = jax.vmap(h_node)(Zn, tuple(y.nodes), jnp.arange(N + 1))
        return Curvature(interval, node)

    return jax.jit(run)


def psd_factor(H: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Rows ``R[..., a, a]`` with ``R^T R`` the projection of ``H[..., active, active]``
    onto the positive semidefinite cone (stacked blocks, ``a = active.size``)."""
    block = np.asarray(H)[..., active[:, None], active[None, :]]
    block = 0.5 * (block + np.swapaxes(block, -1, -2))
    w, V = np.linalg.eigh(block)
    return np.sqrt(np.maximum(w, 0.0))[..., :, None] * np.swapaxes(V, -1, -2)


class RowWeights(NamedTuple):
    """Non-negative weights of the linearized rows in the merit function (same layout as :class:`Multipliers`)."""

    dynamics: np.ndarray
    between: tuple[np.ndarray, ...]
    nodes: tuple[np.ndarray, ...]
    cost: float


def make_curvature_bound(problem: Problem, scaling: AffineScaling, substeps: int) -> Callable[..., tuple]:
    """A jitted ``(X, U, s, p, c, w: RowWeights) -> (D_interval[N, nz], D_node[N+1, nzn])``:
    ``sum_r w_r rowsum|Q_r|`` with ``Q_r`` the scaled Hessian of row ``r``; the diagonal
    matrix it forms bounds ``sum_r w_r |Q_r|`` from above (diagonal dominance), so that
    ``0.5 d' diag(D) d`` bounds the weighted second-order error of the linearization."""
    nx, nu, N = problem.nx, problem.nu, problem.N
    sx = jnp.asarray(scaling.x_scale)
    Dz = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.u_scale),
                          jnp.array([scaling.s_scale]), jnp.asarray(scaling.p_scale)])
    Dn = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.p_scale)])
    cons = problem.nonconvex_constraints
    cost_masks = []
    for cost in problem.nonconvex_costs:
        mask = np.zeros(N + 1)
        mask[problem.node_indices(cost)] = 1.0
        cost_masks.append(jnp.asarray(mask))

    def interval_rows(zh: jax.Array, c: Mapping[str, Any]) -> tuple:
        z = zh * Dz
        x_k, u_k, u_next = z[:nx], z[nx:nx + nu], z[nx + nu:nx + 2 * nu]
        s_k, p_ = z[nx + 2 * nu], z[nx + 2 * nu + 1:]
        out = [foh_flow(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps) / sx]
        for con in cons:
            if con.per_interval:
                out.append(jnp.atleast_1d(con.fn(x_k, u_k, u_next, s_k, p_, c)) / con.scale)
            elif con.between_nodes > 0:
                M = con.between_nodes
                states = foh_flow_points(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps, M)
                taus = jnp.array([(i + 1) / (M + 1) for i in range(M)])
                Um = u_k[None, :] + taus[:, None] * (u_next - u_k)[None, :]
                out.append(jax.vmap(lambda x, u: jnp.atleast_1d(con.fn(x, u, p_, c)))(states, Um).reshape(-1)
                           / con.scale)
            else:
                out.append(jnp.zeros(0))
        return tuple(out)

    def node_rows(znh: jax.Array, c: Mapping[str, Any]) -> tuple:
        zn = znh * Dn
        x, u, p_ = zn[:nx], zn[nx:nx + nu], zn[nx + nu:]
        out = [jnp.atleast_1d(con.fn(x, u, p_, c)) / con.scale if con.on_nodes else jnp.zeros(0) for con in cons]
        out += [jnp.atleast_1d(jnp.sum(cost.fn(x, u, p_, c))) for cost in problem.nonconvex_costs]
        return tuple(out)

    def bound(Q: jax.Array, w: jax.Array) -> jax.Array:
        """``Q[r, n, n]``, ``w[r]`` -> ``sum_r w_r rowsum |Q_r|`` ``[n]``."""
        return jnp.einsum("r,rij->i", w, jnp.abs(Q)) if Q.shape[0] else jnp.zeros(Q.shape[-1])

    def run(X, U, s, p, c, w: RowWeights):
        Z = jnp.concatenate([X[:-1], U[:-1], U[1:], s[:, None], jnp.broadcast_to(p, (N, p.shape[0]))], axis=1)
        Zn = jnp.concatenate([X, U, jnp.broadcast_to(p, (N + 1, p.shape[0]))], axis=1)

        def d_interval(z, w_dyn, w_between):
            Qs = jax.hessian(interval_rows)(z / Dz, c)
            total = bound(Qs[0], w_dyn)
            for Q, ww in zip(Qs[1:], w_between, strict=True):
                total = total + bound(Q, ww)
            return total

        def d_node(zn, w_nodes, k):
            Qs = jax.hessian(node_rows)(zn / Dn, c)
            total = jnp.zeros(zn.shape[0])
            for Q, ww in zip(Qs[:len(cons)], w_nodes, strict=True):
                total = total + bound(Q, ww)
            for Q, mask in zip(Qs[len(cons):], cost_masks, strict=True):
                total = total + bound(Q, jnp.atleast_1d(w.cost * mask[k]))
            return total

        di = jax.vmap(d_interval)(Z, w.dynamics, tuple(w.between))
        dn = jax.vmap(d_node)(Zn, tuple(w.nodes), jnp.arange(N + 1))
        return di, dn

    return jax.jit(run)
