"""The reference mission's sorties (Algorithm 1 steps 3-4) on 1 and on more processes.

    python -m benchmarks.sortie_parallel [--workers 1,2] [--scenario TOML] [--out FILE.json]

Plans the UGV once, then runs :func:`problems.monitoring.mission.plan_sorties`
with each worker count in turn: wall seconds (the workers' start-up and their
solvers' compilation included), the sum of the sorties' own seconds, and
whether every sortie's flights equal bit for bit those of the first run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from benchmarks._results import write_results

ROOT = Path(__file__).resolve().parent.parent


def same_flights(a, b) -> bool:
    """Whether two sorties' launch and recovery flights are equal bit for bit."""
    return all(
        np.array_equal(getattr(getattr(a, leg).trajectory, name), getattr(getattr(b, leg).trajectory, name))
        for leg in ("launch", "recovery") for name in ("t", "X", "U")
    )


def main() -> None:
    """The command line (see the module docstring)."""
    from problems.monitoring.mission import plan_sorties, plan_ugv
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import load_scenario
    from problems.monitoring.uav import CASE_STUDY

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts (default 1,2)")
    parser.add_argument("--scenario", default=str(CASE_STUDY))
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/sortie_parallel.json")
    args = parser.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    scenario = load_scenario(args.scenario)
    law = recovery_law(scenario.uav)
    ugv = plan_ugv(scenario, law)
    rows, first = [], None
    for workers in counts:
        t0 = time.perf_counter()
        sorties = plan_sorties(scenario, law, ugv, workers=workers)
        wall = time.perf_counter() - t0
        first = first or sorties
        rows.append({
            "workers": workers, "wall_s": wall, "sorties": len(sorties),
            "sortie_s_sum": float(sum(s.solve_s for s in sorties)),
            "sortie_s_median": float(np.median([s.solve_s for s in sorties])),
            "same_as_first": all(same_flights(a, b) for a, b in zip(first, sorties, strict=True)),
        })
        print(f"{workers} worker(s): {wall:.1f} s wall for {len(sorties)} sorties (their own seconds: "
              f"{rows[-1]['sortie_s_sum']:.1f} in all, median {rows[-1]['sortie_s_median']:.2f}); "
              f"same flights as the first run: {rows[-1]['same_as_first']}", flush=True)
    write_results(args.out, json.dumps({"scenario": scenario.name, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
