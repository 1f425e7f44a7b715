"""Brachistochrone: fastest frictionless slide from (0, 10) to (10, 5) from rest.

State ``(x, y, v)``, input the path angle ``theta`` from the downward vertical:

    x' = v sin(theta),  y' = -v cos(theta),  v' = g cos(theta).

Known optimum (the cycloid through both points): T* = 1.801603 s for
g = 9.80665; :func:`optimal_time` computes it for any end point.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from scipy.optimize import brentq

import ptr

G = 9.80665


def optimal_time(dx: float, dy: float, g: float = G) -> float:
    """Descent time along the cycloid from rest over ``dx`` across and ``dy`` down.

    The cycloid ``x = r (phi - sin phi)``, ``y = r (1 - cos phi)``: solve
    ``(phi - sin phi) / (1 - cos phi) = dx / dy`` for ``phi``, then
    ``T = phi sqrt(r / g)``.
    """
    phi = brentq(lambda f: (f - math.sin(f)) / (1 - math.cos(f)) - dx / dy, 1e-3, 2 * math.pi - 1e-3)
    r = dy / (1 - math.cos(phi))
    return phi * math.sqrt(r / g)


def dynamics(x, u, p, c):
    """``(x, y, v)' = (v sin(theta), -v cos(theta), g cos(theta))``."""
    theta = u[0]
    return jnp.array([x[2] * jnp.sin(theta), -x[2] * jnp.cos(theta), G * jnp.cos(theta)])


@ptr.register("brachistochrone")
def make(
    start: tuple[float, float] = (0.0, 10.0),
    end: tuple[float, float] = (10.0, 5.0),
    N: int = 30,
    time_mode: ptr.TimeMode = ptr.TimeMode.FREE_SHARED,
) -> ptr.Problem:
    """Slide from ``start`` to ``end`` (``end`` lower) on ``N`` intervals."""
    x0, y0 = start
    x1, y1 = end
    t_guess = 2.0

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)
        v = np.sqrt(2 * G * (y0 - y1)) * tau
        X = np.stack([x0 + (x1 - x0) * tau, y0 + (y1 - y0) * tau, v], axis=1)
        U = np.full((N + 1, 1), math.atan2(x1 - x0, y0 - y1))
        return ptr.Guess(X=X, U=U, s=np.full(N, t_guess / N), p=np.zeros(0))

    return ptr.Problem(
        name="brachistochrone",
        nx=3,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=time_mode,
        s_bounds=(0.1 * t_guess / N, 5.0 * t_guess / N),
        x_bounds=(np.array([-np.inf, -np.inf, 0.0]), np.array([np.inf, np.inf, np.inf])),
        u_bounds=(np.array([0.0]), np.array([math.pi])),
        initial_state=np.array([x0, y0, 0.0]),
        final_state=np.array([x1, y1, np.nan]),
        convex_cost=lambda v: v.tf,
    )
