"""Sweeps on Dask: results kept, a killed worker's task rerun, a failing task
reported, the summary and the JSON file."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from types import SimpleNamespace

import cloudpickle
import pytest

import ptr
from problems.monitoring.sweep import SweepRow, format_table, plan_and_check, run_sweep, write_json

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import tests/


def _fake_task(seed: int, marker_dir: str) -> dict:
    """Seed 1 kills its worker process on its first attempt; seed 2 raises."""
    marker = Path(marker_dir) / f"seed-{seed}"
    if seed == 1 and not marker.exists():
        marker.write_text("killed once")
        os._exit(1)
    if seed == 2:
        raise RuntimeError("scenario 2 could not be planned")
    return {"seed": seed, "ok": True, "status": "converged", "check_ok": True, "T_f": 100.0 + seed}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    marker_dir = str(tmp_path_factory.mktemp("markers"))
    rows_seen: list[SweepRow] = []

    def task(seed: int) -> dict:
        return _fake_task(seed, marker_dir)

    result = run_sweep([0, 1, 2, 3], task=task, workers=2, retries=0, on_row=rows_seen.append)
    return result, rows_seen, marker_dir


def test_killed_worker_task_is_rerun_and_other_results_are_kept(sweep) -> None:
    result, rows_seen, marker_dir = sweep
    assert (Path(marker_dir) / "seed-1").exists(), "the worker was not killed"
    by_seed = {r.seed: r for r in result.rows}
    assert sorted(by_seed) == [0, 1, 2, 3] and len(rows_seen) == 4
    assert by_seed[1].ok and by_seed[1].T_f == 101.0  # rerun on a fresh worker
    assert by_seed[0].ok and by_seed[3].ok


def test_failing_task_is_reported_not_raised(sweep) -> None:
    result, _, _ = sweep
    row = next(r for r in result.rows if r.seed == 2)
    assert not row.ok and row.status == "error" and "could not be planned" in row.error
    assert result.failed_tasks == [2]
    assert result.success_rate == pytest.approx(0.75)
    table = format_table(result)
    assert "3/4" in table and "seeds [2]" in table


def test_summary_json_is_written_whole(sweep, tmp_path: Path) -> None:
    result, _, _ = sweep
    write_json(tmp_path / "sweep.json", result)
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert data["success_rate"] == pytest.approx(0.75) and len(data["rows"]) == 4
    assert [p.name for p in tmp_path.iterdir()] == ["sweep.json"]


def test_a_row_counts_backup_launches_as_not_optimized_and_keeps_the_ptr_status(monkeypatch) -> None:
    """Review P10: ``plan_and_check`` on a stand-in mission (no solve) whose
    UGV solve stalled and whose two launches both had PTR converge, one flying
    PTR's solution and one the backup (PTR's solution missed a constraint).
    The row counted both as optimized (PTR's convergence) and said "failed"."""
    import problems.monitoring.check as check
    import problems.monitoring.generate as generate
    import problems.monitoring.mission as mission_module
    import problems.monitoring.plan_file as plan_file
    from problems.monitoring.launch import LaunchPlan
    from problems.monitoring.mission import Mission

    def launch(optimized: bool) -> LaunchPlan:
        return LaunchPlan(trajectory=None, t_l=0.0, t_b=1.0, energy=0.0, converged=True, message="", iterations=3,
                          optimized=optimized)

    scenario = SimpleNamespace(clusters=[0], targets=[0, 1], obstacles=[], N=8)
    ugv = SimpleNamespace(result=SimpleNamespace(status=ptr.Status.STALLED), iterations=40, solve_s=2.0, attempts=())
    sorties = tuple(SimpleNamespace(launch=launch(o), recovery=SimpleNamespace(optimized=True)) for o in (True, False))
    mission = Mission(scenario=scenario, law=None, ugv=ugv, sorties=sorties)
    monkeypatch.setattr(generate, "random_scenario", lambda seed, style="broad": (scenario, None))
    monkeypatch.setattr(mission_module, "plan_mission", lambda sc: mission)
    monkeypatch.setattr(plan_file, "plan_dict", lambda m: {"status": m.status, "T_f": 100.0})
    monkeypatch.setattr(check, "check_plan", lambda sc, plan: SimpleNamespace(ok=True, violations=[]))
    row = SweepRow(**plan_and_check(7))
    assert row.launches_optimized == 1 and row.recoveries_optimized == 2
    assert row.status == "stalled" and not row.ok and row.check_ok


#: Seeds of the sweep below that today's planner gets wrong, and how (issue 13
#: open): the check catches each, so the sweep reports it as failed.
KNOWN_SWEEP_FAILURES: dict[int, str] = {
    # 1005 left a rendezvous set between window nodes 14 and 15 by 0.7 % until the
    # window path carried the sets exactly (problems/monitoring/rendezvous_path.py).
}


def test_sweep_command_plans_and_checks_real_scenarios(tmp_path: Path, capsys) -> None:
    """``ptr-mission sweep`` end to end on 2 reference-style generated scenarios (seeds
    1004-1005: 5 clusters without obstacles, 4 clusters with 3) on a local Dask
    cluster of 2 workers: every one planned, converged and passing the independent check,
    except the known failures above, which must fail exactly as recorded (the
    day one passes, this test asks for its entry to be removed); the
    100-scenario measurement is a benchmark, see benchmarks/README.md."""
    from problems.monitoring.cli import main

    seeds = [1004, 1005]
    code = main(["sweep", "--count", "2", "--seed", "1004", "--style", "reference", "--workers", "2", "--out",
                 str(tmp_path)])
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "sweep.json").read_text())
    rows = data["rows"]
    assert [r["seed"] for r in rows] == seeds
    failed = {r["seed"]: r for r in rows if not r["ok"]}
    assert set(failed) == set(KNOWN_SWEEP_FAILURES), [(r["seed"], r["status"], r["error"]) for r in failed.values()]
    for seed, mark in KNOWN_SWEEP_FAILURES.items():
        assert failed[seed]["status"] == "converged" and not failed[seed]["check_ok"], failed[seed]
        assert mark in failed[seed]["error"], failed[seed]["error"]
    passing = [r for r in rows if r["seed"] not in KNOWN_SWEEP_FAILURES]
    assert all(r["check_ok"] and r["violations"] == 0 for r in passing)
    n_ok = len(passing)
    assert code == (0 if n_ok == len(rows) else 1)  # the sweep's bar is 95 %
    assert f"{n_ok}/2 planned, converged and passed the check" in out
    # every scenario's files, and the index linking their viewers
    index = (tmp_path / "index.html").read_text()
    for seed in seeds:
        folder = tmp_path / "scenarios" / f"seed-{seed}"
        assert {p.name for p in folder.iterdir()} == {"scenario.toml", "plan.json", "mission.html"}
        assert f"href='scenarios/seed-{seed}/mission.html'" in index
        expected = 1 if seed in KNOWN_SWEEP_FAILURES else 0
        assert main(["check", str(folder / "scenario.toml"), str(folder / "plan.json")]) == expected
    assert f"{n_ok}/2 scenarios planned, converged and passing" in index and "Still running" not in index


