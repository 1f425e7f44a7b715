"""Shared fixtures: the case-study UAV and its recovery law (one SDP per session), the reference
mission planned once per session through the command line, and test_check.py's small mission (one
cluster, two UAVs: ``scenario`` and its hand-built ``plan``, per module) for the modules that read it;
a module with a scenario or plan of its own defines its fixture, which takes precedence."""

from __future__ import annotations

import copy

import pytest

from problems.monitoring.reachable import recovery_law
from problems.monitoring.scenario import Scenario, parse_scenario
from problems.monitoring.uav import case_study_uav


@pytest.fixture(scope="session")
def uav():
    return case_study_uav()


@pytest.fixture(scope="session")
def law(uav):
    return recovery_law(uav)


@pytest.fixture(scope="session")
def planned_mission(tmp_path_factory):
    """Plan the reference mission once per session through ``ptr-mission plan`` (``main``): exit code,
    output folder, and the mission itself (to re-run the writing stage without planning again)."""
    import problems.monitoring.mission as mission_module
    from problems.monitoring.cli import main

    out = tmp_path_factory.mktemp("mission")
    kept = []
    real = mission_module.plan_mission

    def keep(*args, **kwargs):
        kept.append(real(*args, **kwargs))
        return kept[-1]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(mission_module, "plan_mission", keep)
        code = main(["plan", "--out", str(out), "--quiet"])
    return code, out, kept[0]


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    """test_check.py's small mission (``SCENARIO``)."""
    from tests.problems.monitoring.test_check import SCENARIO

    return parse_scenario(copy.deepcopy(SCENARIO))


@pytest.fixture(scope="module")
def plan(scenario: Scenario) -> dict:
    """test_check.py's hand-built plan of the small mission (``build_plan``)."""
    from tests.problems.monitoring.test_check import build_plan

    return build_plan(recovery_law(scenario.uav), scenario)
