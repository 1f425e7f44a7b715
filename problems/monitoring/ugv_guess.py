"""A guess for the UGV problem (26) that drives: stop and go along the route.

    guess = drive_guess(scenario, law, layout)   # a DrivenGuess: .guess, .report

1. **Route** (:mod:`problems.monitoring.route`): the shortest polyline start
   -> each cluster's rendezvous point -> final position, ``ROUTE_CLEARANCE``
   clear of every obstacle.
2. **Speed** (:mod:`problems.monitoring.ugv_speed`): parked at each
   rendezvous point for the window; accelerate, cruise, brake between them,
   under first-order-hold acceleration within the bounds (19) and the
   Bernstein speed bound; node durations from the phases.
3. **Steering** (:mod:`problems.monitoring.ugv_steer`): segment after
   segment, node steering angles that follow the route, the states
   integrated from them; the final segment meets the final state.

The guess is the integrated trajectory itself, so its multiple-shooting
defect is at the quadrature's accuracy (about 1e-10 m), and its inputs are
within their bounds. The final heading is the scenario's plus the multiple
of ``2 pi`` the route's turning leads to (:attr:`DrivenGuess.final_heading`;
a heading is an angle, and asking for the scenario's number itself would
make the UGV unwind whole turns).

**Fallback.** When no speed profile exists (:class:`ugv_speed.SpeedPlanError`)
the guess is the route at ``0.9 v_max`` with the window nodes parked and zero
inputs, not dynamically consistent (:func:`polyline_guess`);
:attr:`DrivenGuess.report` says so, and what else did not hold (a window
node outside its sets, an obstacle entered, the final state missed).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

import ptr
from problems.monitoring.reachable import RecoveryLaw
from problems.monitoring.route import arc_lengths, concatenate, point_at, shortest_path
from problems.monitoring.scenario import Scenario
from problems.monitoring.ugv_approach import STEER_SHARE, final_approach
from problems.monitoring.ugv_flow import simulate
from problems.monitoring.ugv_speed import Limits, SpeedPlan, SpeedPlanError, phase_count, speed_plan
from problems.monitoring.ugv_steer import (
    OBSTACLE_CLEARANCE,
    Ellipse,
    Segment,
    chord_clearance,
    heading_fit,
    path_fit,
    polish_end,
)

#: The least clearance [m] of the route around the obstacles.
ROUTE_CLEARANCE = 100.0

#: Level of the rendezvous sets (relative to 1 at gamma_max) within which the
#: windows' motion stays (room for the steering's deviation from the route).
WINDOW_LEVEL = 0.8

#: Metres of room per radian of turn at the start, in minimum turning radii.
TURN_ROOM = 2.5

#: Margin on the last interval's room for the final turn (:class:`ugv_speed.Limits`).
TURN_MARGIN = 1.1

#: Route pieces shorter than this [m] have no direction (the UGV's turning
#: radius is tens of metres; a piece of centimetres is rounding).
SHORT_PIECE = 1.0


@dataclass(frozen=True)
class GuessReport:
    """What the guess is, and what of its aims did not hold.

    Attributes:
        driven: the guess integrates (18) (False: the polyline fallback).
        tight_legs: legs whose phases did not fit their intervals (the speed
            profile's linear-program fallback, :mod:`ugv_speed`).
        final_error: the largest error of the last node against the final
            state (metres, radians, m/s).
        window_level: the largest level of a window node in its cluster's
            rendezvous sets (at gamma_max; at most 1 to be inside).
        obstacle_clearance: the smallest clearance [m] of the path to an
            obstacle (negative: entered; a lower bound from the chords
            between ``FIT_CELLS`` points per interval).
        reason: why the fallback was taken, or ``""``.
    """

    driven: bool
    tight_legs: tuple[int, ...] = ()
    final_error: float = 0.0
    window_level: float = 0.0
    obstacle_clearance: float = math.inf
    reason: str = ""


@dataclass(frozen=True)
class DrivenGuess:
    """The guess (``p`` is empty: ``ugv_problem`` fills the budgets), its
    final heading (the scenario's plus whole turns) and its report."""

    guess: ptr.Guess
    final_heading: float
    report: GuessReport
    route: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))


