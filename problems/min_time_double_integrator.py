"""Minimum-time double integrator to the origin with ``|u| <= 1``.

    minimize tf  s.t.  x' = v, v' = u, |u| <= 1, (x, v)(0) = (x0, v0), (x, v)(tf) = 0.

Known optimum (bang-bang with one switch): from ``(x0, v0)`` with
``x0 + v0 |v0| / 2 > 0`` the control is ``-1`` then ``+1`` and
``T* = v0 + 2 sqrt(x0 + v0^2 / 2)``: 2 from (1, 0), 1 + sqrt(6) = 3.449490 from (1, 1).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import ptr


def optimal_time(x0: float, v0: float) -> float:
    """Closed-form minimum time to the origin (unit control bound)."""
    sigma = x0 + 0.5 * v0 * abs(v0)
    if sigma > 0:
        return v0 + 2.0 * math.sqrt(x0 + 0.5 * v0**2)
    if sigma < 0:
        return -v0 + 2.0 * math.sqrt(-x0 + 0.5 * v0**2)
    return abs(v0)


def dynamics(x, u, p, c):
    """``(x, v)' = (v, u)``."""
    return jnp.array([x[1], u[0]])


@ptr.register("min_time_double_integrator")
def make(
    x0: float = 1.0,
    v0: float = 0.0,
    N: int = 50,
    time_mode: ptr.TimeMode = ptr.TimeMode.FREE_SHARED,
) -> ptr.Problem:
    """The problem from ``(x0, v0)`` on ``N`` intervals."""
    t_guess = 1.5 * optimal_time(x0, v0) + 0.5
    # A uniform mesh cannot shrink to nothing; an adaptive one must be able to
    # make the interval that holds the switch very short.
    s_min = 0.2 * t_guess / N if time_mode is ptr.TimeMode.FREE_SHARED else 1e-3 * t_guess / N

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)
        X = np.stack([x0 * (1 - tau), v0 * (1 - tau)], axis=1)
        return ptr.Guess(X=X, U=np.zeros((N + 1, 1)), s=np.full(N, t_guess / N), p=np.zeros(0))

    return ptr.Problem(
        name="min_time_double_integrator",
        nx=2,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=time_mode,
        s_bounds=(s_min, 4.0 * t_guess / N),
        u_bounds=(np.array([-1.0]), np.array([1.0])),
        initial_state=np.array([x0, v0]),
        final_state=np.zeros(2),
        convex_cost=lambda v: v.tf,
    )
