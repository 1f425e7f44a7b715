"""Constraints imposed between the nodes (``NonconvexConstraint.between_nodes``)."""

from __future__ import annotations

from dataclasses import replace

import jax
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
