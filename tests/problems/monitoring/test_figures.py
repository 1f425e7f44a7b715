"""Figs. 3, 4, 5 draw from a small synthetic plan: valid PNGs, written atomically, robust to gaps."""

from __future__ import annotations

import copy
import math
import os

import numpy as np
import pytest

from problems.monitoring.figures import (
    default_speed_sortie,
    default_zoom_targets,
    figure3,
    figure4,
    figure5,
    integrate_uav_leg,
    integrate_ugv,
    rendezvous_boundary,
    write_figures,
)
from problems.monitoring.scenario import Scenario, parse_scenario

PE = np.diag([0.00625, 0.00625, 3.1, 3.1])
PC = np.diag([1e-6, 1e-6, 0.0032, 0.0032])


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    data = {
        "format": "ptr-mission-scenario/1", "name": "figures-test", "T0": 0.0,
        "ugv": {"wheelbase": 2.0, "v_max": 10.0, "a_max": 1.0, "steer_max_deg": 5.0,
                "start": [0.0, 0.0, 0.0, 10.0], "final": [4000.0, 0.0, 0.0, 10.0]},
        "uav": {"count": 2, "v_max": 25.0, "a_max": 10.0, "c1": 0.2, "c2": 1.0, "alpha": 0.025, "epsilon": 1e-4,
                "gamma_max": 6000.0, "energy_max": 18000.0, "monitor_reserve": 3000.0},
        "planner": {"intervals": 4, "window_nodes": 3, "T_min": 200.0, "w_time": 1.0, "w_input": 0.02,
                    "w_gamma": 200.0},
        "recovery": {"w_time": 1.0, "w_energy": 0.1},
        "launch": {"w_time": 1.0, "w_energy": 0.0},
        "obstacles": [{"center": [1000.0, 1500.0], "semi_axes": [300.0, 200.0], "angle_deg": 30.0}],
        "clusters": [{"targets": [[2000.0, 300.0], [2200.0, -300.0]]}],
    }
    return parse_scenario(data)


