"""The UGV problem (26) with its constraints along the continuous trajectory:
window layout, guess, build, and the converged reference plan checked
independently at its nodes and, by dense SciPy integration, between them."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ptr
from problems.monitoring.mission import integrate_interval
from problems.monitoring.scenario import load_scenario
from problems.monitoring.uav import CASE_STUDY
from problems.monitoring.ugv import (
    UGV_SETTINGS,
    final_heading_constraint,
    launch_flight_bound,
    obstacle_margin,
    rendezvous_points,
    ugv_guess,
    ugv_problem,
    window_duration,
    window_layout,
)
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
    # the guess is integrated (the bicycle under its inputs), its end met to rounding
    np.testing.assert_allclose(g.X[-1], scenario.ugv_final, atol=1e-6)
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
    assert result.p.shape == (18,)  # gamma_e / gamma_max per target


def test_obstacle_margin_bounds_the_sagitta(scenario) -> None:
    assert obstacle_margin(scenario, 0, 300.0) == 0.0
    # 7 points in a 300 s interval at 10 m/s: chords of 375 m; the sharpest
    # obstacle end has radius 600^2 / 1200 = 300 m: sagitta 375^2 / 2400.
    assert obstacle_margin(scenario, 7, 300.0) == pytest.approx(375.0**2 / (8 * 300.0) + 2.0)


@pytest.fixture(scope="module")
def reference(scenario, law):
    layout = window_layout(scenario, law)
    problem = ugv_problem(scenario, law, layout)
    result = ptr.Solver(problem, UGV_SETTINGS).solve()
    return layout, problem, result


def test_reference_plan_converges_and_holds_at_the_nodes(scenario, law, reference) -> None:
    layout, problem, result = reference
    assert result.converged, result.message
    X, U, t = result.X, result.U, result.t
    np.testing.assert_allclose(X[0], scenario.ugv_start, atol=1e-6)
    np.testing.assert_allclose(X[-1, [0, 1, 3]], scenario.ugv_final[[0, 1, 3]], atol=1e-6)
    assert abs(math.remainder(X[-1, 2] - scenario.ugv_final[2], 2 * math.pi)) <= 1e-6  # an angle
    assert t[0] == scenario.T0 and np.all(np.diff(t) > 0)
    assert np.all(X[:, 3] >= -1e-7) and np.all(X[:, 3] <= scenario.ugv_v_max * (1 + 1e-7))
    assert np.all(np.abs(U[:, 0]) <= scenario.ugv_a_max * (1 + 1e-7))
    assert np.all(np.abs(U[:, 1]) <= scenario.ugv_steer_max * (1 + 1e-7))
    for i, ob in enumerate(scenario.obstacles):
        assert np.all(ob.level(X[:, :2]) >= 1 - 1e-6), f"a node is inside obstacle {i}"
    gamma = result.p * scenario.uav.gamma_max
    assert np.all(gamma <= scenario.uav.gamma_max * (1 + 1e-7))
    for c, (k1, k2) in zip(scenario.clusters, layout.windows, strict=True):
        assert t[k2] - t[k1] >= scenario.T_min * (1 - 1e-7)
        for j, q in zip(c.target_ids, c.targets, strict=True):
            for k in range(k1, k2 + 1):
                assert law.in_R_K(q, gamma[j], X[k, :2], tol=1e-6), f"node {k} outside R_K of target {j}"
    # SciPy, restarted at every node, reaches the next node within 0.1 m,
    # 1e-4 rad and 1e-4 m/s (the plan checker allows 1 m, 0.01 rad, 0.05 m/s).
    prop = propagate(problem.dynamics, t, X, U, result.p, single_shooting=False)
    assert np.max(np.abs(prop.error[:, :2])) <= 0.1
    assert np.max(np.abs(prop.error[:, 2:])) <= 1e-4


def test_reference_plan_holds_between_the_nodes(scenario, law, reference) -> None:
    """Dense SciPy integration of every interval: speed within [0, v_max],
    outside every obstacle, and inside every rendezvous set during the windows."""
    layout, _, result = reference
    t, X, U = result.t, result.X, result.U
    gamma = result.p * scenario.uav.gamma_max
    window_of = {}
    for c, (k1, k2) in zip(scenario.clusters, layout.windows, strict=True):
        for k in range(k1, k2):
            window_of[k] = c
    worst_speed, worst_level, worst_set = 0.0, np.inf, 0.0
    for k in range(scenario.N):
        sol = integrate_interval(t, X, U, k, scenario.ugv_wheelbase)
        states = sol(np.linspace(t[k], t[k + 1], 400)).T
        worst_speed = max(worst_speed, np.max(states[:, 3] - scenario.ugv_v_max), np.max(-states[:, 3]))
        for ob in scenario.obstacles:
            worst_level = min(worst_level, float(np.min(ob.level(states[:, :2]))))
        if k in window_of:
            c = window_of[k]
            for j, q in zip(c.target_ids, c.targets, strict=True):
                d = states[:, :2] - q
                ve = np.einsum("ni,ij,nj->n", d, law.P_e[:2, :2], d) / gamma[j]
                vc = np.einsum("ni,ij,nj->n", d, law.P_c[:2, :2], d)
                worst_set = max(worst_set, float(np.max(ve)) - 1, float(np.max(vc)) - 1)
    assert worst_speed <= 0.05  # m/s, the plan checker's slack
    assert worst_level >= 1.0  # outside every (true) ellipse
    assert worst_set <= 1e-3  # relative, the plan checker's slack


def test_track_for_the_launch_interpolates_the_ugv_to_millimetres(scenario, reference) -> None:
    """``UgvPlan.track``'s 200 samples (node times, time and velocity
    variation) under the launch's Hermite interpolant, against the dense
    integration, over the first two windows' span (a window, the drive and its
    turns, the next window): far inside the checker's 1 m and 0.05 m/s."""
    from problems.monitoring.launch import hermite
    from problems.monitoring.mission import UgvPlan

    layout, _, result = reference
    plan = UgvPlan(result.t, result.X, result.U, layout.windows, np.zeros(len(scenario.targets)), result, 0.0,
                   scenario.ugv_wheelbase)
    (k1, _), (_, k2b) = plan.windows[0], plan.windows[1]
    t_lo, t_hi = float(plan.t[k1]), float(plan.t[k2b])
    times, P, V = plan.track(t_lo, t_hi, 200)
    assert times.size == 200 and np.all(np.diff(times) > 0) and times[0] == t_lo and times[-1] == t_hi
    inside = plan.t[(plan.t > t_lo) & (plan.t < t_hi)]
    assert np.all(np.isin(inside, times))
    dense = np.linspace(t_lo, t_hi, 20_000)
    truth = plan.states_at(dense)
    v_true = np.column_stack([truth[:, 3] * np.cos(truth[:, 2]), truth[:, 3] * np.sin(truth[:, 2])])
    p_h, v_h = hermite(times, P, V, dense, xp=np)
    assert np.max(np.linalg.norm(p_h - truth[:, :2], axis=1)) < 0.05
    assert np.max(np.linalg.norm(v_h - v_true, axis=1)) < 0.01


