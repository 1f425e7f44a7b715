"""The UGV guess's final approach: a route whose last metres are the turn into
the final heading that the last interval of (26) can drive.

The shortest route (:mod:`problems.monitoring.route`) ends at the final
position in whatever direction the last leg happens to have; the final
heading ``theta_f`` (a boundary value of (26)) can be up to ``pi`` from it.
Under first-order-hold steering the turn must happen on the last interval
(the one before it is a cruise of kilometres, where any steering winds the
heading round many times), with ``delta`` linear from about 0 at node
``N - 1`` to ``delta_N`` at node ``N``: a clothoid-like arc. That arc ends
displaced sideways from the straight route, by tens of metres for a turn of
a few radians, so the route itself has to arrive offset, at the arc's start
``P'``. Without that the steering fits (:mod:`ugv_steer`) start from a route
they cannot follow and trade the final heading against the final position
(broad seed 1055: 44 m and 1.7 rad off before the polish).

:func:`final_approach` finds ``P'``: for the approach direction ``theta'``
(the direction the route to ``P'`` arrives with), the steering ``delta_N``
that turns the last interval by ``theta_f - theta'`` (bisection: the turn
is monotone in it), the arc from :func:`ugv_flow.local_flow`, and
``P' = p_f - R(theta') arc_end``; then the route to ``P'`` again and its new
arrival direction, to a fixed point (the arc is metres, the leg kilometres,
so a few rounds).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from problems.monitoring.ugv_flow import local_flow, rotate

#: Points of the arc appended to the route (the steering fits sample the
#: route's direction between them).
ARC_POINTS = 16

#: Fixed-point rounds for the approach direction, and their tolerance [rad].
ROUNDS = 8
TOLERANCE = 1e-9

#: Fraction of the steering bound the arc may use (the fits keep 0.95-0.98).
STEER_SHARE = 0.9


def arc_steering(turn: float, v0: float, a0: float, a1: float, s: float, wheelbase: float, bound: float) -> float:
    """``delta_N`` (within ``+-bound``) whose interval, steering linear from 0,
    turns the heading by ``turn`` [rad]; the bound's value when it cannot."""

    def turned(d: float) -> float:
        return float(local_flow(v0, a0, a1, 0.0, d, s, wheelbase).heading[-1])

    lo, hi = -bound, bound
    if turn >= turned(hi):
        return hi
    if turn <= turned(lo):
        return lo
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if turned(mid) < turn else (lo, mid)
    return 0.5 * (lo + hi)


def _arrival(path: np.ndarray) -> float:
    for p in path[-2::-1]:
        d = path[-1] - p
        if np.linalg.norm(d) > 1e-6:
            return math.atan2(d[1], d[0])
    return 0.0


def final_approach(
    path_to: Callable[[np.ndarray], np.ndarray],
    final: np.ndarray,
    theta_f: float,
    last: tuple[float, float, float, float],
    wheelbase: float,
    steer_max: float,
    blocked: Callable[[np.ndarray], bool] | None = None,
) -> np.ndarray | None:
    """The last leg ending with the final turn, or ``None`` (keep the plain leg).

    Args:
        path_to: the shortest route from the leg's start to a point.
        final: the final position ``[2]``; ``theta_f`` the final heading.
        last: the last interval's ``(v_{N-1}, a_{N-1}, a_N, s_{N-1})`` in the
            speed profile (:mod:`ugv_speed`).
        blocked: whether points ``[m, 2]`` of the arc touch an obstacle
            (then ``None``).
    """
    v0, a0, a1, s = last
    if s <= 0 or v0 < 0:
        return None
    final = np.asarray(final, float)
    leg = path_to(final)
    theta_in = _arrival(leg)
    bound = STEER_SHARE * steer_max
    for _ in range(ROUNDS):
        turn = math.remainder(theta_f - theta_in, 2 * math.pi)
        d_end = arc_steering(turn, v0, a0, a1, s, wheelbase, bound)
        flow = local_flow(v0, a0, a1, 0.0, d_end, s, wheelbase, cells=ARC_POINTS)
        start = final - rotate(theta_in, flow.position[-1])
        leg = path_to(start)
        new_in = _arrival(leg)
        settled = abs(math.remainder(new_in - theta_in, 2 * math.pi)) < TOLERANCE
        theta_in = new_in
        if settled:
            break
    else:
        return None
    arc = start + rotate(theta_in, flow.position[1:])
    arc[-1] = final
    if blocked is not None and blocked(np.vstack([start, arc])):
        return None
    return np.vstack([leg, arc])
