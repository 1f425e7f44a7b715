"""UGV disturbances in the execution simulation (problems/monitoring/disturbance.py and
simulate.py's disturbed runs), mostly on the small closed-form plan of test_check.py (a UGV
driving straight at 2 m/s past two targets, rendezvous at t_r = 900 s).

Without a disturbance the simulation is the one before disturbances existed (its output,
recorded from the code before this change, is compared character by character); the
controller keeps an undisturbed bicycle on its plan; a forced stop makes the UGV late by
about the stop's length and loses the rendezvous (judged from the trajectories); seeds
reproduce; bad parameters exit 2 with one message naming the option or key."""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import numpy as np
import pytest

from problems.monitoring.bicycle import UgvFlight
from problems.monitoring.cli import main
from problems.monitoring.disturbance import (
    K_E,
    Disturbance,
    DisturbanceError,
    PlannedPath,
    disturbance_from,
    drive,
)
from problems.monitoring.reachable import recovery_law
from problems.monitoring.scenario import Scenario
from problems.monitoring.simulate import format_simulation, simulate_plan
from tests.problems.monitoring.test_check import SCENARIO, to_toml

GOLDEN = Path(__file__).parent / "data" / "simulate_check_test_seed2.txt"


@pytest.fixture(scope="module")
def flight(plan: dict, scenario: Scenario) -> UgvFlight:
    u = plan["ugv"]
    return UgvFlight(np.array(u["t"]), np.array(u["x"]), np.array(u["u"]), scenario.ugv_wheelbase)


def _golden_text(report) -> str:
    lines = [format_simulation(report)]
    lines += [repr((o.run, o.target, o.t_depart, o.energy_total, o.V_c)) for o in report.outcomes]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------- default


def _assert_matches_golden(text: str) -> None:
    """The printed report character by character; the outcomes' numbers (all digits in GOLDEN) to
    rounding: the last digits of an integrated energy move with NumPy's and SciPy's versions, and a
    residual of 1e-28 J is zero either way."""
    def split(lines: list[str]) -> tuple[list[str], np.ndarray]:
        outcome = [bool(re.match(r"\(\d+, \d+, ", ln)) for ln in lines]  # repr of an outcome's tuple
        return ([ln for ln, o in zip(lines, outcome, strict=True) if not o],
                np.array([ast.literal_eval(ln) for ln, o in zip(lines, outcome, strict=True) if o]))

    report, want = split(GOLDEN.read_text().splitlines())
    printed, got = split(text.splitlines())
    assert printed == report
    assert got.shape == want.shape and want.shape[0] > 0
    np.testing.assert_array_equal(got[:, :2], want[:, :2])  # run, target
    np.testing.assert_allclose(got[:, 2:], want[:, 2:], rtol=1e-12, atol=1e-18)


def test_no_disturbance_is_the_simulation_before_disturbances(scenario: Scenario, plan: dict) -> None:
    """The text and every number of the code before this change, recorded in GOLDEN."""
    report = simulate_plan(scenario, plan, runs=4, seed=2)
    assert report.disturbance is None and report.ugv == []
    _assert_matches_golden(_golden_text(report))
    _assert_matches_golden(_golden_text(simulate_plan(scenario, plan, runs=4, seed=2, disturbance=None)))


def test_command_line_without_or_with_zero_disturbance_prints_the_same(tmp_path, plan: dict, capsys) -> None:
    scenario_path, plan_path = tmp_path / "s.toml", tmp_path / "plan.json"
    scenario_path.write_text(to_toml(SCENARIO))
    plan_path.write_text(json.dumps(plan))
    assert main(["simulate", str(scenario_path), str(plan_path), "--runs", "2", "--seed", "2"]) == 0
    plain = capsys.readouterr().out
    assert main(["simulate", str(scenario_path), str(plan_path), "--runs", "2", "--seed", "2",
                 "--ugv-stop-rate", "0", "--ugv-speed-lag", "0"]) == 0
    assert capsys.readouterr().out == plain
    assert "UGV disturbance" not in plain


# --------------------------------------------------------------------------------------------------- the controller


