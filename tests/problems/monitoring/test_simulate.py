"""The execution simulation (problems/monitoring/simulate.py, Algorithm 1 steps 5-14)
on the small closed-form plan of test_check.py: a UGV driving straight past two
targets, cubic launches and recoveries (recoveries from t_e = t_r - T_rec, so
any early departure leaves the linear law (27) its full T_rec).

A low monitoring power keeps every UAV to t_e; a high one sends every UAV back
early on energy with the law, and the paper's guarantee holds (V_c <= epsilon at
t_r, energy <= E_max, envelope); plans that break the guarantee's premises
(gamma below what the return needs, the UGV leaving the rendezvous set) fail,
and the failures are counted; the same seed gives the same report."""

from __future__ import annotations

import copy
import dataclasses
import json
import re

import numpy as np
import pytest

from problems.monitoring.reachable import RecoveryLaw, recovery_law
from problems.monitoring.scenario import Scenario
from problems.monitoring.simulate import (
    FIGURE,
    EarlyReturn,
    Execution,
    MonitoringModel,
    ReturnMode,
    SimulationInputError,
    SimulationReport,
    energy_figure,
    format_simulation,
    main_simulate,
    simulate_plan,
)
from tests.problems.monitoring.test_check import K1, K2, SCENARIO, N, to_toml, ugv_nodes

LOW = MonitoringModel(low=0.2, high=0.3, noise=0.2)  # far below break-even: nobody runs out before t_e
HIGH = MonitoringModel(low=3.0, high=4.0, noise=0.2)  # 3-4x break-even: everybody leaves early on energy


@pytest.fixture(scope="module")
def law(scenario: Scenario) -> RecoveryLaw:
    return recovery_law(scenario.uav)


@pytest.fixture(scope="module")
def high(scenario: Scenario, plan: dict) -> SimulationReport:
    return simulate_plan(scenario, plan, runs=6, seed=3, model=HIGH)


def _key(report: SimulationReport) -> list[tuple]:
    return [(o.run, o.target, o.mode, o.t_depart, o.energy_total, o.V_c) for o in report.outcomes]


# --------------------------------------------------------------------------------------------------- the guarantee


def test_low_power_every_uav_stays_to_t_e_and_is_recovered(scenario: Scenario, plan: dict) -> None:
    report = simulate_plan(scenario, plan, runs=5, seed=1, model=LOW)
    assert report.ok, format_simulation(report)
    assert len(report.outcomes) == 5 * 2 and report.early_returns == 0
    for o in report.outcomes:
        assert o.mode is ReturnMode.PLANNED_LEG
        assert o.t_depart == o.t_e and o.monitoring == pytest.approx(o.planned_monitoring)
        assert o.V_c <= scenario.uav.epsilon
        assert o.energy_total < scenario.uav.energy_max - o.gamma  # the draw never got near the threshold
        assert o.arrival is not None and o.arrival <= o.t_r
    for s in report.targets():
        assert s.early == 0 and s.min == pytest.approx(s.planned) and s.mean == pytest.approx(s.planned)


def test_high_power_uavs_return_early_on_energy_within_the_guarantee(
    high: SimulationReport, scenario: Scenario, law: RecoveryLaw
) -> None:
    assert high.ok, format_simulation(high)
    uav = scenario.uav
    assert high.early_returns == len(high.outcomes) == 6 * 2
    for o in high.outcomes:
        assert o.mode is ReturnMode.LINEAR_LAW  # t_d < t_e = t_r - T_rec: the law has its full T_rec
        assert o.t_b <= o.t_depart < o.t_e and o.monitoring < o.planned_monitoring
        # Left at E_max - gamma (step 9), the law (27) spent at most gamma (13): at most E_max in all.
        at_departure = o.energy_launch + o.energy_station + o.energy_monitoring
        assert at_departure == pytest.approx(uav.energy_max - o.gamma, abs=1e-6)
        assert 0 < o.energy_return <= o.gamma
        assert o.energy_total <= uav.energy_max
        assert o.V_c <= uav.epsilon  # recovered at t_r ...
        assert o.arrival is not None and o.arrival <= o.t_depart + law.T_rec + 1.0  # ... within T_rec (17)
        assert o.speed_max <= uav.v_max and o.accel_max <= uav.a_max
    for s in high.targets():
        assert s.early == s.runs == 6
        assert s.min <= s.mean < s.planned


@pytest.mark.parametrize("policy", [EarlyReturn.HOVER, EarlyReturn.PLANNED_LEG])
def test_other_early_return_policies_are_recovered_too(scenario: Scenario, plan: dict, policy: EarlyReturn) -> None:
    report = simulate_plan(scenario, plan, runs=2, seed=3, model=HIGH, execution=Execution(early_return=policy))
    assert report.ok, format_simulation(report)
    want = ReturnMode.HOVER if policy is EarlyReturn.HOVER else ReturnMode.PLANNED_LEG_EARLY
    assert all(o.mode is want for o in report.outcomes)
    # The monitoring ends on energy whatever the policy: the same departures as with the law.
    law = simulate_plan(scenario, plan, runs=2, seed=3, model=HIGH)
    assert [o.t_depart for o in report.outcomes] == pytest.approx([o.t_depart for o in law.outcomes])


