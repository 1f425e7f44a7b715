"""UAV launch (29) from a UGV on a straight line and on a circle arc, its
certified backup flight, and refusals. Every plan is re-checked by an
independent SciPy integration of its inputs."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from problems.monitoring.launch import (
    LAUNCH_SETTINGS,
    LaunchPlanner,
    hermite,
    launch_guess,
    launch_violations,
)
from problems.monitoring.recovery import UavTrajectory
from ptr.propagate import propagate

HORIZON = 4000.0
TRACK_T = np.linspace(0.0, HORIZON, 200)
TRACK_P = np.column_stack([10.0 * TRACK_T, 0.0 * TRACK_T])
TRACK_V = np.column_stack([np.full_like(TRACK_T, 10.0), 0.0 * TRACK_T])
P_M = np.array([5000.0, 800.0])

# A UGV turning left on a circle of radius 1500 m at 10 m/s.
RADIUS, SPEED = 1500.0, 10.0


def arc_state(t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The UGV's exact position and velocity on the arc at ``t``."""
    a = SPEED / RADIUS * np.asarray(t, float)
    p = RADIUS * np.stack([np.sin(a), 1 - np.cos(a)], axis=-1)
    return p, SPEED * np.stack([np.cos(a), np.sin(a)], axis=-1)


ARC_T = np.linspace(0.0, HORIZON, 200)
ARC_P, ARC_V = arc_state(ARC_T)


def arc_target(t: float, side: float) -> np.ndarray:
    """A target ``side`` metres to the left of the UGV's position at ``t``."""
    p, v = arc_state(t)
    return p + side * np.array([-v[1], v[0]]) / SPEED


def fly(uav, traj: UavTrajectory, per_interval: int = 32) -> dict[str, np.ndarray]:
    """Independent re-integration: the double integrator x = [px, py, vx, vy],
    u = [ax, ay] with the returned inputs held first-order between the
    trajectory's points, and its energy (5), flown from the first point only
    (each interval starts where the previous one ended); speeds and
    accelerations on ``per_interval`` points of every interval."""
    t, U = np.asarray(traj.t), np.asarray(traj.U)
    y = np.concatenate([traj.X[0], [0.0]])
    nodes, speed, accel = [y], [], []
    for k in range(len(t) - 1):
        t0, t1 = t[k], t[k + 1]

        def rhs(time, y, k=k, t0=t0, t1=t1):
            tau = (time - t0) / (t1 - t0)
            a = (1 - tau) * U[k] + tau * U[k + 1]
            return [y[2], y[3], a[0], a[1], uav.c2 * (y[2] ** 2 + y[3] ** 2) + uav.c1 * (a @ a)]

        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-11, atol=1e-9, dense_output=True)
        tau = np.linspace(0.0, 1.0, per_interval + 1)
        speed.append(np.linalg.norm(sol.sol(t0 + tau * (t1 - t0))[2:4], axis=0))
        accel.append(np.linalg.norm(np.outer(1 - tau, U[k]) + np.outer(tau, U[k + 1]), axis=1))
        y = sol.y[:, -1]
        nodes.append(y)
    return {"nodes": np.array(nodes), "speed": np.concatenate(speed), "accel": np.concatenate(accel)}


