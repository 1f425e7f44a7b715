"""Issue 14: which rows of the UGV subproblem matter, and what leaving out the others saves.

    python -m benchmarks.subproblem_rows rows [--seed S]
    python -m benchmarks.subproblem_rows screening [--seeds 1020 1021] [--reference] [--rounds 1]

``rows``: the reference UGV problem of ``plan_ugv`` (or ``random_scenario(S,
style="broad")``), solved with the shipped ``UGV_SETTINGS`` and row screening
off, every Clarabel solve recorded: per block of rows (the direct rows of
:mod:`ptr.assembly` by ``RowBlock`` name, CVXPY's own rows by cone) the row
count, and, at each solve's solution, how many inequality rows are inactive
by a margin (slack ``s_i`` over the row's coefficient norm ``||a_i||_2``,
i.e. the distance of the solution from the row's hyperplane in scaled
variables, above 1e-3, 1e-2, 1e-1), and how many the step itself could not
have reached (slack at the reference above ``sum_j |a_ij| |dz_j|``, ``dz``
the solve's own step). Also Clarabel's CPU seconds (setup and solve) against
the rows it was given.

``screening``: the same UGV plans (the reference with ``--reference``, the
broad seeds given) with ``Settings.screen_rows`` on and off, each in its own
process, alternately ``--rounds`` times: iterations, T_f, ms per iteration,
Clarabel CPU ms per solve, rows per solve, re-solves, and the ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time

import numpy as np

SCENARIO = "/work/shared/scenarios/paper_case_study.toml"
THRESHOLDS = (1e-3, 1e-2, 1e-1)


def _scenario(seed: int | None):
    from problems.monitoring.scenario import load_scenario

    if seed is None:
        path = SCENARIO if os.path.exists(SCENARIO) else "problems/monitoring/scenarios/paper_case_study.toml"
        return load_scenario(path)
    from problems.monitoring.generate import random_scenario

    return random_scenario(seed, style="broad")[0]


class _Recorder:
    """Wraps Clarabel's solver object (CPU time of setup and solve, the data
    and the solution of every solve) and ``Subproblem.update`` (the reference)."""

    def __init__(self, keep_data: bool) -> None:
        import clarabel

        from ptr.subproblem import Subproblem

        self.solves: list[dict] = []
        self.ref = None
        rec = self
        solver_class, update = clarabel.DefaultSolver, Subproblem.update

        def recorded_update(sub, model, ref_h, *args, **kwargs):
            rec.ref = tuple(np.array(a, float) for a in ref_h)
            return update(sub, model, ref_h, *args, **kwargs)

        class Timed:
            def __init__(self, P, q, A, b, cones, settings) -> None:
                c0 = time.process_time()
                self._solver = solver_class(P, q, A, b, cones, settings)
                self.setup = time.process_time() - c0
                self.data = (A, b, cones, P, q, settings) if keep_data else None
                self.rows = A.shape[0]

            def solve(self):
                c0 = time.process_time()
                out = self._solver.solve()
                entry = {"setup": self.setup, "solve": time.process_time() - c0, "rows": self.rows}
                if self.data is not None:
                    entry.update(A=self.data[0], b=self.data[1], cones=self.data[2], P=self.data[3], q=self.data[4],
                                 settings=self.data[5], x=np.array(out.x), s=np.array(out.s), ref=rec.ref)
                rec.solves.append(entry)
                return out

        clarabel.DefaultSolver = Timed
        Subproblem.update = recorded_update
        self.close = lambda: (setattr(clarabel, "DefaultSolver", solver_class),
                              setattr(Subproblem, "update", update))


def _ref_vector(sub, ref_h, n: int) -> np.ndarray:
    """The scaled reference as CVXPY's primal vector (zero outside X, U, s, p)."""
    import cvxpy as cp

    data, _, _ = sub.cvx.get_problem_data(sub.settings.solver.value)
    cols = data[cp.settings.PARAM_PROB].var_id_to_col
    x = np.zeros(n)
    for var, value in zip((sub.Xh, sub.Uh, sub.sh, sub.ph), ref_h, strict=True):
        if var is not None:
            x[cols[var.id]:cols[var.id] + var.size] = np.ravel(value, order="F")
    return x


