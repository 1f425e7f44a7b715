"""PTR iterations and convex solves of every sortie of one mission, one after another.

    python -m benchmarks.sortie_iterations [SCENARIO] [--memory M] [--ugv-cache FILE] [--out FILE]

Plans the UGV (26) for the scenario (default: the reference) once, or loads
it from ``--ugv-cache`` (written there when missing), then each target's
recovery (28) and launch (29) with :class:`problems.monitoring.mission.SortiePlanner`,
in visiting order, and prints per sortie the iterations, whether PTR's
solution is used, the launch and recovery times and energies, and the
totals with the count of convex solves (a second-order correction is one
more). ``--memory`` sets ``ptr.TrustRegion.memory`` for both sortie solvers
(default: the shipped settings), to compare the monotone test (0) with the
non-monotone one on the same flights. Used for benchmarks/README.md section 17.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "problems/monitoring/scenarios/paper_case_study.toml"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", type=Path, default=REFERENCE)
    parser.add_argument("--memory", type=int, default=None, help="TrustRegion.memory of the sorties' PTR")
    parser.add_argument("--ugv-cache", type=Path, default=None, help="pickle of the UGV plan (reused if present)")
    parser.add_argument("--out", type=Path, default=None, help="JSON of the per-sortie rows")
    args = parser.parse_args(argv)

    from problems.monitoring import mission
    from problems.monitoring.launch import LaunchPlanner
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.recovery import SORTIE_SETTINGS, RecoveryPlanner
    from problems.monitoring.scenario import load_scenario
    from ptr import subproblem

    scenario = load_scenario(args.scenario)
    law = recovery_law(scenario.uav)
    if args.ugv_cache is not None and args.ugv_cache.exists():
        ugv = pickle.loads(args.ugv_cache.read_bytes())
    else:
        ugv = mission.plan_ugv(scenario, law)
        if args.ugv_cache is not None:
            args.ugv_cache.write_bytes(pickle.dumps(ugv))
    settings = SORTIE_SETTINGS
    if args.memory is not None:
        settings = dataclasses.replace(settings, trust_region=dataclasses.replace(settings.trust_region,
                                                                                 memory=args.memory))
    w_tr, w_er = scenario.recovery_weights
    w_tl, w_el = scenario.launch_weights
    planner = mission.SortiePlanner(scenario, law, ugv,
                                    recovery=RecoveryPlanner(law, w_time=w_tr, w_energy=w_er, settings=settings))
    planner.launch = LaunchPlanner(scenario.uav, horizon=float(ugv.t[-1]) + 1.0, w_time=w_tl, w_energy=w_el,
                                   settings=settings)

    solves = 0
    solve = subproblem.Subproblem.solve

    def counted(self: subproblem.Subproblem) -> object:
        nonlocal solves
        solves += 1
        return solve(self)

    subproblem.Subproblem.solve = counted  # type: ignore[method-assign]
    rows = []
    t0 = time.perf_counter()
    try:
        for task in mission.sortie_tasks(scenario, ugv):
            s = planner.plan(task)
            rows.append({"target": task.target, "cluster": task.cluster, "uav": task.uav,
                         "recovery_iterations": s.recovery.iterations, "recovery_optimized": s.recovery.optimized,
                         "t_e": s.recovery.t_e, "recovery_energy": s.recovery.energy,
                         "launch_iterations": s.launch.iterations, "launch_optimized": s.launch.optimized,
                         "t_l": s.launch.t_l, "t_b": s.launch.t_b, "launch_energy": s.launch.energy,
                         "seconds": s.solve_s})
    finally:
        subproblem.Subproblem.solve = solve  # type: ignore[method-assign]
    wall = time.perf_counter() - t0
    print(f"{'target':>6} {'rec it':>6} {'rec':>4} {'t_e':>10} {'launch it':>9} {'lau':>4} {'t_b':>10} {'E_l':>9}")
    for r in rows:
        print(f"{r['target']:6d} {r['recovery_iterations']:6d} {'opt' if r['recovery_optimized'] else 'lin':>4} "
              f"{r['t_e']:10.4f} {r['launch_iterations']:9d} {'opt' if r['launch_optimized'] else 'bak':>4} "
              f"{r['t_b']:10.4f} {r['launch_energy']:9.2f}")
    rec = sum(r["recovery_iterations"] for r in rows)
    lau = sum(r["launch_iterations"] for r in rows)
    print(f"{len(rows)} sorties: recovery iterations {rec}, launch iterations {lau}, convex solves {solves}, "
          f"{sum(r['recovery_optimized'] for r in rows)} recoveries and {sum(r['launch_optimized'] for r in rows)} "
          f"launches optimized, {wall:.1f} s one after another (memory "
          f"{settings.trust_region.memory})")
    if args.out is not None:
        args.out.write_text(json.dumps({"memory": settings.trust_region.memory, "solves": solves, "rows": rows},
                                       indent=1))


if __name__ == "__main__":
    main()
