"""Pieces of Algorithm 1's pipeline (``mission.py``) that need no solve."""

from __future__ import annotations

import numpy as np
import pytest

from problems.monitoring.mission import return_budgets
from problems.monitoring.scenario import load_scenario
from problems.monitoring.uav import CASE_STUDY


def test_return_budgets_cover_every_window_node(law) -> None:
    """A solver that met (25) only to 1e-6 relative: the budget is raised to
    the level the nodes reach, so that each node is in R_K(p_m, gamma)."""
    scenario = load_scenario(CASE_STUDY)
    windows = ((2, 4), (9, 11), (16, 18), (23, 25), (30, 32))[: len(scenario.clusters)]
    X = np.zeros((scenario.N + 1, 4))
    for cluster, (k1, k2) in zip(scenario.clusters, windows, strict=True):
        X[k1 : k2 + 1, :2] = cluster.targets.mean(axis=0)
    Pe = law.P_e[:2, :2]
    level = np.zeros(len(scenario.targets))
    for cluster, (k1, _) in zip(scenario.clusters, windows, strict=True):
        d = X[k1, :2] - cluster.targets
        level[list(cluster.target_ids)] = np.einsum("ji,il,jl->j", d, Pe, d)
    p = level / scenario.uav.gamma_max
    p[0] *= 1.0 - 1e-6  # target 0's budget: just short of its nodes' level
    p[1] *= 2.0  # target 1's: above it, kept
    gamma = return_budgets(scenario, law, X, windows, p)
    assert gamma[0] == level[0]
    assert gamma[1] == pytest.approx(2.0 * level[1], rel=1e-14)
    np.testing.assert_allclose(gamma, np.maximum(p * scenario.uav.gamma_max, level), rtol=1e-15)
    for cluster, (k1, k2) in zip(scenario.clusters, windows, strict=True):
        for j, p_m in zip(cluster.target_ids, cluster.targets, strict=True):
            inside = law.R_e(p_m, gamma[j]).contains(X[k1 : k2 + 1, :2], 0.0)
            assert np.all(inside), (j, gamma[j])
