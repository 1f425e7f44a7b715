"""Bryson-Denham: minimum energy with the state constraint ``x <= l`` active on an arc.

    minimize 1/2 integral_0^1 u^2 dt  s.t.  x' = v, v' = u, x <= l,
             (x, v)(0) = (0, 1), (x, v)(1) = (0, -1).

Known optimum for ``l <= 1/6``: ``J* = 4 / (9 l)`` (= 4 for l = 1/9), with the
constraint active on ``[3 l, 1 - 3 l]`` where ``u = 0``; before it
``u = -2/(3 l) (1 - t/(3 l))``, linear, so a first-order hold on a mesh with
nodes at ``3 l`` and ``1 - 3 l`` represents it exactly.

The path constraint is passed as a non-convex constraint (``x - l <= 0``,
linearized with a virtual buffer) to exercise that machinery on a known answer.
"""

from __future__ import annotations

import numpy as np

import ptr
from problems.min_energy_double_integrator import dynamics, foh_energy


def optimal_cost(l: float) -> float:
    """``4 / (9 l)`` for ``l <= 1/6``."""
    if not 0 < l <= 1.0 / 6.0:
        raise ValueError(f"the closed form needs 0 < l <= 1/6, got l = {l}")
    return 4.0 / (9.0 * l)


@ptr.register("bryson_denham")
def make(l: float = 1.0 / 9.0, N: int = 36) -> ptr.Problem:
    """On ``N`` intervals of ``[0, 1]``."""
    T = 1.0

    def guess(c):
        t = np.linspace(0.0, T, N + 1)
        X = np.stack([t * (1 - t), 1 - 2 * t], axis=1)
        return ptr.Guess(X=X, U=np.full((N + 1, 1), -2.0), s=np.full(N, T / N), p=np.zeros(0))

    return ptr.Problem(
        name="bryson_denham",
        nx=2,
        nu=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FIXED,
        final_time=T,
        initial_state=np.array([0.0, 1.0]),
        final_state=np.array([0.0, -1.0]),
        convex_cost=lambda v: 0.5 * foh_energy(v.U, T / N),
        nonconvex_constraints=(
            ptr.NonconvexConstraint(name="x_le_l", fn=lambda x, u, p, c: x[0] - l, scale=l),
        ),
    )
