"""Solve every zoo problem from ``ptr.Settings()`` and compare with its certified optimum.

    python -m benchmarks.zoo [--only NAME[,NAME...]] [--repeats 1] [--out benchmarks/results/zoo.json]
                             [--no-screen-rows] [--solver-options JSON]

For each case of ``problems/zoo.py``: the status, iterations, the cost
(re-evaluated from the returned trajectory), the certified optimum, the
relative error, whether the answer survives the independent checks (SciPy
re-integration, every declared constraint), the compile times and the warm
solve time (median of ``--repeats`` solves of the compiled solver). Writes
the JSON and a markdown table (``.md`` beside it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

from benchmarks._results import write_results

ROOT = Path(__file__).resolve().parent.parent
TOLERANCE = 5e-3
FEASIBILITY = 1e-6
REINTEGRATION = 1e-6


def run_case(case, repeats: int, screen_rows: bool = True, solver_options: dict | None = None) -> dict:
    """Build, solve once, solve ``repeats`` times warm, and check the median solve independently."""
    import ptr
    from benchmarks.zoo_checks import constraint_violations, recomputed_cost
    from ptr.propagate import propagate

    problem = case.problem()
    t0 = time.perf_counter()
    solver = ptr.Solver(problem, ptr.Settings(verbose=False, screen_rows=screen_rows,
                                              solver_options=solver_options or {}))
    build = time.perf_counter() - t0
    first = solver.solve()
    warm = [solver.solve() for _ in range(repeats)]
    times = [r.timings["total"] for r in warm]
    result = warm[sorted(range(repeats), key=lambda i: times[i])[repeats // 2]]
    cost = recomputed_cost(problem, result)
    error = case.relative_error(cost)
    prop = propagate(problem.dynamics, result.t, result.X, result.U, result.p, result.constants)
    reint = float(np.max(np.abs(prop.error) / np.maximum(np.ptp(result.X, axis=0), 1e-3)))
    viol = constraint_violations(problem, result)
    if case.violations is not None:
        viol.update(case.violations(result, **case.kwargs))
    worst = max(viol.values(), default=0.0)
    passed = result.converged and error <= TOLERANCE and reint <= REINTEGRATION and worst <= FEASIBILITY
    return {
        "case": case.name, "family": case.family, "status": result.status.label, "iterations": result.iterations,
        "cost": cost, "optimum": case.optimum, "continuous": case.continuous, "relative_error": error,
        "reintegration": reint, "max_violation": worst, "passes": passed,
        "defect": result.defect, "solver_violation": result.violation, "tf": result.tf,
        "first_solve_s": first.timings["total"], "warm_solve_s": statistics.median(times), "build_s": build,
        "compile_jit_s": solver.compile_times["jit"], "compile_cvxpy_s": solver.compile_times["cvxpy"],
        "certificate": case.certificate,
    }


def markdown(rows: list[dict]) -> str:
    """The rows as a markdown table, with the count of passing cases."""
    lines = ["| problem | status | iters | cost | certified optimum | rel. error | defect | checks | warm solve [s] |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- | ---: |"]
    for r in rows:
        # the independent checks of a converged answer (re-integration, constraints, optimum); "-" if not converged
        checks = "pass" if r["passes"] else ("fail" if r["status"] == "converged" else "-")
        lines.append(f"| {r['case']} | {r['status']} | {r['iterations']} | {r['cost']:.7g} | {r['optimum']:.7g} | "
                     f"{r['relative_error']:.1e} | {r['defect']:.0e} | {checks} | {r['warm_solve_s']:.2f} |")
    n_pass = sum(r["passes"] for r in rows)
    lines.append("")
    lines.append(f"{n_pass} of {len(rows)} pass (converged, within {TOLERANCE:.1%} of the certified optimum, "
                 f"re-integration within {REINTEGRATION:g} of each state's range, constraints within {FEASIBILITY:g}).")
    return "\n".join(lines) + "\n"


def main() -> None:
    """The command line (see the module docstring)."""
    from problems.zoo import CASES

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default=None, help="comma-separated case names (default: all)")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/zoo.json")
    parser.add_argument("--no-screen-rows", action="store_true", help="Settings(screen_rows=False) (issue 14)")
    parser.add_argument("--solver-options", type=json.loads, default=None, metavar="JSON",
                        help='Settings(solver_options=...), e.g. \'{"iterative_refinement_enable": true}\'')
    args = parser.parse_args()
    names = args.only.split(",") if args.only else None
    known = {c.name for c in CASES}
    if names is not None and not set(names) <= known:
        parser.error(f"unknown case(s) {sorted(set(names) - known)}; cases: {', '.join(sorted(known))}")
    rows = []
    for case in CASES:
        if names is not None and case.name not in names:
            continue
        row = run_case(case, args.repeats, not args.no_screen_rows, args.solver_options)
        rows.append(row)
        print(f"{row['case']:40s} {row['status']:>15s} {row['iterations']:4d} {row['cost']:14.8g} "
              f"{row['optimum']:14.8g} {row['relative_error']:9.1e} {'pass' if row['passes'] else 'FAIL'} "
              f"{row['warm_solve_s']:6.2f} s", flush=True)
    text = markdown(rows)
    print(text)
    write_results(args.out, json.dumps({"machine_cores": os.cpu_count(), "cases": rows}, indent=1, default=str))
    write_results(args.out.with_suffix(".md"), text)
    print(f"wrote {args.out} and {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
