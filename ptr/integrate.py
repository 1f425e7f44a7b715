"""Fixed-step RK4 over one interval in normalized time (paper eq. 22-23).

With ``tau in [0, 1]`` and ``t = t_k + s_k * tau``, the dynamics of interval
``k`` read ``dx/dtau = s_k * f(x, u(tau), p, c)`` where the first-order-hold
input is ``u(tau) = (1 - tau) * u_k + tau * u_{k+1}``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import jax
import jax.numpy as jnp

Dynamics = Callable[..., jax.Array]


def _foh_rhs(f: Dynamics, u_k, u_next, s_k, p, c) -> Callable[[jax.Array, jax.Array], jax.Array]:
    """``dx/dtau = s_k f(x, (1 - tau) u_k + tau u_{k+1}, p, c)``."""

    def rhs(tau: jax.Array, x: jax.Array) -> jax.Array:
        return s_k * f(x, u_k + tau * (u_next - u_k), p, c)

    return rhs


def _rk4_step(rhs: Callable[[jax.Array, jax.Array], jax.Array], tau: jax.Array, x: jax.Array, h: float) -> jax.Array:
    """One classical RK4 step of ``dx/dtau = rhs(tau, x)`` from ``tau``."""
    k1 = rhs(tau, x)
    k2 = rhs(tau + 0.5 * h, x + 0.5 * h * k1)
    k3 = rhs(tau + 0.5 * h, x + 0.5 * h * k2)
    k4 = rhs(tau + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def foh_flow(
    f: Dynamics,
    x_k: jax.Array,
    u_k: jax.Array,
    u_next: jax.Array,
    s_k: jax.Array,
    p: jax.Array,
    c: Mapping[str, Any],
    substeps: int,
    tau_end: float = 1.0,
) -> jax.Array:
    """State at ``tau_end`` (default the end) of one interval from ``x(0) = x_k``.

    Integrates ``dx/dtau = s_k f(x, (1 - tau) u_k + tau u_{k+1}, p, c)`` with
    ``substeps`` RK4 steps over ``[0, tau_end]`` inside a ``lax.fori_loop``
    (traced once, whatever the number of substeps).
    """
    h = tau_end / substeps
    rhs = _foh_rhs(f, u_k, u_next, s_k, p, c)
    return jax.lax.fori_loop(0, substeps, lambda i, x: _rk4_step(rhs, i * h, x, h), jnp.asarray(x_k))


def foh_flow_points(
    f: Dynamics,
    x_k: jax.Array,
    u_k: jax.Array,
    u_next: jax.Array,
    s_k: jax.Array,
    p: jax.Array,
    c: Mapping[str, Any],
    substeps: int,
    points: int,
) -> jax.Array:
    """States ``[points, nx]`` at ``tau = i / (points + 1)``, ``i = 1..points``,
    of one interval from ``x(0) = x_k``: one pass of RK4 over the
    ``points + 1`` equal segments, each with ``ceil(substeps / (points + 1))``
    steps (at least 2), in a ``lax.scan`` (traced once)."""
    segments = points + 1
    per = max(2, -(-substeps // segments))
    h = 1.0 / (segments * per)
    rhs = _foh_rhs(f, u_k, u_next, s_k, p, c)

    def segment(x: jax.Array, j: jax.Array) -> tuple[jax.Array, jax.Array]:
        x = jax.lax.fori_loop(0, per, lambda i, xx: _rk4_step(rhs, (j * per + i) * h, xx, h), x)
        return x, x

    _, states = jax.lax.scan(segment, jnp.asarray(x_k), jnp.arange(points))
    return states
