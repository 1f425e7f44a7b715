"""The UGV guess's speed along its route: stop and go, under FOH acceleration.

The guess of problem (26) drives its route (:mod:`problems.monitoring.route`)
with the structure of the optimum: it parks at each cluster's rendezvous
point for the window, and between windows it accelerates, cruises at
``v_max`` and brakes. With the acceleration a first-order hold (continuous,
linear on each interval), the speed on an interval of duration ``s`` is the
quadratic with Bernstein coefficients ``v_k``, ``v_k + s a_k / 2``,
``v_{k+1}`` (the bound of ``ugv_problem`` holds them in ``[0, v_max]``),
and its length is ``s v_k + s^2 (2 a_k + a_{k+1}) / 6``. The phases, each
one interval, are

* **ramp**: ``a: 0 -> a_max`` over 1 s (the shortest interval ``s_min``),
  leaving a stop at ``a_max s_min / 2``;
* **accelerate**: ``a: a_max -> 0`` over ``2 (v_c - v) / a_max``;
* **cruise**: ``a = 0``, speed ``v_c``; the leg's remaining intervals share
  its remaining length equally;
* **brake**: ``a: 0 -> -a_max`` then ``-a_max -> 0``, ``v_c / a_max`` each
  (the second alone stops from ``v_c / 2``);
* **park**: ``v = a = 0`` (the rest of the window).

A window of ``W`` nodes (``W - 1`` intervals) holds the second braking
interval when ``W >= 3`` (braking time counts towards ``T_min``, as in the
optimum of the reference scenario) and the ramp when ``W >= 4``; its parked
intervals share the rest of ``T_min`` equally. So a leg between two windows
needs ``[ramp,] accelerate, cruise, brake[, brake]``: 3 to 5 intervals; the
first leg starts with ``accelerate`` from the start speed (the start
acceleration is free), the last ends with one ``brake`` (``a: 0 -> -a_max``,
the final acceleration is free) to the final speed. A leg too short for
``v_max`` cruises slower (``v_c`` the largest speed leaving a fifth of the leg
to the cruise).

**Fallback.** A leg with fewer intervals than its phases (tight explicit
windows, small ``N``) gets equal intervals, and its neighbouring windows
equal parts of ``T_min`` without ramps; the whole profile is then the
solution of a linear program (for fixed durations, the node speeds,
accelerations and arc positions are linear in each other): the same
kinematics, bounds and Bernstein coefficients, each window's nodes within
the range of arc length where the route is inside the cluster's rendezvous
sets, and as close as it can to the template's accelerations elsewhere. The
tight legs' durations grow by half until it is feasible (:func:`speed_plan`
raises :class:`SpeedPlanError` after ``FALLBACK_TRIES``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

#: The shortest interval (``s_bounds[0]`` of ``ugv_problem``) [s]: the ramps' duration.
S_MIN = 1.0

#: Growth of the tight legs' durations tried by the fallback.
FALLBACK_TRIES = 12


class SpeedPlanError(RuntimeError):
    """No speed profile was found (the linear program of the fallback stayed infeasible)."""


@dataclass(frozen=True)
class SpeedPlan:
    """A speed profile on the mesh: durations ``s[N]``, node accelerations
    ``a[N+1]``, speeds ``v[N+1]``, arc positions ``d[N+1]`` along the route,
    the intervals where the UGV is parked (``parked[N]``), and the legs that
    needed the fallback (``tight``, indices 0..n_clusters)."""

    s: np.ndarray
    a: np.ndarray
    v: np.ndarray
    d: np.ndarray
    parked: np.ndarray
    tight: tuple[int, ...]


@dataclass(frozen=True)
class Limits:
    """The UGV's bounds and boundary speeds, the window length, the least
    length [m] of the first interval (room for the turn from the start
    heading: it accelerates more gently, or holds the start speed, to be
    that long), and the turn [rad] the last interval makes into the final
    heading with its steering linear from 0 to at most ``L / turn_radius``
    (it brakes over longer to have the room)."""

    v_max: float
    a_max: float
    v_start: float
    v_final: float
    T_min: float
    turn_start: float = 0.0
    turn_final: float = 0.0
    turn_radius: float = 0.0


@dataclass(frozen=True)
class _Leg:
    """One leg's intervals ``(s, acceleration at the interval's end)``:
    ``pre`` in the departure window (the ramp), ``body`` between the
    windows, ``post`` in the arrival window (the second brake); ``a_start``
    is the acceleration at the body's first node."""

    pre: tuple[float, float] | None
    body: tuple[tuple[float, float], ...]
    a_start: float
    post: tuple[float, float] | None


