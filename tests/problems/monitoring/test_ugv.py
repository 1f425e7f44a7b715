"""The UGV problem (26), node-wise (work in progress: between-node enforcement
is not built yet): window layout, guess, build, and the converged reference
plan checked independently at its nodes and by SciPy re-integration."""

from __future__ import annotations

import numpy as np
import pytest

import ptr
from problems.monitoring.scenario import load_scenario
from problems.monitoring.uav import CASE_STUDY
from problems.monitoring.ugv import UGV_SETTINGS, rendezvous_points, ugv_guess, ugv_problem, window_layout
from ptr.propagate import propagate


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CASE_STUDY)


def test_rendezvous_points_lie_in_every_targets_R_K(scenario, law) -> None:
    points = rendezvous_points(scenario, law)
    for c, p in zip(scenario.clusters, points, strict=True):
        for q in c.targets:
            assert law.in_R_K(q, scenario.uav.gamma_max, p)


def test_automatic_windows_fit_and_do_not_overlap(scenario, law) -> None:
    layout = window_layout(scenario, law)
    assert len(layout.windows) == len(scenario.clusters)
    last = 0
    for k1, k2 in layout.windows:
        assert k2 - k1 + 1 == scenario.window_nodes
        assert last < k1 and k2 < scenario.N
        last = k2


def test_guess_is_sane(scenario, law) -> None:
    layout = window_layout(scenario, law)
    g = ugv_guess(scenario, layout)
    np.testing.assert_allclose(g.X[0], scenario.ugv_start)
    np.testing.assert_allclose(g.X[-1], scenario.ugv_final)
    assert np.all(g.s > 0) and np.all((g.X[:, 3] >= 0) & (g.X[:, 3] <= scenario.ugv_v_max))
    for ob in scenario.obstacles:
        assert np.all(ob.level(g.X[:, :2]) > 1.0), "a guess node is inside an obstacle"
    for c, (k1, k2) in zip(scenario.clusters, layout.windows, strict=True):
        assert g.s[k1:k2].sum() >= scenario.T_min
        for k in range(k1, k2 + 1):
            for q in c.targets:
                assert law.in_R_K(q, scenario.uav.gamma_max, g.X[k, :2])


def test_problem_builds_as_one_dpp_subproblem(scenario, law) -> None:
    problem = ugv_problem(scenario, law)
    solver = ptr.Solver(problem, ptr.Settings(verbose=False, max_iterations=2))
    assert solver.subproblem.cvx.is_dpp()
    result = solver.solve()
    assert result.iterations == 2 and result.history[0].subproblem.usable
    assert result.extra["gamma"].shape == (18,)


def test_reference_plan_converges_and_holds_at_the_nodes(scenario, law) -> None:
    layout = window_layout(scenario, law)
    problem = ugv_problem(scenario, law, layout)
    result = ptr.Solver(problem, UGV_SETTINGS).solve()
    assert result.converged, result.message
    X, U, t = result.X, result.U, result.t
    np.testing.assert_allclose(X[0], scenario.ugv_start, atol=1e-6)
    np.testing.assert_allclose(X[-1], scenario.ugv_final, atol=1e-6)
    assert t[0] == scenario.T0 and np.all(np.diff(t) > 0)
    assert np.all(X[:, 3] >= -1e-7) and np.all(X[:, 3] <= scenario.ugv_v_max * (1 + 1e-7))
    assert np.all(np.abs(U[:, 0]) <= scenario.ugv_a_max * (1 + 1e-7))
    assert np.all(np.abs(U[:, 1]) <= scenario.ugv_steer_max * (1 + 1e-7))
    for i, ob in enumerate(scenario.obstacles):
        assert np.all(ob.level(X[:, :2]) >= 1 - 1e-6), f"a node is inside obstacle {i}"
    gamma = result.extra["gamma"] * scenario.uav.gamma_max
    assert np.all(gamma <= scenario.uav.gamma_max * (1 + 1e-7))
    for c, (k1, k2) in zip(scenario.clusters, layout.windows, strict=True):
        assert t[k2] - t[k1] >= scenario.T_min * (1 - 1e-7)
        for j, q in zip(c.target_ids, c.targets, strict=True):
            for k in range(k1, k2 + 1):
                assert law.in_R_K(q, gamma[j], X[k, :2], tol=1e-6), f"node {k} outside R_K of target {j}"
    # The inputs, re-integrated by SciPy over the whole horizon, hit every node
    # to within 1e-6 of the 25 km mission (2.5 cm).
    prop = propagate(problem.dynamics, t, X, U, result.p)
    assert np.max(np.abs(prop.error[:, :2])) <= 0.025
    assert np.max(np.abs(prop.error[:, 2:])) <= 1e-6