def assert_meets_29(uav, plan, p_m, ugv_state, t_lo: float, t_hi: float, gamma: float, rel: float = 1e-6) -> None:
    """Every constraint of (29) on the plan's trajectory, by :func:`fly` and
    the exact UGV state; ``rel``: the relative slack on the bounds."""
    budget = uav.energy_max - gamma - uav.monitor_reserve
    traj = plan.trajectory
    assert t_lo - 1e-6 <= plan.t_l and plan.t_b <= t_hi + 1e-6
    assert traj.t[0] == pytest.approx(plan.t_l, abs=1e-9) and traj.t[-1] == pytest.approx(plan.t_b, abs=1e-9)
    # Starts on the UGV with its velocity (29c); the Hermite track is within
    # 1.3 mm and 0.2 mm/s of the exact arc.
    p_g, v_g = ugv_state(plan.t_l)
    assert np.linalg.norm(traj.X[0, :2] - p_g) <= 5e-3
    assert np.linalg.norm(traj.X[0, 2:] - v_g) <= 1e-3
    flown = fly(uav, traj)
    # The inputs fly through every point and end at rest on the target (29d).
    scale = np.array([1000.0, 1000.0, uav.v_max, uav.v_max])
    assert np.max(np.abs(flown["nodes"][:, :4] - traj.X) / scale) <= 1e-6
    np.testing.assert_allclose(flown["nodes"][-1, :4], [*p_m, 0.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(traj.X[-1], [*p_m, 0.0, 0.0], atol=1e-6)
    # Envelope (4) at every point, energy within the budget and as declared.
    assert flown["speed"].max() <= uav.v_max * (1 + rel)
    assert flown["accel"].max() <= uav.a_max * (1 + rel)
    energy = flown["nodes"][-1, 4]
    assert energy <= budget * (1 + rel)
    assert plan.energy == pytest.approx(energy, rel=1e-6)


@pytest.fixture(scope="module")
def planner(uav):
    return LaunchPlanner(uav, horizon=HORIZON)


@pytest.fixture(scope="module")
def failing_planner(uav):
    """PTR stopped after one iteration: it never converges."""
    return LaunchPlanner(uav, horizon=HORIZON, settings=dataclasses.replace(LAUNCH_SETTINGS, max_iterations=1))


def test_hermite_interpolant_is_exact_on_cubics_and_differentiable() -> None:
    t = np.linspace(0.0, 10.0, 7)
    pos = lambda s: np.stack([s**3 - 2 * s, 0.5 * s**2], axis=-1)  # noqa: E731
    vel = lambda s: np.stack([3 * s**2 - 2, s], axis=-1)  # noqa: E731
    for s in (0.3, 4.4, 9.9):
        p, v = hermite(t, pos(t), vel(t), s, xp=np)
        np.testing.assert_allclose(p, pos(s), atol=1e-9)
        np.testing.assert_allclose(v, vel(s), atol=1e-9)
    # Arrays of times at once, as the guess search evaluates them.
    s = np.array([[0.3, 4.4], [9.9, 1.0]])
    p, v = hermite(t, pos(t), vel(t), s, xp=np)
    np.testing.assert_allclose(p, pos(s), atol=1e-9)
    np.testing.assert_allclose(v, vel(s), atol=1e-9)
    # Its velocity is the derivative of its position (what the launch linearizes).
    dp = jax.jacfwd(lambda s: hermite(jnp.asarray(t), jnp.asarray(pos(t)), jnp.asarray(vel(t)), s)[0])(4.4)
    np.testing.assert_allclose(np.asarray(dp), vel(4.4), atol=1e-9)


def test_guess_is_a_dynamically_consistent_flight_within_the_bounds(uav) -> None:
    budget = 9000.0
    c = {"track_t": TRACK_T, "track_p": TRACK_P, "track_v": TRACK_V, "p_m": P_M,
         "t_lo": np.array(100.0), "t_hi": np.array(1500.0), "energy_budget": np.array(budget)}
    g = launch_guess(uav, 20, c)
    assert 100.0 <= g.p[0] and g.p[0] + g.s.sum() <= 1500.0
    # Cubic positions with linear accelerations: exact under first-order hold.
    t = np.concatenate([[0.0], np.cumsum(g.s)])
    prop = propagate(lambda x, u, p, c: jnp.concatenate([x[2:4], u]), t, g.X[:, :4], g.U, np.zeros(0))
    assert np.max(np.abs(prop.error)) <= 1e-6
    np.testing.assert_allclose(g.X[-1, :4], 0.0, atol=1e-9)
    # It starts on the UGV and meets the bounds: it is the backup flight.
    np.testing.assert_allclose(g.X[0, :4], [10.0 * g.p[0] - P_M[0], -P_M[1], 10.0, 0.0], atol=1e-9)
    flown = fly(uav, UavTrajectory(t=g.p[0] + t, X=g.X[:, :4], U=g.U, E=g.X[:, 4]))
    assert flown["speed"].max() <= uav.v_max and flown["accel"].max() <= uav.a_max
    assert flown["nodes"][-1, 4] <= budget
    np.testing.assert_allclose(g.X[-1, 4], flown["nodes"][-1, 4], rtol=1e-9)


@pytest.mark.parametrize("w_energy", [0.0, 0.01])  # 0: the case study's weight
def test_launch_converges_and_meets_its_constraints(uav, planner, w_energy) -> None:
    if w_energy:
        planner = LaunchPlanner(uav, horizon=HORIZON, w_energy=w_energy)
    t_lo, t_hi, gamma = 100.0, 1500.0, 6000.0
    plan = planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, t_lo, t_hi, gamma)
    assert plan.converged and plan.optimized, plan.message
    assert plan.iterations <= 30
    line = lambda t: (np.array([10.0 * t, 0.0]), np.array([10.0, 0.0]))  # noqa: E731
    assert_meets_29(uav, plan, P_M, line, t_lo, t_hi, gamma)
    # The energy (5) along the plan, by the problem's own dynamics too.
    X5 = np.column_stack([plan.trajectory.X, plan.trajectory.E])
    prop = propagate(planner.problem.dynamics, plan.trajectory.t, X5, plan.trajectory.U, np.zeros(0))
    budget = uav.energy_max - gamma - uav.monitor_reserve
    assert np.max(np.abs(prop.error) / [1000.0, 1000.0, uav.v_max, uav.v_max, budget]) <= 1e-6
    # PTR's solution is used only when it is no worse than the backup (29a).
    cost = lambda t_b, energy: t_b + w_energy * energy  # noqa: E731
    assert plan.backup is not None
    assert cost(plan.t_b, plan.energy) <= cost(plan.backup.t[-1], plan.backup.E[-1]) * (1 + 1e-9)


@pytest.mark.parametrize(("t_ahead", "side", "t_lo", "t_hi", "gamma"), [
    (400.0, 800.0, 100.0, 1500.0, 6000.0),
    (1600.0, -1200.0, 1300.0, 2200.0, 3000.0),
    (2900.0, 300.0, 2500.0, 3200.0, 4500.0),
])
def test_launch_from_a_turning_ugv_converges_and_meets_its_constraints(
    uav, planner, t_ahead, side, t_lo, t_hi, gamma
) -> None:
    p_m = arc_target(t_ahead, side)
    plan = planner.plan(p_m, ARC_T, ARC_P, ARC_V, t_lo, t_hi, gamma)
    assert plan.converged and plan.optimized, plan.message
    assert plan.iterations <= 30
    assert_meets_29(uav, plan, p_m, arc_state, t_lo, t_hi, gamma)


def test_backup_is_used_when_ptr_does_not_converge_and_meets_every_constraint(
    uav, planner, failing_planner
) -> None:
    t_lo, t_hi, gamma = 1300.0, 2200.0, 3000.0
    p_m = arc_target(1600.0, -1200.0)
    plan = failing_planner.plan(p_m, ARC_T, ARC_P, ARC_V, t_lo, t_hi, gamma)
    assert not plan.converged and not plan.optimized
    assert plan.message.startswith("backup") and "did not converge" in plan.message
    assert plan.backup is plan.trajectory
    # Strictly within every bound, at every point.
    assert_meets_29(uav, plan, p_m, arc_state, t_lo, t_hi, gamma, rel=0.0)
    # Not far from the optimum (the search is on PTR's own mesh).
    best = planner.plan(p_m, ARC_T, ARC_P, ARC_V, t_lo, t_hi, gamma)
    assert best.optimized and best.t_b <= plan.t_b <= best.t_b + 2.0


def test_a_converged_solution_with_a_nan_is_not_certified(uav, planner, monkeypatch) -> None:
    """Review P8: PTR says converged, but one input of its solution is NaN.
    The certification must reject it (a NaN misses every tolerance; written
    ``v > tol`` it passed) and the plan flies the certified backup."""
    real = planner.solver.solve

    def nan_input(*args, **kwargs):
        result = real(*args, **kwargs)
        U = np.array(result.U)
        U[5] = np.nan
        return dataclasses.replace(result, U=U)

    monkeypatch.setattr(planner.solver, "solve", nan_input)
    plan = planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, 100.0, 1500.0, 6000.0)
    assert plan.converged and not plan.optimized, plan.message
    assert "misses" in plan.message and "acceleration by nan" in plan.message
    assert plan.trajectory is plan.backup and np.all(np.isfinite(plan.trajectory.U))


