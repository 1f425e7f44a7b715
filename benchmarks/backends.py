"""The same PTR runs with each convex backend: Clarabel, OSQP (where the
subproblem is a QP), SCS, ECOS (when CVXPY has it).

    python -m benchmarks.backends [--repeats 3] [--cases ...] [--out benchmarks/results/backends.json]

Cases: every toy problem of ``benchmarks/toy_problems.py`` with its
recommended settings, the case-study UAV recovery (a conic subproblem: OSQP
does not apply) and the four OpenSCvx examples of ``benchmarks/peer_problems.py``.
For each backend: status, PTR iterations, final time or cost, the warm solve
(median of ``--repeats`` after a first solve), and per subproblem the whole
CVXPY call and the backend alone. OSQP and SCS run twice: with CVXPY's default
tolerances and with tight ones (``eps_abs = eps_rel = 1e-9``), because PTR's
stopping test (steps of 1e-4, virtual control of 1e-7) asks more than the
defaults give. A backend that is not installed is skipped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
from pathlib import Path

import numpy as np

from benchmarks._results import bar_chart, write_results

ROOT = Path(__file__).resolve().parent.parent

TIGHT = {"OSQP": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 100000},
         "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 100000}}


def cases() -> dict:
    import ptr
    from benchmarks import peer_problems as pp
    from benchmarks.toy_problems import CASES as TOYS
    from ptr.registry import recommended_settings

    out = {}
    for label, name, kwargs in TOYS:
        def make(name=name, kwargs=kwargs):
            return (ptr.get(name)(**eval(kwargs, {"ptr": ptr})),
                    ptr.Settings(**recommended_settings(name), verbose=False), None)
        out[label] = make

    def recovery():
        from problems.monitoring.reachable import recovery_law
        from problems.monitoring.recovery import SORTIE_SETTINGS, linear_recovery_energy, recovery_problem
        from problems.monitoring.uav import case_study_uav

        uav = case_study_uav()
        law = recovery_law(uav)
        p_m = np.array([3000.0, 2000.0])
        p_r = law.border_point(p_m, uav.gamma_max, [1.0, 0.35], frac=1.0 - 1e-6)
        cap = min(uav.gamma_max, linear_recovery_energy(law, p_m, p_r))
        return recovery_problem(law), SORTIE_SETTINGS, {"dp0": p_m - p_r, "energy_cap": np.array(cap)}

    out["uav recovery (case study, border of R_K)"] = recovery
    for name, make in pp.CASES.items():
        def peer(make=make):
            case = make()
            return case.problem, case.settings, None
        out[f"OpenSCvx {name}"] = peer
    return out


def run(problem, settings, constants, solver, options, repeats: int, direct: bool = True) -> dict:
    import ptr

    st = dataclasses.replace(settings, solver=solver, solver_options=options, verbose=False, direct_rows=direct)
    s = ptr.Solver(problem, st)
    qp = bool(s.subproblem.cvx.is_qp())
    s.solve(constants=constants)
    warm = [s.solve(constants=constants) for _ in range(repeats)]
    times = [r.timings["total"] for r in warm]
    r = warm[sorted(range(repeats), key=lambda i: times[i])[repeats // 2]]
    h = r.history
    return {
        "status": r.status.label,
        "iterations": r.iterations,
        "cost": r.cost,
        "tf": r.tf,
        "warm_solve_s": statistics.median(times),
        "per_subproblem_ms": 1e3 * float(np.mean([x.t_solve for x in h])),
        "backend_per_subproblem_ms": 1e3 * float(np.nanmean([x.t_solver for x in h])),
        "inaccurate_subproblems": sum(x.subproblem.name != "OPTIMAL" for x in h),
        "is_qp": qp,
    }


def main(argv: list[str] | None = None) -> None:
    import ptr

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", default=None, help="comma-separated labels (default: all)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/backends.json")
    args = parser.parse_args(argv)
    all_cases = cases()
    labels = args.cases.split(",") if args.cases else list(all_cases)
    # Clarabel twice: its rows assembled directly (the default, ptr.assembly) and all through CVXPY,
    # as the other backends always are.
    variants = [("CLARABEL", {}, True), ("CLARABEL", {}, False)]
    for name in ("OSQP", "SCS", "ECOS"):
        variants.append((name, {}, False))
        if name in TIGHT:
            variants.append((name, TIGHT[name], False))
    rows = []
    for label in labels:
        problem, settings, constants = all_cases[label]()
        for name, options, direct in variants:
            solver = ptr.ConvexSolver[name]
            if not solver.available():
                continue
            tag = name + (" tight" if options else "") + (" cvxpy" if name == "CLARABEL" and not direct else "")
            if name == "OSQP":
                probe = ptr.Solver(problem, dataclasses.replace(settings, verbose=False))
                if not probe.subproblem.cvx.is_qp():
                    rows.append({"case": label, "backend": tag, "status": "not a QP"})
                    continue
            try:
                row = run(problem, settings, constants, solver, options, args.repeats, direct)
            except Exception as err:  # a backend that cannot take the problem at all
                row = {"status": f"error: {type(err).__name__}: {err}"[:80]}
            rows.append({"case": label, "backend": tag, **row})
            print(f"done {label} {tag}", flush=True)
    header = (f"{'case':58s} {'backend':13s} {'status':>15s} {'iters':>5s} {'cost':>12s} {'warm ms':>9s} "
              f"{'ms/subpb':>8s} {'backend':>8s} {'inacc':>5s}")
    print(header)
    print("-" * len(header))
    last = None
    for r in rows:
        label = r["case"] if r["case"] != last else ""
        last = r["case"]
        if "iterations" not in r:
            print(f"{label:58s} {r['backend']:13s} {r['status']:>15s}")
            continue
        print(f"{label:58s} {r['backend']:13s} {r['status'][:15]:>15s} {r['iterations']:5d} {r['cost']:12.6f} "
              f"{1e3 * r['warm_solve_s']:9.1f} {r['per_subproblem_ms']:8.2f} {r['backend_per_subproblem_ms']:8.2f} "
              f"{r['inaccurate_subproblems']:5d}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, json.dumps({"machine_cores": os.cpu_count(), "rows": rows}, indent=1))
    cats = list(dict.fromkeys(r["case"] for r in rows))
    tags = list(dict.fromkeys(r["backend"] for r in rows))

    def col(key: str, tag: str) -> list:
        by = {r["case"]: r.get(key) for r in rows if r["backend"] == tag and r.get("status") == "converged"}
        return [by.get(c) for c in cats]

    bar_chart(args.out.with_suffix(".png"), "PTR with each convex backend (converged runs only)", cats,
              [("warm solve [s]", {t: col("warm_solve_s", t) for t in tags}, True),
               ("ms per subproblem", {t: col("per_subproblem_ms", t) for t in tags}, True),
               ("PTR iterations", {t: col("iterations", t) for t in tags}, True)])
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
