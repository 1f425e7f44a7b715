"""The UGV's track as the launch (29c) sees it: a cubic Hermite interpolant of its positions and
velocities at sample times, differentiable in the launch time (JAX) and evaluated in NumPy alike."""

from __future__ import annotations

import jax.numpy as jnp


def hermite(track_t, track_p, track_v, t, xp=jnp):
    """UGV position and velocity at time ``t`` from samples ``track_t[M]``,
    ``track_p[M, 2]``, ``track_v[M, 2]`` (cubic Hermite; C1; ``xp`` = jnp or np).
    ``t`` may be an array (``[...]`` -> ``[..., 2]``). Times outside the
    samples extrapolate with the end segments' cubics."""
    k = xp.clip(xp.searchsorted(track_t, t, side="right") - 1, 0, track_t.shape[0] - 2)
    t0, t1 = track_t[k], track_t[k + 1]
    h = (t1 - t0)[..., None]
    s = ((t - t0) / (t1 - t0))[..., None]
    p0, p1, v0, v1 = track_p[k], track_p[k + 1], track_v[k], track_v[k + 1]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    p = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
    d00 = (6 * s**2 - 6 * s) / h
    d10 = 3 * s**2 - 4 * s + 1
    d01 = (-6 * s**2 + 6 * s) / h
    d11 = 3 * s**2 - 2 * s
    v = d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1
    return p, v
