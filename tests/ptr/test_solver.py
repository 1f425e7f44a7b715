"""The PTR loop: compile once, statuses instead of exceptions, backends, the log."""

from __future__ import annotations

import dataclasses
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
    return dataclasses.replace(base, dynamics=dynamics)


def test_compile_once_solve_many() -> None:
    counter = {"traces": 0}
    solver = ptr.Solver(counting_problem(counter), ptr.Settings(verbose=False))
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


def test_a_solve_depends_on_its_own_constants_only() -> None:
    """A solve is a function of its inputs: the same constants give the same
    iterates bit for bit, whether the compiled solver is fresh or has just
    solved for other constants (the guess used to be judged against the
    previous solve's constants, or the zeros of the compilation)."""
    N, T = 16, 2.0

    def guess(c):
        tau = np.linspace(0, 1, N + 1)
        return ptr.Guess(X=np.stack([c["d"][0] * tau, c["d"][0] / T * tau], 1), U=np.zeros((N + 1, 1)),
                         s=np.full(N, T / N), p=np.zeros(0))

    problem = ptr.Problem(
        name="pendulum_swing", nx=2, nu=1, N=N, guess=guess,
        dynamics=lambda x, u, p, c: jnp.array([x[1], u[0] - 2.0 * jnp.sin(x[0])]),
        time_mode=ptr.TimeMode.FIXED, final_time=T, initial_state=np.zeros(2),
        constants={"d": np.array([1.0])},
        convex_constraints=lambda v: [v.X[N, 0] == v.c["d"][0], v.X[N, 1] == v.c["d"][0] / T],
        convex_cost=lambda v: min_energy_double_integrator.foh_energy(v.U, T / N),
    )
    settings = ptr.Settings(verbose=False)
    reused = ptr.Solver(problem, settings)
    runs = [reused.solve(constants={"d": np.array([d])}) for d in (2.0, 1.0, 2.0)]
    fresh = ptr.Solver(problem, settings).solve(constants={"d": np.array([2.0])})
    for other in (runs[2], fresh):
        assert other.iterations == runs[0].iterations
        np.testing.assert_array_equal(other.X, runs[0].X)
        np.testing.assert_array_equal(other.U, runs[0].U)
        np.testing.assert_array_equal([r.predicted for r in other.history], [r.predicted for r in runs[0].history])
    assert all(r.converged for r in runs)
    assert np.isfinite(runs[0].history[0].predicted)  # the guess meets the convex constraints: it is judged
    assert not np.array_equal(runs[1].X, runs[0].X)


def test_infeasible_subproblem_is_a_status_not_an_exception() -> None:
    base = min_energy_double_integrator.make()
    problem = dataclasses.replace(base, convex_constraints=lambda v: [v.X[5, 0] >= 2, v.X[5, 0] <= 1])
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
    result = ptr.Solver(problem, ptr.Settings()).solve(stream=stream)
    text = stream.getvalue().splitlines()
    assert text[0].startswith("PTR: min_time_double_integrator")
    assert "rho = actual / predicted" in text[1]
    for column in ("iter", "cost", "defect", "vc", "predicted", "rho", "step", "w_tr", "subproblem", "ms"):
        assert column in text[2].split()
    assert len(text) == 4 + result.iterations + 1
    assert text[-1].startswith("converged")
    assert len(result.history) == result.iterations
    assert result.trace("defect").shape == (result.iterations,)
    tm = result.timings
    assert tm["total"] >= tm["discretize"] + tm["update"] + tm["solve"] - 1e-9
    assert tm["update"] > 0 and tm["overhead"] >= 0
    assert tm["update"] == pytest.approx(sum(r.t_update for r in result.history))
    assert result.timings["solve"] >= result.timings["solver"] > 0
    quiet = io.StringIO()
    ptr.Solver(problem, ptr.Settings(verbose=False)).solve(stream=quiet)
    assert quiet.getvalue() == ""


