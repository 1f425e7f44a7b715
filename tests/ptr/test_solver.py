"""The PTR loop: compile once, statuses instead of exceptions, backends, the log."""

from __future__ import annotations

import io

import cvxpy as cp
import jax.numpy as jnp
import numpy as np
import pytest

import ptr
from problems import min_energy_double_integrator, min_time_double_integrator


def counting_problem(counter: dict[str, int]) -> ptr.Problem:
    """The min-time double integrator whose dynamics count their Python calls (= traces)."""

    def dynamics(x, u, p, c):
        counter["traces"] += 1
        return jnp.array([x[1], u[0]])

    base = min_time_double_integrator.make(1.0, 1.0, N=20)
    return ptr.Problem(**{**base.__dict__, "dynamics": dynamics})


def test_compile_once_solve_many() -> None:
    counter = {"traces": 0}
    solver = ptr.Solver(counting_problem(counter), ptr.Settings(w_tr=0.01, verbose=False))
    traced_at_build = counter["traces"]
    assert traced_at_build > 0
    cvx_problem = solver.subproblem.cvx
    first = solver.solve()
    second = solver.solve()
    assert counter["traces"] == traced_at_build, "the dynamics were re-traced inside the loop"
    assert solver.subproblem.cvx is cvx_problem
    assert first.converged and second.converged
    assert first.tf == pytest.approx(second.tf, rel=1e-10)


def test_runtime_constants_change_without_recompiling() -> None:
    """A boundary value held as a runtime constant: new values, same compiled solver."""
    counter = {"traces": 0}

    def dynamics(x, u, p, c):
        counter["traces"] += 1
        return jnp.array([x[1], u[0]])

    N, T = 20, 1.0

    def guess(c):
        tau = np.linspace(0, 1, N + 1)
        return ptr.Guess(X=np.stack([c["d"][0] * tau, np.zeros(N + 1)], 1), U=np.zeros((N + 1, 1)),
                         s=np.full(N, T / N), p=np.zeros(0))

    problem = ptr.Problem(
        name="constant_distance", nx=2, nu=1, N=N, dynamics=dynamics, guess=guess,
        time_mode=ptr.TimeMode.FIXED, final_time=T, initial_state=np.zeros(2),
        constants={"d": np.array([1.0])},
        convex_constraints=lambda v: [v.X[N, 0] == v.c["d"][0], v.X[N, 1] == 0],
        convex_cost=lambda v: min_energy_double_integrator.foh_energy(v.U, T / N),
    )
    solver = ptr.Solver(problem, ptr.Settings(verbose=False))
    traces = counter["traces"]
    for d in (1.0, 2.0, 0.5):
        result = solver.solve(constants={"d": np.array([d])})
        assert result.converged
        assert result.cost == pytest.approx(12 * d**2 / T**3, rel=1e-6)
    assert counter["traces"] == traces
    with pytest.raises(KeyError, match="no runtime constant 'distance'"):
        solver.solve(constants={"distance": np.array([1.0])})


def test_infeasible_subproblem_is_a_status_not_an_exception() -> None:
    base = min_energy_double_integrator.make()
    problem = ptr.Problem(**{**base.__dict__, "convex_constraints": lambda v: [v.X[5, 0] >= 2, v.X[5, 0] <= 1]})
    result = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    assert result.status is ptr.Status.SUBPROBLEM_INFEASIBLE
    assert "infeasible" in result.message
    assert result.iterations == 1
    assert result.history[0].subproblem is ptr.SubproblemStatus.INFEASIBLE


@pytest.mark.parametrize("backend", [ptr.ConvexSolver.OSQP, ptr.ConvexSolver.SCS])
def test_other_backends_reach_the_same_optimum(backend: ptr.ConvexSolver) -> None:
    if not backend.available():
        pytest.skip(f"{backend.name} is not installed")
    problem = min_energy_double_integrator.make(d=1.0, T=1.0)
    opts = {"eps_abs": 1e-9, "eps_rel": 1e-9} if backend is ptr.ConvexSolver.OSQP else {"eps": 1e-9}
    result = ptr.Solver(problem, ptr.Settings(solver=backend, solver_options=opts, verbose=False)).solve()
    assert result.converged, result.message
    assert result.cost == pytest.approx(12.0, rel=1e-4)