def route_legs(scenario: Scenario, rendezvous: np.ndarray, clearance: np.ndarray | None = None) -> list[np.ndarray]:
    """The shortest polylines start -> rendezvous points -> final, each leg
    ``clearance[j]`` clear of the obstacles (default ``ROUTE_CLEARANCE``)."""
    pts = np.vstack([scenario.ugv_start[:2], rendezvous, scenario.ugv_final[:2]])
    c = np.full(len(pts) - 1, ROUTE_CLEARANCE) if clearance is None else clearance
    return [shortest_path(scenario.obstacles, a, b, float(cj))
            for (a, b), cj in zip(itertools.pairwise(pts), c, strict=True)]


def corners(path: np.ndarray) -> np.ndarray:
    """``[m, 2]``: arc length and turning angle of a polyline's inner vertices."""
    cum = arc_lengths(path)
    out = []
    for i in range(1, len(path) - 1):
        a, b = path[i] - path[i - 1], path[i + 1] - path[i]
        if np.linalg.norm(a) > 1e-9 and np.linalg.norm(b) > 1e-9:
            out.append((cum[i], math.remainder(math.atan2(b[1], b[0]) - math.atan2(a[1], a[0]), 2 * math.pi)))
    return np.array(out).reshape(-1, 2)


def limits(scenario: Scenario, route: np.ndarray, final_heading: float) -> Limits:
    """The speed profile's bounds, with room at the start and the end to turn
    from the start heading to the route's and from the route's to the final
    one (the last at the steering the final approach uses, ``STEER_SHARE``)."""
    r_min = scenario.ugv_wheelbase / math.tan(scenario.ugv_steer_max)
    turn0 = abs(math.remainder(_direction(route, False) - scenario.ugv_start[2], 2 * math.pi))
    turn_f = abs(math.remainder(final_heading - _direction(route, True), 2 * math.pi))
    return Limits(scenario.ugv_v_max, scenario.ugv_a_max, float(scenario.ugv_start[3]),
                  float(scenario.ugv_final[3]), scenario.T_min, TURN_ROOM * r_min * turn0, turn_f,
                  TURN_MARGIN * scenario.ugv_wheelbase / (STEER_SHARE * scenario.ugv_steer_max))


def final_heading(scenario: Scenario, route: np.ndarray) -> float:
    """The scenario's final heading plus the whole turns the route makes."""
    end = winding(route, float(scenario.ugv_start[2]))
    return end + math.remainder(scenario.ugv_final[2] - end, 2 * math.pi)


def _direction(path: np.ndarray, at_end: bool) -> float:
    seq = path[::-1] if at_end else path
    for p in seq[1:]:
        d = (seq[0] - p) if at_end else (p - seq[0])
        if np.linalg.norm(d) > 1e-6:
            return math.atan2(d[1], d[0])
    return 0.0


def winding(route: np.ndarray, theta0: float) -> float:
    """The route's heading at its end, unwrapped from ``theta0`` along its
    segments (those shorter than ``SHORT_PIECE`` carry no direction)."""
    h = theta0
    for a, b in itertools.pairwise(route):
        if np.linalg.norm(b - a) > SHORT_PIECE:
            h += math.remainder(math.atan2(b[1] - a[1], b[0] - a[0]) - h, 2 * math.pi)
    return h


def nearest_turn(angle: float, ref: float) -> float:
    """``angle`` plus the multiple of ``2 pi`` nearest to ``ref``."""
    return ref + math.remainder(angle - ref, 2 * math.pi)


