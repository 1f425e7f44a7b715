"""Brachistochrone variants (zoo): the fastest frictionless slide from rest, with the
end point barely lower than the start (the cycloid dips far below it), far
away, or free on a vertical line.

State ``(x, y, v)`` with ``y`` up, input the path angle ``theta`` from the
downward vertical (as ``problems/brachistochrone.py``, the file a newcomer
copies):

    x' = v sin(theta),  y' = -v cos(theta),  v' = g cos(theta),   minimize t_f.

Guess: the straight line to the end point, the speed growing linearly to its
energy value, the straight line's angle, and the straight incline's time
``L sqrt(2 / (g h))`` (what a newcomer can compute); for the free end point
the incline at 45 degrees.

Certified optima (:func:`optimal_time`), the cycloid ``x = r (phi - sin phi)``,
``y = -r (1 - cos phi)``:

* fixed end ``(dx, -dy)``: solve ``(phi - sin phi) / (1 - cos phi) = dx / dy``,
  ``r = dy / (1 - cos phi)``, ``T* = phi sqrt(r / g)``; for ``dx / dy > pi / 2``
  the end angle ``phi`` exceeds ``pi`` and the path dips below the end point;
* end free on the line ``x = x1``: transversality makes the path horizontal
  there, ``phi = pi``, so ``r = x1 / pi`` and ``T* = pi sqrt(r / g) = sqrt(pi x1 / g)``.

Discretization: along the cycloid the path angle grows linearly in time, so
a first-order hold on a uniform mesh represents the optimal input exactly;
IPOPT on this very transcription (``benchmarks/zoo_certify.py``) reaches the
closed form to 1e-12 on ``N = 40``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from scipy.optimize import brentq

import ptr

G = 9.81


def optimal_time(end: tuple[float, float | None], g: float = G) -> float:
    """Minimum time from rest at the origin to ``end = (x1, y1)`` (``y1 < 0``), or to the line
    ``x = x1`` when ``y1`` is None."""
    x1, y1 = end
    if y1 is None:
        return math.sqrt(math.pi * x1 / g)
    dx, dy = float(x1), -float(y1)
    if dx <= 0 or dy <= 0:
        raise ValueError(f"the end point must be to the right of and below the start, got {end}")
    phi = brentq(lambda f: (f - math.sin(f)) / (1 - math.cos(f)) - dx / dy, 1e-4, 2 * math.pi - 1e-6)
    r = dy / (1 - math.cos(phi))
    return phi * math.sqrt(r / g)


def dynamics(x, u, p, c):
    """``(x, y, v)' = (v sin(theta), -v cos(theta), g cos(theta))``."""
    theta = u[0]
    return jnp.array([x[2] * jnp.sin(theta), -x[2] * jnp.cos(theta), G * jnp.cos(theta)])


@ptr.register("zoo_brachistochrone")
def make(end: tuple[float, float | None] = (10.0, -1.0), N: int = 40) -> ptr.Problem:
    """Slide from rest at the origin to ``end = (x1, y1)``, or to the vertical line ``x = x1`` if
    ``y1`` is None, on ``N`` intervals."""
    x1, y1 = end
    free_end = y1 is None
    y_aim = -x1 if free_end else y1  # the guess's end point: 45 degrees down if the end is free
    length = math.hypot(x1, y_aim)
    t_incline = length * math.sqrt(2.0 / (G * -y_aim))

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)
        v = math.sqrt(2 * G * -y_aim) * tau
        X = np.stack([x1 * tau, y_aim * tau, v], axis=1)
        U = np.full((N + 1, 1), math.atan2(x1, -y_aim))
        return ptr.Guess(X=X, U=U, s=np.full(N, t_incline / N), p=np.zeros(0))

    return ptr.Problem(
        name="zoo_brachistochrone",
        nx=3,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.1 * t_incline / N, 5.0 * t_incline / N),
        x_bounds=(np.array([-np.inf, -np.inf, 0.0]), np.full(3, np.inf)),
        u_bounds=(np.array([0.0]), np.array([math.pi])),
        initial_state=np.zeros(3),
        final_state=np.array([x1, np.nan if free_end else y1, np.nan]),
        convex_cost=lambda v: v.tf,
    )
