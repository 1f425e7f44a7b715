"""The mission planner on generated scenarios, beside IPOPT's certificate of
each scenario's UGV problem.

    python -m benchmarks.mission_sweep --seeds 1000:1030 [--style broad] [--workers 2]
        [--no-ipopt | --ipopt-failures-only]
        [--out benchmarks/results/mission_sweep.json]

One task per seed (``generate.random_scenario(seed, style=...)``; the
benchmark seeds are ``generate.BENCHMARK_SEEDS``), on at most two spawned
processes:

1. **UGV plan**: ``mission.plan_ugv(scenario, law)`` with its shipped
   settings (``ugv.UGV_SETTINGS``, one start: the core has no restart
   ladder): status, starts (``len(UgvPlan.attempts)``, 1 today), PTR
   iterations over every start (and per start), PTR seconds (compilation
   excluded, as ``UgvPlan.solve_s``), compile seconds, T_f.
2. **Mission and check**: the rest of ``mission.plan_mission`` on that UGV
   plan (``plan_sorties``, the same steps ``plan_mission`` runs after
   ``plan_ugv``, without solving the UGV again), the plan file
   (``plan_file.plan_dict``) and the independent check
   (``check.check_plan``), as ``ptr-mission sweep`` does
   (``sweep.plan_and_check``), converged or not; ``ok`` = converged and the
   check passed. ``failure`` (:func:`classify`) says in one line why a
   scenario did not pass.
3. **Certificate** (needs ``casadi``; ``--no-ipopt`` skips it,
   ``--ipopt-failures-only`` runs it only where step 2 did not pass):
   ``benchmarks.ipopt_certify.certify(scenario)``: whether (26) is feasible
   along the continuous trajectory, its T_f, and IPOPT's T_f on PTR's own
   NLP (the same transcription, inflation and margins included).

Writes the rows as JSON and the table (``markdown_table``) as markdown beside it.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import statistics
import time
from pathlib import Path

from benchmarks._results import write_results
from benchmarks._seeds import map_seeds, parse_seeds

ROOT = Path(__file__).resolve().parent.parent


def run_seed(seed: int, style: str = "broad", ipopt: str = "all") -> dict:
    """Steps 1-3 of the module docstring for one seed (a worker task: plain data).
    ``ipopt``: certify ``"all"`` scenarios, only the ``"failures"``, or ``"none"``."""
    from problems.monitoring.check import check_plan
    from problems.monitoring.generate import random_scenario
    from problems.monitoring.mission import Mission, plan_sorties, plan_ugv
    from problems.monitoring.plan_file import plan_dict
    from problems.monitoring.reachable import recovery_law

    scenario, _ = random_scenario(seed, style=style)
    row: dict = {
        "seed": seed, "name": scenario.name, "clusters": len(scenario.clusters), "targets": len(scenario.targets),
        "obstacles": len(scenario.obstacles), "N": scenario.N, "window_nodes": scenario.window_nodes,
        "T0": scenario.T0, "explicit_windows": scenario.clusters[0].window is not None,
    }
    t0 = time.perf_counter()
    law = recovery_law(scenario.uav)
    t1 = time.perf_counter()
    ugv = plan_ugv(scenario, law)
    t2 = time.perf_counter()
    attempts = ugv.attempts or (ugv.result,)
    res = ugv.result
    row.update(
        ugv_status=res.status.label, converged=bool(res.converged), starts=len(attempts),
        iterations=int(ugv.iterations), iterations_per_start=[int(r.iterations) for r in attempts],
        accepted=int(res.accepted), defect=float(res.defect), violation=float(res.violation),
        ugv_s=float(ugv.solve_s), compile_s=float(ugv.compile_s), T_f=float(ugv.t[-1]),
        message=str(res.message),
    )
    # As ``ptr-mission plan`` does: the sorties and the check, converged or not.
    try:
        sorties = plan_sorties(scenario, law, ugv)
        t3 = time.perf_counter()
        mission = Mission(scenario, law, ugv, sorties,
                          {"reachable_set_s": t1 - t0, "ugv_s": t2 - t1, "sorties_s": t3 - t2, "total_s": t3 - t0})
        plan = plan_dict(mission)
        report = check_plan(scenario, plan)
    except Exception as err:  # a sortie that raises is a failure of this scenario, not of the run
        row.update(check="error", violations=0, ok=False, sorties_s=math.nan, check_s=math.nan, check_items=[],
                   check_errors=f"sorties or check raised {type(err).__name__}: {err}"[:300],
                   recoveries_optimized=0, launches_optimized=0)
    else:
        row.update(check="ok" if report.ok else "FAIL", violations=len(report.violations),
                   ok=plan["status"] == "converged" and report.ok, sorties_s=t3 - t2,
                   check_s=time.perf_counter() - t3,
                   check_items=sorted({v.item for v in report.violations}),
                   check_errors="; ".join(str(v) for v in report.violations[:3]),
                   recoveries_optimized=sum(bool(x.recovery.optimized) for x in sorties),
                   launches_optimized=sum(bool(x.launch.optimized) for x in sorties))
    row["failure"] = classify(row)
    if ipopt == "all" or (ipopt == "failures" and not row["ok"]):
        from benchmarks.ipopt_certify import certify

        cert = certify(scenario)
        row.update(certificate_fields(cert.row()))
    return row


#: The tolerances of ``ptr.Settings()`` a stalled iterate is judged feasible by (defect, violation).
_FEASIBLE = (1e-6, 1e-6)


def classify(row: dict) -> str:
    """One line saying why a scenario failed (``""`` when it passed): the UGV
    solve's outcome (a stall at a feasible point, at one short of the
    tolerances ``_FEASIBLE`` by less than 10x, or at an infeasible one; the
    iteration limit; a subproblem failure) and the check's outcome (the kinds
    of violation, or the sorties raising)."""
    if "error" in row:
        return f"task raised: {row['error'][:120]}"
    if row["ok"]:
        return ""
    status = row["ugv_status"]
    where = f"defect {row['defect']:.1e}, violation {row['violation']:.1e}"
    if row["check"] == "error":
        check = f"sortie failure: {row['check_errors'][:120]}"
    elif row["check"] == "FAIL":
        check = f"check violation: {', '.join(row['check_items'])} ({row['violations']} violations)"
    else:
        check = "check ok"
    if status == "stalled":
        excess = max(row["defect"] / _FEASIBLE[0], row["violation"] / _FEASIBLE[1])
        point = "a feasible point" if excess <= 1 else \
            "a point short of the tolerances by < 10x" if excess <= 10 else "an infeasible point"
        return f"UGV stall at {point} ({where}); {check}"
    if status == "max_iterations":
        return f"UGV max_iterations ({where}); {check}"
    if status.startswith("subproblem"):
        return f"UGV subproblem failure ({status}); {check}"
    if status != "converged":
        return f"UGV {status} ({where}); {check}"
    return check


def certificate_fields(cert: dict) -> dict:
    """A sweep row's IPOPT fields from a certificate's row (``Certificate.row()``, or a row of
    ``benchmarks.ipopt_certify``'s JSON)."""
    return {"ipopt_status": cert["status"], "ipopt_T_f": cert["T_f"], "ipopt_T_f_plugin": cert["T_f_plugin"],
            "ipopt_s": cert["seconds"], "ipopt_source": cert.get("source", ""), "ipopt_message": cert["message"]}


def _certificate_of(row: dict) -> dict:
    """The IPOPT fields of a row of ``benchmarks.ipopt_certify``'s JSON or of this benchmark's."""
    if "ipopt_status" in row:
        return {k: v for k, v in row.items() if k.startswith("ipopt_")}
    return certificate_fields(row) if "status" in row else {}


def _median(values: list[float]) -> float:
    values = [v for v in values if math.isfinite(v)]
    return statistics.median(values) if values else math.nan


def markdown_table(rows: list[dict]) -> str:
    """One line per scenario, then a summary: pass rate, failures, iterations, times, certificates."""
    head = ("| seed | clu | tgt | obs | N | W | T0 | win | UGV status | starts | iterations | UGV s | T_f [s] | check "
            "| IPOPT | T_f IPOPT (26) [s] | T_f IPOPT, PTR's NLP [s] | IPOPT s |")
    lines = [head, "|" + "---:|" * 6 + "---:|---|---|---:|---:|---:|---:|---|---|---:|---:|---:|"]
    done = [r for r in rows if "error" not in r]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['seed']} | error: {r['error'][:150]} |")
            continue
        its = "+".join(str(i) for i in r["iterations_per_start"])
        lines.append(
            f"| {r['seed']} | {r['clusters']} | {r['targets']} | {r['obstacles']} | {r['N']} | {r['window_nodes']} "
            f"| {r['T0']:g} | {'given' if r['explicit_windows'] else 'placed'} | {r['ugv_status']} | {r['starts']} "
            f"| {its} | {r['ugv_s']:.1f} | {r['T_f']:.1f} | {r['check']} | {r.get('ipopt_status', '-')} "
            f"| {r.get('ipopt_T_f', math.nan):.1f} | {r.get('ipopt_T_f_plugin', math.nan):.1f} "
            f"| {r.get('ipopt_s', math.nan):.1f} |")
    ok = [r for r in done if r["ok"]]
    conv = [r for r in done if r["converged"]]
    first = [r for r in done if r["converged"] and r["starts"] == 1]
    failed = [r for r in done if not r["ok"]]
    lines += ["", f"**{len(ok)}/{len(rows)} planned, converged and passed the check** "
              f"({len(conv)} converged, {len(first)} of them from the first start; "
              f"{len(rows) - len(done)} tasks raised)."]
    if failed:
        lines.append("Failures: " + ", ".join(
            f"{r['seed']} ({r['ugv_status']}" + (f", check {r['check']}" if r["converged"] else "")
            + (f", IPOPT {r['ipopt_status']}" if "ipopt_status" in r else "") + ")" for r in failed) + ".")
        lines += [f"- {r['seed']}: {r['failure']}" + (f"; IPOPT certificate: {r['ipopt_status']}" if "ipopt_status"
                                                      in r else "") for r in failed if r.get("failure")]
    if conv:
        its = [r["iterations"] for r in conv]
        secs = [r["ugv_s"] for r in conv]
        lines.append(f"UGV iterations (converged, all starts): median {statistics.median(its):.0f}, "
                     f"min {min(its)}, max {max(its)}; UGV PTR seconds: median {statistics.median(secs):.1f}, "
                     f"max {max(secs):.1f}.")
    all_secs = [r["ugv_s"] for r in done]
    if all_secs:
        lines.append(f"UGV PTR seconds over every scenario: median {_median(all_secs):.1f}, max {max(all_secs):.1f}.")
    certs = [r for r in done if "ipopt_status" in r]
    if certs:
        cont = [r for r in certs if r["ipopt_status"] == "continuous"]
        plug = [r for r in certs if math.isfinite(r["ipopt_T_f_plugin"])]
        fail_cert = [r for r in failed if r.get("ipopt_status") == "continuous"]
        gaps = [(r["T_f"] - r["T0"]) / (r["ipopt_T_f_plugin"] - r["T0"]) - 1.0 for r in ok
                if math.isfinite(r.get("ipopt_T_f_plugin", math.nan))]
        infl = [(r["ipopt_T_f_plugin"] - r["T0"]) / (r["ipopt_T_f"] - r["T0"]) - 1.0 for r in cont
                if math.isfinite(r["ipopt_T_f_plugin"])]
        nlp_only = [r for r in certs if r["ipopt_status"] == "nlp-only"]
        fail_plug = [r for r in failed if math.isfinite(r.get("ipopt_T_f_plugin", math.nan))]
        lines.append(
            f"IPOPT: (26) certified feasible along the continuous trajectory on {len(cont)}/{len(certs)} "
            f"(of the {len(failed)} PTR failures: {len(fail_cert)})"
            + (f", solved but not through the dense re-check on {len(nlp_only)}" if nlp_only else "")
            + f"; PTR's own NLP solved on {len(plug)}/{len(certs)} (of the PTR failures: {len(fail_plug)}); "
            f"median {_median([r['ipopt_s'] for r in certs]):.1f} s per scenario.")
        if gaps:
            lines.append(f"T_f of PTR's passing plans against IPOPT's on the same NLP (durations): median "
                         f"{100 * statistics.median(gaps):+.2f} %, range {100 * min(gaps):+.2f} % to "
                         f"{100 * max(gaps):+.2f} %.")
        if infl:
            lines.append(f"IPOPT's T_f on PTR's NLP against (26) without the plugin's inflation and margins: median "
                         f"{100 * statistics.median(infl):+.2f} %, max {100 * max(infl):+.2f} %.")
    for key, label in (("clusters", "clusters"), ("window_nodes", "window nodes"), ("obstacles", "obstacles")):
        values = sorted({r[key] for r in done})
        lines.append(f"Passed by {label}: " + ", ".join(
            f"{v}: {sum(r['ok'] for r in done if r[key] == v)}/{sum(r[key] == v for r in done)}" for v in values) + ".")
    return "\n".join(lines)


