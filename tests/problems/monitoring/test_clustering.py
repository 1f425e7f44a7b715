"""The clustering: feasible groups, the fewest of them, against independent answers.

Two independent references for the count:

* brute force (up to 9 targets): every subset of at most ``uav.count``
  targets tested directly with the batched common-point problem (no pruning,
  no Helly), then the exact set-partition recursion over subsets;
* for up to 25 targets without obstacles, a MILP of another formulation
  (HiGHS through SciPy): targets assigned to numbered clusters, forbidden
  pairs and triples (by Helly's theorem these decide every group), capacity.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
from scipy.optimize import Bounds, LinearConstraint, milp

from problems.monitoring.clustering import (
    CLUSTER_LEVEL,
    _Lattice,
    cluster_targets,
    common_levels,
    feasible_groups,
    pair_levels,
    point_levels,
)
from problems.monitoring.scenario import parse_scenario
from tests.problems.monitoring.targets_helpers import flat_reference, random_targets


def test_common_levels_match_the_loaders_test(law) -> None:
    rng = np.random.default_rng(3)
    for m in (2, 3, 4, 5):
        groups = rng.uniform(0.0, 1800.0, (6, m, 2))
        points, levels = common_levels(law, 6000.0, groups)
        for g, z, v in zip(groups, points, levels, strict=True):
            z_ref, v_ref = law.common_rendezvous_point(g, 6000.0)
            assert v == pytest.approx(v_ref, rel=1e-5, abs=1e-7)
            # The point reaches that level against every target, and no better point exists nearby.
            assert point_levels(law, 6000.0, g, z).max() == pytest.approx(v, rel=1e-5, abs=1e-7)
            assert np.linalg.norm(z - z_ref) < 5.0


def test_pair_levels_are_the_pairs_common_level(law) -> None:
    rng = np.random.default_rng(4)
    P = rng.uniform(0.0, 2500.0, (6, 2))
    pl = pair_levels(law, 4000.0, P)
    for i, j in itertools.combinations(range(6), 2):
        assert pl[i, j] == pytest.approx(law.common_rendezvous_point(P[[i, j]], 4000.0)[1], rel=1e-5, abs=1e-7)


def _brute_force_count(scenario, law) -> int:
    """The fewest feasible groups by testing every subset directly and the exact subset recursion."""
    P, cap, gamma = scenario.targets, scenario.uav_count, scenario.uav.gamma_max
    n = len(P)
    lattice = _Lattice(scenario, law, CLUSTER_LEVEL)
    feasible = {1 << j for j in range(n)}
    for m in range(2, min(cap, n) + 1):
        subsets = list(itertools.combinations(range(n), m))
        _, levels = common_levels(law, gamma, P[np.array(subsets)])
        for s, v in zip(subsets, levels, strict=True):
            common = lattice.common(s)
            if v <= CLUSTER_LEVEL and (common is None or common):
                feasible.add(sum(1 << j for j in s))

    @functools.cache
    def fewest(mask: int) -> int:
        if mask == 0:
            return 0
        low = mask & -mask
        return min(1 + fewest(mask & ~s) for s in feasible if s & low and s & mask == s)

    return fewest((1 << n) - 1)


def _is_partition(groups, n: int, cap: int) -> bool:
    flat = sorted(j for g in groups for j in g)
    return flat == list(range(n)) and all(1 <= len(g) <= cap for g in groups)


def _check_groups(scenario, law, clustering) -> None:
    """Every chosen group is feasible by the loader's own test and its point is shared and outside the obstacles."""
    P, gamma = scenario.targets, scenario.uav.gamma_max
    assert _is_partition(clustering.groups, len(P), scenario.uav_count)
    for g, z, v in zip(clustering.groups, clustering.rendezvous, clustering.levels, strict=True):
        if len(g) > 1:
            assert law.common_rendezvous_point(P[list(g)], gamma)[1] <= CLUSTER_LEVEL + 1e-6
        assert point_levels(law, gamma, P[list(g)], z).max() <= CLUSTER_LEVEL + 1e-6
        assert v <= CLUSTER_LEVEL + 1e-6
        for ob in scenario.obstacles:
            assert ob.level(z) > 1.0


