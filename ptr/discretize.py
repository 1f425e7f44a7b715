"""First-order-hold discretization with per-interval time dilation (eq. 22-23).

Multiple shooting from the reference node states: for every interval at once
(``jax.vmap`` under ``jax.jit``) the interval's flow map
``x_{k+1} = phi(x_k, u_k, u_{k+1}, s_k, p)`` is integrated with RK4 and
differentiated by one ``jax.jacfwd`` over the packed ``(x_k, u_k, u_{k+1}, s_k,
p)``, which gives the affine model

    x_{k+1} ~ A_k x_k + B-_k u_k + B+_k u_{k+1} + S_k s_k + F_k p + w_k

exact to first order about the reference (the Jacobians are those of the RK4
map itself, so they agree with the propagated states to round-off).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from ptr.integrate import Dynamics, foh_flow


class Discretization(NamedTuple):
    """Stacked discrete-time model about a reference (eq. 23).

    Attributes (``N`` intervals):
        A: ``[N, nx, nx]``; B_minus, B_plus: ``[N, nx, nu]``; S: ``[N, nx]``;
        F: ``[N, nx, np]``; w: ``[N, nx]`` the affine remainder;
        x_next: ``[N, nx]`` the propagated end states ``phi(ref_k)``;
        defect: ``[N, nx]`` = ``x_next - X_ref[1:]`` (multiple-shooting defect).
        J: ``[N, nx, nz]`` the packed Jacobian (``nz = nx + 2 nu + 1 + np``).
    """

    A: jax.Array
    B_minus: jax.Array
    B_plus: jax.Array
    S: jax.Array
    F: jax.Array
    w: jax.Array
    x_next: jax.Array
    defect: jax.Array
    J: jax.Array


def discretize(
    f: Dynamics,
    X: jax.Array,
    U: jax.Array,
    s: jax.Array,
    p: jax.Array,
    c: Mapping[str, Any],
    substeps: int,
) -> Discretization:
    """Discretize ``f`` about the reference ``(X[N+1, nx], U[N+1, nu], s[N], p)``.

    Pure; jit it with ``substeps`` static (see :func:`make_discretizer`).
    """
    nx = X.shape[1]
    nu = U.shape[1]
    n_p = p.shape[0]

    def packed_flow(z: jax.Array) -> jax.Array:
        x_k = z[:nx]
        u_k = z[nx : nx + nu]
        u_next = z[nx + nu : nx + 2 * nu]
        s_k = z[nx + 2 * nu]
        p_ = z[nx + 2 * nu + 1 :]
        return foh_flow(f, x_k, u_k, u_next, s_k, p_, c, substeps)

    def one_interval(z: jax.Array) -> tuple[jax.Array, jax.Array]:
        return packed_flow(z), jax.jacfwd(packed_flow)(z)

    Z = jnp.concatenate(
        [X[:-1], U[:-1], U[1:], s[:, None], jnp.broadcast_to(p, (s.shape[0], n_p))], axis=1
    )
    x_next, J = jax.vmap(one_interval)(Z)
    w = x_next - jnp.einsum("kij,kj->ki", J, Z)
    A = J[:, :, :nx]
    B_minus = J[:, :, nx : nx + nu]
    B_plus = J[:, :, nx + nu : nx + 2 * nu]
    S = J[:, :, nx + 2 * nu]
    F = J[:, :, nx + 2 * nu + 1 :]
    return Discretization(A, B_minus, B_plus, S, F, w, x_next, x_next - X[1:], J)


def make_discretizer(f: Dynamics, substeps: int) -> Callable[..., Discretization]:
    """A jitted ``(X, U, s, p, c) -> Discretization`` for dynamics ``f``."""

    def run(X: jax.Array, U: jax.Array, s: jax.Array, p: jax.Array, c: Mapping[str, Any]) -> Discretization:
        return discretize(f, X, U, s, p, c, substeps)

    return jax.jit(run)
