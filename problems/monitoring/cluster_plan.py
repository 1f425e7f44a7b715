"""From a flat target list to the clusters, their order and their windows.

    choice = choose_clusters(scenario, law)          # a version-2 [[targets]] scenario, or --cluster auto
    ugv = plan_ugv(choice.scenario, law, layout=choice.layout)

The clusters are the fewest feasible groups (:mod:`problems.monitoring.clustering`),
visited in the shortest order around the obstacles
(:mod:`problems.monitoring.ordering`); the result is the scenario a
version-1 file with these clusters, in this order and without fixed windows,
would give (:func:`problems.monitoring.scenario.with_clusters`), so that
Algorithm 1 runs on it unchanged. The windows are placed as for such a file
(:func:`problems.monitoring.ugv_guess.auto_windows`), the guess driving
through the rendezvous points the clustering chose (outside the obstacles).
``planner.intervals`` must hold the windows, with an interval at least on
every leg: else ``ScenarioError`` (exit 2, nothing planned).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from problems.monitoring.clustering import Clustering, cluster_targets
from problems.monitoring.ordering import Ordering, distance_matrix, order_clusters, path_length
from problems.monitoring.reachable import RecoveryLaw
from problems.monitoring.scenario import Scenario, ScenarioError, min_window_intervals, with_clusters
from problems.monitoring.ugv import WindowLayout
from problems.monitoring.ugv_guess import auto_windows


@dataclass(frozen=True)
class ClusterChoice:
    """The clustered scenario, its window layout, and how they were chosen."""

    scenario: Scenario
    layout: WindowLayout
    clustering: Clustering
    ordering: Ordering

    def record(self) -> dict[str, Any]:
        """The plan file's extra key ``clustering`` (the clusters themselves are ``windows[].targets``)."""
        c, o = self.clustering, self.ordering
        return {
            "source": "computed",
            "clusters": [list(cl.target_ids) for cl in self.scenario.clusters],
            "count": len(c.groups),
            "count_optimal": bool(c.optimal),
            "count_lower_bound": int(c.lower_bound),
            "method": c.method,
            "feasible_groups": int(c.feasible_groups),
            "order": [int(k) for k in o.order],
            "order_method": o.method,
            "order_optimal": bool(o.optimal),
            "route_length_m": float(o.length),
            "nearest_neighbour_length_m": float(o.nn_length),
            "rendezvous": np.asarray(self.layout.rendezvous, float).tolist(),
            "seconds": float(c.seconds + o.seconds),
            **({"target_names": list(self.scenario.target_names)} if any(self.scenario.target_names) else {}),
        }


def choose_clusters(
    scenario: Scenario,
    law: RecoveryLaw,
    *,
    clustering: Clustering | None = None,
    order: str | tuple[int, ...] = "best",
) -> ClusterChoice:
    """Cluster, order and lay out the windows of ``scenario``'s targets (module docstring).

    ``clustering``: reuse one already computed; ``order``: ``"best"`` (the
    shortest order found), ``"nearest-neighbour"`` (its order, for
    comparison) or an explicit order (indices into ``clustering.groups``)."""
    clustering = clustering or cluster_targets(scenario, law)
    ordering = order_clusters(scenario, clustering.rendezvous)
    if order == "nearest-neighbour":
        ordering = dataclasses.replace(ordering, order=ordering.nn_order, length=ordering.nn_length,
                                       optimal=False, method="nearest-neighbour")
    elif isinstance(order, tuple):
        if sorted(order) != list(range(len(clustering.groups))):
            raise ValueError(f"choose_clusters: order {order} is not an order of {len(clustering.groups)} clusters")
        points = np.vstack([scenario.ugv_start[:2], clustering.rendezvous, scenario.ugv_final[:2]])
        length = path_length(distance_matrix(scenario, points), order)
        ordering = dataclasses.replace(ordering, order=tuple(order), length=length,
                                       optimal=ordering.optimal and length <= ordering.length + 1e-9,
                                       method="given" if tuple(order) != ordering.order else ordering.method)
    elif order != "best":
        raise ValueError(f"choose_clusters: order must be 'best', 'nearest-neighbour' or a tuple, not {order!r}")
    groups = [clustering.groups[k] for k in ordering.order]
    clustered = with_clusters(scenario, groups, "computed")
    K, W = len(groups), scenario.window_nodes
    need = min_window_intervals(K, W)
    if scenario.N < need:
        bound = "the fewest possible" if clustering.optimal else f"at least {clustering.lower_bound} are needed"
        raise ScenarioError(
            f"planner.intervals = {scenario.N}: the targets form {K} clusters ({bound}), whose windows of "
            f"planner.window_nodes = {W} nodes need N >= {need}"
        )
    rv = clustering.rendezvous[list(ordering.order)]
    try:
        windows = auto_windows(clustered, rv)
    except ValueError as err:
        raise ScenarioError(f"planner.intervals = {scenario.N}: cannot place {K} windows ({err})") from None
    return ClusterChoice(clustered, WindowLayout(windows, rv), clustering, ordering)


__all__ = ["ClusterChoice", "choose_clusters"]
