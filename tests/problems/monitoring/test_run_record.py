"""The run record of a simulated execution (problems/monitoring/run_record.py, ``ptr-mission-run/1``), its
report section (report.render_run) and ``simulate --out`` / ``view --run``, on the small closed-form plan of
test_check.py with optimized recoveries (test_replan.py's fixtures) and its forced stop from 400 s to 700 s:
the fixed plan loses both rendezvous, the re-planned run saves both.

The record's actual UGV is compared with the simulation's own disturbed UGV, its flown paths with the
simulation's end states, its re-plans with the report's log; bad records are refused with one message naming
the key; the outputs of ``simulate --out`` appear together or not at all."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from problems.monitoring.cli import main
from problems.monitoring.reachable import recovery_law
from problems.monitoring.replan import ReplanSettings
from problems.monitoring.report import render_run
from problems.monitoring.run_record import (
    FILENAME,
    FORMAT,
    REPORT,
    VIEWER,
    RunRecordError,
    check_run_record,
    lost_because,
    read_run_record,
    run_record,
    write_run_record,
)
from problems.monitoring.scenario import Scenario
from problems.monitoring.simulate import FIGURE, Failure, SimulationReport, simulate_plan
from tests.problems.monitoring.test_check import SCENARIO, to_toml
from tests.problems.monitoring.test_replan import LOW, STOP, optimized_plan


@pytest.fixture(scope="module")
def plan(scenario: Scenario) -> dict:
    return optimized_plan(scenario, recovery_law(scenario.uav))


@pytest.fixture(scope="module")
def runs(scenario, plan) -> tuple[SimulationReport, SimulationReport]:
    fixed = simulate_plan(scenario, plan, runs=2, seed=0, model=LOW, disturbance=STOP)
    replanned = simulate_plan(scenario, plan, runs=1, seed=0, model=LOW, disturbance=STOP, replan=ReplanSettings())
    return fixed, replanned


@pytest.fixture()
def files(tmp_path, plan):
    scenario_file, plan_file = tmp_path / "s.toml", tmp_path / "plan.json"
    scenario_file.write_text(to_toml(SCENARIO))
    plan_file.write_text(json.dumps(plan))
    return scenario_file, plan_file


def test_the_record_of_a_replanned_run_is_the_simulation(runs, plan, tmp_path) -> None:
    _fixed, report = runs
    record = check_run_record(run_record(report, plan), plan)
    assert record["format"] == FORMAT and record["run"]["run"] == 0
    # The actual UGV: the simulation's disturbed bicycle, sampled every second to its arrival (~1200 s) ...
    actual, u = report.traced_ugv, record["run"]["ugv"]
    t = np.array(u["t"])
    assert t[0] == 0.0 and np.all(np.diff(t) > 0) and t[-1] >= actual.arrival - 1e-6
    states = np.array([actual.state(x) for x in t])
    assert np.abs(np.array(u["x"]) - states[:, 0]).max() < 1e-3 and np.abs(np.array(u["y"]) - states[:, 1]).max() < 1e-3
    # ... 200 m behind its plan at the rendezvous (x = 1800 m planned), and stopped from 400 s to 700 s.
    assert 1800.0 - np.interp(900.0, t, u["x"]) == pytest.approx(200.0, abs=10.0)
    assert u["stops"] == [[400.0, 300.0]]
    assert np.ptp(np.array(u["x"])[(t > 420) & (t < 700)]) < 1e-6
    # The sorties: flown paths ending where the simulation's UAVs are at t_r; nothing lost.
    for row, o in zip(record["run"]["sorties"], report.outcomes, strict=True):
        assert (row["sortie"], row["target"], row["mode"], row["lost"]) == (o.sortie, o.target, o.mode.value, False)
        f = row["flight"]
        assert f["t"][0] == pytest.approx(o.t_l) and f["t"][-1] == pytest.approx(o.t_r)
        assert np.hypot(f["x"][-1] - o.x_r[0], f["y"][-1] - o.x_r[1]) < 1e-2
        assert row["t_leave"] == pytest.approx(o.t_leave, abs=1e-4) and row["lost_because"] is None
        assert row["energy"]["total"] == pytest.approx(o.energy_total, abs=1e-2)
    # Every re-plan of the run, as logged.
    assert [(x["t"], x["reason"], x["status"], x["adopted"]) for x in record["run"]["replans"]] == [
        (round(r.t, 4), r.reason, r.status, r.adopted) for r in report.replans]
    assert record["summary"]["replans"]["count"] == len(report.replans)
    # Written and read back unchanged (no NaN in the JSON).
    path = write_run_record(tmp_path / FILENAME, record)
    assert read_run_record(path, plan) == record
    assert "NaN" not in path.read_text()


def test_the_record_says_which_rendezvous_were_lost_and_why(runs, plan) -> None:
    fixed, _ = runs
    record = run_record(fixed, plan)
    assert record["summary"]["lost"] == fixed.lost() == 4
    assert record["summary"]["lost_because"]["position"] == 4
    lost = [s for s in record["run"]["sorties"] if s["lost"]]
    assert len(lost) == 2 and all(s["lost_because"] == "position" for s in lost)
    assert all("not recovered" in s["failures"][0]["message"] for s in lost)
    assert [r["lost"] for r in record["runs"]] == [2, 2]
    assert record["simulation"]["replan"] is None and record["run"]["replans"] == []
    text = render_run(check_run_record(record, plan))
    assert text.count("LOST (position)") == 2 and "Re-plans of run" not in text
    assert lost_because([Failure(0, 1, 1, "energy", "x"), Failure(0, 1, 1, "recovery", "y")]) == "position+energy"
    assert lost_because([Failure(0, 1, 1, "envelope", "x")]) is None


def test_the_report_section_lists_the_replans(runs, plan) -> None:
    _, report = runs
    text = render_run(run_record(report, plan))
    assert "## Simulated run 0 of 1 (seed 0)" in text and "### Re-plans of run 0" in text
    table = [line for line in text.splitlines() if line.startswith("| ") and "period" in line]
    assert len(table) == sum(r.reason == "period" for r in report.replans) > 0
    assert "planned arrival T_f 1200.0 s" in text and "stops: 400 s for 300 s" in text


@pytest.mark.parametrize(("edit", "needle"), [
    (lambda r: r.update(format="ptr-mission-run/0"), r"format: 'ptr-mission-run/0'"),
    (lambda r: r["run"].pop("ugv"), r"run\.ugv: required key is missing"),
    (lambda r: r["run"]["sorties"][1].update(target=5), r"run\.sorties\[1\]\.sortie = 1: not a sortie of the plan"),
    (lambda r: r["run"]["sorties"][0]["flight"]["x"].pop(), r"run\.sorties\[0\]\.flight\.x: \d+ values"),
    (lambda r: r["run"]["replans"][0].update(adopted="yes"), r"run\.replans\[0\]\.adopted: must be bool"),
    (lambda r: r["plan"].update(sha256="0" * 64), r"plan\.sha256: the record is of another plan"),
])
def test_a_bad_record_is_refused_naming_its_key(runs, plan, edit, needle) -> None:
    record = copy.deepcopy(run_record(runs[1], plan))
    edit(record)
    with pytest.raises(RunRecordError, match=needle):
        check_run_record(record, plan)


def test_simulate_out_writes_the_record_and_view_shows_it(files, tmp_path, capsys) -> None:
    scenario_file, plan_file = files
    args = ["simulate", str(scenario_file), str(plan_file), "--runs", "2", "--seed", "0", "--ugv-stop", "400:300",
            "--replan"]
    assert main(args) == 0
    plain = capsys.readouterr().out
    out = tmp_path / "out"
    assert main([*args, "--out", str(out), "--record-run", "1"]) == 0
    text = capsys.readouterr().out
    def timeless(s: str) -> list[str]:  # the re-plans' line quotes wall solve times
        return [line for line in s.splitlines() if not line.startswith("Re-plans:")]

    assert timeless(text)[:-1] == timeless(plain) and timeless(text)[-1].startswith("Wrote ")
    assert "(run 1)" in timeless(text)[-1]
    assert sorted(p.name for p in out.iterdir()) == sorted([FIGURE, FILENAME, REPORT, VIEWER])
    record = read_run_record(out / FILENAME, json.loads(plan_file.read_text()))
    assert record["run"]["run"] == 1 and record["run"]["replans"]
    page = (out / VIEWER).read_text()
    assert '"run":{' in page and "Simulated run 1" in page
    assert "## Simulated run 1 of 2" in (out / REPORT).read_text()
    # view --run: the same page from the record, beside it by default
    (out / VIEWER).unlink()
    assert main(["view", str(plan_file), "--scenario", str(scenario_file), "--run", str(out / FILENAME)]) == 0
    assert (out / VIEWER).is_file() and "Simulated run 1" in (out / VIEWER).read_text()
    capsys.readouterr()
    # ... and refuses a record of another plan, writing nothing
    other = json.loads(plan_file.read_text())
    other["T_f"] += 1.0
    other_file = tmp_path / "other.json"
    other_file.write_text(json.dumps(other))
    assert main(["view", str(other_file), "--scenario", str(scenario_file), "--run", str(out / FILENAME),
                 "--out", str(tmp_path / "no.html")]) == 2
    err = capsys.readouterr().err
    assert "plan.sha256: the record is of another plan" in err and err.count("\n") == 1
    assert not (tmp_path / "no.html").exists()
    assert main([*args, "--record-run", "2", "--out", str(tmp_path / "none")]) == 2
    assert "--record-run 2" in capsys.readouterr().err and not (tmp_path / "none").exists()


def test_simulate_out_writes_nothing_when_an_output_fails(files, tmp_path, monkeypatch) -> None:
    """The outputs are staged and moved together: a failure while writing the viewer (the last) leaves the
    folder as it was, with no half-written file and no record without its page."""
    import problems.monitoring.viewer as viewer

    scenario_file, plan_file = files
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("before")

    def broken(*_args, **_kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(viewer, "write_viewer", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        main(["simulate", str(scenario_file), str(plan_file), "--runs", "1", "--out", str(out)])
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
