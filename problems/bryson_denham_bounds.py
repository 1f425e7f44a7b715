"""Bryson-Denham at several bounds ``l`` (zoo), the state constraint written as a bound.

    minimize 1/2 integral_0^1 u^2 dt  s.t.  x' = v, v' = u, x <= l,
             (x, v)(0) = (0, 1), (x, v)(1) = (0, -1).

A newcomer writes ``x <= l`` as ``x_bounds`` (it is a box on the state), the
cost as the exact integral of the squared first-order-hold input (as
``problems/min_energy_double_integrator.py`` does), a uniform mesh of
``N = 40`` whatever ``l`` is, and the unconstrained parabola as the guess.

Certified optima (:func:`optimal_cost`, Bryson & Ho sec. 3.11):

* ``l >= 1/4``: the constraint is inactive, ``u = -2``, ``J* = 2``;
* ``1/6 <= l <= 1/4``: it touches at ``t = 1/2`` only; on ``[0, 1/2]`` the
  path is the cubic through ``(0, 1)`` and ``(l, 0)`` (position, speed):
  ``x = t + a t^2 + b t^3`` with ``b = 4 - 16 l``, ``a = 12 l - 4``, so
  ``J* = 2 int_0^{1/2} (2 a + 6 b t)^2 / 2 dt``;
* ``l <= 1/6``: a boundary arc on ``[3 l, 1 - 3 l]``, ``J* = 4 / (9 l)``.

Discretization: the bound holds at the nodes only, and the junction times
``3 l`` are nodes of the uniform mesh only when ``40 * 3 l`` is an integer, so
the discrete optimum differs from ``J*``; it is a convex QP here (the
dynamics are linear and RK4 integrates them exactly), and
``benchmarks/zoo_certify.py`` computes it independently with CVXPY on the
exact discretization. ``problems/zoo.py`` records both; the gap is below
0.05 % for every ``l`` in the zoo.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import ptr
from problems.min_energy_double_integrator import foh_energy


def optimal_cost(l: float) -> float:
    """The continuous optimum ``J*(l)`` (see the module docstring)."""
    if l <= 0:
        raise ValueError(f"the bound must be positive, got l = {l}")
    if l >= 0.25:
        return 2.0
    if l >= 1.0 / 6.0:
        a, b, h = 12.0 * l - 4.0, 4.0 - 16.0 * l, 0.5
        alpha, beta = 2.0 * a, 6.0 * b
        return alpha**2 * h + alpha * beta * h**2 + beta**2 * h**3 / 3.0  # 2 * int_0^h (alpha + beta t)^2 / 2
    return 4.0 / (9.0 * l)


def dynamics(x, u, p, c):
    """``(x, v)' = (v, u)``."""
    return jnp.array([x[1], u[0]])


@ptr.register("zoo_bryson_denham")
def make(l: float = 1.0 / 9.0, N: int = 40) -> ptr.Problem:
    """Bryson-Denham with ``x <= l`` on ``N`` intervals of ``[0, 1]``."""
    T = 1.0

    def guess(c):
        t = np.linspace(0.0, T, N + 1)
        X = np.stack([t * (1 - t), 1 - 2 * t], axis=1)
        return ptr.Guess(X=X, U=np.full((N + 1, 1), -2.0), s=np.full(N, T / N), p=np.zeros(0))

    return ptr.Problem(
        name="zoo_bryson_denham",
        nx=2,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FIXED,
        final_time=T,
        x_bounds=(np.array([-np.inf, -np.inf]), np.array([l, np.inf])),
        initial_state=np.array([0.0, 1.0]),
        final_state=np.array([0.0, -1.0]),
        convex_cost=lambda v: 0.5 * foh_energy(v.U, T / N),
    )
