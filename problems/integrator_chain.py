"""Minimum-time chains of integrators (zoo): a double or triple integrator
driven to rest at the origin with a bounded input, optionally with a speed limit.

    order 2:  x' = v, v' = u
    order 3:  x' = v, v' = a, a' = u          |u| <= u_max,  minimize t_f

Written as a newcomer would: a straight-line guess to the origin at zero input,
a time guess from a back-of-the-envelope estimate (no knowledge of the
optimum), a uniform mesh (``FREE_SHARED``, as in docs/tutorial.md) unless told
otherwise, the box on ``u`` as ``u_bounds``.

Certified optima (:func:`optimal_time`):

* order 2, no speed limit: the bang-bang switching-curve closed form
  ``T* = v0 + 2 sqrt(x0 + v0^2/2)`` (for ``x0 + v0|v0|/2 > 0``, mirrored
  otherwise), with ``u_max = 1``;
* order 2 with ``|v| <= v_max``, rest to rest over ``d``: accelerate, cruise,
  brake, ``T* = d / v_max + v_max / u_max`` (when ``d >= v_max^2 / u_max``);
* order 3, rest to rest over ``d``: ``+1, -1, +1`` over quarters, halves,
  quarters, ``d = T^3 / 32``, ``T* = (32 d)^(1/3)``;
* any other start (order 3 here): bang-bang with two switches (Feldbaum); the
  three arc durations are solved from the end condition by root finding in
  ``benchmarks/zoo_certify.py`` and recorded in ``problems/zoo.py``.

Discretization: the optimal input jumps at switch times that a uniform mesh
does not hit, so on the shared (uniform) mesh the discrete optimum lies above
``T*``: by 0.02 - 0.11 % on ``N = 40`` for the zoo's starts. The zoo compares
with the discrete optimum, which ``benchmarks/zoo_certify.py`` certifies by
bisection on ``T`` over linear programs on the exact discretization (RK4 is
exact here: the state is a polynomial of degree at most 4 under a linear
input). With ``time_mode=FREE_PER_INTERVAL`` the durations may shrink to 0,
zero-length intervals can hold the switches, and the discrete optimum is
``T*`` itself.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import ptr


def optimal_time(start: tuple[float, ...], u_max: float = 1.0, v_max: float | None = None) -> float:
    """Closed-form minimum time to rest at the origin, where one is known (see the module docstring)."""
    start = tuple(float(s) for s in start)
    if len(start) == 2 and v_max is None:
        x0, v0 = start[0] / u_max, start[1] / u_max  # time-scale to u_max = 1
        sigma = x0 + 0.5 * v0 * abs(v0)
        if sigma > 0:
            return v0 + 2.0 * math.sqrt(x0 + 0.5 * v0**2)
        if sigma < 0:
            return -v0 + 2.0 * math.sqrt(-x0 + 0.5 * v0**2)
        return abs(v0)
    if len(start) == 2 and start[1] == 0.0:
        d = abs(start[0])
        if d < v_max**2 / u_max:
            raise ValueError(f"the speed limit {v_max} is not reached over {d}: use v_max=None")
        return d / v_max + v_max / u_max
    if len(start) == 3 and start[1] == 0.0 and start[2] == 0.0 and v_max is None:
        return (32.0 * abs(start[0]) / u_max) ** (1.0 / 3.0)
    raise ValueError(f"no closed form for the start {start} (order {len(start)}, v_max {v_max})")


def time_estimate(start: tuple[float, ...], u_max: float, v_max: float | None) -> float:
    """What a newcomer would guess: the rest-to-rest time over the distance, plus the time to shed the speed."""
    d = abs(start[0])
    if len(start) == 2:
        t = 2.0 * math.sqrt(d / u_max) + abs(start[1]) / u_max
        return t if v_max is None else max(t, d / v_max)
    return 2.0 * (d / u_max) ** (1.0 / 3.0) + sum(abs(s) for s in start[1:])


def dynamics(x, u, p, c):
    """The chain: each state is the rate of the one before it, the input drives the last."""
    return jnp.concatenate([x[1:], u])


@ptr.register("zoo_integrator_chain")
def make(
    start: tuple[float, ...] = (1.0, 0.0),
    u_max: float = 1.0,
    v_max: float | None = None,
    N: int = 40,
    time_mode: ptr.TimeMode = ptr.TimeMode.FREE_SHARED,
) -> ptr.Problem:
    """Minimum time from ``start`` (``(x, v)`` or ``(x, v, a)``) to rest at the origin, ``|u| <= u_max``,
    and ``|v| <= v_max`` if given, on ``N`` intervals."""
    x0 = np.asarray(start, float)
    nx = x0.size
    if nx not in (2, 3):
        raise ValueError(f"start must be (x, v) or (x, v, a), got {start!r}")
    t_guess = time_estimate(tuple(x0), u_max, v_max)

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)[:, None]
        return ptr.Guess(X=x0 * (1 - tau), U=np.zeros((N + 1, 1)), s=np.full(N, t_guess / N), p=np.zeros(0))

    x_bounds = None
    if v_max is not None:
        lo = np.full(nx, -np.inf)
        hi = np.full(nx, np.inf)
        lo[1], hi[1] = -v_max, v_max
        x_bounds = (lo, hi)
    return ptr.Problem(
        name="zoo_integrator_chain",
        nx=nx,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=time_mode,
        s_bounds=(0.0 if time_mode is ptr.TimeMode.FREE_PER_INTERVAL else 0.1 * t_guess / N, 10.0 * t_guess / N),
        x_bounds=x_bounds,
        u_bounds=(np.array([-u_max]), np.array([u_max])),
        initial_state=x0,
        final_state=np.zeros(nx),
        convex_cost=lambda v: v.tf,
    )

