"""The plan checker (problems/monitoring/check.py) on a small plan built here
in closed form: a UGV driving straight at 2 m/s past two targets, launches and
recoveries that are cubics (so their first-order-hold inputs are exact), and the
reachable set of the scenario's UAV. The valid plan passes; each broken plan is
caught by the check meant for it, naming the right target / node / obstacle /
UAV; plans changed within the tolerances still pass; malformed plans give one
message naming the key, never a traceback."""

from __future__ import annotations

import copy
import json
import math
import re
import warnings
from collections.abc import Callable

import numpy as np
import pytest

from problems.monitoring.check import (
    ITEMS,
    CheckReport,
    check_plan,
    fly_leg,
    format_report,
    least_vc_in_disk,
    main_check,
    penetration_depth,
)
from problems.monitoring.reachable import RecoveryLaw, recovery_law
from problems.monitoring.scenario import Obstacle, Scenario, parse_scenario

H = 100.0  # s, every UGV interval
N = 12
V0 = 2.0  # m/s, the UGV's cruise
T_L = (300.0, 350.0)  # launch times of targets 0, 1
T_B = (450.0, 500.0)  # arrival times

SCENARIO = {
    "format": "ptr-mission-scenario/1",
    "name": "check-test",
    "T0": 0.0,
    "ugv": {"wheelbase": 2.0, "v_max": 4.0, "a_max": 1.0, "steer_max_deg": 5.0,
            "start": [0.0, 0.0, 0.0, V0], "final": [N * H * V0, 0.0, 0.0, V0]},
    "uav": {"count": 2, "v_max": 25.0, "a_max": 10.0, "c1": 0.2, "c2": 1.0, "alpha": 0.025, "epsilon": 1e-4,
            "gamma_max": 6000.0, "energy_max": 18000.0, "monitor_reserve": 3000.0},
    "planner": {"intervals": N, "window_nodes": 3, "T_min": 150.0, "w_time": 1.0, "w_input": 0.02, "w_gamma": 200.0},
    "recovery": {"w_time": 1.0, "w_energy": 0.1},
    "launch": {"w_time": 1.0, "w_energy": 0.0},
    "obstacles": [{"center": [1000.0, -400.0], "semi_axes": [150.0, 80.0], "angle_deg": 20.0}],
    "clusters": [{"targets": [[1500.0, 200.0], [1700.0, -200.0]], "window": [7, 9]}],
}
K1, K2 = SCENARIO["clusters"][0]["window"]


# --------------------------------------------------------------------------------------------------- builders


def ugv_nodes(U: np.ndarray) -> np.ndarray:
    """Nodes of (18) driving straight (delta = 0) from the start with the held
    accelerations ``U[:, 0]``: x(tau) = x_k + v_k tau + a_k tau^2/2 + (a_k+1 - a_k) tau^3 / (6 H)."""
    X = np.zeros((N + 1, 4))
    X[0] = SCENARIO["ugv"]["start"]
    for k in range(N):
        a0, a1 = U[k, 0], U[k + 1, 0]
        X[k + 1] = X[k]
        X[k + 1, 0] += X[k, 3] * H + a0 * H**2 / 2 + (a1 - a0) * H**2 / 6
        X[k + 1, 3] += (a0 + a1) * H / 2
    return X


