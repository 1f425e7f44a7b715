"""Shared fixtures: the case-study UAV and its recovery law (one SDP per session), and the reference
mission planned once per session through the command line."""

from __future__ import annotations

import pytest

from problems.monitoring.reachable import recovery_law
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
