"""The UGV's driven guess alone (no solve) on generated scenarios: does it
meet the final state, are its window nodes inside their rendezvous sets, is
its path out of the obstacles?

    python -m benchmarks.ugv_guess_scan --seeds 1000:1200 [--style broad] [--workers 2]
                                        [--out benchmarks/results/ugv_guess_scan.json]

Per seed, ``ugv_guess.drive_guess(...).report`` on
``generate.random_scenario(seed, style=...)`` with the scenario's window
layout: driven or not (and why), the final state's largest error, the
largest window-node level (above 1: outside its set), the path's least
obstacle clearance [m] (below 0: inside an obstacle). The summary lists the
seeds at fault per kind. About 2.5 s per seed on this machine.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from benchmarks._results import write_results
from benchmarks._seeds import map_seeds, parse_seeds

#: A final state met to within this [m, rad, m/s] counts as met.
FINAL_TOLERANCE = 1.0


def scan_seed(seed: int, style: str = "broad") -> dict[str, Any]:
    """One row: the driven guess's report on one generated scenario."""
    from problems.monitoring.generate import random_scenario
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.ugv import window_layout
    from problems.monitoring.ugv_guess import drive_guess

    scenario = random_scenario(seed, style=style)[0]
    law = recovery_law(scenario.uav)
    layout = window_layout(scenario, law)
    report = drive_guess(scenario, law, layout.windows, layout.rendezvous).report
    clearance = report.obstacle_clearance
    return {"seed": seed, "driven": bool(report.driven), "reason": report.reason,
            "final_error": float(report.final_error), "window_level": float(report.window_level),
            "obstacle_clearance": None if math.isinf(clearance) else float(clearance)}


def summary(rows: list[dict[str, Any]]) -> dict[str, list]:
    """The seeds at fault, per kind."""
    ok = [r for r in rows if "error" not in r]
    return {
        "raised": [r["seed"] for r in rows if "error" in r],
        "not driven": [r["seed"] for r in ok if not r["driven"]],
        f"final state missed by more than {FINAL_TOLERANCE:g}": [r["seed"] for r in ok
                                                                  if r["final_error"] > FINAL_TOLERANCE],
        "window node outside its sets": [r["seed"] for r in ok if r["window_level"] > 1.0],
        "path enters an obstacle": [r["seed"] for r in ok
                                    if r["obstacle_clearance"] is not None and r["obstacle_clearance"] < 0.0],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1000:1040", help="A:B or A,B,C")
    ap.add_argument("--style", default="broad", help="generate.random_scenario's style")
    ap.add_argument("--workers", type=int, default=1, help="processes (at most 2)")
    ap.add_argument("--out", type=Path, default=None, help="write the rows and the summary as JSON")
    args = ap.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as err:
        ap.error(str(err))
    rows = map_seeds(scan_seed, seeds, workers=args.workers, style=args.style,
                     on_row=lambda r: print(json.dumps(r), flush=True))
    faults = summary(rows)
    for kind, bad in faults.items():
        print(f"{kind}: {len(bad)} of {len(rows)} {bad}")
    if args.out is not None:
        write_results(args.out, json.dumps({"rows": rows, "summary": faults}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
