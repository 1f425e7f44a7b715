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
        replace(uo.make(obstacles=()), nonconvex_constraints=(
            ptr.NonconvexConstraint(name="g", fn=lambda x, u, p, c: x[0], at_nodes=False),))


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


def test_interior_points_match_a_plain_rk4_flow_to_each_point() -> None:
    from ptr.integrate import foh_flow, foh_flow_points

    def f(x, u, p, c):
        return jnp.array([x[1], -jnp.sin(x[0]) + u[0]])

    x0, u0, u1, s = jnp.array([0.3, -0.2]), jnp.array([0.5]), jnp.array([-1.0]), jnp.array(2.0)
    pts = foh_flow_points(f, x0, u0, u1, s, jnp.zeros(0), {}, 64, 3)
    for i, tau in enumerate((0.25, 0.5, 0.75)):
        ref = foh_flow(f, x0, u0, u1, s, jnp.zeros(0), {}, 400, tau)
        np.testing.assert_allclose(pts[i], ref, atol=1e-9)


def test_between_node_linearization_matches_scipy_and_finite_differences() -> None:
    """The model's constraint values at the points inside the intervals equal
    the constraint on a SciPy integration of the interval, and its Jacobian
    (chain rule through the shared interior flow) equals finite differences."""
    from ptr.linearize import make_model
    from ptr.scaling import make_scaling

    problem = uo.make(N=6)
    M = 3
    cons = tuple(replace(c, between_nodes=M) for c in problem.nonconvex_constraints)
    problem = replace(problem, nonconvex_constraints=cons)
    rng = np.random.default_rng(1)
    guess = problem.guess({})
    X = guess.X + 0.05 * rng.normal(size=guess.X.shape)
    U = guess.U + 0.3 * rng.normal(size=guess.U.shape)
    s = guess.s * (1 + 0.1 * rng.normal(size=guess.s.shape))
    p = np.zeros(0)
    scaling = make_scaling(problem, guess)
    model = make_model(problem, scaling, 40)
    lin = model(X, U, s, p, {}).interval_constraints[0]
    con = problem.nonconvex_constraints[0]
    f = jax.jit(lambda x, u: problem.dynamics(x, u, p, {}))
    # Values: SciPy through each interval, the constraint at tau = 1/4, 1/2, 3/4.
    expected = []
    for k in problem.interval_indices(con):
        t0, t1 = 0.0, s[k]

        def rhs(t, x, k=k):
            return np.asarray(f(x, U[k] + t / s[k] * (U[k + 1] - U[k])))

        taus = [(i + 1) / (M + 1) for i in range(M)]
        sol = solve_ivp(rhs, (t0, t1), X[k], t_eval=[tau * s[k] for tau in taus], rtol=1e-11, atol=1e-11)
        for i, tau in enumerate(taus):
            u = U[k] + tau * (U[k + 1] - U[k])
            expected.append(np.atleast_1d(np.asarray(con.fn(sol.y[:, i], u, p, {}))) / con.scale)
    np.testing.assert_allclose(np.asarray(lin.value), np.concatenate(expected), atol=1e-6)
    # Jacobian: perturb one packed variable of interval 2 at a time.
    nx, nu = problem.nx, problem.nu
    k = 2
    Dz = np.concatenate([scaling.x_scale, scaling.u_scale, scaling.u_scale, [scaling.s_scale], scaling.p_scale])
    m = np.size(con.fn(X[0], U[0], p, {}))
    rows = slice(k * M * m, (k + 1) * M * m)
    jac = np.asarray(lin.coeff)[rows] / Dz
    eps = 1e-6
    for j in range(nx + 2 * nu + 1):
        Xp, Up, sp = X.copy(), U.copy(), s.copy()
        if j < nx:
            Xp[k, j] += eps
        elif j < nx + nu:
            Up[k, j - nx] += eps
        elif j < nx + 2 * nu:
            Up[k + 1, j - nx - nu] += eps
        else:
            sp[k] += eps
        vp = np.asarray(model(Xp, Up, sp, p, {}).interval_constraints[0].value)[rows]
        fd = (vp - np.asarray(lin.value)[rows]) / eps
        np.testing.assert_allclose(jac[:, j], fd, rtol=1e-4, atol=1e-5)