def test_default_model_gives_both_outcomes(scenario: Scenario, plan: dict) -> None:
    report = simulate_plan(scenario, plan, runs=12, seed=0)
    assert report.ok, format_simulation(report)
    for s in report.targets():
        assert 0 < s.early < s.runs, "some runs must exhaust the margin before t_e and some not"
        assert s.min < s.planned and s.max == pytest.approx(s.planned)


# --------------------------------------------------------------------------------------------------- broken plans


def test_gamma_far_below_the_return_need_fails_on_energy(scenario: Scenario, plan: dict) -> None:
    broken = copy.deepcopy(plan)
    broken["windows"][0]["gamma"] = [0.1 * g for g in plan["windows"][0]["gamma"]]
    report = simulate_plan(scenario, broken, runs=4, seed=3, model=HIGH)
    assert not report.ok
    counts = report.counts()
    assert counts["energy"] == 4 * 2  # every sortie of every run: left at E_max - gamma, the return needs more
    assert report.failed_runs == 4
    for o in report.outcomes:
        assert o.energy_total > scenario.uav.energy_max
        assert o.energy_return > o.gamma
    assert all(f.item == "energy" for f in report.failures)
    text = format_simulation(report)
    assert text.splitlines()[-1].startswith("FAILED: 8 failures (launch 0, recovery 0, energy 8, envelope 0) in 4 of 4")
    assert re.search(r"\[energy\] run 0, target 0 \(UAV 0\): spent \d+\.\d > E_max = 18000", text)
    # A low draw stays to t_e: the planned leg fits E_max whatever the windows claim.
    assert simulate_plan(scenario, broken, runs=2, seed=3, model=LOW).ok


def test_ugv_leaving_the_rendezvous_set_fails(scenario: Scenario, plan: dict) -> None:
    # From node K1 on the UGV speeds up: at t_r it is 3.2 km further on, far outside R_K of both targets.
    U = np.zeros((N + 1, 2))
    U[K1:, 0] = 0.1
    X = ugv_nodes(U)
    broken = copy.deepcopy(plan)
    broken["ugv"]["x"], broken["ugv"]["u"] = X.tolist(), U.tolist()  # (the final state no longer matters)
    assert X[K2, 0] - np.array(plan["ugv"]["x"])[K2, 0] > 3000.0
    early = simulate_plan(scenario, broken, runs=3, seed=3, model=HIGH)
    counts = early.counts()
    # The law toward a point outside R_c leaves the envelope and overspends gamma, but it still converges.
    assert counts["envelope"] >= 3 * 2 and counts["energy"] == 3 * 2 and early.failed_runs == 3
    assert all(o.mode is ReturnMode.LINEAR_LAW for o in early.outcomes)
    # Staying to t_e, the planned legs end where the UGV was meant to be, far from where it is.
    late = simulate_plan(scenario, broken, runs=2, seed=3, model=LOW)
    assert late.counts()["recovery"] == 2 * 2
    assert all(o.V_c > 1e3 * scenario.uav.epsilon for o in late.outcomes)


# --------------------------------------------------------------------------------------------------- non-finite numbers