def _plan_leg(
    D: float, n: int, lim: Limits, *, first: bool, last: bool, ramp_out_before: bool, ramp_in_after: bool,
    corners: np.ndarray | None = None,
) -> _Leg | None:
    """The phases of a leg of length ``D`` on ``n`` intervals, or ``None`` when
    they do not fit. With room for a cruise, the phases take their shortest
    durations and the cruise the rest of the length at ``v_c`` (``v_max``,
    or less on a short leg), its nodes at the route's sharpest corners
    (``corners``: ``[m, 2]`` arc length from the leg's start and turning
    angle, :func:`cruise_split`); without, every phase stretches by the same
    factor (gentler accelerations, the same speeds) to cover the length."""
    a_max = lim.a_max

    def phases(v_c: float, stretch: float) -> tuple[list, float, float]:
        """``[pre, before, after, post, a0]``, the length they cover and the part before the cruise."""
        a = a_max / stretch
        pre, before, after, post = None, [], [], None
        ahead = 0.0
        if first:
            dv = v_c - lim.v_start
            s = 2 * abs(dv) / a
            ln = s * lim.v_start + s * s * math.copysign(a, dv) / 3 if s > 0 else 0.0
            if ln < lim.turn_start:  # room to turn to the route: longer, gentler
                s = lim.turn_start / (lim.v_start + 2 * dv / 3)
                ln = lim.turn_start
            a0 = 2 * dv / s if s > 0 else 0.0
            if s > 0:
                before.append((s, 0.0))
            ahead += ln
        else:
            v_r = a * S_MIN / 2
            if ramp_out_before:
                pre = (S_MIN, a)
            else:
                before.append((S_MIN, a))
            ahead += a * S_MIN**2 / 6
            s = 2 * (v_c - v_r) / a
            before.append((s, 0.0))
            ahead += s * v_r + s * s * a / 3
            a0 = a
        behind = 0.0
        if last:
            dv = lim.v_final - v_c
            s = 2 * abs(dv) / a
            ln = s * v_c + s * s * math.copysign(a, dv) / 6 if s > 0 else 0.0
            # The final turn: with the steering linear from 0 to delta_N on this
            # interval (ugv_approach), the heading turns by at least
            # delta_N / L * int v t / s dt = delta_N / L * s (v_c / 2 + dv / 4).
            reach = s * (v_c / 2 + dv / 4)
            need = lim.turn_final * lim.turn_radius
            if reach < need:
                s = need / (v_c / 2 + dv / 4)
                ln = s * (v_c + dv / 3)
            if s > 0:
                after.append((s, 2 * dv / s))
            behind += ln
        else:
            half = v_c / a
            after.append((half, -a))
            behind += half * v_c - a * half**2 / 6
            if ramp_in_after:
                post = (half, 0.0)
            else:
                after.append((half, 0.0))
            behind += half * v_c / 2 - a * half**2 / 3
        return [pre, before, after, post, a0], ahead + behind, ahead

    def leg(v_c: float, stretch: float, cruise_len: float) -> _Leg | None:
        (pre, before, after, post, a0), _, ahead = phases(v_c, stretch)
        n_cruise = n - len(before) - len(after)
        if n_cruise < 0 or (n_cruise == 0 and cruise_len > 1e-6 * max(D, 1.0)):
            return None
        local = None if corners is None else np.asarray(corners, float) - [ahead, 0.0]
        cruise = [(ln / v_c, 0.0) for ln in cruise_split(cruise_len, n_cruise, local)]
        return _Leg(pre, tuple(before + cruise + after), a0, post)

    def largest_speed(fits) -> float:
        lo, hi = 1e-3, lim.v_max
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
        return lo

    parts, length, _ = phases(lim.v_max, 1.0)
    n_phases = len(parts[1]) + len(parts[2])
    if n < n_phases:
        return None
    if n > n_phases:  # cruise at v_max, or slower on a short leg (a fifth of it cruising)
        v_c = lim.v_max if length <= 0.8 * D else largest_speed(lambda v: phases(v, 1.0)[1] <= 0.8 * D)
        return leg(v_c, 1.0, D - phases(v_c, 1.0)[1])
    if length > D:  # no cruise, and even the shortest phases are too long: slower
        v_c = largest_speed(lambda v: phases(v, 1.0)[1] <= D)
        return leg(v_c, 1.0, 0.0)
    lo, hi = 1.0, 2.0  # no cruise: stretch the phases to the leg's length
    while phases(lim.v_max, hi)[1] < D and hi < 1e6:
        lo, hi = hi, 2 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if phases(lim.v_max, mid)[1] < D else (lo, mid)
    return leg(lim.v_max, hi, 0.0)


