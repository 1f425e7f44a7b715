"""How many rendezvous the fixed reference plan loses when the UGV is disturbed (issue 17, first part).

    python -m benchmarks.disturbance [--runs 10] [--seed 0] [--plan PLAN.json] [--settings none,light,...]

Plans the reference scenario once with ``ptr-mission plan`` into a temporary folder (or reads
``--plan``), then runs ``simulate_plan`` ``--runs`` times per disturbance setting (the same seeds,
so the monitoring draws are the same in every setting, and run ``r``'s UGV draws are those of run
``r`` whatever the setting's strengths). Per setting: the rendezvous lost (a recovery or energy
failure of ``ptr-mission simulate``), their fraction, the UGV's lateness, distance from the path and
arrival, the total monitoring time, the seconds taken. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from problems.monitoring.disturbance import Disturbance
from problems.monitoring.scenario import load_scenario
from problems.monitoring.simulate import simulate_plan
from problems.monitoring.uav import CASE_STUDY

SETTINGS: dict[str, Disturbance | None] = {
    "none": None,
    "noise": Disturbance(speed_noise=0.02, heading_drift=2e-4),
    "lag+noise": Disturbance(speed_lag=1.0, speed_noise=0.05, heading_drift=5e-4),
    "lag+noise+stops": Disturbance(speed_lag=1.0, speed_noise=0.05, heading_drift=5e-4, stop_rate=1 / 3600,
                                   stop_mean=60.0),
    "strong": Disturbance(speed_lag=2.0, speed_noise=0.1, heading_drift=2e-3, stop_rate=2 / 3600, stop_mean=120.0),
}


def reference_plan(out: Path) -> Path:
    """``ptr-mission plan --quiet --out out`` on the reference scenario; the plan file."""
    from problems.monitoring.cli import main

    code = main(["plan", "--out", str(out), "--quiet"])
    if code != 0:
        raise SystemExit(f"ptr-mission plan exited {code}")
    return out / "plan.json"


def measure(plan: dict, name: str, disturbance: Disturbance | None, runs: int, seed: int) -> dict:
    scenario = load_scenario(CASE_STUDY)
    t0 = time.perf_counter()
    report = simulate_plan(scenario, plan, runs=runs, seed=seed, trace_run=None, disturbance=disturbance)
    seconds = time.perf_counter() - t0
    summary = report.runs_summary()
    sorties = sum(r.sorties for r in summary)
    lost = sum(r.lost for r in summary)
    ugv = [r.ugv for r in summary if r.ugv is not None]
    arrivals = [u.arrival for u in ugv if u.arrival is not None]
    over = [o.energy_total - scenario.uav.energy_max for o in report.outcomes
            if any(f.item == "energy" for f in o.failures)]
    return {
        "setting": name,
        "disturbance": disturbance.describe() if disturbance is not None else "none",
        "runs": runs, "sorties": sorties, "lost": lost, "lost_fraction": lost / max(sorties, 1),
        "runs_with_loss": sum(r.lost > 0 for r in summary),
        "failures": report.counts(),
        "monitoring_mean_s": float(np.mean([r.monitoring for r in summary])),
        "lateness_mean_s": float(np.mean([u.lateness for u in ugv])) if ugv else 0.0,
        "lateness_max_s": float(np.max([u.lateness for u in ugv])) if ugv else 0.0,
        "off_path_max_m": float(np.max([u.deviation for u in ugv])) if ugv else 0.0,
        "arrival_mean_s": float(np.mean(arrivals)) if arrivals else None,
        "not_arrived": len(ugv) - len(arrivals),
        "overspend_median_J": float(np.median(over)) if over else 0.0,
        "overspend_max_J": float(np.max(over)) if over else 0.0,
        "seconds": seconds,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plan", default=None, help="a plan of the reference scenario (default: plan it now)")
    parser.add_argument("--settings", default=",".join(SETTINGS), help=f"comma-separated, of {', '.join(SETTINGS)}")
    parser.add_argument("--out", default=None, help="also write the rows as JSON here")
    args = parser.parse_args(argv)
    names = args.settings.split(",")
    for n in names:
        if n not in SETTINGS:
            parser.error(f"--settings: unknown setting {n!r} (known: {', '.join(SETTINGS)})")
    with tempfile.TemporaryDirectory() as tmp:
        plan_path = Path(args.plan) if args.plan else reference_plan(Path(tmp) / "reference")
        plan = json.loads(plan_path.read_text())
    rows = []
    print("| setting | disturbance | runs | rendezvous lost | fraction | runs with a loss | failures "
          "(recovery / energy / envelope / launch) | over E_max median / max [J] | lateness mean / max [s] "
          "| off path max [m] | arrival mean [s] "
          "| monitoring mean [s] | time [s] |")
    print("| --- " * 13 + "|")
    for n in names:
        row = measure(plan, n, SETTINGS[n], args.runs, args.seed)
        rows.append(row)
        f = row["failures"]
        arrival = f"{row['arrival_mean_s']:.1f}" if row["arrival_mean_s"] is not None else "-"
        print(f"| {n} | {row['disturbance']} | {row['runs']} | {row['lost']} of {row['sorties']} | "
              f"{100 * row['lost_fraction']:.1f} % | {row['runs_with_loss']} | {f['recovery']} / {f['energy']} / "
              f"{f['envelope']} / {f['launch']} | {row['overspend_median_J']:.0f} / {row['overspend_max_J']:.0f} | "
              f"{row['lateness_mean_s']:.1f} / {row['lateness_max_s']:.1f} | "
              f"{row['off_path_max_m']:.2f} | {arrival} | {row['monitoring_mean_s']:.1f} | {row['seconds']:.0f} |",
              flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
