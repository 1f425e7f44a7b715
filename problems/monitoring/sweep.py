"""Robustness sweeps: plan and check many random scenarios on Dask.

    ptr-mission sweep [--count 100 --seed 1000] [--style broad] [--scheduler tcp://host:8786] [--workers 2] [--out DIR]

Each task draws scenario ``seed + i`` with :mod:`problems.monitoring.generate`,
plans it (Algorithm 1, :func:`problems.monitoring.mission.plan_mission`) and
checks the plan independently (:func:`problems.monitoring.check.check_plan`).
Tasks run on a Dask distributed cluster: a local one (processes, one thread
each) by default, or an existing scheduler given its address.

A worker that dies mid-task (killed, out of memory) is replaced by its nanny
and Dask runs the task again (``retries``); a task that still fails is
reported as failed with its error, and every other result is kept. The
summary (a table, and ``sweep.json`` written atomically) says which.
"""

from __future__ import annotations

import json
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class SweepRow:
    """One scenario's outcome."""

    seed: int
    ok: bool  # planned, converged and passed the check
    status: str = ""  # the UGV problem's PTR outcome (the plan's status_detail), or "error"
    check_ok: bool = False
    violations: int = 0
    clusters: int = 0
    targets: int = 0
    obstacles: int = 0
    N: int = 0
    T_f: float = float("nan")
    ugv_iterations: int = 0
    ugv_attempts: int = 1
    ugv_s: float = float("nan")
    total_s: float = float("nan")
    recoveries_optimized: int = 0
    launches_optimized: int = 0
    error: str = ""
    attempts: int = 1


def plan_and_check(seed: int, files: bool = False, style: str = "broad") -> dict[str, Any]:
    """Draw (``generate.random_scenario(seed, style=style)``), plan and check
    scenario ``seed`` (a Dask task: returns plain data).

    With ``files``, the result also holds ``"files"``: the texts of the
    scenario (``scenario.toml``), the plan (``plan.json``) and its viewer
    (``mission.html``, :mod:`problems.monitoring.viewer`), for the client to
    write (workers may not share its disk)."""
    from problems.monitoring.check import check_plan
    from problems.monitoring.generate import random_scenario
    from problems.monitoring.mission import plan_mission
    from problems.monitoring.plan_file import plan_dict

    t0 = time.perf_counter()
    scenario, data = random_scenario(seed, style=style)
    mission = plan_mission(scenario)
    plan = plan_dict(mission)
    report = check_plan(scenario, plan)
    row = SweepRow(
        seed=seed,
        ok=plan["status"] == "converged" and report.ok,
        status=mission.status_detail,
        check_ok=report.ok,
        violations=len(report.violations),
        clusters=len(scenario.clusters),
        targets=len(scenario.targets),
        obstacles=len(scenario.obstacles),
        N=scenario.N,
        T_f=float(plan["T_f"]),
        ugv_iterations=int(mission.ugv.iterations),
        ugv_s=mission.ugv.solve_s,
        ugv_attempts=max(1, len(mission.ugv.attempts)),
        total_s=time.perf_counter() - t0,
        recoveries_optimized=sum(s.recovery.optimized for s in mission.sorties),
        launches_optimized=sum(s.launch.optimized for s in mission.sorties),  # not the backup flight
        error="; ".join(v.message for v in report.violations[:3]),
    )
    if not files:
        return asdict(row)
    from problems.monitoring.generate import to_toml
    from problems.monitoring.viewer import render_html

    texts = {"scenario.toml": to_toml(data), "plan.json": json.dumps(plan, indent=1)}
    try:
        texts["mission.html"] = render_html(scenario, plan, report)
    except Exception as err:  # the plan and its row are kept whatever the viewer does
        texts["viewer_error.txt"] = "".join(traceback.format_exception(err))
    return {**asdict(row), "files": texts}


