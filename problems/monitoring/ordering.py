"""The visiting order of the clusters: an open travelling-salesman path.

    order = order_clusters(scenario, rendezvous)    # order.order, order.length, order.nn_length

The UGV goes from its start to its final position through one rendezvous
point per cluster (a point shared by the cluster's sets,
:func:`problems.monitoring.clustering.rendezvous_points`). The distance
between two points is the length of the shortest path around the obstacles
that the UGV's guess also drives (:func:`problems.monitoring.route.shortest_path`,
``clearance`` 50 m), or the straight segment when it clears every obstacle.

The path through all points with fixed ends is solved exactly by the
Held-Karp dynamic programme up to :data:`EXACT_MAX` clusters, and with the
OR-Tools routing library (guided local search, time-limited) above. The
nearest-neighbour order (from the start, the closest unvisited point next)
is always computed too, and the shorter of the two is kept: the order
returned is never longer than the nearest-neighbour one.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from problems.monitoring.route import _frame, arc_lengths, segment_level, shortest_path
from problems.monitoring.scenario import Scenario

#: Clusters up to which the order is solved exactly (Held-Karp: 2^K K^2 steps).
EXACT_MAX = 12

#: Clearance [m] of the distance paths from the obstacles (the guess route's).
CLEARANCE = 50.0

#: Time limit [s] of the routing search above :data:`EXACT_MAX`.
ROUTING_TIME_LIMIT = 0.5


@dataclass(frozen=True)
class Ordering:
    """A visiting order (cluster indices into the given rendezvous points) and its route length [m].

    ``optimal``: proved shortest (Held-Karp); ``nn_order``, ``nn_length``: the
    nearest-neighbour order and length; ``method``: ``"held-karp"``,
    ``"routing"`` or ``"nearest-neighbour"`` (when it was the shorter)."""

    order: tuple[int, ...]
    length: float
    optimal: bool
    method: str
    nn_order: tuple[int, ...]
    nn_length: float
    seconds: float


def distance_matrix(scenario: Scenario, points: np.ndarray, clearance: float = CLEARANCE) -> np.ndarray:
    """``[M, M]`` path lengths around the obstacles between ``points [M, 2]``."""
    P = np.asarray(points, float)
    M = len(P)
    D = np.linalg.norm(P[:, None, :] - P[None, :, :], axis=2)
    if not scenario.obstacles:
        return D
    i, j = np.triu_indices(M, 1)
    blocked = np.zeros(i.size, bool)
    for ob in scenario.obstacles:
        A, c = _frame(ob, clearance)
        blocked |= segment_level(A, c, P[i], P[j]) < 1.0
    for a, b in zip(i[blocked], j[blocked], strict=True):
        D[a, b] = D[b, a] = float(arc_lengths(shortest_path(scenario.obstacles, P[a], P[b], clearance))[-1])
    return D


def path_length(D: np.ndarray, order: tuple[int, ...] | list[int]) -> float:
    """Length of start -> order -> final, with ``D`` over ``[start, clusters..., final]``."""
    nodes = [0, *(k + 1 for k in order), len(D) - 1]
    return float(sum(D[a, b] for a, b in itertools.pairwise(nodes)))


def nearest_neighbour(D: np.ndarray) -> tuple[int, ...]:
    """From the start, the nearest unvisited cluster next (ties: the lower index)."""
    K = len(D) - 2
    left, at, out = set(range(K)), 0, []
    while left:
        k = min(left, key=lambda c: (D[at, c + 1], c))
        out.append(k)
        left.remove(k)
        at = k + 1
    return tuple(out)


def held_karp(D: np.ndarray) -> tuple[tuple[int, ...], float]:
    """The shortest open path start -> all clusters -> final (exact, ``O(2^K K^2)``)."""
    K = len(D) - 2
    if K == 0:
        return (), float(D[0, 1])
    C = D[1 : K + 1, 1 : K + 1]
    full = 1 << K
    cost = np.full((full, K), np.inf)
    parent = np.full((full, K), -1, int)
    for k in range(K):
        cost[1 << k, k] = D[0, k + 1]
    bits = np.arange(K)
    for mask in range(1, full):
        row = cost[mask]
        if not np.isfinite(row).any():
            continue
        absent = ((mask >> bits) & 1) == 0
        if not absent.any():
            continue
        # cand[j, k]: reach k (absent) from j (in mask)
        cand = row[:, None] + C
        best_j = np.argmin(cand, axis=0)
        best = cand[best_j, bits]
        for k in bits[absent]:
            m2 = mask | (1 << k)
            if best[k] < cost[m2, k]:
                cost[m2, k] = best[k]
                parent[m2, k] = best_j[k]
    total = cost[full - 1] + D[1 : K + 1, K + 1]
    k = int(np.argmin(total))
    length = float(total[k])
    order, mask = [], full - 1
    while k >= 0:
        order.append(k)
        k, mask = int(parent[mask, k]), mask & ~(1 << k)
    return tuple(order[::-1]), length


def routing(D: np.ndarray, first: tuple[int, ...], time_limit: float = ROUTING_TIME_LIMIT) -> tuple[int, ...]:
    """OR-Tools routing (one vehicle, start and end fixed), started from ``first``."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    M = len(D)
    scale = 1000.0 / max(float(D.max()), 1e-9) * 1000.0  # integer arc costs, about 1e6 for the longest
    arcs = np.rint(D * scale).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(M, 1, [0], [M - 1])
    model = pywrapcp.RoutingModel(manager)
    cb = model.RegisterTransitCallback(lambda a, b: int(arcs[manager.IndexToNode(a), manager.IndexToNode(b)]))
    model.SetArcCostEvaluatorOfAllVehicles(cb)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(int(1000 * time_limit))
    initial = model.ReadAssignmentFromRoutes([[k + 1 for k in first]], True)
    solution = model.SolveFromAssignmentWithParameters(initial, params) if initial else model.SolveWithParameters(
        params)
    if solution is None:
        return first
    out, index = [], model.Start(0)
    while not model.IsEnd(index):
        node = manager.IndexToNode(index)
        if 0 < node < M - 1:
            out.append(node - 1)
        index = solution.Value(model.NextVar(index))
    return tuple(out)


