"""Targets in, mission out: the clusters, order and windows the planner chooses, and the command line."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from problems.monitoring.cli import main
from problems.monitoring.cluster_plan import choose_clusters
from problems.monitoring.generate import to_toml
from problems.monitoring.inputs import InputError, plan_clusters
from problems.monitoring.plan_file import plan_dict
from problems.monitoring.report import render_report
from problems.monitoring.scenario import ScenarioError, parse_scenario
from problems.monitoring.ugv import window_layout
from tests.problems.monitoring.targets_helpers import REFERENCE, flat_reference


def test_the_flat_reference_gives_the_version_1_scenario_and_layout(law) -> None:
    given = parse_scenario(copy.deepcopy(REFERENCE))
    choice = choose_clusters(parse_scenario(flat_reference()), law)
    s = choice.scenario
    assert s.clustering == "computed" and len(s.clusters) == len(given.clusters)
    for a, b in zip(s.clusters, given.clusters, strict=True):
        assert (a.index, a.target_ids, a.window) == (b.index, b.target_ids, b.window)
        assert np.array_equal(a.targets, b.targets)
    layout = window_layout(given, law)
    assert choice.layout.windows == layout.windows
    assert np.allclose(choice.layout.rendezvous, layout.rendezvous, atol=1e-3)
    record = choice.record()
    assert record["source"] == "computed" and record["count"] == 5 and record["count_optimal"]
    assert record["clusters"] == [list(c.target_ids) for c in given.clusters]
    assert record["route_length_m"] <= record["nearest_neighbour_length_m"] + 1e-6


def test_shuffled_targets_give_the_same_clusters_in_the_same_visiting_order(law) -> None:
    data = flat_reference()
    perm = np.random.default_rng(5).permutation(18)
    data["targets"] = [data["targets"][int(k)] for k in perm]
    choice = choose_clusters(parse_scenario(data), law)
    given = parse_scenario(copy.deepcopy(REFERENCE))
    # Cluster by cluster, in visiting order, the same places as the reference's.
    for c, g in zip(choice.scenario.clusters, given.clusters, strict=True):
        assert sorted(map(tuple, c.targets.tolist())) == sorted(map(tuple, g.targets.tolist()))
        assert sorted(perm[list(c.target_ids)].tolist()) == list(g.target_ids)


def test_auto_on_a_version_1_scenario_with_windows_drops_them(law) -> None:
    data = copy.deepcopy(REFERENCE)
    for c, w in zip(data["clusters"], [[2, 4], [9, 11], [16, 18], [23, 25], [29, 31]], strict=True):
        c["window"] = w
    choice = choose_clusters(parse_scenario(data), law)
    assert all(c.window is None for c in choice.scenario.clusters)
    assert choice.layout.windows == window_layout(parse_scenario(copy.deepcopy(REFERENCE)), law).windows


def _far_apart(intervals: int) -> dict:
    """Four targets 6 km apart (one cluster each), uav.count 5: the loader's bound is 1 cluster, the plan needs 4."""
    data = flat_reference()
    data["obstacles"] = []
    data["targets"] = [{"position": [3000.0 + 6000.0 * k, 0.0]} for k in range(4)]
    data["planner"]["intervals"] = intervals
    return data


def test_too_few_intervals_for_the_clusters_formed_is_one_message(law) -> None:
    scenario = parse_scenario(_far_apart(8))  # 1 cluster would fit
    with pytest.raises(ScenarioError, match=r"^planner\.intervals = 8: the targets form 4 clusters \(the fewest "
                                            r"possible\), whose windows of planner\.window_nodes = 3 nodes need "
                                            r"N >= 13$"):
        choose_clusters(scenario, law)
    assert len(choose_clusters(parse_scenario(_far_apart(13)), law).scenario.clusters) == 4


