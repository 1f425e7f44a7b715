"""Two reference-style generated scenarios, unlike the reference one (another cluster count,
another obstacle layout), planned end to end and checked independently."""

from __future__ import annotations

import pytest

from problems.monitoring.check import check_plan
from problems.monitoring.generate import random_scenario
from problems.monitoring.mission import plan_mission
from problems.monitoring.plan_file import plan_dict


@pytest.mark.parametrize(
    ("seed", "clusters", "obstacles"),
    [
        (1, 4, 3),  # 4 clusters, 3 obstacles, N = 28
        (2, 6, 0),  # 6 clusters, no obstacle, N = 36 (its UGV plan takes 220 iterations: a flat valley)
    ],
)
def test_generated_scenario_is_planned_and_passes_the_check(seed: int, clusters: int, obstacles: int) -> None:
    scenario, _ = random_scenario(seed, style="reference")
    assert len(scenario.clusters) == clusters and len(scenario.obstacles) == obstacles
    mission = plan_mission(scenario)
    plan = plan_dict(mission)
    assert plan["status"] == "converged", mission.ugv.result.message
    report = check_plan(scenario, plan)
    assert report.ok, "\n".join(v.message for v in report.violations)
    assert len(plan["sorties"]) == len(scenario.targets)
