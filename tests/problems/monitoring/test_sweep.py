"""Sweeps on Dask: results kept, a killed worker's task rerun, a failing task
reported, the summary and the JSON file."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import cloudpickle
import pytest

from problems.monitoring.sweep import SweepRow, format_table, run_sweep, write_json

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


def test_sweep_command_plans_and_checks_real_scenarios(tmp_path: Path, capsys) -> None:
    """``ptr-mission sweep`` end to end on 4 reference-style generated scenarios (seeds
    1004-1007, 4-6 clusters, with and without obstacles) on a local Dask
    cluster: every one planned, converged and passing the independent check
    (the 100-scenario measurement is a benchmark, see benchmarks/README.md)."""
    from problems.monitoring.cli import main

    code = main(["sweep", "--count", "4", "--seed", "1004", "--style", "reference", "--workers", "2", "--out",
                 str(tmp_path)])
    out = capsys.readouterr().out
    data = json.loads((tmp_path / "sweep.json").read_text())
    rows = data["rows"]
    assert [r["seed"] for r in rows] == [1004, 1005, 1006, 1007]
    failed = [(r["seed"], r["status"], r["error"]) for r in rows if not r["ok"]]
    assert not failed, failed
    assert code == 0
    assert all(r["check_ok"] and r["violations"] == 0 for r in rows)
    assert "4/4 planned, converged and passed the check (100 %)" in out
