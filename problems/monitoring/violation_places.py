"""Where on the map a violation of the independent check happened.

    place = locate(violation, scenario, timeline)    # Place(x, y, t, how) or None

The checker (:mod:`problems.monitoring.check`) reports each violation as an
item, a ``where`` (node, nodes, obstacle, target, cluster, UAV, sortie) and a
message with the numbers. :func:`locate` turns that into a point of the map,
and a time when the violation has one, by the first rule that applies:

1. the message's own coordinates ``(x, y)`` for the items whose messages give
   the point at fault (an obstacle entered at or between nodes, a launch or
   recovery that starts or ends in the wrong place);
2. the UGV's integrated position at the message's ``t = ...`` (the path's
   speed and rendezvous sets between nodes);
3. the UAV's position at the message's ``t = ...`` for a sortie's leg
   (dynamics, envelope at a point of the leg);
4. node k's position for a message "at node k" or a ``where`` naming a node;
5. the target's position for a ``where`` naming a target, the centroid of
   the cluster's targets for a cluster, the centre of an obstacle, the target
   of ``sorties[i]``.

Violations of the reachable set, of the file's format, of a UAV's schedule as
a whole, or of the windows' count have no place: the viewer lists them in its
verdict but draws no marker.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from problems.monitoring.scenario import Scenario
from problems.monitoring.timeline import Timeline

_NUMBER = r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?"
_POINT = re.compile(rf"\(({_NUMBER}), ({_NUMBER})\)")
_AT_TIME = re.compile(rf"\bt(?:_[lr])? = ({_NUMBER}) s")
_AT_NODE = re.compile(r"\bat node (\d+)")
_NODE = re.compile(r"\bnodes? (\d+)")
_TARGET = re.compile(r"^target (\d+)")
_CLUSTER = re.compile(r"^cluster (\d+)")
_OBSTACLE = re.compile(r"^obstacle (\d+)")
_SORTIE = re.compile(r"^sorties\[(\d+)\]")

_POINT_ITEMS = ("ugv.node_obstacles", "ugv.path_obstacles", "sorties.launch", "sorties.recovery")
_UGV_TIME_ITEMS = ("ugv.path_speed", "windows.path")
_UAV_TIME_ITEMS = ("sorties.dynamics", "sorties.envelope")


@dataclass(frozen=True)
class Place:
    """A point of the map ``(x, y)`` [m], the time ``t`` [s] the violation refers to (None if none),
    and ``how`` it was found (one of the rules of the module docstring)."""

    x: float
    y: float
    t: float | None
    how: str


def _time(message: str) -> float | None:
    m = _AT_TIME.search(message)
    return float(m.group(1)) if m else None


def _node(k: int, timeline: Timeline, how: str) -> Place | None:
    nodes = timeline.ugv.x_nodes
    if not 0 <= k < len(nodes):
        return None
    return Place(float(nodes[k, 0]), float(nodes[k, 1]), float(timeline.ugv.t_nodes[k]), how)


def _sortie_of_target(timeline: Timeline, j: int) -> Any:
    return next((s for s in timeline.sorties if s.target == j), None)


def locate(violation: Any, scenario: Scenario, timeline: Timeline) -> Place | None:
    """The place of ``violation`` (a :class:`~problems.monitoring.check.Violation`), or None."""
    item, where, message = violation.item, violation.where, violation.message
    when = _time(message)
    if item in _POINT_ITEMS:
        m = _POINT.search(message)
        if m:
            return Place(float(m.group(1)), float(m.group(2)), when, "point in the message")
    if item in _UGV_TIME_ITEMS and when is not None:
        x = timeline.ugv_state(when)
        return Place(float(x[0]), float(x[1]), when, "UGV at the time in the message")
    target = _TARGET.match(where)
    if item in _UAV_TIME_ITEMS and when is not None and target:
        s = _sortie_of_target(timeline, int(target.group(1)))
        if s is not None:
            p = timeline.uav_position(s.uav, when)
            return Place(float(p[0]), float(p[1]), when, "UAV at the time in the message")
    m = _AT_NODE.search(message)
    if m and item != "guarantee":
        return _node(int(m.group(1)), timeline, "node in the message")
    if target:
        j = int(target.group(1))
        if 0 <= j < len(scenario.targets):
            p = scenario.targets[j]
            s = _sortie_of_target(timeline, j)
            return Place(float(p[0]), float(p[1]), when if when is not None else (s.t_b if s else None), "target")
    m = _NODE.search(where)
    if m:
        return _node(int(m.group(1)), timeline, "node")
    m = _CLUSTER.match(where)
    if m:
        c = int(m.group(1))
        if 0 <= c < len(scenario.clusters):
            centre = np.mean(np.asarray(scenario.clusters[c].targets, float), axis=0)
            window = next((w for w in timeline.plan.get("windows") or () if int(w.get("cluster", -1)) == c), None)
            t1 = float(window["t1"]) if window and "t1" in window else None
            return Place(float(centre[0]), float(centre[1]), t1, "cluster centroid")
    m = _OBSTACLE.match(where)
    if m:
        o = int(m.group(1))
        if 0 <= o < len(scenario.obstacles):
            c = scenario.obstacles[o].center
            return Place(float(c[0]), float(c[1]), when, "obstacle centre")
    m = _SORTIE.match(where)
    if m:
        i = int(m.group(1))
        s = next((s for s in timeline.sorties if s.index == i), None)
        if s is not None and 0 <= s.target < len(scenario.targets):
            p = scenario.targets[s.target]
            return Place(float(p[0]), float(p[1]), s.t_b, "target of the sortie")
    return None
