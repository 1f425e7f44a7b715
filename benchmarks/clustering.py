"""Targets in, mission out: clustering and ordering time, and whole plans from flat target lists.

    python -m benchmarks.clustering timing [--reps 3] [--out benchmarks/results/clustering_timing.json]
    python -m benchmarks.clustering plan --reference [--seeds 1000:1020] [--nn] [--out DIR]
    python -m benchmarks.clustering table FILE.json          # the markdown table of a timing or plan run

``timing``: :func:`problems.monitoring.clustering.cluster_targets` plus
:func:`problems.monitoring.ordering.order_clusters` on 1 to 25 targets, two
layouts per count, the median of ``--reps`` runs after one warm-up call (the
imports and the first Clarabel/CP-SAT calls are the warm-up's):

* ``spread``: the targets of ``generate.broad_scenario_data`` draws (clusters
  of up to 5 targets in disks of 500 m, hops of 2.5-9 km, their obstacles),
  pooled over seeds 1000, 1001, ... until there are enough, the first n kept;
* ``dense``: n targets uniform in a 3 km square (many feasible groups: the
  enumeration's hard case), no obstacles.

``plan``: each scenario as a flat version-2 ``[[targets]]`` list, planned by
``plan_mission`` (``--cluster auto``) and checked (``check.check_plan``):

* ``--reference``: the reference scenario's 18 targets (clusters removed);
* ``--seeds A:B``: ``generate.broad_scenario_data(seed)`` (the broad
  generator, benchmark seeds), its clusters flattened into targets and its
  windows dropped, kept when it has 1 to 25 targets;
* ``--nn``: where the chosen order differs from the nearest-neighbour one,
  also plan that order, to compare T_f.

Writes DIR/results.json, and per scenario DIR/NAME/scenario.toml and
plan.json (so that ``ptr-mission check DIR/NAME/scenario.toml
DIR/NAME/plan.json`` re-checks it).
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._results import write_results
from benchmarks._seeds import parse_seeds

ROOT = Path(__file__).resolve().parent.parent


def flatten(data: dict[str, Any], name: str | None = None) -> dict[str, Any]:
    """A version-1 scenario dict as a version-2 ``[[targets]]`` one (windows dropped)."""
    out = copy.deepcopy(data)
    out["format"] = "ptr-mission-scenario/2"
    out["targets"] = [{"position": list(p)} for c in out.pop("clusters") for p in c["targets"]]
    if name:
        out["name"] = name
    return out


def spread_targets(n: int) -> tuple[dict[str, Any], np.ndarray]:
    """``n`` targets pooled from broad draws (seeds 1000, 1001, ...) and the first draw's scenario around them."""
    from problems.monitoring.generate import broad_scenario_data

    first = broad_scenario_data(1000)
    pts: list[list[float]] = []
    seed = 1000
    while len(pts) < n:
        d = broad_scenario_data(seed)
        offset = np.array([40000.0 * (seed - 1000), 0.0])  # side by side, never overlapping
        pts += [list(np.asarray(p) + offset) for c in d["clusters"] for p in c["targets"]]
        if seed > 1000:
            first["obstacles"] += [{**o, "center": list(np.asarray(o["center"]) + offset)} for o in d["obstacles"]]
        seed += 1
    return first, np.array(pts[:n])


def _scenario_with(base: dict[str, Any], pts: np.ndarray, count: int = 5):
    from problems.monitoring.scenario import parse_scenario

    data = flatten(base)
    data["targets"] = [{"position": [float(x), float(y)]} for x, y in pts]
    data["uav"] = {**data["uav"], "count": count}
    data["planner"] = {**data["planner"], "intervals": max(int(data["planner"]["intervals"]), 4 * len(pts) + 2)}
    # Keep only the obstacles clear of every target (the pooled draws' own obstacles are).
    return parse_scenario(data)


