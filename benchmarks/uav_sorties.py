"""UAV recovery (28) and launch (29) sorties with the case-study parameters.

    python -m benchmarks.uav_sorties [--repeats 5] [--sweep 24] [--out benchmarks/results/uav_sorties.json]

* recovery from the border of R_K(p_m, gamma_max): T_rec vs the optimized
  recovery time, the linear law's energy vs the optimized one, iterations,
  warm solve time (median of ``--repeats``, after JIT and CVXPY compilation);
* a sweep of ``--sweep`` rendezvous points (half on the border of R_K, half
  inside): how often PTR converges (else the plan uses the linear law), and
  the iterations and times;
* a launch from a UGV on a straight line at 10 m/s, with the case study's
  weights (w_e^l = 0) and with w_e^l = 0.01, and sweeps of ``--sweep``
  launches toward targets ahead of the UGV on three tracks at 10 m/s: the
  straight line, a circle arc of radius 1500 m, and 90-degree turns of radius
  400 m every 400 s, alternately left and right: how often PTR converges and
  its solution is used (else the plan uses the certified backup flight), the
  iterations, the times, and how much later the backup would arrive.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from benchmarks._results import bar_chart, write_results
from problems.monitoring.launch import LaunchPlanner, hermite
from problems.monitoring.reachable import recovery_law
from problems.monitoring.recovery import RecoveryPlanner
from problems.monitoring.uav import case_study_uav


def bench_recovery(repeats: int, sweep: int) -> dict:
    uav = case_study_uav()
    t0 = time.perf_counter()
    law = recovery_law(uav)
    t_sdp = time.perf_counter() - t0
    t0 = time.perf_counter()
    planner = RecoveryPlanner(law)
    t_build = time.perf_counter() - t0
    p_m, gamma = np.array([3000.0, 2000.0]), uav.gamma_max
    p_r = law.border_point(p_m, gamma, [1.0, 0.35], frac=1.0 - 1e-6)
    planner.plan(p_m, p_r, 5000.0, gamma)  # the first solve, not timed
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = planner.plan(p_m, p_r, 5000.0, gamma)
        times.append(time.perf_counter() - t0)
    rng = np.random.default_rng(0)
    rows = []
    for i in range(sweep):
        d = rng.normal(size=2)
        frac = 1.0 - 1e-6 if i % 2 == 0 else rng.uniform(0.05, 0.95)
        t0 = time.perf_counter()
        pl = planner.plan(p_m, law.border_point(p_m, gamma, d, frac), 5000.0, gamma)
        rows.append({"frac": frac, "optimized": pl.optimized, "iterations": pl.iterations,
                     "seconds": time.perf_counter() - t0, "T": pl.t_r - pl.t_e, "energy": pl.energy,
                     "energy_linear": float(pl.linear.E[-1])})
    opt = [r for r in rows if r["optimized"]]
    return {
        "sdp_s": t_sdp,
        "build_s": t_build,
        "border": {
            "T_rec": law.T_rec,
            "T_optimized": plan.t_r - plan.t_e,
            "energy_linear": float(plan.linear.E[-1]),
            "energy_optimized": plan.energy,
            "optimized": plan.optimized,
            "iterations": plan.iterations,
            "warm_solve_s": statistics.median(times),
        },
        "sweep": {
            "count": sweep,
            "converged": len(opt),
            "iterations_median": statistics.median([r["iterations"] for r in opt]) if opt else None,
            "iterations_max": max(r["iterations"] for r in opt) if opt else None,
            "seconds_median": statistics.median([r["seconds"] for r in rows]),
            "seconds_max": max(r["seconds"] for r in rows),
            "rows": rows,
        },
    }


def bench_launch(repeats: int) -> list[dict]:
    uav = case_study_uav()
    tt = np.linspace(0.0, 4000.0, 200)
    P = np.column_stack([10.0 * tt, 0 * tt])
    V = np.column_stack([np.full_like(tt, 10.0), 0 * tt])
    out = []
    for w_e in (0.0, 0.01):
        t0 = time.perf_counter()
        planner = LaunchPlanner(uav, horizon=4000.0, w_energy=w_e)
        t_build = time.perf_counter() - t0
        planner.plan(np.array([5000.0, 800.0]), tt, P, V, 100.0, 1500.0, uav.gamma_max)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            plan = planner.plan(np.array([5000.0, 800.0]), tt, P, V, 100.0, 1500.0, uav.gamma_max)
            times.append(time.perf_counter() - t0)
        out.append({"w_energy": w_e, "build_s": t_build, "converged": plan.converged, "optimized": plan.optimized,
                    "iterations": plan.iterations,
                    "t_l": plan.t_l, "t_b": plan.t_b, "energy": plan.energy,
                    "warm_solve_s": statistics.median(times)})
    return out


#: UGV tracks of the launch sweeps (see ugv_track).
TRACKS = ("line", "arc", "turns")


def ugv_track(kind: str, horizon: float = 4000.0, samples: int = 200, speed: float = 10.0) -> tuple[np.ndarray, ...]:
    """``(t[samples], p[samples, 2], v[samples, 2])`` of a UGV at ``speed`` from
    the origin, heading along x: ``"line"``; ``"arc"``, a circle of radius
    1500 m turning left; ``"turns"``, 90-degree turns of radius 400 m every
    400 s, alternately left and right (integrated on a 0.05 s grid)."""
    t = np.linspace(0.0, horizon, samples)
    if kind == "line":
        return t, np.column_stack([speed * t, 0 * t]), np.column_stack([np.full_like(t, speed), 0 * t])
    if kind == "arc":
        R = 1500.0
        a = speed / R * t
        return t, R * np.column_stack([np.sin(a), 1 - np.cos(a)]), speed * np.column_stack([np.cos(a), np.sin(a)])
    if kind != "turns":
        raise ValueError(f"unknown track {kind!r}; known: {', '.join(TRACKS)}")
    R, period = 400.0, 400.0
    fine = np.linspace(0.0, horizon, round(horizon / 0.05) + 1)
    phase = np.mod(fine, period)
    turning = phase < np.pi / 2 * R / speed
    sign = np.where(np.floor(fine / period) % 2 == 0, 1.0, -1.0)
    rate = np.where(turning, sign * speed / R, 0.0)
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(fine))])
    vel = speed * np.column_stack([np.cos(heading), np.sin(heading)])
    pos = np.concatenate([np.zeros((1, 2)), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(fine)[:, None], axis=0)])
    return (t, np.column_stack([np.interp(t, fine, pos[:, i]) for i in range(2)]),
            np.column_stack([np.interp(t, fine, vel[:, i]) for i in range(2)]))


def launch_sweep(count: int, track: str = "line") -> dict:
    """Launches toward targets ahead of the UGV on ``track``: the target 0.5-5
    km along the UGV's path from its position at t_lo and within 1.5 km of it
    (sideways), windows of 10-25 minutes, return budgets of 2000-6000. Times
    are wall-clock per ``plan`` (guess, PTR, checks), after one untimed plan."""
    uav = case_study_uav()
    tt, P, V = ugv_track(track)
    planner = LaunchPlanner(uav, horizon=4000.0)
    rng = np.random.default_rng(3)
    cases = []
    for _ in range(count):
        t_lo = rng.uniform(0, 2000)
        t_hi = t_lo + rng.uniform(600, 1500)
        ahead = t_lo + rng.uniform(50, 500)  # 0.5-5 km at 10 m/s
        pg, vg = hermite(tt, P, V, ahead, xp=np)
        side = np.array([-vg[1], vg[0]]) / np.linalg.norm(vg)
        cases.append((pg + rng.uniform(-1500, 1500) * side, t_lo, t_hi, rng.uniform(2000, 6000)))
    if cases:
        planner.plan(cases[0][0], tt, P, V, *cases[0][1:])  # not timed
    rows = []
    for p_m, t_lo, t_hi, gamma in cases:
        t0 = time.perf_counter()
        plan = planner.plan(p_m, tt, P, V, t_lo, t_hi, gamma)
        seconds = time.perf_counter() - t0
        rows.append({"p_m": p_m.tolist(), "t_lo": t_lo, "t_hi": t_hi, "gamma": gamma, "converged": plan.converged,
                     "optimized": plan.optimized, "iterations": plan.iterations, "seconds": seconds,
                     "t_b": plan.t_b, "t_b_backup": float(plan.backup.t[-1]) if plan.backup is not None else None,
                     "message": plan.message})
    conv = [r for r in rows if r["converged"]]
    later = [r["t_b_backup"] - r["t_b"] for r in rows if r["optimized"] and r["t_b_backup"] is not None]
    return {
        "track": track,
        "count": count,
        "converged": len(conv),
        "optimized": sum(r["optimized"] for r in rows),
        "iterations_median": statistics.median([r["iterations"] for r in conv]) if conv else None,
        "iterations_max": max(r["iterations"] for r in conv) if conv else None,
        "seconds_median": statistics.median([r["seconds"] for r in rows]) if rows else None,
        "seconds_max": max(r["seconds"] for r in rows) if rows else None,
        "backup_later_median_s": statistics.median(later) if later else None,
        "backup_later_max_s": max(later) if later else None,
        "rows": rows,
    }


def _seconds(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sweep", type=int, default=24)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/uav_sorties.json"))
    args = parser.parse_args()
    rec = bench_recovery(args.repeats, args.sweep)
    lau = bench_launch(args.repeats)
    sweeps = {track: launch_sweep(args.sweep, track) for track in TRACKS}
    b = rec["border"]
    print(f"reachable-set SDP {1e3 * rec['sdp_s']:.0f} ms; recovery solver build (JIT + CVXPY) {rec['build_s']:.2f} s")
    print(f"recovery from the border of R_K: T_rec {b['T_rec']:.1f} s -> {b['T_optimized']:.1f} s; "
          f"energy {b['energy_linear']:.0f} -> {b['energy_optimized']:.0f}; optimized {b['optimized']}, "
          f"{b['iterations']} iterations, warm {1e3 * b['warm_solve_s']:.0f} ms")
    s = rec["sweep"]
    print(f"recovery sweep: {s['converged']}/{s['count']} converged; iterations median {s['iterations_median']}, "
          f"max {s['iterations_max']}; time median {1e3 * s['seconds_median']:.0f} ms, max "
          f"{1e3 * s['seconds_max']:.0f} ms")
    for r in lau:
        print(f"launch (w_e^l = {r['w_energy']:g}): converged {r['converged']}, optimized {r['optimized']}, "
              f"{r['iterations']} iterations, t_l {r['t_l']:.1f} s, t_b {r['t_b']:.1f} s, energy {r['energy']:.0f}, "
              f"warm {1e3 * r['warm_solve_s']:.0f} ms (build {r['build_s']:.2f} s)")
    for track, lsw in sweeps.items():
        if not lsw["count"]:
            continue
        print(f"launch sweep ({track}): {lsw['converged']}/{lsw['count']} converged, {lsw['optimized']} optimized "
              f"(else the backup); iterations median {lsw['iterations_median']}, max {lsw['iterations_max']}; "
              f"time median {1e3 * lsw['seconds_median']:.0f} ms, max {1e3 * lsw['seconds_max']:.0f} ms; "
              f"the backup would arrive {_seconds(lsw['backup_later_median_s'])} later (median), "
              f"{_seconds(lsw['backup_later_max_s'])} (max)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, json.dumps({"recovery": rec, "launch": lau, "launch_sweep": sweeps["line"],
                               "launch_sweeps_curved": {k: v for k, v in sweeps.items() if k != "line"}}, indent=1))
    groups = {"recoveries": rec["sweep"]["rows"], **{f"launches, {t}": v["rows"] for t, v in sweeps.items()}}
    cats = [g for g, rows in groups.items() if rows]

    def stat(key: str, fn) -> list:
        return [fn([r[key] for r in groups[g]]) for g in cats]

    bar_chart(args.out.with_suffix(".png"), f"UAV sorties, {args.sweep} per group", cats,
              [("solve [s]", {"median": stat("seconds", statistics.median), "max": stat("seconds", max)}, True),
               ("PTR iterations", {"median": stat("iterations", statistics.median),
                                   "max": stat("iterations", max)}, False),
               ("optimized (else the backup)", {"count": stat("optimized", sum)}, False)])
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