def cruise_split(length: float, n: int, corners: np.ndarray | None) -> list[float]:
    """Lengths of ``n`` cruise intervals covering ``length``: the ``n - 1``
    nodes at the sharpest corners of the route inside the cruise (``corners``
    ``[m, 2]``: arc length from the cruise's start, turning angle), where the
    curvature, linear between nodes, can peak; the remaining nodes split the
    longest pieces in halves."""
    if n <= 0:
        return []
    knots: list[float] = []
    if corners is not None and len(corners):
        inside = corners[(corners[:, 0] > 0.05 * length) & (corners[:, 0] < 0.95 * length)]
        order = np.argsort(-np.abs(inside[:, 1]))
        for c in inside[order]:
            if len(knots) == n - 1:
                break
            if abs(c[1]) > math.radians(5) and all(abs(c[0] - k) > 0.1 * length for k in knots):
                knots.append(float(c[0]))
    edges = sorted([0.0, *knots, length])
    while len(edges) < n + 1:
        i = int(np.argmax(np.diff(edges)))
        edges.insert(i + 1, 0.5 * (edges[i] + edges[i + 1]))
    return list(np.diff(edges))


def phase_count(lim: Limits, *, first: bool, last: bool, ramp_out_before: bool, ramp_in_after: bool) -> int:
    """The intervals a leg's phases take outside the windows (its cruise not counted)."""
    n = 0 if first and abs(lim.v_start - lim.v_max) < 1e-12 and lim.turn_start <= 0 else 1
    if not first and not ramp_out_before:
        n += 1  # the ramp
    if last:
        n += 0 if abs(lim.v_final - lim.v_max) < 1e-12 and lim.turn_final <= 0 else 1
    else:
        n += 1 if ramp_in_after else 2
    return n