def test_iteration_log_and_history() -> None:
    stream = io.StringIO()
    problem = min_time_double_integrator.make(1.0, 0.0, N=20)
    result = ptr.Solver(problem, ptr.Settings(w_tr=0.01)).solve(stream=stream)
    text = stream.getvalue().splitlines()
    assert text[0].startswith("PTR: min_time_double_integrator")
    for column in ("iter", "cost", "defect", "vc", "tr", "step", "subproblem", "ms"):
        assert column in text[1].split()
    assert len(text) == 3 + result.iterations + 1
    assert text[-1].startswith("converged")
    assert len(result.history) == result.iterations
    assert result.trace("defect").shape == (result.iterations,)
    tm = result.timings
    assert tm["total"] >= tm["discretize"] + tm["update"] + tm["solve"] - 1e-9
    assert tm["update"] > 0 and tm["overhead"] >= 0
    assert tm["update"] == pytest.approx(sum(r.t_update for r in result.history))
    assert result.timings["solve"] >= result.timings["solver"] > 0
    quiet = io.StringIO()
    ptr.Solver(problem, ptr.Settings(w_tr=0.01, verbose=False)).solve(stream=quiet)
    assert quiet.getvalue() == ""


def test_guess_with_wrong_shape_is_named() -> None:
    problem = min_time_double_integrator.make(N=10)
    solver = ptr.Solver(problem, ptr.Settings(verbose=False))
    bad = ptr.Guess(X=np.zeros((10, 2)), U=np.zeros((11, 1)), s=np.ones(10), p=np.zeros(0))
    with pytest.raises(ValueError, match=r"guess.X must have shape \(11, 2\)"):
        solver.solve(guess=bad)


def test_non_dpp_plugin_is_refused() -> None:
    base = min_energy_double_integrator.make()
    problem = ptr.Problem(
        **{**base.__dict__, "constants": {"a": np.array(1.0), "b": np.array(1.0)},
           "convex_constraints": lambda v: [v.X[3, 0] <= v.c["a"] * v.c["b"] * v.X[4, 0]]}
    )
    with pytest.raises(ValueError, match="not DPP"):
        ptr.Solver(problem, ptr.Settings(verbose=False))


def test_static_parameter_is_optimized() -> None:
    """A static decision parameter p: choose the gain of x' = p u to hit a target in fixed time."""
    N, T = 10, 1.0

    def guess(c):
        return ptr.Guess(X=np.zeros((N + 1, 1)), U=np.ones((N + 1, 1)), s=np.full(N, T / N), p=np.array([1.0]))

    problem = ptr.Problem(
        name="gain", nx=1, nu=1, n_params=1, N=N, dynamics=lambda x, u, p, c: p[0] * u,
        guess=guess, time_mode=ptr.TimeMode.FIXED, final_time=T,
        u_bounds=(np.array([1.0]), np.array([1.0])), p_bounds=(np.array([0.0]), np.array([10.0])),
        initial_state=np.array([0.0]), final_state=np.array([3.0]),
        convex_cost=lambda v: cp.sum_squares(v.p),
    )
    result = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    assert result.converged, result.message
    assert result.p[0] == pytest.approx(3.0, rel=1e-6)


def test_nonconvex_cost_and_equality_constraint() -> None:
    """x' = u on [0, 1], x(0) = 0: an equality x(1)^2 = 4 (non-convex, linearized with a
    buffer) and a non-convex cost -cos(p - 1.5) on a static parameter; the optimum is
    x(1) = 2 (from a positive guess) and p = 1.5, reached only through linearizations."""
    N, T = 8, 1.0

    def guess(c):
        return ptr.Guess(X=np.linspace(0, 1, N + 1)[:, None], U=np.ones((N + 1, 1)),
                         s=np.full(N, T / N), p=np.array([0.0]))

    problem = ptr.Problem(
        name="nonconvex_parts", nx=1, nu=1, n_params=1, N=N,
        dynamics=lambda x, u, p, c: u,
        guess=guess, time_mode=ptr.TimeMode.FIXED, final_time=T,
        u_bounds=(np.array([-5.0]), np.array([5.0])),
        p_bounds=(np.array([-1.0]), np.array([3.0])),  # 1.5 is the only local minimum here
        initial_state=np.array([0.0]),
        convex_cost=lambda v: cp.sum_squares(v.U) / (N + 1),
        nonconvex_constraints=(
            ptr.NonconvexConstraint(name="square_end", fn=lambda x, u, p, c: x[0] ** 2 - 4.0, nodes=[-1],
                                    kind=ptr.ConstraintKind.EQUALITY),
        ),
        nonconvex_costs=(ptr.NonconvexCost(name="cosine", fn=lambda x, u, p, c: -jnp.cos(p[0] - 1.5), nodes=[0]),),
    )
    # The trust region must outweigh the curvature the linearized cost neglects
    # (about 1 * p_scale^2 = 4 here), or the steps bounce between the bounds.
    result = ptr.Solver(problem, ptr.Settings(w_tr=5.0, max_iterations=200, verbose=False)).solve()
    assert result.converged, result.message
    assert result.X[-1, 0] == pytest.approx(2.0, abs=1e-6)
    assert result.violation <= 1e-6
    assert result.p[0] == pytest.approx(1.5, abs=1e-3)


