"""The trust-region weight adaptation (``Settings.adapt_w_tr``)."""

from __future__ import annotations

import numpy as np
import pytest

import ptr
from ptr.solver import _adapt_weight

SETTINGS = ptr.Settings(w_tr=1.0, w_tr_min=0.25, w_tr_max=4.0, tr_factor=2.0, tr_cosine=0.5)
# crawl: cosine > 0.8 and length ratio > 0.8 (the defaults)


@pytest.mark.parametrize(
    ("step", "last", "w_in", "w_out"),
    [
        ([1.0, 0.0], None, 1.0, 1.0),  # first step: nothing to compare with
        ([-1.0, 0.1], [1.0, 0.0], 1.0, 2.0),  # reversal: oscillation, stiffen
        ([1.0, 0.1], [1.0, 0.0], 1.0, 0.5),  # continuation at the same length: crawl, relax
        ([0.5, 0.05], [1.0, 0.0], 1.0, 1.0),  # continuation, halving: healthy convergence, keep
        ([0.0, 1.0], [1.0, 0.0], 1.0, 1.0),  # orthogonal: keep
        ([-1.0, 0.0], [1.0, 0.0], 4.0, 4.0),  # clamped above
        ([1.0, 0.0], [1.0, 0.0], 0.25, 0.25),  # clamped below
        ([0.0, 0.0], [1.0, 0.0], 1.0, 1.0),  # zero step
    ],
)
def test_adapt_weight_rule(step, last, w_in, w_out) -> None:
    last = None if last is None else np.asarray(last)
    assert _adapt_weight(w_in, np.asarray(step), last, 0.0, SETTINGS) == w_out


def test_inaccurate_linearization_stiffens_and_blocks_relaxing() -> None:
    step, last = np.array([1.0, 0.1]), np.array([1.0, 0.0])
    assert _adapt_weight(1.0, step, last, 0.2, SETTINGS) == 2.0  # error above tr_model_error = 0.1
    assert _adapt_weight(1.0, step, last, 0.05, SETTINGS) == 1.0  # accurate, but not enough to relax
    assert _adapt_weight(1.0, step, None, 0.2, SETTINGS) == 2.0  # even on the first step


def test_fixed_weight_that_oscillates_is_rescued_by_adaptation() -> None:
    """Plain PTR with w_tr = 0.01 oscillates on the brachistochrone and never
    converges; the same start with adaptation converges to the cycloid."""
    problem = ptr.get("brachistochrone")()
    fixed = ptr.Solver(problem, ptr.Settings(w_tr=0.01, adapt_w_tr=False, verbose=False)).solve()
    assert fixed.status is ptr.Status.MAX_ITERATIONS
    adaptive = ptr.Solver(problem, ptr.Settings(w_tr=0.01, verbose=False)).solve()
    assert adaptive.converged
    assert adaptive.tf == pytest.approx(1.801603, rel=1e-4)
    weights = adaptive.trace("w_tr")
    assert weights.max() > 0.01  # it did stiffen somewhere


@pytest.mark.parametrize("w_tr", [1e-3, 1.0, 10.0])
def test_converges_from_starting_weights_over_four_decades(w_tr: float) -> None:
    problem = ptr.get("min_time_double_integrator")(x0=1.0, v0=1.0)
    result = ptr.Solver(problem, ptr.Settings(w_tr=w_tr, verbose=False)).solve()
    assert result.converged, result.message
    assert result.tf == pytest.approx(3.449490, rel=0.01)


def test_input_weights_follow_the_intervals_each_input_acts_over() -> None:
    from ptr.solver import input_weights

    np.testing.assert_allclose(input_weights(np.array([1.0, 3.0])), [0.5, 1.0, 1.5])
    np.testing.assert_allclose(input_weights(np.full(5, 7.0)), np.ones(6))
    # Clipped to [0.25, 4]: inputs next to very short or very long intervals.
    s = np.array([0.01, 1.0, 100.0, 1.0, 1.0])
    long = 50.5 / s.mean()
    np.testing.assert_allclose(input_weights(s), [0.25, 0.25, long, long, 0.25, 0.25])
    assert input_weights(np.array([1.0, 1.0, 1.0, 1.0, 1000.0]))[-1] == 4.0