def speed_plan(
    N: int,
    windows: tuple[tuple[int, int], ...],
    legs: np.ndarray,
    lim: Limits,
    window_ranges: np.ndarray | None = None,
    corners: list[np.ndarray] | None = None,
) -> SpeedPlan:
    """The stop-and-go profile on ``N`` intervals.

    Args:
        windows: ``(k1, k2)`` per cluster, in order.
        legs: ``[n_clusters + 1]`` route lengths: start to the first
            rendezvous point, between consecutive ones, the last to the final position.
        window_ranges: ``[n_clusters, 2]`` the arc lengths, relative to the
            rendezvous point, between which the route stays inside the
            cluster's sets: every window's motion stays there (default ``+-inf``).
        corners: per leg, ``[m, 2]`` its route's corners (arc length from
            the leg's start, turning angle), for the cruise's nodes.
    """
    n_c = len(windows)
    bounds = [0] + [k for w in windows for k in w] + [N]
    leg_nodes = [(bounds[2 * j], bounds[2 * j + 1]) for j in range(n_c + 1)]
    rv_d = np.cumsum(legs)[:-1] if n_c else np.zeros(0)
    ranges = np.full((n_c, 2), [-np.inf, np.inf]) if window_ranges is None else np.asarray(window_ranges, float)
    # Which windows hold the second brake (ramp_in) and the ramp (ramp_out).
    ramp_in = [k2 - k1 >= 2 for k1, k2 in windows]
    ramp_out = [k2 - k1 >= 3 for k1, k2 in windows]
    tight: set[int] = set()
    while True:
        plans: list[_Leg | None] = []
        for j, (ka, kb) in enumerate(leg_nodes):
            plans.append(None if j in tight else _plan_leg(
                float(legs[j]), kb - ka, lim, first=j == 0, last=j == n_c,
                ramp_out_before=j > 0 and ramp_out[j - 1], ramp_in_after=j < n_c and ramp_in[j],
                corners=None if corners is None else corners[j]))
        # A window's in-window pieces must leave a parked interval, and stay in its range.
        for i, (k1, k2) in enumerate(windows):
            post, pre = plans[i].post if plans[i] else None, plans[i + 1].pre if plans[i + 1] else None
            used = (post[0] if post else 0.0) + (pre[0] if pre else 0.0)
            n_park = k2 - k1 - (post is not None) - (pre is not None)
            if n_park < 1 or used > lim.T_min - S_MIN * n_park:
                tight.update({i, i + 1})
        new = {j for j, p in enumerate(plans) if p is None} | tight
        if new == tight and all(p is not None or j in tight for j, p in enumerate(plans)):
            break
        tight = new
        for j in tight:  # the windows next to a tight leg hold nothing of their neighbours
            if j > 0:
                ramp_out[j - 1] = False
            if j < n_c:
                ramp_in[j] = False
    s = np.zeros(N)
    a = np.zeros(N + 1)
    parked = np.zeros(N, bool)
    for (ka, _), leg in zip(leg_nodes, plans, strict=True):
        if leg is None:
            continue
        a[ka] = leg.a_start
        for i, (dur, a_end) in enumerate(leg.body):
            s[ka + i], a[ka + i + 1] = dur, a_end
    for i, (k1, k2) in enumerate(windows):
        post = plans[i].post if plans[i] else None
        pre = plans[i + 1].pre if plans[i + 1] else None
        k_lo, k_hi = k1 + (post is not None), k2 - (pre is not None)
        if post is not None:
            s[k1], a[k1 + 1] = post
        if pre is not None:
            s[k2 - 1], a[k2] = pre
        rest = lim.T_min - (post[0] if post else 0.0) - (pre[0] if pre else 0.0)
        s[k_lo:k_hi] = rest / (k_hi - k_lo)
        a[k_lo : k_hi + (pre is None)] = 0.0 if plans[i] and plans[i + 1] else a[k_lo : k_hi + (pre is None)]
        parked[k_lo:k_hi] = plans[i] is not None and plans[i + 1] is not None
    if not tight:
        v, d = _integrate(s, a, lim.v_start)
        inside = all(
            d[k1] - d0 >= lo - 1e-9 and d[k2] - d0 <= hi + 1e-9
            for (k1, k2), d0, (lo, hi) in zip(windows, rv_d, ranges, strict=True)
        )
        if inside:
            return SpeedPlan(s, a, v, d, parked, ())
        tight = set(range(n_c + 1))  # the pieces inside a window leave its range: the program for all
        parked[:] = False
    # Fallback: equal intervals on the tight legs, equal parts of T_min in the
    # windows next to them, and the linear program.
    for i, (k1, k2) in enumerate(windows):
        if i in tight or i + 1 in tight:
            s[k1:k2] = lim.T_min / (k2 - k1)
    growth = 1.0
    for _ in range(FALLBACK_TRIES):
        for j in tight:
            ka, kb = leg_nodes[j]
            s[ka:kb] = growth * 1.5 * float(legs[j]) / lim.v_max / (kb - ka)
        solved = _solve_lp(s, a, windows, rv_d, ranges, float(np.sum(legs)), lim)
        if solved is not None:
            v_lp, a_lp, d_lp = solved
            still = parked & (np.abs(v_lp[:-1]) + np.abs(v_lp[1:]) < 1e-9)
            return SpeedPlan(s.copy(), a_lp, v_lp, d_lp, still, tuple(sorted(tight)))
        growth *= 1.5
    raise SpeedPlanError(
        f"no speed profile for legs {sorted(tight)} (too few intervals between the windows) after "
        f"{FALLBACK_TRIES} tries"
    )