def test_extra_convex_variables_are_returned() -> None:
    """A plugin's extra convex variable (like the UGV problem's gamma_e): minimize
    gamma >= (x_N - 3)^2 with x' = u, |u| <= 2 on [0, 1] from 0: gamma* = 1, x_N = 2."""
    N, T = 5, 1.0

    def guess(c):
        return ptr.Guess(X=np.zeros((N + 1, 1)), U=np.zeros((N + 1, 1)), s=np.full(N, T / N), p=np.zeros(0))

    problem = ptr.Problem(
        name="extra", nx=1, nu=1, N=N, dynamics=lambda x, u, p, c: u, guess=guess,
        time_mode=ptr.TimeMode.FIXED, final_time=T, u_bounds=(np.array([-2.0]), np.array([2.0])),
        initial_state=np.array([0.0]), extra_variables={"gamma": ()},
        convex_constraints=lambda v: [v.extra["gamma"] >= cp.square(v.X[N, 0] - 3.0)],
        convex_cost=lambda v: v.extra["gamma"],
    )
    result = ptr.Solver(problem, ptr.Settings(w_tr=0.1, verbose=False)).solve()
    assert result.converged, result.message
    assert float(result.extra["gamma"]) == pytest.approx(1.0, abs=1e-5)
    assert result.X[-1, 0] == pytest.approx(2.0, abs=1e-6)


def _failing_first(solver: ptr.Solver, failures: int) -> list[float]:
    """Make the backend fail numerically on the first ``failures`` calls;
    return the trust-region weights each call saw."""
    from ptr.subproblem import SubproblemSolution

    real = solver.subproblem.solve
    seen: list[float] = []

    def solve():
        seen.append(float(solver.subproblem.sqrt_w_tr.value) ** 2)
        if len(seen) <= failures:
            return SubproblemSolution(ptr.SubproblemStatus.FAILED, None, None, None, None, {}, *([float("nan")] * 6),
                                      message="injected failure")
        return real()

    solver.subproblem.solve = solve
    return seen


def test_numerical_failure_is_retried_with_a_stiffer_trust_region() -> None:
    from problems.min_energy_double_integrator import make

    solver = ptr.Solver(make(), ptr.Settings(verbose=False, w_tr=1e-2))
    seen = _failing_first(solver, failures=2)
    result = solver.solve()
    assert result.converged
    assert [r.subproblem for r in result.history[:2]] == [ptr.SubproblemStatus.FAILED] * 2
    assert seen[:3] == pytest.approx([1e-2, 4e-2, 1.6e-1])  # tr_factor**2 per retry
    assert result.cost == pytest.approx(12.0, rel=1e-6)


def test_repeated_numerical_failure_stops_with_its_status() -> None:
    from problems.min_energy_double_integrator import make

    solver = ptr.Solver(make(), ptr.Settings(verbose=False, subproblem_retries=1))
    _failing_first(solver, failures=5)
    result = solver.solve()
    assert result.status is ptr.Status.SUBPROBLEM_FAILED and result.iterations == 2
    assert "injected failure" in result.message


def test_repeated_solves_of_one_solver_give_the_same_answer() -> None:
    """No state carries over between solves (CVXPY's warm start of the
    backend is off by default: with it, this unicycle's second solve differs
    by 2e-9, and on harder problems it lands in another local optimum)."""
    from problems.unicycle_obstacles import make

    solver = ptr.Solver(make(), ptr.Settings(verbose=False, max_iterations=200))
    first, second = solver.solve(), solver.solve()
    assert first.iterations == second.iterations
    np.testing.assert_array_equal(first.X, second.X)
    np.testing.assert_array_equal(first.U, second.U)
