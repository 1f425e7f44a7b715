"""Linear tangent steering (zoo): the fastest ascent from the Moon's surface to a
low orbit's altitude and speed, over a flat Moon, at constant thrust
acceleration, steered by the pitch angle (Bryson & Ho sec. 2.4).

    x' = v_x,  y' = v_y,  v_x' = a cos(theta),  v_y' = a sin(theta) - g,
    (x, y, v_x, v_y)(0) = 0,  y(t_f) = h,  v_x(t_f) = V,  v_y(t_f) = 0,
    x(t_f) free,  minimize t_f.

SI units (``g = 1.625 m/s^2``, ``a = 3 g``, ``h = 15 km``, ``V = 1.68 km/s``).
Written as a newcomer would: the pitch angle as the input in
``[-pi/2, pi/2]``, the straight climb at constant acceleration as the guess
(pitch 30 degrees, ``t_f = V / a``), a uniform mesh.

Certified optimum: Pontryagin gives the linear tangent law
``tan(theta) = tan(theta_0) - c t`` (``lambda_x = 0`` since ``x`` is free,
``lambda_{v_y}`` linear in time); ``benchmarks/zoo_certify.py`` solves the
three unknowns ``(theta_0, c, t_f)`` from the three end conditions by
shooting with SciPy, and ``problems/zoo.py`` records ``t_f``. The FOH
discretization error of ``t_f`` on ``N = 40`` is below 1e-5 (IPOPT on this
transcription).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import ptr

G_MOON = 1.625


def make_dynamics(accel: float, g: float):
    """The ascent's dynamics at thrust acceleration ``accel`` in gravity ``g``."""

    def dynamics(x, u, p, c):
        """Flat-Moon ascent at constant thrust acceleration."""
        return jnp.array([x[2], x[3], accel * jnp.cos(u[0]), accel * jnp.sin(u[0]) - g])

    return dynamics


@ptr.register("zoo_linear_tangent")
def make(
    accel: float = 3 * G_MOON,
    altitude: float = 15e3,
    speed: float = 1680.0,
    g: float = G_MOON,
    N: int = 40,
) -> ptr.Problem:
    """Climb to ``altitude`` [m] at horizontal ``speed`` [m/s] on ``N`` intervals."""
    t_guess = speed / accel

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)
        X = np.stack([0.5 * speed * t_guess * tau**2, altitude * tau, speed * tau, np.zeros(N + 1)], axis=1)
        U = np.full((N + 1, 1), math.radians(30.0))
        return ptr.Guess(X=X, U=U, s=np.full(N, t_guess / N), p=np.zeros(0))

    return ptr.Problem(
        name="zoo_linear_tangent",
        nx=4,
        nu=1,
        N=N,
        dynamics=make_dynamics(accel, g),
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.1 * t_guess / N, 10.0 * t_guess / N),
        u_bounds=(np.array([-math.pi / 2]), np.array([math.pi / 2])),
        initial_state=np.zeros(4),
        final_state=np.array([np.nan, altitude, speed, 0.0]),
        convex_cost=lambda v: v.tf,
    )
