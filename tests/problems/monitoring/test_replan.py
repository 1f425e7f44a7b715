"""Online re-planning in the execution simulation (problems/monitoring/replan.py, ugv_forecast.py and
simulate.py's re-planned runs), on the small closed-form plan of test_check.py (a UGV driving straight at
2 m/s past two targets, rendezvous at t_r = 900 s) with its recoveries optimized (28), as a plan's are.

Without a disturbance ``replan`` changes nothing; with an undisturbed (zero-strength) UGV the forecast is
the plan and nothing is re-planned either. A forced stop from 400 s to 700 s leaves the UGV 200 m behind
its plan at t_r: the fixed plan loses both rendezvous, the re-planned run saves both, and the saved
recoveries are checked by an integration of their own (the double integrator under first-order hold in
closed form, the energy (5) by Gauss-Legendre quadrature), not by the solver's or the simulation's claims."""

from __future__ import annotations

import math

import numpy as np
import pytest

from problems.monitoring.bicycle import UgvFlight
from problems.monitoring.cli import main
from problems.monitoring.disturbance import Disturbance, PlannedPath, drive
from problems.monitoring.mission import recovery_planner
from problems.monitoring.reachable import RecoveryLaw, recovery_law
from problems.monitoring.replan import Replanner, ReplanSettings
from problems.monitoring.scenario import Scenario
from problems.monitoring.simulate import (
    MonitoringModel,
    ReturnMode,
    SimulationReport,
    format_simulation,
    simulate_plan,
)
from problems.monitoring.ugv_forecast import forecast
from problems.monitoring.ugv_replan import UgvReplanSettings
from tests.problems.monitoring.test_check import SCENARIO, build_plan, to_toml

LOW = MonitoringModel(low=0.2, high=0.3, noise=0.2)  # far below break-even: nobody runs out before t_e
STOP = Disturbance(stops=((400.0, 300.0),))  # 600 m behind at 700 s; catching up at 2 m/s net: 200 m at t_r


@pytest.fixture(scope="module")
def law(scenario: Scenario) -> RecoveryLaw:
    return recovery_law(scenario.uav)


@pytest.fixture(scope="module")
def plan(scenario: Scenario, law: RecoveryLaw) -> dict:
    return optimized_plan(scenario, law)


def optimized_plan(scenario: Scenario, law: RecoveryLaw) -> dict:
    """test_check's plan with each recovery optimized (28) as the planner does (departure t~_e ~ 750 s)."""
    plan = build_plan(law, scenario)
    planner = recovery_planner(scenario, law)
    for s, gamma in zip(plan["sorties"], plan["windows"][0]["gamma"], strict=True):
        p_m, p_r = np.array(s["recovery"]["x"][0][:2]), np.array(s["recovery"]["x"][-1][:2])
        rec = planner.plan(p_m, p_r, s["t_r"], gamma)
        assert rec.optimized
        tr = rec.trajectory
        s["t_e"] = float(rec.t_e)
        s["recovery"] = {"t": tr.t.tolist(), "x": tr.X.tolist(), "u": tr.U.tolist(), "energy": float(rec.energy)}
    return plan


@pytest.fixture(scope="module")
def stopped(scenario: Scenario, plan: dict) -> tuple[SimulationReport, SimulationReport]:
    fixed = simulate_plan(scenario, plan, runs=1, seed=0, model=LOW, disturbance=STOP)
    replanned = simulate_plan(scenario, plan, runs=1, seed=0, model=LOW, disturbance=STOP, replan=ReplanSettings())
    return fixed, replanned


def _key(report: SimulationReport) -> list[tuple]:
    return [(o.run, o.target, o.mode, o.t_depart, o.energy_total, o.V_c, o.failures) for o in report.outcomes]


# --------------------------------------------------------------------------------------------------- no disturbance


