"""Solve every toy problem; report iterations, cold and warm times, and the time split.

    python -m benchmarks.toy_problems [--repeats 5] [--out benchmarks/results/toy_problems.json]

* cold: a fresh Python process that imports ptr, builds the problem, traces and
  compiles, and solves once (wall time of the whole process, measured here);
* compile: JIT tracing + XLA compilation, and CVXPY canonicalization, in-process;
* warm: the median of ``--repeats`` further solves of the compiled solver;
* split: of a warm solve, the share spent linearizing (discretize), in the
  CVXPY solve call (convex, of which the backend alone: backend) and the rest.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from benchmarks._results import bar_chart, write_results

CASES = [
    # label, registered name, factory kwargs (as Python source for the cold run)
    ("min_energy_double_integrator", "min_energy_double_integrator", "{}"),
    ("min_time_double_integrator (1,0) N=50", "min_time_double_integrator", "{'x0': 1.0, 'v0': 0.0, 'N': 50}"),
    ("min_time_double_integrator (1,1) N=50", "min_time_double_integrator", "{'x0': 1.0, 'v0': 1.0, 'N': 50}"),
    (
        "min_time_double_integrator (1,1) N=50 per-interval s_k",
        "min_time_double_integrator",
        "{'x0': 1.0, 'v0': 1.0, 'N': 50, 'time_mode': ptr.TimeMode.FREE_PER_INTERVAL}",
    ),
    (
        "min_time_double_integrator (1,0) N=50 per-interval s_k",
        "min_time_double_integrator",
        "{'x0': 1.0, 'v0': 0.0, 'N': 50, 'time_mode': ptr.TimeMode.FREE_PER_INTERVAL}",
    ),
    ("brachistochrone", "brachistochrone", "{}"),
    ("bryson_denham", "bryson_denham", "{}"),
    ("unicycle_obstacles", "unicycle_obstacles", "{}"),
]

COLD = """
import ptr
from ptr.registry import recommended_settings
problem = ptr.get({name!r})(**{kwargs})
result = ptr.Solver(problem, ptr.Settings(**recommended_settings({name!r}), verbose=False)).solve()
assert result.converged, result.message
"""


def cold_time(name: str, kwargs: str) -> float:
    """Wall time of a whole fresh process: start, imports, JIT, CVXPY, solve."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", COLD.format(name=name, kwargs=kwargs)], check=True,
                   env={**os.environ, "PYTHONWARNINGS": "ignore"})
    return time.perf_counter() - t0


def run_case(label: str, name: str, kwargs: str, repeats: int) -> dict:
    import ptr
    from ptr.registry import recommended_settings

    # kwargs are this file's own literals (shared with the cold-process source)
    problem = ptr.get(name)(**eval(kwargs, {"ptr": ptr}))
    settings = ptr.Settings(**recommended_settings(name), verbose=False)
    t0 = time.perf_counter()
    solver = ptr.Solver(problem, settings)
    t_build = time.perf_counter() - t0
    first = solver.solve()
    warm = [solver.solve() for _ in range(repeats)]
    times = [r.timings["total"] for r in warm]
    median = warm[sorted(range(repeats), key=lambda i: times[i])[repeats // 2]]
    tm = median.timings
    return {
        "case": label,
        "problem": name,
        "status": median.status.label,
        "cost": median.cost,
        "final_time": median.tf,
        "iterations": median.iterations,
        "compile_jit_s": solver.compile_times["jit"],
        "compile_cvxpy_s": solver.compile_times["cvxpy"],
        "build_s": t_build,
        "first_solve_s": first.timings["total"],
        "warm_solve_s": statistics.median(times),
        "warm_per_iteration_ms": 1e3 * tm["total"] / median.iterations,
        "share_discretize": tm["discretize"] / tm["total"],
        "share_convex_solve": tm["solve"] / tm["total"],
        "share_backend": tm["solver"] / tm["total"],
        "share_overhead": tm["overhead"] / tm["total"],
        "cold_process_s": cold_time(name, kwargs),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/toy_problems.json"))
    args = parser.parse_args()
    rows = [run_case(label, name, kwargs, args.repeats) for label, name, kwargs in CASES]
    header = (f"{'case':56s} {'status':>10s} {'iters':>5s} {'cost':>10s} {'warm ms':>8s} {'ms/it':>6s} "
              f"{'disc':>5s} {'cvx':>5s} {'bknd':>5s} {'other':>5s} {'jit s':>6s} {'cvxpy s':>7s} {'cold s':>6s}")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{r['case']:56s} {r['status']:>10s} {r['iterations']:5d} {r['cost']:10.6f} "
              f"{1e3 * r['warm_solve_s']:8.1f} {r['warm_per_iteration_ms']:6.2f} "
              f"{r['share_discretize']:5.0%} {r['share_convex_solve']:5.0%} {r['share_backend']:5.0%} "
              f"{r['share_overhead']:5.0%} {r['compile_jit_s']:6.2f} {r['compile_cvxpy_s']:7.2f} "
              f"{r['cold_process_s']:6.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, json.dumps({"machine_cores": os.cpu_count(), "cases": rows}, indent=1))
    cats = [r["problem"] + f" #{i}" for i, r in enumerate(rows, start=1)]
    split = {name: [1e3 * r["warm_solve_s"] / r["iterations"] * r[f"share_{key}"] for r in rows]
             for name, key in (("discretize", "discretize"), ("backend (Clarabel)", "backend"),
                               ("CVXPY + assembly", "convex_solve"), ("other", "overhead"))}
    split["CVXPY + assembly"] = [c - b for c, b in zip(split["CVXPY + assembly"], split["backend (Clarabel)"],
                                                       strict=True)]
    bar_chart(args.out.with_suffix(".png"), "PTR on the toy problems (cases in the order of the table)", cats,
              [("warm solve [s]", {"warm": [r["warm_solve_s"] for r in rows],
                                   "cold process": [r["cold_process_s"] for r in rows]}, True),
               ("ms per iteration, by phase", split, True),
               ("iterations", {"PTR": [r["iterations"] for r in rows]}, False)])
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
