"""IPOPT's certificate of a scenario's UGV problem (26)
(``benchmarks.ipopt_certify``): its starts, the transcriptions it solves,
a small feasible scenario certified (the answer re-checked here) and an
infeasible one refused. Needs casadi (the ``peers`` extra); the solves are
``slow``."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from problems.monitoring.generate import _reference
from problems.monitoring.scenario import parse_scenario

casadi = pytest.importorskip("casadi")


def _small(**changes) -> dict:
    """Two clusters, one thin obstacle across the first leg, N = 20, two
    nodes per window, a start heading and speed, a final state facing back,
    T0 != 0."""
    data = copy.deepcopy(_reference())
    data.update(name="small", T0=1234.5)
    data["ugv"].update(start=[0.0, 0.0, 2.5, 4.0], final=[9000.0, 3000.0, -2.8, 0.0])
    data["planner"].update(intervals=20, window_nodes=2)
    data["clusters"] = [{"targets": [[3500.0, 2500.0], [3900.0, 2200.0]]}, {"targets": [[6500.0, -500.0]]}]
    data["obstacles"] = [{"center": [1800.0, 1200.0], "semi_axes": [900.0, 300.0], "angle_deg": 123.0}]
    for key, value in changes.items():
        data[key] = value
    return data


def test_unwrapped_headings_follow_the_path_from_the_start_heading() -> None:
    import ptr
    from benchmarks.ipopt_certify import _unwrapped

    # a path heading west (pi) from a start heading of -3.0 (also about west)
    X = np.zeros((5, 4))
    X[:, 0] = [0.0, -100.0, -200.0, -300.0, -400.0]
    X[:, 2] = [-3.0, math.pi, math.pi, math.pi, 0.5]
    g = _unwrapped(ptr.Guess(X=X, U=np.zeros((5, 2)), s=np.ones(4), p=np.zeros(0)), -3.0, 0.5)
    assert g.X[0, 2] == -3.0 and g.X[-1, 2] == 0.5
    np.testing.assert_allclose(g.X[1:4, 2], -math.pi)  # pi, unwrapped next to -3.0


def test_plugin_transcription_is_the_plugins_own() -> None:
    from benchmarks.ipopt_peer import UgvTranscription, ugv_spec
    from problems.monitoring import ugv as ugv_mod

    tr = UgvTranscription.plugin()
    assert tr.between_nodes == ugv_mod.BETWEEN_NODES
    assert tr.rendezvous_points == ugv_mod.rendezvous_constraint_points(ugv_mod.BETWEEN_NODES)
    assert tr.rendezvous_margin == ugv_mod.RENDEZVOUS_MARGIN and tr.margins is None and tr.cap_free_intervals
    node_wise = UgvTranscription.plugin(0)
    assert (node_wise.between_nodes, node_wise.rendezvous_points, node_wise.cap_free_intervals) == (0, 0, False)
    spec = ugv_spec()
    assert spec.label == "UGV (26), reference scenario, 7 points between nodes (15 in the windows)"
    sc = parse_scenario(_small())
    spec = ugv_spec(sc, UgvTranscription(3, 7, 0.0, (50.0,), True))
    assert spec.label == "UGV (26), small, 3 points between nodes (7 in the windows)"
    assert spec.problem.N == 20 and spec.info["scenario"] is sc
    np.testing.assert_array_equal(spec.guess.X[0], sc.ugv_start)


def _assert_plan_meets_the_scenario(sc, cert) -> None:
    """The certified nodes, re-checked from the numbers: start and final
    states, bounds, window durations, obstacles at the nodes, and T_f at
    least what any plan needs."""
    from problems.monitoring import ugv as ugv_mod
    from problems.monitoring.reachable import recovery_law

    X, U, s = cert.X, cert.U, cert.s
    np.testing.assert_allclose(X[0], sc.ugv_start, atol=1e-6)
    np.testing.assert_allclose(X[-1], sc.ugv_final, atol=1e-6)
    assert np.all(X[:, 3] >= -1e-7) and np.all(X[:, 3] <= sc.ugv_v_max + 1e-7)
    assert np.all(np.abs(U[:, 0]) <= sc.ugv_a_max + 1e-7) and np.all(np.abs(U[:, 1]) <= sc.ugv_steer_max + 1e-7)
    layout = ugv_mod.window_layout(sc, recovery_law(sc.uav))
    for k1, k2 in layout.windows:
        assert np.sum(s[k1:k2]) >= sc.T_min - 1e-6
    for ob in sc.obstacles:
        assert np.all(ob.level(X[:, :2]) >= 1.0 - 1e-6)
    duration = cert.T_f - sc.T0
    assert duration == pytest.approx(float(np.sum(s)))
    straight = float(np.linalg.norm(sc.ugv_final[:2] - sc.ugv_start[:2])) / sc.ugv_v_max
    assert duration >= max(straight, len(sc.clusters) * sc.T_min)


@pytest.mark.slow
def test_a_small_feasible_scenario_is_certified_along_the_continuous_trajectory() -> None:
    from benchmarks.ipopt_certify import certify

    sc = parse_scenario(_small())
    cert = certify(sc, wall_per_solve=120.0)
    assert cert.status == "continuous", cert.message
    assert cert.excess["ok"] and cert.excess["obstacle_penetration_m"] <= 1.0
    assert cert.excess["position_m"] <= 1.0 and cert.excess["rendezvous_excess_rel"] <= 1e-3
    assert math.isfinite(cert.T_f_plugin) and cert.T_f_plugin >= cert.T_f - 1e-3 * (cert.T_f - sc.T0)
    _assert_plan_meets_the_scenario(sc, cert)


@pytest.mark.slow
def test_a_cluster_inside_an_obstacle_is_not_certified() -> None:
    from benchmarks.ipopt_certify import certify

    # the second cluster's only target sits in the middle of a disk of radius 1300 m, wider than its
    # rendezvous set (about 980 m): no rendezvous position outside the obstacle
    data = _small()
    data["obstacles"] = [{"center": [6500.0, -500.0], "semi_axes": [1300.0, 1300.0], "angle_deg": 0.0}]
    sc = parse_scenario(data)
    cert = certify(sc, wall_per_solve=20.0, refinements=0)
    assert cert.status == "failed" and math.isnan(cert.T_f) and math.isnan(cert.T_f_plugin)
    assert cert.solves >= 4 and cert.message