def segment_route(
    route: np.ndarray, cum: np.ndarray, start: np.ndarray, d_start: float, d_end: float, near: float = SHORT_PIECE
) -> np.ndarray:
    """The route of a segment: from the UGV's position ``start`` through the
    route's vertices between arc lengths ``d_start`` and ``d_end`` to the
    route's point at ``d_end``. Vertices within ``near`` of the start (and
    ``SHORT_PIECE`` of the end) are left out: a UGV parked a few centimetres
    past a rendezvous vertex (broad seed 1055), or metres beside it (1037),
    would otherwise start its route with a piece pointing anywhere, even
    backwards, and the unwrapped direction would turn by pi on nothing."""
    end = point_at(route, cum, d_end)
    inner = point_at(route, cum, cum[(cum > d_start) & (cum < d_end)])
    keep = (np.linalg.norm(inner - start, axis=1) > near) & (np.linalg.norm(inner - end, axis=1) > SHORT_PIECE)
    return np.vstack([start, inner[keep], end])


def window_ranges(
    scenario: Scenario, law: RecoveryLaw, route: np.ndarray, rv_d: np.ndarray, level: float = WINDOW_LEVEL
) -> np.ndarray:
    """``[n_clusters, 2]``: arc lengths, relative to each rendezvous point, of
    the stretch of route around it inside every target's sets at ``level``."""
    cum = arc_lengths(route)
    Pc, Pe = law.P_c[:2, :2], law.P_e[:2, :2] / scenario.uav.gamma_max
    out = np.zeros((len(scenario.clusters), 2))
    offsets = np.arange(0.0, 3000.0, 2.0)
    for i, (c, d0) in enumerate(zip(scenario.clusters, rv_d, strict=True)):
        for side, sign in ((0, -1.0), (1, 1.0)):
            pts = point_at(route, cum, d0 + sign * offsets)
            lv = np.zeros(len(pts))
            for q in c.targets:
                dq = pts - q
                lv = np.maximum(lv, np.maximum(np.einsum("ni,ij,nj->n", dq, Pc, dq),
                                               np.einsum("ni,ij,nj->n", dq, Pe, dq)))
            bad = np.flatnonzero(lv > level)
            reach = offsets[bad[0] - 1] if bad.size and bad[0] > 0 else (0.0 if bad.size else offsets[-1])
            out[i, side] = sign * reach
    return out


def polyline_guess(scenario: Scenario, windows, rendezvous: np.ndarray, cruise: float = 0.9) -> ptr.Guess:
    """The fallback: the route at ``cruise * v_max``, window nodes parked on the
    rendezvous points for ``T_min``, headings along the path, zero inputs (not
    dynamically consistent)."""
    N = scenario.N
    v_c = cruise * scenario.ugv_v_max
    X = np.zeros((N + 1, 4))
    s = np.zeros(N)
    anchors = [(0, scenario.ugv_start[:2])]
    for (k1, k2), p in zip(windows, rendezvous, strict=True):
        anchors += [(k1, p), (k2, p)]
    anchors.append((N, scenario.ugv_final[:2]))
    for (ka, pa), (kb, pb) in itertools.pairwise(anchors):
        if kb == ka:
            continue
        leg = shortest_path(scenario.obstacles, pa, pb, ROUTE_CLEARANCE)
        cum = arc_lengths(leg)
        X[ka : kb + 1, :2] = point_at(leg, cum, np.linspace(0.0, cum[-1], kb - ka + 1))
        s[ka:kb] = scenario.T_min / (kb - ka) if cum[-1] < 1e-6 else cum[-1] / (kb - ka) / v_c
    heading, current = np.empty(N + 1), float(scenario.ugv_start[2])
    for k in range(N + 1):
        d = X[min(k + 1, N), :2] - X[max(k - 1, 0), :2]
        if np.linalg.norm(d) > 1e-6:
            current = current + math.remainder(math.atan2(d[1], d[0]) - current, 2 * math.pi)
        heading[k] = current
    X[:, 2] = heading
    X[0, 2] = scenario.ugv_start[2]
    X[-1, 2] = heading[-1] + math.remainder(scenario.ugv_final[2] - heading[-1], 2 * math.pi)
    moving = np.concatenate([[0.0], np.linalg.norm(np.diff(X[:, :2], axis=0), axis=1) / s])
    X[:, 3] = np.clip(moving, 0.0, scenario.ugv_v_max)
    X[0, 3], X[-1, 3] = scenario.ugv_start[3], scenario.ugv_final[3]
    return ptr.Guess(X=X, U=np.zeros((N + 1, 2)), s=s, p=np.zeros(0))


