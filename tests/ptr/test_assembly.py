"""Direct rows (``ptr.assembly``): the linearization rows stacked straight onto
CVXPY's conic data give the same subproblem as the all-CVXPY path."""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import jax.numpy as jnp
import numpy as np
import pytest

import ptr
from problems import unicycle_obstacles
from ptr.assembly import DirectRows, RowBlock, Values
from ptr.status import SubproblemStatus


def _every_kind_of_row() -> ptr.Problem:
    """Free final time per interval, a static parameter, and linearized rows
    of every shape: an equality at a node reading p, an inequality between
    the nodes reading x, u_k, u_{k+1}, s and p, a per-interval one, and a
    non-convex cost on p."""
    N = 6

    def guess(c):
        t = np.linspace(0.0, 1.0, N + 1)
        return ptr.Guess(X=np.stack([t, np.ones_like(t)], 1), U=np.zeros((N + 1, 1)), s=np.full(N, 1.0 / N),
                         p=np.array([0.5]))

    return ptr.Problem(
        name="every_row", nx=2, nu=1, n_params=1, N=N,
        dynamics=lambda x, u, p, c: jnp.array([x[1], u[0] - 0.1 * x[1] ** 2]),
        guess=guess, time_mode=ptr.TimeMode.FREE_PER_INTERVAL, s_bounds=(0.05, 0.5),
        u_bounds=(np.array([-3.0]), np.array([3.0])), p_bounds=(np.array([0.0]), np.array([2.0])),
        initial_state=np.array([0.0, 0.0]), final_state=np.array([1.0, 0.0]),
        convex_cost=lambda v: v.tf + 0.1 * cp.sum_squares(v.U),
        nonconvex_constraints=(
            ptr.NonconvexConstraint(name="end_square", fn=lambda x, u, p, c: x[0] ** 2 - p[0] - 0.5, nodes=[-1],
                                    kind=ptr.ConstraintKind.EQUALITY),
            ptr.NonconvexConstraint(name="speed", fn=lambda x, u, p, c: x[1] ** 2 - 2.0 - p[0], between_nodes=3),
            ptr.NonconvexConstraint(name="mid_speed", per_interval=True,
                                    fn=lambda x, u, un, s, p, c: x[1] + 0.25 * s * (u[0] + un[0]) - 1.5 - p[0]),
        ),
        nonconvex_costs=(ptr.NonconvexCost(name="bowl", fn=lambda x, u, p, c: (p[0] - 1.0) ** 2, nodes=[0]),),
    )


