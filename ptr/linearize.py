"""The affine model of one PTR iteration, in scaled variables.

One jitted function of the reference trajectory and the runtime constants
returns every number the convex subproblem needs: the discretized dynamics
(eq. 23) and the first-order expansions of the non-convex constraints and costs,
all already mapped to the scaled variables ``z_hat = (z - center) / scale``, so
the subproblem only receives parameter values (no products of parameters,
which DPP forbids).

Row layouts (matching :mod:`ptr.subproblem`):
    dynamics: row ``k * nx + i`` is state ``i`` of interval ``k``; its
        coefficients multiply the packed scaled ``(x_k, u_k, u_{k+1}, s_k, p)``.
    constraint ``g`` with ``m`` outputs at nodes ``K``: row ``j * m + r`` is
        output ``r`` at node ``K[j]``; its coefficients multiply the scaled
        ``(x_k, u_k, p)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ptr.discretize import discretize
from ptr.integrate import foh_flow_points
from ptr.problem import NonconvexConstraint, NonconvexCost, Problem
from ptr.scaling import AffineScaling


class LinearizedFunction(NamedTuple):
    """First-order expansion of a function of ``(x_k, u_k, p)`` over nodes.

    ``value`` at the reference, ``coeff`` against the scaled node variables and
    ``offset`` such that ``value + coeff @ (zh - zh_ref) = coeff @ zh + offset``.
    Shapes: ``value[R]``, ``coeff[R, nx + nu + np]``, ``offset[R]``.
    """

    value: jax.Array
    coeff: jax.Array
    offset: jax.Array


class Model(NamedTuple):
    """Everything one subproblem needs, about one reference.

    Attributes:
        dyn_coeff: ``[N*nx, nz]`` scaled dynamics coefficients.
        dyn_offset: ``[N*nx]`` scaled affine remainder.
        defect: ``[N, nx]`` multiple-shooting defect in scaled units.
        x_next: ``[N, nx]`` propagated end states in physical units.
        constraints: one :class:`LinearizedFunction` per non-convex constraint
            at its nodes (empty rows when ``at_nodes`` is off), already divided
            by the constraint's ``scale``.
        interval_constraints: one per non-convex constraint, at its points
            between the nodes (rows ``(k, i, r)`` for interval ``k``, point
            ``i``, output ``r``); coefficients against the packed scaled
            interval variables ``(x_k, u_k, u_{k+1}, s_k, p)``.
        costs: one :class:`LinearizedFunction` per non-convex cost (rows are
            nodes; the cost is the sum over rows).
    """

    dyn_coeff: jax.Array
    dyn_offset: jax.Array
    defect: jax.Array
    x_next: jax.Array
    constraints: tuple[LinearizedFunction, ...]
    interval_constraints: tuple[LinearizedFunction, ...]
    costs: tuple[LinearizedFunction, ...]


def _node_function(
    item: NonconvexConstraint | NonconvexCost,
) -> Callable[[jax.Array, jax.Array, jax.Array, Mapping[str, Any]], jax.Array]:
    def fn(x: jax.Array, u: jax.Array, p: jax.Array, c: Mapping[str, Any]) -> jax.Array:
        return jnp.atleast_1d(jnp.asarray(item.fn(x, u, p, c), dtype=jnp.float64))

    return fn


def _linearize_nodes(
    fn: Callable[..., jax.Array],
    Zn: jax.Array,
    Zn_hat: jax.Array,
    Dn: jax.Array,
    nx: int,
    nu: int,
    c: Mapping[str, Any],
    scale: float,
) -> LinearizedFunction:
    """Expand ``fn`` about every row of ``Zn[n, nx+nu+np]`` (physical units)."""

    def packed(z: jax.Array) -> jax.Array:
        return fn(z[:nx], z[nx : nx + nu], z[nx + nu :], c) / scale

    value = jax.vmap(packed)(Zn)  # [n, m]
    jac = jax.vmap(jax.jacfwd(packed))(Zn)  # [n, m, nzn]
    coeff = jac * Dn[None, None, :]
    offset = value - jnp.einsum("kmj,kj->km", coeff, Zn_hat)
    n, m = value.shape
    return LinearizedFunction(value.reshape(n * m), coeff.reshape(n * m, -1), offset.reshape(n * m))


def _interior_states(
    problem: Problem, Z: jax.Array, c: Mapping[str, Any], substeps: int, points: int
) -> tuple[jax.Array, jax.Array]:
    """States ``[N, points, nx]`` at the points inside every interval, and their
    Jacobians ``[N, points, nx, nz]`` with respect to the packed interval
    variables ``(x_k, u_k, u_{k+1}, s_k, p)``: one integration per interval,
    shared by every constraint imposed between the nodes."""
    nx, nu = problem.nx, problem.nu

    def flow(z: jax.Array) -> jax.Array:
        x_k, u_k, u_next = z[:nx], z[nx : nx + nu], z[nx + nu : nx + 2 * nu]
        s_k, p_ = z[nx + 2 * nu], z[nx + 2 * nu + 1 :]
        return foh_flow_points(problem.dynamics, x_k, u_k, u_next, s_k, p_, c, substeps, points)

    return jax.vmap(flow)(Z), jax.vmap(jax.jacfwd(flow))(Z)


def _linearize_between(
    problem: Problem,
    con: NonconvexConstraint,
    fn: Callable[..., jax.Array],
    Z: jax.Array,
    Z_hat: jax.Array,
    Dz: jax.Array,
    c: Mapping[str, Any],
    interior: tuple[jax.Array, jax.Array] | None,
) -> LinearizedFunction:
    """Expand ``fn`` at the points between the nodes of the intervals in ``Z``
    (rows of packed ``(x_k, u_k, u_{k+1}, s_k, p)``), through the interval's
    flow: ``interior`` holds those intervals' states at the points and their
    Jacobians (:func:`_interior_states`), and the chain rule does the rest.
    A ``per_interval`` constraint is a function of the packed row itself."""
    nx, nu = problem.nx, problem.nu
    if con.per_interval:

        def packed(z: jax.Array) -> jax.Array:
            x_k, u_k, u_next = z[:nx], z[nx : nx + nu], z[nx + nu : nx + 2 * nu]
            s_k, p_ = z[nx + 2 * nu], z[nx + 2 * nu + 1 :]
            value = con.fn(x_k, u_k, u_next, s_k, p_, c)
            return jnp.atleast_1d(jnp.asarray(value, dtype=jnp.float64)) / con.scale

        value = jax.vmap(packed)(Z)  # [n, m]
        jac = jax.vmap(jax.jacfwd(packed))(Z)  # [n, m, nz]
    else:
        Xm, Jm = interior  # [n, M, nx], [n, M, nx, nz]
        M = con.between_nodes
        taus = jnp.array([(i + 1) / (M + 1) for i in range(M)])
        u_k, u_next = Z[:, nx : nx + nu], Z[:, nx + nu : nx + 2 * nu]
        p_ = Z[:, nx + 2 * nu + 1 :]
        Um = u_k[:, None, :] + taus[None, :, None] * (u_next - u_k)[:, None, :]  # [n, M, nu]

        def g(x: jax.Array, u: jax.Array, pp: jax.Array) -> jax.Array:
            return fn(x, u, pp, c) / con.scale

        over_points = (0, 0, None)
        value = jax.vmap(jax.vmap(g, over_points))(Xm, Um, p_)  # [n, M, m]
        gx, gu, gp = jax.vmap(jax.vmap(jax.jacfwd(g, argnums=(0, 1, 2)), over_points))(Xm, Um, p_)
        jac = jnp.einsum("nkmx,nkxz->nkmz", gx, Jm)
        w = taus[None, :, None, None]
        jac = jac.at[..., nx : nx + nu].add((1.0 - w) * gu)
        jac = jac.at[..., nx + nu : nx + 2 * nu].add(w * gu)
        jac = jac.at[..., nx + 2 * nu + 1 :].add(gp)
        n, _, m = value.shape
        value = value.reshape(n, M * m)
        jac = jac.reshape(n, M * m, -1)
    coeff = jac * Dz[None, None, :]
    offset = value - jnp.einsum("kmj,kj->km", coeff, Z_hat)
    n, mm = value.shape
    return LinearizedFunction(value.reshape(n * mm), coeff.reshape(n * mm, -1), offset.reshape(n * mm))


def make_model(problem: Problem, scaling: AffineScaling, substeps: int) -> Callable[..., Model]:
    """A jitted ``(X, U, s, p, c) -> Model`` for ``problem`` (physical units in)."""
    nx, nu, N = problem.nx, problem.nu, problem.N
    sx = jnp.asarray(scaling.x_scale)
    cx = jnp.asarray(scaling.x_center)
    Dz = jnp.concatenate(
        [sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.u_scale), jnp.array([scaling.s_scale]),
         jnp.asarray(scaling.p_scale)]
    )
    cz = jnp.concatenate(
        [cx, jnp.asarray(scaling.u_center), jnp.asarray(scaling.u_center), jnp.array([scaling.s_center]),
         jnp.asarray(scaling.p_center)]
    )
    Dn = jnp.concatenate([sx, jnp.asarray(scaling.u_scale), jnp.asarray(scaling.p_scale)])
    cn = jnp.concatenate([cx, jnp.asarray(scaling.u_center), jnp.asarray(scaling.p_center)])
    con_nodes = [
        np.asarray(problem.node_indices(con)) if con.on_nodes else np.zeros(0, dtype=int)
        for con in problem.nonconvex_constraints
    ]
    con_intervals = [np.asarray(problem.interval_indices(con)) for con in problem.nonconvex_constraints]
    cost_nodes = [np.asarray(problem.node_indices(cost)) for cost in problem.nonconvex_costs]
    con_fns = [_node_function(con) for con in problem.nonconvex_constraints]
    cost_fns = [_node_function(cost) for cost in problem.nonconvex_costs]
    con_scales = [float(con.scale) for con in problem.nonconvex_constraints]

    def run(X: jax.Array, U: jax.Array, s: jax.Array, p: jax.Array, c: Mapping[str, Any]) -> Model:
        disc = discretize(problem.dynamics, X, U, s, p, c, substeps)
        Z = jnp.concatenate([X[:-1], U[:-1], U[1:], s[:, None], jnp.broadcast_to(p, (N, p.shape[0]))], axis=1)
        Z_hat = (Z - cz) / Dz
        coeff = disc.J * Dz[None, None, :] / sx[None, :, None]  # [N, nx, nz]
        offset = (disc.x_next - jnp.einsum("kij,kj->ki", disc.J * Dz[None, None, :], Z_hat) - cx) / sx
        Zn = jnp.concatenate([X, U, jnp.broadcast_to(p, (N + 1, p.shape[0]))], axis=1)
        Zn_hat = (Zn - cn) / Dn
        constraints = tuple(
            _linearize_nodes(fn, Zn[idx], Zn_hat[idx], Dn, nx, nu, c, sc)
            if idx.size
            else LinearizedFunction(jnp.zeros(0), jnp.zeros((0, Zn.shape[1])), jnp.zeros(0))
            for fn, idx, sc in zip(con_fns, con_nodes, con_scales, strict=True)
        )
        # The states between the nodes, integrated once per number of points.
        interior = {
            M: _interior_states(problem, Z, c, substeps, M)
            for M in sorted({con.between_nodes for con in problem.nonconvex_constraints if con.between_nodes > 0})
        }
        interval_constraints = tuple(
            _linearize_between(
                problem, con, fn, Z[idx], Z_hat[idx], Dz, c,
                None if con.per_interval else tuple(a[idx] for a in interior[con.between_nodes]),
            )
            if con.on_intervals > 0 and idx.size
            else LinearizedFunction(jnp.zeros(0), jnp.zeros((0, Z.shape[1])), jnp.zeros(0))
            for con, fn, idx in zip(problem.nonconvex_constraints, con_fns, con_intervals, strict=True)
        )
        costs = tuple(
            _linearize_nodes(fn, Zn[idx], Zn_hat[idx], Dn, nx, nu, c, 1.0)
            for fn, idx in zip(cost_fns, cost_nodes, strict=True)
        )
        return Model(
            dyn_coeff=coeff.reshape(N * nx, -1),
            dyn_offset=offset.reshape(N * nx),
            defect=disc.defect / sx,
            x_next=disc.x_next,
            constraints=constraints,
            interval_constraints=interval_constraints,
            costs=costs,
        )

    return jax.jit(run)
