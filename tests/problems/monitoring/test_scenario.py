"""Scenario loading: the reference loads; every kind of bad input is one message
naming the key (or cluster, target) and the value."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest

from problems.monitoring.scenario import ScenarioError, load_scenario, parse_scenario
from problems.monitoring.uav import CASE_STUDY

with CASE_STUDY.open("rb") as fh:
    REFERENCE = tomllib.load(fh)


def test_reference_scenario_loads() -> None:
    s = load_scenario(CASE_STUDY)
    assert s.name == "paper-case-study"
    assert s.N == 34 and s.window_nodes == 3 and s.uav_count == 5
    assert s.targets.shape == (18, 2)
    assert [len(c.target_ids) for c in s.clusters] == [3, 4, 5, 3, 3]
    assert s.clusters[1].target_ids == (3, 4, 5, 6)
    assert s.ugv_steer_max == pytest.approx(math.radians(5.0))
    assert len(s.obstacles) == 3
    assert s.uav.T_rec == pytest.approx(368.4136, abs=1e-3)


def test_the_shipped_copy_is_the_shared_reference() -> None:
    from pathlib import Path

    shared = Path(__file__).resolve().parents[4] / "shared" / "scenarios" / "paper_case_study.toml"
    if not shared.exists():
        pytest.skip("no ../shared beside this checkout")
    assert shared.read_bytes() == CASE_STUDY.read_bytes()


def edit(path: str, value: object) -> dict:
    """The reference with ``path`` (dots and [i]) set to ``value`` (or deleted: ``...``)."""
    data = copy.deepcopy(REFERENCE)
    parts = path.replace("]", "").replace("[", ".").split(".")
    node = data
    for part in parts[:-1]:
        node = node[int(part)] if part.isdigit() else node[part]
    last = int(parts[-1]) if parts[-1].isdigit() else parts[-1]
    if value is ...:
        del node[last]
    else:
        node[last] = value
    return data


OBSTACLE_0 = REFERENCE["obstacles"][0]["center"]


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
        (edit("uav.alpha", ...), r"^uav\.alpha: required key is missing$"),
        (edit("ugv.vmax", 3.0), r"^ugv\.vmax: unknown key"),
        (edit("format", "ptr-mission-scenario/3"), r"^format = .ptr-mission-scenario/3.: must be"),
        (edit("planner.intervals", 3.5), r"^planner\.intervals = 3\.5: "),
        (edit("T0", float("nan")), r"^T0 = nan: "),
        (edit("uav.epsilon", 1.5), r"^uav\.epsilon = 1\.5: "),
        (edit("ugv.steer_max_deg", 95.0), r"^ugv\.steer_max_deg = 95\.0: "),
        (edit("ugv.start", [0.0, 0.0, 0.0]), r"^ugv\.start = \[0\.0, 0\.0, 0\.0\]: "),
        (edit("obstacles[1].semi_axes", [100.0, -5.0]), r"^obstacles\[1\]\.semi_axes\[1\] = -5\.0: "),
        (edit("uav.energy_max", 10000.0), r"^uav\.energy_max = 10000\.0: must exceed 2 \* uav\.gamma_max = 12000"),
        (edit("clusters[2].targets", [[12000.0 + 10 * i, 3000.0] for i in range(6)]),
         r"^clusters\[2\]\.targets: 6 targets but uav\.count = 5"),
        (edit("ugv.start", [*OBSTACLE_0, 0.0, 0.0]), r"^ugv\.start = \[5200\.0, 500\.0\]: inside obstacles\[0\]"),
        (edit("ugv.final", [24000.0, 1000.0, 0.0, 12.0]), r"^ugv\.final = .*: speed 12\.0 outside"),
        (edit("clusters[0].targets", [[2700.0, 2300.0], [7700.0, 2300.0]]),
         r"^clusters\[0\]\.targets \(targets 0, 1\): their rendezvous sets .* have no common point"),
        (edit("planner.intervals", 12), r"^planner\.intervals = 12: 5 windows of planner\.window_nodes = 3"),
        (edit("clusters[0].window", [2, 4]), r"^clusters\[1\]\.window: give a window for every cluster or for none"),
    ],
)
def test_bad_scenarios_are_rejected_with_one_message(data: dict, pattern: str) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        parse_scenario(data)


def _with_windows(windows: list[list[int]]) -> dict:
    data = copy.deepcopy(REFERENCE)
    for cluster, window in zip(data["clusters"], windows, strict=True):
        cluster["window"] = window
    return data


def test_windows_are_checked() -> None:
    ok = parse_scenario(_with_windows([[2, 4], [9, 11], [16, 18], [23, 25], [29, 31]]))
    assert [c.window for c in ok.clusters] == [(2, 4), (9, 11), (16, 18), (23, 25), (29, 31)]
    with pytest.raises(ScenarioError, match=r"^clusters\[1\]\.window = \[4, 6\]: overlaps the previous"):
        parse_scenario(_with_windows([[2, 4], [4, 6], [16, 18], [23, 25], [29, 31]]))
    with pytest.raises(ScenarioError, match=r"^clusters\[4\]\.window = \[33, 35\]: must satisfy .* N = 34"):
        parse_scenario(_with_windows([[2, 4], [9, 11], [16, 18], [23, 25], [33, 35]]))
    with pytest.raises(ScenarioError, match=r"^clusters\[0\]\.window = \[2, 3\]: 2 nodes, fewer than"):
        parse_scenario(_with_windows([[2, 3], [9, 11], [16, 18], [23, 25], [29, 31]]))


def test_unreadable_files(tmp_path) -> None:
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_obstacle_level() -> None:
    s = load_scenario(CASE_STUDY)
    ob = s.obstacles[0]
    assert ob.level(ob.center) == 0.0
    tip = ob.center + ob.semi_axes[0] * np.array([math.cos(ob.angle), math.sin(ob.angle)])
    assert ob.level(tip) == pytest.approx(1.0)
