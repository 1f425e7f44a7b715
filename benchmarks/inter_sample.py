"""Inter-sample safety: the UGV plan with node-only constraints (the paper's
(24)-(25)) against the continuous-time enforcement (the default).

    python -m benchmarks.inter_sample [--count 20] [--seed 0] [--out benchmarks/results/inter_sample.json]

For the reference scenario and ``--count`` generated ones, both ways:
worst obstacle penetration [m] (distance inside the true ellipse), worst
speed excess [m/s] above v_max or below 0, worst rendezvous-set excess
(relative, during the windows) on a dense SciPy integration of every
interval; T_f, PTR iterations, status and solve time.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from benchmarks._results import bar_chart, write_results
from problems.monitoring.check import penetration_depth
from problems.monitoring.generate import random_scenario
from problems.monitoring.mission import UgvPlan, integrate_interval, plan_ugv
from problems.monitoring.reachable import recovery_law
from problems.monitoring.scenario import Scenario, load_scenario
from problems.monitoring.uav import CASE_STUDY


def between_node_excess(scenario: Scenario, law, ugv: UgvPlan, samples: int = 400) -> dict:
    """Worst violations along the integrated path (0 when none), and the
    worst penetration of each obstacle (``obstacle_penetrations_m``).
    ``ugv`` needs ``t, X, U, windows, gamma`` (a :class:`UgvPlan` or alike)."""
    window_of = {}
    for c, (k1, k2) in zip(scenario.clusters, ugv.windows, strict=True):
        for k in range(k1, k2):
            window_of[k] = c
    pen, speed, rset = 0.0, 0.0, 0.0
    each = [0.0] * len(scenario.obstacles)
    for k in range(scenario.N):
        sol = integrate_interval(ugv.t, ugv.X, ugv.U, k, scenario.ugv_wheelbase)
        x = sol(np.linspace(ugv.t[k], ugv.t[k + 1], samples)).T
        speed = max(speed, float(np.max(x[:, 3] - scenario.ugv_v_max)), float(np.max(-x[:, 3])))
        for i, ob in enumerate(scenario.obstacles):
            inside = x[ob.level(x[:, :2]) < 1.0, :2]
            if inside.size:
                each[i] = max(each[i], float(np.max(penetration_depth(ob, inside))))
                pen = max(pen, each[i])
        if k in window_of:
            c = window_of[k]
            for j, q in zip(c.target_ids, c.targets, strict=True):
                d = x[:, :2] - q
                ve = np.einsum("ni,ij,nj->n", d, law.P_e[:2, :2], d) / max(ugv.gamma[j], 1e-9)
                vc = np.einsum("ni,ij,nj->n", d, law.P_c[:2, :2], d)
                rset = max(rset, float(np.max(ve)) - 1.0, float(np.max(vc)) - 1.0)
    return {"obstacle_penetration_m": pen, "speed_excess_mps": max(speed, 0.0), "rendezvous_excess_rel": max(rset, 0.0),
            "obstacle_penetrations_m": each}


def compare(name: str, scenario: Scenario) -> list[dict]:
    law = recovery_law(scenario.uav)
    rows = []
    for mode, between in (("node-only", 0), ("continuous", None)):
        t0 = time.perf_counter()
        ugv = plan_ugv(scenario, law, between_nodes=between)
        wall = time.perf_counter() - t0
        res = ugv.result
        row = {
            "scenario": name, "mode": mode, "status": res.status.label, "T_f": float(ugv.t[-1]),
            "iterations": ugv.iterations, "starts": max(1, len(ugv.attempts)), "solve_s": ugv.solve_s,
            "compile_s": ugv.compile_s,
            "wall_s": wall, **between_node_excess(scenario, law, ugv),
        }
        rows.append(row)
        print(f"{name:>20} {mode:>10} {row['status']:>15} T_f {row['T_f']:8.1f}  it {row['iterations']:4d}  "
              f"{row['solve_s']:6.1f} s  obstacle {row['obstacle_penetration_m']:7.1f} m  "
              f"speed +{row['speed_excess_mps']:6.2f} m/s  sets +{row['rendezvous_excess_rel']:7.3f}", flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/inter_sample.json"))
    args = parser.parse_args()
    rows = compare("reference", load_scenario(CASE_STUDY))
    for seed in range(args.seed, args.seed + args.count):
        rows += compare(f"random-{seed}", random_scenario(seed, style="reference")[0])
    print(summary(rows))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, json.dumps(rows, indent=1))
    names = list(dict.fromkeys(r["scenario"] for r in rows))

    def col(key: str, mode: str) -> list:
        by = {r["scenario"]: r[key] for r in rows if r["mode"] == mode}
        return [by.get(n) for n in names]

    modes = ("node-only", "continuous")
    bar_chart(args.out.with_suffix(".png"), "UGV plans re-integrated between the nodes: node-only against continuous",
              names, [("obstacle penetration [m]", {m: col("obstacle_penetration_m", m) for m in modes}, True),
                      ("speed above v_max [m/s]", {m: col("speed_excess_mps", m) for m in modes}, True),
                      ("T_f [s]", {m: col("T_f", m) for m in modes}, False)])
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")


def summary(rows: list[dict]) -> str:
    """Per mode: converged count, worst excesses, how many plans violate at all, median T_f and iterations."""
    lines = [f"{'mode':>10} {'converged':>9} {'violating':>9} {'worst obstacle m':>16} {'worst speed m/s':>15} "
             f"{'worst sets rel':>14} {'median T_f':>10} {'median iters':>12} {'median solve s':>14}"]
    for mode in ("node-only", "continuous"):
        sel = [r for r in rows if r["mode"] == mode]
        bad = [r for r in sel if r["obstacle_penetration_m"] > 1.0 or r["speed_excess_mps"] > 0.05
               or r["rendezvous_excess_rel"] > 1e-3]
        lines.append(
            f"{mode:>10} {sum(r['status'] == 'converged' for r in sel):>5}/{len(sel):<3} {len(bad):>5}/{len(sel):<3} "
            f"{max(r['obstacle_penetration_m'] for r in sel):16.1f} {max(r['speed_excess_mps'] for r in sel):15.2f} "
            f"{max(r['rendezvous_excess_rel'] for r in sel):14.4f} {np.median([r['T_f'] for r in sel]):10.1f} "
            f"{np.median([r['iterations'] for r in sel]):12.0f} {np.median([r['solve_s'] for r in sel]):14.1f}"
        )
    return "\n".join(lines) + "\n(violating: beyond the plan checker's slacks, 1 m, 0.05 m/s, 1e-3 relative)"


if __name__ == "__main__":
    main()