def cubic_leg(t0: float, t1: float, p0, v0, p1, v1, n: int = 21) -> dict:
    """The cubic from (p0, v0) at t0 to (p1, v1) at t1: its acceleration is
    linear, so first-order hold on any points is exact. Energy (5) by 5-point
    Gauss-Legendre (exact: the rate is a quartic)."""
    p0, v0, p1, v1 = (np.asarray(z, float) for z in (p0, v0, p1, v1))
    T = t1 - t0
    D = p1 - p0
    a0 = (6 * D - 4 * v0 * T - 2 * v1 * T) / T**2
    a1 = (-6 * D + 2 * v0 * T + 4 * v1 * T) / T**2

    def at(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = tau[:, None]
        a = a0 + (a1 - a0) * tau / T
        v = v0 + a0 * tau + (a1 - a0) * tau**2 / (2 * T)
        p = p0 + v0 * tau + a0 * tau**2 / 2 + (a1 - a0) * tau**3 / (6 * T)
        return p, v, a

    tau = np.linspace(0.0, T, n)
    p, v, a = at(tau)
    nodes, weights = np.polynomial.legendre.leggauss(5)
    _, vq, aq = at((nodes + 1) * T / 2)
    c1, c2 = SCENARIO["uav"]["c1"], SCENARIO["uav"]["c2"]
    energy = float(np.sum(weights * (c2 * np.sum(vq**2, 1) + c1 * np.sum(aq**2, 1))) * T / 2)
    return {"t": (t0 + tau).tolist(), "x": np.hstack([p, v]).tolist(), "u": a.tolist(), "energy": energy}


def ugv_at(plan: dict, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of the straight-line UGV of ``plan`` at ``t`` (closed form)."""
    X, U = np.array(plan["ugv"]["x"]), np.array(plan["ugv"]["u"])
    k = min(int(t // H), N - 1)
    tau = t - k * H
    a0, a1 = U[k, 0], U[k + 1, 0]
    x = X[k, 0] + X[k, 3] * tau + a0 * tau**2 / 2 + (a1 - a0) * tau**3 / (6 * H)
    v = X[k, 3] + a0 * tau + (a1 - a0) * tau**2 / (2 * H)
    return np.array([x, 0.0]), np.array([v, 0.0])


def build_plan(law: RecoveryLaw, scenario: Scenario) -> dict:
    t = H * np.arange(N + 1)
    U = np.zeros((N + 1, 2))
    X = ugv_nodes(U)
    cluster = scenario.clusters[0]
    # gamma: 25 % above the most the window's path needs (x from 1400 to 1800 m on y = 0).
    path = np.column_stack([np.linspace(X[K1, 0], X[K2, 0], 801), np.zeros(801)])
    gammas = []
    for p_m in cluster.targets:
        d = path - p_m
        gammas.append(1.25 * float(np.einsum("ni,ij,nj->n", d, law.P_e[:2, :2], d).max()))
    plan = {
        "format": "ptr-mission-plan/1",
        "scenario": scenario.name,
        "status": "converged",
        "T_f": float(t[-1]),
        "reachable_set": {"K": law.K.tolist(), "P_c": law.P_c.tolist(), "P_e": law.P_e.tolist(),
                          "T_rec": law.T_rec},
        "ugv": {"t": t.tolist(), "x": X.tolist(), "u": U.tolist()},
        "windows": [{"cluster": 0, "targets": list(cluster.target_ids), "k1": K1, "k2": K2,
                     "t1": float(t[K1]), "t2": float(t[K2]), "gamma": gammas}],
        "sorties": [],
        "solver": {"ugv": {"iterations": 1, "converged": True, "time_s": 0.0, "compile_s": 0.0}},
    }
    t_r = float(t[K2])
    t_e = t_r - law.T_rec
    for i, (j, p_m) in enumerate(zip(cluster.target_ids, cluster.targets, strict=True)):
        p_l, v_l = ugv_at(plan, T_L[i])
        plan["sorties"].append({
            "uav": i, "target": j, "cluster": 0,
            "t_l": T_L[i], "t_b": T_B[i], "t_e": t_e, "t_r": t_r,
            "launch": cubic_leg(T_L[i], T_B[i], p_l, v_l, p_m, [0, 0]),
            "recovery": cubic_leg(t_e, t_r, p_m, [0, 0], X[K2, :2], [0, 0]),
        })
    return plan


def edited(data: dict, path: str, value: object) -> dict:
    """A copy of ``data`` with ``path`` (dots, [i]) set to ``value``."""
    data = copy.deepcopy(data)
    parts = path.replace("]", "").replace("[", ".").split(".")
    node = data
    for part in parts[:-1]:
        node = node[int(part)] if part.isdigit() else node[part]
    node[int(parts[-1]) if parts[-1].isdigit() else parts[-1]] = value
    return data


@pytest.fixture(scope="module")
def law(scenario: Scenario) -> RecoveryLaw:
    return recovery_law(scenario.uav)


def found(report: CheckReport, item: str, where: str, pattern: str = "") -> bool:
    return any(v.item == item and v.where == where and re.search(pattern, v.message) for v in report.violations)


# --------------------------------------------------------------------------------------------------- the valid plan


def test_the_valid_plan_passes_every_check(plan: dict, scenario: Scenario) -> None:
    report = check_plan(scenario, plan)
    assert report.violations == [], format_report(report)
    assert report.ok and not report.skipped
    assert report.status == "converged"
    for item in ITEMS:
        assert report.checks.get(item, 0) > 0, f"{item} did not run"
    text = format_report(report)
    assert text.splitlines()[-1].startswith("OK: 0 violations in ")
    assert "ugv.path_obstacles" in text


# --------------------------------------------------------------------------------------------------- broken plans


def _node_in_obstacle(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["ugv"]["x"][5][:2] = [1000.0, -400.0]


def _chord_through_obstacle(plan: dict, data: dict, law: RecoveryLaw) -> None:
    # Nodes 5 (x = 1000) and 6 (x = 1200) lie outside; the straight path between them is 20 m inside.
    data["obstacles"].append({"center": [1100.0, 10.0], "semi_axes": [40.0, 30.0], "angle_deg": 0.0})


def _window_below_t_min(plan: dict, data: dict, law: RecoveryLaw) -> None:
    w = plan["windows"][0]
    w["k1"], w["t1"] = K2 - 1, plan["ugv"]["t"][K2 - 1]


def _node_off_dynamics(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["ugv"]["x"][4][1] += 5.0


def _unstable_gain(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["reachable_set"]["K"] = (-np.array(plan["reachable_set"]["K"])).tolist()


def _gamma_above_max(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["windows"][0]["gamma"][1] = 6500.0


def _launch_over_budget(plan: dict, data: dict, law: RecoveryLaw) -> None:
    # Keep so much for monitoring that target 0's launch no longer fits: E_max - gamma - reserve = 0.9 E_launch.
    s = plan["sorties"][0]
    data["uav"]["monitor_reserve"] = 18000.0 - plan["windows"][0]["gamma"][0] - 0.9 * s["launch"]["energy"]


def _recovery_over_gamma(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["windows"][0]["gamma"][0] = 0.9 * plan["sorties"][0]["recovery"]["energy"]


def _overlapping_sorties(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["sorties"][1]["uav"] = 0


def _recovery_misses_ugv(plan: dict, data: dict, law: RecoveryLaw) -> None:
    s = plan["sorties"][0]
    p_m = data["clusters"][0]["targets"][0]
    p_r = np.array(plan["ugv"]["x"][K2][:2]) + np.array([50.0, 0.0])  # V_c = (50 m)^2 * 1e-6 = 2.5e-3 > epsilon
    s["recovery"] = cubic_leg(s["t_e"], s["t_r"], p_m, [0, 0], p_r, [0, 0])


def _speed_between_nodes(plan: dict, data: dict, law: RecoveryLaw) -> None:
    # After the window: accelerate 0 -> 0.03 -> -0.03 -> 0 m/s^2 at nodes 9..12. Node speeds 3.5 <= 4 m/s, but
    # mid-interval 10-11 the speed is 3.5 + 0.03 * 100 / 4 = 4.25 m/s. The final state moves with the plan.
    U = np.zeros((N + 1, 2))
    U[10, 0], U[11, 0] = 0.03, -0.03
    X = ugv_nodes(U)
    plan["ugv"]["x"], plan["ugv"]["u"] = X.tolist(), U.tolist()
    data["ugv"]["final"] = X[N].tolist()


def _launch_not_at_ugv(plan: dict, data: dict, law: RecoveryLaw) -> None:
    s = plan["sorties"][1]
    p_l, v_l = ugv_at(plan, s["t_l"])
    p_m = data["clusters"][0]["targets"][1]
    s["launch"] = cubic_leg(s["t_l"], s["t_b"], p_l + np.array([0.0, 5.0]), v_l, p_m, [0, 0])


def _inputs_do_not_fly_the_states(plan: dict, data: dict, law: RecoveryLaw) -> None:
    u = np.array(plan["sorties"][1]["recovery"]["u"]) + np.array([1e-3, 0.0])  # drifts 1e-3 * 368^2 / 2 = 68 m
    plan["sorties"][1]["recovery"]["u"] = u.tolist()


def _uav_too_fast(plan: dict, data: dict, law: RecoveryLaw) -> None:
    s = plan["sorties"][0]
    s["t_b"] = s["t_l"] + 30.0  # 922 m in 30 s: the cubic peaks near 46 m/s
    p_l, v_l = ugv_at(plan, s["t_l"])
    s["launch"] = cubic_leg(s["t_l"], s["t_b"], p_l, v_l, data["clusters"][0]["targets"][0], [0, 0])


def _wrong_energy_matrix(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["reachable_set"]["P_e"] = (1.01 * np.array(plan["reachable_set"]["P_e"])).tolist()


def _ellipsoid_too_large(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["reachable_set"]["P_c"] = (0.5 * np.array(plan["reachable_set"]["P_c"])).tolist()


def _wrong_t_rec(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["reachable_set"]["T_rec"] = 300.0


def _start_moved(plan: dict, data: dict, law: RecoveryLaw) -> None:
    data["ugv"]["start"] = [3.0, 0.0, 0.0, V0]


def _steering_over_bound(plan: dict, data: dict, law: RecoveryLaw) -> None:
    plan["ugv"]["u"][2][1] = math.radians(6.0)


def _missing_sortie(plan: dict, data: dict, law: RecoveryLaw) -> None:
    del plan["sorties"][1]


def _recovery_after_window(plan: dict, data: dict, law: RecoveryLaw) -> None:
    s = plan["sorties"][1]
    s["t_e"] += 50.0
    s["t_r"] += 50.0
    s["recovery"]["t"] = (np.array(s["recovery"]["t"]) + 50.0).tolist()


def _budget_too_small_for_the_law(plan: dict, data: dict, law: RecoveryLaw) -> None:
    # From node 7 (1400, 0) the law to target 1 (1700, -200) needs V_e = 0.00625 * 130000 = 813 > 700.
    plan["windows"][0]["gamma"][1] = 700.0


BROKEN: list[tuple[Callable[[dict, dict, RecoveryLaw], None], str, str, str]] = [
    (_node_in_obstacle, "ugv.node_obstacles", "obstacle 0", r"^node 5 at \(1000\.0, -400\.0\) is 80 m inside"),
    (_chord_through_obstacle, "ugv.path_obstacles", "obstacle 1", r"^between nodes 5-6, the path goes 20 m inside"),
    (_window_below_t_min, "windows.duration", "cluster 0", r"t2 - t1 = 100 s < T_min = 150 s"),
    (_node_off_dynamics, "ugv.dynamics", "node 4", r"misses node 4: position off by 5 m"),
    (_node_off_dynamics, "ugv.dynamics", "node 5", r"interval 4-5 from node 4 misses node 5"),
    (_unstable_gain, "reachable_set", "reachable_set", r"A \+ B K is not Hurwitz"),
    (_gamma_above_max, "windows.gamma", "target 1 (cluster 0)", r"^gamma 6500 > gamma_max 6000"),
    (_launch_over_budget, "sorties.energy", "target 0 (cluster 0)", r"^launch energy \S+ > energy_max - gamma"),
    (_recovery_over_gamma, "sorties.energy", "target 0 (cluster 0)", r"^recovery energy \S+ > gamma "),
    (_recovery_over_gamma, "windows.nodes", "target 0 (cluster 0)", r"^at node 9, .* > gamma"),
    (_overlapping_sorties, "sorties.overlap", "UAV 0", r"targets 0 and 1 overlap"),
    (_recovery_misses_ugv, "sorties.recovery", "target 0 (cluster 0)", r"misses the UGV: .* = 0\.0025 "),
    (_speed_between_nodes, "ugv.path_speed", "nodes 10-11", r"^speed reaches 4\.25 m/s"),
    (_launch_not_at_ugv, "sorties.launch", "target 1 (cluster 0)",
     r"^the launch starts at .*: position off by 5 m \(> 1 m\)$"),
    (_inputs_do_not_fly_the_states, "sorties.dynamics", "target 1 (cluster 0) recovery",
     r"misses point \d+ .*worst 6\d\.\d m"),
    (_uav_too_fast, "sorties.envelope", "target 0 (cluster 0) launch", r"^\|v\| = 4\d\.\d+ m/s > v_max = 25"),
    (_wrong_energy_matrix, "reachable_set", "reachable_set", r"^P_e does not solve .* by 0\.01 relative"),
    (_ellipsoid_too_large, "reachable_set", "reachable_set", r"^the ellipsoid V_c <= 1 leaves the \w+ bound"),
    (_wrong_t_rec, "reachable_set", "reachable_set", r"^T_rec = 300 s, but -ln\(epsilon\)/alpha = 368\.4"),
    (_start_moved, "ugv.start_final", "node 0", r"start state: position off by 3 m"),
    (_steering_over_bound, "ugv.node_bounds", "node 2", r"^\|delta\| = .* \(6 deg\) > steer_max"),
    (_missing_sortie, "sorties.coverage", "target 1 (cluster 0)", r"^no sortie serves it"),
    (_recovery_after_window, "sorties.timing", "target 1 (cluster 0)", r"^t_r = 950\.0+ s outside the window"),
    (_budget_too_small_for_the_law, "guarantee", "target 1 (cluster 0), node 7", r"spends 8\d\d\.\d+ > gamma 700"),
    (_budget_too_small_for_the_law, "windows.nodes", "target 1 (cluster 0)", r"^at node 7, "),
]


@pytest.mark.parametrize(
    ("breaker", "item", "where", "pattern"), BROKEN, ids=[f"{b[0].__name__[1:]}-{b[1]}" for b in BROKEN]
)
def test_a_broken_plan_is_caught_by_its_check(
    breaker: Callable[[dict, dict, RecoveryLaw], None],
    item: str,
    where: str,
    pattern: str,
    plan: dict,
    law: RecoveryLaw,
) -> None:
    plan, data = copy.deepcopy(plan), copy.deepcopy(SCENARIO)
    breaker(plan, data, law)
    report = check_plan(parse_scenario(data), plan)
    assert not report.ok
    assert found(report, item, where, pattern), format_report(report)
    assert not report.malformed, format_report(report)


def test_a_speed_excess_between_nodes_is_all_that_is_wrong(plan: dict, law: RecoveryLaw) -> None:
    plan, data = copy.deepcopy(plan), copy.deepcopy(SCENARIO)
    _speed_between_nodes(plan, data, law)
    report = check_plan(parse_scenario(data), plan)
    assert [(v.item, v.where) for v in report.violations] == [("ugv.path_speed", "nodes 10-11")]


def test_a_chord_through_an_obstacle_is_not_seen_at_the_nodes(plan: dict, law: RecoveryLaw) -> None:
    plan, data = copy.deepcopy(plan), copy.deepcopy(SCENARIO)
    _chord_through_obstacle(plan, data, law)
    report = check_plan(parse_scenario(data), plan)
    assert [(v.item, v.where) for v in report.violations] == [("ugv.path_obstacles", "obstacle 1")]
    assert "(slack 1 m)" in report.violations[0].message


# --------------------------------------------------------------------------------------------------- tolerances


def _shift(path: str, index: tuple[int, ...], delta: float) -> Callable[[dict], None]:
    def apply(plan: dict) -> None:
        node = plan
        for part in path.split("."):
            node = node[int(part)] if part.isdigit() else node[part]
        for i in index[:-1]:
            node = node[i]
        node[index[-1]] += delta

    return apply


WITHIN = {
    "rendezvous node moved 0.3 m": _shift("ugv.x", (K2, 1), 0.3),
    "node moved 0.3 m": _shift("ugv.x", (4, 0), 0.3),
    "node heading off by 0.002 rad": _shift("ugv.x", (4, 2), 0.002),
    "recovery point moved 0.3 m": _shift("sorties.1.recovery.x", (10, 1), 0.3),
    "launch energy 0.05 % high": lambda p: p["sorties"][0]["launch"].__setitem__(
        "energy", p["sorties"][0]["launch"]["energy"] * 1.0005),
    "gamma at gamma_max (+5e-7 relative)": lambda p: p["windows"][0]["gamma"].__setitem__(0, 6000.0 * (1 + 5e-7)),
    "t1 off by 1e-7 s": lambda p: p["windows"][0].__setitem__("t1", p["windows"][0]["t1"] + 1e-7),
    "heading wrapped by 2 pi": _shift("ugv.x", (6, 2), 2 * math.pi),
}
BEYOND = {
    "node moved 1.5 m": (_shift("ugv.x", (4, 0), 1.5), "ugv.dynamics", "node 4"),
    "recovery point moved 0.7 m": (_shift("sorties.1.recovery.x", (10, 1), 0.7), "sorties.dynamics",
                                   "target 1 (cluster 0) recovery"),
    "launch energy 1 % high": (lambda p: p["sorties"][0]["launch"].__setitem__(
        "energy", p["sorties"][0]["launch"]["energy"] * 1.01), "sorties.energy", "target 0 (cluster 0) launch"),
    "gamma above gamma_max by 2e-6 relative": (
        lambda p: p["windows"][0]["gamma"].__setitem__(0, 6000.0 * (1 + 2e-6)), "windows.gamma",
        "target 0 (cluster 0)"),
}


@pytest.mark.parametrize("change", list(WITHIN.values()), ids=list(WITHIN))
def test_a_plan_changed_within_tolerance_still_passes(change: Callable[[dict], None], plan: dict,
                                                      scenario: Scenario) -> None:
    plan = copy.deepcopy(plan)
    change(plan)
    report = check_plan(scenario, plan)
    assert report.ok, format_report(report)


@pytest.mark.parametrize(("change", "item", "where"), list(BEYOND.values()), ids=list(BEYOND))
def test_the_same_change_beyond_tolerance_fails(change: Callable[[dict], None], item: str, where: str, plan: dict,
                                                scenario: Scenario) -> None:
    plan = copy.deepcopy(plan)
    change(plan)
    report = check_plan(scenario, plan)
    assert found(report, item, where), format_report(report)


# --------------------------------------------------------------------------------------------------- malformed plans


MALFORMED: list[tuple[Callable[[dict], object], str, str]] = [
    (lambda p: [p], "plan", r"must be a JSON object, got list"),
    (lambda p: p.pop("ugv") and p, "ugv", r"^required key is missing$"),
    (lambda p: p["ugv"].__setitem__("x", [row[:3] for row in p["ugv"]["x"]]) or p, "ugv.x", r"got shape 13x3"),
    (lambda p: p["sorties"][1]["recovery"].pop("u") and p, "sorties[1].recovery.u", r"^required key is missing$"),
    (lambda p: p["windows"][0].__setitem__("gamma", [1.0]) or p, "windows[0].gamma", r"list of 2 numbers"),
    (lambda p: p["reachable_set"]["K"][0].__setitem__(0, "a") or p, "reachable_set.K", r"2 x 4 matrix of numbers"),
    (lambda p: p["reachable_set"]["P_c"][1].__setitem__(1, None) or p, "reachable_set.P_c", r"finite numbers only"),
    (lambda p: p.__setitem__("windows", {}) or p, "windows", r"must be a list, got dict"),
    (lambda p: p["sorties"][0].__setitem__("t_l", "soon") or p, "sorties[0].t_l", r"must be a number, got 'soon'"),
    (lambda p: p["windows"][0].__setitem__("k1", 7.0) or p, "windows[0].k1", r"must be an integer, got 7\.0"),
    (lambda p: p.__setitem__("format", "ptr-mission-plan/0") or p, "format", r"must be 'ptr-mission-plan/1'"),
    (lambda p: p["solver"].pop("ugv") and p, "solver.ugv", r"^required key is missing$"),
]


@pytest.mark.parametrize(("damage", "key", "pattern"), MALFORMED, ids=[m[1] for m in MALFORMED])
def test_a_malformed_plan_is_one_message_naming_the_key(damage: Callable[[dict], object], key: str, pattern: str,
                                                         plan: dict, scenario: Scenario) -> None:
    report = check_plan(scenario, damage(copy.deepcopy(plan)))
    assert not report.ok
    assert len(report.malformed) == 1, format_report(report)
    v = report.malformed[0]
    assert v.where == key and re.search(pattern, v.message), str(v)
    assert [w.item for w in report.violations] == ["format"], format_report(report)  # nothing else is broken
    assert isinstance(format_report(report), str)


def test_a_malformed_section_skips_only_what_needs_it(plan: dict, scenario: Scenario) -> None:
    broken = copy.deepcopy(plan)
    del broken["ugv"]
    report = check_plan(scenario, broken)
    assert "ugv.dynamics" in report.skipped and "sorties.launch" in report.skipped
    assert report.checks.get("reachable_set", 0) > 0 and report.checks.get("sorties.dynamics", 0) > 0
    assert "skipped (needs ugv, which is malformed)" in format_report(report)
    assert [v.item for v in report.violations] == ["format"]


_UGV = ["ugv.mesh", "ugv.dynamics", "ugv.start_final", "ugv.node_bounds", "ugv.node_obstacles", "ugv.path_obstacles",
        "ugv.path_speed"]
_NEEDS_SECTION = {
    "reachable_set": ["reachable_set", "windows.nodes", "windows.path", "guarantee"],
    "ugv": [*_UGV, "windows.nodes", "windows.path", "sorties.launch", "sorties.recovery", "guarantee"],
    "windows": ["windows.structure", "windows.duration", "windows.gamma", "windows.nodes", "windows.path",
                "guarantee"],
    "sorties": ["sorties.coverage", "sorties.timing", "sorties.overlap", "sorties.launch", "sorties.recovery",
                "sorties.dynamics", "sorties.envelope", "sorties.energy"],
}


@pytest.mark.parametrize("section", list(_NEEDS_SECTION))
def test_the_items_that_need_a_malformed_section_skip_themselves_and_the_others_run(
    section: str, plan: dict, scenario: Scenario
) -> None:
    broken = copy.deepcopy(plan)
    del broken[section]
    report = check_plan(scenario, broken)
    because = {item for item, reason in report.skipped.items() if reason == f"needs {section}, which is malformed"}
    assert because == set(_NEEDS_SECTION[section]), report.skipped
    ran = {item for item, n in report.checks.items() if n}
    assert set(ITEMS) - set(_NEEDS_SECTION[section]) <= ran, format_report(report)  # (some of those run in part)


def test_node_times_that_do_not_increase_skip_what_integrates_the_ugv(plan: dict, scenario: Scenario) -> None:
    """The UGV's integration between nodes is a prerequisite, not a section: the checks that use it skip
    themselves, the node checks and the guarantee (from the nodes) still run."""
    broken = copy.deepcopy(plan)
    broken["ugv"]["t"][2] = broken["ugv"]["t"][1]
    report = check_plan(scenario, broken)
    because = {item for item, reason in report.skipped.items() if reason == "the UGV node times do not increase"}
    assert because == {"ugv.dynamics", "ugv.path_obstacles", "ugv.path_speed", "windows.path", "sorties.launch",
                       "sorties.recovery"}
    assert report.checks["ugv.node_bounds"] > 0 and report.checks["guarantee"] > 0 and report.checks["windows.nodes"]


# --------------------------------------------------------------------------------------------------- the pieces


def test_penetration_depth_is_the_distance_to_the_ellipse() -> None:
    ob = Obstacle(center=np.array([50.0, -20.0]), semi_axes=np.array([120.0, 40.0]), angle=math.radians(35.0))
    rng = np.random.default_rng(0)
    theta = np.linspace(0, 2 * np.pi, 400_001)
    c, s = math.cos(ob.angle), math.sin(ob.angle)
    local = np.column_stack([120.0 * np.cos(theta), 40.0 * np.sin(theta)])
    boundary = ob.center + local @ np.array([[c, s], [-s, c]])
    inside = ob.center + (rng.uniform(-1, 1, (60, 2)) * [120.0, 40.0]) @ np.array([[c, s], [-s, c]])
    inside = inside[ob.level(inside) < 1.0]
    # ... plus the centre and a point on the major axis (whose closest boundary point is off the axis).
    inside = np.vstack([inside, ob.center, ob.center + np.array([c, s]) * 30.0])
    depth = penetration_depth(ob, inside)
    brute = np.array([np.hypot(*(boundary - p).T).min() for p in inside])
    np.testing.assert_allclose(depth, brute, atol=2e-3)
    assert depth[-2] == pytest.approx(40.0, abs=1e-5)
    outside = ob.center + np.array([[200.0, 0.0], [0.0, 130.0]])
    assert np.all(penetration_depth(ob, outside) == 0.0)


def test_the_least_v_c_within_the_position_slack_matches_a_grid_search(law: RecoveryLaw) -> None:
    rng = np.random.default_rng(1)
    P = law.P_c
    r = np.sqrt(rng.uniform(0, 1, 200_000))
    phi = rng.uniform(0, 2 * np.pi, r.size)
    disk = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    for dx in (np.array([0.4, -0.2, 0.0, 0.0]), np.array([30.0, -12.0, 0.05, 0.02]), np.array([3.0, 1.0, -0.3, 0.1])):
        shifted = dx[None, :] - np.column_stack([disk, np.zeros_like(disk)])
        grid = np.einsum("ni,ij,nj->n", shifted, P, shifted).min()
        best = least_vc_in_disk(P, dx, 1.0)
        assert best <= grid * (1 + 1e-9) + 1e-18
        assert best == pytest.approx(grid, rel=1e-3, abs=1e-10)


def test_the_leg_integration_reproduces_a_cubic_and_its_energy() -> None:
    leg = cubic_leg(10.0, 160.0, [600.0, 0.0], [2.0, 0.0], [1500.0, 200.0], [0.0, 0.0], n=7)
    t, X, U = (np.array(leg[k]) for k in ("t", "x", "u"))
    flown, energy = fly_leg(t, X[0], U, c1=0.2, c2=1.0)
    np.testing.assert_allclose(flown, X, atol=1e-6)
    assert energy[-1] == pytest.approx(leg["energy"], rel=1e-9)


# --------------------------------------------------------------------------------------------------- non-finite numbers


def _nan_end_of_interval(real: Callable) -> Callable:
    return lambda self, k: np.full(4, np.nan) if k == 3 else real(self, k)


def _nan_samples(real: Callable) -> Callable:
    def samples(self, k: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        times, states = real(self, k, n)
        if k == 8:  # inside the window K1..K2
            states = states.copy()
            states[len(times) // 2] = np.nan
        return times, states

    return samples


def _nan_state(real: Callable) -> Callable:
    return lambda self, time: np.full(4, np.nan)


NAN_TARGETS = [f"target {j} (cluster 0)" for j in (0, 1)]
#: A method of the checker's own UGV integration -> its NaN-returning wrapper, and the violations it must cause.
NONFINITE = {
    "end_of_interval": (_nan_end_of_interval, {("ugv.dynamics", "node 4")}),
    "interval_samples": (_nan_samples, {("ugv.path_obstacles", "obstacle 0"), ("ugv.path_speed", "nodes 8-9"),
                                         *(("windows.path", w) for w in NAN_TARGETS)}),
    "state": (_nan_state, {*(("sorties.launch", w) for w in NAN_TARGETS),
                           *(("sorties.recovery", w) for w in NAN_TARGETS)}),
}


@pytest.mark.parametrize("method", list(NONFINITE))
def test_a_nan_from_the_checkers_own_ugv_integration_is_a_violation_never_a_pass(
    method: str, plan: dict, scenario: Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Review P8: ``nan > tol`` is False, so a comparison written that way
    passes a NaN. The valid plan, with numbers of the checker's own UGV
    integration replaced by NaN (as a diverging or overflowing integration
    gives): exactly the checks that use them fail, with the NaN in the message."""
    import problems.monitoring.check as check

    wrapper, expected = NONFINITE[method]
    monkeypatch.setattr(check.UgvTrajectory, method, wrapper(getattr(check.UgvTrajectory, method)))
    report = check_plan(scenario, plan)
    assert {(v.item, v.where) for v in report.violations} == expected, format_report(report)
    assert all("nan" in v.message for v in report.violations), format_report(report)


def test_a_nan_flight_of_a_leg_fails_its_dynamics_and_energy(plan: dict, scenario: Scenario,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import problems.monitoring.check as check

    def diverging(t, x0, U, c1, c2):  # the leg's flight, NaN from its 6th point on
        X, E = fly_leg(t, x0, U, c1, c2)
        X[5:], E[5:] = np.nan, np.nan
        return X, E

    monkeypatch.setattr(check, "fly_leg", diverging)
    report = check_plan(scenario, plan)
    legs = {f"{w} {leg}" for w in NAN_TARGETS for leg in ("launch", "recovery")}
    assert {(v.item, v.where) for v in report.violations} == {
        (item, leg) for item in ("sorties.dynamics", "sorties.energy") for leg in legs}, format_report(report)
    dynamics = [v.message for v in report.violations if v.item == "sorties.dynamics"]
    assert all("misses point 5" in m and "could not be integrated that far" in m for m in dynamics), dynamics


def test_a_leg_that_cannot_be_integrated_flies_nan_not_the_state_where_it_stopped() -> None:
    """Inputs of 1e300 m/s^2 from rest: DOP853 gives up in the first interval.
    The flight is NaN from there on; it used to be the state where the
    integrator stopped (at rest, no energy spent), which a plan at rest matches."""
    t = np.linspace(0.0, 100.0, 5)
    U = np.zeros((5, 2))
    U[1:, 0] = 1e300
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        X, E = fly_leg(t, np.zeros(4), U, c1=0.2, c2=1.0)
    assert np.all(X[0] == 0.0) and E[0] == 0.0
    assert np.all(np.isnan(X[1:])) and np.all(np.isnan(E[1:]))


def test_a_nan_point_has_no_penetration_depth_of_zero() -> None:
    ob = Obstacle(center=np.array([0.0, 0.0]), semi_axes=np.array([100.0, 50.0]), angle=0.0)
    with np.errstate(invalid="ignore"):  # 0 * inf in the rotation
        depth = penetration_depth(ob, np.array([[np.nan, 0.0], [0.0, np.inf], [500.0, 0.0], [0.0, 10.0]]))
    assert np.isnan(depth[0]) and np.isnan(depth[1])
    assert depth[2] == 0.0 and depth[3] == pytest.approx(40.0)


# --------------------------------------------------------------------------------------------------- main_check


def to_toml(data: dict) -> str:
    """Enough TOML for a scenario: scalars and arrays first, then tables and arrays of tables."""
    lines, tables = [], []
    for key, value in data.items():
        if isinstance(value, dict) or (isinstance(value, list) and value and isinstance(value[0], dict)):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {json.dumps(value)}")
    for key, value in tables:
        for entry in value if isinstance(value, list) else [value]:
            lines.append(f"[[{key}]]" if isinstance(value, list) else f"[{key}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"


def test_main_check_exit_status(tmp_path, plan: dict, capsys: pytest.CaptureFixture[str]) -> None:
    scenario_path = tmp_path / "scenario.toml"
    scenario_path.write_text(to_toml(SCENARIO))
    good, bad, malformed = tmp_path / "good.json", tmp_path / "bad.json", tmp_path / "malformed.json"
    good.write_text(json.dumps(plan))
    overlapping = copy.deepcopy(plan)
    overlapping["sorties"][1]["uav"] = 0
    bad.write_text(json.dumps(overlapping))
    no_ugv = copy.deepcopy(plan)
    del no_ugv["ugv"]
    malformed.write_text(json.dumps(no_ugv))
    (tmp_path / "garbage.json").write_text("{not json")

    assert main_check(scenario_path, good) == 0
    out = capsys.readouterr()
    assert out.out.splitlines()[-1].startswith("OK") and out.err == ""

    assert main_check(scenario_path, bad) == 1
    out = capsys.readouterr()
    assert "[sorties.overlap] UAV 0: the sorties to targets 0 and 1 overlap" in out.out and out.err == ""

    for plan_path, scenario_file, pattern in (
        (malformed, scenario_path, r"malformed\.json: ugv: required key is missing"),
        (tmp_path / "garbage.json", scenario_path, r"garbage\.json: not valid JSON"),
        (tmp_path / "absent.json", scenario_path, r"absent\.json: no such plan file"),
        (good, tmp_path / "absent.toml", r"absent\.toml: no such scenario file"),
    ):
        assert main_check(scenario_file, plan_path) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and re.search(pattern, err), err