def test_without_disturbance_replan_changes_nothing(scenario: Scenario, plan: dict) -> None:
    for model in (LOW, MonitoringModel()):  # everybody to t_e; and early returns on energy
        without = simulate_plan(scenario, plan, runs=3, seed=2, model=model)
        with_replan = simulate_plan(scenario, plan, runs=3, seed=2, model=model, replan=ReplanSettings())
        assert _key(with_replan) == _key(without)
        assert with_replan.replans == [] and with_replan.lost() == without.lost() == 0
        assert "nothing re-planned" in format_simulation(with_replan)
        # The UGV side (re-planning the rest of the UGV plan), alone and with the UAV side.
        for replan in (None, ReplanSettings()):
            with_ugv = simulate_plan(scenario, plan, runs=3, seed=2, model=model, replan=replan,
                                     ugv_replan=UgvReplanSettings())
            assert _key(with_ugv) == _key(without)
            assert with_ugv.ugv_replans == [] and with_ugv.replans == []
            assert "nothing re-planned" in format_simulation(with_ugv)


def test_an_undisturbed_ugv_triggers_no_replan(scenario: Scenario, plan: dict) -> None:
    """A zero-strength disturbance: the controller drives the bicycle on its plan, the forecast stays on the
    plan's rendezvous point, and the monitoring ends where it does without re-planning."""
    without = simulate_plan(scenario, plan, runs=2, seed=1, disturbance=Disturbance())
    with_replan = simulate_plan(scenario, plan, runs=2, seed=1, disturbance=Disturbance(), replan=ReplanSettings())
    assert with_replan.replans == []
    assert with_replan.lost() == without.lost() == 0
    assert with_replan.early_returns == without.early_returns > 0
    for a, b in zip(with_replan.outcomes, without.outcomes, strict=True):
        assert a.t_depart == pytest.approx(b.t_depart, abs=1e-9)
        if not b.early:  # the same leg from t_e (an early return hovers to t_e instead of flying the law (27) at once)
            assert a.energy_total == pytest.approx(b.energy_total, abs=0.1)


# --------------------------------------------------------------------------------------------------- the forecast


def test_forecast_of_an_undisturbed_and_of_a_stopped_ugv(plan: dict, scenario: Scenario) -> None:
    u = plan["ugv"]
    flight = UgvFlight(np.array(u["t"]), np.array(u["x"]), np.array(u["u"]), scenario.ugv_wheelbase)
    path = PlannedPath.of(flight, scenario, 0.2)
    t_r = 900.0
    p_plan = flight.state_before(t_r)[:2]
    (calm,) = drive(path, Disturbance(), [np.random.default_rng(0)])
    (late,) = drive(path, STOP, [np.random.default_rng(0)])
    times = np.array([450.0, 600.0, 750.0, 850.0])
    assert np.abs(forecast(path, calm, times, np.full(4, t_r)) - p_plan).max() < 0.05
    where = forecast(path, late, times, np.full(4, t_r))
    # Stopped at 450 s and 600 s: it would catch up by t_r if it drove on at once.
    assert np.abs(where[:2] - p_plan).max() < 0.05
    # Driving again (from 700 s) at v_max: the forecast is where it really is at t_r, 200 m behind its plan.
    actual = late.state(t_r)[:2]
    assert p_plan[0] - actual[0] == pytest.approx(200.0, abs=10.0)
    assert np.abs(where[2:] - actual).max() < 0.5


# --------------------------------------------------------------------------------------------------- a stop


