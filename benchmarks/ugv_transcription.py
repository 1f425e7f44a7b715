"""The UGV transcription of problem (26), measured on one tree of the project.

    PYTHONPATH=<tree> python benchmarks/ugv_transcription.py [SCENARIO.toml ...] [--seeds 1 2 3]
                                  [--grow METRES] [--margin-zero] [--json OUT.json]

Run from a folder outside any tree (so that ``PYTHONPATH`` picks the tree
measured: this script only uses the public ``plan_ugv`` / ``ugv_problem`` and
the plan checker's ``UgvTrajectory``, present on every branch since the
continuous-time constraints). Per scenario (the reference when none is given,
and ``problems.monitoring.generate.random_scenario(seed)`` per ``--seeds``):

- the UGV solve with the shipped settings: status, iterations, seconds
  (wall and CPU, the machine being shared) to build the problem (its guess
  included), to compile the solver and to solve, ms per iteration, T_f;
- the rows of the conic problem Clarabel solves;
- the clearance of the integrated path: per obstacle, the least Euclidean
  distance [m] from the checker's re-integration (SciPy DOP853 from every
  node, ``check.UgvTrajectory``) sampled at 2000 instants per interval plus
  the integrator's steps, to the ellipse (negative: inside, by the
  checker's ``penetration_depth``), to the scenario's own obstacles.

What the old inflation of the obstacles costs, two ways: ``--grow M`` plans
with every semi-axis grown by ``M`` metres (on this branch: the old margin,
110.4 m on the reference); ``--margin-zero`` sets the tree's
``ugv.obstacle_margin`` to 0 (on a tree whose ``ugv_problem`` inflates by it:
the keep-outs at its points between the nodes, uninflated, with no
guarantee between them).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time

import numpy as np


def ellipse_distance(ob, p: np.ndarray, samples: int = 200_000) -> float:
    """Least distance [m] from the points ``p[n, 2]`` to the ellipse ``ob``
    (negative: the deepest penetration), by a dense boundary polygon
    (spacing below 0.05 m for semi-axes up to 1.5 km: the nearest vertex is
    within 1e-3 m of the nearest boundary point's distance)."""
    from problems.monitoring.check import penetration_depth

    depth = penetration_depth(ob, p)
    if np.any(depth > 0):
        return -float(np.max(depth))
    c, s = math.cos(ob.angle), math.sin(ob.angle)
    phi = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    a, b = ob.semi_axes
    loc = np.column_stack([a * np.cos(phi), b * np.sin(phi)])
    bnd = ob.center + loc @ np.array([[c, s], [-s, c]])
    # only the points near the ellipse matter: its level below (1 + 500 m / min axis)^2
    lv = ob.level(p)
    near = p[lv < (1.0 + 2000.0 / min(a, b)) ** 2]
    if near.size == 0:
        near = p[np.argsort(lv)[:50]]
    best = math.inf
    for chunk in np.array_split(near, max(1, near.shape[0] // 200)):
        d = np.linalg.norm(chunk[:, None, :] - bnd[None, ::50, :], axis=-1)
        # refine around the coarse nearest vertex of each point
        j = np.argmin(d, axis=1) * 50
        idx = (j[:, None] + np.arange(-60, 61)[None, :]) % samples
        fine = np.linalg.norm(chunk[:, None, :] - bnd[idx], axis=-1)
        best = min(best, float(np.min(fine)))
    return best


def measure(scenario, label: str, grow: float = 0.0) -> dict:
    import ptr
    from problems.monitoring.check import UgvTrajectory
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.ugv import UGV_SETTINGS, ugv_problem, window_layout

    law = recovery_law(scenario.uav)
    true_obstacles = scenario.obstacles
    if grow:
        scenario = dataclasses.replace(scenario, obstacles=tuple(
            dataclasses.replace(ob, semi_axes=np.asarray(ob.semi_axes, float) + grow) for ob in scenario.obstacles))
    layout = window_layout(scenario, law)
    t0, c0 = time.perf_counter(), time.process_time()
    problem = ugv_problem(scenario, law, layout)
    guess_s, guess_cpu = time.perf_counter() - t0, time.process_time() - c0
    solver = ptr.Solver(problem, UGV_SETTINGS)
    compile_s, compile_cpu = time.perf_counter() - t0 - guess_s, time.process_time() - c0 - guess_cpu
    sub = solver.subproblem
    data, _, _ = sub.cvx.get_problem_data(solver.settings.solver.value)
    rows = int(data["A"].shape[0]) + (sub.rows.n_eq + sub.rows.n_ineq if getattr(sub, "rows", None) is not None else 0)
    t1, c1 = time.perf_counter(), time.process_time()
    result = solver.solve()
    solve_s, solve_cpu = time.perf_counter() - t1, time.process_time() - c1
    traj = UgvTrajectory(result.t, result.X, result.U[:, :2], scenario.ugv_wheelbase)  # (a, delta): not mu
    clearance = []
    if true_obstacles:
        pts = np.vstack([traj.interval_samples(k, 2000)[1][:, :2] for k in range(scenario.N)])
        clearance = [round(ellipse_distance(ob, pts), 3) for ob in true_obstacles]
    return {
        "case": label,
        "N": scenario.N,
        "obstacles": len(scenario.obstacles),
        "status": result.status.name,
        "iterations": result.iterations,
        "problem_s": round(guess_s, 2),
        "problem_cpu_s": round(guess_cpu, 2),
        "compile_s": round(compile_s, 2),
        "compile_cpu_s": round(compile_cpu, 2),
        "solve_s": round(solve_s, 2),
        "solve_cpu_s": round(solve_cpu, 2),
        "ms_per_iteration": round(1e3 * solve_s / max(result.iterations, 1), 1),
        "cpu_ms_per_iteration": round(1e3 * solve_cpu / max(result.iterations, 1), 1),
        "tf": round(result.tf, 2),
        "conic_rows": rows,
        "clearance_m": clearance,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenarios", nargs="*")
    ap.add_argument("--seeds", type=int, nargs="*", default=[])
    ap.add_argument("--grow", type=float, default=0.0, help="grow every obstacle's semi-axes by this [m]")
    ap.add_argument("--margin-zero", action="store_true", help="the tree's ugv.obstacle_margin set to 0")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    if args.margin_zero:
        import problems.monitoring.ugv as ugv_module

        ugv_module.obstacle_margin = lambda *a, **k: 0.0
    from problems.monitoring.generate import random_scenario
    from problems.monitoring.scenario import load_scenario
    from problems.monitoring.uav import CASE_STUDY

    cases = [(load_scenario(p), str(p)) for p in (args.scenarios or ([] if args.seeds else [CASE_STUDY]))]
    cases += [(random_scenario(s)[0], f"seed {s}") for s in args.seeds]
    rows = []
    for scenario, label in cases:
        row = measure(scenario, label + (f", obstacles grown by {args.grow:g} m" if args.grow else "")
                      + (", obstacle_margin = 0" if args.margin_zero else ""), args.grow)
        print(json.dumps(row), flush=True)
        rows.append(row)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
