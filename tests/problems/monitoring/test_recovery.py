"""UAV recovery: the linear law (27) and the optimized recovery (28)."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ptr
from problems.monitoring.recovery import RecoveryPlanner, linear_recovery, linear_recovery_energy
from ptr.propagate import propagate

GAMMA = 6000.0
P_M = np.array([3000.0, 2000.0])


def border_point(law, direction, gamma=GAMMA, frac=0.999):
    return law.border_point(P_M, gamma, direction, frac)


@pytest.fixture(scope="module")
def planner(law):
    return RecoveryPlanner(law)


def test_linear_law_closed_form_matches_integration(law) -> None:
    p_r = border_point(law, [0.3, -1.0])
    traj = linear_recovery(law, P_M, p_r, t_r=1000.0, n=11)
    assert traj.t[0] == pytest.approx(1000.0 - law.T_rec) and traj.t[-1] == pytest.approx(1000.0)
    np.testing.assert_allclose(traj.X[0], [*P_M, 0, 0], atol=1e-9)
    xs = np.concatenate([p_r, [0, 0]])

    def rhs(t, z):
        u = law.K @ (z[:4] - xs)
        return np.concatenate([z[2:4], u, [law.uav.c2 * z[2:4] @ z[2:4] + law.uav.c1 * u @ u]])

    sol = solve_ivp(rhs, (traj.t[0], traj.t[-1]), np.concatenate([traj.X[0], [0.0]]), t_eval=traj.t,
                    rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(sol.y[:4].T, traj.X, atol=1e-6)
    np.testing.assert_allclose(sol.y[4], traj.E, rtol=1e-7, atol=1e-6)
    assert linear_recovery_energy(law, P_M, p_r) == pytest.approx(traj.E[-1], rel=1e-9)


@pytest.mark.parametrize(("direction", "frac"), [([1.0, 0.0], 0.999), ([-0.4, 0.9], 0.999), ([0.7, 0.7], 0.5)])
def test_optimized_recovery_is_never_worse_and_really_flies(law, planner, direction, frac) -> None:
    uav = law.uav
    p_r = border_point(law, direction, frac=frac)
    t_r = 5000.0
    plan = planner.plan(P_M, p_r, t_r, GAMMA)
    assert plan.optimized, plan.message
    e_lin = float(plan.linear.E[-1])
    # Never worse than (27): departs no earlier, spends no more, within the budget.
    assert plan.t_e >= t_r - law.T_rec - 1e-9
    assert plan.energy <= min(e_lin, GAMMA) * (1 + 1e-9)
    assert plan.t_r - plan.t_e < 0.95 * law.T_rec  # and really better here
    traj = plan.trajectory
    np.testing.assert_allclose(traj.X[0], [*P_M, 0, 0], atol=1e-6)
    assert traj.t[-1] == pytest.approx(t_r)
    # Independent re-integration of the returned inputs (FOH), energy included.
    X5 = np.column_stack([traj.X, traj.E])
    f = planner.problem.dynamics
    prop = propagate(f, traj.t, X5, traj.U, np.zeros(0))
    scale = np.array([1000.0, 1000.0, uav.v_max, uav.v_max, GAMMA])
    assert np.max(np.abs(prop.error) / scale) <= 1e-6
    end = prop.X[-1]
    assert law.V_c(end[:4] - np.concatenate([p_r, [0, 0]])) <= uav.epsilon * (1 + 1e-5)
    assert end[4] <= min(e_lin, GAMMA) * (1 + 1e-6)
    # The envelope at the nodes, and for the speed densely between them too
    # (the acceleration is linear between nodes, so its bound at nodes suffices).
    assert np.all(np.linalg.norm(traj.U, axis=1) <= uav.a_max * (1 + 1e-7))
    fine = _dense_speed(f, traj, 20)
    assert fine.max() <= uav.v_max * (1 + 1e-6)


def _dense_speed(f, traj, per_interval: int) -> np.ndarray:
    f_j = jax.jit(lambda x, u: f(x, u, np.zeros(0), {}))
    speeds = []
    for k in range(len(traj.t) - 1):
        t0, t1 = traj.t[k], traj.t[k + 1]

        def rhs(t, x, k=k, t0=t0, t1=t1):
            tau = (t - t0) / (t1 - t0)
            return np.asarray(f_j(x, (1 - tau) * traj.U[k] + tau * traj.U[k + 1]))

        x0 = np.concatenate([traj.X[k], [traj.E[k]]])
        sol = solve_ivp(rhs, (t0, t1), x0, t_eval=np.linspace(t0, t1, per_interval), rtol=1e-10, atol=1e-9)
        speeds.append(np.linalg.norm(sol.y[2:4], axis=0))
    return np.concatenate(speeds)


def test_every_sortie_shares_one_compiled_solver(law, planner) -> None:
    model, cvx = planner.solver._model, planner.solver.subproblem.cvx
    for direction in ([1.0, 0.0], [0.0, -1.0]):
        planner.plan(P_M, border_point(law, direction, frac=0.6), 100.0, GAMMA)
    assert planner.solver._model is model and planner.solver.subproblem.cvx is cvx
    assert isinstance(model, jax.stages.Compiled)  # AOT-compiled: a new shape could not even be traced


def test_falls_back_to_the_linear_law_when_ptr_does_not_converge(law) -> None:
    planner = RecoveryPlanner(law, settings=ptr.Settings(verbose=False, max_iterations=2))
    plan = planner.plan(P_M, border_point(law, [1.0, 0.0]), 1000.0, GAMMA)
    assert not plan.optimized
    assert "linear law (27)" in plan.message
    # The plan's flight is the held-input form of (27), ending where (27) ends.
    assert plan.trajectory.t[0] == pytest.approx(1000.0 - law.T_rec) and plan.trajectory.t[-1] == 1000.0
    np.testing.assert_allclose(plan.trajectory.X[-1], plan.linear.X[-1], atol=0.05)
    assert plan.energy == plan.trajectory.E[-1] <= GAMMA
    assert plan.t_e == pytest.approx(1000.0 - law.T_rec)


def test_a_converged_recovery_with_a_nan_energy_falls_back_to_the_linear_law(law, planner, monkeypatch) -> None:
    """Review P8: PTR says converged but its energy is NaN. Written ``energy >
    e_lin`` the test for "no better than (27)" passed a NaN, and the NaN
    recovery was used as optimized."""
    real = planner.solver.solve

    def nan_energy(*args, **kwargs):
        result = real(*args, **kwargs)
        X = np.array(result.X)
        X[-1, 4] = np.nan
        return dataclasses.replace(result, X=X)

    monkeypatch.setattr(planner.solver, "solve", nan_energy)
    plan = planner.plan(P_M, border_point(law, [1.0, 0.0]), 1000.0, GAMMA)
    assert not plan.optimized and "non-finite" in plan.message and "linear law (27)" in plan.message
    assert np.isfinite(plan.energy) and plan.energy <= GAMMA


def test_rendezvous_outside_R_K_is_refused(law, planner) -> None:
    with pytest.raises(ValueError, match="outside R_K"):
        planner.plan(P_M, border_point(law, [1.0, 0.0], frac=1.05), 1000.0, GAMMA)


def test_held_linear_recovery_is_reproduced_by_its_own_held_inputs(law) -> None:
    """The backup as the plan file stores it: flying its first-order-hold
    inputs open loop (SciPy) reproduces its states, it ends inside the
    rendezvous set, and from the border of R_K it stays within gamma."""
    from scipy.integrate import solve_ivp

    from problems.monitoring.recovery import held_linear_recovery

    gamma = law.uav.gamma_max
    p_r = law.border_point(P_M, gamma, [1.0, 0.35], frac=1.0 - 1e-6)
    traj = held_linear_recovery(law, P_M, p_r, t_r=1000.0)
    x = traj.X[0].copy()
    energy = 0.0
    for k in range(len(traj.t) - 1):
        t0, t1 = traj.t[k], traj.t[k + 1]
        u0, u1 = traj.U[k], traj.U[k + 1]

        def rhs(t, z, t0=t0, t1=t1, u0=u0, u1=u1):
            u = u0 + (u1 - u0) * (t - t0) / (t1 - t0)
            return np.concatenate([z[2:4], u, [law.uav.c2 * z[2:4] @ z[2:4] + law.uav.c1 * u @ u]])

        sol = solve_ivp(rhs, (t0, t1), np.concatenate([x, [energy]]), rtol=1e-11, atol=1e-9)
        x, energy = sol.y[:4, -1], sol.y[4, -1]
        np.testing.assert_allclose(x, traj.X[k + 1], atol=1e-5)
    assert energy == pytest.approx(traj.E[-1], rel=1e-8)
    assert traj.E[-1] <= gamma
    dx = traj.X[-1] - np.concatenate([p_r, np.zeros(2)])
    assert law.V_c(dx) <= law.uav.epsilon
    assert np.max(np.linalg.norm(traj.X[:, 2:], axis=1)) <= law.uav.v_max
    assert np.max(np.linalg.norm(traj.U, axis=1)) <= law.uav.a_max


def test_on_demand_the_refinement_turns_on_at_an_inexact_subproblem_and_the_plan_is_the_refined_one(
        law, planner) -> None:
    """The recovery's subproblems are ill-conditioned: without Clarabel's
    iterative refinement the first ends AlmostSolved (measured: later ones
    too, and sorties then took up to twice the iterations). With the
    refinement on demand the subproblem switches it on for the rest of the
    solve, so the plan is the default (always refined) planner's, to the bit."""
    from problems.monitoring.recovery import SORTIE_SETTINGS

    on_demand = RecoveryPlanner(law, settings=dataclasses.replace(SORTIE_SETTINGS, refinement_on_demand=True))
    p_r = border_point(law, [0.3, -1.0], frac=1.0 - 1e-6)
    mine, theirs = on_demand.plan(P_M, p_r, 5000.0, GAMMA), planner.plan(P_M, p_r, 5000.0, GAMMA)
    assert on_demand.solver.subproblem.refinement_stats["switched_on"] == 1
    assert planner.solver.subproblem.refinement_stats["switched_on"] == 0
    assert mine.optimized and theirs.optimized and mine.iterations == theirs.iterations
    np.testing.assert_array_equal(mine.trajectory.X, theirs.trajectory.X)
