"""Violations of the check placed on the map, on the checker's closed-form plan broken in known ways."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from problems.monitoring.check import Violation, check_plan
from problems.monitoring.timeline import Timeline
from problems.monitoring.violation_places import locate


def _placed(scenario, plan):
    timeline = Timeline(scenario, plan)
    report = check_plan(scenario, plan)
    assert not report.ok
    return timeline, [(v, locate(v, scenario, timeline)) for v in report.violations]


def test_a_node_inside_an_obstacle_is_marked_at_the_node(scenario, plan) -> None:
    bad = copy.deepcopy(plan)
    bad["ugv"]["x"][5][:2] = [1000.0, -400.0]
    _, placed = _placed(scenario, bad)
    inside = [p for v, p in placed if v.item == "ugv.node_obstacles"]
    assert inside and inside[0].how == "point in the message"
    assert (inside[0].x, inside[0].y) == pytest.approx((1000.0, -400.0), abs=0.1)
    missed = [p for v, p in placed if v.item == "ugv.dynamics" and v.where == "node 5"]
    assert missed and (missed[0].x, missed[0].y, missed[0].t) == pytest.approx((1000.0, -400.0, 500.0))


def test_a_recovery_missing_the_ugv_is_marked_where_the_uav_ends(scenario, plan) -> None:
    bad = copy.deepcopy(plan)
    end = bad["sorties"][0]["recovery"]["x"][-1]
    end[1] += 40.0
    _, placed = _placed(scenario, bad)
    miss = [p for v, p in placed if v.item == "sorties.recovery"]
    assert miss, [str(v) for v, _ in placed]
    assert (miss[0].x, miss[0].y) == pytest.approx((end[0], end[1]), abs=0.01)
    assert miss[0].t == pytest.approx(bad["sorties"][0]["t_r"], abs=0.01)


def test_a_speed_between_nodes_is_marked_on_the_ugv_at_its_time(scenario, plan) -> None:
    bad = copy.deepcopy(plan)
    for k in range(len(bad["ugv"]["x"])):
        bad["ugv"]["x"][k][3] = 4.0 + 0.2  # above v_max = 4 everywhere (also a node bound and dynamics)
    timeline, placed = _placed(scenario, bad)
    fast = [p for v, p in placed if v.item == "ugv.path_speed"]
    assert fast
    p = fast[0]
    assert p.how == "UGV at the time in the message"
    np.testing.assert_allclose([p.x, p.y], timeline.ugv_state(p.t)[:2], atol=1e-9)


def test_places_from_the_where_and_none_for_the_reachable_set(scenario, plan) -> None:
    timeline = Timeline(scenario, plan)
    c = scenario.clusters[0]
    cases = {
        Violation("windows.duration", "cluster 0", "t2 - t1 = 100 s < T_min = 150 s (20)"):
            (*np.mean(np.asarray(c.targets), axis=0), plan["windows"][0]["t1"]),
        Violation("sorties.energy", "target 1 (cluster 0)", "recovery energy 7000 > gamma 6000"):
            (*scenario.targets[1], plan["sorties"][1]["t_b"]),
        Violation("ugv.node_bounds", "node 3", "speed 5 m/s outside [0, v_max = 4] (19a)"):
            (*plan["ugv"]["x"][3][:2], plan["ugv"]["t"][3]),
        Violation("windows.nodes", "target 0 (cluster 0)", "at node 8, (p - p_m)' Pe_pp (p - p_m) = 9 > gamma 8 (25)"):
            (*plan["ugv"]["x"][8][:2], plan["ugv"]["t"][8]),
        Violation("sorties.coverage", "sorties[1]", "says cluster 3"):
            (*scenario.targets[1], plan["sorties"][1]["t_b"]),
    }
    for v, (x, y, t) in cases.items():
        p = locate(v, scenario, timeline)
        assert p is not None and (p.x, p.y, p.t) == pytest.approx((x, y, t)), (v, p)
    for v in (Violation("reachable_set", "reachable_set", "P_c is not positive definite"),
              Violation("format", "ugv.x", "must be a list"),
              Violation("sorties.overlap", "UAV 0", "the sorties to targets 0 and 1 overlap"),
              Violation("ugv.node_bounds", "node 99", "no such node")):
        assert locate(v, scenario, timeline) is None, v
