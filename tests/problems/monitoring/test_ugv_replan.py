"""Online re-planning of the rest of the UGV plan (problems/monitoring/ugv_replan.py, ugv_online.py and
simulate.py's ``ugv_replan``), on the small closed-form plan of test_check.py (a UGV driving straight past two
targets, window nodes 7..9, rendezvous at t_r = 900 s) with its recoveries optimized (28), here with the
UGV's top speed that of the plan (2 m/s), so that a UGV held up stays late: its controller cannot catch up.

A forced stop from 50 s to 300 s leaves the UGV 500 m (250 s) behind its plan at the first launch (300 s):
the fixed plan launches both UAVs from there and loses both rendezvous (each launch, tracked from 500 m off,
spends more than E_max); the UGV re-plan (the launches held while the UGV is stopped and late, then the
rest of (26) from where it is, the window moved later with its promised budgets, the sorties re-planned on
the new track) saves both. The adopted UGV plan
is checked here by an integration of its own (classical Runge-Kutta on a fine grid, not the checker's
SciPy), and the saved recoveries by the closed-form flight of test_replan.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import problems.monitoring.ugv_replan as ugv_replan_module
from problems.monitoring.check import bicycle_rhs
from problems.monitoring.disturbance import Disturbance
from problems.monitoring.reachable import RecoveryLaw, recovery_law
from problems.monitoring.scenario import Scenario
from problems.monitoring.simulate import SimulationReport, format_simulation, simulate_plan
from problems.monitoring.ugv_replan import UgvReplanSettings, UgvSchedule, check_rest, rest_problem
from tests.problems.monitoring.test_replan import LOW, _fly_closed_form, optimized_plan

STOP = Disturbance(stops=((50.0, 250.0),))  # 500 m behind from 300 s on; the plan already drives at v_max
#: No wall-time deadline (a timed test would depend on the machine's load); the simulated latency is the default's.
UNTIMED = UgvReplanSettings(deadline=1e9)


@pytest.fixture(scope="module")
def slow(scenario: Scenario) -> Scenario:
    return dataclasses.replace(scenario, ugv_v_max=2.0)


@pytest.fixture(scope="module")
def law(slow: Scenario) -> RecoveryLaw:
    return recovery_law(slow.uav)


@pytest.fixture(scope="module")
def plan(slow: Scenario, law: RecoveryLaw) -> dict:
    return optimized_plan(slow, law)


@pytest.fixture(scope="module")
def stopped(slow: Scenario, plan: dict) -> tuple[SimulationReport, SimulationReport]:
    fixed = simulate_plan(slow, plan, runs=1, seed=0, model=LOW, disturbance=STOP)
    replanned = simulate_plan(slow, plan, runs=1, seed=0, model=LOW, disturbance=STOP, ugv_replan=UNTIMED)
    return fixed, replanned


def _bicycle_exact(x0: np.ndarray, u0: np.ndarray, u1: np.ndarray, h: float, wheelbase: float) -> np.ndarray:
    """(18) over one interval of length ``h`` from ``x0`` under the first-order hold ``u0 -> u1``: SciPy's DOP853
    on the plan checker's right-hand side, not the solver's integrator."""

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return bicycle_rhs(x, u0 + (u1 - u0) * t / h, wheelbase)

    return solve_ivp(f, (0.0, h), np.asarray(x0, float), method="DOP853", rtol=1e-11, atol=1e-9).y[:, -1]


def test_a_stop_the_fixed_plan_loses_and_the_ugv_replan_saves(
    stopped: tuple[SimulationReport, SimulationReport], slow: Scenario, law: RecoveryLaw, plan: dict
) -> None:
    fixed, replanned = stopped
    uav = slow.uav
    assert fixed.lost() == 2 and fixed.ugv_replans == []
    assert replanned.lost() == 0 and replanned.ok, format_simulation(replanned)
    adopted = [r for r in replanned.ugv_replans if r.adopted]
    assert adopted and adopted[0].reason == "launch" and adopted[0].t >= 300.0
    assert adopted[0].lateness == pytest.approx(250.0, abs=10.0)
    lam = float(np.linalg.eigvalsh(law.P_c).min())
    gamma = dict(zip(plan["windows"][0]["targets"], plan["windows"][0]["gamma"], strict=True))
    for o in replanned.outcomes:
        # The window moved at least the lateness later, and the UAV launched after the re-plan was adopted.
        assert o.t_r >= 900.0 + adopted[0].lateness - 10.0
        assert o.t_l >= adopted[0].t + UNTIMED.latency + UNTIMED.settle
        # The recovery flown, integrated on its own, ends within epsilon (1 m slack) of where the UGV really is.
        leg = next(s for s in replanned_sorties(replanned) if s.target == o.target).recovery
        assert leg.t[-1] == pytest.approx(o.t_r)
        x_end, energy = _fly_closed_form(leg.t, leg.X[0], leg.U, uav.c1, uav.c2)
        dx = x_end - np.concatenate([o.p_g, [0.0, 0.0]])
        best = max(float(np.linalg.norm(dx[:2])) - 1.0, 0.0)
        assert lam * best**2 <= uav.epsilon
        assert np.linalg.norm(o.x_r[:2] - x_end[:2]) < 0.5
        assert o.energy_total <= uav.energy_max + 1.0
        assert energy <= gamma[o.target] + 1e-6  # the promised budget still holds


def replanned_sorties(report: SimulationReport) -> list:
    """The sorties the traced run flew on its last adopted plan (kept by the test's own re-run of the UGV)."""
    return report.traced_sorties


def test_the_adopted_ugv_plan_holds_under_an_independent_integration(
    stopped: tuple[SimulationReport, SimulationReport], slow: Scenario, law: RecoveryLaw, plan: dict
) -> None:
    _fixed, replanned = stopped
    assert replanned.traced_tracks
    schedule = replanned.traced_tracks[-1]
    t, X, U = schedule.t, schedule.X, schedule.U
    # Its own dynamics: each interval integrated from its node reaches the next node.
    for k in range(t.size - 1):
        end = _bicycle_exact(X[k], U[k], U[k + 1], float(t[k + 1] - t[k]), slow.ugv_wheelbase)
        assert np.linalg.norm(end[:2] - X[k + 1, :2]) < 0.05, k
        assert abs(end[3] - X[k + 1, 3]) < 1e-3
    assert t[0] == pytest.approx(replanned.ugv_replans[-1].t) or any(r.t == pytest.approx(t[0])
                                                                     for r in replanned.ugv_replans if r.adopted)
    assert np.all(X[:, 3] <= slow.ugv_v_max + 1e-6) and np.all(X[:, 3] >= -1e-6)
    assert np.linalg.norm(X[-1, :2] - slow.ugv_final[:2]) < 0.01
    # The window: still nodes k1..k2 of the rest (7..9 less the start's interval), at least T_min long, and
    # every window node inside R_K(p_m, gamma_e) with the budgets promised by the plan file.
    ((k1, k2),) = schedule.windows.values()
    assert t[k2] - t[k1] >= slow.T_min - 1e-6
    Pe, Pc = law.P_e[:2, :2], law.P_c[:2, :2]
    cluster = slow.clusters[0]
    for j, p_m in zip(cluster.target_ids, cluster.targets, strict=True):
        g = plan["windows"][0]["gamma"][list(plan["windows"][0]["targets"]).index(j)]
        for k in range(k1, k2 + 1):
            d = X[k, :2] - p_m
            assert d @ Pe @ d <= g * (1 + 1e-6) and d @ Pc @ d <= 1 + 1e-6


def test_ugv_replans_are_logged(stopped: tuple[SimulationReport, SimulationReport]) -> None:
    _fixed, replanned = stopped
    records = replanned.ugv_replans
    assert records and all(r.run == 0 and r.solve_s > 0 and r.iterations > 0 and r.intervals > 0 for r in records)
    assert {r.reason for r in records} <= {"period", "late", "launch"}
    assert all(r.t >= 300.0 for r in records)  # never while stopped
    text = format_simulation(replanned)
    assert "UGV re-plans:" in text and "solve time median" in text


def test_check_rest_rejects_a_broken_rest(slow: Scenario, plan: dict, law: RecoveryLaw) -> None:
    """The checker's code on a rest of the plan: the remaining plan itself from node 2 holds; the same with a
    window node moved 300 m off, or a node's speed changed, does not."""
    u = plan["ugv"]
    t, X, U = (np.array(u[key], float) for key in ("t", "x", "u"))
    gamma = np.array(plan["windows"][0]["gamma"])
    schedule = UgvSchedule(t, X, U, {0: (7, 9)}, gamma, ())
    rp = rest_problem(slow, schedule, float(t[2]), X[2], float(t[2]))
    assert rp is not None and rp.windows == ((5, 7),) and rp.scenario.N == 10
    assert check_rest(law, rp.scenario, t[2:], X[2:], U[2:], rp.windows, gamma) == []
    off = X[2:].copy()
    off[5, 1] += 300.0
    failures = check_rest(law, rp.scenario, t[2:], off, U[2:], rp.windows, gamma)
    assert any("windows.nodes" in f for f in failures)
    fast = X[2:].copy()
    fast[3, 3] += 0.5
    assert any("ugv.dynamics" in f for f in check_rest(law, rp.scenario, t[2:], fast, U[2:], rp.windows, gamma))


def test_a_ugv_replan_that_fails_the_check_is_not_adopted(
    slow: Scenario, plan: dict, stopped: tuple[SimulationReport, SimulationReport], monkeypatch: pytest.MonkeyPatch
) -> None:
    fixed, _replanned = stopped
    monkeypatch.setattr(ugv_replan_module, "check_rest", lambda *args, **kwargs: ["[ugv.dynamics] forced"])
    # One attempt per trigger kind is enough to see that none is adopted (each is a UGV solve).
    once = dataclasses.replace(UNTIMED, retry=1e9, period=1e9)
    report = simulate_plan(slow, plan, runs=1, seed=0, model=LOW, disturbance=STOP, ugv_replan=once)
    assert report.ugv_replans and not any(r.adopted for r in report.ugv_replans)
    assert report.ugv_replans[0].status.startswith("check: [ugv.dynamics] forced")
    assert not report.traced_tracks  # the UGV kept the plan file's plan ...
    # ... and the launches held for the first re-plan were re-planned on it, from where it has the UGV: lost.
    assert report.ugv_replans[0].held
    assert report.lost() == fixed.lost() == 2
    for a, b in zip(report.outcomes, fixed.outcomes, strict=True):
        assert a.t_r == b.t_r and a.t_l > b.t_l


def test_without_disturbance_ugv_replan_changes_nothing(slow: Scenario, plan: dict) -> None:
    without = simulate_plan(slow, plan, runs=2, seed=1, model=LOW)
    with_replan = simulate_plan(slow, plan, runs=2, seed=1, model=LOW, ugv_replan=UgvReplanSettings())
    key = [(o.run, o.target, o.mode, o.t_depart, o.energy_total, o.V_c, o.failures) for o in without.outcomes]
    assert [(o.run, o.target, o.mode, o.t_depart, o.energy_total, o.V_c, o.failures)
            for o in with_replan.outcomes] == key
    assert with_replan.ugv_replans == [] and "nothing re-planned" in format_simulation(with_replan)


@pytest.mark.slow
def test_an_undisturbed_ugv_is_not_replanned(slow: Scenario, plan: dict) -> None:
    """A zero-strength disturbance: the controller keeps the UGV on its plan, no fixed decision time finds it
    late, and the sorties are those of the plan."""
    calm = simulate_plan(slow, plan, runs=2, seed=1, model=LOW, disturbance=Disturbance())
    calm_replan = simulate_plan(slow, plan, runs=2, seed=1, model=LOW, disturbance=Disturbance(),
                                ugv_replan=UgvReplanSettings())
    assert calm_replan.ugv_replans == [] and calm_replan.lost() == calm.lost() == 0
    for a, b in zip(calm_replan.outcomes, calm.outcomes, strict=True):
        assert (a.t_l, a.t_r) == (b.t_l, b.t_r)
        assert a.t_depart == pytest.approx(b.t_depart, abs=1e-6)
        assert a.energy_total == pytest.approx(b.energy_total, abs=1e-3)


def test_settings_and_the_command_line(tmp_path, plan: dict, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from problems.monitoring.cli import main
    from tests.problems.monitoring.test_check import SCENARIO, to_toml

    for key in ("period", "lateness", "deadline", "settle"):
        with pytest.raises(ValueError, match=rf"UgvReplanSettings\.{key}"):
            UgvReplanSettings(**{key: 0.0})
    scenario_file, plan_file = tmp_path / "s.toml", tmp_path / "plan.json"
    scenario_file.write_text(to_toml(SCENARIO))
    plan_file.write_text(json.dumps(plan))
    args = ["simulate", str(scenario_file), str(plan_file), "--runs", "1"]
    assert main([*args, "--replan-ugv-lateness", "-3"]) == 2
    err = capsys.readouterr().err
    assert "--replan-ugv-lateness" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as exit_:
        main([*args, "--replan", "sideways"])
    assert exit_.value.code == 2 and "--replan" in capsys.readouterr().err
    for side in ("ugv", "both"):
        assert main([*args, "--replan", side]) == 0
        assert "nothing re-planned" in capsys.readouterr().out


def test_only_some_runs_are_those_of_the_whole_set(slow: Scenario, plan: dict) -> None:
    """``simulate_plan(only=...)`` (a benchmark split across processes): each run is the same as in the whole
    set."""
    from problems.monitoring.simulate import MonitoringModel

    whole = simulate_plan(slow, plan, runs=3, seed=4, model=MonitoringModel())
    part = simulate_plan(slow, plan, runs=3, seed=4, model=MonitoringModel(), only=[2])
    assert {o.run for o in part.outcomes} == {2}
    key = [(o.target, o.mode, o.t_depart, o.energy_total) for o in whole.outcomes if o.run == 2]
    assert [(o.target, o.mode, o.t_depart, o.energy_total) for o in part.outcomes] == key