def test_backup_and_optimized_launch_keep_the_speed_bound_between_the_nodes(uav) -> None:
    """With energy to spare the launch flies at v_max; the first-order-hold
    speed between the nodes is bounded too (a Bezier hull), in PTR's solution
    and in the backup."""
    fast = dataclasses.replace(uav, energy_max=60000.0)
    planner = LaunchPlanner(fast, horizon=HORIZON)
    t_lo, t_hi, gamma = 100.0, 1500.0, 6000.0
    p_m = arc_target(300.0, 1500.0)
    plan = planner.plan(p_m, ARC_T, ARC_P, ARC_V, t_lo, t_hi, gamma)
    assert plan.optimized, plan.message
    assert_meets_29(fast, plan, p_m, arc_state, t_lo, t_hi, gamma)
    assert fly(fast, plan.trajectory)["speed"].max() >= 0.999 * fast.v_max  # the bound is active
    backup = dataclasses.replace(plan, trajectory=plan.backup, t_l=float(plan.backup.t[0]),
                                 t_b=float(plan.backup.t[-1]), energy=float(plan.backup.E[-1]))
    assert_meets_29(fast, backup, p_m, arc_state, t_lo, t_hi, gamma, rel=0.0)
    assert fly(fast, plan.backup)["speed"].max() >= 0.99 * fast.v_max


