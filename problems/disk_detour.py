"""Around a disk from an infeasible guess (zoo): a point robot with bounded speed goes
to its goal in minimum time around a circular obstacle that the straight
line crosses.

    p' = u,  |u| <= v_max,  |p - o| >= R  (at the nodes and between them),
    p(0) = a,  p(t_f) = b,  minimize t_f.

Written as a newcomer would after docs/tutorial.md's island: the keep-out
``R^2 - |p - o|^2 <= 0`` as a non-convex constraint scaled by ``R^2`` with
``between_nodes=3``, ``|u| <= v_max`` as a CVXPY constraint, and the plain
straight line at full speed as the guess, which runs right through the disk
(its middle nodes are inside it: the guess is infeasible, not merely
dynamically inconsistent). The disk's center sits a little off the line so
that one side is better.

Certified optimum (:func:`optimal_time`): the shortest path around a disk is
the tangent from ``a``, the arc, and the tangent to ``b``:
``L = sqrt(|a-o|^2 - R^2) + sqrt(|b-o|^2 - R^2) + R (angle(a-o, b-o) -
acos(R/|a-o|) - acos(R/|b-o|))`` on the side the center leans away from, and
``T* = L / v_max``. The nodes of a uniform mesh cut the arc into chords and
the constraint holds at 3 points of each: the discrete optimum is 2.0e-4
above ``T*`` on ``N = 40`` (``benchmarks/zoo_certify.py``: IPOPT on this
transcription); the zoo compares with the discrete one.
"""

from __future__ import annotations

import math

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr


def optimal_time(a, b, center, radius: float, v_max: float = 1.0) -> float:
    """Shortest time from ``a`` to ``b`` around the disk (the straight line when it misses the disk)."""
    a, b, o = (np.asarray(z, float) for z in (a, b, center))
    d = b - a
    t = float(np.clip((o - a) @ d / (d @ d), 0.0, 1.0))
    if np.linalg.norm(a + t * d - o) >= radius:
        return float(np.linalg.norm(d)) / v_max
    da, db = np.linalg.norm(a - o), np.linalg.norm(b - o)
    cos_aob = float((a - o) @ (b - o) / (da * db))
    wrap = math.acos(max(-1.0, min(1.0, cos_aob))) - math.acos(radius / da) - math.acos(radius / db)
    return (math.sqrt(da**2 - radius**2) + math.sqrt(db**2 - radius**2) + radius * wrap) / v_max


def dynamics(x, u, p, c):
    """``p' = u``."""
    return u


@ptr.register("zoo_disk_detour")
def make(
    a: tuple[float, float] = (0.0, 0.0),
    b: tuple[float, float] = (10.0, 0.0),
    center: tuple[float, float] = (5.0, 0.3),
    radius: float = 2.0,
    v_max: float = 1.0,
    N: int = 40,
) -> ptr.Problem:
    """From ``a`` to ``b`` around the disk ``(center, radius)`` on ``N`` intervals."""
    a0, b0, o = (np.asarray(z, float) for z in (a, b, center))
    t_straight = float(np.linalg.norm(b0 - a0)) / v_max

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)[:, None]
        U = np.tile((b0 - a0) / t_straight, (N + 1, 1))
        return ptr.Guess(X=a0 + (b0 - a0) * tau, U=U, s=np.full(N, t_straight / N), p=np.zeros(0))

    def keep_out(x, u, p, c):
        return radius**2 - jnp.sum((x - o) ** 2)

    return ptr.Problem(
        name="zoo_disk_detour",
        nx=2,
        nu=2,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.5 * t_straight / N, 5.0 * t_straight / N),
        u_bounds=(np.full(2, -v_max), np.full(2, v_max)),
        initial_state=a0,
        final_state=b0,
        convex_cost=lambda v: v.tf,
        convex_constraints=lambda v: [cp.norm(v.U, 2, axis=1) <= v_max],
        nonconvex_constraints=(
            ptr.NonconvexConstraint(name="disk", fn=keep_out, scale=radius**2, between_nodes=3),
        ),
    )


def violations(result: ptr.Result, center=(5.0, 0.3), radius: float = 2.0, v_max: float = 1.0,
               **_: object) -> dict[str, float]:
    """The speed bound, and the keep-out on the exact path (``p`` is quadratic in time on
    every interval under a first-order-hold ``u``) at 3 points per interval, relative to ``R``."""
    o = np.asarray(center, float)
    X, U, s = result.X, result.U, result.s
    worst = float(np.max(radius - np.linalg.norm(X - o, axis=1)))
    for tau in (0.25, 0.5, 0.75):
        P = X[:-1] + s[:, None] * (U[:-1] * tau + (U[1:] - U[:-1]) * tau**2 / 2)
        worst = max(worst, float(np.max(radius - np.linalg.norm(P - o, axis=1))))
    return {"speed": float(np.max(np.linalg.norm(U, axis=1)) - v_max) / v_max, "disk": worst / radius}