def _task_with_files(seed: int) -> dict:
    files = {"plan.json": "{}", "mission.html": f"<p>{seed}</p>"}
    return {"seed": seed, "ok": seed != 6, "status": "converged", "check_ok": seed != 6, "T_f": 10.0 * seed,
            "files": files}


def test_files_of_a_task_go_to_on_files_not_into_the_result(tmp_path: Path) -> None:
    seen: dict[int, dict] = {}
    result = run_sweep([5, 6], task=_task_with_files, workers=1, on_files=lambda r, f: seen.setdefault(r.seed, f))
    assert sorted(seen) == [5, 6] and seen[6]["mission.html"] == "<p>6</p>"
    assert [r.T_f for r in result.rows] == [50.0, 60.0]
    write_json(tmp_path / "sweep.json", result)
    assert "files" not in json.loads((tmp_path / "sweep.json").read_text())["rows"][0]


def test_sweep_files_index_grows_as_scenarios_finish(tmp_path: Path, capsys) -> None:
    from problems.monitoring.sweep import SweepResult
    from problems.monitoring.sweep_files import SweepFiles

    files = SweepFiles(tmp_path, [7, 8, 9])
    first = (tmp_path / "index.html").read_text()
    assert "Still running or queued (3): 7, 8, 9" in first and "0/0" in first
    row = SweepRow(seed=8, ok=True, status="converged", check_ok=True, T_f=123.4)
    files.on_files(row, {"scenario.toml": "x = 1\n", "plan.json": "{}", "mission.html": "<p>8</p>"})
    files.on_row(row)
    failed = SweepRow(seed=7, ok=False, status="error", error="RuntimeError: boom <b>")
    files.on_row(failed)  # an errored task has no files and no viewer
    files.close()
    assert "seed 8: ok" in capsys.readouterr().out
    index = (tmp_path / "index.html").read_text()
    assert "href='scenarios/seed-8/mission.html'" in index and "(1): 9" in index
    assert "RuntimeError: boom &lt;b&gt;" in index and "seed-7" not in index
    assert (tmp_path / "scenarios" / "seed-8" / "mission.html").read_text() == "<p>8</p>"
    assert not [p for p in (tmp_path / "scenarios" / "seed-8").iterdir() if p.name.startswith(".")]
    files.write_index(SweepResult([failed, row, SweepRow(seed=9, ok=True, status="converged", check_ok=True)], 12.0,
                                  "local"))
    final = (tmp_path / "index.html").read_text()
    assert "2/3 scenarios" in final and "Still running" not in final and "12 s on local" in final