def test_controller_keeps_an_undisturbed_bicycle_on_the_reference_plan(planned_mission) -> None:
    """The reference plan (curves, windows, rests): driven by the controller with no disturbance the
    bicycle stays within 0.25 m and 0.1 m/s of the plan at every fifth control instant (by time, against
    the plan's own dense integration), within 0.1 m of its path, and arrives within 2 s of T_f."""
    from problems.monitoring.scenario import load_scenario
    from problems.monitoring.uav import CASE_STUDY

    _code, out, _mission = planned_mission
    data = json.loads((out / "plan.json").read_text())
    scenario = load_scenario(CASE_STUDY)
    u = data["ugv"]
    flight = UgvFlight(np.array(u["t"]), np.array(u["x"]), np.array(u["u"]), scenario.ugv_wheelbase)
    path = PlannedPath.of(flight, scenario, 0.2)
    (actual,) = drive(path, Disturbance(), [np.random.default_rng(0)])
    times = path.t0 + path.dt * np.arange(path.s.size)
    planned = np.array([flight.state_before(t) for t in times[::5]])
    got = actual.X[: path.s.size : 5]
    assert np.max(np.linalg.norm(got[:, :2] - planned[:, :2], axis=1)) < 0.25
    # Speed within 0.1 m/s (measured: 0.063 m/s at most, at low speed where the plan enters or leaves a
    # window and its speed changes fastest; the controller holds its command over 0.2 s). The plan's own
    # integration ends at -0.18 m/s, below (19a)'s 0 that the bicycle keeps.
    assert np.max(np.abs(got[:, 3] - np.clip(planned[:, 3], 0.0, scenario.ugv_v_max))) < 0.1
    assert actual.deviation < 0.1 and actual.lateness < 0.5
    assert actual.arrival is not None and abs(actual.arrival - data["T_f"]) < 2.0


def test_heading_drift_moves_the_ugv_off_its_path_and_the_controller_bounds_it(flight, scenario) -> None:
    path = PlannedPath.of(flight, scenario, 0.2)
    runs = drive(path, Disturbance(heading_drift=0.02), [np.random.default_rng(s) for s in range(3)])
    for r in runs:
        # Off the straight path (y = 0) by the bias: the rear-wheel feedback's steady state is b / K_E
        # (linearized, e'' + K_PSI e' + K_E e = b in arc length, damping 0.9: no real overshoot).
        y = np.abs(r.X[: path.s.size, 1])
        steady = abs(r.heading_bias) / K_E
        assert steady > 0.05
        assert 0.9 * steady < y.max() < 1.1 * steady + 0.05
        assert r.deviation == pytest.approx(y.max(), rel=0.05, abs=0.02)
        # Within the UGV's own bounds throughout.
        assert np.all(r.X[:, 3] >= 0.0) and np.all(r.X[:, 3] <= scenario.ugv_v_max)
        assert np.all(np.abs(np.diff(r.X[:, 3])) <= scenario.ugv_a_max * path.dt * (1 + 1e-9))


# --------------------------------------------------------------------------------------------------- a forced stop


def test_a_forced_stop_makes_the_ugv_late_and_loses_the_rendezvous(scenario: Scenario, plan: dict) -> None:
    stop = (600.0, 200.0)  # from 600 s, 200 s: 300 m behind when the window starts; v_max = 4 m/s catches up
    report = simulate_plan(scenario, plan, runs=1, seed=0, model=None,
                           disturbance=Disturbance(stops=(stop,)))
    (ugv,) = report.ugv
    assert ugv.stops == 1 and ugv.lateness == pytest.approx(stop[1], abs=3.0)
    # From the integrated trajectory: at rest during the stop, then behind its plan at t_r = 900 s.
    t_r = plan["windows"][0]["t2"]
    for o in report.outcomes:
        assert o.t_r == t_r
        x_plan = np.array(plan["ugv"]["x"])[9, 0]  # node 9 is t_r (x = 2 m/s * 900 s)
        assert x_plan - o.p_g[0] > 100.0  # the UGV is far behind where it was planned at t_r
        # The UAV: its distance from the UGV at t_r, and V_c there (>= lambda_min(P_c) |dx|^2 with the 1 m slack).
        law = recovery_law(scenario.uav)
        dx = o.x_r - np.concatenate([o.p_g, [0.0, 0.0]])
        dist = float(np.linalg.norm(dx[:2]))
        lam = float(np.linalg.eigvalsh(law.P_c).min())
        missed = lam * max(dist - 1.0, 0.0) ** 2 > scenario.uav.epsilon
        over = o.energy_total > scenario.uav.energy_max + 1.0
        assert missed or over
        assert o.lost
    assert report.lost() == len(report.outcomes) == 2
    # The same run without the stop recovers both.
    assert simulate_plan(scenario, plan, runs=1, seed=0, disturbance=Disturbance()).lost() == 0


def test_the_stop_is_in_the_trajectory(flight, scenario) -> None:
    path = PlannedPath.of(flight, scenario, 0.2)
    (r,) = drive(path, Disturbance(stops=((600.0, 200.0),)), [np.random.default_rng(0)])
    t = r.t0 + r.dt * np.arange(r.X.shape[0])
    during = (t > 605.0) & (t < 800.0)
    assert np.all(r.X[during, 3] < 1e-3)
    x = r.X[:, 0]
    assert np.ptp(x[during]) < 0.5  # it does not move while stopped
    # 400 m behind when it starts again, at v_max = 4 m/s against the plan's 2 m/s it catches up by 1000 s:
    assert np.max(path.P[: x.size, 0] - x[: path.P.shape[0]]) == pytest.approx(400.0, abs=3.0)
    assert r.arrival is not None and abs(r.arrival - path.T_f) < 1.0