def rows_table(seed: int | None) -> dict:
    """The ``rows`` measurement (see the module docstring)."""
    import ptr
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.ugv import UGV_SETTINGS, ugv_problem, window_layout

    scenario = _scenario(seed)
    law = recovery_law(scenario.uav)
    problem = ugv_problem(scenario, law, window_layout(scenario, law))
    settings = dataclasses.replace(UGV_SETTINGS, **({"screen_rows": False} if _has_screening() else {}))
    solver = ptr.Solver(problem, settings)
    rec = _Recorder(keep_data=True)
    result = solver.solve()
    sub = solver.subproblem
    blocks = sub.rows.blocks
    n_eq = sum(b.rows for b in blocks if b.equality)
    n_in = sum(b.rows for b in blocks if not b.equality)
    stats: dict[str, dict] = {}
    for entry in rec.solves:
        A, b, cones = entry["A"], entry["b"], entry["cones"]
        A = sp_csr(A)
        sizes = [(type(c).__name__, int(c.dim) if hasattr(c, "dim") else _cone_dim(c)) for c in cones]
        z_cvx = sizes[0][1] - n_eq if sizes and sizes[0][0] == "ZeroConeT" else 0
        n_nonneg = next((d for name, d in sizes if name == "NonnegativeConeT"), 0)
        # Row ranges: direct equalities, CVXPY zero, direct inequalities, CVXPY nonneg, CVXPY other cones.
        ranges, row = [], 0
        for blk in (b for b in blocks if b.equality):
            ranges.append((blk.name, row, row + blk.rows, False))
            row += blk.rows
        ranges.append(("CVXPY zero cone", row, row + z_cvx, False))
        row += z_cvx
        for blk in (b for b in blocks if not b.equality):
            ranges.append((blk.name, row, row + blk.rows, True))
            row += blk.rows
        ranges.append(("CVXPY nonnegative cone", row, row + n_nonneg - n_in, True))
        row += n_nonneg - n_in
        other: dict[str, int] = {}
        for name, d in sizes:
            if name not in ("ZeroConeT", "NonnegativeConeT"):
                other[name] = other.get(name, 0) + d
        for name, d in other.items():
            ranges.append((f"CVXPY {name}", row, row + d, False))
            row += d
        assert row == A.shape[0], (row, A.shape)
        norms = np.sqrt(np.asarray(A.multiply(A).sum(axis=1)).ravel())
        x_ref = _ref_vector(sub, entry["ref"], A.shape[1])
        slack_ref = b - A @ x_ref
        dz = np.abs(entry["x"] - x_ref)
        reach = abs(A) @ dz
        for name, lo, hi, inequality in ranges:
            st = stats.setdefault(name, {"rows": hi - lo, "inequality": inequality, "solves": 0,
                                         **{f"inactive>{t:g}": 0.0 for t in THRESHOLDS}, "unreachable": 0.0})
            st["solves"] += 1
            if not inequality or hi == lo:
                continue
            dist = entry["s"][lo:hi] / np.maximum(norms[lo:hi], 1e-300)
            for t in THRESHOLDS:
                st[f"inactive>{t:g}"] += float(np.mean(dist > t))
            st["unreachable"] += float(np.mean(slack_ref[lo:hi] > reach[lo:hi]))
    for st in stats.values():
        for key in [*(f"inactive>{t:g}" for t in THRESHOLDS), "unreachable"]:
            st[key] = st[key] / st["solves"] if st["inequality"] else None
    rec.close()
    times = [(e["rows"], e["setup"], e["solve"]) for e in rec.solves]
    timing = time_vs_rows(rec.solves[len(rec.solves) // 2], n_eq, n_in)
    return {"scenario": "reference" if seed is None else f"broad-{seed}", "iterations": result.iterations,
            "T_f": float(result.tf), "status": result.status.label, "solves": len(rec.solves), "blocks": stats,
            "clarabel_ms_setup": 1e3 * float(np.mean([t[1] for t in times])),
            "clarabel_ms_solve": 1e3 * float(np.mean([t[2] for t in times])), "rows_per_solve": times[0][0],
            "time_vs_rows": timing}


def time_vs_rows(entry: dict, n_eq: int, n_in: int, repeats: int = 3) -> list[dict]:
    """Clarabel's CPU ms (setup + solve, least of ``repeats``) on one recorded
    solve with a growing share of its inactive direct inequality rows (distance
    above 1e-3) left out, farthest first; each with the row's buffer column and
    its row ``-zeta <= 0`` kept, and left out with it."""
    import clarabel
    import scipy.sparse as sp

    A, b, cones, P, q, settings = (entry[k] for k in ("A", "b", "cones", "P", "q", "settings"))
    A = sp.csr_array(A)
    z = cones[0].dim if isinstance(cones[0], clarabel.ZeroConeT) else 0
    norms = np.sqrt(np.asarray(A.multiply(A).sum(axis=1)).ravel())
    lo, hi = z, z + n_in
    dist = entry["s"][lo:hi] / np.maximum(norms[lo:hi], 1e-300)
    order = np.argsort(-dist)
    inactive = int(np.sum(dist > 1e-3))
    Acsc = sp.csc_array(A)
    single = {int(A.indices[A.indptr[r]]): r for r in np.flatnonzero(np.diff(A.indptr) == 1) if r >= hi}
    nn = next(i for i, c in enumerate(cones) if isinstance(c, clarabel.NonnegativeConeT))
    out = []
    for share in (0.0, 0.25, 0.5, 0.75, 1.0):
        drop_rows = lo + order[:round(share * inactive)]
        for with_buffers in (False, True):
            if share == 0.0 and with_buffers:
                continue
            rows = np.ones(A.shape[0], bool)
            rows[drop_rows] = False
            cols = np.ones(A.shape[1], bool)
            if with_buffers:
                for r in drop_rows:
                    for c in A.indices[A.indptr[r]:A.indptr[r + 1]]:
                        if Acsc.indptr[c + 1] - Acsc.indptr[c] == 2 and int(c) in single:
                            cols[c], rows[single[int(c)]] = False, False
            cones_r = list(cones)
            cones_r[nn] = clarabel.NonnegativeConeT(cones[nn].dim - int((~rows).sum()))
            P_r = sp.csc_array(sp.csc_array(P)[cols][:, cols])
            A_r = sp.csc_array(A[rows][:, cols])
            best, it = np.inf, 0
            for _ in range(repeats):
                c0 = time.process_time()
                sol = clarabel.DefaultSolver(P_r, q[cols], A_r, b[rows], cones_r, settings).solve()
                best, it = min(best, time.process_time() - c0), sol.iterations
            out.append({"left_out": int(drop_rows.size), "buffers_too": with_buffers, "rows": int(rows.sum()),
                        "columns": int(cols.sum()), "ms": 1e3 * best, "clarabel_iterations": it,
                        "status": str(sol.status)})
    return out


def sp_csr(A):
    import scipy.sparse as sp

    return sp.csr_array(A)


def _cone_dim(cone) -> int:
    for attr in ("dim", "n"):
        if hasattr(cone, attr):
            return int(getattr(cone, attr))
    text = repr(cone)
    digits = "".join(ch if ch.isdigit() else " " for ch in text).split()
    return int(digits[0])


def _has_screening() -> bool:
    import ptr

    return any(f.name == "screen_rows" for f in dataclasses.fields(ptr.Settings))


def screening_case(seed: int | None, screen: bool) -> dict:
    """One UGV plan with screening ``screen``: its numbers (this process)."""
    import ptr
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.ugv import UGV_SETTINGS, ugv_problem, window_layout

    scenario = _scenario(seed)
    law = recovery_law(scenario.uav)
    problem = ugv_problem(scenario, law, window_layout(scenario, law))
    solver = ptr.Solver(problem, dataclasses.replace(UGV_SETTINGS, screen_rows=screen))
    rec = _Recorder(keep_data=False)
    c0, t0 = time.process_time(), time.perf_counter()
    result = solver.solve()
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    rec.close()
    sub = solver.subproblem
    n = result.iterations
    return {"scenario": "reference" if seed is None else f"broad-{seed}", "screen": screen,
            "status": result.status.label, "iterations": n, "T_f": float(result.tf), "cost": float(result.cost),
            "ms_wall_per_iteration": 1e3 * wall / n, "ms_cpu_per_iteration": 1e3 * cpu / n,
            "clarabel_solves": len(rec.solves),
            "clarabel_cpu_ms_per_iteration": 1e3 * sum(e["setup"] + e["solve"] for e in rec.solves) / n,
            "rows_per_solve": float(np.mean([e["rows"] for e in rec.solves])),
            "subproblem_solves": getattr(sub, "screen_stats", {}).get("solves"),
            "re_solves": getattr(sub, "screen_stats", {}).get("re_solves")}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("rows")
    r.add_argument("--seed", type=int)
    s = sub.add_parser("screening")
    s.add_argument("--seeds", type=int, nargs="*", default=[])
    s.add_argument("--reference", action="store_true")
    s.add_argument("--rounds", type=int, default=1)
    s.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.cmd == "rows":
        out = rows_table(args.seed)
        print(json.dumps({k: v for k, v in out.items() if k != "blocks"}))
        head = f"{'block':<34} {'rows':>6} " + " ".join(f"{'d>' + format(t, 'g'):>8}" for t in THRESHOLDS) + \
            f" {'unreach':>8}"
        print(head)
        for name, st in out["blocks"].items():
            frac = " ".join(f"{100 * st[f'inactive>{t:g}']:7.1f}%" if st["inequality"] else f"{'':>8}"
                            for t in THRESHOLDS)
            un = f"{100 * st['unreachable']:7.1f}%" if st["inequality"] else ""
            print(f"{name:<34} {st['rows']:>6} {frac} {un:>8}")
        print("| direct rows left out | buffers too | rows | columns | Clarabel CPU ms | iterations |")
        print("| ---: | --- | ---: | ---: | ---: | ---: |")
        for t in out["time_vs_rows"]:
            print(f"| {t['left_out']} | {'yes' if t['buffers_too'] else 'no'} | {t['rows']} | {t['columns']} "
                  f"| {t['ms']:.1f} | {t['clarabel_iterations']} |")
        return 0
    if args.case:
        seed, screen = args.case.split(",")
        print(json.dumps(screening_case(None if seed == "ref" else int(seed), screen == "1")))
        return 0
    cases = (["ref"] if args.reference else []) + [str(x) for x in args.seeds]
    rows: dict[tuple[str, bool], list[dict]] = {}
    for _ in range(args.rounds):
        for case in cases:
            for screen in (False, True):
                proc = subprocess.run([sys.executable, "-m", "benchmarks.subproblem_rows", "screening",
                                       "--case", f"{case},{int(screen)}"], capture_output=True, text=True)
                if proc.returncode:
                    print(proc.stderr[-2000:])
                    return 1
                rows.setdefault((case, screen), []).append(json.loads(proc.stdout.strip().splitlines()[-1]))
                print(json.dumps(rows[(case, screen)][-1]), flush=True)
    print("| scenario | iterations off / on | T_f off / on [s] | CPU ms / iteration off / on (ratio) "
          "| Clarabel CPU ms / iteration off / on (ratio) | rows per Clarabel solve off / on | re-solves |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for case in cases:
        off = min(rows[(case, False)], key=lambda r: r["ms_cpu_per_iteration"])
        on = min(rows[(case, True)], key=lambda r: r["ms_cpu_per_iteration"])
        print(f"| {off['scenario']} | {off['iterations']} / {on['iterations']} | {off['T_f']:.2f} / {on['T_f']:.2f} "
              f"| {off['ms_cpu_per_iteration']:.0f} / {on['ms_cpu_per_iteration']:.0f} "
              f"({on['ms_cpu_per_iteration'] / off['ms_cpu_per_iteration']:.2f}) "
              f"| {off['clarabel_cpu_ms_per_iteration']:.0f} / {on['clarabel_cpu_ms_per_iteration']:.0f} "
              f"({on['clarabel_cpu_ms_per_iteration'] / off['clarabel_cpu_ms_per_iteration']:.2f}) "
              f"| {off['rows_per_solve']:.0f} / {on['rows_per_solve']:.0f} | {on['re_solves']} of "
              f"{on['subproblem_solves']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
