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
linearization can use (:mod:`ptr.structure`) are differentiated. Each block is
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
from ptr.problem import Problem
from ptr.scaling import AffineScaling

#: ``eps`` of the metric, relative to the typical (median) weight of a state.
METRIC_FLOOR = 1e-3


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


def make_lagrangian_hessian(
    problem: Problem,
    scaling: AffineScaling,
    substeps: int,
    interval_columns: np.ndarray,
    node_columns: np.ndarray,
) -> Callable[..., Curvature]:
    """A jitted ``(X, U, s, p, c, y: Multipliers) -> Curvature`` for ``problem``,
    differentiating only ``interval_columns`` of the packed interval
    variables and ``node_columns`` of the packed node variables."""
    nx, nu, N = problem.nx, problem.nu, problem.N
    sx = jnp.asarray(scaling.x_scale)
    Dz = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.u_scale),
                          jnp.array([scaling.s_scale]), jnp.asarray(scaling.p_scale)])
    Dn = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.p_scale)])
    ia, na = jnp.asarray(interval_columns), jnp.asarray(node_columns)
    cons = problem.nonconvex_constraints
    points = sorted({con.between_nodes for con in cons if con.between_nodes > 0 and not con.per_interval})
    cost_masks = []
    for cost in problem.nonconvex_costs:
        mask = np.zeros(N + 1)
        mask[problem.node_indices(cost)] = 1.0
        cost_masks.append(jnp.asarray(mask))

    def interval_lagrangian(za: jax.Array, z0: jax.Array, y_dyn: jax.Array, y_between: tuple,
                            c: Mapping[str, Any]) -> jax.Array:
        z = z0.at[ia].set(za)
        x_k, u_k, u_next = z[:nx], z[nx:nx + nu], z[nx + nu:nx + 2 * nu]
        s_k, p_ = z[nx + 2 * nu], z[nx + 2 * nu + 1:]
        total = jnp.sum(y_dyn * foh_flow(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps) / sx)
        interior = {M: foh_flow_points(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps, M) for M in points}
        for con, y in zip(cons, y_between, strict=True):
            if con.per_interval:
                g = jnp.atleast_1d(con.fn(x_k, u_k, u_next, s_k, p_, c))
            elif con.between_nodes > 0:
                M = con.between_nodes
                taus = jnp.array([(i + 1) / (M + 1) for i in range(M)])
                Um = u_k[None, :] + taus[:, None] * (u_next - u_k)[None, :]
                g = jax.vmap(lambda x, u, fn=con.fn: jnp.atleast_1d(fn(x, u, p_, c)))(interior[M], Um).reshape(-1)
            else:
                continue
            total = total + jnp.sum(y * g) / con.scale
        return total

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

        def h_interval(z, y_dyn, y_between):
            H = jax.hessian(interval_lagrangian)(z[ia], z, y_dyn, y_between, c)
            return H * Dz[ia][:, None] * Dz[ia][None, :]

        def h_node(zn, y_nodes, k):
            H = jax.hessian(node_lagrangian)(zn[na], zn, y_nodes, k, c)
            return H * Dn[na][:, None] * Dn[na][None, :]

        interval = (jax.vmap(h_interval)(Z, y.dynamics, tuple(y.between)) if ia.size
                    else jnp.zeros((N, 0, 0)))
        node = jax.vmap(h_node)(Zn, tuple(y.nodes), jnp.arange(N + 1)) if na.size else jnp.zeros((N + 1, 0, 0))
        return Curvature(interval, node)

    return jax.jit(run)


def psd_factor(H: np.ndarray) -> np.ndarray:
    """Rows ``R[..., a, a]`` with ``R^T R`` the projection of the symmetric
    blocks ``H[..., a, a]`` onto the positive semidefinite cone."""
    H = np.asarray(H, float)
    if H.shape[-1] == 0:
        return H
    H = 0.5 * (H + np.swapaxes(H, -1, -2))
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