@pytest.mark.parametrize(
    ("data", "args", "needle"),
    [
        (_far_apart(8), [], "planner.intervals = 8: the targets form 4 clusters"),
        (flat_reference(), ["--cluster", "given"], "lists targets, not clusters (use --cluster auto)"),
        ({**flat_reference(), "targets": [{"position": [1.0, 2.0]}, {"position": [1.0, 2.0]}]}, [],
         "targets[1].position = [1.0, 2.0] (target 1): duplicates target 0"),
        ({**flat_reference(), "targets": [{"position": [5200.0, 500.0]}]}, [], "inside obstacles[0]"),
    ],
)
def test_bad_target_lists_exit_2_and_write_nothing(tmp_path: Path, capsys, data, args, needle) -> None:
    path = tmp_path / "targets.toml"
    path.write_text(to_toml(data))
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_plan_clusters_reads_the_computed_clusters_and_rejects_bad_ones() -> None:
    flat = parse_scenario(flat_reference())
    given = parse_scenario(copy.deepcopy(REFERENCE))
    windows = [{"targets": [17, 3]}, {"targets": [0, 1, 2]}, {"targets": [4, 5, 6, 7, 8]},
               {"targets": [9, 10, 11, 12, 13]}, {"targets": [14, 15, 16]}]
    s = plan_clusters(flat, {"windows": windows, "clustering": {"source": "computed"}})
    assert s.clusters[0].target_ids == (17, 3) and s.clustering == "computed"
    # A version-1 scenario keeps its own clusters unless the plan says they were computed.
    assert plan_clusters(given, {"windows": windows}) is given
    assert plan_clusters(given, {"windows": windows, "clustering": {"source": "given"}}) is given
    assert plan_clusters(given, {"windows": windows, "clustering": {"source": "computed"}}).clusters[0].target_ids \
        == (17, 3)
    with pytest.raises(InputError, match=r"windows\[\]\.targets, the computed clusters: cluster 1: target 3 is "
                                         r"already in cluster 0"):
        plan_clusters(flat, {"windows": [{"targets": [3]}, {"targets": [3]}]})
    with pytest.raises(InputError, match=r"windows\[\]\.targets: must be lists of target numbers"):
        plan_clusters(flat, {"windows": [{"targets": "all"}]})
    with pytest.raises(InputError, match=r"in no cluster"):
        plan_clusters(flat, {"windows": [{"targets": [0]}]})


def test_the_report_and_plan_file_say_whether_the_clusters_were_computed(planned_mission) -> None:
    _, _, mission = planned_mission
    plan = plan_dict(mission)
    assert plan["clustering"]["source"] == "given"
    assert plan["clustering"]["clusters"] == [w["targets"] for w in plan["windows"]]
    assert "- **Clusters:** given by the scenario" in render_report(mission.scenario, plan)
    plan["clustering"] = {"source": "computed", "count": 5, "count_optimal": True, "count_lower_bound": 5,
                          "method": "cp-sat", "order_optimal": True, "order_method": "held-karp",
                          "route_length_m": 33026.8, "nearest_neighbour_length_m": 34000.0, "seconds": 0.5}
    text = render_report(mission.scenario, plan)
    assert "computed by the planner from the targets: 5 clusters, the fewest possible" in text
    assert "Visiting order:** computed, the shortest route" in text and "33.03 km" in text
    json.dumps(plan)


def test_the_checker_takes_computed_clusters_from_the_plan_and_still_checks_them(planned_mission) -> None:
    from problems.monitoring.check import check_plan

    _, _, mission = planned_mission
    plan = plan_dict(mission)
    flat = parse_scenario(flat_reference())
    # The flat list's clusters are the plan's windows: the reference plan passes against it.
    assert check_plan(plan_clusters(flat, plan), plan).ok
    # Claimed clusters the UGV never served together fail the check, not pass it.
    bad = copy.deepcopy(plan)
    bad["clustering"] = {"source": "computed"}
    w0, w1 = bad["windows"][0]["targets"], bad["windows"][1]["targets"]
    w0[0], w1[0] = w1[0], w0[0]
    report = check_plan(plan_clusters(flat, bad), bad)
    assert not report.ok
    failed = {v.item for v in report.violations}
    assert "windows.nodes" in failed and "sorties.coverage" in failed


