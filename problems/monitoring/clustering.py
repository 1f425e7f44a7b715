"""Clusters from a flat target list: the fewest groups the UGV can serve.

    clustering = cluster_targets(scenario, law)     # clustering.groups, .rendezvous, .optimal

A *group* of targets is feasible when it has at most ``uav.count`` targets
(one UAV per target of a cluster) and their rendezvous sets
R_K(p_m^j, level gamma_max) (15) share a point: the loader's test
(:meth:`RecoveryLaw.common_rendezvous_point`, ``max_j max(V_c, V_e / gamma)
<= level``) at ``level = CLUSTER_LEVEL``. Where an obstacle (6) comes near a
member's set, the shared point must also lie outside every obstacle grown by
``OBSTACLE_CLEARANCE``: the group needs a shared point of a fixed lattice
(spacing ``disk_radius / 40``, 25 m in the case study) in every member's
set and outside the grown obstacles. That is conservative (a shared free
region thinner than the lattice is missed) and, the lattice being fixed,
closed under subsets as well.

Feasibility is closed under subsets (a subset's sets share every point the
group's share), which the enumeration uses to prune:

* pairs in closed form: the sets are translates of one convex set ``S``
  symmetric about 0, so two of them meet exactly when the midpoint of their
  targets lies in both, ``max(V_c(d/2), V_e(d/2)/gamma) <= level``;
* triples by the loader's convex program, all at once (one Clarabel solve
  with an independent block per triple, :func:`common_levels`);
* four or more: by Helly's theorem (convex sets in the plane meet when every
  three of them do) a group is feasible exactly when all its triples are, so
  a group is grown only by targets that make a feasible triple with every
  pair of it.

The partition into the fewest feasible groups is a set-partitioning problem
over the feasible groups, solved with OR-Tools CP-SAT: first the number of
groups, then, with that number fixed, the most compact groups (the sum of
each group's largest pair or triple level).

CP-SAT alone (one worker) needs seconds to close dense instances (25
targets in a 3 km square: 8000 feasible groups, and it stops at 5 s with 7
groups where 5 exist), so it is warm-started by an exact depth-first search
for a partition into K groups, for K = ceil(N_m / uav.count), K + 1, ...
(the lowest uncovered target is put in each group of still uncovered
targets that contains it, largest first; a branch ends when the targets left
need more than the groups left): a search that ends without a partition
proves K too few, one that finds one at the proven bound proves it optimal.
The search has a time budget (part of :data:`SOLVE_BUDGET`). A proved
partition skips CP-SAT's count stage; otherwise CP-SAT minimizes the count
from the search's (or the greedy's) partition as a hint, with the proven
bound as a constraint. Either way CP-SAT's compactness stage then starts
from the best partition and has the rest of the budget. When neither
closes the gap in time,
``Clustering.optimal`` is false and ``lower_bound`` states the gap; when
neither finds a partition, the greedy set cover (largest feasible group of
the uncovered targets first) is the fallback.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from problems.monitoring.reachable import ReachableSetError, RecoveryLaw
from problems.monitoring.scenario import Scenario, ScenarioError

#: The level of the rendezvous sets a cluster's targets must share a point
#: of: below 1 so that the UGV problem's own margin (``ugv.RENDEZVOUS_MARGIN``,
#: 2 % of the level) and its path between the window nodes have room.
CLUSTER_LEVEL = 0.9

#: Clearance [m] of a cluster's shared point from every obstacle (the UGV's guess route keeps 50 m).
OBSTACLE_CLEARANCE = 50.0

#: Lattice spacing, as a fraction of the radius of the rendezvous disk ``law.disk_radius``.
LATTICE_FRACTION = 1.0 / 40.0

#: Time budget [s] of the solve after the enumeration: the search that
#: warm-starts CP-SAT gets up to :data:`SEARCH_SHARE` of it, CP-SAT's count
#: stage what is left but :data:`COMPACT_TIME`, its compactness stage the rest.
SOLVE_BUDGET = 1.4
SEARCH_SHARE = 0.6
COMPACT_TIME = 0.3


@dataclass(frozen=True)
class Clustering:
    """A partition of the targets into feasible groups (unordered; ids sorted).

    Attributes:
        groups: per cluster, its target numbers.
        rendezvous: ``[K, 2]`` a shared point of each group's sets (the
            deepest one, or the deepest lattice point outside the obstacles).
        levels: ``[K]`` the level at that point (``<= CLUSTER_LEVEL``).
        optimal: CP-SAT proved the count the fewest.
        lower_bound: the best lower bound on the count (CP-SAT's, or ``ceil(N_m / uav.count)``).
        method: ``"cp-sat"`` or ``"greedy"`` (the fallback).
        feasible_groups: how many feasible groups the model had.
        seconds: wall time of enumeration and solve.
    """

    groups: tuple[tuple[int, ...], ...]
    rendezvous: np.ndarray
    levels: np.ndarray
    optimal: bool
    lower_bound: int
    method: str
    feasible_groups: int
    seconds: float


def _forms(law: RecoveryLaw, gamma: float, level: float) -> tuple[np.ndarray, np.ndarray]:
    """The position blocks ``P_c / level`` and ``P_e / (gamma level)``: a point is in
    R_K(p_m, level gamma) at level <= level exactly when both forms are <= 1."""
    return law.P_c[:2, :2] / level, law.P_e[:2, :2] / (gamma * level)


def point_levels(law: RecoveryLaw, gamma: float, targets: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``[..., n]``: ``max(V_c, V_e / gamma)`` of each point ``[..., 2]`` against each target ``[n, 2]``."""
    d = np.asarray(points, float)[..., None, :] - np.asarray(targets, float)
    vc = np.einsum("...i,ij,...j->...", d, law.P_c[:2, :2], d)
    ve = np.einsum("...i,ij,...j->...", d, law.P_e[:2, :2], d) / gamma
    return np.maximum(vc, ve)


def pair_levels(law: RecoveryLaw, gamma: float, targets: np.ndarray) -> np.ndarray:
    """``[n, n]``: the smallest common level of every pair's sets (at the midpoint, see the module docstring)."""
    P = np.asarray(targets, float)
    half = (P[:, None, :] - P[None, :, :]) / 2
    vc = np.einsum("abi,ij,abj->ab", half, law.P_c[:2, :2], half)
    ve = np.einsum("abi,ij,abj->ab", half, law.P_e[:2, :2], half) / gamma
    return np.maximum(vc, ve)


def common_levels(law: RecoveryLaw, gamma: float, groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The loader's common-point problem for many groups at once: ``groups[T, m, 2]``
    (T groups of m targets) to their deepest points ``[T, 2]`` and levels
    ``[T]`` (the smallest ``max_j max(V_c, V_e / gamma)``), one Clarabel solve
    with an independent block per group, in the units of
    :meth:`RecoveryLaw.common_rendezvous_point`."""
    G = np.asarray(groups, float)
    T, m, _ = G.shape
    if T == 0:
        return np.zeros((0, 2)), np.zeros(0)
    L = law.uav.v_max / law.uav.alpha
    centre = G.mean(axis=1)
    Q = (G - centre[:, None, :]) / L
    z, t = cp.Variable((T, 2)), cp.Variable(T)
    cons = []
    for M in (law.P_c[:2, :2] * L**2, law.P_e[:2, :2] * L**2 / gamma):
        R = np.linalg.cholesky((M + M.T) / 2).T  # M = R^T R
        for k in range(m):
            e = (z - Q[:, k, :]) @ R.T  # |e|^2 <= t  <=>  |(2e, t - 1)| <= t + 1
            cons.append(cp.SOC(t + 1, cp.hstack([2 * e, cp.reshape(t - 1, (T, 1), order="C")]), axis=1))
    problem = cp.Problem(cp.Minimize(cp.sum(t)), cons)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as err:
        raise ReachableSetError(f"common rendezvous points: Clarabel failed: {err}") from None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise ReachableSetError(f"common rendezvous points: Clarabel status {problem.status!r}")
    return centre + L * z.value, np.asarray(t.value, float)


class _Lattice:
    """Lattice points (spacing ``h``) of each target's set at ``level`` that
    lie outside every obstacle grown by the clearance, for the targets whose
    set comes near an obstacle (``touched``); a group with such a member is
    feasible only if its members' point sets intersect."""

    def __init__(self, scenario: Scenario, law: RecoveryLaw, level: float) -> None:
        self.h = law.disk_radius * LATTICE_FRACTION
        gamma = scenario.uav.gamma_max
        P = scenario.targets
        # The set's extent: the largest radius of R_K at this level, in any direction.
        dirs = np.linspace(0.0, 2 * math.pi, 72, endpoint=False)
        reach = max(float(np.linalg.norm(law.border_point(np.zeros(2), level * gamma, (math.cos(a), math.sin(a)))
                                         )) for a in dirs)
        reach = max(reach, math.sqrt(level) * law.disk_radius)
        grown = [_grown(ob, OBSTACLE_CLEARANCE) for ob in scenario.obstacles]
        self.points: dict[int, np.ndarray] = {}
        self.sets: dict[int, frozenset[int]] = {}
        for j, p in enumerate(P):
            near = [g for g in grown if _ellipse_gap(g, p) < reach]
            if not near:
                continue
            lo = np.floor((p - reach) / self.h).astype(int)
            hi = np.ceil((p + reach) / self.h).astype(int)
            ix, iy = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
            idx = np.column_stack([ix.ravel(), iy.ravel()])
            pts = idx * self.h
            ok = point_levels(law, gamma, p[None, :], pts)[:, 0] <= level
            for ob in near:
                ok &= ob.level(pts) > 1.0
            keys = idx[ok]
            self.sets[j] = frozenset(self._key(keys).tolist())

    _OFF, _M = 2**30, 2**31

    def _key(self, idx: np.ndarray) -> np.ndarray:
        return (idx[:, 0].astype(np.int64) + self._OFF) * self._M + (idx[:, 1].astype(np.int64) + self._OFF)

    def point(self, key: int) -> np.ndarray:
        ix, iy = divmod(int(key), self._M)
        return np.array([(ix - self._OFF) * self.h, (iy - self._OFF) * self.h])

    @property
    def touched(self) -> set[int]:
        return set(self.sets)

    def common(self, group: tuple[int, ...]) -> frozenset[int] | None:
        """The shared free lattice points of the group's touched members (``None``: no member is touched)."""
        sets = [self.sets[j] for j in group if j in self.sets]
        if not sets:
            return None
        out = sets[0]
        for s in sets[1:]:
            out = out & s
            if not out:
                break
        return out


def _grown(ob, grow: float):
    from problems.monitoring.scenario import Obstacle

    return Obstacle(np.asarray(ob.center, float), np.asarray(ob.semi_axes, float) + grow, ob.angle)


def _ellipse_gap(ob, p: np.ndarray) -> float:
    """A lower bound [m] on the distance from ``p`` to the ellipse (0 inside):
    the distance to the centre less the larger semi-axis."""
    return max(0.0, float(np.linalg.norm(np.asarray(p, float) - ob.center)) - float(np.max(ob.semi_axes)))


def feasible_groups(
    scenario: Scenario, law: RecoveryLaw, level: float = CLUSTER_LEVEL
) -> tuple[list[tuple[int, ...]], dict[tuple[int, ...], float], _Lattice]:
    """Every feasible group (module docstring), sorted ids, with its compactness
    cost (the largest level of its pairs and triples; 0 for a single target)."""
    P = scenario.targets
    n, cap = len(P), scenario.uav_count
    gamma = scenario.uav.gamma_max
    lattice = _Lattice(scenario, law, level)
    pl = pair_levels(law, gamma, P)
    adj = (pl <= level) & ~np.eye(n, dtype=bool)

    def free(group: tuple[int, ...]) -> bool:
        c = lattice.common(group)
        return c is None or bool(c)

    cost: dict[tuple[int, ...], float] = {(j,): 0.0 for j in range(n)}
    pairs = [(i, j) for i, j in itertools.combinations(range(n), 2) if adj[i, j] and cap >= 2 and free((i, j))]
    for i, j in pairs:
        cost[(i, j)] = float(pl[i, j])
    triple_ok: set[tuple[int, int, int]] = set()
    if cap >= 3:
        cands = [(i, j, k) for i, j in pairs for k in range(j + 1, n) if (i, k) in cost and (j, k) in cost]
        if cands:
            _, lv = common_levels(law, gamma, P[np.array(cands)])
            for tri, v in zip(cands, lv, strict=True):
                if v <= level and free(tri):
                    triple_ok.add(tri)
                    cost[tri] = float(max(v, cost[tri[:2]], cost[(tri[0], tri[2])], cost[tri[1:]]))
    frontier = sorted(triple_ok)
    for _size in range(4, cap + 1):
        grown = []
        for g in frontier:
            for k in range(g[-1] + 1, n):
                if all((a, b, k) in triple_ok for a, b in itertools.combinations(g, 2)):
                    h = (*g, k)
                    if free(h):
                        grown.append(h)
                        cost[h] = max(cost[g], *(cost[(a, b, k)] for a, b in itertools.combinations(g, 2)))
        frontier = grown
    return list(cost), cost, lattice


def _greedy(n: int, groups: list[tuple[int, ...]]) -> list[tuple[int, ...]]:
    """Greedy set cover: the largest feasible group of uncovered targets, then the next."""
    left = set(range(n))
    chosen = []
    by_size = sorted(groups, key=len, reverse=True)
    while left:
        g = next(g for g in by_size if set(g) <= left)  # singletons are always there
        chosen.append(g)
        left -= set(g)
    return chosen


def exact_cover_search(
    n: int, groups: list[tuple[int, ...]], cap: int, lower: int, deadline: float
) -> tuple[list[tuple[int, ...]] | None, int]:
    """The fewest groups by depth-first search for K = lower, lower + 1, ...
    (module docstring): ``(partition or None, proven lower bound)``. The
    partition is optimal when its length equals the bound; a search cut by
    ``deadline`` proves nothing for its K."""
    by_first: dict[int, list[tuple[int, tuple[int, ...]]]] = {}
    for g in groups:
        by_first.setdefault(min(g), []).append((sum(1 << j for j in g), g))
    for options in by_first.values():
        options.sort(key=lambda t: -len(t[1]))
    full = (1 << n) - 1
    chosen: list[tuple[int, ...]] = []
    timed_out = False

    def search(covered: int, left_groups: int) -> bool:
        nonlocal timed_out
        if covered == full:
            return True
        if time.perf_counter() > deadline:
            timed_out = True
            return False
        left = n - covered.bit_count()
        if -(-left // cap) > left_groups:
            return False
        j = (~covered & (covered + 1)).bit_length() - 1  # the lowest uncovered target
        for mask, g in by_first.get(j, ()):
            if mask & covered == 0:
                chosen.append(g)
                if search(covered | mask, left_groups - 1):
                    return True
                chosen.pop()
        return False

    bound = lower
    for K in range(lower, n + 1):
        chosen.clear()
        timed_out = False
        if search(0, K):
            return list(chosen), bound
        if timed_out:
            return None, bound
        bound = K + 1  # the search ended: no partition into K groups
    return None, bound


def _cp_sat(
    n: int, groups: list[tuple[int, ...]], cost: dict[tuple[int, ...], float], hint: list[tuple[int, ...]],
    lower: int, count_proved: bool, deadline: float,
) -> tuple[list[tuple[int, ...]] | None, bool, int]:
    """Set partitioning with CP-SAT: ``(chosen groups or None, count proven optimal, lower bound)``.

    Stage 1 minimizes the count (skipped when the hint is ``count_proved``),
    stage 2 the compactness with the count fixed. Both start from the hint;
    stage 2 runs without presolve, which on 8000 groups takes CP-SAT past
    its time limit before it looks at the hint."""
    from ortools.sat.python import cp_model

    model = cp_model.CpModel()
    x = [model.NewBoolVar(f"g{i}") for i in range(len(groups))]
    covering: list[list[int]] = [[] for _ in range(n)]
    for i, g in enumerate(groups):
        for j in g:
            covering[j].append(i)
    for j in range(n):
        model.AddExactlyOne([x[i] for i in covering[j]])
    count = sum(x)
    hinted = set(hint)
    for i, g in enumerate(groups):
        model.AddHint(x[i], g in hinted)
    best_groups: list[tuple[int, ...]] | None = list(hint) if count_proved else None
    best, bound, optimal = len(hint), lower, count_proved
    if not count_proved:
        model.Add(count >= lower)
        model.Minimize(count)
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = max(0.1, deadline - time.perf_counter() - COMPACT_TIME)
        solver.parameters.num_workers = 1
        status = solver.Solve(model)
        if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            optimal = status == cp_model.OPTIMAL
            bound = max(lower, math.ceil(solver.BestObjectiveBound() - 1e-9))
            if round(solver.ObjectiveValue()) <= len(hint):
                best = round(solver.ObjectiveValue())
                best_groups = [groups[i] for i in range(len(groups)) if solver.Value(x[i])]
                model.ClearHints()
                for i in range(len(groups)):
                    model.AddHint(x[i], bool(solver.Value(x[i])))
        if best_groups is None:
            return None, False, bound
    # Stage 2: the fewest groups fixed, the most compact ones.
    model.Add(count == best)
    model.Minimize(sum(round(1000 * cost[g]) * x[i] for i, g in enumerate(groups)))
    second = cp_model.CpSolver()
    second.parameters.max_time_in_seconds = max(0.05, deadline - time.perf_counter())
    second.parameters.num_workers = 1
    second.parameters.cp_model_presolve = False
    if second.Solve(model) in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        best_groups = [groups[i] for i in range(len(groups)) if second.Value(x[i])]
    return best_groups, optimal or best == bound, best if (optimal or best == bound) else bound


def cluster_targets(scenario: Scenario, law: RecoveryLaw, level: float = CLUSTER_LEVEL) -> Clustering:
    """The fewest feasible groups partitioning ``scenario.targets`` (module docstring)."""
    t0 = time.perf_counter()
    n = len(scenario.targets)
    groups, cost, lattice = feasible_groups(scenario, law, level)
    lower = -(-n // scenario.uav_count)
    start = time.perf_counter()
    deadline = start + SOLVE_BUDGET
    found, lower = exact_cover_search(n, groups, scenario.uav_count, lower, start + SEARCH_SHARE * SOLVE_BUDGET)
    greedy = _greedy(n, groups)
    hint = found if found is not None and len(found) <= len(greedy) else greedy
    proved = len(hint) == lower
    chosen, optimal, bound = _cp_sat(n, groups, cost, hint, lower, proved, deadline)
    method = "cp-sat"
    if chosen is None:  # CP-SAT found nothing in time: the warm start, else the greedy cover
        chosen, optimal, bound, method = hint, proved, lower, "search" if hint is found else "greedy"
    chosen = sorted((tuple(sorted(g)) for g in chosen), key=lambda g: g[0])
    rendezvous, levels = rendezvous_points(scenario, law, chosen, lattice)
    return Clustering(tuple(chosen), rendezvous, levels, optimal, bound, method, len(groups),
                      time.perf_counter() - t0)


def rendezvous_points(
    scenario: Scenario, law: RecoveryLaw, groups: list[tuple[int, ...]], lattice: _Lattice | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per group, a shared point of its sets and its level: the deepest point
    (the loader's problem), or, when that is within the clearance of an
    obstacle, the deepest shared lattice point outside the grown obstacles."""
    P, gamma = scenario.targets, scenario.uav.gamma_max
    lattice = lattice or _Lattice(scenario, law, CLUSTER_LEVEL)
    out, lv = np.zeros((len(groups), 2)), np.zeros(len(groups))
    grown = [_grown(ob, OBSTACLE_CLEARANCE) for ob in scenario.obstacles]
    for size in sorted({len(g) for g in groups}):  # the deepest points, one batched solve per size
        idx = [i for i, g in enumerate(groups) if len(g) == size]
        if size == 1:
            out[idx], lv[idx] = P[[groups[i][0] for i in idx]], 0.0
            continue
        try:
            out[idx], lv[idx] = common_levels(law, gamma, P[np.array([groups[i] for i in idx])])
        except ReachableSetError as err:
            raise ScenarioError(f"clusters of {size} targets: could not find their common rendezvous points "
                                f"({err})") from None
    for i, g in enumerate(groups):
        z, v = out[i], float(lv[i])
        if any(ob.level(z) <= 1.0 for ob in grown):
            common = lattice.common(g)
            if common:
                pts = np.array([lattice.point(k) for k in common])
                levels = point_levels(law, gamma, P[list(g)], pts).max(axis=1)
                best = int(np.argmin(levels))
                z, v = pts[best], float(levels[best])
        out[i], lv[i] = z, v
    return out, lv


__all__ = ["CLUSTER_LEVEL", "Clustering", "cluster_targets", "common_levels", "feasible_groups", "pair_levels",
           "point_levels", "rendezvous_points"]
