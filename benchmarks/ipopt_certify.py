"""An independent feasibility certificate for a scenario's UGV problem (26):
CasADi + IPOPT, re-checked outside both PTR and IPOPT.

    python -m benchmarks.ipopt_certify --seeds 1000:1030 [--style broad] [--workers 1]
        [--out benchmarks/results/ipopt_certify.json]

    cert = certify(scenario)        # Certificate(status, T_f, cost, seconds, ...)

Needs ``casadi`` (the ``peers`` extra); without it the command says so and
exits 0.

The NLPs are :func:`benchmarks.ipopt_peer.ugv_spec`'s transcriptions of (26)
(the one the PTR-against-IPOPT benchmark uses): the plugin's mesh (N
intervals, first-order hold, RK4 with the plugin's substeps, one dilation
per interval, the intervals outside windows capped as the plugin caps them),
bounds, start and final states, windows (``ugv.window_layout``: the
scenario's own, or the ones the planner places), convex constraints and
cost (26a). Two of them are solved, every IPOPT solve limited to
``wall_per_solve`` seconds:

1. **PTR's own NLP** (``UgvTranscription.plugin()``: the obstacles
   inflated by the plugin's worst chord sagitta, the rendezvous sets shrunk
   by its ``RENDEZVOUS_MARGIN`` between the points), from several starts in
   turn until one is solved: the plugin's guess (``ugv.ugv_guess``); the
   same path with its headings unwrapped from the start heading (the
   plugin's guess jumps by 2 pi where the start heading and the path's first
   direction straddle +-pi); that one driven at 60 % of the plugin's cruise
   speed. Its ``T_f`` (``T_f_plugin``) is what PTR's plan should reach.
2. **Problem (26) along the continuous trajectory**: the same points
   between the nodes (obstacles and the speed bound's middle Bernstein
   coefficient at ``between_nodes`` points of every interval, the
   rendezvous sets at ``2 between_nodes + 1`` points of every window
   interval) but no inflation and no shrinking, warm-started from step 1's
   answer and multipliers (same constraints, other numbers: IPOPT's
   ``warm_start_init_point``), or, when step 1 failed, from its first two
   starts.
3. **Dense re-check** of step 2's answer, outside both solvers: every
   interval re-integrated from its node with SciPy (DOP853,
   ``problems.monitoring.mission.integrate_interval``) and sampled at 400
   instants (``benchmarks.inter_sample.between_node_excess``): penetration
   into every true obstacle at most 1 m, speed within ``[-0.05, v_max +
   0.05]``, rendezvous levels at most 1e-3 above 1 during the windows, every
   node reached from the previous one within 1 m, 0.01 rad and 0.05 m/s (the
   plan checker's slacks), and the transcription's own constraints
   recomputed from the nodes (``ipopt_peer.check``) within 1e-6. When an
   obstacle is cut between the points it is inflated by what the path cut
   plus 2 m, and when the path leaves a rendezvous set R_c between the
   points the sets are shrunk by twice that excess (up to 5 %); step 2 is
   solved again, warm, up to ``refinements`` times. The return budgets
   gamma_e^(j) are first raised to the largest energy level
   ``(p - p_m)' P_e (p - p_m)`` the dense path reaches in their window (at
   most gamma_max), as ``mission.return_budgets`` raises them to their
   nodes': the plan with those budgets meets (20) along the path, and its
   cost (26a) is recomputed with them.

Step 1's answer goes through the same dense re-check (PTR's inflation is
meant to keep its path clear); a refinement of step 2 that IPOPT does not
solve from the previous round is tried once more from step 1's answer.

Status: ``continuous`` when an answer passed step 3 (the scenario's (26) is
feasible along the continuous trajectory; ``T_f`` is the earliest end time
of the answers that passed, ``source`` says whose: a local optimum of
IPOPT's on (26) or on PTR's NLP); ``nlp-only`` when IPOPT solved an NLP but
no answer passed the dense re-check; ``failed`` when no NLP was solved
(``message`` says what happened; step 1's ``T_f_plugin`` is reported
whatever step 2 gives). ``T_f`` is the absolute end time ``T0 + sum s_k``, as the plan
file's.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from benchmarks._results import write_results
from benchmarks._seeds import map_seeds, parse_seeds

ROOT = Path(__file__).resolve().parent.parent

#: The plan checker's slacks (``problems/monitoring/check.py``).
PENETRATION_TOL = 1.0  # m
SPEED_TOL = 0.05  # m/s
RENDEZVOUS_TOL = 1e-3  # relative
POSITION_TOL, HEADING_TOL = 1.0, 0.01  # m, rad
#: Largest violation of the transcription's own constraints (problem units) a certified answer may have.
TRANSCRIPTION_TOL = 1e-6
#: The most the refinements shrink the rendezvous sets between the points (relative level).
MAX_RENDEZVOUS_MARGIN = 0.05


@dataclass
class Certificate:
    """What :func:`certify` found (see the module docstring)."""

    status: str  # "continuous", "nlp-only" or "failed"
    T_f: float  # absolute end time T0 + sum s of the certified plan (nan when failed)
    cost: float  # (26a), normalized as the plugin's (nan when failed)
    seconds: float  # wall time of everything (IPOPT, transcriptions, checks)
    T_f_plugin: float = math.nan  # IPOPT's T_f on PTR's own NLP (step 1; nan when not solved)
    plugin_status: str = ""  # IPOPT's return status on PTR's own NLP (its last start)
    start: str = ""  # the start that solved step 1 (or step 2 when step 1 failed)
    source: str = ""  # the NLP whose answer is certified: "(26)" or "PTR's NLP"
    solves: int = 0  # IPOPT solves run
    ipopt_iterations: int = 0  # over every solve
    refinements: int = 0  # re-solves of step 2 after the dense check
    margins: tuple[float, ...] = ()  # obstacle inflation [m] of the certified plan's NLP
    rendezvous_margin: float = 0.0
    excess: dict = field(default_factory=dict)  # the dense re-check of the last step-2 answer
    message: str = ""
    X: np.ndarray | None = None
    U: np.ndarray | None = None
    s: np.ndarray | None = None
    p: np.ndarray | None = None

    def row(self) -> dict:
        """The JSON-able fields (no arrays)."""
        out = {k: v for k, v in dataclasses.asdict(self).items() if k not in ("X", "U", "s", "p")}
        out["margins"] = list(self.margins)
        return out


def _unwrapped(guess, start_heading: float, final_heading: float):
    """``guess`` with its headings along the path, each the value nearest the
    previous one, starting from the start heading (the final node keeps the
    scenario's final heading)."""
    import ptr

    X = np.array(guess.X, float)
    heading = [float(start_heading)]
    for k in range(1, len(X) - 1):
        d = X[min(k + 1, len(X) - 1), :2] - X[k - 1, :2]
        raw = math.atan2(d[1], d[0]) if np.linalg.norm(d) > 1e-6 else heading[-1]
        heading.append(raw + 2 * math.pi * round((heading[-1] - raw) / (2 * math.pi)))
    heading.append(float(final_heading))
    X[:, 2] = heading
    return ptr.Guess(X=X, U=np.array(guess.U, float), s=np.array(guess.s, float), p=np.array(guess.p, float))


#: IPOPT's barrier update for the cold starts: on PTR's NLP of broad seed 1 the
#: adaptive one needed 143 iterations (86 s), the default monotone one 326 (260 s).
ADAPTIVE = {"mu_strategy": "adaptive"}


def _starts(scenario, base_guess) -> list[tuple[str, Any, dict]]:
    """The cold starts: (name, guess, IPOPT options)."""
    import ptr

    unwrapped = _unwrapped(base_guess, scenario.ugv_start[2], scenario.ugv_final[2])
    slow = ptr.Guess(X=unwrapped.X, U=unwrapped.U, s=unwrapped.s / 0.6, p=unwrapped.p)
    return [("plugin guess", base_guess, ADAPTIVE), ("plugin guess, monotone mu", base_guess, {}),
            ("unwrapped headings", unwrapped, ADAPTIVE), ("unwrapped, 60 % cruise", slow, ADAPTIVE)]


def _as_guess(Z):
    import ptr

    return ptr.Guess(X=Z.X, U=Z.U, s=Z.s, p=Z.p)


def _node_defects(scenario, t: np.ndarray, X: np.ndarray, U: np.ndarray) -> dict[str, float]:
    """Largest node-to-node mismatch of the SciPy re-integration (position m, heading rad, speed m/s)."""
    from problems.monitoring.mission import integrate_interval

    pos = head = speed = 0.0
    for k in range(len(t) - 1):
        end = integrate_interval(t, X, U, k, scenario.ugv_wheelbase)(t[k + 1])
        pos = max(pos, float(np.linalg.norm(end[:2] - X[k + 1, :2])))
        head = max(head, abs(float(end[2] - X[k + 1, 2])))
        speed = max(speed, abs(float(end[3] - X[k + 1, 3])))
    return {"position_m": pos, "heading_rad": head, "speed_mps": speed}


def raised_budgets(spec, Z, samples: int = 400) -> np.ndarray:
    """``Z.p`` (gamma_e / gamma_max per target) raised to the largest level
    ``(p - p_m)' P_e (p - p_m) / gamma_max`` the path reaches during the
    target's window, re-integrated with SciPy at ``samples`` instants of each
    window interval (capped at 1, gamma_max)."""
    from problems.monitoring.mission import integrate_interval

    sc, law, layout = spec.info["scenario"], spec.info["law"], spec.info["layout"]
    t = np.concatenate([[0.0], np.cumsum(Z.s)])
    p = np.array(Z.p, float)
    Pe = law.P_e[:2, :2] / sc.uav.gamma_max
    for c, (k1, k2) in zip(sc.clusters, layout.windows, strict=True):
        for k in range(k1, k2):
            x = integrate_interval(t, Z.X, Z.U, k, sc.ugv_wheelbase)(np.linspace(t[k], t[k + 1], samples)).T
            d = x[:, None, :2] - c.targets[None]
            level = np.einsum("nji,ik,njk->nj", d, Pe, d).max(axis=0)
            ids = np.asarray(c.target_ids)
            p[ids] = np.minimum(np.maximum(p[ids], level), 1.0)
    return p


def dense_check(spec, Z) -> dict:
    """Step 3 of the module docstring on the answer ``Z`` of ``spec`` (its
    return budgets already raised, :func:`raised_budgets`): the violations
    found and ``ok``."""
    from benchmarks.inter_sample import between_node_excess
    from benchmarks.ipopt_peer import check

    sc, law, layout = spec.info["scenario"], spec.info["law"], spec.info["layout"]
    t = sc.T0 + np.concatenate([[0.0], np.cumsum(Z.s)])
    ugv = SimpleNamespace(t=t, X=Z.X, U=Z.U, windows=layout.windows, gamma=Z.p * sc.uav.gamma_max)
    out = dict(between_node_excess(sc, law, ugv))
    out.update(_node_defects(sc, t, Z.X, Z.U))
    own = check(spec, Z, spec.settings.rk4_substeps)
    out["transcription_violation"] = own["max_violation"]
    out["ok"] = bool(
        out["obstacle_penetration_m"] <= PENETRATION_TOL and out["speed_excess_mps"] <= SPEED_TOL
        and out["rendezvous_excess_rel"] <= RENDEZVOUS_TOL and out["position_m"] <= POSITION_TOL
        and out["heading_rad"] <= HEADING_TOL and out["speed_mps"] <= SPEED_TOL
        and out["transcription_violation"] <= TRANSCRIPTION_TOL
    )
    return out


def certify(
    scenario,
    *,
    between_nodes: int | None = None,
    refinements: int = 3,
    wall_per_solve: float = 300.0,
    verbose: bool = False,
) -> Certificate:
    """The certificate of ``scenario``'s UGV problem (26) (module docstring).
    ``between_nodes``: points per interval (default: the plugin's ``BETWEEN_NODES``, at least 1)."""
    from benchmarks.ipopt_peer import WARM_START_OPTIONS, UgvTranscription, check, solve_ipopt, ugv_spec
    from problems.monitoring import ugv as ugv_mod

    t0 = time.perf_counter()
    M = ugv_mod.BETWEEN_NODES if between_nodes is None else between_nodes
    if M < 1:
        raise ValueError(f"between_nodes = {M}: the certificate needs at least one point between nodes")
    options = {"max_wall_time": float(wall_per_solve)}
    cert = Certificate("failed", math.nan, math.nan, 0.0)
    notes: list[str] = []

    def solve(what: str, tr, guess, extra: dict, lam_g=None):
        spec = ugv_spec(scenario, tr, guess)
        Z, info = solve_ipopt(spec, {**options, **extra, **(WARM_START_OPTIONS if lam_g is not None else {})}, lam_g)
        cert.solves += 1
        cert.ipopt_iterations += info["iterations"]
        if verbose:
            print(f"  {scenario.name}: {what}: {info['status']}, {info['iterations']} iterations, "
                  f"{info['solve_s']:.1f} s (+ {info['build_s']:.1f} s build)", flush=True)
        if not info["success"]:
            notes.append(f"{what}: {info['status']}")
        return spec, Z, info

    plugin = UgvTranscription.plugin(M)
    base = ugv_spec(scenario, plugin)
    starts = _starts(scenario, base.guess)
    warm_starts = [(name, guess, extra, None) for name, guess, extra in starts[:2]]  # when step 1 fails
    for name, guess, extra in starts:
        spec, Z, info = solve(f"PTR's NLP from {name}", plugin, guess, extra)
        cert.plugin_status = str(info["status"])
        if info["success"] and check(spec, Z, spec.settings.rk4_substeps)["max_violation"] <= TRANSCRIPTION_TOL:
            cert.T_f_plugin = scenario.T0 + Z.tf
            cert.start = name
            warm_starts = [("PTR's NLP's answer", _as_guess(Z), {}, info["lam_g"])]
            break
    else:
        spec = Z = info = None
    solved_any = bool(math.isfinite(cert.T_f_plugin))

    def accept(spec, Z, tr, source: str):
        """Dense-check ``Z`` with its budgets raised; keep it when it passes and
        ends earlier than the one kept. Returns (Z raised, the check)."""
        Z = type(Z)(Z.X, Z.U, Z.s, raised_budgets(spec, Z))
        excess = dense_check(spec, Z)
        if excess["ok"] and (cert.status != "continuous" or scenario.T0 + Z.tf < cert.T_f):
            cert.status, cert.T_f, cert.cost, cert.source = "continuous", scenario.T0 + Z.tf, spec.cost_np(Z), source
            cert.margins, cert.rendezvous_margin, cert.excess = tr.margins or (), tr.rendezvous_margin, excess
            cert.X, cert.U, cert.s, cert.p = Z.X, Z.U, Z.s, Z.p
        return Z, excess

    if solved_any:  # PTR's NLP's answer is a candidate too (its inflation is meant to keep the path clear)
        step1 = (spec, Z, info)
        if not accept(spec, Z, plugin, "PTR's NLP")[1]["ok"]:
            notes.append("PTR's NLP's answer fails the dense re-check")
    n_obs = len(scenario.obstacles)
    for name, guess, extra, lam_g in warm_starts:
        tr = UgvTranscription(M, ugv_mod.rendezvous_constraint_points(M), 0.0, (0.0,) * n_obs, True)
        for round_ in range(refinements + 1):
            spec, Z, info = solve(f"(26) from {name}, round {round_}", tr, guess, extra, lam_g)
            if not info["success"] and round_ > 0 and solved_any:  # again, from step 1's answer and multipliers
                spec, Z, info = solve(f"(26) from PTR's NLP's answer, round {round_}", tr, _as_guess(step1[1]), {},
                                      step1[2]["lam_g"])
            if not info["success"]:
                break
            solved_any = True
            cert.refinements = round_
            Zr, excess = accept(spec, Z, tr, "(26)")
            if excess["ok"]:
                break
            notes.append(
                f"(26) round {round_}: dense check: obstacles {excess['obstacle_penetration_m']:.2f} m, speed "
                f"{excess['speed_excess_mps']:.3f} m/s, sets {excess['rendezvous_excess_rel']:.2e}, nodes "
                f"{excess['position_m']:.2f} m / {excess['heading_rad']:.3f} rad / {excess['speed_mps']:.3f} m/s, "
                f"own constraints {excess['transcription_violation']:.1e}")
            margins = tuple(m + (pen + 2.0 if pen > 0.5 * PENETRATION_TOL else 0.0)
                            for m, pen in zip(tr.margins, excess["obstacle_penetrations_m"], strict=True))
            rv = excess["rendezvous_excess_rel"]
            rmargin = tr.rendezvous_margin
            if rv > 0.5 * RENDEZVOUS_TOL:
                rmargin = min(MAX_RENDEZVOUS_MARGIN, rmargin + 2.0 * rv)
            tr = dataclasses.replace(tr, margins=margins, rendezvous_margin=rmargin)
            guess, lam_g, extra = _as_guess(Zr), info["lam_g"], {}
        if cert.status == "continuous":
            break
    if cert.status != "continuous" and solved_any:
        cert.status = "nlp-only"
    cert.message = "; ".join(notes)
    cert.seconds = time.perf_counter() - t0
    return cert


# -- the command --------------------------------------------------------------------------------------------------

def certify_seed(seed: int, style: str = "broad", between_nodes: int | None = None) -> dict:
    """Draw scenario ``seed`` and certify it (a worker task: plain data)."""
    from problems.monitoring.generate import random_scenario

    scenario, _ = random_scenario(seed, style=style)
    cert = certify(scenario, between_nodes=between_nodes)
    return {"seed": seed, "clusters": len(scenario.clusters), "targets": len(scenario.targets),
            "obstacles": len(scenario.obstacles), "N": scenario.N, "window_nodes": scenario.window_nodes,
            "T0": scenario.T0, **cert.row()}


def markdown_table(rows: list[dict]) -> str:
    """The certificates as a markdown table, with a summary line."""
    lines = ["| seed | clusters | targets | obstacles | N | W | status | T_f [s] | T_f, PTR's NLP [s] | start "
             "| certified | solves | IPOPT iterations | refinements | seconds |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | --- | --- | ---: | ---: | ---: | ---: |"]
    done = [r for r in rows if "error" not in r]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['seed']} | error: {r['error'][:150]} |")
            continue
        lines.append(
            f"| {r['seed']} | {r['clusters']} | {r['targets']} | {r['obstacles']} | {r['N']} | {r['window_nodes']} "
            f"| {r['status']} | {r['T_f']:.1f} | {r['T_f_plugin']:.1f} | {r['start']} | {r.get('source', '')} "
            f"| {r['solves']} "
            f"| {r['ipopt_iterations']} | {r['refinements']} | {r['seconds']:.1f} |")
    n_cont = sum(r["status"] == "continuous" for r in done)
    n_nlp = sum(r["status"] == "nlp-only" for r in done)
    n_plugin = sum(math.isfinite(r["T_f_plugin"]) for r in done)
    secs = sorted(r["seconds"] for r in done)
    med = secs[len(secs) // 2] if secs else math.nan
    lines.append("")
    lines.append(f"{n_cont}/{len(rows)} certified along the continuous trajectory ({n_nlp} more solved but failing "
                 f"the dense re-check); IPOPT solved PTR's own NLP on "
                 f"{n_plugin}/{len(rows)}; {len(rows) - len(done)} tasks raised; median {med:.1f} s per scenario.")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1000:1010", help="A:B (A <= seed < B) or A,B,C (default 1000:1010)")
    parser.add_argument("--style", choices=("broad", "reference"), default="broad")
    parser.add_argument("--between-nodes", type=int, default=None, help="points per interval (default: the plugin's)")
    parser.add_argument("--workers", type=int, default=1, help="processes (at most 2)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/ipopt_certify.json")
    args = parser.parse_args()
    if importlib.util.find_spec("casadi") is None:
        print("casadi is not installed (pip install casadi, or the project's 'peers' extra): nothing to certify")
        return
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as err:
        parser.error(str(err))
    t0 = time.perf_counter()
    rows = map_seeds(certify_seed, seeds, args.workers, style=args.style, between_nodes=args.between_nodes,
                     on_row=lambda r: print(f"  seed {r['seed']}: {r.get('status', r.get('error'))}", flush=True))
    table = markdown_table(rows)
    print(table)
    payload = {"command": f"python -m benchmarks.ipopt_certify --seeds {args.seeds} --style {args.style}",
               "machine_cores": os.cpu_count(), "workers": min(2, args.workers), "wall_s": time.perf_counter() - t0,
               "rows": rows}
    write_results(args.out, json.dumps(payload, indent=1, default=float))
    write_results(args.out.with_suffix(".md"), table + "\n")
    print(f"wrote {args.out} and {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