def timing(reps: int) -> list[dict[str, Any]]:
    from problems.monitoring.clustering import cluster_targets
    from problems.monitoring.ordering import order_clusters
    from problems.monitoring.reachable import recovery_law

    rows = []
    ref = tomllib.loads((ROOT / "problems/monitoring/scenarios/paper_case_study.toml").read_text())
    law = None
    rng = np.random.default_rng(0)
    for n in range(1, 26):
        base, spread = spread_targets(n)
        dense = rng.uniform(0.0, 3000.0, (n, 2)) + np.array([3000.0, -1500.0])
        for layout, b, pts in (("spread", base, spread), ("dense", {**ref, "obstacles": []}, dense)):
            s = _scenario_with(b, pts)
            law = law or recovery_law(s.uav)
            if law.uav != s.uav:
                law = recovery_law(s.uav)
            t_warm = time.perf_counter()
            c = cluster_targets(s, law)
            o = order_clusters(s, c.rendezvous)
            warm = time.perf_counter() - t_warm
            cl, od = [], []
            for _ in range(reps):
                t0 = time.perf_counter()
                c = cluster_targets(s, law)
                t1 = time.perf_counter()
                o = order_clusters(s, c.rendezvous)
                t2 = time.perf_counter()
                cl.append(t1 - t0)
                od.append(t2 - t1)
            rows.append({
                "n": n, "layout": layout, "obstacles": len(s.obstacles), "clusters": len(c.groups),
                "lower_bound": c.lower_bound, "optimal": c.optimal, "feasible_groups": c.feasible_groups,
                "order_method": o.method, "cluster_s": statistics.median(cl), "order_s": statistics.median(od),
                "total_s": statistics.median(a + b for a, b in zip(cl, od, strict=True)), "first_call_s": warm,
            })
            r = rows[-1]
            print(f"n {n:2d} {layout:6s} obstacles {r['obstacles']} clusters {r['clusters']:2d} "
                  f"(bound {r['lower_bound']}, optimal {r['optimal']}) groups {r['feasible_groups']:5d} "
                  f"cluster {r['cluster_s']:.3f} s order {r['order_s']:.3f} s ({r['order_method']}) "
                  f"total {r['total_s']:.3f} s", flush=True)
    return rows


def plan_one(name: str, data: dict[str, Any], out: Path, nn: bool) -> dict[str, Any]:
    from problems.monitoring.check import check_plan
    from problems.monitoring.cluster_plan import choose_clusters
    from problems.monitoring.generate import to_toml
    from problems.monitoring.inputs import plan_clusters
    from problems.monitoring.mission import plan_mission
    from problems.monitoring.plan_file import write_plan
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import ScenarioError, load_scenario

    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario.toml").write_text(to_toml(data))
    row: dict[str, Any] = {"name": name, "targets": len(data["targets"])}
    try:
        scenario = load_scenario(folder / "scenario.toml")
        law = recovery_law(scenario.uav)
        choice = choose_clusters(scenario, law)
    except ScenarioError as err:
        row.update(ok=False, error=str(err))
        print(f"{name}: rejected: {err}", flush=True)
        return row
    rec = choice.record()
    row.update(clusters=rec["count"], lower_bound=rec["count_lower_bound"], count_optimal=rec["count_optimal"],
               order=rec["order"], order_method=rec["order_method"], route_m=rec["route_length_m"],
               nn_route_m=rec["nearest_neighbour_length_m"], choose_s=rec["seconds"])
    t0 = time.perf_counter()
    try:
        mission = plan_mission(scenario, choice=choice)
    except Exception as err:  # a row of the table, not the end of the run (e.g. a launch with no feasible flight)
        row.update(ok=False, failed=f"{type(err).__name__}: {err}"[:300], plan_s=time.perf_counter() - t0)
        print(json.dumps(row), flush=True)
        return row
    plan = write_plan(folder / "plan.json", mission)
    report = check_plan(plan_clusters(scenario, plan), plan)
    row.update(status=plan["status"], T_f=plan["T_f"], T_f_minus_T0=plan["T_f"] - scenario.T0,
               check_ok=report.ok, violations=len(report.violations), ok=plan["status"] == "converged" and report.ok,
               plan_s=time.perf_counter() - t0)
    nn_order = choice.ordering.nn_order
    if nn and tuple(nn_order) != tuple(choice.ordering.order):
        alt = choose_clusters(scenario, law, clustering=choice.clustering, order="nearest-neighbour")
        m2 = plan_mission(scenario, choice=alt)
        p2 = write_plan(folder / "plan_nn.json", m2)
        r2 = check_plan(plan_clusters(scenario, p2), p2)
        row.update(nn_status=p2["status"], nn_T_f=p2["T_f"], nn_check_ok=r2.ok)
    print(json.dumps(row), flush=True)
    return row


