"""The UGV guess that drives (:mod:`problems.monitoring.ugv_guess`): the
bicycle (18) integrated under its inputs, checked with the plan checker's
own integration (SciPy DOP853 from every node) on the reference scenario and
on generated ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from problems.monitoring.check import UgvTrajectory, penetration_depth
from problems.monitoring.generate import random_scenario
from problems.monitoring.route import arc_lengths
from problems.monitoring.scenario import load_scenario
from problems.monitoring.uav import CASE_STUDY
from problems.monitoring.ugv import window_layout
from problems.monitoring.ugv_guess import SHORT_PIECE, drive_guess, nearest_turn, segment_route, winding


def _scenario(which):
    if which == "reference":
        return load_scenario(CASE_STUDY)
    seed, style = which
    return random_scenario(seed, style=style)[0]


@pytest.mark.parametrize("which", [
    "reference", (1, "reference"), (2, "reference"), (1003, "reference"), (1, "broad"),
    # a final heading 1.3-2.7 rad from the last leg's direction (1021: braking to a stop)
    (1021, "broad"), (1055, "broad"), (1056, "broad"),
    # window nodes driven through (too few intervals to park: ugv_speed's fallback), a stop beside a vertex
    (1049, "broad"), (1037, "broad"),
    pytest.param((1003, "broad"), marks=pytest.mark.xfail(strict=True, reason=(
        "known: on this broad draw the driven guess has an interval of 0.88 s, under the 1 s floor of "
        "s_k (PTR starts from it all the same: a guess off the convex constraints takes its first step "
        "untested)"))),
], ids=str)
def test_the_guess_drives(which, law) -> None:
    scenario = _scenario(which)
    layout = window_layout(scenario, law)
    driven = drive_guess(scenario, law, layout.windows, layout.rendezvous)
    assert driven.report.driven, driven.report.reason
    g = driven.guess
    t = scenario.T0 + np.concatenate([[0.0], np.cumsum(g.s)])
    traj = UgvTrajectory(t, g.X, g.U, scenario.ugv_wheelbase)
    assert not traj.failed
    for k in range(scenario.N):  # dynamically consistent: each interval reaches the next node
        np.testing.assert_allclose(traj.end_of_interval(k), g.X[k + 1], atol=1e-6)
    np.testing.assert_allclose(g.X[0], scenario.ugv_start, atol=1e-9)
    final = np.array([*scenario.ugv_final[:2], driven.final_heading, scenario.ugv_final[3]])
    # the final state is met to rounding (the route ends with the final turn: ugv_approach),
    # and the report says how well
    assert np.max(np.abs(g.X[-1] - final)) <= driven.report.final_error + 1e-9
    assert driven.report.final_error < 1e-6
    assert abs(math.remainder(driven.final_heading - scenario.ugv_final[2], 2 * math.pi)) < 1e-9  # whole turns
    # inputs within (19); speed within [0, v_max] along every interval
    assert np.all(np.abs(g.U[:, 0]) <= scenario.ugv_a_max * (1 + 1e-9))
    assert np.all(np.abs(g.U[:, 1]) <= scenario.ugv_steer_max * (1 + 1e-9))
    assert np.all(g.s >= 1.0 - 1e-9)
    for k in range(scenario.N):
        _, states = traj.interval_samples(k, 50)
        assert states[:, 3].min() >= -1e-6 and states[:, 3].max() <= scenario.ugv_v_max + 1e-6
        for ob in scenario.obstacles:
            assert np.max(penetration_depth(ob, states[:, :2])) == 0.0
    # windows long enough, their nodes in every target's sets
    for c, (k1, k2) in zip(scenario.clusters, layout.windows, strict=True):
        assert g.s[k1:k2].sum() >= scenario.T_min * (1 - 1e-9)
        for k in range(k1, k2 + 1):
            for q in c.targets:
                assert law.in_R_K(q, scenario.uav.gamma_max, g.X[k, :2])


def test_a_segment_route_has_no_piece_of_rounding() -> None:
    """A UGV parked 2 cm past a rendezvous vertex (the speed profile's
    rounding) starts its next segment there: the segment's route leaves the
    vertex out, so its direction does not point backwards for 2 cm and its
    unwound heading does not turn by pi on nothing (broad seed 1055: the
    guess then asked its last interval for a whole extra turn, missed the
    final state by 599 m, and PTR stopped at 500 iterations)."""
    # broad seed 1055's last leg: the vertex, where the UGV parked (heading
    # 0.282, the bisector of the directions in and out), 1.8 cm past it
    route = np.array([[16063.318, 5214.242], [17189.456, 7489.895], [21022.9, 5149.3]])
    cum = arc_lengths(route)
    past = np.array([17189.474, 7489.891])
    parked = 0.282
    seg = segment_route(route, cum, past, cum[1] - 0.02, cum[-1])
    assert np.min(np.linalg.norm(np.diff(seg, axis=0), axis=1)) > SHORT_PIECE
    np.testing.assert_allclose(seg[-1], route[-1])
    out = math.atan2(*(route[2] - past)[::-1])
    assert winding(seg, parked) == pytest.approx(out)  # the right turn, not the left turn plus one
    # the final heading's branch: the one nearest to where the segment's route leads
    assert nearest_turn(1.7664, winding(seg, parked)) == pytest.approx(1.7664)
    assert nearest_turn(1.7664 + 6 * math.pi, -0.5) == pytest.approx(1.7664)