def test_a_nan_rendezvous_point_fails_the_recovery_check(scenario: Scenario, plan: dict,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """Review P8: the UGV's integration gives NaN at t_r (as a diverging one
    would), so V_c at t_r is NaN. Every sortie's recovery check must fail;
    written ``vc > epsilon`` it passed (a NaN compares False)."""
    import problems.monitoring.simulate as simulate

    class NanAtRendezvous(simulate.UgvFlight):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            interval = self.solutions[K2 - 1]  # the one ending at t_r = t[K2]
            real = interval.sol
            interval.sol = lambda t: np.full(4, np.nan) if t == self.t[K2] else real(t)

    monkeypatch.setattr(simulate, "UgvFlight", NanAtRendezvous)
    report = simulate_plan(scenario, plan, runs=2, seed=1, model=LOW)  # everybody flies the planned leg at t_e
    assert report.counts() == {"launch": 0, "recovery": 2 * 2, "energy": 0, "envelope": 0}, format_simulation(report)
    assert all(np.isnan(o.V_c) and o.arrival is None for o in report.outcomes)
    assert all("nan" in f.message for f in report.failures)


def test_the_per_target_summary_keeps_a_nan(high: SimulationReport) -> None:
    """The worst V_c and the least energy margin over runs: Python's max and
    min drop a NaN that is not the first item."""
    first, second, third = [o for o in high.outcomes if o.sortie == 0][:3]
    spoiled = dataclasses.replace(second, V_c=float("nan"), energy_return=float("nan"))
    (summary,) = dataclasses.replace(high, outcomes=[first, spoiled, third]).targets()
    assert np.isnan(summary.worst_vc) and np.isnan(summary.min_energy_margin)
    (clean,) = dataclasses.replace(high, outcomes=[first, second, third]).targets()
    assert clean.worst_vc == max(first.V_c, second.V_c, third.V_c)


# --------------------------------------------------------------------------------------------------- determinism


def test_same_seed_same_report_and_runs_do_not_depend_on_their_number(
    scenario: Scenario, plan: dict, high: SimulationReport
) -> None:
    again = simulate_plan(scenario, plan, runs=6, seed=3, model=HIGH)
    assert _key(again) == _key(high)
    other = simulate_plan(scenario, plan, runs=6, seed=4, model=HIGH)
    assert [o.t_depart for o in other.outcomes] != [o.t_depart for o in high.outcomes]
    fewer = simulate_plan(scenario, plan, runs=2, seed=3, model=HIGH)
    assert _key(fewer) == _key(high)[: 2 * 2]


def test_bad_arguments_and_unexecutable_plans(scenario: Scenario, plan: dict) -> None:
    for runs in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="runs must be an integer >= 1"):
            simulate_plan(scenario, plan, runs=runs, seed=0)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        simulate_plan(scenario, plan, runs=1, seed=-1)
    with pytest.raises(ValueError, match=r"high = 0\.1 must be >= low = 0\.5"):
        MonitoringModel(low=0.5, high=0.1)
    with pytest.raises(ValueError, match="tracking_bandwidth"):
        Execution(tracking_bandwidth=0.0)
    bad = copy.deepcopy(plan)
    del bad["sorties"][1]["recovery"]
    with pytest.raises(SimulationInputError, match=r"sorties\[1\]\.recovery: required key is missing"):
        simulate_plan(scenario, bad, runs=1, seed=0)
    bad = copy.deepcopy(plan)
    bad["sorties"][0]["t_e"] = bad["sorties"][0]["t_b"] - 10.0
    with pytest.raises(SimulationInputError, match=r"sorties\[0\]: cannot be executed"):
        simulate_plan(scenario, bad, runs=1, seed=0)


# --------------------------------------------------------------------------------------------------- figure and entry


def test_energy_figure_is_written_atomically(tmp_path, high: SimulationReport) -> None:
    path = energy_figure(high, tmp_path / "energy.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["energy.png"]
    with pytest.raises(ValueError, match="no energy traces"):
        energy_figure(high, tmp_path / "none.png", run=5)


def test_main_simulate_exit_status(tmp_path, plan: dict, capsys: pytest.CaptureFixture[str]) -> None:
    scenario_path = tmp_path / "scenario.toml"
    scenario_path.write_text(to_toml(SCENARIO))
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    good.write_text(json.dumps(plan))
    broken = copy.deepcopy(plan)
    broken["windows"][0]["gamma"] = [10.0, 10.0]  # every early return overspends E_max
    bad.write_text(json.dumps(broken))
    malformed = tmp_path / "malformed.json"
    malformed.write_text(json.dumps({k: v for k, v in plan.items() if k != "ugv"}))
    (tmp_path / "garbage.json").write_text("{not json")

    out = tmp_path / "out"
    assert main_simulate(scenario_path, good, runs=3, seed=0, out_dir=out) == 0
    text = capsys.readouterr().out
    assert re.search(r"^OK: 0 failures .* in 0 of 3 runs", text, re.M)
    assert re.search(r"^\s+0\s+0\s+\d+", text, re.M)  # target 0's row
    assert (out / FIGURE).read_bytes()[:4] == b"\x89PNG"
    assert main_simulate(scenario_path, bad, runs=3, seed=0) == 1
    assert "FAILED" in capsys.readouterr().out
    for plan_path, scenario_file, message in (
        (tmp_path / "garbage.json", scenario_path, r"garbage\.json: not valid JSON"),
        (tmp_path / "absent.json", scenario_path, r"absent\.json: no such plan file"),
        (malformed, scenario_path, r"malformed\.json: ugv: required key is missing"),
        (good, tmp_path / "absent.toml", r"absent\.toml: no such scenario file"),
    ):
        assert main_simulate(scenario_file, plan_path, runs=1, seed=0) == 2
        captured = capsys.readouterr()
        assert re.search(message, captured.err), captured.err
        assert len(captured.err.strip().splitlines()) == 1 and captured.out == ""
    assert main_simulate(scenario_path, good, runs=0, seed=0) == 2
    assert "runs must be" in capsys.readouterr().err