@dataclass
class SweepResult:
    """All rows of a sweep (by seed), its wall time, where it ran, and the
    seeds whose task failed (an error, not a failed plan)."""

    rows: list[SweepRow]
    wall_s: float
    scheduler: str
    failed_tasks: list[int] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        """Share of the scenarios planned, converged and passing the check."""
        return sum(r.ok for r in self.rows) / len(self.rows) if self.rows else 0.0


def run_sweep(
    seeds: Sequence[int],
    *,
    task: Callable[[int], dict[str, Any]] = plan_and_check,
    scheduler: str | None = None,
    workers: int = 2,
    retries: int = 1,
    on_row: Callable[[SweepRow], None] | None = None,
    on_files: Callable[[SweepRow, dict[str, str]], None] | None = None,
) -> SweepResult:
    """Run ``task(seed)`` for every seed on Dask; never raises for a task. A task's ``"files"``
    (see :func:`plan_and_check`) go to ``on_files`` with its row, not into the result."""
    from distributed import Client, LocalCluster, as_completed

    t0 = time.perf_counter()
    if scheduler:
        client = Client(scheduler)
        cluster = None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        futures = {client.submit(task, seed, retries=retries, pure=False, key=f"seed-{seed}"): seed for seed in seeds}
        rows, failed = [], []
        for fut in as_completed(futures):
            seed = futures[fut]
            files = None
            if fut.status == "finished":
                data = dict(fut.result())
                files = data.pop("files", None)
                row = SweepRow(**data)
            else:
                err = fut.exception()
                failed.append(seed)
                text = "".join(traceback.format_exception_only(type(err), err)).strip()
                row = SweepRow(seed=seed, ok=False, status="error", error=text, attempts=retries + 1)
            rows.append(row)
            if files is not None and on_files is not None:
                on_files(row, files)
            if on_row is not None:
                on_row(row)
        address = client.scheduler.address if client.scheduler else ""
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows.sort(key=lambda r: r.seed)
    return SweepResult(rows, time.perf_counter() - t0, scheduler or f"local ({workers} workers) {address}", failed)


def format_table(result: SweepResult) -> str:
    """The sweep as a text table with a summary line."""
    head = f"{'seed':>5} {'ok':>3} {'status':>15} {'check':>6} {'viol':>4} {'clu':>3} {'tgt':>3} {'obs':>3} {'N':>3} " \
           f"{'T_f':>8} {'iters':>5} {'starts':>6} {'ugv s':>7} {'total s':>7}"
    lines = [head, "-" * len(head)]
    for r in result.rows:
        lines.append(
            f"{r.seed:>5} {'yes' if r.ok else 'NO':>3} {r.status:>15} {'ok' if r.check_ok else 'FAIL':>6} "
            f"{r.violations:>4} {r.clusters:>3} {r.targets:>3} {r.obstacles:>3} {r.N:>3} {r.T_f:>8.1f} "
            f"{r.ugv_iterations:>5} {r.ugv_attempts:>6} {r.ugv_s:>7.1f} {r.total_s:>7.1f}"
        )
        if r.error and not r.ok:
            lines.append(f"      {r.error[:200]}")
    ok = [r for r in result.rows if r.ok]
    lines.append(
        f"{len(ok)}/{len(result.rows)} planned, converged and passed the check ({100 * result.success_rate:.0f} %); "
        f"{len(result.failed_tasks)} tasks failed"
        + (f" (seeds {result.failed_tasks})" if result.failed_tasks else "")
        + f"; {result.wall_s:.0f} s on {result.scheduler}"
    )
    return "\n".join(lines)


def write_json(path: Path, result: SweepResult) -> None:
    """Write the sweep's summary and rows to ``path`` atomically."""
    from problems.monitoring.outputs import write_atomically

    payload = {
        "success_rate": result.success_rate,
        "wall_s": result.wall_s,
        "scheduler": result.scheduler,
        "failed_tasks": result.failed_tasks,
        "rows": [asdict(r) for r in result.rows],
    }
    write_atomically(path, json.dumps(payload, indent=1))
