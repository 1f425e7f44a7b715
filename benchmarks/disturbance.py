"""How many rendezvous the fixed reference plan loses when the UGV is disturbed, and how many online
re-planning saves (issue 17).

    python -m benchmarks.disturbance [--runs 10] [--seed 0] [--plan PLAN.json] [--settings none,light,...]
                                     [--replan off|on|both|ugv|uav+ugv|sides]

Plans the reference scenario once with ``ptr-mission plan`` into a temporary folder (or reads
``--plan``), then runs ``simulate_plan`` ``--runs`` times per disturbance setting (the same seeds,
so the monitoring draws are the same in every setting, and run ``r``'s UGV draws are those of run
``r`` whatever the setting's strengths). Per setting: the rendezvous lost (a recovery or energy
failure of ``ptr-mission simulate``), their fraction, the UGV's lateness, distance from the path and
arrival, the total monitoring time, the seconds taken. Prints a Markdown table.

``--replan on`` simulates with online re-planning (``simulate_plan(..., replan=ReplanSettings())``,
``ptr-mission simulate --replan``), ``both`` each setting without and then with it. Re-planned rows add
the re-plans per run, their solve time (median, max; wall seconds) and their fallbacks, and every row
the total monitoring time against the undisturbed plan's, run by run (the ``none`` setting, simulated
once for it).

``--replan ugv`` re-plans the rest of the UGV plan online (``simulate_plan(..., ugv_replan=UgvReplanSettings())``,
``ptr-mission simulate --replan ugv``), ``uav+ugv`` both sides, ``sides`` each setting fixed, UAV side, both
sides. Rows with the UGV side add its re-plans per run, how many were adopted, their solve time (median,
max; wall seconds, PTR only) and the solvers built for new shapes (count, seconds; not in the solve times).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from problems.monitoring.disturbance import Disturbance
from problems.monitoring.replan import ReplanSettings
from problems.monitoring.scenario import load_scenario
from problems.monitoring.simulate import replan_summary, simulate_plan, ugv_replan_summary
from problems.monitoring.uav import CASE_STUDY
from problems.monitoring.ugv_replan import UgvReplanSettings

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


def measure(plan: dict, name: str, disturbance: Disturbance | None, runs: int, seed: int,
            replan: ReplanSettings | None = None, undisturbed: list[float] | None = None,
            ugv_replan: UgvReplanSettings | None = None, only: list[int] | None = None) -> dict:
    """One setting's row; ``undisturbed``: the total monitoring time of each run without a disturbance."""
    scenario = load_scenario(CASE_STUDY)
    if replan is not None:  # the compiled solver (28), built once per process, is not counted in the time
        from problems.monitoring.replan import Replanner

        Replanner.of(scenario)
    if ugv_replan is not None:  # its sortie solvers too (the UGV solvers are built per shape, and counted apart)
        from problems.monitoring.ugv_replan import UgvReplanner

        UgvReplanner.of(scenario, float(plan["ugv"]["t"][-1]))
    t0 = time.perf_counter()
    report = simulate_plan(scenario, plan, runs=runs, seed=seed, trace_run=None, disturbance=disturbance,
                           replan=replan, ugv_replan=ugv_replan, only=only)
    seconds = time.perf_counter() - t0
    summary = [r for r in report.runs_summary() if only is None or r.run in only]
    ratio = (np.array([r.monitoring for r in summary]) / np.array([undisturbed[r.run] for r in summary])
             if undisturbed else None)
    sorties = sum(r.sorties for r in summary)
    lost = sum(r.lost for r in summary)
    ugv = [r.ugv for r in summary if r.ugv is not None]
    arrivals = [u.arrival for u in ugv if u.arrival is not None]
    over = [o.energy_total - scenario.uav.energy_max for o in report.outcomes
            if any(f.item == "energy" for f in o.failures)]
    # The lost sorties by cause: the launch failed (the UAV never got to its target in time, (29)), or it
    # did and the return was short of the UGV, or over E_max by less than 100 J or by more.
    causes = {"launch": 0, "recovery": 0, "energy < 100 J": 0, "energy >= 100 J": 0}
    for o in report.outcomes:
        if not o.lost:
            continue
        items = {f.item for f in o.failures}
        if "launch" in items:
            causes["launch"] += 1
        elif "recovery" in items:
            causes["recovery"] += 1
        else:
            causes["energy < 100 J" if o.energy_total - scenario.uav.energy_max < 100 else "energy >= 100 J"] += 1
    statuses: dict[str, int] = {}
    for r in report.replans:
        key = r.status.split(" (")[0] + (" -> law (27)" if r.fallback else "")
        statuses[key] = statuses.get(key, 0) + 1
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
        "monitoring_ratio_mean": float(ratio.mean()) if ratio is not None else None,
        "monitoring_ratio_min": float(ratio.min()) if ratio is not None else None,
        "replan": replan is not None,
        "replans": replan_summary(report) if replan is not None else None,
        "ugv_replan": ugv_replan is not None,
        "ugv_replans": ugv_replan_summary(report) if ugv_replan is not None else None,
        "ugv_replan_records": [vars(r) for r in report.ugv_replans],
        "lateness_runs_s": [u.lateness for u in ugv],
        "arrival_runs_s": [u.arrival for u in ugv],
        "lost_causes": causes,
        "replan_statuses": statuses,
        "monitoring_runs_s": [r.monitoring for r in report.runs_summary()],
        "lost_runs": {r.run: r.lost for r in summary},
        "seconds": seconds,
    }


