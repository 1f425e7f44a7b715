"""Which parts of PTR's globalization earn their place: the zoo (and the UGV) with each one switched off.

    python -m benchmarks.globalization [--only NAME,...] [--ugv] [--out benchmarks/results/globalization.json]

Variants, all from ``ptr.Settings()`` otherwise:

* ``shipped``: the core as it ships (ratio test on the l1 merit, curvature of
  the Lagrangian, Gauss-Newton metric, second-order correction);
* ``no curvature``: ``Settings(curvature=False)``: first-order PTR with the
  same ratio test;
* ``no correction``: ``TrustRegion(second_order_correction=False)``;
* ``identity metric``: ``TrustRegion(metric=TrustMetric.IDENTITY)``: the
  trust region on the scaled variables' own norm, as plain PTR has it.

Per case and variant: status, iterations (refused steps included), accepted
steps, the relative error against the certified optimum (``problems/zoo.py``)
and the warm solve time. ``--ugv`` adds the reference UGV problem (26) (no
certified optimum: its cost and T_f are reported). Written as JSON, a
markdown table and a PNG beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

from benchmarks._results import bar_chart, write_results

ROOT = Path(__file__).resolve().parent.parent


def variants():
    """``{name: Settings}``."""
    import ptr

    base = ptr.Settings(verbose=False)
    return {
        "shipped": base,
        "no curvature": dataclasses.replace(base, curvature=False),
        "no correction": dataclasses.replace(base, trust_region=ptr.TrustRegion(second_order_correction=False)),
        "identity metric": dataclasses.replace(base, trust_region=ptr.TrustRegion(metric=ptr.TrustMetric.IDENTITY)),
    }


def run(problem, settings) -> tuple:
    import ptr

    solver = ptr.Solver(problem, settings)
    solver.solve()  # warm up: compile caches
    t0 = time.perf_counter()
    result = solver.solve()
    return result, time.perf_counter() - t0


def main() -> None:
    """The command line (see the module docstring)."""
    from problems.zoo import CASES

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default=None, help="comma-separated zoo case names (default: all)")
    parser.add_argument("--ugv", action="store_true", help="add the reference UGV problem (26)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/globalization.json")
    args = parser.parse_args()
    names = set(args.only.split(",")) if args.only else None
    cases = [(c.name, c.problem, c.relative_error) for c in CASES if names is None or c.name in names]
    if args.ugv:
        from problems.monitoring.reachable import recovery_law
        from problems.monitoring.scenario import load_scenario
        from problems.monitoring.uav import CASE_STUDY
        from problems.monitoring.ugv import UGV_SETTINGS, ugv_problem

        scenario = load_scenario(CASE_STUDY)

        def ugv():
            return ugv_problem(scenario, recovery_law(scenario.uav))

        cases.append(("ugv_reference", ugv, None))
    rows = []
    for name, make, error_of in cases:
        problem = make()
        for label, settings in variants().items():
            if name == "ugv_reference":
                settings = dataclasses.replace(settings, rk4_substeps=UGV_SETTINGS.rk4_substeps,
                                               tol_optimality=UGV_SETTINGS.tol_optimality)
            result, seconds = run(problem, settings)
            row = {"case": name, "variant": label, "status": result.status.label,
                   "iterations": result.iterations, "accepted": result.accepted, "cost": result.cost,
                   "tf": result.tf, "error": error_of(result.cost) if error_of else None, "solve_s": seconds}
            rows.append(row)
            error = "" if row["error"] is None else f"{row['error']:9.1e}"
            print(f"{name:38s} {label:16s} {row['status']:15s} {row['iterations']:4d} {row['cost']:14.8g} "
                  f"{error} {seconds:6.2f} s", flush=True)
    labels = list(variants())
    lines = ["| case | " + " | ".join(labels) + " |", "| --- |" + " ---: |" * len(labels)]
    by = {(r["case"], r["variant"]): r for r in rows}
    for name, _make, _err in cases:
        cells = []
        for label in labels:
            r = by[(name, label)]
            ok = r["status"] == "converged" and (r["error"] is None or r["error"] <= 5e-3)
            cells.append(f"{r['iterations']}{'' if ok else ' (' + r['status'] + ')'}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    passed = {label: sum(1 for r in rows if r["variant"] == label and r["status"] == "converged"
                         and (r["error"] is None or r["error"] <= 5e-3)) for label in labels}
    lines += ["", "Iterations (refused steps included); a status is shown where the case did not converge "
              "within 0.5 % of its optimum. Passing: " + ", ".join(f"{k} {v}/{len(cases)}" for k, v in passed.items())]
    text = "\n".join(lines) + "\n"
    print(text)
    write_results(args.out, json.dumps({"machine_cores": os.cpu_count(), "rows": rows}, indent=1, default=str))
    write_results(args.out.with_suffix(".md"), text)
    categories = [name for name, _m, _e in cases]
    bar_chart(args.out.with_suffix(".png"), "PTR iterations with each part of the globalization switched off",
              categories, [("iterations", {label: [by[(n, label)]["iterations"] for n in categories]
                                           for label in labels}, True)])
    print(f"wrote {args.out}, its .md and .png")


if __name__ == "__main__":
    main()