def _segments(plan: SpeedPlan) -> list[tuple[int, int]]:
    """Runs ``(ks, ke)`` of intervals in motion, split at nodes at rest."""
    N = plan.s.size
    out, k = [], 0
    while k < N:
        if plan.parked[k]:
            k += 1
            continue
        ks = k
        k += 1
        while k < N and not plan.parked[k] and plan.v[k] > 1e-12:
            k += 1
        out.append((ks, k))
    return out


def drive_guess(scenario: Scenario, law: RecoveryLaw, windows, rendezvous: np.ndarray) -> DrivenGuess:
    """The driven guess of problem (26) for the given windows and rendezvous points."""
    N, L = scenario.N, scenario.ugv_wheelbase
    delta_max = scenario.ugv_steer_max
    plan, route, theta_f = None, None, 0.0
    clearance = None
    try:
        for _ in range(2):  # the route's clearance grows with the cruise intervals' length
            legs = route_legs(scenario, rendezvous, clearance)
            route = concatenate(legs)
            lengths = np.array([arc_lengths(p)[-1] for p in legs])
            rv_d = np.cumsum(lengths)[:-1]
            theta_f = final_heading(scenario, route)
            lim = limits(scenario, route, theta_f)
            ranges = window_ranges(scenario, law, route, rv_d)
            plan = speed_plan(N, windows, lengths, lim, ranges, [corners(p) for p in legs])
            wanted = _cruise_clearance(plan, windows, N, lengths)
            if clearance is not None and np.allclose(wanted, clearance):
                break
            clearance = wanted
        legs, plan = _with_final_approach(scenario, legs, plan, lim, ranges, windows, clearance)
        route = concatenate(legs)
    except SpeedPlanError as err:
        g = polyline_guess(scenario, windows, rendezvous)
        return DrivenGuess(g, float(g.X[-1, 2]), GuessReport(driven=False, reason=str(err)),
                           route if route is not None else np.zeros((0, 2)))
    cum = arc_lengths(route)
    obstacles = [Ellipse.of(ob) for ob in scenario.obstacles]
    X = np.zeros((N + 1, 4))
    delta = np.zeros(N + 1)
    X[0] = scenario.ugv_start
    accel, s = plan.a.copy(), plan.s.copy()
    final_error = 0.0
    done = 0  # nodes up to this one are set
    final_heading_ = theta_f
    for ks, ke in _segments(plan):
        for k in range(done + 1, ks + 1):  # parked in between
            X[k] = X[done]
            X[k, 3] = 0.0
        x0 = X[ks].copy()
        x0[3] = plan.v[ks]
        exact = ke == N
        # a stop's vertex within a turning radius: where the UGV stands (see segment_route)
        seg_route = segment_route(route, cum, x0[:2], plan.d[ks], plan.d[ke], max(SHORT_PIECE, L / math.tan(delta_max)))
        if exact:
            # The final heading up to whole turns (the problem's row is modulo 2 pi,
            # ugv.final_heading_constraint): the branch this segment's own route
            # leads to from the heading it starts with, not the whole route's
            # winding from the start (the segments before may have wound otherwise).
            target = scenario.ugv_final[:2]
            heading = final_heading_ = nearest_turn(float(scenario.ugv_final[2]), winding(seg_route, float(x0[2])))
        else:
            target = point_at(route, cum, plan.d[ke])
            before = point_at(route, cum, max(plan.d[ke] - 50.0, 0.0))
            after = point_at(route, cum, min(plan.d[ke] + 50.0, cum[-1]))
            h_in = nearest_turn(math.atan2(*(target - before)[::-1]), winding(seg_route, float(x0[2])))
            h_out = h_in + math.remainder(math.atan2(*(after - target)[::-1]) - h_in, 2 * math.pi)
            heading = 0.5 * (h_in + h_out)
        # A segment leaving a parked interval starts with the 1-s ramp, where
        # steering does nothing: it is zero there (the cost counts it).
        inner = [k for w in windows for k in w if ks < k < ke]  # window nodes driven through
        seg = Segment(ks, ke, seg_route, np.asarray(target, float), float(heading), exact,
                      None if ks == 0 else 0.0 if plan.parked[ks - 1] else float(delta[ks]),
                      0.0 if ke < N and not plan.parked[ke] else None,
                      tuple(k - ks for k in inner), point_at(route, cum, plan.d[inner]).reshape(-1, 2))
        acc, dur = accel[ks : ke + 1], s[ks:ke]
        d_init = heading_fit(seg, x0, acc, dur, L, delta_max)
        d_seg = path_fit(seg, x0, acc, dur, L, delta_max, d_init, obstacles)
        if exact:
            d_seg, acc, dur, final_error = polish_end(seg, x0, acc, dur, L, delta_max, d_seg, scenario.ugv_a_max)
            accel[ks : ke + 1], s[ks:ke] = acc, dur
        traj = simulate(x0, acc, d_seg, dur, L)
        X[ks : ke + 1] = traj.X
        delta[ks : ke + 1] = d_seg
        done = ke
    for k in range(done + 1, N + 1):
        X[k] = X[done]
    U = np.column_stack([accel, delta])
    report = GuessReport(
        driven=True, tight_legs=plan.tight,
        final_error=max(final_error, float(np.max(np.abs(X[-1] - [*scenario.ugv_final[:2], final_heading_,
                                                                    scenario.ugv_final[3]])))),
        window_level=_window_level(scenario, law, X, windows),
        obstacle_clearance=_clearance(X, U, s, L, obstacles),
    )
    return DrivenGuess(ptr.Guess(X=X, U=U, s=s, p=np.zeros(0)), final_heading_, report, route)


