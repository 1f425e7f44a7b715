"""The visiting order: exact against all permutations, never longer than nearest neighbour."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from problems.monitoring.ordering import (
    distance_matrix,
    held_karp,
    nearest_neighbour,
    order_clusters,
    path_length,
    routing,
)
from problems.monitoring.route import _frame, segment_level, shortest_path
from problems.monitoring.scenario import parse_scenario
from tests.problems.monitoring.targets_helpers import flat_reference, random_targets


def _random_D(rng: np.random.Generator, M: int) -> np.ndarray:
    P = rng.uniform(0.0, 10000.0, (M, 2))
    return np.linalg.norm(P[:, None] - P[None], axis=2)


@pytest.mark.parametrize("K", [0, 1, 2, 3, 5, 7])
def test_held_karp_is_the_shortest_of_all_orders(K: int) -> None:
    rng = np.random.default_rng(K)
    for _ in range(5):
        D = _random_D(rng, K + 2)
        order, length = held_karp(D)
        best = min(path_length(D, p) for p in itertools.permutations(range(K)))
        assert sorted(order) == list(range(K))
        assert length == pytest.approx(best, rel=1e-12) and path_length(D, order) == pytest.approx(length)


def test_held_karp_on_an_asymmetric_detour() -> None:
    # Points on a line, visited out of the nearest-neighbour order: NN from 0 goes to 1 (closest) then far.
    x = np.array([0.0, 1.0, -1.5, 10.0])  # start, clusters 0..1, final... (start=0, c0=1, c1=-1.5, final=10)
    D = np.abs(x[:, None] - x[None, :])
    order, length = held_karp(D)
    assert order == (1, 0) and length == pytest.approx(1.5 + 2.5 + 9.0)
    assert nearest_neighbour(D) == (0, 1) and path_length(D, (0, 1)) == pytest.approx(1 + 2.5 + 11.5)


@pytest.mark.parametrize("seed", range(8))
def test_routing_is_never_longer_than_its_start_and_visits_all(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    K = 13 + 2 * seed
    D = _random_D(rng, K + 2)
    nn = nearest_neighbour(D)
    order = routing(D, nn, time_limit=0.2)
    assert sorted(order) == list(range(K))
    assert path_length(D, order) <= path_length(D, nn) + 1e-6


def test_distances_go_round_the_obstacles() -> None:
    scenario = parse_scenario(flat_reference())
    P = np.array([[3000.0, 500.0], [7500.0, 500.0], [12000.0, 800.0], [20000.0, 700.0], [17000.0, 700.0]])
    for ob in scenario.obstacles:
        assert np.all(ob.level(P) > 1.0)
    D = distance_matrix(scenario, P)
    assert np.allclose(D, D.T) and np.all(np.diag(D) == 0)
    straight = np.linalg.norm(P[:, None] - P[None], axis=2)
    assert np.all(D >= straight - 1e-9)
    for a, b in itertools.combinations(range(len(P)), 2):
        path = shortest_path(scenario.obstacles, P[a], P[b], 50.0)
        for ob in scenario.obstacles:
            A, c = _frame(ob, 0.0)
            assert np.all(segment_level(A, c, path[:-1], path[1:]) >= 1.0)
        assert D[a, b] == pytest.approx(float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    assert D[0, 1] > straight[0, 1] + 100.0  # obstacle 0 lies across this one


@pytest.mark.parametrize("seed", range(20))
def test_the_order_is_never_longer_than_nearest_neighbour(seed: int) -> None:
    scenario = random_targets(200 + seed, n=[3, 8, 14, 20, 25][seed % 5])
    rng = np.random.default_rng(seed)
    K = int(rng.integers(1, 20))
    pts = scenario.targets[rng.choice(len(scenario.targets), size=min(K, len(scenario.targets)), replace=False)]
    ordering = order_clusters(scenario, pts)
    assert sorted(ordering.order) == list(range(len(pts)))
    assert ordering.length <= ordering.nn_length + 1e-6
    D = distance_matrix(scenario, np.vstack([scenario.ugv_start[:2], pts, scenario.ugv_final[:2]]))
    assert ordering.length == pytest.approx(path_length(D, ordering.order))
    assert ordering.nn_length == pytest.approx(path_length(D, nearest_neighbour(D)))
    if len(pts) <= 7:
        assert ordering.optimal
        assert ordering.length == pytest.approx(min(path_length(D, p) for p in itertools.permutations(range(len(pts)))))