def _fly_closed_form(t: np.ndarray, x0: np.ndarray, U: np.ndarray, c1: float, c2: float) -> tuple[np.ndarray, float]:
    """The double integrator (3) under the first-order-hold input ``U`` on ``t`` in closed form from ``x0``,
    and its energy (5) by 5-point Gauss-Legendre per interval (exact: the rate is a quartic in time)."""
    nodes, weights = np.polynomial.legendre.leggauss(5)
    p, v = np.array(x0[:2], float), np.array(x0[2:], float)
    energy = 0.0
    for k in range(t.size - 1):
        h = float(t[k + 1] - t[k])
        u0, u1 = U[k], U[k + 1]
        tau = (nodes + 1.0) * h / 2
        a = u0[None, :] + (u1 - u0)[None, :] * (tau / h)[:, None]
        vel = v[None, :] + u0[None, :] * tau[:, None] + (u1 - u0)[None, :] * (tau**2 / (2 * h))[:, None]
        energy += float(np.sum(weights * (c2 * np.sum(vel**2, 1) + c1 * np.sum(a**2, 1)))) * h / 2
        p = p + v * h + h * h * (u0 / 3 + u1 / 6)
        v = v + h * (u0 + u1) / 2
    return np.concatenate([p, v]), energy


def test_a_stop_the_fixed_plan_loses_and_the_replanned_run_saves(
    stopped: tuple[SimulationReport, SimulationReport], scenario: Scenario, law: RecoveryLaw
) -> None:
    fixed, replanned = stopped
    uav = scenario.uav
    assert fixed.lost() == 2 and fixed.replans == []
    assert replanned.lost() == 0 and replanned.ok, format_simulation(replanned)
    lam = float(np.linalg.eigvalsh(law.P_c).min())
    for o in replanned.outcomes:
        assert o.mode is ReturnMode.REPLANNED and o.replans >= 1 and o.replanned is not None
        leg = o.replanned
        # The UGV really is ~200 m behind the plan's rendezvous point (x = 1800 m) at t_r ...
        assert 1800.0 - o.p_g[0] == pytest.approx(200.0, abs=10.0)
        # ... and the adopted recovery, integrated on its own, ends there within epsilon (1 m slack) ...
        x_end, energy = _fly_closed_form(leg.t, leg.X[0], leg.U, uav.c1, uav.c2)
        assert leg.t[-1] == pytest.approx(o.t_r)
        assert np.linalg.norm(x_end[:2] - leg.X[-1, :2]) < 0.01  # the solution's states are its inputs' flight
        dx = x_end - np.concatenate([o.p_g, [0.0, 0.0]])
        best = max(float(np.linalg.norm(dx[:2])) - 1.0, 0.0)  # V_c >= lambda_min |dp|^2: a bound from below
        assert lam * best**2 <= uav.epsilon
        assert float(dx @ law.P_c @ dx) <= uav.epsilon * 1.05  # and V_c itself at the UGV (5 % over: the slack)
        # ... with the energy the simulation flew (its PD tracking of the leg) ...
        assert o.energy_return == pytest.approx(energy, abs=1.0)
        # ... and the whole sortie within E_max (launch + station keeping + monitoring + this return).
        assert o.energy_launch + o.energy_station + o.energy_monitoring + energy <= uav.energy_max
        assert o.energy_total <= uav.energy_max + 1.0
        # The simulation's own end state agrees with the independent flight.
        assert np.linalg.norm(o.x_r[:2] - x_end[:2]) < 0.05
        assert max(np.linalg.norm(leg.X[:, 2:], axis=1)) <= uav.v_max
        assert max(np.linalg.norm(leg.U, axis=1)) <= uav.a_max


def test_replans_are_logged_and_use_one_compiled_solver(
    stopped: tuple[SimulationReport, SimulationReport], scenario: Scenario
) -> None:
    _fixed, replanned = stopped
    records = replanned.replans
    assert records and all(r.run == 0 and r.solve_s > 0 and r.iterations > 0 for r in records)
    assert {r.reason for r in records} <= {"period", "energy", "departure"}
    assert all(r.adopted and not r.fallback and math.isfinite(r.energy) and r.T <= 900.0 - r.t for r in records)
    # Triggered only once the stop shows at t_r (from ~650 s), never before.
    assert min(r.t for r in records) >= 640.0
    assert Replanner.of(scenario) is Replanner.of(scenario)
    text = format_simulation(replanned)
    assert "Re-plans:" in text and "solve time median" in text


