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


def test_sorties_planned_on_worker_processes_equal_those_planned_here(planned_mission) -> None:
    """``ptr-mission plan`` solves the sorties on 2 processes (its default): the
    first target of every other cluster, planned again here one after another,
    gives bit for bit the same flights, times and iteration counts."""
    import dataclasses

    from problems.monitoring.mission import SortiePlanner, sortie_tasks

    _, _, mission = planned_mission
    tasks = sortie_tasks(mission.scenario, mission.ugv)
    assert [(t.cluster, t.target) for t in tasks] == [(s.cluster, s.target) for s in mission.sorties]
    planner = SortiePlanner(mission.scenario, mission.law, mission.ugv)
    picked = [i for i, t in enumerate(tasks) if t.uav == 0 and t.cluster % 2 == 0]
    assert len(picked) >= 2
    for i in picked:
        here, there = planner.plan(tasks[i]), mission.sorties[i]
        for leg in ("launch", "recovery"):
            a, b = getattr(here, leg), getattr(there, leg)
            for name in ("t", "X", "U"):
                np.testing.assert_array_equal(getattr(a.trajectory, name), getattr(b.trajectory, name))
            assert a.iterations == b.iterations and a.optimized == b.optimized
        assert dataclasses.replace(here, solve_s=0.0, launch=None, recovery=None) == dataclasses.replace(
            there, solve_s=0.0, launch=None, recovery=None)


def test_sorties_stay_in_the_process_inside_a_daemonic_worker(monkeypatch) -> None:
    """A sweep's Dask workers are daemonic processes, which may not start
    processes: the sorties then run in the worker itself."""
    import multiprocessing as mp

    from problems.monitoring.mission import sortie_workers

    assert sortie_workers(2, 18) == 2 and sortie_workers(4, 3) == 3 and sortie_workers(0, 5) == 1
    monkeypatch.setattr(mp.current_process(), "daemon", True, raising=False)
    assert sortie_workers(2, 18) == 1