def _leg(p0, p1, t0: float, T: float, m: int = 11) -> dict:
    """A smoothstep flight from p0 to p1 at rest at both ends (cubic position, linear acceleration)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    s = np.linspace(0.0, 1.0, m)[:, None]
    p = p0 + (p1 - p0) * (3 * s**2 - 2 * s**3)
    v = (p1 - p0) * (6 * s - 6 * s**2) / T
    u = (p1 - p0) * (6 - 12 * s) / T**2
    return {"t": (t0 + T * s[:, 0]).tolist(), "x": np.hstack([p, v]).tolist(), "u": u.tolist(), "energy": 100.0}


@pytest.fixture()
def plan() -> dict:
    t = np.linspace(0.0, 400.0, 5)
    x = np.stack([10 * t, 0 * t, 0 * t, 10 + 0 * t], axis=1)
    sorties = []
    for uav, (target, t_l, t_r) in enumerate(((0, 120.0, 300.0), (1, 140.0, 290.0))):
        p_m = [[2000.0, 300.0], [2200.0, -300.0]][target]
        sorties.append({
            "uav": uav, "target": target, "cluster": 0, "t_l": t_l, "t_b": t_l + 40, "t_e": t_r - 60, "t_r": t_r,
            "launch": _leg([10 * t_l, 0.0], p_m, t_l, 40.0), "recovery": _leg(p_m, [10 * t_r, 0.0], t_r - 60, 60.0),
        })
    return {
        "format": "ptr-mission-plan/1", "scenario": "figures-test", "status": "converged", "T_f": 400.0,
        "reachable_set": {"K": np.zeros((2, 4)).tolist(), "P_c": PC.tolist(), "P_e": PE.tolist(), "T_rec": 368.4},
        "ugv": {"t": t.tolist(), "x": x.tolist(), "u": np.zeros((5, 2)).tolist()},
        "windows": [{"cluster": 0, "targets": [0, 1], "k1": 1, "k2": 3, "t1": 100.0, "t2": 300.0,
                     "gamma": [1000.0, 800.0]}],
        "sorties": sorties,
        "solver": {"ugv": {"iterations": 1, "converged": True, "time_s": 0.0, "compile_s": 0.0}},
    }


def _assert_png(path, min_inked: float = 0.01) -> None:
    import matplotlib.image as mpimg

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300 and img.shape[2] in (3, 4)
    inked = np.mean(np.any(img[..., :3] < 0.9, axis=-1))  # not white
    assert inked > min_inked, f"{path.name}: only {inked:.3%} non-white pixels"
    colourful = np.mean(np.ptp(img[..., :3], axis=-1) > 0.2)  # something other than grey was drawn
    assert colourful > 1e-3


def test_write_figures_writes_three_valid_pngs(scenario, plan, tmp_path) -> None:
    out = tmp_path / "figs"
    paths = write_figures(scenario, plan, out)
    assert [p.name for p in paths] == ["fig3_mission_map.png", "fig4_zoom.png", "fig5_speeds.png"]
    for p in paths:
        assert p.exists() and p.parent == out
        _assert_png(p)
    assert sorted(os.listdir(out)) == sorted(p.name for p in paths)  # no temporary file left behind


def test_figures_draw_an_unconverged_plan_without_sorties_or_windows(scenario, plan, tmp_path) -> None:
    broken = copy.deepcopy(plan)
    broken["status"] = "max_iterations"
    broken["sorties"] = []
    del broken["windows"]
    for draw, name in ((figure3, "a.png"), (figure4, "b.png"), (figure5, "c.png")):
        _assert_png(draw(scenario, broken, tmp_path / name))
    partial = copy.deepcopy(plan)
    partial["status"] = "failed"
    del partial["sorties"][0]["recovery"]
    partial["sorties"] = partial["sorties"][:1]
    _assert_png(figure4(scenario, partial, tmp_path / "d.png", targets=[0, 1]))  # target 1 has no sortie
    _assert_png(figure5(scenario, partial, tmp_path / "e.png"))  # a launch, no recovery


def test_figure_overwrites_in_place(scenario, plan, tmp_path) -> None:
    target = tmp_path / "fig3.png"
    target.write_bytes(b"old")
    figure3(scenario, plan, target)
    _assert_png(target)
    assert os.listdir(tmp_path) == ["fig3.png"]


def test_rendezvous_boundary_lies_on_the_intersection() -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        A, B = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
        Pe = A @ A.T + 0.1 * np.eye(2)
        Pc = B @ B.T + 0.1 * np.eye(2)
        gamma = float(rng.uniform(0.5, 3.0))
        p_m = rng.normal(size=2)
        b = rendezvous_boundary(p_m, Pe, Pc, gamma, n=400)
        d = b - p_m
        ve = np.einsum("ni,ij,nj->n", d, Pe, d) / gamma
        vc = np.einsum("ni,ij,nj->n", d, Pc, d)
        assert b.shape == (400, 2)
        assert np.all(ve <= 1 + 1e-9) and np.all(vc <= 1 + 1e-9)
        np.testing.assert_allclose(np.maximum(ve, vc), 1.0, rtol=1e-9)  # one ellipse is active everywhere
        np.testing.assert_allclose(b[0], b[-1])  # closed


def test_rendezvous_boundary_picks_each_ellipse_where_it_is_smaller() -> None:
    Pe = np.diag([1.0, 1 / 9])  # gamma = 1: semi-axes 1 (x), 3 (y)
    Pc = np.diag([1 / 4, 1 / 4])  # radius 2
    b = rendezvous_boundary(np.zeros(2), Pe, Pc, 1.0, n=5)  # directions 0, 90, 180, 270, 360 deg
    np.testing.assert_allclose(np.linalg.norm(b, axis=1), [1.0, 2.0, 1.0, 2.0, 1.0], atol=1e-12)


def test_ugv_integration_follows_the_bicycle_between_nodes(plan) -> None:
    path = integrate_ugv(plan, wheelbase=2.0)
    np.testing.assert_allclose(path.x[:, 0], 10 * path.t, atol=1e-6)  # straight line at 10 m/s
    np.testing.assert_allclose(path.defects, 0.0, atol=1e-6)
    np.testing.assert_allclose(path.state_at(123.0), [1230.0, 0.0, 0.0, 10.0], atol=1e-6)
    # a held steering angle turns on a circle of radius L / tan(delta); speed ramps with a first-order hold
    L, delta, v, T = 2.0, 0.05, 5.0, 60.0
    turn = {"ugv": {"t": [0.0, T], "x": [[0, 0, 0, v], [0, 0, 0, v]], "u": [[0.0, delta], [0.0, delta]]}}
    end = integrate_ugv(turn, L).end[0]
    R, th = L / math.tan(delta), v * math.tan(delta) / L * T
    np.testing.assert_allclose(end, [R * math.sin(th), R * (1 - math.cos(th)), th, v], atol=1e-4)
    ramp = {"ugv": {"t": [0.0, 10.0], "x": [[0, 0, 0, 0], [0, 0, 0, 0]], "u": [[0.0, 0.0], [1.0, 0.0]]}}
    np.testing.assert_allclose(integrate_ugv(ramp, L).end[0], [1000 / 60, 0, 0, 5.0], atol=1e-6)


def test_uav_leg_integration_is_exact_for_first_order_hold(plan) -> None:
    leg = plan["sorties"][0]["launch"]
    t, x = integrate_uav_leg(leg, substeps=7)
    assert len(t) == 7 * (len(leg["t"]) - 1) + 1
    np.testing.assert_allclose(x[::7], np.asarray(leg["x"]), atol=1e-9)  # lands on the plan's own states
    assert integrate_uav_leg(None)[1].shape == (0, 4)


def test_defaults(scenario, plan) -> None:
    assert default_zoom_targets(scenario) == (0, 1)
    assert default_speed_sortie(plan)["uav"] == 0
    assert default_speed_sortie(plan, uav=1)["target"] == 1
    assert default_speed_sortie({"sorties": []}) is None