@pytest.mark.slow
def test_a_replan_not_in_time_is_not_adopted(scenario: Scenario, plan: dict) -> None:
    """A deadline no solve meets: every attempt is ``late``, nothing is adopted, the UAV keeps its current
    recovery (the law (27) needs T_rec = 368 s, no longer left at 650 s) and corrects it in flight."""
    report = simulate_plan(scenario, plan, runs=1, seed=0, model=LOW, disturbance=STOP,
                           replan=ReplanSettings(deadline=1e-9))
    assert report.replans and all(r.status.startswith("late") and not r.adopted and not r.fallback
                                  for r in report.replans)
    assert all(o.mode is ReturnMode.PLANNED_LEG and o.replanned is None for o in report.outcomes)


def test_settings_and_the_command_line(tmp_path, plan: dict, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match=r"ReplanSettings\.reserve"):
        ReplanSettings(reserve=-1.0)
    with pytest.raises(ValueError, match=r"ReplanSettings\.period"):
        ReplanSettings(period=0.0)
    import json

    scenario_file, plan_file = tmp_path / "s.toml", tmp_path / "plan.json"
    scenario_file.write_text(to_toml(SCENARIO))
    plan_file.write_text(json.dumps(plan))
    assert main(["simulate", str(scenario_file), str(plan_file), "--runs", "1", "--replan-period", "-3"]) == 2
    err = capsys.readouterr().err
    assert "--replan-period" in err and err.count("\n") == 1
    assert main(["simulate", str(scenario_file), str(plan_file), "--runs", "1", "--replan"]) == 0
    assert "nothing re-planned" in capsys.readouterr().out


# --------------------------------------------------------------------------------------------------- the law's fallback


HIGH = MonitoringModel(low=3.0, high=4.0, noise=0.2)  # 3-4x break-even: the UAVs stop monitoring on energy early
DRIFT = Disturbance(heading_drift=5e-3, speed_noise=0.05)  # the UGV drifts ~0.4 m off its path by t_r


def _law_closed_form(law: RecoveryLaw, x0: np.ndarray, goal: np.ndarray, T: float, c1: float,
                     c2: float) -> tuple[np.ndarray, float]:
    """The linear law (27), ``u = K (x - (goal, 0))``, flown for ``T`` from ``x0`` in closed form:
    ``z(T) = expm(A_cl T) z0`` with ``z = x - (goal, 0)``, and its energy (5), ``int z^T Q z dt`` with ``Q =
    c2 C_v^T C_v + c1 K^T K``, from the Lyapunov equation ``A_cl^T W + W A_cl = -Q``: ``z0^T (W - Phi^T W Phi)
    z0``, ``Phi = expm(A_cl T)``."""
    from scipy.linalg import expm, solve_continuous_lyapunov

    A_cl = np.zeros((4, 4))
    A_cl[:2, 2:] = np.eye(2)
    A_cl[2:, :] = law.K
    z0 = np.asarray(x0, float) - np.concatenate([goal, [0.0, 0.0]])
    C_v = np.hstack([np.zeros((2, 2)), np.eye(2)])
    Q = c2 * C_v.T @ C_v + c1 * law.K.T @ law.K
    W = solve_continuous_lyapunov(A_cl.T, -Q)
    Phi = expm(A_cl * T)
    return Phi @ z0 + np.concatenate([goal, [0.0, 0.0]]), float(z0 @ (W - Phi.T @ W @ Phi) @ z0)


