"""Shared fixtures: the case-study UAV and its recovery law (one SDP per session)."""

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