@pytest.mark.parametrize("seed", range(40))
def test_the_count_is_the_brute_force_optimum(seed: int, law) -> None:
    n = 1 + seed % 9
    scenario = random_targets(seed, n=n)
    clustering = cluster_targets(scenario, law)
    _check_groups(scenario, law, clustering)
    assert clustering.optimal and clustering.method == "cp-sat"
    assert len(clustering.groups) == _brute_force_count(scenario, law) == clustering.lower_bound


def _milp_count(scenario, law) -> int:
    """Another formulation: y[j, c] (target j in cluster c), u[c] (cluster c used), minimize sum u;
    each target once, at most uav.count per cluster, no forbidden pair or triple in one cluster."""
    P, cap, gamma = scenario.targets, scenario.uav_count, scenario.uav.gamma_max
    n = len(P)
    C = n  # enough clusters for anything
    pl = pair_levels(law, gamma, P)
    bad_pairs = [(i, j) for i, j in itertools.combinations(range(n), 2) if pl[i, j] > CLUSTER_LEVEL]
    tri = [t for t in itertools.combinations(range(n), 3)
           if all(pl[a, b] <= CLUSTER_LEVEL for a, b in itertools.combinations(t, 2))]
    bad_triples = []
    if tri:
        _, lv = common_levels(law, gamma, P[np.array(tri)])
        bad_triples = [t for t, v in zip(tri, lv, strict=True) if v > CLUSTER_LEVEL]
    nv = n * C + C

    def y(j, c):
        return j * C + c

    rows, lo, hi = [], [], []

    def add(coefs: dict[int, float], lower: float, upper: float) -> None:
        r = np.zeros(nv)
        for k, v in coefs.items():
            r[k] += v
        rows.append(r)
        lo.append(lower)
        hi.append(upper)

    for j in range(n):
        add({y(j, c): 1.0 for c in range(C)}, 1, 1)
    for c in range(C):
        add({**{y(j, c): 1.0 for j in range(n)}, n * C + c: -cap}, -np.inf, 0)
        if c:
            add({n * C + c: 1.0, n * C + c - 1: -1.0}, -np.inf, 0)  # symmetry: use clusters in order
        for i, j in bad_pairs:
            add({y(i, c): 1.0, y(j, c): 1.0}, -np.inf, 1)
        for a, b, d in bad_triples:
            add({y(a, c): 1.0, y(b, c): 1.0, y(d, c): 1.0}, -np.inf, 2)
    cost = np.r_[np.zeros(n * C), np.ones(C)]
    res = milp(cost, constraints=LinearConstraint(np.array(rows), lo, hi), integrality=np.ones(nv),
               bounds=Bounds(0, 1), options={"time_limit": 60})
    assert res.success, res.message
    return round(res.fun)


@pytest.mark.parametrize("seed", range(12))
def test_the_count_is_the_milp_optimum_up_to_25_targets(seed: int, law) -> None:
    n = [10, 13, 16, 19, 22, 25][seed % 6]
    scenario = random_targets(100 + seed, n=n, obstacles=False)
    clustering = cluster_targets(scenario, law)
    _check_groups(scenario, law, clustering)
    assert clustering.optimal
    assert len(clustering.groups) == _milp_count(scenario, law)


def test_feasible_groups_are_closed_under_subsets(law) -> None:
    scenario = random_targets(7, n=14)
    groups, cost, _ = feasible_groups(scenario, law)
    family = set(groups)
    assert len(family) == len(groups)
    for g in groups:
        assert len(g) <= scenario.uav_count
        for m in range(1, len(g)):
            for s in itertools.combinations(g, m):
                assert s in family
        assert cost[g] <= CLUSTER_LEVEL + 1e-9


def test_the_reference_targets_give_at_most_five_clusters(law) -> None:
    scenario = parse_scenario(flat_reference())
    clustering = cluster_targets(scenario, law)
    _check_groups(scenario, law, clustering)
    assert len(clustering.groups) <= 5 and clustering.optimal
    # Here the fewest clusters are the reference's own.
    assert sorted(clustering.groups) == [(0, 1, 2), (3, 4, 5, 6), (7, 8, 9, 10, 11), (12, 13, 14), (15, 16, 17)]


def test_one_uav_means_one_target_per_cluster(law) -> None:
    data = flat_reference()
    data["uav"]["count"] = 1
    data["planner"]["intervals"] = 60
    scenario = parse_scenario(data)
    clustering = cluster_targets(scenario, law)
    assert sorted(clustering.groups) == [(j,) for j in range(18)]
