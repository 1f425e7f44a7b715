"""Which columns of the linearized model can be non-zero, and where it is not affine.

Every linearization row of the subproblem (the discretized dynamics, eq. 23,
and each non-convex constraint or cost) multiplies a packed vector of scaled
variables: ``(x_k, u_k, u_{k+1}, s_k, p)`` per interval or ``(x_k, u_k, p)``
per node. Most functions use only part of it: an obstacle keep-out reads the
position only, a UGV's dynamics never read the static parameters. The
subproblem gives a CVXPY parameter only to the columns a function can use.
That matters because CVXPY's compile time and memory grow with the
number of parameter entries times the number of variables: on the UGV problem
(26) the dense layout had 59 000 parameter entries, 4.8 GB and 28 s to compile.
The curvature of the Lagrangian (:mod:`ptr.curvature`) likewise
differentiates only the columns some function is not affine in.

Both sets are exact structural over-approximations, read from each
function's JAX program by :mod:`ptr.sparsity` (per block of rows: the
function of one packed row, the dynamics through their RK4 flow, a
constraint between the nodes through the flow to its points), once, when
the Solver is built; they hold for any reference and any runtime constants.
Every iteration still checks that the columns left out are exactly zero and
stops the solve with a message naming the function and the variable if they
are not: an assertion of the analysis, which should never fire
(:attr:`ptr.settings.Settings.sparse_jacobians` turns the whole thing off).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ptr.integrate import foh_flow, foh_flow_points
from ptr.problem import NonconvexConstraint, NonconvexCost, Problem
from ptr.sparsity import Pattern, pattern


@dataclass(frozen=True)
class Columns:
    """Active columns of one block of linearization rows.

    Attributes:
        name: the function (``"dynamics"``, a constraint or cost name, with
            ``nodes``/``between`` for constraints).
        active: indices of the columns that get a parameter.
        width: the packed width (``nz`` or ``nzn``).
        labels: a name per column (``x[0]``, ``u_next[1]``, ``s``, ``p[3]``).
    """

    name: str
    active: np.ndarray
    width: int
    labels: tuple[str, ...]

    @property
    def dense(self) -> bool:
        return self.active.size == self.width

    def dropped_nonzero(self, coeff: np.ndarray) -> str | None:
        """The label of a left-out column of ``coeff`` that is not zero, if any."""
        if self.dense or coeff.size == 0:
            return None
        mask = np.ones(self.width, bool)
        mask[self.active] = False
        bad = np.flatnonzero(np.any(coeff[:, mask] != 0.0, axis=0))
        return self.labels[np.flatnonzero(mask)[bad[0]]] if bad.size else None


def interval_labels(problem: Problem) -> tuple[str, ...]:
    """Names of the packed interval columns ``(x_k, u_k, u_{k+1}, s_k, p)``."""
    nx, nu, n_p = problem.nx, problem.nu, problem.n_params
    return (
        *(f"x[{i}]" for i in range(nx)), *(f"u[{i}]" for i in range(nu)),
        *(f"u_next[{i}]" for i in range(nu)), "s", *(f"p[{i}]" for i in range(n_p)),
    )


def node_labels(problem: Problem) -> tuple[str, ...]:
    """Names of the packed node columns ``(x_k, u_k, p)``."""
    nx, nu, n_p = problem.nx, problem.nu, problem.n_params
    return (*(f"x[{i}]" for i in range(nx)), *(f"u[{i}]" for i in range(nu)), *(f"p[{i}]" for i in range(n_p)))


def dense_columns(name: str, labels: Sequence[str]) -> Columns:
    """Every column active (``Settings.sparse_jacobians`` off)."""
    return Columns(name, np.arange(len(labels)), len(labels), tuple(labels))


@dataclass(frozen=True)
class Structure:
    """The :class:`ptr.sparsity.Pattern` of every block of linearization rows
    of a problem, in the order of :class:`ptr.linearize.Model` (``None``: a
    block with no rows).

    Attributes:
        dynamics: the flow ``x_{k+1}(x_k, u_k, u_{k+1}, s_k, p)`` (eq. 23).
        constraints: per non-convex constraint, at its nodes, in ``(x_k, u_k, p)``.
        interval_constraints: per non-convex constraint, between the nodes (or
            per interval), in ``(x_k, u_k, u_{k+1}, s_k, p)``.
        costs: per non-convex cost, in ``(x_k, u_k, p)``.
    """

    dynamics: Pattern
    constraints: tuple[Pattern | None, ...]
    interval_constraints: tuple[Pattern | None, ...]
    costs: tuple[Pattern | None, ...]

    def block(self, field: str, index: int | None = None) -> Pattern | None:
        """The pattern of ``field`` (a :class:`Structure` field name), item ``index``."""
        value = getattr(self, field)
        return value if index is None else value[index]

    def columns(self, name: str, field: str, index: int | None, labels: Sequence[str]) -> Columns:
        """The :class:`Columns` of one block: the columns its rows can depend on
        (a block that depends on nothing keeps one, zero, column)."""
        pat = self.block(field, index)
        active = pat.jacobian_columns if pat is not None else np.zeros(0, int)
        return Columns(name, active if active.size else np.arange(1), len(labels), tuple(labels))

    def curvature_columns(self, field: str, index: int | None = None) -> np.ndarray:
        """The columns in which block ``field[index]`` is not affine."""
        pat = self.block(field, index)
        return pat.curvature_columns if pat is not None else np.zeros(0, int)

    @property
    def dense_primitives(self) -> frozenset[str]:
        """Primitives some block's analysis did not know (treated densely)."""
        pats = [self.dynamics, *self.constraints, *self.interval_constraints, *self.costs]
        return frozenset().union(*(p.dense_primitives for p in pats if p is not None))


