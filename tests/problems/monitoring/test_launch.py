"""UAV launch (29) from a UGV driving a straight line at constant speed."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from problems.monitoring.launch import LaunchPlanner, hermite, launch_guess
from ptr.propagate import propagate

HORIZON = 4000.0
TRACK_T = np.linspace(0.0, HORIZON, 200)
TRACK_P = np.column_stack([10.0 * TRACK_T, 0.0 * TRACK_T])
TRACK_V = np.column_stack([np.full_like(TRACK_T, 10.0), 0.0 * TRACK_T])
P_M = np.array([5000.0, 800.0])


def test_hermite_interpolant_is_exact_on_cubics_and_differentiable() -> None:
    t = np.linspace(0.0, 10.0, 7)
    pos = lambda s: np.stack([s**3 - 2 * s, 0.5 * s**2], axis=-1)  # noqa: E731
    vel = lambda s: np.stack([3 * s**2 - 2, s], axis=-1)  # noqa: E731
    for s in (0.3, 4.4, 9.9):
        p, v = hermite(t, pos(t), vel(t), s, xp=np)
        np.testing.assert_allclose(p, pos(s), atol=1e-9)
        np.testing.assert_allclose(v, vel(s), atol=1e-9)
    # Its velocity is the derivative of its position (what the launch linearizes).
    dp = jax.jacfwd(lambda s: hermite(jnp.asarray(t), jnp.asarray(pos(t)), jnp.asarray(vel(t)), s)[0])(4.4)
    np.testing.assert_allclose(np.asarray(dp), vel(4.4), atol=1e-9)


def test_guess_is_a_dynamically_consistent_flight(uav) -> None:
    c = {"track_t": TRACK_T, "track_p": TRACK_P, "track_v": TRACK_V, "p_m": P_M,
         "t_lo": np.array(100.0), "t_hi": np.array(1500.0), "energy_budget": np.array(9000.0)}
    g = launch_guess(uav, 20, c)
    assert 100.0 <= g.p[0] and g.p[0] + g.s.sum() <= 1500.0
    # Cubic positions with linear accelerations: exact under first-order hold.
    t = np.concatenate([[0.0], np.cumsum(g.s)])
    prop = propagate(lambda x, u, p, c: jnp.concatenate([x[2:4], u]), t, g.X[:, :4], g.U, np.zeros(0))
    assert np.max(np.abs(prop.error)) <= 1e-6
    np.testing.assert_allclose(g.X[-1, :4], 0.0, atol=1e-9)


@pytest.mark.parametrize("w_energy", [0.0, 0.01])  # 0: the case study's weight
def test_launch_converges_and_meets_its_constraints(uav, w_energy) -> None:
    planner = LaunchPlanner(uav, horizon=HORIZON, w_energy=w_energy)
    t_lo, t_hi, gamma = 100.0, 1500.0, 6000.0
    plan = planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, t_lo, t_hi, gamma)
    assert plan.converged, plan.message
    budget = uav.energy_max - gamma - uav.monitor_reserve
    assert t_lo - 1e-6 <= plan.t_l and plan.t_b <= t_hi + 1e-6
    assert plan.energy <= budget * (1 + 1e-6)
    traj = plan.trajectory
    # Starts on the UGV with its velocity, ends at rest on the target.
    np.testing.assert_allclose(traj.X[0, :2], [10.0 * plan.t_l, 0.0], atol=1e-3)
    np.testing.assert_allclose(traj.X[0, 2:], [10.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(traj.X[-1], [*P_M, 0.0, 0.0], atol=1e-6)
    # Independent re-integration of the returned inputs, energy included.
    X5 = np.column_stack([traj.X, traj.E])
    prop = propagate(planner.problem.dynamics, traj.t, X5, traj.U, np.zeros(0))
    scale = np.array([1000.0, 1000.0, uav.v_max, uav.v_max, budget])
    assert np.max(np.abs(prop.error) / scale) <= 1e-6
    assert np.all(np.linalg.norm(traj.X[:, 2:], axis=1) <= uav.v_max * (1 + 1e-7))
    assert np.all(np.linalg.norm(traj.U, axis=1) <= uav.a_max * (1 + 1e-7))


def test_bad_windows_are_refused(uav) -> None:
    planner = LaunchPlanner(uav, horizon=HORIZON, w_energy=0.01)
    with pytest.raises(ValueError, match="launch window is empty"):
        planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, 500.0, 400.0, 6000.0)
    with pytest.raises(ValueError, match="no launch energy left"):
        planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, 100.0, 1500.0, uav.energy_max)