def test_coarse_tracks_are_resampled_on_their_hermite_interpolant(uav, planner) -> None:
    coarse_t = np.linspace(0.0, HORIZON, 41)
    coarse_p, coarse_v = arc_state(coarse_t)
    p_m = arc_target(600.0, 700.0)
    plan = planner.plan(p_m, coarse_t, coarse_p, coarse_v, 100.0, 1500.0, 4000.0)
    assert plan.optimized, plan.message
    p_g, v_g = hermite(coarse_t, coarse_p, coarse_v, plan.t_l, xp=np)
    assert np.linalg.norm(plan.trajectory.X[0, :2] - p_g) <= 1e-2
    assert np.linalg.norm(plan.trajectory.X[0, 2:] - v_g) <= 1e-3


def test_violations_name_what_a_trajectory_misses(uav, planner) -> None:
    t_lo, t_hi, gamma = 100.0, 1500.0, 6000.0
    budget = uav.energy_max - gamma - uav.monitor_reserve
    plan = planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, t_lo, t_hi, gamma)
    track = (TRACK_T, TRACK_P, TRACK_V)
    ok = launch_violations(uav, plan.trajectory, track, P_M, t_lo, t_hi, budget)
    assert ok.start_position <= 1e-2 and ok.end_position <= 1e-3 and ok.energy <= 1e-6
    X = plan.trajectory.X.copy()
    X[0, 1] += 1.0
    U = 2.0 * plan.trajectory.U
    bad = launch_violations(uav, UavTrajectory(t=plan.trajectory.t + 1000.0, X=X, U=U, E=plan.trajectory.E),
                            track, P_M, t_lo, t_hi, budget)
    assert bad.start_position >= 1.0 - 1e-6
    assert bad.t_hi > 0 and bad.acceleration > 0 and bad.energy > 0


def test_no_feasible_launch_raises_with_the_numbers(uav, failing_planner) -> None:
    # 50 units of energy cannot carry the UAV the 800 m to the target.
    gamma = uav.energy_max - uav.monitor_reserve - 50.0
    with pytest.raises(ValueError, match=r"no feasible launch .*energy [0-9.]+ \(budget 50\.0\)"):
        failing_planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, 100.0, 1500.0, gamma)
    # A window of 5 s, with the target kilometres away.
    with pytest.raises(ValueError, match=r"no feasible launch .*\(t_hi 105\.0 s\)"):
        failing_planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, 100.0, 105.0, 6000.0)


def test_bad_windows_are_refused(uav, failing_planner) -> None:
    with pytest.raises(ValueError, match="launch window is empty"):
        failing_planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, 500.0, 400.0, 6000.0)
    with pytest.raises(ValueError, match="no launch energy left"):
        failing_planner.plan(P_M, TRACK_T, TRACK_P, TRACK_V, 100.0, 1500.0, uav.energy_max)
    with pytest.raises(ValueError, match="does not meet the UGV track"):
        failing_planner.plan(P_M, TRACK_T[:50], TRACK_P[:50], TRACK_V[:50], 2000.0, 2500.0, 6000.0)