def _interval_parts(z: jax.Array, nx: int, nu: int) -> tuple[jax.Array, ...]:
    """``(x_k, u_k, u_{k+1}, s_k, p)`` of a packed interval row."""
    return z[:nx], z[nx:nx + nu], z[nx + nu:nx + 2 * nu], z[nx + 2 * nu], z[nx + 2 * nu + 1:]


def _node_fn(item: NonconvexConstraint | NonconvexCost, nx: int, nu: int) -> Callable[..., jax.Array]:
    def fn(z: jax.Array, c: Mapping[str, Any]) -> jax.Array:
        return jnp.asarray(item.fn(z[:nx], z[nx:nx + nu], z[nx + nu:], c), dtype=jnp.float64)

    return fn


def _interval_fn(problem: Problem, con: NonconvexConstraint, substeps: int) -> Callable[..., jax.Array]:
    """A constraint's function of the packed interval row: itself for a
    ``per_interval`` one, else at its points inside the interval through the
    flow (as :func:`ptr.linearize._linearize_between` linearizes it)."""
    nx, nu = problem.nx, problem.nu
    if con.per_interval:
        def per_interval(z: jax.Array, c: Mapping[str, Any]) -> jax.Array:
            return jnp.asarray(con.fn(*_interval_parts(z, nx, nu), c), dtype=jnp.float64)

        return per_interval
    M = con.between_nodes
    taus = jnp.array([(i + 1) / (M + 1) for i in range(M)])

    def between(z: jax.Array, c: Mapping[str, Any]) -> jax.Array:
        x_k, u_k, u_next, s_k, p = _interval_parts(z, nx, nu)
        states = foh_flow_points(problem.dynamics, x_k, u_k, u_next, s_k, p, c, substeps, M)
        inputs = u_k[None, :] + taus[:, None] * (u_next - u_k)[None, :]
        return jax.vmap(lambda x, u: jnp.atleast_1d(jnp.asarray(con.fn(x, u, p, c), dtype=jnp.float64)))(
            states, inputs)

    return between


def problem_structure(problem: Problem, substeps: int) -> Structure:
    """The :class:`Structure` of ``problem``'s linearization (``substeps``: the
    RK4 steps per interval of its model), from each function's program."""
    nx, nu, n_p = problem.nx, problem.nu, problem.n_params
    nz, nzn = nx + 2 * nu + 1 + n_p, nx + nu + n_p
    c = {k: jnp.asarray(v) for k, v in problem.constant_values().items()}

    def flow(z: jax.Array, cc: Mapping[str, Any]) -> jax.Array:
        return foh_flow(problem.dynamics, *_interval_parts(z, nx, nu), cc, substeps)

    nodes, between = [], []
    for con in problem.nonconvex_constraints:
        on_nodes = con.on_nodes and problem.node_indices(con).size > 0
        nodes.append(pattern(_node_fn(con, nx, nu), nzn, c) if on_nodes else None)
        on_intervals = con.on_intervals > 0 and problem.interval_indices(con).size > 0
        between.append(pattern(_interval_fn(problem, con, substeps), nz, c) if on_intervals else None)
    costs = tuple(pattern(_node_fn(cost, nx, nu), nzn, c) if problem.node_indices(cost).size else None
                  for cost in problem.nonconvex_costs)
    return Structure(pattern(flow, nz, c), tuple(nodes), tuple(between), costs)
