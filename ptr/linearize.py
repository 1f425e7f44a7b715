"""The affine model of one PTR iteration, in scaled variables.

One jitted function of the reference trajectory and the runtime constants
returns every number the convex subproblem needs: the discretized dynamics
(eq. 23) and the first-order expansions of the non-convex constraints and costs,
all already mapped to the scaled variables ``z_hat = (z - center) / scale``, so
the subproblem only receives parameter values (no products of parameters,
which DPP forbids).

Per-interval constraints that share one kernel (:class:`SharedKernel`, e.g.
one rendezvous-path constraint per window, with each window's data) are
linearized as one function vmapped over all their intervals, so that the
kernel is traced once for all of them, not once per constraint.

Row layouts (matching :mod:`ptr.subproblem`):
    dynamics: row ``k * nx + i`` is state ``i`` of interval ``k``; its
        coefficients multiply the packed scaled ``(x_k, u_k, u_{k+1}, s_k, p)``.
    constraint ``g`` with ``m`` outputs at nodes ``K``: row ``j * m + r`` is
        output ``r`` at node ``K[j]``; its coefficients multiply the scaled
        ``(x_k, u_k, p)``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ptr.discretize import discretize
from ptr.integrate import foh_flow_points
from ptr.problem import NonconvexConstraint, NonconvexCost, Problem
from ptr.scaling import AffineScaling


def constraint_output_sizes(problem: Problem, scaling: AffineScaling) -> list[int]:
    """Output size of each non-convex constraint of ``problem`` (at the
    scaling's centre), from its abstract evaluation (``jax.eval_shape``:
    traced once, nothing run or compiled)."""
    x, u = jnp.asarray(scaling.x_center), jnp.asarray(scaling.u_center)
    p, s = jnp.asarray(scaling.p_center), jnp.asarray(scaling.s_center)
    c = {k: jnp.asarray(v) for k, v in problem.constant_values().items()}
    sizes = []
    for con in problem.nonconvex_constraints:
        args = (x, u, u, s, p, c) if con.per_interval else (x, u, p, c)
        sizes.append(int(np.prod(jax.eval_shape(con.fn, *args).shape, dtype=int)))
    return sizes



@dataclass(frozen=True, eq=False)
class SharedKernel:
    """A ``per_interval`` constraint function that is one of a family sharing
    one kernel: ``fn(x_k, u_k, u_next, s_k, p, c) = kernel(data, x_k, u_k,
    u_next, s_k, p, c)[rows]`` (the kernel's outputs flattened; ``rows``
    ``None``: all of them).

    Constraints whose ``fn`` are ``SharedKernel`` of one ``kernel`` (the same
    object) with ``data`` of one structure and shapes form a family
    (:func:`kernel_families`): the model and the Hessian of the Lagrangian
    (:mod:`ptr.curvature`) trace the kernel once for the whole family,
    vmapped over the intervals of all its members with each interval's
    ``data``, instead of once per constraint. Members of different sizes (a
    cluster's targets) pad ``data`` to one shape and keep their own outputs
    by ``rows``. Called directly, it is the member's function like any other.

    Attributes:
        kernel: ``(data, x_k, u_k, u_next, s_k, p, c) -> values`` in jax.numpy.
        data: a pytree of arrays, this member's (not differentiated).
        rows: indices into the kernel's flattened outputs.
    """

    kernel: Callable[..., jax.Array]
    data: Any
    rows: np.ndarray | None = None

    def __call__(self, x_k: jax.Array, u_k: jax.Array, u_next: jax.Array, s_k: jax.Array, p: jax.Array,
                 c: Mapping[str, Any]) -> jax.Array:
        args = (x_k, u_k, u_next, s_k, p, c)
        if any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(args)):
            out = _kernel_values(self.kernel, self.data, *args)
            return out if self.rows is None else out[self.rows]
        # Outside a trace: compiled once per kernel and shapes, not run op by op
        # for every member (and the member's rows taken in numpy, not by a gather compiled per member).
        out = _compiled_kernel(self.kernel)(self.data, *args)
        return out if self.rows is None else jnp.asarray(np.asarray(out)[self.rows])


def _kernel_values(kernel: Callable[..., jax.Array], data: Any, *args: Any) -> jax.Array:
    return jnp.atleast_1d(jnp.asarray(kernel(data, *args), dtype=jnp.float64)).reshape(-1)


@functools.lru_cache(maxsize=64)
def _compiled_kernel(kernel: Callable[..., jax.Array]) -> Callable[..., jax.Array]:
    """``(data, x_k, u_k, u_next, s_k, p, c) -> values``: ``kernel`` jitted (its flattened outputs)."""
    return jax.jit(functools.partial(_kernel_values, kernel))


class KernelFamily(NamedTuple):
    """``per_interval`` constraints sharing one kernel (:class:`SharedKernel`).

    Attributes:
        kernel: the shared kernel.
        members: the constraints' indices in ``problem.nonconvex_constraints``.
        intervals: per member, the intervals where it is imposed.
        data: the members' data stacked per interval, in the order of
            ``intervals`` (leaves ``[R, ...]``, ``R`` their total count).
        rows: per member, its indices into the kernel's outputs.
        width: the kernel's number of outputs.
    """

    kernel: Callable[..., jax.Array]
    members: tuple[int, ...]
    intervals: tuple[np.ndarray, ...]
    data: Any
    rows: tuple[np.ndarray, ...]
    width: int

    @property
    def all_intervals(self) -> np.ndarray:
        """The members' intervals end to end (one row of ``data`` each)."""
        return np.concatenate(self.intervals)

    def values(self, data: Any, z: jax.Array, nx: int, nu: int, c: Mapping[str, Any]) -> jax.Array:
        """``[width]``: the kernel's outputs at the packed interval row
        ``z = (x_k, u_k, u_{k+1}, s_k, p)`` with one row of ``data``."""
        return _kernel_values(self.kernel, data, z[:nx], z[nx : nx + nu], z[nx + nu : nx + 2 * nu],
                              z[nx + 2 * nu], z[nx + 2 * nu + 1 :], c)


def kernel_families(problem: Problem) -> list[KernelFamily]:
    """The families of ``problem``'s ``per_interval`` constraints whose ``fn``
    are :class:`SharedKernel` (one per kernel and data shape, in the order of
    their first member; a constraint imposed on no interval joins none)."""
    keyed: dict[tuple, list[int]] = {}
    for i, con in enumerate(problem.nonconvex_constraints):
        fn = con.fn
        if not isinstance(fn, SharedKernel):
            continue
        if not con.per_interval:
            raise ValueError(f"Problem {problem.name!r}: constraint {con.name!r} has a SharedKernel function, "
                             "which is a per_interval one (x_k, u_k, u_next, s_k, p, c): set per_interval=True")
        if not problem.interval_indices(con).size:
            continue
        leaves, tree = jax.tree_util.tree_flatten(fn.data)
        shapes = tuple((np.shape(leaf), np.asarray(leaf).dtype.str) for leaf in leaves)
        keyed.setdefault((id(fn.kernel), tree, shapes), []).append(i)
    nx, nu, n_p = problem.nx, problem.nu, problem.n_params
    families = []
    for members in keyed.values():
        cons = [problem.nonconvex_constraints[i] for i in members]
        intervals = tuple(np.asarray(problem.interval_indices(con), int) for con in cons)
        kernel, f64 = cons[0].fn.kernel, jnp.float64
        shape = _compiled_kernel(kernel).eval_shape(
            cons[0].fn.data, jnp.zeros(nx, f64), jnp.zeros(nu, f64), jnp.zeros(nu, f64), jnp.zeros((), f64),
            jnp.zeros(n_p, f64), {k: jnp.asarray(v) for k, v in problem.constant_values().items()})
        width = int(np.prod(shape.shape))
        data = jax.tree_util.tree_map(
            lambda *leaves, intervals=intervals: np.concatenate(
                [np.broadcast_to(np.asarray(leaf), (idx.size, *np.shape(leaf))) for leaf, idx in
                 zip(leaves, intervals, strict=True)]),
            *(con.fn.data for con in cons))
        rows = tuple(np.arange(width) if con.fn.rows is None else np.asarray(con.fn.rows, int).reshape(-1)
                     for con in cons)
        families.append(KernelFamily(kernel, tuple(members), intervals, data, rows, width))
    return families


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


def _value_and_jacfwd(fn: Callable[..., jax.Array]) -> Callable[..., tuple[jax.Array, jax.Array]]:
    """``(jacobian, value)`` of ``fn`` in its first argument from one trace of
    ``fn`` (forward mode computes the value anyway; a separate evaluation
    would trace ``fn`` a second time)."""

    def both(z: jax.Array, *rest: Any) -> tuple[jax.Array, jax.Array]:
        value = fn(z, *rest)
        return value, value

    return jax.jacfwd(both, has_aux=True)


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

    jac, value = jax.vmap(_value_and_jacfwd(packed))(Zn)  # [n, m, nzn], [n, m]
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

    jac, value = jax.vmap(_value_and_jacfwd(flow))(Z)
    return value, jac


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

        jac, value = jax.vmap(_value_and_jacfwd(packed))(Z)  # [n, m, nz], [n, m]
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


def _linearize_family(
    problem: Problem,
    family: KernelFamily,
    Z: jax.Array,
    Z_hat: jax.Array,
    Dz: jax.Array,
    c: Mapping[str, Any],
) -> dict[int, LinearizedFunction]:
    """:func:`_linearize_between` for every member of ``family`` at once: the
    kernel traced once, vmapped over all the members' intervals with each
    interval's data; each member then keeps its own intervals and outputs."""
    def packed(z: jax.Array, d: Any) -> jax.Array:
        return family.values(d, z, problem.nx, problem.nu, c)

    rows = family.all_intervals
    data = jax.tree_util.tree_map(jnp.asarray, family.data)
    jac_all, value_all = jax.vmap(_value_and_jacfwd(packed))(Z[rows], data)  # [R, width, nz], [R, width]
    out, start = {}, 0
    for i, idx, r in zip(family.members, family.intervals, family.rows, strict=True):
        scale = problem.nonconvex_constraints[i].scale
        value = value_all[start : start + idx.size][:, r] / scale
        jac = jac_all[start : start + idx.size][:, r] / scale
        start += idx.size
        coeff = jac * Dz[None, None, :]
        offset = value - jnp.einsum("kmj,kj->km", coeff, Z_hat[idx])
        n, mm = value.shape
        out[i] = LinearizedFunction(value.reshape(n * mm), coeff.reshape(n * mm, -1), offset.reshape(n * mm))
    return out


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
    families = kernel_families(problem)
    in_family = {i for family in families for i in family.members}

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
        # Constraints sharing a kernel: one trace per family.
        shared: dict[int, LinearizedFunction] = {}
        for family in families:
            shared.update(_linearize_family(problem, family, Z, Z_hat, Dz, c))
        interval_constraints = tuple(
            shared[i]
            if i in in_family
            else _linearize_between(
                problem, con, fn, Z[idx], Z_hat[idx], Dz, c,
                None if con.per_interval else tuple(a[idx] for a in interior[con.between_nodes]),
            )
            if con.on_intervals > 0 and idx.size
            else LinearizedFunction(jnp.zeros(0), jnp.zeros((0, Z.shape[1])), jnp.zeros(0))
            for i, (con, fn, idx) in enumerate(zip(problem.nonconvex_constraints, con_fns, con_intervals,
                                                   strict=True))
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
