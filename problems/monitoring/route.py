"""The UGV's route for the guess: shortest polylines around the obstacles.

    path = shortest_path(scenario.obstacles, a, b, clearance=50.0)

Every obstacle (6) is replaced by a polygon circumscribing the ellipse with
semi-axes grown by ``clearance`` (a regular polygon around the unit circle,
mapped by the ellipse's affine map, so it contains the grown ellipse), and the
shortest path between two points is found on the visibility graph of the
polygons' vertices (Dijkstra). Every segment of the result keeps out of every
grown ellipse (checked in closed form, :func:`segment_level`), so the polyline
clears the true obstacles by ``clearance`` at least. An end point closer than
that to an obstacle shrinks its growth for that path.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np

from problems.monitoring.scenario import Obstacle

#: Vertices of the polygon around every obstacle.
POLYGON_VERTICES = 24


def _frame(ob: Obstacle, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, c)`` with the grown ellipse ``{p : |A (p - c)| <= 1}``."""
    cth, sth = math.cos(ob.angle), math.sin(ob.angle)
    R = np.array([[cth, -sth], [sth, cth]])
    A = np.diag(1.0 / (np.asarray(ob.semi_axes, float) + grow)) @ R.T
    return A, np.asarray(ob.center, float)


def segment_level(A: np.ndarray, c: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``min over the segments [p, q]`` (rows of ``p``, ``q``: ``[..., 2]``) of
    ``|A (x - c)|``: the normalized distance of the closest point (< 1: the
    segment enters the ellipse)."""
    u = (np.asarray(p, float) - c) @ A.T
    w = (np.asarray(q, float) - c) @ A.T
    d = w - u
    dd = np.sum(d * d, axis=-1)
    lam = np.clip(-np.sum(u * d, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    closest = u + lam[..., None] * d
    return np.sqrt(np.sum(closest * closest, axis=-1))


def _clearance_to(ob: Obstacle, p: np.ndarray) -> float:
    """A lower bound [m] on the distance from ``p`` to the ellipse (``-1`` inside):
    ``(|q| - 1) / |A^T q / |q||``, the gap to the tangent line at the radial point."""
    A, c = _frame(ob, 0.0)
    q = A @ (np.asarray(p, float) - c)
    r = float(np.linalg.norm(q))
    if r <= 1.0:
        return -1.0
    return (r - 1.0) / float(np.linalg.norm(A.T @ (q / r)))


def _polygon(ob: Obstacle, grow: float, n: int = POLYGON_VERTICES) -> np.ndarray:
    """``[n, 2]`` vertices of a polygon circumscribing the grown ellipse."""
    cth, sth = math.cos(ob.angle), math.sin(ob.angle)
    R = np.array([[cth, -sth], [sth, cth]])
    phi = (np.arange(n) + 0.5) * 2 * math.pi / n
    unit = np.column_stack([np.cos(phi), np.sin(phi)]) / math.cos(math.pi / n)
    axes = np.asarray(ob.semi_axes, float) + grow
    return ob.center + (unit * axes) @ R.T


def shortest_path(
    obstacles: Sequence[Obstacle], a: np.ndarray, b: np.ndarray, clearance: float = 50.0
) -> np.ndarray:
    """The shortest polyline ``[m, 2]`` from ``a`` to ``b`` keeping out of every
    obstacle grown by ``clearance`` [m] (less for an obstacle closer than that
    to ``a`` or ``b``; an end point inside an obstacle leaves that obstacle out).
    When no path exists (the grown obstacles wall ``a`` off), the straight segment."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    frames, polygons = [], []
    for ob in obstacles:
        gap = min(_clearance_to(ob, a), _clearance_to(ob, b))
        if gap < 0:
            continue
        grow = min(clearance, 0.5 * gap)
        frames.append(_frame(ob, grow * 0.999))
        polygons.append(_polygon(ob, grow))
    if not frames:
        return np.array([a, b])
    vertices = np.vstack(polygons)
    # Drop vertices inside another grown ellipse.
    keep = np.ones(len(vertices), bool)
    for A, c in frames:
        keep &= np.linalg.norm((vertices - c) @ A.T, axis=1) > 1.0
    points = np.vstack([a, b, vertices[keep]])
    n = len(points)
    i, j = np.triu_indices(n, 1)
    free = np.ones(i.size, bool)
    for A, c in frames:
        free &= segment_level(A, c, points[i], points[j]) >= 1.0
    length = np.linalg.norm(points[i] - points[j], axis=1)
    adjacency: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for ii, jj, ll in zip(i[free], j[free], length[free], strict=True):
        adjacency[ii].append((jj, ll))
        adjacency[jj].append((ii, ll))
    dist = np.full(n, np.inf)
    prev = np.full(n, -1)
    dist[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        d, k = heapq.heappop(heap)
        if d > dist[k]:
            continue
        if k == 1:
            break
        for m, ll in adjacency[k]:
            if d + ll < dist[m]:
                dist[m], prev[m] = d + ll, k
                heapq.heappush(heap, (d + ll, m))
    if not np.isfinite(dist[1]):
        return np.array([a, b])
    order = [1]
    while order[-1] != 0:
        order.append(int(prev[order[-1]]))
    return points[order[::-1]]


def concatenate(paths: Sequence[np.ndarray]) -> np.ndarray:
    """Polylines joined end to start (the shared points once)."""
    out = [paths[0]]
    for p in paths[1:]:
        out.append(p[1:] if np.allclose(p[0], out[-1][-1]) else p)
    return np.vstack(out)


def arc_lengths(path: np.ndarray) -> np.ndarray:
    """``[m]`` cumulative length at every vertex of a polyline."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def point_at(path: np.ndarray, cum: np.ndarray, d: float | np.ndarray) -> np.ndarray:
    """Points ``[..., 2]`` at arc lengths ``d`` along the polyline (clamped to its ends)."""
    d = np.clip(np.asarray(d, float), 0.0, cum[-1])
    i = np.clip(np.searchsorted(cum, d, side="right") - 1, 0, len(cum) - 2)
    seg = cum[i + 1] - cum[i]
    t = np.where(seg > 0, (d - cum[i]) / np.where(seg > 0, seg, 1.0), 0.0)
    return path[i] + t[..., None] * (path[i + 1] - path[i])


def distance_to(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Euclidean distance ``[n]`` from each point to the polyline."""
    p = np.asarray(points, float)[:, None, :]
    a, b = path[None, :-1, :], path[None, 1:, :]
    d = b - a
    dd = np.sum(d * d, axis=-1)
    lam = np.clip(np.sum((p - a) * d, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    closest = a + lam[..., None] * d
    return np.min(np.linalg.norm(p - closest, axis=-1), axis=1)


__all__ = ["arc_lengths", "concatenate", "distance_to", "point_at", "segment_level", "shortest_path"]