def test_the_former_parts_can_be_switched_on_for_comparison(scenario, law) -> None:
    layout = window_layout(scenario, law)
    with pytest.raises(ValueError, match="guess must be"):
        ugv_problem(scenario, law, layout, guess="straight")
    with pytest.raises(ValueError, match="obstacles must be"):
        ugv_problem(scenario, law, layout, obstacles="none")
    former = ugv_problem(scenario, law, layout, guess="polyline", obstacles="sagitta")
    names = [c.name for c in former.nonconvex_constraints]
    assert [n for n in names if n.startswith("obstacle")] == ["obstacle_0", "obstacle_1", "obstacle_2"]
    assert all(c.between_nodes == 7 for c in former.nonconvex_constraints if c.name.startswith("obstacle"))
    g = former.guess({})
    assert np.all(g.U == 0.0)  # the polyline guess: zero inputs, not integrated
    default = ugv_problem(scenario, law, layout)
    assert default.nonconvex_constraints[0].name == "obstacles"  # one keep-out, per interval


def test_launch_flight_bound_reaches_the_target_from_anywhere_in_R_K(scenario, law) -> None:
    """The bound's flight, integrated step by step from the farthest position of
    R_K(p_m, gamma_max) with the UGV's top speed pointing away from the target,
    stops at the target within the bound, inside the UAV's bounds (4)."""
    uav = scenario.uav
    angles = np.linspace(0.0, 2.0 * np.pi, 3601)
    far = 0.0
    for phi in angles:  # the largest distance along each direction that both slices (16) admit
        d = np.array([np.cos(phi), np.sin(phi)])
        r_c = 1.0 / np.sqrt(d @ law.P_c[:2, :2] @ d)
        r_e = np.sqrt(uav.gamma_max / (d @ law.P_e[:2, :2] @ d))
        far = max(far, min(r_c, r_e))
    dt = 1e-3
    x, v, t = far, scenario.ugv_v_max, 0.0  # distance from the target, velocity away from it
    while v > 0.0:  # brake
        v, x, t = v - uav.a_max * dt, x + v * dt, t + dt
    u, braking = 0.0, False  # speed towards the target: accelerate, cruise, brake in time to stop at it
    while not (braking and u <= 0.0):
        braking = braking or u**2 / (2.0 * uav.a_max) >= x
        a = -uav.a_max if braking else (uav.a_max if u < uav.v_max else 0.0)
        u = min(u + a * dt, uav.v_max)
        x, t = x - max(u, 0.0) * dt, t + dt
        assert t < 1e4
    assert t <= launch_flight_bound(scenario, law) + 0.05
    assert abs(x) < 1.0


