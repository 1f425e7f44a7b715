"""The guess's route (:mod:`problems.monitoring.route`): shortest polylines
that keep a clearance from every obstacle, checked on dense samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from problems.monitoring.check import penetration_depth
from problems.monitoring.route import arc_lengths, point_at, shortest_path
from problems.monitoring.scenario import Obstacle


def _grown(ob: Obstacle, grow: float) -> Obstacle:
    return Obstacle(center=ob.center, semi_axes=ob.semi_axes + grow, angle=ob.angle)


def test_no_obstacle_gives_the_straight_segment() -> None:
    path = shortest_path([], np.array([0.0, 0.0]), np.array([3.0, 4.0]))
    np.testing.assert_allclose(path, [[0.0, 0.0], [3.0, 4.0]])


@pytest.mark.parametrize("angle", [0.0, 0.5, -1.2])
def test_route_goes_round_an_obstacle_in_the_way_with_its_clearance(angle: float) -> None:
    ob = Obstacle(center=np.array([5000.0, 100.0]), semi_axes=np.array([1200.0, 600.0]), angle=angle)
    a, b = np.array([0.0, 0.0]), np.array([10000.0, 0.0])
    path = shortest_path([ob], a, b, clearance=100.0)
    np.testing.assert_allclose(path[0], a)
    np.testing.assert_allclose(path[-1], b)
    cum = arc_lengths(path)
    samples = point_at(path, cum, np.linspace(0.0, cum[-1], 20001))
    # clear of the obstacle grown by 100 m (to 1 mm: the polygon contains the grown ellipse)
    assert np.max(penetration_depth(_grown(ob, 99.999), samples)) == 0.0
    # and not a long way round: within the grown ellipse's half perimeter of the straight line
    a_, b_ = ob.semi_axes + 100.0
    assert cum[-1] < 10000.0 + math.pi * max(a_, b_)


def test_two_obstacles_and_an_end_near_one() -> None:
    obs = [Obstacle(center=np.array([3000.0, 0.0]), semi_axes=np.array([800.0, 800.0]), angle=0.0),
           Obstacle(center=np.array([7000.0, 300.0]), semi_axes=np.array([1000.0, 500.0]), angle=0.3)]
    a, b = np.array([0.0, 0.0]), np.array([8000.0, 840.0])  # b a few hundred metres from the second obstacle
    path = shortest_path(obs, a, b, clearance=100.0)
    cum = arc_lengths(path)
    samples = point_at(path, cum, np.linspace(0.0, cum[-1], 40001))
    for ob in obs:
        assert np.max(penetration_depth(ob, samples)) == 0.0