def _with_final_approach(
    scenario: Scenario, legs: list[np.ndarray], plan: SpeedPlan, lim: Limits, ranges: np.ndarray, windows,
    clearance: np.ndarray | None,
) -> tuple[list[np.ndarray], SpeedPlan]:
    """The legs with the last one ending in the turn its last interval can
    drive (:func:`ugv_approach.final_approach`), and the speed profile on
    them; the leg's length changes the profile's cruise, not its last
    interval, except on a leg too short to cruise: a few rounds."""
    N = scenario.N
    start = legs[-1][0]
    grow = ROUTE_CLEARANCE if clearance is None else float(clearance[-1])
    obstacles = [Ellipse.of(ob) for ob in scenario.obstacles]

    def path_to(p: np.ndarray) -> np.ndarray:
        return shortest_path(scenario.obstacles, start, p, grow)

    def blocked(arc: np.ndarray) -> bool:
        return any(float(np.min(chord_clearance(e, arc[:-1], arc[1:]))) < OBSTACLE_CLEARANCE for e in obstacles)

    for _ in range(APPROACH_ROUNDS):
        if N < 1 or plan.parked[-1] or plan.s[-1] <= 0:
            break
        last = (float(plan.v[-2]), float(plan.a[-2]), float(plan.a[-1]), float(plan.s[-1]))
        leg = final_approach(path_to, scenario.ugv_final[:2], float(scenario.ugv_final[2]), last,
                             scenario.ugv_wheelbase, scenario.ugv_steer_max, blocked)
        if leg is None:
            break
        new_legs = [*legs[:-1], leg]
        lengths = np.array([arc_lengths(p)[-1] for p in new_legs])
        try:
            new_plan = speed_plan(N, windows, lengths, lim, ranges, [corners(p) for p in new_legs])
        except SpeedPlanError:
            break
        settled = abs(new_plan.s[-1] - plan.s[-1]) <= 1e-9 * plan.s[-1] and abs(new_plan.v[-2] - plan.v[-2]) <= 1e-9
        legs, plan = new_legs, new_plan
        if settled:
            break
    return legs, plan


#: Rounds of the final approach against the speed profile's last interval.
APPROACH_ROUNDS = 3


#: The route's clearance per metre of the longest cruise interval of its leg
#: (a coarse mesh cannot follow a route hugging an obstacle), and its cap [m].
CLEARANCE_PER_LENGTH = 0.1
CLEARANCE_MAX = 500.0


