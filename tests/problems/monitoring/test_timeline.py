"""The mission in time, on the checker's closed-form plan (a UGV driving straight, cubic UAV legs): each
UAV's phase at the plan's instants, its position on the UGV, on its legs and on station, and the flight
energy of a sortie against the legs' exact energies."""

from __future__ import annotations

import numpy as np
import pytest

from problems.monitoring.figures import uav_leg_states
from problems.monitoring.timeline import PHASES, Timeline, phases_at
from tests.problems.monitoring.test_check import T_B, T_L, ugv_at


@pytest.fixture(scope="module")
def timeline(scenario, plan):
    return Timeline(scenario, plan)


def test_phases_follow_the_plans_instants(timeline: Timeline) -> None:
    s0 = timeline.sorties_of(0)[0]
    assert (s0.t_l, s0.t_b) == (T_L[0], T_B[0])
    expected = [
        (s0.t_l - 1.0, "on_ugv"), (s0.t_l, "launch"), (0.5 * (s0.t_l + s0.t_b), "launch"), (s0.t_b, "monitoring"),
        (s0.t_e - 1e-6, "monitoring"), (s0.t_e, "recovery"), (s0.t_r, "recovery"), (s0.t_r + 1e-6, "on_ugv"),
    ]
    for t, phase in expected:
        got, sortie = timeline.phase(0, t)
        assert got == phase, (t, got)
        assert sortie is (s0 if phase != "on_ugv" or t < s0.t_l else None)
    both_on_station = 0.5 * (max(T_B) + s0.t_e)
    assert phases_at(timeline, both_on_station) == ["monitoring", "monitoring"]
    assert phases_at(timeline, 0.5 * (T_B[0] + T_B[1])) == ["monitoring", "launch"]
    assert set(PHASES) == {"on_ugv", "launch", "monitoring", "recovery"}


def test_positions_on_the_ugv_on_the_legs_and_on_station(timeline: Timeline, plan: dict) -> None:
    s = timeline.sorties_of(1)[0]
    # carried: the UGV's position, which is the closed-form straight drive of the plan
    for t in (0.0, 123.4, s.t_l - 0.1, s.t_r + 50.0):
        np.testing.assert_allclose(timeline.uav_position(1, t), ugv_at(plan, t)[0], atol=1e-6)
        np.testing.assert_allclose(timeline.ugv_state(t)[:2], ugv_at(plan, t)[0], atol=1e-6)
    # on its legs: the legs themselves (cubics, so exact between their points), starting at the UGV
    np.testing.assert_allclose(timeline.uav_position(1, s.t_l), ugv_at(plan, s.t_l)[0], atol=1e-6)
    for leg, a, b in ((s.launch, s.t_l, s.t_b), (s.recovery, s.t_e, s.t_r)):
        for t in np.linspace(a, b, 7)[1:-1]:
            np.testing.assert_allclose(timeline.uav_position(1, t), uav_leg_states(leg, [t])[0][0, :2], atol=1e-9)
    # on station, at rest on the target
    np.testing.assert_allclose(timeline.uav_state(1, 0.5 * (s.t_b + s.t_e)), [*s.p_m, 0.0, 0.0])
    np.testing.assert_allclose(timeline.uav_position(1, s.t_b - 1e-3), s.p_m, atol=0.05)


def test_leg_states_are_the_exact_double_integrator() -> None:
    # a = a0 + j t: p = p0 + v0 t + a0 t^2/2 + j t^3/6, over one step and across two
    a0, j = np.array([1.0, -2.0]), np.array([0.3, 0.1])
    t = np.array([0.0, 4.0, 10.0])
    p = lambda tt: a0 * tt**2 / 2 + j * tt**3 / 6  # noqa: E731
    v = lambda tt: a0 * tt + j * tt**2 / 2  # noqa: E731
    leg = {"t": t.tolist(), "x": [[*p(tt), *v(tt)] for tt in t], "u": [(a0 + j * tt).tolist() for tt in t]}
    times = np.array([0.0, 1.3, 4.0, 7.7, 10.0, 12.0])
    x, a = uav_leg_states(leg, times)
    clipped = np.minimum(times, 10.0)
    np.testing.assert_allclose(x[:, :2], [p(tt) for tt in clipped], atol=1e-12)
    np.testing.assert_allclose(x[:, 2:], [v(tt) for tt in clipped], atol=1e-12)
    np.testing.assert_allclose(a, [a0 + j * tt for tt in clipped], atol=1e-12)


def test_energy_of_a_sortie_is_the_legs_energy(timeline: Timeline, plan: dict) -> None:
    for s, raw in zip(timeline.sorties, plan["sorties"], strict=True):
        t, e = timeline.energy_curve(s)
        assert t[0] == s.t_l and t[-1] == s.t_r
        assert np.all(np.diff(e) >= -1e-9), "energy spent never decreases"
        at_b = e[np.searchsorted(t, s.t_b, side="right") - 1]
        assert at_b == pytest.approx(raw["launch"]["energy"], rel=1e-4)  # Gauss-Legendre-exact in the builder
        assert e[-1] == pytest.approx(raw["launch"]["energy"] + raw["recovery"]["energy"], rel=1e-4)