def order_clusters(scenario: Scenario, rendezvous: np.ndarray) -> Ordering:
    """The visiting order of the clusters whose rendezvous points are ``rendezvous [K, 2]`` (module docstring)."""
    t0 = time.perf_counter()
    points = np.vstack([scenario.ugv_start[:2], np.asarray(rendezvous, float).reshape(-1, 2),
                        scenario.ugv_final[:2]])
    D = distance_matrix(scenario, points)
    nn = nearest_neighbour(D)
    nn_len = path_length(D, nn)
    K = len(points) - 2
    if K <= EXACT_MAX:
        order, length = held_karp(D)
        optimal, method = True, "held-karp"
    else:
        order = routing(D, nn)
        length, optimal, method = path_length(D, order), False, "routing"
    if nn_len <= length:
        order, length, method = nn, nn_len, ("nearest-neighbour" if not optimal else method)
    return Ordering(tuple(int(k) for k in order), float(length), optimal, method, nn, nn_len,
                    time.perf_counter() - t0)


#: Clusters up to which :func:`candidate_orders` ranks every order (8! = 40320).
RANK_ALL_MAX = 8


def candidate_orders(scenario: Scenario, rendezvous: np.ndarray, count: int) -> list[tuple[int, ...]]:
    """Up to ``count`` distinct orders to re-solve the UGV problem for, shortest
    first: the ``count`` shortest of all orders up to :data:`RANK_ALL_MAX`
    clusters, else the order of :func:`order_clusters`; with ``count >= 2``
    the nearest-neighbour order is always among them."""
    ordering = order_clusters(scenario, rendezvous)
    points = np.vstack([scenario.ugv_start[:2], np.asarray(rendezvous, float).reshape(-1, 2), scenario.ugv_final[:2]])
    K = len(points) - 2
    if K <= RANK_ALL_MAX:
        D = distance_matrix(scenario, points)
        ranked = sorted(itertools.permutations(range(K)), key=lambda p: (path_length(D, p), p))
        out = [tuple(int(k) for k in p) for p in ranked[:count]]
    else:
        out = [ordering.order]
    if count >= 2 and ordering.nn_order not in out:
        out = [*out[: count - 1], ordering.nn_order]
    return out[:count]


__all__ = ["Ordering", "candidate_orders", "distance_matrix", "held_karp", "nearest_neighbour", "order_clusters",
           "path_length", "routing"]
