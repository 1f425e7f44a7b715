"""The final approach of the UGV guess (:mod:`problems.monitoring.ugv_approach`):
the arc it appends, driven independently (SciPy DOP853 on the checker's
bicycle (18)), ends at the final position with the final heading, and starts
where the route to it arrives, in the route's direction."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from problems.monitoring.check import bicycle_rhs
from problems.monitoring.route import shortest_path
from problems.monitoring.scenario import Obstacle
from problems.monitoring.ugv_approach import ARC_POINTS, STEER_SHARE, arc_steering, final_approach
from problems.monitoring.ugv_flow import local_flow

L, STEER_MAX = 2.0, math.radians(5.0)


def _drive(x0: np.ndarray, a: tuple[float, float], d: tuple[float, float], s: float) -> np.ndarray:
    """(18) over one interval with first-order-hold inputs, by DOP853."""
    def rhs(t, x):
        tau = t / s
        return bicycle_rhs(x, np.array([a[0] + (a[1] - a[0]) * tau, d[0] + (d[1] - d[0]) * tau]), L)

    return solve_ivp(rhs, (0.0, s), x0, method="DOP853", rtol=1e-12, atol=1e-9).y[:, -1]


def _last_interval(v_c: float, v_f: float, length: float) -> tuple[float, float, float, float]:
    """A braking last interval of ``ugv_speed``'s form: ``a: 0 -> 2 dv / s``."""
    dv = v_f - v_c
    s = length / (v_c + dv / 3)
    return v_c, 0.0, 2 * dv / s, s


@pytest.mark.parametrize("turn", [-3.0, -1.2, -0.3, 0.0, 0.4, 1.7, 2.9])
def test_arc_steering_turns_the_interval_by_the_turn_asked(turn: float) -> None:
    v0, a0, a1, s = _last_interval(10.0, 4.0, 2.5 * L / math.tan(STEER_MAX) * abs(turn) + 10.0)
    d = arc_steering(turn, v0, a0, a1, s, L, STEER_SHARE * STEER_MAX)
    x = _drive(np.array([0.0, 0.0, 0.0, v0]), (a0, a1), (0.0, d), s)
    assert x[2] == pytest.approx(turn, abs=1e-8)
    assert abs(d) <= STEER_SHARE * STEER_MAX


def test_arc_steering_takes_the_bound_for_a_turn_out_of_reach() -> None:
    v0, a0, a1, s = _last_interval(10.0, 4.0, 30.0)
    assert arc_steering(3.0, v0, a0, a1, s, L, 0.07) == 0.07
    assert arc_steering(-3.0, v0, a0, a1, s, L, 0.07) == -0.07


@pytest.mark.parametrize(("theta_f", "obstacle"), [(1.77, False), (-2.6, False), (0.2, False), (2.4, True)])
def test_the_approach_arc_drives_into_the_final_state(theta_f: float, obstacle: bool) -> None:
    start, final = np.array([0.0, 0.0]), np.array([4000.0, -2500.0])
    obstacles = [Obstacle(center=np.array([2000.0, -1300.0]), semi_axes=np.array([600.0, 250.0]), angle=0.3)] \
        if obstacle else []
    last = _last_interval(10.0, 4.7, 2.5 * L / math.tan(STEER_MAX) * math.pi)
    leg = final_approach(lambda p: shortest_path(obstacles, start, p, 100.0), final, theta_f, last, L, STEER_MAX)
    assert leg is not None
    np.testing.assert_allclose(leg[0], start)
    np.testing.assert_allclose(leg[-1], final, atol=1e-6)
    arc = leg[-ARC_POINTS - 1 :]
    route = leg[: -ARC_POINTS]  # the shortest route to the arc's start
    heading_in = math.atan2(*(route[-1] - route[-2])[::-1])
    v0, a0, a1, s = last
    d = arc_steering(math.remainder(theta_f - heading_in, 2 * math.pi), v0, a0, a1, s, L, STEER_SHARE * STEER_MAX)
    x = _drive(np.array([*arc[0], heading_in, v0]), (a0, a1), (0.0, d), s)
    np.testing.assert_allclose(x[:2], final, atol=1e-5)  # metres
    assert math.remainder(x[2] - theta_f, 2 * math.pi) == pytest.approx(0.0, abs=1e-8)
    # the arc's points are where the bicycle passes
    flow = local_flow(v0, a0, a1, 0.0, d, s, L, cells=ARC_POINTS)
    c, sn = math.cos(heading_in), math.sin(heading_in)
    expect = arc[0] + flow.position @ np.array([[c, sn], [-sn, c]])
    np.testing.assert_allclose(arc, expect, atol=1e-5)


def test_an_arc_into_an_obstacle_keeps_the_plain_leg() -> None:
    start, final = np.array([0.0, 0.0]), np.array([4000.0, 0.0])
    last = _last_interval(10.0, 4.7, 150.0)
    leg = final_approach(lambda p: np.array([start, p]), final, math.pi / 2, last, L, STEER_MAX,
                         blocked=lambda pts: True)
    assert leg is None
