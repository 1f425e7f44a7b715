"""Constraints imposed between the nodes (``NonconvexConstraint.between_nodes``)."""

from __future__ import annotations

from dataclasses import replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ptr
from problems import unicycle_obstacles as uo


def _dense_clearance(problem: ptr.Problem, result: ptr.Result) -> float:
    """Smallest distance to an obstacle's edge along the SciPy-integrated path."""
    f = jax.jit(lambda x, u: problem.dynamics(x, u, np.zeros(0), {}))
    points = []
    for k in range(problem.N):
        t0, t1 = result.t[k], result.t[k + 1]

        def rhs(t, x, k=k, t0=t0, t1=t1):
            return np.asarray(f(x, result.U[k] + (t - t0) / (t1 - t0) * (result.U[k + 1] - result.U[k])))

        sol = solve_ivp(rhs, (t0, t1), result.X[k], t_eval=np.linspace(t0, t1, 60), rtol=1e-10, atol=1e-10)
        points.append(sol.y[:2].T)
    p = np.vstack(points)
    return min(float(np.min(np.hypot(p[:, 0] - c[0], p[:, 1] - c[1]) - r)) for c, r in uo.OBSTACLES)


def _solve(between: int) -> tuple[ptr.Problem, ptr.Result]:
    problem = uo.make(N=12)  # long intervals: chords between nodes cut corners
    cons = tuple(replace(c, between_nodes=between) for c in problem.nonconvex_constraints)
    problem = replace(problem, nonconvex_constraints=cons)
    return problem, ptr.Solver(problem, ptr.Settings(verbose=False, max_iterations=200)).solve()


def test_between_node_points_keep_the_whole_path_out() -> None:
    problem, node_only = _solve(0)
    assert node_only.converged
    assert _dense_clearance(problem, node_only) < -0.02  # node-only: the path cuts into an obstacle
    problem, between = _solve(4)
    assert between.converged
    # With 4 points inside every interval only a sliver between them is left.
    assert _dense_clearance(problem, between) > -2e-3
    assert between.violation <= 1e-6


def test_constraint_imposed_nowhere_is_refused() -> None:
    with pytest.raises(ValueError, match="imposed nowhere"):
        uo.make(obstacles=()).__class__(
            **{**uo.make(obstacles=()).__dict__,
               "nonconvex_constraints": (ptr.NonconvexConstraint(name="g", fn=lambda x, u, p, c: x[0],
                                                                 at_nodes=False),)}
        )


def _speed_limited(per_interval: bool) -> tuple[ptr.Problem, ptr.Result]:
    """Minimum time from (1, 0) to rest at 0 with |u| <= 1 and |v| <= 1/2:
    accelerate 0.5 s, coast 1.5 s, brake 0.5 s: t_f = 2.5."""
    from problems.min_time_double_integrator import make

    v_max = 0.5
    problem = make(N=12, time_mode=ptr.TimeMode.FREE_PER_INTERVAL)
    cons = ()
    if per_interval:
        # v is quadratic on an interval under first-order-hold u; its Bernstein
        # coefficients are v_k, v_k + s_k u_k / 2, v_{k+1}: bounding the middle
        # one (the node bounds hold the others) bounds v on the whole interval.
        cons = (
            ptr.NonconvexConstraint(
                name="speed_bernstein",
                fn=lambda x, u, u_next, s, p, c: jnp.array([1, -1]) * (x[1] + s * u[0] / 2) - v_max,
                per_interval=True,
            ),
        )
    problem = replace(
        problem, x_bounds=(np.array([-np.inf, -v_max]), np.array([np.inf, v_max])), nonconvex_constraints=cons
    )
    return problem, ptr.Solver(problem, ptr.Settings(verbose=False, max_iterations=200)).solve()


def _dense_speed(result: ptr.Result) -> float:
    worst = 0.0
    for k in range(len(result.s)):
        tau = np.linspace(0.0, 1.0, 201)
        u0, u1, s = result.U[k, 0], result.U[k + 1, 0], result.s[k]
        v = result.X[k, 1] + s * (u0 * tau + (u1 - u0) * tau**2 / 2)  # exact under FOH
        worst = max(worst, float(np.max(np.abs(v))))
    return worst


def test_per_interval_constraint_bounds_the_speed_over_whole_intervals() -> None:
    _, node_only = _speed_limited(per_interval=False)
    assert node_only.converged
    assert _dense_speed(node_only) > 0.55  # the node bounds alone: faster between the nodes
    assert node_only.tf < 2.5 - 1e-2
    _, bounded = _speed_limited(per_interval=True)
    assert bounded.converged, bounded.message
    assert _dense_speed(bounded) <= 0.5 * (1 + 1e-6)
    assert bounded.tf == pytest.approx(2.5, rel=5e-3)


def test_per_interval_constraint_refuses_between_nodes() -> None:
    from problems.min_time_double_integrator import make

    con = ptr.NonconvexConstraint(name="g", fn=lambda x, u, u1, s, p, c: x[0], per_interval=True, between_nodes=2)
    with pytest.raises(ValueError, match="per_interval"):
        replace(make(), nonconvex_constraints=(con,))