def test_windows_last_long_enough_for_a_launch_and_the_recovery(scenario, law) -> None:
    """T_w = max(T_min, T_rec + launch bound): the scenario's T_min where it is
    longer (the reference), the recovery plus a launch where it is not; the
    guess of a short-T_min scenario already gives every window that long."""
    assert window_duration(scenario, law) == scenario.T_min
    short = dataclasses.replace(scenario, T_min=300.0)
    T_w = window_duration(short, law)
    assert T_w == pytest.approx(law.T_rec + launch_flight_bound(short, law))
    assert T_w > 300.0
    problem = ugv_problem(short, law, window_layout(short, law))
    guess = problem.guess(problem.constant_values())
    for k1, k2 in window_layout(short, law).windows:
        assert float(np.sum(guess.s[k1:k2])) >= T_w - 1e-6


def test_the_final_heading_holds_up_to_whole_turns(scenario, law) -> None:
    """(26)'s final heading is an angle: the default constraint is met at
    ``theta_f + 2 pi k`` for every ``k`` and nowhere else, the boundary value
    leaves the heading free; ``final_heading="turns"`` keeps the former
    boundary value (the guess's unwrapped heading)."""
    con = final_heading_constraint(0.7, 30)
    assert list(con.nodes) == [30] and con.kind is ptr.ConstraintKind.EQUALITY

    def residual(theta: float) -> float:
        return float(np.max(np.abs(np.asarray(con.fn(np.array([0.0, 0.0, theta, 0.0]), np.zeros(2), None, {})))))

    for k in (-2, -1, 0, 1, 3):
        assert residual(0.7 + 2 * math.pi * k) <= 1e-12
    for off in (0.3, -1.0, math.pi, 2 * math.pi - 0.2):  # the chord between the headings, in the max norm
        assert residual(0.7 + off) >= 2 * abs(math.sin(off / 2)) / math.sqrt(2) - 1e-12 > 0.1
    layout = window_layout(scenario, law)
    default = ugv_problem(scenario, law, layout)
    assert np.isnan(default.final_state[2]) and np.all(np.isfinite(default.final_state[[0, 1, 3]]))
    assert default.nonconvex_constraints[-1].name == "final_heading"
    turns = ugv_problem(scenario, law, layout, final_heading="turns")
    assert math.remainder(turns.final_state[2] - scenario.ugv_final[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert "final_heading" not in [c.name for c in turns.nonconvex_constraints]
    with pytest.raises(ValueError, match="final_heading must be 'modulo' or 'turns', not 'free'"):
        ugv_problem(scenario, law, layout, final_heading="free")