@pytest.mark.slow
def test_a_small_target_list_is_planned_end_to_end_and_passes_the_check(tmp_path: Path, capsys) -> None:
    data = flat_reference()
    data["name"] = "five-targets"
    data["targets"] = [{"position": p} for p in ([12300.0, -1400.0], [4800.0, 2400.0], [5300.0, 2700.0],
                                                 [11800.0, -1700.0], [5100.0, 2100.0])]
    data["targets"][1]["name"] = "mast"
    data["obstacles"] = [data["obstacles"][1]]
    data["ugv"]["final"] = [17000.0, 0.0, 0.0, 0.0]
    data["planner"]["intervals"] = 20
    path = tmp_path / "scenario.toml"
    path.write_text(to_toml(data))
    out = tmp_path / "out"
    assert main(["plan", str(path), "--out", str(out), "--quiet"]) == 0
    plan = json.loads((out / "plan.json").read_text())
    assert plan["clustering"]["source"] == "computed" and plan["clustering"]["count_optimal"]
    assert [sorted(w["targets"]) for w in plan["windows"]] == [[1, 2, 4], [0, 3]]
    assert plan["clustering"]["target_names"][1] == "mast"
    assert "computed by the planner from the targets: 2 clusters" in (out / "report.md").read_text()
    capsys.readouterr()
    assert main(["check", str(path), str(out / "plan.json")]) == 0
    assert "OK: 0 violations" in capsys.readouterr().out


def test_orders_re_solves_the_ugv_per_candidate_and_keeps_the_lowest_converged_t_f(monkeypatch) -> None:
    from types import SimpleNamespace

    import problems.monitoring.mission as mission_module
    import ptr

    data = flat_reference()
    data["targets"] = data["targets"][:7]  # clusters 0 and 1 of the reference, and ...
    data["targets"].append({"position": [20700.0, 2300.0]})  # ... one far on
    scenario = parse_scenario(data)
    solved = []

    def fake_plan_ugv(sc, law, *, verbose, between_nodes, layout):
        order = tuple(c.target_ids[0] for c in sc.clusters)
        solved.append(order)
        # The one order that is not the shortest route is the fastest, but it does not converge;
        # the third candidate converges with the lowest T_f.
        t_f = {0: 9000.0, 1: 100.0, 2: 5000.0}[len(solved) - 1]
        status = ptr.Status.MAX_ITERATIONS if len(solved) == 2 else ptr.Status.CONVERGED
        return SimpleNamespace(t=np.array([0.0, t_f]), result=SimpleNamespace(status=status), solve_s=1.0,
                               compile_s=0.5, windows=layout.windows)

    monkeypatch.setattr(mission_module, "plan_ugv", fake_plan_ugv)
    monkeypatch.setattr(mission_module, "plan_sorties", lambda *a, **k: ())
    mission = mission_module.plan_mission(scenario, orders=3)
    tried = mission.clustering["orders_tried"]
    assert len(tried) == len(solved) == 3 and len({tuple(t["order"]) for t in tried}) == 3
    assert [t["T_f"] for t in tried] == [9000.0, 100.0, 5000.0]
    assert mission.ugv.t[-1] == 5000.0
    assert mission.clustering["order"] == tried[2]["order"]
    assert tried[0]["route_length_m"] <= min(t["route_length_m"] for t in tried[1:]) + 1e-6
    assert tuple(c.target_ids[0] for c in mission.scenario.clusters) == solved[2]


def test_candidate_orders_are_the_shortest_and_include_nearest_neighbour() -> None:
    from problems.monitoring.ordering import candidate_orders, distance_matrix, order_clusters, path_length

    scenario = parse_scenario(flat_reference())
    rng = np.random.default_rng(2)
    pts = scenario.targets[rng.choice(18, size=6, replace=False)]
    cands = candidate_orders(scenario, pts, 4)
    D = distance_matrix(scenario, np.vstack([scenario.ugv_start[:2], pts, scenario.ugv_final[:2]]))
    lengths = [path_length(D, c) for c in cands]
    best = order_clusters(scenario, pts)
    assert len(set(cands)) == 4 and cands[0] == best.order
    assert best.nn_order in cands
    assert lengths[:-1] == sorted(lengths[:-1]) and lengths[0] == pytest.approx(best.length)