def test_a_replan_not_adopted_falls_back_to_the_law_when_T_rec_is_left(scenario: Scenario, plan: dict,
                                                                         law: RecoveryLaw) -> None:
    """No re-solve is in time (a deadline of 1 ns): with T_rec left before t_r the UAV flies the linear law (27)
    toward the forecast; with less, it keeps its current recovery. The law's flight is checked in closed form
    (matrix exponential, the energy from a Lyapunov equation), not by the simulation's integration."""
    uav = scenario.uav
    report = simulate_plan(scenario, plan, runs=1, seed=0, model=HIGH, disturbance=DRIFT,
                           replan=ReplanSettings(deadline=1e-9))
    records = report.replans
    assert records and all(r.status.startswith("late") and not r.adopted for r in records)
    by_sortie = {o.sortie: o for o in report.outcomes}
    fell_back = [r for r in records if r.fallback]
    assert fell_back, [(r.t, r.reason, r.status) for r in records]
    for r in records:  # the law is taken exactly when T_rec is left (and the battery has its V_e)
        assert r.fallback == (900.0 - r.t >= uav.T_rec * (1 - 1e-9)), r
    for r in fell_back:
        o = by_sortie[r.sortie]
        last = [x for x in records if x.sortie == r.sortie and x.fallback][-1]
        assert o.mode is ReturnMode.REPLANNED_LAW and o.replanned is None
        assert o.t_leave == pytest.approx(o.t_r - uav.T_rec, abs=1e-6)  # it leaves at t_r - T_rec (17)
        # The UAV on station at rest at its departure, the law toward the forecast it fell back on.
        x0 = np.concatenate([plan["sorties"][o.sortie]["recovery"]["x"][0][:2], [0.0, 0.0]])
        x_end, energy = _law_closed_form(law, x0, np.array(last.goal), uav.T_rec, uav.c1, uav.c2)
        dx = x_end - np.concatenate([last.goal, [0.0, 0.0]])
        assert float(dx @ law.P_c @ dx) <= uav.epsilon * (1 + 1e-6)  # (17): converged within T_rec
        assert np.linalg.norm(np.array(last.goal) - o.p_g) < 1.0  # the forecast: the UGV's actual position within 1 m
        # The simulation flew that law (the forecast stayed within the 0.25 m deadband: no correction in flight).
        assert np.linalg.norm(o.x_r - x_end) < 1e-6
        assert o.energy_return == pytest.approx(energy, abs=1e-3)
        assert o.energy_launch + o.energy_station + o.energy_monitoring + energy <= uav.energy_max
        assert not o.lost, o.failures
    assert any(not r.fallback for r in records)  # and a later one, with less than T_rec left, kept its recovery
    kept = {r.sortie for r in records if not r.fallback} - {r.sortie for r in fell_back}
    assert all(by_sortie[i].mode is ReturnMode.HOVER for i in kept)


# --------------------------------------------------------------------------------------------------- giving up


def test_a_sortie_already_over_E_max_is_given_up_once(scenario: Scenario, plan: dict) -> None:
    """A stop from 100 s to 620 s: the UGV is ~400 m behind its plan when the UAVs launch (300 s, 350 s), so
    each launch alone spends more than E_max. No recovery can then end within E_max (every one spends E >= 0):
    at its first triggered decision the sortie is logged once as given up, with the energy, and never
    re-planned again; the rendezvous is lost on energy exactly as with the fixed plan."""
    late = Disturbance(stops=((100.0, 520.0),))
    fixed = simulate_plan(scenario, plan, runs=1, seed=0, model=LOW, disturbance=late)
    report = simulate_plan(scenario, plan, runs=1, seed=0, model=LOW, disturbance=late, replan=ReplanSettings())
    E_max = scenario.uav.energy_max
    assert all(o.energy_launch > E_max for o in report.outcomes)
    for o in report.outcomes:
        mine = [r for r in report.replans if r.sortie == o.sortie]
        assert len(mine) == 1 and mine[0].given_up and not mine[0].adopted and mine[0].solve_s == 0.0, mine
        assert f"> E_max = {E_max:g}" in mine[0].status and mine[0].iterations == 0
        assert o.replans == 0 and o.replanned is None
    assert report.lost() == fixed.lost() == 2
    assert {f.item for f in report.failures if f.item in ("recovery", "energy")} == {"energy"}
    text = format_simulation(report)
    assert "2 sorties given up, already over E_max" in text and "Re-plans: none" in text