def _integrate(s: np.ndarray, a: np.ndarray, v0: float) -> tuple[np.ndarray, np.ndarray]:
    """Node speeds and arc positions under the FOH acceleration ``a``."""
    v = v0 + np.concatenate([[0.0], np.cumsum(s * 0.5 * (a[:-1] + a[1:]))])
    v[np.abs(v) < 1e-12] = 0.0
    d = np.concatenate([[0.0], np.cumsum(s * v[:-1] + s * s * (2 * a[:-1] + a[1:]) / 6)])
    return v, d


def _solve_lp(
    s: np.ndarray, a_t: np.ndarray, windows, rv_d: np.ndarray, ranges: np.ndarray, D_total: float, lim: Limits
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The profile with durations ``s`` closest (l1) to the accelerations
    ``a_t``: variables ``[d, v, a, p, q]`` with ``a - a_t = p - q``."""
    N = s.size
    n = N + 1
    iv, ia, ip, iq = n, 2 * n, 3 * n, 4 * n
    nvar = 5 * n
    A_eq, b_eq = [], []

    def row() -> np.ndarray:
        return np.zeros(nvar)

    for k in range(N):
        r = row()
        r[iv + k + 1], r[iv + k], r[ia + k], r[ia + k + 1] = 1.0, -1.0, -s[k] / 2, -s[k] / 2
        A_eq.append(r)
        b_eq.append(0.0)
        r = row()
        r[k + 1], r[k], r[iv + k], r[ia + k], r[ia + k + 1] = 1.0, -1.0, -s[k], -s[k] ** 2 / 3, -s[k] ** 2 / 6
        A_eq.append(r)
        b_eq.append(0.0)
    for idx, val in ((0, 0.0), (iv, lim.v_start), (N, D_total), (iv + N, lim.v_final)):
        r = row()
        r[idx] = 1.0
        A_eq.append(r)
        b_eq.append(val)
    for k in range(n):
        r = row()
        r[ia + k], r[ip + k], r[iq + k] = 1.0, -1.0, 1.0
        A_eq.append(r)
        b_eq.append(a_t[k])
    A_ub, b_ub = [], []
    for k in range(N):  # Bernstein: 0 <= v_k + s_k a_k / 2 <= v_max
        r = row()
        r[iv + k], r[ia + k] = 1.0, s[k] / 2
        A_ub.append(r)
        b_ub.append(lim.v_max)
        A_ub.append(-r)
        b_ub.append(0.0)
    for (k1, k2), d0, (lo, hi) in zip(windows, rv_d, ranges, strict=True):
        if np.isfinite(lo):
            r = row()
            r[k1] = -1.0
            A_ub.append(r)
            b_ub.append(-(d0 + lo))
        if np.isfinite(hi):
            r = row()
            r[k2] = 1.0
            A_ub.append(r)
            b_ub.append(d0 + hi)
    c = np.zeros(nvar)
    c[ip:] = 1.0
    bounds = ([(None, None)] * n + [(0.0, lim.v_max)] * n + [(-lim.a_max, lim.a_max)] * n + [(0.0, None)] * (2 * n))
    res = linprog(c, A_ub=np.array(A_ub), b_ub=np.array(b_ub), A_eq=np.array(A_eq), b_eq=np.array(b_eq),
                  bounds=bounds, method="highs")
    if res.status != 0:
        return None
    z = res.x
    a = np.clip(z[ia : ia + n], -lim.a_max, lim.a_max)
    v, d = _integrate(s, a, lim.v_start)
    return v, a, d
