"""The UGV plan (step 2 of Algorithm 1) alone, on a list of cases: the
reference, broad generated scenarios, scattered target lists.

    python -m benchmarks.ugv_cases [--reference] [--broad 1020:1040] [--scattered 1030:1044]
                                   [--out benchmarks/results/ugv_cases.json]

Per case, ``mission.plan_ugv`` with the shipped ``UGV_SETTINGS`` (one compiled
solver per case; its compilation is reported apart, as ``UgvPlan.compile_s``):
status, PTR iterations, accepted steps, T_f, the solve's seconds and its
milliseconds per iteration by part (``Result.timings``). Broad cases are
``generate.random_scenario(seed, style="broad")``; scattered ones are
``benchmarks.clustering.scattered_data(seed)``, clustered and ordered as
``ptr-mission plan`` does (``cluster_plan.choose_clusters``). One case at a
time, in this process: iterations, status and T_f are the result on any
machine; seconds compare only within one run.

To compare two checkouts, run this file from each (``PYTHONPATH=<checkout>``)
with the same cases and ``--out``s, then ``--compare A.json B.json`` prints
both side by side as a markdown table, with the sums.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from benchmarks._results import write_results
from benchmarks._seeds import parse_seeds

ROOT = Path(__file__).resolve().parent.parent


def cases(reference: bool, broad: list[int], scattered: list[int]) -> list[tuple[str, Any]]:
    """``[(name, builder)]``: each builder returns ``(scenario, layout or None)``."""
    out: list[tuple[str, Any]] = []

    if reference:
        def ref():
            from problems.monitoring.scenario import load_scenario

            return load_scenario(ROOT / "problems/monitoring/scenarios/paper_case_study.toml"), None

        out.append(("reference", ref))
    for seed in broad:
        def b(seed=seed):
            from problems.monitoring.generate import random_scenario

            return random_scenario(seed, style="broad")[0], None

        out.append((f"broad {seed}", b))
    for seed in scattered:
        def sc(seed=seed):
            from benchmarks.clustering import scattered_data
            from problems.monitoring.cluster_plan import choose_clusters
            from problems.monitoring.reachable import recovery_law
            from problems.monitoring.scenario import parse_scenario

            scenario = parse_scenario(scattered_data(seed))
            choice = choose_clusters(scenario, recovery_law(scenario.uav))
            return choice.scenario, choice.layout

        out.append((f"scattered {seed}", sc))
    return out


def run_case(name: str, build) -> dict[str, Any]:
    """One row: the UGV plan of one case."""
    from problems.monitoring.mission import plan_ugv
    from problems.monitoring.reachable import recovery_law

    row: dict[str, Any] = {"case": name}
    try:
        scenario, layout = build()
        law = recovery_law(scenario.uav)
        t0 = time.perf_counter()
        plan = plan_ugv(scenario, law, layout=layout)
        wall = time.perf_counter() - t0
    except Exception as err:  # a row, not the end of the run
        row["error"] = f"{type(err).__name__}: {err}"[:300]
        return row
    res = plan.result
    accepted = [bool(getattr(r, "accepted", True)) for r in res.history]
    row.update(status=res.status.label, iterations=len(res.history), accepted=sum(accepted),
               T_f=float(plan.t[-1]), solve_s=float(getattr(plan, "solve_s", wall - plan.compile_s)),
               compile_s=float(plan.compile_s),
               # the iteration's split (Result.timings: discretize, solve, Clarabel's own "solver", ...)
               ms_per_iteration={k: 1000.0 * float(v) / max(1, len(res.history))
                                 for k, v in getattr(res, "timings", {}).items()})
    return row


def markdown(runs: list[tuple[str, list[dict[str, Any]]]]) -> str:
    """Side by side: per case, each run's iterations and T_f (status when not converged)."""
    labels = [label for label, _ in runs]
    head = "| case | " + " | ".join(f"{lab}: iterations, T_f [s]" for lab in labels) + " |"
    out = [head, "| --- |" + " ---: |" * len(labels)]
    by = [{r["case"]: r for r in rows} for _, rows in runs]
    names = [r["case"] for r in runs[0][1]]
    sums = [0] * len(labels)
    for name in names:
        cells = []
        for i, table in enumerate(by):
            r = table.get(name)
            if r is None:
                cells.append("not run")
            elif "error" in r:
                cells.append(f"raised: {r['error'][:60]}")
            else:
                sums[i] += r["iterations"]
                flag = "" if r["status"] == "converged" else f" ({r['status']})"
                cells.append(f"{r['iterations']}, {r['T_f']:.2f}{flag}")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    out.append("| sum of iterations | " + " | ".join(str(s) for s in sums) + " |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reference", action="store_true")
    parser.add_argument("--broad", default=None, help="A:B or A,B,C: broad generator seeds")
    parser.add_argument("--scattered", default=None, help="A:B or A,B,C: scattered target lists")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/ugv_cases.json")
    parser.add_argument("--compare", nargs="+", type=Path, default=None, metavar="RUN.json",
                        help="print these runs side by side (no solving)")
    args = parser.parse_args(argv)
    if args.compare:
        print(markdown([(p.stem, json.loads(p.read_text())) for p in args.compare]), end="")
        return 0
    todo = cases(args.reference, parse_seeds(args.broad) if args.broad else [],
                 parse_seeds(args.scattered) if args.scattered else [])
    if not todo:
        parser.error("no cases: give --reference, --broad or --scattered")
    rows = []
    for name, build in todo:
        rows.append(run_case(name, build))
        print(json.dumps(rows[-1]), flush=True)
        write_results(args.out, json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
