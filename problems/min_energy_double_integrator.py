"""Minimum-energy rest-to-rest double integrator over distance ``d`` in time ``T``.

    minimize integral_0^T u^2 dt  s.t.  x' = v, v' = u, (x, v)(0) = (0, 0), (x, v)(T) = (d, 0).

Known optimum: ``u*(t) = 6 d / T^2 - 12 d t / T^3`` (linear in t, so a
first-order hold represents it exactly) and ``J* = 12 d^2 / T^3``.
With first-order-hold inputs the integral of ``u^2`` over interval ``k`` is
``s_k / 3 (u_k^2 + u_k u_{k+1} + u_{k+1}^2)``, a convex quadratic: the cost is
passed to the subproblem as such.
"""

from __future__ import annotations

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr


def optimal_cost(d: float, T: float) -> float:
    """``12 d^2 / T^3``."""
    return 12.0 * d**2 / T**3


def dynamics(x, u, p, c):
    """``(x, v)' = (v, u)``."""
    return jnp.array([x[1], u[0]])


def foh_energy(U: cp.Expression, dt: float) -> cp.Expression:
    """Integral of ``u^2`` for first-order-hold ``U[N+1, 1]`` on a uniform mesh of step ``dt``."""
    u0, u1 = U[:-1, 0], U[1:, 0]
    return dt / 6.0 * (cp.sum_squares(u0) + cp.sum_squares(u1) + cp.sum_squares(u0 + u1))


@ptr.register("min_energy_double_integrator")
def make(d: float = 1.0, T: float = 1.0, N: int = 20) -> ptr.Problem:
    """Move ``d`` in time ``T`` on ``N`` intervals."""

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)
        X = np.stack([d * tau, np.full(N + 1, d / T)], axis=1)
        return ptr.Guess(X=X, U=np.zeros((N + 1, 1)), s=np.full(N, T / N), p=np.zeros(0))

    return ptr.Problem(
        name="min_energy_double_integrator",
        nx=2,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FIXED,
        final_time=T,
        initial_state=np.array([0.0, 0.0]),
        final_state=np.array([d, 0.0]),
        convex_cost=lambda v: foh_energy(v.U, T / N),
    )