@pytest.mark.parametrize("make", [unicycle_obstacles.make, _every_kind_of_row], ids=["unicycle", "every_row"])
def test_direct_rows_solve_the_same_subproblems_as_cvxpy(make) -> None:
    """Three PTR iterations, each path from the same guess: the iterates agree
    to the interior-point tolerance, iteration by iteration."""
    problem = make()
    # The assembly alone: row screening is tested in tests/ptr/test_screening.py.
    settings = ptr.Settings(max_iterations=3, tol_optimality=0.0, verbose=False, screen_rows=False)
    direct = ptr.Solver(problem, settings)
    through_cvxpy = ptr.Solver(problem, dataclasses.replace(settings, direct_rows=False))
    assert direct.subproblem.direct and not through_cvxpy.subproblem.direct
    # The rows that change every iteration are not CVXPY parameters any more.
    names = {p.name() for p in direct.subproblem.cvx.parameters()}
    assert not any(n.startswith(("dyn_", "G_", "g0_", "R_", "r0_")) for n in names)
    assert direct.subproblem.parameter_entries == through_cvxpy.subproblem.parameter_entries
    a, b = direct.solve(), through_cvxpy.solve()
    assert len(a.history) == len(b.history) == 3
    for ra, rb in zip(a.history, b.history, strict=True):
        assert ra.cost == pytest.approx(rb.cost, rel=1e-7, abs=1e-9)
        assert ra.vc == pytest.approx(rb.vc, rel=1e-5, abs=1e-8)
        assert ra.vb == pytest.approx(rb.vb, rel=1e-5, abs=1e-8)
    np.testing.assert_allclose(a.X, b.X, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(a.U, b.U, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(a.s, b.s, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(a.p, b.p, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("make", [unicycle_obstacles.make, _every_kind_of_row], ids=["unicycle", "every_row"])
def test_a_shifted_solve_reuses_the_data_and_solves_the_shifted_subproblem(make) -> None:
    """The second-order correction's solve (``shift_rows`` then ``solve``) keeps
    the last solve's conic data and restacks only the right-hand side; it must
    solve the same shifted subproblem as the CVXPY path, and a fresh
    ``update`` must not reuse anything."""
    problem = make()
    solvers = [ptr.Solver(problem, ptr.Settings(verbose=False, direct_rows=d, screen_rows=False))
               for d in (True, False)]
    guess = problem.guess({})
    rng = np.random.default_rng(3)
    shifted = []
    for solver in solvers:
        sub = solver.subproblem
        ref_h = solver.scaling.to_scaled(guess.X, guess.U, guess.s, guess.p)
        sub.update(solver.model(guess), ref_h, {}, w_tr=1.0, w_vc=1e2, w_vb=1e2)
        first = sub.solve()
        rng = np.random.default_rng(3)
        shifts = {i: 1e-2 * rng.normal(size=g0.shape) for i, (_G, g0, *_rest) in enumerate(sub.con_groups)}
        sub.shift_rows(1e-2 * rng.normal(size=sub.dyn_offset.shape), shifts)
        second = sub.solve()
        assert first.status is second.status is SubproblemStatus.OPTIMAL
        assert np.max(np.abs(second.Xh - first.Xh)) > 1e-6  # the shift moved the solution
        sub.update(solver.model(guess), ref_h, {}, w_tr=1.0, w_vc=1e2, w_vb=1e2)
        again = sub.solve()  # the shift is gone with the update
        np.testing.assert_allclose(again.Xh, first.Xh, atol=1e-9)
        shifted.append(second)
    np.testing.assert_allclose(shifted[0].Xh, shifted[1].Xh, atol=1e-6)
    np.testing.assert_allclose(shifted[0].Uh, shifted[1].Uh, atol=1e-6)
    assert shifted[0].cost == pytest.approx(shifted[1].cost, rel=1e-6, abs=1e-8)


def test_direct_rows_converge_to_the_same_plan() -> None:
    problem = unicycle_obstacles.make()
    # The assembly alone (row screening changes the KKT system: tests/ptr/test_screening.py).
    settings = ptr.Settings(verbose=False, screen_rows=False)
    a = ptr.Solver(problem, settings).solve()
    b = ptr.Solver(problem, dataclasses.replace(settings, direct_rows=False)).solve()
    assert a.converged and b.converged
    assert a.tf == pytest.approx(b.tf, rel=1e-8)
    np.testing.assert_allclose(a.X, b.X, atol=1e-6)


def test_other_backends_take_the_cvxpy_path() -> None:
    settings = ptr.Settings(solver=ptr.ConvexSolver.SCS, max_iterations=2, verbose=False)
    solver = ptr.Solver(unicycle_obstacles.make(), settings)
    assert not solver.subproblem.direct and solver.subproblem.rows is None
    names = {p.name() for p in solver.subproblem.cvx.parameters()}
    assert "dyn_coeff" in names


def test_an_unknown_clarabel_option_is_named_when_the_solver_is_built() -> None:
    settings = ptr.Settings(solver_options={"max_iter": 50, "no_such_option": 1}, verbose=False)
    with pytest.raises(ValueError, match=r"Settings\.solver_options: .*'no_such_option'"):
        ptr.Solver(unicycle_obstacles.make(), settings)
    # A known option is applied: one interior-point iteration cannot solve the first subproblem.
    solver = ptr.Solver(unicycle_obstacles.make(), dataclasses.replace(settings, solver_options={"max_iter": 1}))
    first = solver.solve(settings=dataclasses.replace(solver.settings, max_iterations=1)).history[0]
    assert first.subproblem is not SubproblemStatus.OPTIMAL
    plenty = ptr.Solver(unicycle_obstacles.make(), dataclasses.replace(settings, solver_options={"max_iter": 200}))
    assert plenty.solve(settings=dataclasses.replace(plenty.settings, max_iterations=1)).history[0].subproblem \
        is SubproblemStatus.OPTIMAL


def test_a_backend_error_is_a_failed_subproblem_not_an_exception(monkeypatch) -> None:
    import clarabel

    solver = ptr.Solver(unicycle_obstacles.make(), ptr.Settings(max_iterations=2, verbose=False))
    sub = solver.subproblem
    guess = solver.problem.guess({})
    ref_h = solver.scaling.to_scaled(guess.X, guess.U, guess.s, guess.p)
    sub.update(solver.model(guess), ref_h, {}, w_tr=1.0, w_vc=1e2, w_vb=1e2)
    assert sub.solve().status is SubproblemStatus.OPTIMAL
    # Non-finite data: Clarabel gives up, and the status says so.
    sub.dyn_offset.value = np.full(sub.dyn_offset.shape, np.nan)
    sol = sub.solve()
    assert not sol.status.usable and sol.Xh is None
    # Clarabel raising: a failed subproblem with its message.

    def refuse(*args, **kwargs):
        raise ValueError("dimension mismatch")

    monkeypatch.setattr(clarabel, "DefaultSolver", refuse)
    sol = sub.solve()
    assert sol.status is SubproblemStatus.FAILED
    assert "dimension mismatch" in sol.message


def _rows(var: cp.Variable, flat: np.ndarray) -> RowBlock:
    coeff, offset = Values((2, 2), "C"), Values((2,), "c0")
    coeff.value, offset.value = np.ones((2, 2)), np.zeros(2)
    return RowBlock("test", True, coeff, offset, [var], np.zeros((2, 2), int), flat)


def test_a_row_naming_one_entry_twice_is_refused() -> None:
    x = cp.Variable(3, name="x")
    rows = DirectRows([_rows(x, np.array([[0, 0], [1, 2]]))])
    with pytest.raises(RuntimeError, match="same variable entry"):
        rows.bind({x.id: 0}, 3)


def test_a_variable_cvxpy_does_not_know_is_named() -> None:
    x = cp.Variable(3, name="lonely")
    rows = DirectRows([_rows(x, np.array([[0, 1], [1, 2]]))])
    with pytest.raises(RuntimeError, match="'lonely'"):
        rows.bind({}, 3)


def test_assembled_rows_put_values_where_the_pattern_says() -> None:
    """Rows ``[[1, 2, 0], [0, 3, 4]] x + unit * x[0] - offset`` against a dense reference."""
    x = cp.Variable(3, name="x")
    block = _rows(x, np.array([[0, 1], [1, 2]]))
    block.coeff.value = np.array([[1.0, 2.0], [3.0, 4.0]])
    block.offset.value = np.array([5.0, 6.0])
    block.units = [(x, np.array([2, 0]), -1.0)]
    rows = DirectRows([block])
    rows.bind({x.id: 0}, 3)
    M, b, M_in, b_in = rows.assemble()
    np.testing.assert_array_equal(M.toarray(), [[1.0, 2.0, -1.0], [-1.0, 3.0, 4.0]])
    np.testing.assert_array_equal(b, [-5.0, -6.0])
    assert M_in.shape == (0, 3) and b_in.size == 0
    block.coeff.value = np.array([[7.0, 8.0], [9.0, 10.0]])
    np.testing.assert_array_equal(rows.assemble()[0].toarray(), [[7.0, 8.0, -1.0], [-1.0, 9.0, 10.0]])