def main() -> None:
    from problems.monitoring.generate import BENCHMARK_SEEDS, STYLES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = f"{BENCHMARK_SEEDS.start}:{BENCHMARK_SEEDS.start + 30}"
    parser.add_argument("--seeds", default=default, help=f"A:B (A <= seed < B) or A,B,C (default {default})")
    parser.add_argument("--style", choices=STYLES, default="broad")
    parser.add_argument("--workers", type=int, default=2, help="processes (at most 2, the default)")
    parser.add_argument("--no-ipopt", action="store_true", help="skip IPOPT's certificates")
    parser.add_argument("--ipopt-failures-only", action="store_true",
                        help="certify only the scenarios that did not pass (IPOPT's cold starts can take minutes)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/mission_sweep.json")
    parser.add_argument("--table", type=Path, default=None, metavar="JSON",
                        help="print the table of an earlier run's JSON (no planning)")
    parser.add_argument("--certificates", type=Path, default=None, metavar="JSON",
                        help="with --table: take the IPOPT columns of these seeds from a benchmarks.ipopt_certify "
                             "run or another mission_sweep run (JSON or .partial.json)")
    args = parser.parse_args()
    if args.table is not None:
        payload = json.loads(args.table.read_text())
        rows = payload["rows"] if isinstance(payload, dict) else payload  # a run's JSON, or its .partial.json
        if args.certificates is not None:
            payload = json.loads(args.certificates.read_text())
            certs = {c["seed"]: c for c in (payload["rows"] if isinstance(payload, dict) else payload)
                     if "error" not in c}
            rows = [{**r, **_certificate_of(certs[r["seed"]])} if r["seed"] in certs else r for r in rows]
        rows = [{**r, "failure": classify(r)} if "defect" in r else r for r in rows]
        print(markdown_table(sorted(rows, key=lambda r: r["seed"])))
        return
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as err:
        parser.error(str(err))
    ipopt = not args.no_ipopt and importlib.util.find_spec("casadi") is not None
    if not args.no_ipopt and not ipopt:
        print("casadi is not installed (the 'peers' extra): no IPOPT certificates")
    t0 = time.perf_counter()
    seen: list[dict] = []

    def progress(r: dict) -> None:
        seen.append(r)  # kept as they come, so that a long run interrupted keeps its rows
        write_results(args.out.with_suffix(".partial.json"), json.dumps(seen, indent=1, default=float))
        if "error" in r:
            print(f"  seed {r['seed']}: error {r['error'][:200]}", flush=True)
        else:
            print(f"  seed {r['seed']}: {'ok' if r['ok'] else 'FAILED'} ({r['ugv_status']}, {r['iterations']} "
                  f"iterations over {r['starts']} starts, {r['ugv_s']:.0f} s; check {r['check']}"
                  + (f"; IPOPT {r['ipopt_status']}, {r['ipopt_s']:.0f} s" if "ipopt_status" in r else "") + ")"
                  + (f" {r['failure']}" if r.get("failure") else ""), flush=True)

    which = "none" if not ipopt else "failures" if args.ipopt_failures_only else "all"
    rows = map_seeds(run_seed, seeds, args.workers, on_row=progress, style=args.style, ipopt=which)
    wall = time.perf_counter() - t0
    table = markdown_table(rows)
    command = (f"python -m benchmarks.mission_sweep --seeds {args.seeds} --style {args.style} --workers {args.workers}"
               + ("" if ipopt else " --no-ipopt") + (" --ipopt-failures-only" if which == "failures" else ""))
    table += f"\n\n(`{command}`: {wall:.0f} s wall on {min(2, args.workers)} processes.)"
    print(table)
    payload = {"command": command, "ipopt": ipopt, "machine_cores": os.cpu_count(), "workers": min(2, args.workers),
               "wall_s": wall, "rows": rows}
    write_results(args.out, json.dumps(payload, indent=1, default=float))
    write_results(args.out.with_suffix(".md"), table + "\n")
    args.out.with_suffix(".partial.json").unlink(missing_ok=True)
    print(f"wrote {args.out} and {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
