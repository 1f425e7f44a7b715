"""The planner side's typed plan reader: it reads the plan file the planner writes (the reference
mission, through ``ptr-mission plan``) to the planner's own numbers, and a malformed file raises one
message naming the key at fault."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from problems.monitoring.plan_reader import PlanReadError, read_leg_motion, read_plan


@pytest.fixture(scope="module")
def written(planned_mission):
    """The reference mission's plan.json as the planner wrote it, and the mission it wrote it from."""
    _, out, mission = planned_mission
    return json.loads((out / "plan.json").read_text()), mission


def test_reads_the_planners_file_to_the_planners_numbers(written) -> None:
    raw, mission = written
    plan = read_plan(raw, scenario=mission.scenario.name)
    assert plan.scenario == mission.scenario.name and plan.status == raw["status"]
    np.testing.assert_array_equal(plan.ugv.t, mission.ugv.t)
    np.testing.assert_array_equal(plan.ugv.X, mission.ugv.X)
    np.testing.assert_array_equal(plan.ugv.U, mission.ugv.U)
    assert plan.T_f == plan.ugv.t[-1]
    np.testing.assert_array_equal(plan.reachable_set.K, mission.law.K)
    np.testing.assert_array_equal(plan.reachable_set.P_c, mission.law.P_c)
    assert [(w.k1, w.k2) for w in plan.windows] == [tuple(w) for w in mission.ugv.windows]
    assert [w.targets for w in plan.windows] == [tuple(c.target_ids) for c in mission.scenario.clusters]
    assert len(plan.sorties) == len(mission.sorties) == 18
    for read, s in zip(plan.sorties, mission.sorties, strict=True):
        assert (read.uav, read.target, read.cluster) == (s.uav, s.target, s.cluster)
        assert read.times == (s.launch.t_l, s.launch.t_b, s.recovery.t_e, s.recovery.t_r)
        np.testing.assert_array_equal(read.launch.X, s.launch.trajectory.X)
        np.testing.assert_array_equal(read.recovery.U, s.recovery.trajectory.U)
        assert read.recovery.energy == s.recovery.energy
        assert plan.gammas()[read.target] == pytest.approx(s.gamma, rel=1e-12)


def _spoil(raw: dict, path: tuple, value: object) -> dict:
    bad = copy.deepcopy(raw)
    node = bad
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return bad


@pytest.mark.parametrize(("path", "value", "message"), [
    (("sorties", 2, "launch", "energy"), KeyError, "sorties[2].launch.energy: required key is missing"),
    (("ugv", "x"), [[0.0, 0.0, 0.0]], "ugv.x: must be 35 x 4, got 1 x 3"),
    (("reachable_set", "P_c", 1, 1), float("nan"), "reachable_set.P_c: must hold finite numbers (and not be empty)"),
    (("windows", 1, "gamma"), [1.0], "windows[1]: targets and gamma must be lists of the same length"),
    (("sorties", 0, "uav"), 1.5, "sorties[0].uav: must be an integer, got 1.5"),
    (("sorties", 4, "recovery", "t", 3), 0.0, "sorties[4].recovery.t: must hold at least 2 strictly increasing times"),
    (("ugv", "t", 5), 0.0, "ugv.t: must hold at least 2 strictly increasing node times"),
    (("format",), "ptr-mission-plan/0", "format = 'ptr-mission-plan/0': must be 'ptr-mission-plan/1'"),
])
def test_a_malformed_plan_is_one_message_naming_the_key(written, path, value, message) -> None:
    raw, mission = written
    with pytest.raises(PlanReadError) as caught:
        read_plan(_spoil(raw, path, value), scenario=mission.scenario.name)
    assert str(caught.value) == message


def test_another_scenarios_name_is_refused(written) -> None:
    raw, _ = written
    with pytest.raises(PlanReadError, match=r"^scenario = 'paper-case-study': the scenario given is 'other'$"):
        read_plan(raw, scenario="other")


def test_a_drawing_reads_a_legs_motion_without_its_energy() -> None:
    leg = {"t": [0.0], "x": [[1.0, 2.0, 0.0, 0.0]], "u": [[0.0, 0.0]]}
    t, X, U = read_leg_motion(leg, "leg", min_times=1)
    assert t.shape == (1,) and X.shape == (1, 4) and U.shape == (1, 2)
    with pytest.raises(PlanReadError, match=r"^leg\.t: must hold at least 2 strictly increasing times$"):
        read_leg_motion(leg, "leg")