# --------------------------------------------------------------------------------------------------- seeds


def test_seeds_reproduce_and_runs_do_not_depend_on_their_number(scenario: Scenario, plan: dict) -> None:
    d = Disturbance(speed_lag=1.0, speed_noise=0.1, stop_rate=1 / 300, stop_mean=30.0, heading_drift=1e-3)
    a = simulate_plan(scenario, plan, runs=3, seed=5, disturbance=d)
    b = simulate_plan(scenario, plan, runs=3, seed=5, disturbance=d)
    key = [(o.run, o.target, o.t_depart, o.energy_total, o.V_c) for o in a.outcomes]
    assert key == [(o.run, o.target, o.t_depart, o.energy_total, o.V_c) for o in b.outcomes]
    assert a.ugv == b.ugv
    fewer = simulate_plan(scenario, plan, runs=1, seed=5, disturbance=d)
    assert fewer.ugv == a.ugv[:1]
    other = simulate_plan(scenario, plan, runs=3, seed=6, disturbance=d)
    assert [u.lateness for u in other.ugv] != [u.lateness for u in a.ugv]
    # The monitoring draws are those of the undisturbed runs (the UGV draws from its own stream).
    plain = simulate_plan(scenario, plan, runs=3, seed=5)
    assert [o.power for o in plain.outcomes if not o.early] == pytest.approx(
        [o.power for o, p in zip(a.outcomes, plain.outcomes, strict=True) if not p.early], rel=1e-3)


# --------------------------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(("options", "named"), [
    (["--ugv-stop-rate", "-1"], "--ugv-stop-rate"),
    (["--ugv-speed-lag", "nan"], "--ugv-speed-lag"),
    (["--ugv-stop-mean", "0"], "--ugv-stop-mean"),
    (["--ugv-noise-period", "-5"], "--ugv-noise-period"),
    (["--ugv-heading-drift", "-0.1"], "--ugv-heading-drift"),
    (["--ugv-control-period", "5"], "--ugv-control-period"),
    (["--ugv-stop", "100"], "--ugv-stop"),
    (["--ugv-stop", "100:-3"], "--ugv-stop"),
])
def test_bad_options_exit_2_with_one_message_naming_the_option(tmp_path, plan, capsys, options, named) -> None:
    scenario_path, plan_path = tmp_path / "s.toml", tmp_path / "plan.json"
    scenario_path.write_text(to_toml(SCENARIO))
    plan_path.write_text(json.dumps(plan))
    assert main(["simulate", str(scenario_path), str(plan_path), "--runs", "1", *options]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1 and named in captured.err, captured.err


@pytest.mark.parametrize(("text", "named"), [
    ("stop_rate = -0.5\n", "stop_rate"),
    ("stop_mean = 0.0\n", "stop_mean"),
    ("speed_lagg = 1.0\n", "speed_lagg"),
    ("speed_noise = 'x'\n", "speed_noise"),
    ("stops = [[10.0]]\n", "stops"),
    ("stops = [[10.0, -1.0]]\n", "stops[0]"),
    ("stop_rate = [\n", "cannot be read"),
])
def test_bad_disturbance_file_exits_2_naming_the_file_and_key(tmp_path, plan, capsys, text, named) -> None:
    scenario_path, plan_path, file = tmp_path / "s.toml", tmp_path / "plan.json", tmp_path / "d.toml"
    scenario_path.write_text(to_toml(SCENARIO))
    plan_path.write_text(json.dumps(plan))
    file.write_text(text)
    assert main(["simulate", str(scenario_path), str(plan_path), "--runs", "1", "--disturbance", str(file)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and "d.toml" in err and named in err, err


def test_file_and_options_combine(tmp_path) -> None:
    file = tmp_path / "d.toml"
    file.write_text("speed_lag = 2.0\nstop_rate = 0.001\nstops = [[100.0, 50.0]]\n")
    d = disturbance_from({"stop_rate": 0.002, "speed_lag": None}, None, file)
    assert d == Disturbance(speed_lag=2.0, stop_rate=0.002, stops=((100.0, 50.0),))
    assert disturbance_from({"stop_rate": None}, ["5:7"], None) == Disturbance(stops=((5.0, 7.0),))
    assert disturbance_from({"stop_rate": None}, None, None) is None
    with pytest.raises(DisturbanceError, match="stop_rate"):
        Disturbance(stop_rate=-1.0)
