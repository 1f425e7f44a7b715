"""Version 2 of the scenario format: ``[[targets]]`` instead of ``[[clusters]]``, and its rejections."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from problems.monitoring.scenario import ScenarioError, parse_scenario, with_clusters
from tests.problems.monitoring.targets_helpers import REFERENCE, flat_reference

#: Four ellipses walling in the point (30000, 0).
POCKET = [
    {"center": [30000.0, 1500.0], "semi_axes": [3500.0, 1000.0], "angle_deg": 0.0},
    {"center": [30000.0, -1500.0], "semi_axes": [3500.0, 1000.0], "angle_deg": 0.0},
    {"center": [27500.0, 0.0], "semi_axes": [1000.0, 3500.0], "angle_deg": 0.0},
    {"center": [32500.0, 0.0], "semi_axes": [1000.0, 3500.0], "angle_deg": 0.0},
]


def test_version_1_reads_unchanged_and_version_2_reads_clusters_too() -> None:
    v1 = parse_scenario(copy.deepcopy(REFERENCE))
    data = copy.deepcopy(REFERENCE)
    data["format"] = "ptr-mission-scenario/2"
    v2 = parse_scenario(data)
    assert (v1.version, v1.clustering, v2.version, v2.clustering) == (1, "given", 2, "given")
    assert [c.target_ids for c in v1.clusters] == [c.target_ids for c in v2.clusters]
    assert np.array_equal(v1.targets, v2.targets)


def test_a_target_list_loads_with_no_clusters() -> None:
    data = flat_reference()
    data["targets"][4]["name"] = "bridge"
    s = parse_scenario(data)
    assert s.clusters == () and s.clustering == "pending" and s.version == 2
    assert s.targets.shape == (18, 2)
    assert np.array_equal(s.targets, parse_scenario(copy.deepcopy(REFERENCE)).targets)
    assert s.target_names[4] == "bridge" and s.target_names[0] is None
    assert s.target_label(4) == "target 4 'bridge'"


def _flat(edit) -> dict:
    data = flat_reference()
    edit(data)
    return data


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
        (_flat(lambda d: d.update(clusters=copy.deepcopy(REFERENCE["clusters"]))),
         r"^clusters, targets: give exactly one of them \(both given\)$"),
        (_flat(lambda d: d.pop("targets")), r"^clusters, targets: give exactly one of them \(neither given\)$"),
        (_flat(lambda d: d.update(format="ptr-mission-scenario/1")),
         r"^targets: unknown key in format .*/1. \(a \[\[targets\]\] list needs"),
        (_flat(lambda d: d["targets"][2].update(window=[3, 5])),
         r"^targets\[2\]\.window: windows cannot be given with targets"),
        (_flat(lambda d: d["targets"][2].update(weight=2.0)), r"^targets\[2\]\.weight: unknown key"),
        (_flat(lambda d: d["targets"][2].pop("position")), r"^targets\[2\]\.position: required key is missing$"),
        (_flat(lambda d: d["targets"][2].update(position=[1.0, float("inf")])), r"^targets\[2\]\.position\[1\] = inf"),
        (_flat(lambda d: d["targets"][2].update(position=[1.0])), r"^targets\[2\]\.position = \[1\.0\]"),
        (_flat(lambda d: d["targets"][2].update(name=3)), r"^targets\[2\]\.name = 3: "),
        (_flat(lambda d: d.update(targets=[])), r"^targets = \[\]: "),
        (_flat(lambda d: d["targets"][7].update(position=list(d["targets"][3]["position"]))),
         r"^targets\[7\]\.position = \[7100\.0, -1300\.0\] \(target 7\): duplicates target 3$"),
        (_flat(lambda d: (d["targets"][1].update(name="mast"), d["targets"][5].update(name="mast"))),
         r"^targets\[5\]\.name = 'mast': duplicates the name of targets\[1\]$"),
        (_flat(lambda d: d["targets"][9].update(position=[5200.0, 500.0], name="hill")),
         r"^targets\[9\]\.position = \[5200\.0, 500\.0\] \(target 9 'hill'\): inside obstacles\[0\]$"),
        (_flat(lambda d: (d["obstacles"].extend(POCKET), d["targets"].append({"position": [30000.0, 0.0]}))),
         r"^targets\[18\]\.position = \[30000\.0, 0\.0\] \(target 18\): no UAV can serve it, the UGV cannot reach"),
        (_flat(lambda d: d["planner"].update(intervals=12)),
         r"^planner\.intervals = 12: 18 targets need at least 4 clusters .* need N >= 13$"),
    ],
)
def test_bad_target_lists_are_rejected_with_one_message(data: dict, pattern: str) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        parse_scenario(data)


def test_with_clusters_builds_the_version_1_object_and_rejects_non_partitions() -> None:
    flat = parse_scenario(flat_reference())
    given = parse_scenario(copy.deepcopy(REFERENCE))
    same = with_clusters(flat, [c.target_ids for c in given.clusters], "computed")
    assert same.clustering == "computed"
    for a, b in zip(same.clusters, given.clusters, strict=True):
        assert a.index == b.index and a.target_ids == b.target_ids and a.window is None
        assert np.array_equal(a.targets, b.targets)
    shuffled = with_clusters(flat, [(17, 3), (0,), (1, 2, 4, 5, 6), (7, 8, 9, 10, 11), (12, 13, 14, 15, 16)])
    assert shuffled.clusters[0].target_ids == (17, 3)
    assert np.array_equal(shuffled.clusters[0].targets, flat.targets[[17, 3]])
    assert np.array_equal(shuffled.targets, flat.targets)  # the numbers, not the visiting order
    with pytest.raises(ScenarioError, match=r"^cluster 1: target 3 is already in cluster 0$"):
        with_clusters(flat, [(3,), (3, 4)])
    with pytest.raises(ScenarioError, match=r"^cluster 0: 6 targets but uav\.count = 5$"):
        with_clusters(flat, [tuple(range(6))])
    with pytest.raises(ScenarioError, match=r"^targets 17: in no cluster$"):
        with_clusters(flat, [tuple(range(k, min(k + 5, 17))) for k in range(0, 17, 5)])
    with pytest.raises(ScenarioError, match=r"^cluster 0: target 18 does not exist"):
        with_clusters(flat, [(18,)])
