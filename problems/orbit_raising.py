"""Maximum-radius orbit transfer in a fixed time (zoo), Bryson & Ho sec. 2.5.

A spacecraft with constant thrust, steered by the thrust angle ``phi`` (from
the local horizontal), goes from a circular orbit to the largest circular
orbit it can reach in ``t_f``. In canonical units (``mu = 1``, initial radius
1):

    r' = u,   u' = v^2 / r - 1 / r^2 + T sin(phi) / m,
    v' = -u v / r + T cos(phi) / m,   m' = -mdot,
    (r, u, v, m)(0) = (1, 0, 1, 1),   u(t_f) = 0,  v(t_f) = 1 / sqrt(r(t_f)),
    maximize r(t_f).

With Bryson & Ho's data (``T = 0.1405``, ``mdot = 0.0749``, ``t_f = 3.32``,
which is 193 days for an Earth-to-Mars transfer) the answer is
``r(t_f) = 1.525`` (Mars' orbit). Written as a newcomer would: the thrust
angle as the input bounded to ``[-pi, pi]``, the circular-orbit condition as
a non-convex equality at the last node, the cost ``-r(t_f)``, and the guess a
spiral (``r`` growing linearly to 1.5 on circular speed, tangential thrust).

Certified optimum: 1.525 is given to 4 digits; ``benchmarks/zoo_certify.py``
solves this very transcription with CasADi + IPOPT from several starts (and
on a mesh 5 times finer, which agrees with Bryson & Ho's 1.525);
``problems/zoo.py`` records the value and compares with it.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import ptr

THRUST = 0.1405
MASS_RATE = 0.0749
T_FINAL = 3.32


def dynamics(x, u, p, c):
    """Planar motion in polar coordinates under a thrust of angle ``phi`` from the local horizontal."""
    r, ur, vt, m = x
    phi = u[0]
    return jnp.array([
        ur,
        vt**2 / r - 1.0 / r**2 + THRUST * jnp.sin(phi) / m,
        -ur * vt / r + THRUST * jnp.cos(phi) / m,
        -MASS_RATE,
    ])


@ptr.register("zoo_orbit_raising")
def make(t_final: float = T_FINAL, N: int = 40) -> ptr.Problem:
    """Bryson & Ho's transfer over ``t_final`` on ``N`` intervals."""

    def guess(c):
        t = np.linspace(0.0, t_final, N + 1)
        r = 1.0 + 0.5 * t / t_final
        X = np.stack([r, np.full(N + 1, 0.5 / t_final), 1.0 / np.sqrt(r), 1.0 - MASS_RATE * t], axis=1)
        return ptr.Guess(X=X, U=np.zeros((N + 1, 1)), s=np.full(N, t_final / N), p=np.zeros(0))

    def circular(x, u, p, c):
        return x[2] - 1.0 / jnp.sqrt(x[0])

    return ptr.Problem(
        name="zoo_orbit_raising",
        nx=4,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FIXED,
        final_time=t_final,
        x_bounds=(np.array([0.5, -np.inf, -np.inf, 0.0]), np.full(4, np.inf)),
        u_bounds=(np.array([-math.pi]), np.array([math.pi])),
        initial_state=np.array([1.0, 0.0, 1.0, 1.0]),
        final_state=np.array([np.nan, 0.0, np.nan, np.nan]),
        convex_cost=lambda v: -v.X[N, 0],
        nonconvex_constraints=(
            ptr.NonconvexConstraint(name="circular", fn=circular, nodes=[-1], kind=ptr.ConstraintKind.EQUALITY),
        ),
    )


def violations(result: ptr.Result, **_: object) -> dict[str, float]:
    """The circular-orbit condition at the end: ``|v - 1 / sqrt(r)|``."""
    r, _, v, _ = result.X[-1]
    return {"circular": float(abs(v - 1.0 / math.sqrt(r)))}