def generated(seeds: list[int]) -> list[tuple[str, dict[str, Any]]]:
    from problems.monitoring.generate import broad_scenario_data

    out = []
    for seed in seeds:
        data = flatten(broad_scenario_data(seed), f"targets-{seed}")
        if 1 <= len(data["targets"]) <= 25:
            out.append((f"targets-{seed}", data))
    return out


def scattered_data(seed: int) -> dict[str, Any]:
    """A flat target list that no generator grouped: ``generate.broad_scenario_data(seed)``'s
    route, vehicles and obstacles, with its targets replaced by 1-25 targets
    (uniform count) scattered around its cluster centres up to 1.5 km away
    (so that one centre's targets may need several clusters, and two centres'
    targets may share one), a fifth of them near-twins 30-150 m from an
    earlier target; a target within 400 m of an obstacle is drawn again.
    ``planner.intervals`` is raised, where the clusters the planner forms
    need it, to their windows' minimum plus one interval per cluster."""
    from problems.monitoring.generate import _clearance, broad_scenario_data

    base = broad_scenario_data(seed)
    rng = np.random.default_rng([seed, 15])
    centres = np.array([np.mean(np.asarray(c["targets"], float), axis=0) for c in base["clusters"]])
    ellipses = [(np.asarray(o["center"], float), *o["semi_axes"], np.radians(o["angle_deg"]))
                for o in base["obstacles"]]
    n = int(rng.integers(1, 26))
    pts: list[np.ndarray] = []
    while len(pts) < n:
        if pts and rng.random() < 0.2:
            r, anchor = rng.uniform(30.0, 150.0), pts[int(rng.integers(len(pts)))]
        else:
            r, anchor = 1500.0 * np.sqrt(rng.random()), centres[int(rng.integers(len(centres)))]
        phi = rng.uniform(0.0, 2.0 * np.pi)
        p = anchor + r * np.array([np.cos(phi), np.sin(phi)])
        if all(_clearance(e, p[None, :]) >= 400.0 for e in ellipses):
            pts.append(p)
    data = flatten(base, f"scattered-{seed}")
    data["targets"] = [{"position": [round(float(x), 1), round(float(y), 1)]} for x, y in pts]
    # As a user told "planner.intervals = N: the targets form K clusters ... need N >= ..." would:
    # enough intervals for the windows of the clusters the planner forms, plus one transit interval each.
    from problems.monitoring.clustering import cluster_targets
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import ScenarioError, min_window_intervals, parse_scenario

    W, count = int(data["planner"]["window_nodes"]), int(data["uav"]["count"])
    fewest = -(-n // count)  # the loader's own bound on the clusters: at most uav.count targets each
    data["planner"] = {**data["planner"],
                       "intervals": max(int(data["planner"]["intervals"]), min_window_intervals(fewest, W) + fewest)}
    try:
        scenario = parse_scenario(data)
    except ScenarioError:  # a list the loader rejects: plan_one records the rejection and its message
        return data
    K = len(cluster_targets(scenario, recovery_law(scenario.uav)).groups)
    need = min_window_intervals(K, scenario.window_nodes) + K
    data["planner"] = {**data["planner"], "intervals": max(int(data["planner"]["intervals"]), need)}
    return data


def scattered(seeds: list[int]) -> list[tuple[str, dict[str, Any]]]:
    return [(f"scattered-{seed}", scattered_data(seed)) for seed in seeds]


def markdown(rows: list[dict[str, Any]]) -> str:
    """The markdown table of a ``timing`` or ``plan`` run."""
    if rows and "layout" in rows[0]:
        out = ["| targets | layout | obstacles | clusters | lower bound | proved | feasible groups | order | "
               "cluster [s] | order [s] | total [s] |", "|" + "---:|" * 11]
        for r in rows:
            out.append(f"| {r['n']} | {r['layout']} | {r['obstacles']} | {r['clusters']} | {r['lower_bound']} | "
                       f"{'yes' if r['optimal'] else 'no'} | {r['feasible_groups']} | {r['order_method']} | "
                       f"{r['cluster_s']:.3f} | {r['order_s']:.3f} | {r['total_s']:.3f} |")
        return "\n".join(out) + "\n"
    from problems.monitoring.generate import broad_scenario_data

    out = ["| scenario | targets | clusters (generator's) | lower bound | order | route [km] | NN route [km] | "
           "status | T_f - T0 [s] | NN order T_f - T0 [s] | check | plan [s] |", "|" + "---:|" * 12]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['name']} | {r['targets']} | rejected: {r['error']} |" + " |" * 9)
            continue
        if "failed" in r:
            out.append(f"| {r['name']} | {r['targets']} | {r['clusters']} | {r['lower_bound']} | {r['order_method']} | "
                       f"{r['route_m'] / 1000:.2f} | {r['nn_route_m'] / 1000:.2f} | planning raised: "
                       f"{r['failed'].split(':')[0]} | | | | {r['plan_s']:.0f} |")
            continue
        given = 5 if r["name"] == "reference-targets" else len(broad_scenario_data(int(r["name"].split("-")[1]))[
            "clusters"])  # for scattered-SEED: the centres the targets were scattered around
        nn = "same order" if abs(r["nn_route_m"] - r["route_m"]) < 1e-6 else "not planned (no --nn)"
        if "nn_T_f" in r:
            nn = f"{r['nn_T_f'] - (r['T_f'] - r['T_f_minus_T0']):.1f} ({r['nn_status']})"
        out.append(
            f"| {r['name']} | {r['targets']} | {r['clusters']} ({given}) | {r['lower_bound']} | {r['order_method']} | "
            f"{r['route_m'] / 1000:.2f} | {r['nn_route_m'] / 1000:.2f} | {r['status']} | {r['T_f_minus_T0']:.1f} | "
            f"{nn} | {'passed' if r['check_ok'] else 'FAILED (' + str(r['violations']) + ')'} | {r['plan_s']:.0f} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("timing")
    t.add_argument("--reps", type=int, default=3)
    t.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/clustering_timing.json")
    p = sub.add_parser("plan")
    p.add_argument("--reference", action="store_true")
    p.add_argument("--seeds", default=None, help="A:B, broad generator seeds (targets flattened)")
    p.add_argument("--scattered", default=None,
                   help="A:B, flat lists scattered around broad draws' centres (scattered_data)")
    p.add_argument("--nn", action="store_true", help="also plan the nearest-neighbour order where it differs")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/clustering_plans")
    p.add_argument("--append", action="store_true", help="keep DIR/results.json's rows and plan only the others")
    tb = sub.add_parser("table")
    tb.add_argument("file", type=Path)
    args = parser.parse_args(argv)
    if args.command == "table":
        print(markdown(json.loads(args.file.read_text())), end="")
        return 0
    if args.command == "timing":
        rows = timing(args.reps)
        write_results(args.out, json.dumps(rows, indent=1))
        return 0
    cases = []
    if args.reference:
        ref = tomllib.loads((ROOT / "problems/monitoring/scenarios/paper_case_study.toml").read_text())
        cases.append(("reference-targets", flatten(ref, "paper-case-study-targets")))
    if args.seeds:
        cases += generated(list(parse_seeds(args.seeds)))
    if args.scattered:
        cases += scattered(list(parse_seeds(args.scattered)))
    rows = []
    results = args.out / "results.json"
    if args.append and results.exists():
        rows = json.loads(results.read_text())
        done = {r["name"] for r in rows}
        cases = [(n, d) for n, d in cases if n not in done]
    for name, data in cases:
        rows.append(plan_one(name, data, args.out, args.nn))
        write_results(results, json.dumps(rows, indent=1))
    ok = sum(bool(r.get("ok")) for r in rows)
    print(f"{ok} of {len(rows)} planned, converged and passing the check")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
