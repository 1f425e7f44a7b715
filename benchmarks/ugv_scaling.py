"""How the UGV problem (26) scales, and where an iteration's time goes.

    python -m benchmarks.ugv_scaling [--intervals 34 68 136 272] [--repeats 2 4]
                                     [--iterations 20] [--converge]
                                     [--out benchmarks/results/ugv_scaling.json]

Cases: the reference scenario on ``--intervals`` intervals, and its targets,
clusters and obstacles repeated ``--repeats`` times end to end (each copy
shifted by the reference's start-to-final vector, N = 34 per copy). Each case
runs in its own process (so that its peak memory is its own) and reports:

- problem size: CVXPY variables, constraint rows, parameter entries;
- build: JIT tracing + XLA compile, CVXPY canonicalization, peak RSS;
- per iteration, over a fixed ``--iterations`` (the second solve of the
  compiled solver, so warm): discretization (JAX), parameter update (setting
  the CVXPY parameters), CVXPY (applying them to the compiled problem data and
  unpacking: the solve call minus the backend), the backend (Clarabel),
  everything else;
- with ``--converge``: the full solve with the shipped settings (status,
  iterations, T_f, seconds).

Then a least-squares fit of ``log(time per iteration)`` against ``log N`` over
all cases: the exponent (issue 6's target: at most 1, linear in N).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._results import write_results

OUT = Path("benchmarks/results/ugv_scaling.json")
SPLIT = ("discretize", "update", "cvxpy", "backend", "other")


def scaled_scenario(intervals: int, repeat: int = 1):
    """The reference scenario, its layout repeated ``repeat`` times, on ``intervals`` intervals."""
    from problems.monitoring.scenario import parse_scenario
    from problems.monitoring.uav import CASE_STUDY

    with CASE_STUDY.open("rb") as fh:
        data = tomllib.load(fh)
    start = np.asarray(data["ugv"]["start"][:2], float)
    shift = np.asarray(data["ugv"]["final"][:2], float) - start
    clusters, obstacles = [], []
    for i in range(repeat):
        d = i * shift
        clusters += [{"targets": [[x + d[0], y + d[1]] for x, y in c["targets"]]} for c in data["clusters"]]
        obstacles += [{**o, "center": [o["center"][0] + d[0], o["center"][1] + d[1]]} for o in data["obstacles"]]
    final = list(data["ugv"]["final"])
    final[:2] = (start + repeat * shift).tolist()
    data = {
        **data,
        "name": f"reference x{repeat}, N = {intervals}",
        "ugv": {**data["ugv"], "final": final},
        "planner": {**data["planner"], "intervals": intervals},
        "clusters": clusters,
        "obstacles": obstacles,
    }
    return parse_scenario(data, f"<{data['name']}>")


def run_case(intervals: int, repeat: int, iterations: int, converge: bool) -> dict[str, Any]:
    """Measure one case in this process."""
    import ptr
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.ugv import UGV_SETTINGS, ugv_problem, window_layout

    scenario = scaled_scenario(intervals, repeat)
    law = recovery_law(scenario.uav)
    problem = ugv_problem(scenario, law, window_layout(scenario, law))
    fixed = dataclasses.replace(UGV_SETTINGS, max_iterations=iterations, tol_optimality=0.0, verbose=False)
    solver = ptr.Solver(problem, fixed)
    cvx = solver.subproblem.cvx
    row = {
        "case": f"x{repeat}, N = {intervals}",
        "N": intervals,
        "repeat": repeat,
        "targets": len(scenario.targets),
        "clusters": len(scenario.clusters),
        "obstacles": len(scenario.obstacles),
        "variables": int(sum(v.size for v in cvx.variables())),
        # The rows Clarabel sees: CVXPY's conic rows plus the direct rows (ptr.assembly).
        "constraint_rows": conic_rows(solver),
        "parameter_entries": solver.subproblem.parameter_entries,
        "cvxpy_parameter_entries": int(sum(p.size for p in cvx.parameters())),
        "jit_s": solver.compile_times["jit"],
        "cvxpy_s": solver.compile_times["cvxpy"],
    }
    solver.solve()
    warm = solver.solve()
    hist = warm.history
    n = len(hist)
    per = {
        "discretize": sum(r.t_discretize for r in hist) / n,
        "update": sum(r.t_update for r in hist) / n,
        "cvxpy": sum(r.t_solve - r.t_solver for r in hist) / n,
        "backend": sum(r.t_solver for r in hist) / n,
        "other": sum(r.t_other for r in hist) / n,
    }
    row.update({f"ms_{k}": 1e3 * v for k, v in per.items()})
    row["ms_per_iteration"] = 1e3 * sum(per.values())
    row["iterations_timed"] = n
    if converge:
        full = ptr.Solver(problem, UGV_SETTINGS)
        t0 = time.perf_counter()
        result = full.solve()
        row.update({
            "status": result.status.label,
            "iterations": result.iterations,
            "T_f": float(result.tf),
            "solve_s": time.perf_counter() - t0,
        })
    row["peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    return row


def conic_rows(solver) -> int:
    """Rows of the conic problem the backend solves."""
    sub = solver.subproblem
    data, _, _ = sub.cvx.get_problem_data(solver.settings.solver.value)
    return int(data["A"].shape[0]) + (sub.rows.n_eq + sub.rows.n_ineq if sub.rows is not None else 0)


def fit_exponent(rows: list[dict[str, Any]], key: str = "N") -> float | None:
    """Slope of log(ms per iteration) against log(``key``: N, or the conic rows), least squares."""
    pts = [(r[key], r["ms_per_iteration"]) for r in rows if "ms_per_iteration" in r]
    if len({n for n, _ in pts}) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"{'case':>14} {'targets':>7} {'rows':>6} {'params':>7} {'jit s':>6} {'cvxpy s':>7} {'GB':>5} "
            + " ".join(f"{k:>10}" for k in SPLIT) + f" {'ms/iter':>8} {'backend %':>9}"
            + f" {'status':>15} {'iters':>5} {'T_f':>8} {'solve s':>7}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['case']:>14}  failed: {r['error']}")
            continue
        share = 100 * r["ms_backend"] / r["ms_per_iteration"]
        conv = (f" {r['status']:>15} {r['iterations']:>5} {r['T_f']:8.1f} {r['solve_s']:7.1f}" if "status" in r else "")
        lines.append(
            f"{r['case']:>14} {r['targets']:>7} {r['constraint_rows']:>6} {r['parameter_entries']:>7} "
            f"{r['jit_s']:6.1f} {r['cvxpy_s']:7.1f} {r['peak_rss_gb']:5.1f} "
            + " ".join(f"{r['ms_' + k]:10.1f}" for k in SPLIT) + f" {r['ms_per_iteration']:8.1f} {share:9.0f}" + conv
        )
    exponent = fit_exponent(rows)
    if exponent is not None:
        lines.append(f"time per iteration ~ N^{exponent:.2f}, ~ rows^{fit_exponent(rows, 'constraint_rows'):.2f} "
                     "(least squares over all cases)")
    return "\n".join(lines)


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from problems.monitoring.outputs import write_figure

    ok = sorted((r for r in rows if "ms_per_iteration" in r), key=lambda r: (r["N"], r["repeat"]))
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = {"ms_per_iteration": "k", **{f"ms_{k}": f"C{i}" for i, k in enumerate(SPLIT)}}
    for key, color in colors.items():
        for rep, marker in ((1, "o"), (2, "s"), (4, "^")):
            sel = [r for r in ok if r["repeat"] == rep]
            if sel:
                ax[0].loglog([r["N"] for r in sel], [r[key] for r in sel], marker=marker, color=color,
                             linestyle="-" if key == "ms_per_iteration" else "--",
                             label=key.removeprefix("ms_") if rep == 1 else None)
    ns = np.array(sorted({r["N"] for r in ok}), float)
    if ns.size > 1:
        ref = ok[0]["ms_per_iteration"] * ns / ns[0]
        ax[0].loglog(ns, ref, ":", color="0.5", label="linear in N")
    ax[0].set_xlabel("N (intervals)")
    ax[0].set_ylabel("ms per iteration")
    ax[0].set_title("per-iteration time (o: reference layout; s, ^: repeated x2, x4)", fontsize=9)
    ax[0].legend(fontsize=7)
    conv = [r for r in ok if "iterations" in r]
    if conv:
        ax[1].loglog([r["N"] for r in conv], [r["iterations"] for r in conv], "ko")
        for r in conv:
            ax[1].annotate(f"x{r['repeat']}", (r["N"], r["iterations"]), fontsize=7)
        ax[1].set_ylabel("PTR iterations to converge")
    else:
        ax[1].loglog([r["N"] for r in ok], [r["cvxpy_s"] for r in ok], "ko", label="CVXPY compile")
        ax[1].loglog([r["N"] for r in ok], [r["jit_s"] for r in ok], "bs", label="JIT")
        ax[1].set_ylabel("seconds")
        ax[1].legend(fontsize=7)
    ax[1].set_xlabel("N (intervals)")
    fig.tight_layout()
    try:
        write_figure(fig, path, 120)
    finally:
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--intervals", type=int, nargs="*", default=[34, 68, 136, 272])
    parser.add_argument("--repeats", type=int, nargs="*", default=[2, 4])
    parser.add_argument("--iterations", type=int, default=20, help="iterations timed per case (default 20)")
    parser.add_argument("--converge", action="store_true", help="also solve every case to convergence")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--case", help=argparse.SUPPRESS)  # "N,repeat": run one case, print its JSON
    args = parser.parse_args(argv)
    if args.case:
        n, rep = (int(v) for v in args.case.split(","))
        print(json.dumps(run_case(n, rep, args.iterations, args.converge)))
        return 0
    cases = [(n, 1) for n in args.intervals] + [(34 * r, r) for r in args.repeats]
    rows = []
    for n, rep in cases:
        cmd = [sys.executable, "-m", "benchmarks.ugv_scaling", "--case", f"{n},{rep}",
               "--iterations", str(args.iterations)] + (["--converge"] if args.converge else [])
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        if proc.returncode != 0:
            tail = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
            if proc.returncode < 0:
                tail = f"killed by signal {-proc.returncode} (the kernel's out-of-memory killer?); {tail}"
            rows.append({"case": f"x{rep}, N = {n}", "N": n, "repeat": rep, "error": tail})
        else:
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        print(f"  {rows[-1]['case']}: {time.perf_counter() - t0:.0f} s", flush=True)
    print(format_table(rows))
    payload = {"rows": rows, "exponent": fit_exponent(rows), "exponent_rows": fit_exponent(rows, "constraint_rows"),
               "iterations_timed": args.iterations}
    write_results(args.out, json.dumps(payload, indent=1))
    plot(rows, args.out.with_suffix(".png"))
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