def merge(paths: list[str], plan: dict) -> list[str]:
    """The Markdown rows of the ``--out`` files of chunked runs (``--chunk``), one per setting and mode: the
    rendezvous lost (by cause), the total monitoring against the undisturbed runs' (simulated here once), the UAV
    side's re-plans and the UGV side's (count, adopted, solve time median and max over all of them, solvers
    built), the lateness."""
    groups: dict[tuple, list[dict]] = {}
    for path in paths:
        for row in json.loads(Path(path).read_text()):
            groups.setdefault((row["setting"], row["replan"], row.get("ugv_replan", False)), []).append(row)
    out = ["| setting | replan | runs | rendezvous lost | lost by cause: launch / recovery / energy < 100 J / >= 100 J "
           "| monitoring mean [s] | vs undisturbed mean / min | UAV re-plans per run | UAV solve median / max [s] "
           "| UGV re-plans per run (adopted) | UGV re-plans by reason | UGV statuses | UGV solve median / max [s] "
           "| UGV solvers built (s) | lateness mean / max [s] |", "| --- " * 15 + "|"]
    base = None
    for (name, replan, ugv_replan), rows in groups.items():
        runs = sorted({int(k) for r in rows for k in r["lost_runs"]})
        if base is None:
            base = measure(plan, "none", None, rows[0]["runs"], 0)["monitoring_runs_s"]
        mon = {int(k): r["monitoring_runs_s"][int(k)] for r in rows for k in r["lost_runs"]}
        ratio = np.array([mon[k] / base[k] for k in runs])
        lost = sum(r["lost"] for r in rows)
        sorties = sum(r["sorties"] for r in rows)
        causes = {c: sum(r["lost_causes"][c] for r in rows) for c in rows[0]["lost_causes"]}
        late = [x for r in rows for x in r["lateness_runs_s"]]
        uav = "- | -"
        if replan:
            count = sum(r["replans"]["count"] for r in rows)
            uav = (f"{count / len(runs):.1f} | {np.median([r['replans']['solve_median_s'] for r in rows]):.2f} "
                   f"(chunk medians) / {max(r['replans']['solve_max_s'] for r in rows):.2f}")
        extra = "- | - | - | - | -"
        if ugv_replan:
            recs = [x for r in rows for x in r["ugv_replan_records"]]
            times = np.array([x["solve_s"] for x in recs])
            reasons: dict[str, int] = {}
            statuses: dict[str, int] = {}
            for x in recs:
                reasons[x["reason"]] = reasons.get(x["reason"], 0) + 1
                key = x["status"].split(" (")[0].split(":")[0] + (" (held)" if x.get("held") else "")
                statuses[key] = statuses.get(key, 0) + 1
            built = [x["compile_s"] for x in recs if x["compile_s"] > 0]
            extra = (f"{len(recs) / len(runs):.2f} ({sum(x['status'] == 'adopted' for x in recs)}) | "
                     f"{', '.join(f'{k} {v}' for k, v in reasons.items())} | "
                     f"{', '.join(f'{k} {v}' for k, v in statuses.items())} | "
                     + (f"{np.median(times):.2f} / {times.max():.2f}" if times.size else "- / -")
                     + f" | {len(built)} ({sum(built):.0f})")
        side = ("UAV + UGV" if ugv_replan else "UAV") if replan else ("UGV" if ugv_replan else "off")
        out.append(f"| {name} | {side} | {len(runs)} | {lost} of {sorties} ({100 * lost / max(sorties, 1):.1f} %) | "
                   f"{causes['launch']} / {causes['recovery']} / {causes['energy < 100 J']} / "
                   f"{causes['energy >= 100 J']} | {np.mean([mon[k] for k in runs]):.1f} | "
                   f"{100 * ratio.mean():.1f} % / {100 * ratio.min():.1f} % | {uav} | {extra} | "
                   f"{np.mean(late):.1f} / {np.max(late):.1f} |")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plan", default=None, help="a plan of the reference scenario (default: plan it now)")
    parser.add_argument("--settings", default=",".join(SETTINGS), help=f"comma-separated, of {', '.join(SETTINGS)}")
    parser.add_argument("--out", default=None, help="also write the rows as JSON here")
    parser.add_argument("--chunk", default=None, metavar="I/K",
                        help="simulate only the runs r with r %% K == I (to split the runs across processes; each run "
                             "is the same as in the whole set)")
    parser.add_argument("--replan", choices=("off", "on", "both", "ugv", "uav+ugv", "sides"), default="off",
                        help="simulate without online re-planning (default), with the UAV side (on), both of these, "
                             "with the UGV side (ugv), both sides (uav+ugv), or fixed, UAV side and both sides")
    parser.add_argument("--only", default=None, metavar="R,R,...",
                        help="simulate only these runs (each the same as in the whole set)")
    parser.add_argument("--merge", nargs="+", default=None, metavar="JSON",
                        help="print the merged table of these --out files (of --chunk runs) and exit")
    args = parser.parse_args(argv)
    if args.merge:
        with tempfile.TemporaryDirectory() as tmp:
            plan_path = Path(args.plan) if args.plan else reference_plan(Path(tmp) / "reference")
            print("\n".join(merge(args.merge, json.loads(plan_path.read_text()))))
        return 0
    names = args.settings.split(",")
    only = None
    if args.chunk:
        i, k = (int(x) for x in args.chunk.split("/"))
        only = [r for r in range(args.runs) if r % k == i]
    if args.only:
        only = sorted({int(x) for x in args.only.split(",")} & set(only if only is not None else range(args.runs)))
    for n in names:
        if n not in SETTINGS:
            parser.error(f"--settings: unknown setting {n!r} (known: {', '.join(SETTINGS)})")
    with tempfile.TemporaryDirectory() as tmp:
        plan_path = Path(args.plan) if args.plan else reference_plan(Path(tmp) / "reference")
        plan = json.loads(plan_path.read_text())
    rows = []
    uav, ugv = ReplanSettings(), UgvReplanSettings()
    modes = {"off": ((None, None),), "on": ((uav, None),), "both": ((None, None), (uav, None)),
             "ugv": ((None, ugv),), "uav+ugv": ((uav, ugv),),
             "sides": ((None, None), (uav, None), (uav, ugv))}[args.replan]
    undisturbed = None
    if args.replan != "off":
        base = measure(plan, "none", None, args.runs, args.seed)
        undisturbed = base["monitoring_runs_s"]
        print(f"Undisturbed: total monitoring mean {base['monitoring_mean_s']:.1f} s over {args.runs} runs", flush=True)
    print("| setting | replan | disturbance | runs | rendezvous lost | fraction | runs with a loss | failures "
          "(recovery / energy / envelope / launch) | over E_max median / max [J] | lateness mean / max [s] "
          "| off path max [m] | arrival mean [s] "
          "| monitoring mean [s] | vs undisturbed mean / min | re-plans per run | solve median / max [s] "
          "| fallbacks / late | UGV re-plans per run / adopted | UGV solve median / max [s] | UGV solvers built "
          "[s] | time [s] |")
    print("| --- " * 21 + "|")
    for n in names:
        for replan, ugv_replan in modes:
            row = measure(plan, n, SETTINGS[n], args.runs, args.seed, replan, undisturbed, ugv_replan, only)
            rows.append(row)
            f = row["failures"]
            arrival = f"{row['arrival_mean_s']:.1f}" if row["arrival_mean_s"] is not None else "-"
            vs = (f"{100 * row['monitoring_ratio_mean']:.1f} % / {100 * row['monitoring_ratio_min']:.1f} %"
                  if row["monitoring_ratio_mean"] is not None else "-")
            r = row["replans"]
            rp = (f"{r['count'] / args.runs:.1f} | {r['solve_median_s']:.3f} / {r['solve_max_s']:.3f} | "
                  f"{r['fallback']} / {r['late']}") if r else "- | - | -"
            u = row["ugv_replans"]
            up = (f"{u['count'] / args.runs:.2f} / {u['adopted']} | {u['solve_median_s']:.2f} / "
                  f"{u['solve_max_s']:.2f} | {u['compiled']} ({u['compile_s']:.0f})") if u else "- | - | -"
            side = ("UAV + UGV" if row["ugv_replan"] else "UAV") if row["replan"] else ("UGV" if row["ugv_replan"]
                                                                                           else "off")
            print(f"| {n} | {side} | {row['disturbance']} | {row['runs']} | "
                  f"{row['lost']} of {row['sorties']} | "
                  f"{100 * row['lost_fraction']:.1f} % | {row['runs_with_loss']} | {f['recovery']} / {f['energy']} / "
                  f"{f['envelope']} / {f['launch']} | {row['overspend_median_J']:.0f} / "
                  f"{row['overspend_max_J']:.0f} | {row['lateness_mean_s']:.1f} / {row['lateness_max_s']:.1f} | "
                  f"{row['off_path_max_m']:.2f} | {arrival} | {row['monitoring_mean_s']:.1f} | {vs} | {rp} | "
                  f"{up} | {row['seconds']:.0f} |", flush=True)
            print(f"  lost by cause: {row['lost_causes']}; re-plans: {row['replan_statuses']}"
                  + (f"; UGV re-plans: {u['statuses']}, by reason {u['reasons']}" if u else ""), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
