"""Row screening (``Settings.screen_rows``): the direct inequality rows a step
cannot reach are left out of Clarabel's problem, and every one of them is
checked at the solution, the violated ones put back and the subproblem
solved again."""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import jax.numpy as jnp
import numpy as np
import pytest

import ptr
from problems import unicycle_obstacles
from ptr.status import SubproblemStatus


def _many_rows() -> ptr.Problem:
    """The unicycle among obstacles on 12 intervals, each obstacle also at 4
    points inside every interval: 60 keep-out rows per obstacle, most of
    them far from the path."""
    problem = unicycle_obstacles.make(N=12)
    cons = tuple(dataclasses.replace(c, between_nodes=4) for c in problem.nonconvex_constraints)
    return dataclasses.replace(problem, nonconvex_constraints=cons)


TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11, "tol_ktratio": 1e-9}


def test_screening_solves_the_same_subproblems() -> None:
    """Five PTR iterations with screening on and off from the same guess: the
    iterates agree to the interior-point tolerance, iteration by iteration,
    while most rows were left out of the solves. Clarabel's tolerances are
    tightened to 1e-11: at its defaults (1e-8) two interior-point paths
    through different rows end 1e-5 apart in X here (the trust region is
    weak), with screening as with any other change of the KKT system."""
    problem = _many_rows()
    settings = ptr.Settings(max_iterations=5, tol_optimality=0.0, verbose=False, solver_options=TIGHT)
    on, off = ptr.Solver(problem, settings), ptr.Solver(problem, dataclasses.replace(settings, screen_rows=False))
    a, b = on.solve(), off.solve()
    stats = on.subproblem.screen_stats
    n_rows = on.subproblem.rows.n_ineq
    # Not vacuous: after the first solve most keep-out rows were not in Clarabel's problem.
    assert stats["solves"] >= 5 and stats["rows_left_out"] > 0.5 * n_rows * (stats["solves"] - 1)
    assert off.subproblem.screen_stats["rows_left_out"] == 0
    assert len(a.history) == len(b.history) == 5
    for ra, rb in zip(a.history, b.history, strict=True):
        assert ra.accepted == rb.accepted
        assert ra.cost == pytest.approx(rb.cost, rel=1e-7, abs=1e-9)
        assert ra.violation == pytest.approx(rb.violation, rel=1e-5, abs=1e-8)
    np.testing.assert_allclose(a.X, b.X, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(a.U, b.U, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(a.s, b.s, rtol=1e-6, atol=1e-9)


def test_multipliers_of_left_out_rows_are_zero_and_keep_their_shapes() -> None:
    problem = _many_rows()
    settings = ptr.Settings(max_iterations=3, tol_optimality=0.0, verbose=False)
    on, off = ptr.Solver(problem, settings), ptr.Solver(problem, dataclasses.replace(settings, screen_rows=False))
    on.solve(), off.solve()
    da, db = on.subproblem.duals(), off.subproblem.duals()
    assert da.keys() == db.keys()
    for name in da:
        assert da[name].shape == db[name].shape
    # Where screening left a row out its multiplier is exactly 0; the unscreened
    # solve's multiplier of that row is 0 to the interior-point tolerance.
    kept = on.subproblem._kept
    assert kept is not None and not kept.all()
    ineq = np.concatenate([da[b.name] for b in on.subproblem.rows.blocks if not b.equality])
    ineq_off = np.concatenate([db[b.name] for b in off.subproblem.rows.blocks if not b.equality])
    assert np.all(ineq[~kept] == 0.0)
    assert np.max(np.abs(ineq_off[~kept])) < 1e-6 * max(1.0, np.max(np.abs(ineq_off)))
    ma, mb = on.subproblem.multipliers(), off.subproblem.multipliers()
    for xa, xb in zip(ma.between, mb.between, strict=True):
        assert xa.shape == xb.shape


def _wall() -> ptr.Problem:
    """x' = u on [0, 1], x(0) = 0, drawn toward x(1) = 3 by the cost, with the
    linearized row x - 2 <= 0 at every node and at 3 points inside every interval."""
    N = 4

    def guess(c):
        return ptr.Guess(X=np.zeros((N + 1, 1)), U=np.zeros((N + 1, 1)), s=np.full(N, 1.0 / N), p=np.zeros(0))

    return ptr.Problem(
        name="wall", nx=1, nu=1, N=N, dynamics=lambda x, u, p, c: jnp.array([u[0]]), guess=guess,
        time_mode=ptr.TimeMode.FIXED, final_time=1.0, initial_state=np.array([0.0]),
        u_bounds=(np.array([-20.0]), np.array([20.0])),
        convex_cost=lambda v: 10.0 * cp.square(v.X[-1, 0] - 3.0) + 0.01 * cp.sum_squares(v.U),
        nonconvex_constraints=(ptr.NonconvexConstraint(name="wall", fn=lambda x, u, p, c: x[0] - 2.0,
                                                       between_nodes=3),),
    )


def _two_solves(screen: bool, check: bool = True):
    """A first solve about the optimum's neighbourhood under a heavy trust
    region (its step is tiny, so the second solve's screening expects a tiny
    step too), then a solve from x = 0 under a light trust region: its step
    reaches the wall, which screening left out."""
    solver = ptr.Solver(_wall(), ptr.Settings(verbose=False, screen_rows=screen))
    sub = solver.subproblem
    sub.screen_check = check
    N = solver.problem.N
    weights = (np.ones((N + 1, 1)), np.ones((N + 1, 1)), np.ones(N), np.zeros(0))
    near = ptr.Guess(X=np.linspace(0.0, 1.9, N + 1)[:, None], U=np.full((N + 1, 1), 1.9), s=np.full(N, 1.0 / N),
                     p=np.zeros(0))
    far = solver.problem.guess({})
    for guess, heavy in ((near, 1e8), (far, 1.0)):
        ref_h = solver.scaling.to_scaled(guess.X, guess.U, guess.s, guess.p)
        sub.update(solver.model(guess), ref_h, {}, w_tr=1e-3, w_vc=1e2, w_vb=1e2,
                   metric=tuple(heavy * w for w in weights))
        sol = sub.solve()
        assert sol.status is SubproblemStatus.OPTIMAL
    X = solver.scaling.from_scaled(sol.Xh, sol.Uh, sol.sh, sol.ph)[0]
    return X, sub


def test_a_left_out_row_violated_by_the_solve_is_put_back() -> None:
    X_full, _ = _two_solves(screen=False)
    X, sub = _two_solves(screen=True)
    assert sub.screen_stats["re_solves"] >= 1  # the first solve of the second subproblem broke the wall
    assert np.max(X) <= 2.0 + 1e-7  # the returned solution meets every row
    np.testing.assert_allclose(X, X_full, atol=1e-6)
    assert np.max(X_full) > 1.99  # the wall is active: screening had to get it right


def test_without_the_check_the_left_out_row_is_violated() -> None:
    """The same solves with the check after the solve switched off: the
    screened subproblem's solution goes through the wall (so the test above
    can fail)."""
    X, sub = _two_solves(screen=True, check=False)
    assert sub.screen_stats["re_solves"] == 0
    assert np.max(X) > 2.1


def test_the_second_order_correction_is_checked_too() -> None:
    """``shift_rows`` then ``solve`` with screening reuses the kept rows, and
    a shift that pushes a left-out row over puts it back: the shifted solve
    equals the unscreened one."""
    problem = _many_rows()
    out, shifts = [], None
    for screen in (True, False):
        solver = ptr.Solver(problem, ptr.Settings(verbose=False, screen_rows=screen))
        sub = solver.subproblem
        guess = problem.guess({})
        ref_h = solver.scaling.to_scaled(guess.X, guess.U, guess.s, guess.p)
        for _ in range(2):  # the second solve is screened
            sub.update(solver.model(guess), ref_h, {}, w_tr=1.0, w_vc=1e2, w_vb=1e2)
            first = sub.solve()
        if shifts is None:
            # Lift the rows screening left out by 3 (they were 0.9 to 4 below 0 at
            # the reference), the kept ones not at all: some left-out rows are
            # then violated at the step's solution and must come back.
            assert [b.name for b in sub.rows.blocks if not b.equality] == sub.buffer_names
            assert sub._kept is not None and not sub._kept.all()
            sizes = [g0.size for _G, g0, *_rest in sub.con_groups]
            lifted = np.split(np.where(sub._kept, 0.0, 3.0), np.cumsum(sizes)[:-1])
            shifts = dict(enumerate(lifted))
        sub.shift_rows(np.zeros(sub.dyn_offset.shape), shifts)
        second = sub.solve()
        assert first.status is second.status is SubproblemStatus.OPTIMAL
        out.append((second, dict(sub.screen_stats)))
    (a, stats), (b, _) = out
    assert stats["re_solves"] >= 1
    np.testing.assert_allclose(a.Xh, b.Xh, atol=1e-6)
    np.testing.assert_allclose(a.Uh, b.Uh, atol=1e-6)
    assert a.cost == pytest.approx(b.cost, rel=1e-6, abs=1e-8)
    assert a.vb_l1 == pytest.approx(b.vb_l1, rel=1e-5, abs=1e-8)


def test_screening_converges_to_the_same_plan() -> None:
    """The unicycle among obstacles to convergence with screening on and off,
    Clarabel at its defaults: the same iterations, T_f and cost. The last
    step predicts a decrease of 5e-12 of the normalized cost, which one run
    accepts and the other refuses (the sign of rounding): X then differs by
    that step, 1.0e-5, along a valley where the cost moves by 1e-11."""
    problem = unicycle_obstacles.make()
    settings = ptr.Settings(verbose=False)
    a = ptr.Solver(problem, settings).solve()
    b = ptr.Solver(problem, dataclasses.replace(settings, screen_rows=False)).solve()
    assert a.converged and b.converged
    assert a.iterations == b.iterations
    assert a.tf == pytest.approx(b.tf, rel=1e-8)
    assert a.cost == pytest.approx(b.cost, rel=1e-9)
    assert a.violation <= 1e-6 and b.violation <= 1e-6
    np.testing.assert_allclose(a.X, b.X, atol=5e-5)