def _cruise_clearance(plan: SpeedPlan, windows, N: int, lengths: np.ndarray) -> np.ndarray:
    """Per leg: ``CLEARANCE_PER_LENGTH`` times its longest interval's length, in
    ``[ROUTE_CLEARANCE, CLEARANCE_MAX]``."""
    bounds = [0] + [k for w in windows for k in w] + [N]
    step = plan.s * np.abs(plan.v[:-1] + plan.v[1:]) / 2
    out = []
    for j in range(len(lengths)):
        ka, kb = bounds[2 * j], bounds[2 * j + 1]
        longest = float(np.max(step[ka:kb])) if kb > ka else 0.0
        out.append(min(max(CLEARANCE_PER_LENGTH * longest, ROUTE_CLEARANCE), CLEARANCE_MAX))
    return np.array(out)


def _window_level(scenario: Scenario, law: RecoveryLaw, X: np.ndarray, windows) -> float:
    Pc, Pe = law.P_c[:2, :2], law.P_e[:2, :2] / scenario.uav.gamma_max
    worst = 0.0
    for c, (k1, k2) in zip(scenario.clusters, windows, strict=True):
        for q in c.targets:
            d = X[k1 : k2 + 1, :2] - q
            worst = max(worst, float(np.max(np.einsum("ni,ij,nj->n", d, Pc, d))),
                        float(np.max(np.einsum("ni,ij,nj->n", d, Pe, d))))
    return worst


def _clearance(X: np.ndarray, U: np.ndarray, s: np.ndarray, L: float, obstacles: list[Ellipse]) -> float:
    if not obstacles:
        return math.inf
    N = s.size
    pts = np.empty((N, 65, 2))
    for k in range(N):
        pts[k] = simulate(X[k], U[k : k + 2, 0], U[k : k + 2, 1], s[k : k + 1], L, 64).points[0]
    chain = np.concatenate([pts[:, :-1].reshape(-1, 2), pts[-1:, -1]], axis=0)
    return float(min(np.min(chord_clearance(e, chain[:-1], chain[1:])) for e in obstacles))


def interval_allocation(lengths: np.ndarray, need: list[int], free: int) -> list[int]:
    """Intervals per leg: first its phases and one cruise interval each (or
    only its phases, or one interval each, whatever fits in ``free``), then
    one more at a time to the leg whose cruise intervals are the longest."""
    n_legs = len(lengths)
    for base in ([m + 1 for m in need], list(need), [1] * n_legs):
        if sum(base) <= free:
            n = list(base)
            break
    else:
        raise ValueError(f"{free} intervals cannot hold {n_legs} legs")
    cruise = [max(nj - m, 0) for nj, m in zip(n, need, strict=True)]
    for _ in range(free - sum(n)):
        j = int(np.argmax([lengths[i] / (cruise[i] + 1) for i in range(n_legs)]))
        n[j] += 1
        cruise[j] += 1
    return n


def auto_windows(scenario: Scenario, rendezvous: np.ndarray) -> tuple[tuple[int, int], ...]:
    """Windows of ``planner.window_nodes`` nodes, the legs between them given
    intervals by :func:`interval_allocation`: each leg its phases (accelerate,
    cruise, brake: :func:`ugv_speed.phase_count`), the rest by length."""
    W, n_c = scenario.window_nodes, len(scenario.clusters)
    legs = route_legs(scenario, rendezvous)
    route = concatenate(legs)
    lengths = np.array([arc_lengths(p)[-1] for p in legs])
    lim = limits(scenario, route, final_heading(scenario, route))
    need = [phase_count(lim, first=j == 0, last=j == n_c, ramp_out_before=j > 0 and W - 1 >= 3,
                        ramp_in_after=j < n_c and W - 1 >= 2) for j in range(n_c + 1)]
    n = interval_allocation(lengths, need, scenario.N - n_c * (W - 1))
    windows, k = [], 0
    for j in range(n_c):
        k += n[j]
        windows.append((k, k + W - 1))
        k += W - 1
    return tuple(windows)
