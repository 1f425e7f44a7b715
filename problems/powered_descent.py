"""3-DoF powered descent (zoo): a lander on Mars brings itself to rest at the pad
with the least fuel, its thrust between a lower and an upper bound.

State ``(r [m], v [m/s], m [kg])`` (``r = (x, y, z)``, ``z`` up), input the
thrust vector ``T`` [N]:

    r' = v,  v' = T / m + g,  m' = -|T| / (I_sp g_0),
    T_min <= |T| <= T_max,  |(x, y)| <= z / tan(gamma_gs) (glide slope),
    minimize  m(0) - m(t_f)  (fuel),  t_f free in [t_lo, t_hi].

The numbers are Acikmese & Ploen's (2007) Mars lander: 1905 kg wet, 1505 kg
dry, six 3.1 kN engines canted 27 degrees used between 30 % and 80 %, Isp
225 s. Written as a newcomer would, in SI units: ``|T| <= T_max`` as a CVXPY
constraint on the physical thrust, ``|T| >= T_min`` as a non-convex
constraint (scaled by ``T_min`` as the tutorial scales by ``r^2``), a box
``[-T_max, T_max]`` on each thrust component for the scaling, the straight
line to the pad at constant velocity and hover thrust as the guess, a time
guess in the middle of the allowed range, a uniform mesh.

Certified optimum: no closed form. ``benchmarks/zoo_certify.py`` solves this
very transcription with CasADi + IPOPT from several starts (the optimum of
the mesh used here, 182.43 kg at ``t_f = 38.6 s``, which the zoo compares
with) and on 200 intervals (182.42 kg: the continuous value), and cross-checks
by lossless convexification (Acikmese & Ploen: ``z = ln m``, ``u = T / m``,
``|u| <= sigma``, the lower bound ``sigma >= T_min e^{-z}`` as an exponential
cone, the upper bound linearized about the converging ``z``; a convex problem
at that ``t_f``, another discretization): 182.43 kg on 100 steps, 182.48 kg
on 200, lossless to 1e-4.
"""

from __future__ import annotations

import math

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr

GRAVITY = np.array([0.0, 0.0, -3.7114])  # m/s^2
G0 = 9.80665
ISP = 225.0  # s
M_WET, M_DRY = 1905.0, 1505.0  # kg
T_ENGINES = 6 * 3100.0 * math.cos(math.radians(27.0))  # N, the six canted engines at full throttle
T_MIN, T_MAX = 0.3 * T_ENGINES, 0.8 * T_ENGINES
ALPHA = 1.0 / (ISP * G0)  # kg/s per N
GLIDE_SLOPE = math.radians(4.0)


def dynamics(x, u, p, c):
    """``(r, v, m)' = (v, T / m + g, -|T| / (Isp g0))``."""
    v, m = x[3:6], x[6]
    thrust = jnp.sqrt(jnp.sum(u**2))
    return jnp.concatenate([v, u / m + GRAVITY, -ALPHA * thrust[None]])


@ptr.register("zoo_powered_descent")
def make(
    r0: tuple[float, float, float] = (2000.0, 500.0, 1500.0),
    v0: tuple[float, float, float] = (-60.0, 10.0, -50.0),
    t_range: tuple[float, float] = (20.0, 100.0),
    N: int = 40,
) -> ptr.Problem:
    """Land from ``r0`` [m] at ``v0`` [m/s] with ``t_f`` in ``t_range`` [s], on ``N`` intervals."""
    r0a, v0a = np.asarray(r0, float), np.asarray(v0, float)
    t_lo, t_hi = t_range
    t_guess = 0.5 * (t_lo + t_hi)
    start = np.concatenate([r0a, v0a, [M_WET]])

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)[:, None]
        r = r0a * (1 - tau)
        v = np.tile(-r0a / t_guess, (N + 1, 1))
        hover = M_WET * -GRAVITY[2]
        m = M_WET - ALPHA * hover * t_guess * tau
        U = np.tile([0.0, 0.0, hover], (N + 1, 1))
        return ptr.Guess(X=np.hstack([r, v, m]), U=U, s=np.full(N, t_guess / N), p=np.zeros(0))

    def constraints(v):
        return [
            cp.norm(v.U, 2, axis=1) <= T_MAX,
            cp.norm(v.X[:, 0:2], 2, axis=1) <= v.X[:, 2] / math.tan(GLIDE_SLOPE),
        ]

    def thrust_floor(x, u, p, c):
        return T_MIN - jnp.sqrt(jnp.sum(u**2))

    return ptr.Problem(
        name="zoo_powered_descent",
        nx=7,
        nu=3,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(t_lo / N, t_hi / N),
        x_bounds=(np.array([-np.inf, -np.inf, 0.0, -np.inf, -np.inf, -np.inf, M_DRY]), np.full(7, np.inf)),
        u_bounds=(np.full(3, -T_MAX), np.full(3, T_MAX)),
        initial_state=start,
        final_state=np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, np.nan]),
        convex_cost=lambda v: M_WET - v.X[N, 6],
        convex_constraints=constraints,
        nonconvex_constraints=(ptr.NonconvexConstraint(name="thrust_floor", fn=thrust_floor, scale=T_MIN),),
    )


def violations(result: ptr.Result, **_: object) -> dict[str, float]:
    """The thrust bounds and the glide slope at the nodes, relative (0 or less: satisfied)."""
    thrust = np.linalg.norm(result.U, axis=1)
    X = result.X
    cone = np.linalg.norm(X[:, 0:2], axis=1) - X[:, 2] / math.tan(GLIDE_SLOPE)
    return {
        "thrust_max": float(np.max(thrust - T_MAX) / T_MAX),
        "thrust_min": float(np.max(T_MIN - thrust) / T_MIN),
        "glide_slope": float(np.max(cone) / np.max(np.abs(X[:, 2]))),
    }