def test_guess_with_wrong_shape_is_named() -> None:
    problem = min_time_double_integrator.make(N=10)
    solver = ptr.Solver(problem, ptr.Settings(verbose=False))
    bad = ptr.Guess(X=np.zeros((10, 2)), U=np.zeros((11, 1)), s=np.ones(10), p=np.zeros(0))
    with pytest.raises(ValueError, match=r"guess.X must have shape \(11, 2\)"):
        solver.solve(guess=bad)


def test_non_dpp_plugin_is_refused() -> None:
    base = min_energy_double_integrator.make()
    problem = dataclasses.replace(
        base, constants={"a": np.array(1.0), "b": np.array(1.0)},
        convex_constraints=lambda v: [v.X[3, 0] <= v.c["a"] * v.c["b"] * v.X[4, 0]],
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
    # The curvature of the Lagrangian (the cosine's, and the equality's through
    # its multiplier) keeps the steps from bouncing between the bounds.
    result = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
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
    result = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    assert result.converged, result.message
    assert float(result.extra["gamma"]) == pytest.approx(1.0, abs=1e-5)
    assert result.X[-1, 0] == pytest.approx(2.0, abs=1e-6)


def _failing_first(solver: ptr.Solver, failures: int) -> None:
    """Make the backend fail numerically on the first ``failures`` calls."""
    from ptr.subproblem import SubproblemSolution

    real = solver.subproblem.solve
    calls = []

    def solve():
        calls.append(1)
        if len(calls) <= failures:
            return SubproblemSolution(ptr.SubproblemStatus.FAILED, None, None, None, None, {}, *([float("nan")] * 6),
                                      message="injected failure")
        return real()

    solver.subproblem.solve = solve


def test_numerical_failure_is_refused_and_retried_with_a_stiffer_trust_region() -> None:
    from problems.min_energy_double_integrator import make

    solver = ptr.Solver(make(), ptr.Settings(verbose=False))
    _failing_first(solver, failures=2)
    result = solver.solve()
    assert result.converged
    assert [r.subproblem for r in result.history[:2]] == [ptr.SubproblemStatus.FAILED] * 2
    assert not result.history[0].accepted and not result.history[1].accepted
    w0 = solver.settings.trust_region.w_tr
    assert [r.w_tr for r in result.history[:3]] == pytest.approx([w0, 4 * w0, 16 * w0])  # factor**2 per refusal
    assert result.cost == pytest.approx(12.0, rel=1e-6)


def test_repeated_numerical_failure_stops_with_its_status() -> None:
    from problems.min_energy_double_integrator import make

    rule = ptr.TrustRegion(w_tr=1e-2, w_tr_max=1.0)
    solver = ptr.Solver(make(), ptr.Settings(verbose=False, trust_region=rule))
    _failing_first(solver, failures=100)
    result = solver.solve()
    assert result.status is ptr.Status.SUBPROBLEM_FAILED
    assert [r.w_tr for r in result.history] == pytest.approx([1e-2, 4e-2, 0.16, 0.64, 1.0])
    assert "injected failure" in result.message


def _trap(N: int = 8, guess_x: float = 0.0) -> ptr.Problem:
    """x' = u, except that the dynamics are NaN past x = 0.5, and x(1) = 1 is required."""
    import jax.numpy as jnp

    return ptr.Problem(
        name="trap", nx=1, nu=1, N=N, dynamics=lambda x, u, p, c: u + jnp.where(x > 0.5, jnp.nan, 0.0),
        guess=lambda c: ptr.Guess(X=np.full((N + 1, 1), guess_x), U=np.zeros((N + 1, 1)), s=np.full(N, 1.0 / N),
                                  p=np.zeros(0)),
        time_mode=ptr.TimeMode.FIXED, final_time=1.0, u_bounds=(np.array([-5.0]), np.array([5.0])),
        initial_state=np.array([0.0]), final_state=np.array([1.0]),
        convex_cost=lambda v: cp.sum_squares(v.U),
    )


def test_a_function_that_turns_nan_is_named_and_the_last_finite_reference_kept() -> None:
    """Every step that meets x(1) = 1 crosses the NaN: each such step is
    refused (rho = -inf) with a stiffer trust region, and the solve ends
    NONFINITE naming the dynamics, returning the last finite reference."""
    problem = _trap()
    result = ptr.Solver(problem, ptr.Settings(verbose=False, trust_region=ptr.TrustRegion(w_tr_max=1e2))).solve()
    assert result.status is ptr.Status.NONFINITE, result.message
    assert "non-finite dynamics" in result.message and "'trap'" in result.message
    nan_steps = [r for r in result.history if not np.isfinite(r.defect)]
    assert nan_steps and all(r.rho == -np.inf and not r.accepted for r in nan_steps)
    assert np.all(np.isfinite(result.X)) and np.isfinite(result.defect) and np.all(result.X[:-1] <= 0.5)


def test_a_guess_where_a_function_is_nan_stops_before_iterating() -> None:
    result = ptr.Solver(_trap(), ptr.Settings(verbose=False)).solve(guess=_trap(guess_x=0.8).guess({}))
    assert result.status is ptr.Status.NONFINITE and result.iterations == 0
    assert "initial guess" in result.message and "dynamics" in result.message


def test_repeated_solves_of_one_solver_give_the_same_answer() -> None:
    """No state carries over between solves (CVXPY's warm start of the
    backend is off by default: with it, this unicycle's second solve differs
    by 2e-9, and on harder problems it lands in another local optimum)."""
    from problems.unicycle_obstacles import make

    solver = ptr.Solver(make(), ptr.Settings(verbose=False))
    first, second = solver.solve(), solver.solve()
    assert first.iterations == second.iterations
    np.testing.assert_array_equal(first.X, second.X)
    np.testing.assert_array_equal(first.U, second.U)


def test_a_refused_step_reuses_the_references_hessian() -> None:
    """The Hessian of the Lagrangian is evaluated once per reference: a
    refused step's successor has the same reference and multipliers, so it
    takes the blocks already factored, and the solve is the same to the bit
    as one that evaluates them again."""
    from problems import zoo

    solver = ptr.Solver(zoo.by_name("orbit_raising").problem(), ptr.Settings(verbose=False))
    compiled, calls = solver._hessian, []

    def counted(*args):
        calls.append(args)
        return compiled(*args)

    solver._hessian = counted
    reused = solver.solve()
    n_reused = len(calls)
    step = solver.step
    solver.step = lambda state, *rest: step(state._replace(hessian=None), *rest)  # no reuse
    calls.clear()
    again = solver.solve()
    accepted = [h.accepted for h in reused.history]
    assert not all(accepted[:-1])  # a refused step, with a successor, is in the test
    # A Hessian for every iteration after an accepted one, and none after a refused one.
    assert n_reused == sum(accepted[:-1]) < len(calls)
    assert again.iterations == reused.iterations
    np.testing.assert_array_equal(again.X, reused.X)
    np.testing.assert_array_equal(again.U, reused.U)
    np.testing.assert_array_equal(again.s, reused.s)


def test_a_corrected_step_is_judged_with_a_penalty_above_its_own_multipliers() -> None:
    """The second-order correction is a second convex solve with its own multipliers; the merit
    that judges the step it gives must be an exact penalty for it (``mu >= MU_FACTOR * max |y|``,
    :mod:`ptr.merit`). A corrected step that leans on its virtual control has multipliers at the
    subproblem's elastic weight ``w_vc`` (normalized), so its ``mu`` is at least twice that.
    The zoo's double integrator from (0.5, 2) takes such a step at its first iteration, judged
    with the first solve's ``mu`` = 1.29 before this was fixed."""
    from problems.integrator_chain import make
    from ptr.merit import MU_FACTOR

    settings = ptr.Settings(verbose=False, max_iterations=5)
    result = ptr.Solver(make(start=(0.5, 2.0)), settings).solve()
    leaning = [r for r in result.history if r.corrected and r.vc > settings.tol_virtual]
    assert leaning, "the case no longer takes a corrected step that uses its virtual control"
    for r in leaning:
        assert r.mu >= MU_FACTOR * settings.w_vc * result.cost_scale * (1 - 1e-6), r
