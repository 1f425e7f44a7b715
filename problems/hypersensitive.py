"""The hypersensitive problem (zoo), Rao & Mease (2000).

    x' = -x^3 + u,  x(0) = 1,  x(t_f) = 1.5,  minimize 1/2 integral_0^t_f (x^2 + u^2) dt,

with ``t_f`` fixed (10 here; Rao & Mease go to 10^4, where the middle of the
horizon is a long stretch at ``x = u = 0`` between two boundary layers).
Written as a newcomer would: the state part of the cost by the trapezoidal
rule over the nodes, the input part exactly for the first-order hold, the
straight line and zero input as the guess, a uniform mesh.

Certified optimum: no closed form. The first-order conditions
(``u = -lambda``, ``x' = -x^3 - lambda``, ``lambda' = -x + 3 x^2 lambda``)
are a two-point boundary-value problem that ``benchmarks/zoo_certify.py``
solves with ``scipy.integrate.solve_bvp`` to 1e-10 (the continuous optimum);
CasADi + IPOPT on this very transcription gives the optimum of the mesh
used here, which the zoo compares with. ``problems/zoo.py`` records both:
on ``N = 40`` the discrete optimum is 1.4 % above the continuous one (the
trapezoidal sum over the steep final layer), so this case is certified on
its own discretization.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

import ptr


def dynamics(x, u, p, c):
    """``x' = -x^3 + u``."""
    return -x**3 + u


@ptr.register("zoo_hypersensitive")
def make(t_final: float = 10.0, x0: float = 1.0, xf: float = 1.5, N: int = 40) -> ptr.Problem:
    """On ``N`` intervals of ``[0, t_final]``."""
    dt = t_final / N
    trapezoid = np.sqrt(np.r_[0.5, np.ones(N - 1), 0.5])

    def guess(c):
        X = np.linspace(x0, xf, N + 1)[:, None]
        return ptr.Guess(X=X, U=np.zeros((N + 1, 1)), s=np.full(N, dt), p=np.zeros(0))

    def cost(v):
        u0, u1 = v.U[:-1, 0], v.U[1:, 0]
        input_part = dt / 6.0 * (cp.sum_squares(u0) + cp.sum_squares(u1) + cp.sum_squares(u0 + u1))
        state_part = dt * cp.sum_squares(cp.multiply(trapezoid, v.X[:, 0]))
        return 0.5 * (state_part + input_part)

    return ptr.Problem(
        name="zoo_hypersensitive",
        nx=1,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FIXED,
        final_time=t_final,
        initial_state=np.array([x0]),
        final_state=np.array([xf]),
        convex_cost=cost,
    )
