"""The acceptance test and the trust-region rule (``ptr.TrustRegion``), and what they guarantee in a solve."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ptr
from problems import min_time_double_integrator

RULE = ptr.TrustRegion(w_tr=1.0, accept=0.1, shrink=0.25, grow=0.75, factor=2.0, w_tr_min=0.25, w_tr_max=8.0)


@pytest.mark.parametrize(
    ("rho", "w_in", "accepted", "w_out"),
    [
        (-1.0, 1.0, False, 4.0),  # the model lied: refuse, stiffen by factor**2
        (float("nan"), 1.0, False, 4.0),  # a NaN ratio is a refusal, never an acceptance
        (0.05, 1.0, False, 4.0),  # below accept
        (0.1, 1.0, True, 2.0),  # accepted, but poor: stiffen
        (0.5, 1.0, True, 1.0),  # keep
        (0.9, 1.0, True, 0.5),  # the model was accurate: relax
        (2.0, 1.0, True, 0.5),  # better than predicted: relax
        (0.9, 0.25, True, 0.25),  # clamped below
        (-1.0, 4.0, False, 8.0),  # clamped above
    ],
)
def test_judge_buckets(rho: float, w_in: float, accepted: bool, w_out: float) -> None:
    assert RULE.judge(rho, w_in)[:2] == (accepted, w_out)


def test_curvature_is_relaxed_only_at_the_least_weight_and_restored_by_a_poor_step() -> None:
    assert RULE.judge(0.9, 1.0, 1.0)[2] == 1.0  # the weight relaxes first
    assert RULE.judge(0.9, 0.25, 1.0)[2] == 0.5  # at w_tr_min: the curvature does
    assert RULE.judge(0.5, 0.25, 0.5)[2] == 0.5  # kept
    assert RULE.judge(0.2, 0.25, 0.5)[2] == 1.0  # poor: back in full
    assert RULE.judge(-1.0, 0.25, 0.5)[2] == 1.0


def test_the_non_monotone_test_accepts_at_shrink_with_the_weight_of_a_poor_step() -> None:
    assert RULE.nonmonotone(0.25, 1.0) == (True, 2.0, 1.0)  # accepted as a poor step: stiffen by factor
    assert RULE.nonmonotone(0.24, 1.0) == (False, 4.0, 1.0)  # refused: as the ratio test refuses
    assert RULE.nonmonotone(float("nan"), 1.0)[0] is False
    assert RULE.nonmonotone(1.0, 8.0) == (True, 8.0, 1.0)  # clamped above
    assert dataclasses.replace(RULE, memory=0).nonmonotone(1.0, 1.0)[0] is False  # memory 0: the monotone test


def test_second_order_correction_is_tried_below_grow_only() -> None:
    assert RULE.wants_correction(0.5) and RULE.wants_correction(float("nan"))
    assert not RULE.wants_correction(0.75)
    assert not dataclasses.replace(RULE, second_order_correction=False).wants_correction(0.0)


@pytest.mark.parametrize(
    ("kw", "pattern"),
    [
        ({"w_tr": 0.0}, r"TrustRegion.w_tr must be a float > 0, got 0.0"),
        ({"factor": 1.0}, r"TrustRegion.factor must be > 1"),
        ({"w_tr": 1e-9}, r"TrustRegion.w_tr must lie in \[w_tr_min, w_tr_max\]"),
        ({"accept": 0.5, "shrink": 0.25}, r"0 <= accept < shrink < grow < 1"),
        ({"grow": 1.5}, r"0 <= accept < shrink < grow < 1"),
        ({"second_order_correction": 1}, r"second_order_correction must be a bool"),
        ({"memory": -1}, r"TrustRegion.memory must be an int >= 0, got -1"),
        ({"memory": 2.0}, r"TrustRegion.memory must be an int >= 0, got 2.0"),
        ({"dilation": -1.0}, r"TrustRegion.dilation must be a float >= 0, got -1.0"),
        ({"final_time": float("nan")}, r"TrustRegion.final_time must be a float >= 0, got nan"),
    ],
)
def test_trust_region_rejects_bad_values(kw: dict, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        ptr.TrustRegion(**kw)


@pytest.mark.parametrize("memory", [0, ptr.TrustRegion().memory])
def test_every_accepted_step_decreases_the_true_merit_and_refusals_keep_the_reference(memory: int) -> None:
    """On the unicycle around obstacles: each step the ratio test accepted
    (after the first, which leaves a guess off the convex constraints)
    lowered the nonlinear merit function; each one it refused had rho below
    the threshold, and was either taken by the non-monotone test (never with
    ``memory = 0``; only a step that met its linearization, and the weight
    stiffened as for a poor step) or refused, the next subproblem being
    solved about the same reference with a stiffer weight."""
    problem = ptr.get("unicycle_obstacles")()
    rule = ptr.TrustRegion(memory=memory)
    solver = ptr.Solver(problem, ptr.Settings(trust_region=rule, verbose=False))
    result = solver.solve()
    assert result.converged, result.message
    settings = solver.settings
    for before, after in zip(result.history, result.history[1:], strict=False):
        if before.accepted and not before.nonmonotone and np.isfinite(before.rho):
            assert before.actual > 0 and before.rho >= rule.accept
        if before.nonmonotone:
            assert memory > 0 and before.accepted and not before.rho >= rule.accept
            assert before.vc <= settings.tol_virtual and before.vb <= settings.tol_virtual
            assert after.w_tr == pytest.approx(min(before.w_tr * rule.factor, rule.w_tr_max))
        if not before.accepted:
            assert not before.rho >= rule.accept
            assert after.w_tr == pytest.approx(min(before.w_tr * rule.factor**2, rule.w_tr_max))
    assert result.accepted == sum(r.accepted for r in result.history)


def test_the_non_monotone_test_takes_refused_steps_in_a_flat_valley_and_keeps_the_optimum() -> None:
    """Dubins' car (problems/zoo.py): the monotone test refuses steps whose
    merit rose by a few times their predicted decrease; the default rule takes
    some of them (marked in the history) and reaches the same certified
    optimum in fewer iterations; ``memory = 0`` takes none."""
    from problems.zoo import by_name

    case = by_name("dubins_car")
    solver = ptr.Solver(case.problem(), ptr.Settings(verbose=False))
    default = solver.solve()
    monotone = solver.solve(settings=dataclasses.replace(solver.settings,
                                                         trust_region=ptr.TrustRegion(memory=0)))
    assert default.converged and monotone.converged
    assert any(r.nonmonotone for r in default.history)
    assert not any(r.nonmonotone for r in monotone.history)
    for result in (default, monotone):
        assert case.relative_error(result.cost) < 1e-6
    assert default.iterations < monotone.iterations


@pytest.mark.parametrize("w_tr", [1e-4, 1e-2, 1.0, 100.0])
def test_converges_from_starting_weights_over_six_decades(w_tr: float) -> None:
    problem = min_time_double_integrator.make(x0=1.0, v0=1.0)
    settings = ptr.Settings(trust_region=ptr.TrustRegion(w_tr=w_tr), verbose=False)
    result = ptr.Solver(problem, settings).solve()
    assert result.converged, result.message
    assert result.tf == pytest.approx(3.449490, rel=0.01)


def test_the_rule_adapts_the_weight_in_both_directions() -> None:
    """From a stiff start the weight relaxes on accurate steps; it is never outside its range."""
    problem = ptr.get("brachistochrone")()
    rule = ptr.TrustRegion(w_tr=10.0)
    result = ptr.Solver(problem, ptr.Settings(trust_region=rule, verbose=False)).solve()
    assert result.converged, result.message
    weights = result.trace("w_tr")
    assert weights.min() < 10.0
    assert np.all((weights >= rule.w_tr_min) & (weights <= rule.w_tr_max))
    assert result.tf == pytest.approx(1.801603, rel=1e-5)


def test_second_order_correction_changes_steps_not_the_answer() -> None:
    problem = ptr.get("brachistochrone")()
    with_soc = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    plain = ptr.Solver(problem, ptr.Settings(trust_region=ptr.TrustRegion(second_order_correction=False),
                                             verbose=False)).solve()
    assert with_soc.converged and plain.converged
    assert any(r.corrected for r in with_soc.history)
    assert not any(r.corrected for r in plain.history)
    assert with_soc.tf == pytest.approx(plain.tf, rel=1e-6)


def test_curvature_changes_steps_not_the_answer() -> None:
    """Without the curvature term (first-order PTR) the unicycle needs more
    iterations to the same optimum."""
    problem = ptr.get("unicycle_obstacles")()
    second = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    first = ptr.Solver(problem, ptr.Settings(curvature=False, verbose=False)).solve()
    assert second.converged and first.converged, (second.message, first.message)
    assert second.cost == pytest.approx(first.cost, rel=1e-6)
    assert second.iterations < first.iterations


def test_solve_takes_another_rule_but_not_compiled_settings() -> None:
    problem = min_time_double_integrator.make(1.0, 0.0, N=20)
    solver = ptr.Solver(problem, ptr.Settings(verbose=False))
    other = solver.solve(settings=dataclasses.replace(solver.settings, trust_region=ptr.TrustRegion(w_tr=1.0)))
    assert other.converged
    assert other.history[0].w_tr == 1.0
    with pytest.raises(ValueError, match=r"w_vc = 1\.0 differs from the 100\.0 the solver was compiled with"):
        solver.solve(settings=dataclasses.replace(solver.settings, w_vc=1.0))
    assert "curvature" in ptr.settings.COMPILED_FIELDS and "trust_region" not in ptr.settings.COMPILED_FIELDS


def test_a_refused_step_at_the_largest_weight_stops_as_stalled() -> None:
    """An equality no input can meet (x(1)^2 = -1): the infeasibility cannot
    fall, and the solve stops as STALLED rather than running to max_iterations."""
    import cvxpy as cp

    N, T = 6, 1.0
    problem = ptr.Problem(
        name="impossible", nx=1, nu=1, N=N, dynamics=lambda x, u, p, c: u,
        guess=lambda c: ptr.Guess(X=np.zeros((N + 1, 1)), U=np.zeros((N + 1, 1)), s=np.full(N, T / N),
                                  p=np.zeros(0)),
        time_mode=ptr.TimeMode.FIXED, final_time=T, u_bounds=(np.array([-1.0]), np.array([1.0])),
        initial_state=np.array([0.5]), convex_cost=lambda v: cp.sum_squares(v.U),
        nonconvex_constraints=(ptr.NonconvexConstraint(name="impossible", fn=lambda x, u, p, c: x[0] ** 2 + 1.0,
                                                       nodes=[-1], kind=ptr.ConstraintKind.EQUALITY),),
    )
    result = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    assert result.status is ptr.Status.STALLED, result.message
    assert result.iterations < ptr.Settings().max_iterations
    assert result.violation > 0.5


def _near_solution_state(defect: float):
    """A PTR state of the min-time double integrator with a normalized cost of
    1, the starting weight, and a reference whose defect is ``defect``."""
    from ptr.merit import Infeasibility

    solver = ptr.Solver(min_time_double_integrator.make(1.0, 1.0, N=8), ptr.Settings(verbose=False))
    settings = solver.settings
    state = solver.init(solver.problem.constant_values(), None, settings)
    state = state._replace(cost=1.0, cost_scale=1.0, w_tr=settings.trust_region.w_tr,
                           infeas=Infeasibility(defect, defect, 0.0, 0.0))
    return state, settings, Infeasibility


@pytest.mark.parametrize(
    ("predicted", "merit_change", "trial_defect", "vc", "taken", "why"),
    [
        (1e-12, 1e-12, 1e-7, 0.0, True, "settled, at noise, meets its rows, closer to feasibility"),
        (1e-8, 1e-12, 1e-7, 0.0, False, "a real decrease is still predicted: the ratio's verdict stands"),
        (1e-12, 1e-6, 1e-7, 0.0, False, "the merit rises by more than the stopping test's noise"),
        (1e-12, 1e-12, 1e-7, 1e-3, False, "it needs virtual control: the linearization cannot reach feasibility"),
        (1e-12, 1e-12, 1e-5, 0.0, False, "it moves away from feasibility"),
    ],
)
def test_a_refused_step_at_the_stopping_tests_scale(predicted, merit_change, trial_defect, vc, taken, why) -> None:
    """The near-feasible acceptance (``ptr.solver.takes_refused_step``): at the
    stopping test's own scale a refused step is taken only when each of its
    conditions holds (the reference's defect is 2e-6, twice the tolerance tol_defect)."""
    from ptr.solver import takes_refused_step

    state, settings, Infeasibility = _near_solution_state(2e-6)
    trial = Infeasibility(trial_defect, trial_defect, 0.0, 0.0)
    assert takes_refused_step(predicted, merit_change, state, trial, vc, 0.0, settings) is taken, why


def test_a_stiffened_trust_region_is_no_stationary_point_for_the_rule() -> None:
    """A small predicted decrease that a stiff trust region forced does not count as settled."""
    from ptr.solver import takes_refused_step

    state, settings, Infeasibility = _near_solution_state(2e-6)
    trial = Infeasibility(1e-7, 1e-7, 0.0, 0.0)
    assert takes_refused_step(1e-12, 0.0, state, trial, 0.0, 0.0, settings)
    stiff = state._replace(w_tr=1e4 * settings.trust_region.w_tr)
    assert not takes_refused_step(1e-12, 0.0, stiff, trial, 0.0, 0.0, settings)


def test_the_dilation_term_weighs_a_step_by_the_mean_dilation_not_the_bounds() -> None:
    """``with_dilation_term``: changing one interval's dilation by the
    fraction r of the mean dilation costs ``dilation * r^2`` in the scaled
    variable, whatever the dilation's scaling (its bounds) and whatever that
    interval's own dilation (an interval at zero is not frozen)."""
    from ptr.curvature import with_dilation_term

    s_ref = np.array([0.0, 1.0, 2.0, 5.0])  # mean 2
    base = (np.ones((5, 2)), np.ones((5, 1)), np.full(4, 0.5), np.zeros(0))
    for s_scale in (0.1, 7.0):
        Wx, Wu, Ws, Wp = with_dilation_term(base, s_ref, s_scale, weight=10.0)
        assert Wx is base[0] and Wu is base[1] and Wp is base[3]
        ds = 0.25 * 2.0  # a quarter of the mean dilation
        np.testing.assert_allclose((Ws - 0.5) * (ds / s_scale) ** 2, 10.0 * 0.25**2)


def test_the_final_time_terms_keep_the_first_steps_from_collapsing_it() -> None:
    """Minimum time from (0.5, 2) (the zoo's double integrator, moving away
    from the target): from the straight-line guess the first linearization
    offers a final time at its lower bound. Without a trust term of the time
    of its own (``dilation = final_time = 0``) PTR takes that step and stops
    STALLED at an infeasible stationary point of the l1 merit (the virtual
    control in use); that is the default (both terms off). The final time's
    rank-one term (``final_time = 3`` or 10) or the per-interval dilation
    term (``dilation = 10``) each lead it to the certified optimum. Fixed-time problems are
    unaffected (both terms weigh the dilation only)."""
    from problems.zoo import by_name

    def with_terms(settings: ptr.Settings, dilation: float, final_time: float) -> ptr.Settings:
        return dataclasses.replace(settings, trust_region=dataclasses.replace(
            settings.trust_region, dilation=dilation, final_time=final_time))

    assert ptr.TrustRegion().dilation == 0.0 and ptr.TrustRegion().final_time == 0.0
    case = by_name("double_integrator_+0.5_+2")
    solver = ptr.Solver(case.problem(), ptr.Settings(verbose=False))
    without = solver.solve(settings=with_terms(solver.settings, 0.0, 0.0))
    assert without.status is ptr.Status.STALLED
    assert without.history[-1].vc > solver.settings.tol_virtual
    with pytest.raises(ValueError, match=r"TrustRegion.final_time = 3.0 needs the term in the subproblem"):
        solver.solve(settings=with_terms(solver.settings, 0.0, 3.0))  # built without the term
    timed = ptr.Solver(case.problem(), with_terms(ptr.Settings(verbose=False), 0.0, 3.0))
    runs = {(0.0, 3.0): timed.solve(), (0.0, 10.0): timed.solve(settings=with_terms(timed.settings, 0.0, 10.0)),
            (10.0, 0.0): solver.solve(settings=with_terms(solver.settings, 10.0, 0.0))}
    for terms, on in runs.items():
        assert on.converged, (terms, on.message)
        assert case.relative_error(on.cost) < 1e-6, terms
    assert [r.cost for r in solver.solve().history] == [r.cost for r in without.history]
    fixed = by_name("lq_oscillator_min_energy")
    fixed_solver = ptr.Solver(fixed.problem(), ptr.Settings(verbose=False))
    off = fixed_solver.solve(settings=with_terms(fixed_solver.settings, 0.0, 0.0))
    for terms in ((10.0, 0.0), (0.0, 10.0), (30.0, 30.0)):
        on = fixed_solver.solve(settings=with_terms(fixed_solver.settings, *terms))
        assert [r.cost for r in on.history] == [r.cost for r in off.history], terms


def test_the_final_time_term_charges_the_total_only() -> None:
    """``final_time_weight``: the rank-one term ``c (sum s_hat - sum s_hat_ref)^2``
    charges a change of every interval by the fraction r of its dilation
    ``final_time * N * r^2``, what the per-interval dilation term charges for
    it, whatever the scaling; time moved between intervals is free."""
    from ptr.curvature import final_time_weight, with_dilation_term

    s_ref = np.array([1.0, 1.0, 1.0, 1.0])
    for s_scale in (0.1, 7.0):
        c = final_time_weight(s_ref, s_scale, 10.0)
        r = 0.25
        dsh = r * s_ref / s_scale  # every interval by r, in scaled units
        np.testing.assert_allclose(c * np.sum(dsh) ** 2, 10.0 * s_ref.size * r**2)
        base = (np.ones((5, 2)), np.ones((5, 1)), np.zeros(4), np.zeros(0))
        Ws = with_dilation_term(base, s_ref, s_scale, weight=10.0)[2]
        np.testing.assert_allclose(np.sum(Ws * dsh**2), c * np.sum(dsh) ** 2)
        moved = np.array([1.0, -1.0, 0.5, -0.5]) / s_scale
        assert c * np.sum(moved) ** 2 == 0.0