def test_interval_weighted_input_trust_region_reaches_the_same_optimum() -> None:
    """Minimum-time double integrator on a per-interval mesh, with and without
    ``tr_inputs_by_interval``: both reach the bang-bang optimum t_f = 2."""
    from problems.min_time_double_integrator import make

    problem = make(N=30, time_mode=ptr.TimeMode.FREE_PER_INTERVAL)
    plain = ptr.Solver(problem, ptr.Settings(verbose=False, max_iterations=200)).solve()
    weighted = ptr.Solver(
        problem, ptr.Settings(verbose=False, max_iterations=200, tr_inputs_by_interval=True)
    ).solve()
    assert plain.converged and weighted.converged, (plain.message, weighted.message)
    assert plain.tf == pytest.approx(2.0, rel=2e-3)
    assert weighted.tf == pytest.approx(2.0, rel=2e-3)


def test_tr_inputs_by_interval_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="tr_inputs_by_interval"):
        ptr.Settings(tr_inputs_by_interval=1)


def _goal_inside_an_obstacle() -> ptr.Problem:
    """The unicycle whose fixed goal lies inside a keep-out: no feasible
    trajectory, so the violation at the last node can never vanish."""
    import dataclasses

    from problems import unicycle_obstacles

    base = unicycle_obstacles.make()
    trap = ptr.NonconvexConstraint(
        name="around_goal", fn=unicycle_obstacles.keep_out((10.0, 0.0), 0.5), scale=0.25
    )
    return dataclasses.replace(base, nonconvex_constraints=(*base.nonconvex_constraints, trap))


def test_a_solve_stuck_at_w_tr_max_stops_as_stalled_early() -> None:
    import dataclasses

    # The weight pinned at its maximum: the iterates settle against the trap.
    settings = ptr.Settings(max_iterations=60, w_tr=1.0, w_tr_max=1.0, adapt_w_tr=False, stuck_iterations=10,
                            verbose=False)
    result = ptr.Solver(_goal_inside_an_obstacle(), settings).solve()
    assert result.status is ptr.Status.STALLED
    assert result.iterations == 10
    assert "10 iterations with w_tr = 1" in result.message and result.violation > 0.1
    off = ptr.Solver(_goal_inside_an_obstacle(), dataclasses.replace(settings, stuck_iterations=0)).solve()
    assert off.status is ptr.Status.MAX_ITERATIONS and off.iterations == 60


def test_solve_takes_other_loop_settings_but_not_compiled_ones() -> None:
    import dataclasses

    from problems import unicycle_obstacles

    settings = ptr.Settings(max_iterations=200, verbose=False)
    solver = ptr.Solver(unicycle_obstacles.make(), settings)
    a = solver.solve()
    b = solver.solve(settings=dataclasses.replace(settings, w_tr=0.1))
    assert a.converged and b.converged
    assert a.history[0].w_tr == settings.w_tr and b.history[0].w_tr == 0.1
    assert b.tf == pytest.approx(a.tf, rel=1e-3)
    with pytest.raises(ValueError, match="w_vc"):
        solver.solve(settings=dataclasses.replace(settings, w_vc=10.0))


def test_a_flat_cost_that_is_not_converged_stiffens_the_trust_region() -> None:
    """``tr_stall_iterations``: the cost settles (to ``tol_cost``) long before
    an unreachable defect tolerance; every 5 such iterations the weight is
    multiplied by ``tr_factor``, and not without the rule."""
    import dataclasses

    from problems import unicycle_obstacles

    base = ptr.Settings(max_iterations=60, w_tr=1.0, tol_cost=1e-3, tol_defect=0.0, adapt_w_tr=False, verbose=False)
    plain = ptr.Solver(unicycle_obstacles.make(), base).solve()
    stiff = ptr.Solver(unicycle_obstacles.make(), dataclasses.replace(base, tr_stall_iterations=5)).solve()
    assert {r.w_tr for r in plain.history} == {base.w_tr}
    w = np.array([r.w_tr for r in stiff.history])
    rises = np.flatnonzero(w[1:] > w[:-1])
    assert rises.size >= 3
    assert np.all(np.diff(rises) >= 5)  # at most once per 5 iterations
    assert np.allclose(w[rises + 1] / w[rises], base.tr_factor)
