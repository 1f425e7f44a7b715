"""The Goddard rocket (zoo): the highest climb of a vertical rocket through drag, in
the normalized units of the COPS test set (Dolan, More & Munson, 2004, problem 10).

    h' = v,  v' = (T - D(h, v)) / m - 1 / h^2,  m' = -T / c,
    D = D_c v^2 exp(-h_c (h - 1)),  0 <= T <= T_max,
    (h, v, m)(0) = (1, 0, 1),  m(t_f) = 0.6,  t_f free,  maximize h(t_f),

with ``T_max = 3.5``, ``c = 0.5``, ``D_c = 310``, ``h_c = 500``. The optimal
thrust is full, then singular (it balances drag against weight), then off.
Written as a newcomer would: the cost ``-h(t_f)``, the thrust box as
``u_bounds``, the straight line from the start to a guessed end (1 % higher,
at rest, the propellant spent), half thrust, ``t_f = 0.2`` and a uniform
mesh.

Certified optimum: no closed form. COPS reports ``h(t_f) = 1.01283`` on fine
meshes; ``benchmarks/zoo_certify.py`` solves this very transcription with
CasADi + IPOPT from several starts (the optimum of the mesh used here, which
the zoo compares with) and a 5 times finer mesh (which agrees with COPS).
Because only the climb ``h(t_f) - 1`` is at stake, the zoo measures the
relative error on the climb, not on ``h(t_f)``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import ptr

T_MAX = 3.5
EXHAUST = 0.5
D_C = 310.0
H_C = 500.0
M_FINAL = 0.6


def dynamics(x, u, p, c):
    """Vertical flight with drag falling off exponentially with height."""
    h, v, m = x
    drag = D_C * v**2 * jnp.exp(-H_C * (h - 1.0))
    return jnp.array([v, (u[0] - drag) / m - 1.0 / h**2, -u[0] / EXHAUST])


@ptr.register("zoo_goddard")
def make(t_guess: float = 0.2, N: int = 40) -> ptr.Problem:
    """On ``N`` intervals, the final time free."""

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)
        X = np.stack([1.0 + 0.01 * tau, np.zeros(N + 1), 1.0 - (1.0 - M_FINAL) * tau], axis=1)
        return ptr.Guess(X=X, U=np.full((N + 1, 1), 0.5 * T_MAX), s=np.full(N, t_guess / N), p=np.zeros(0))

    return ptr.Problem(
        name="zoo_goddard",
        nx=3,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.1 * t_guess / N, 10.0 * t_guess / N),
        x_bounds=(np.array([1.0, 0.0, M_FINAL]), np.full(3, np.inf)),
        u_bounds=(np.array([0.0]), np.array([T_MAX])),
        initial_state=np.array([1.0, 0.0, 1.0]),
        final_state=np.array([np.nan, np.nan, M_FINAL]),
        convex_cost=lambda v: -v.X[N, 0],
    )
