"""Minimum-time unicycle to a goal around two circular obstacles.

State ``(px, py, theta)``, input ``(v, omega)`` with ``0 <= v <= v_max`` and
``|omega| <= omega_max``:  ``px' = v cos(theta)``, ``py' = v sin(theta)``,
``theta' = omega``. Keep-out ``||p - c_i|| >= r_i`` is non-convex and is
linearized each iteration. There is no closed form; a solution is right when it
converges with every node outside both obstacles and the re-integrated path
matches the nodes. The final time is bounded below by the straight-line time
``|goal - start| / v_max``.
"""

from __future__ import annotations

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr

OBSTACLES = (((3.0, 0.4), 1.0), ((7.0, -0.6), 1.0))
OMEGA_WEIGHT = 3e-2


def dynamics(x, u, p, c):
    """Unicycle kinematics."""
    return jnp.array([u[0] * jnp.cos(x[2]), u[0] * jnp.sin(x[2]), u[1]])


def keep_out(center: tuple[float, float], radius: float):
    """``r^2 - ||p - c||^2 <= 0`` (divided by r^2 through the constraint scale)."""
    cx, cy = center

    def fn(x, u, p, c):
        return radius**2 - (x[0] - cx) ** 2 - (x[1] - cy) ** 2

    return fn


@ptr.register("unicycle_obstacles")
def make(
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    goal: tuple[float, float, float] = (10.0, 0.0, 0.0),
    N: int = 40,
    v_max: float = 1.0,
    omega_max: float = 1.0,
    obstacles: tuple = OBSTACLES,
) -> ptr.Problem:
    """From ``start`` to ``goal`` ((px, py, theta)) on ``N`` intervals."""
    start_a, goal_a = np.asarray(start, float), np.asarray(goal, float)
    straight = float(np.linalg.norm(goal_a[:2] - start_a[:2])) / v_max
    t_guess = 1.3 * straight

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)
        X = start_a + (goal_a - start_a) * tau[:, None]
        # Bend the straight line away from the obstacles' side so that the
        # linearized keep-outs are consistent from the first iteration.
        X[:, 1] += -1.8 * np.sin(np.pi * tau)
        U = np.stack([np.full(N + 1, v_max * 0.9), np.zeros(N + 1)], axis=1)
        return ptr.Guess(X=X, U=U, s=np.full(N, t_guess / N), p=np.zeros(0))

    return ptr.Problem(
        name="unicycle_obstacles",
        nx=3,
        nu=2,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(straight / N, 3.0 * t_guess / N),
        u_bounds=(np.array([0.0, -omega_max]), np.array([v_max, omega_max])),
        initial_state=start_a,
        final_state=goal_a,
        # Minimum time, plus a small turn-rate regularization: on the straight
        # stretches the time is insensitive to omega, and without it the input
        # chatters along that flat direction and the iterates never settle.
        convex_cost=lambda v: v.tf + OMEGA_WEIGHT * cp.sum_squares(v.U[:, 1]) / (N + 1),
        nonconvex_constraints=tuple(
            ptr.NonconvexConstraint(name=f"obstacle_{i}", fn=keep_out(c, r), scale=r**2)
            for i, (c, r) in enumerate(obstacles)
        ),
    )
