"""The markdown report of a planned mission."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from problems.monitoring.scenario import Scenario


def _attempts(attempts: list) -> str:
    """``" (attempts: w_tr 0.01 stalled after 52, w_tr 1 converged after 366)"`` when there was more than one."""
    if len(attempts) < 2:
        return ""
    return " (attempts: " + ", ".join(
        f"w_tr {a['w_tr']:g} {a['status']} after {a['iterations']}" for a in attempts) + ")"


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _clustering(plan: dict[str, Any]) -> list[str]:
    """The lines that say whether the clusters were given or computed, and how."""
    rec = plan.get("clustering") or {"source": "given"}
    if rec.get("source") != "computed":
        return ["- **Clusters:** given by the scenario, in its visiting order"]
    proved = ("the fewest possible (proved by CP-SAT)" if rec.get("count_optimal")
              else f"not proved the fewest (lower bound {rec.get('count_lower_bound')}, {rec.get('method')})")
    order = ("the shortest route around the obstacles (Held-Karp)" if rec.get("order_optimal")
             else f"by {rec.get('order_method')}, not proved shortest")
    return [
        f"- **Clusters:** computed by the planner from the targets: {rec.get('count')} clusters, {proved}",
        f"- **Visiting order:** computed, {order}: {rec.get('route_length_m', float('nan')) / 1000:.2f} km "
        f"(nearest-neighbour order {rec.get('nearest_neighbour_length_m', float('nan')) / 1000:.2f} km); "
        f"clustering and ordering took {rec.get('seconds', float('nan')):.2f} s",
    ] + [
        f"  - order {t['order']} tried: route {t['route_length_m'] / 1000:.2f} km, UGV {t['status']}, "
        f"T_f {t['T_f']:.1f} s" for t in rec.get("orders_tried", [])
    ]


def render_report(
    scenario: Scenario,
    plan: dict[str, Any],
    *,
    figures: Sequence[str] = (),
    check_text: str | None = None,
    check_ok: bool | None = None,
) -> str:
    """The report: outcome, UGV solve, windows, sorties with monitoring times
    (optimized and linear-law plans), the independent check, the figures."""
    ugv = plan["solver"]["ugv"]
    mon = plan.get("monitoring", {})
    out = [
        f"# Mission plan: {plan['scenario']}",
        "",
        f"Scenario file: `{scenario.source}`",
        "",
        f"- **Status:** {plan['status']} (UGV problem: {ugv.get('status', '')})",
        f"- **Completion time T_f:** {plan['T_f']:.1f} s ({(plan['T_f'] - scenario.T0) / 60:.1f} min)",
        f"- **Total monitoring time:** {mon.get('total_s', float('nan')):.1f} s optimized (28)/(29), "
        f"{mon.get('total_linear_s', float('nan')):.1f} s with the linear law (27)",
        f"- **UGV PTR:** {ugv['iterations']} iterations, {ugv['time_s']:.2f} s solving, "
        f"{ugv['compile_s']:.2f} s compiling"
        + _attempts(ugv.get("attempts", [])),
        f"- **Reachable set:** T_rec = {plan['reachable_set']['T_rec']:.2f} s",
    ]
    if check_text is not None:
        verdict = "passed" if check_ok else "FAILED"
        out += [f"- **Independent check:** {verdict}"]
    timings = plan.get("timings", {})
    if timings:
        out += ["- **Wall time:** " + ", ".join(f"{k.removesuffix('_s')} {v:.1f} s" for k, v in timings.items())]
    out += _clustering(plan)
    out += ["", "## Rendezvous windows", ""]
    rows = []
    for w in plan["windows"]:
        rows.append([
            w["cluster"], ", ".join(map(str, w["targets"])), f"{w['k1']}-{w['k2']}", f"{w['t1']:.1f}",
            f"{w['t2']:.1f}", f"{w['t2'] - w['t1']:.1f}", ", ".join(f"{g:.0f}" for g in w["gamma"]),
        ])
    out.append(_table(["cluster", "targets", "nodes", "t1 [s]", "t2 [s]", "t2-t1 [s]", "gamma_e"], rows))
    out += ["", "## Sorties", "",
            "Monitoring = t_e - t_b. *Linear* is the same sortie with the linear-law recovery (27), "
            "which leaves at t_r - T_rec.", ""]
    rows = []
    for s in plan["sorties"]:
        rows.append([
            s["target"], s["cluster"], s["uav"], f"{s['t_l']:.1f}", f"{s['t_b']:.1f}", f"{s['t_e']:.1f}",
            f"{s['t_r']:.1f}", f"{s.get('monitoring_s', s['t_e'] - s['t_b']):.1f}",
            f"{s.get('monitoring_linear_s', float('nan')):.1f}", f"{s['launch']['energy']:.0f}",
            f"{s['recovery']['energy']:.0f}", f"{s.get('gamma', float('nan')):.0f}",
            "optimized" if s.get("recovery_optimized") else "linear law",
            s.get("launch_message", ""),
        ])
    out.append(_table(
        ["target", "cluster", "UAV", "t_l", "t_b", "t_e", "t_r", "monitoring [s]", "linear [s]",
         "launch E", "recovery E", "gamma", "recovery", "launch"],
        rows,
    ))
    notes = [s for s in plan["sorties"] if not s.get("recovery_optimized", True)]
    if notes:
        out += ["", "Recoveries on the linear law:", ""]
        out += [f"- target {s['target']}: {s.get('recovery_message', '')}" for s in notes]
    if check_text is not None:
        out += ["", "## Independent check", "", "```", check_text.rstrip(), "```"]
    if figures:
        out += ["", "## Figures", ""]
        out += [f"![{name}]({name})" for name in figures]
    return "\n".join(out) + "\n"


def _num(x: Any, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def render_run(run: dict[str, Any], max_replans: int = 200) -> str:
    """The report's section of a simulated run (a checked run record, ``ptr-mission-run/1``,
    :mod:`problems.monitoring.run_record`): the settings, the rendezvous lost over all runs and why, the
    recorded run's UGV (planned against actual), its sorties (planned and actual times, how each returned, lost
    or not and why) and its re-plans (time, why, wall solve time, status, adopted or not; at most
    ``max_replans`` rows)."""
    sim, summary, r = run["simulation"], run["summary"], run["run"]
    out = [f"## Simulated run {r['run']} of {sim['runs']} (seed {sim['seed']})", "",
           f"- **Plan executed:** {run['plan'].get('scenario')}, T_f {_num(run['plan'].get('T_f'), '.1f')} s "
           f"(plan SHA-256 `{run['plan']['sha256'][:16]}...`)",
           f"- **Monitoring draw:** {sim.get('model_text', '')}; early return: {sim.get('early_return', '')}",
           f"- **UGV:** "
           f"{(sim.get('disturbance_text') or 'undisturbed, on its plan').removeprefix('UGV disturbance: ')}",
           f"- **Re-planning:** "
           f"{(sim.get('replan_text') or 'off (the plan executed as it is)').removeprefix('re-planning: ')}"]
    why = summary.get("lost_because", {})
    out.append(f"- **Rendezvous lost, all runs:** {summary['lost']} of {summary['sorties']} (position: not within "
               f"epsilon of the UGV at t_r, 1 m slack: {why.get('position', 0)}; energy: over E_max: "
               f"{why.get('energy', 0)}), in {summary.get('failed_runs', 0)} of {sim['runs']} runs with a failure")
    rp = summary.get("replans")
    if rp:
        out.append(f"- **Re-plans, all runs:** {rp['count']} ({rp['adopted']} adopted, {rp['fallback']} fell back "
                   f"to the law (27)), solve time median {_num(rp['solve_median_s'], '.3f')} s, max "
                   f"{_num(rp['solve_max_s'], '.3f')} s; {rp.get('given_up', 0)} sorties given up (already over "
                   "E_max)")
    u = r["ugv"]
    if u is not None:
        arrival = "never (within the time driven)" if u["arrival"] is None else f"{u['arrival']:.1f} s"
        stops = ", ".join(f"{a:.0f} s for {d:.0f} s" for a, d in u["stops"]) or "none"
        out.append(f"- **This run's UGV, planned against actual:** planned arrival T_f "
                   f"{_num(run['plan'].get('T_f'), '.1f')} s, actual {arrival}; largest lateness "
                   f"{u['lateness']:.1f} s; largest distance from the planned path {u['deviation']:.2f} m; "
                   f"stops: {stops}")
    out += ["", f"### Sorties of run {r['run']}", ""]
    rows = []
    for s in r["sorties"]:
        rows.append([s["target"], s["uav"], f"{s['t_b']:.1f}", f"{s['t_e']:.1f}", f"{s['t_depart']:.1f}",
                     f"{s['t_leave']:.1f}", f"{s['t_r']:.1f}", s["mode"], s["replans"],
                     _num(s["energy"]["total"], ".0f"),
                     f"LOST ({s['lost_because']})" if s["lost"] else "recovered"])
    out.append(_table(["target", "UAV", "t_b", "t_e planned", "monitoring ended", "left", "t_r", "return",
                       "re-plans", "energy [J]", "rendezvous"], rows))
    lost = [s for s in r["sorties"] if s["lost"]]
    if lost:
        out += ["", "Lost rendezvous:", ""]
        out += [f"- target {s['target']} (UAV {s['uav']}), {s['lost_because']}: "
                + "; ".join(f["message"] for f in s["failures"] if f["item"] in ("recovery", "energy"))
                for s in lost]
    if sim.get("replan") is not None:
        out += ["", f"### Re-plans of run {r['run']}", ""]
        replans = r["replans"]
        if not replans:
            out.append("None: the forecast of the UGV never moved beyond the triggers.")
        else:
            rows = [[x["target"], x["uav"], f"{x['t']:.1f}", x["reason"], _num(x["solve_s"], ".3f"),
                     x["iterations"], x["status"],
                     "given up" if x["given_up"] else "adopted" if x["adopted"] else
                     "law (27)" if x["fallback"] else "kept"] for x in replans[:max_replans]]
            out.append(_table(["target", "UAV", "t [s]", "why", "solve [s]", "iterations", "status", "outcome"],
                              rows))
            if len(replans) > max_replans:
                out.append(f"\n({len(replans) - max_replans} more in run.json)")
    return "\n".join(out) + "\n"
