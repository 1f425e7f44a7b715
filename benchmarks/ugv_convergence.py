"""Convergence of the reference UGV solve (problem (26)): a trace per core, drawn together.

    python -m benchmarks.ugv_convergence [--label NAME] [--out benchmarks/results/ugv_convergence]
                                         [--compare LABEL=TRACE.json ...]

Solves the UGV problem of the shipped reference scenario with the shipped
``UGV_SETTINGS`` (one compiled solver, a warm-up solve first so that the timed
solve excludes compilation) and writes ``<out>/<label>.json``: per iteration
the cost, the scaled defect, the virtual control, the trust-region weight and
whether the step was accepted, plus the status, the iteration count, T_f and
the warm solve time. Every trace named by ``--compare`` (written by this same
script, on another checkout) is drawn beside it in ``<out>/ugv_convergence.png``:
each cost relative to its own final value (two transcriptions may
define the cost differently), and the defect.

The script reads only what every core's ``Result`` has had (``history`` with
``cost``, ``defect``, ``vc``, ``w_tr``; ``accepted`` where the core records
refused steps), so the trace of an older core is made by running this file
with that checkout first on the path::

    PYTHONPATH=/path/to/old/checkout python benchmarks/ugv_convergence.py --label before
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def trace_of(result, seconds: float, label: str) -> dict:
    """The JSON-ready trace of one solve."""

    def column(name: str, default: float = math.nan) -> list:
        return [float(getattr(r, name, default)) for r in result.history]

    accepted = [bool(getattr(r, "accepted", True)) for r in result.history]
    return {
        "label": label,
        "status": getattr(result.status, "label", str(result.status)),
        "iterations": len(result.history),
        "accepted_steps": sum(accepted),
        "cost": float(result.cost),
        "t_f": float(sum(result.s)),
        "solve_s": seconds,
        "trace": {"cost": column("cost"), "defect": column("defect"), "vc": column("vc"),
                  "w_tr": column("w_tr"), "accepted": accepted},
    }


def solve_reference(label: str) -> dict:
    """Solve the reference UGV problem with the shipped settings; its trace."""
    import ptr
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import load_scenario
    from problems.monitoring.uav import CASE_STUDY
    from problems.monitoring.ugv import UGV_SETTINGS, ugv_problem

    scenario = load_scenario(CASE_STUDY)
    solver = ptr.Solver(ugv_problem(scenario, recovery_law(scenario.uav)), UGV_SETTINGS)
    solver.solve()  # warm-up: compilation and caches
    t0 = time.perf_counter()
    result = solver.solve()
    return trace_of(result, time.perf_counter() - t0, label)


def plot(traces: list[dict], path: Path) -> None:
    """Each trace's cost relative to its own final cost, and its defect, against the iteration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax_gap, ax_def) = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for t in traces:
        cost = np.asarray(t["trace"]["cost"], float)
        accepted = np.asarray(t["trace"]["accepted"], bool)
        it = np.arange(1, cost.size + 1)
        final = t["cost"]  # each trace against its own end: transcriptions may define the cost differently
        gap = np.abs(cost - final) / max(abs(final), 1e-12)
        name = f"{t['label']}: {t['iterations']} it, {t['status']}, T_f {t['t_f']:.1f} s"
        line, = ax_gap.semilogy(it[accepted], np.where(gap[accepted] > 0, gap[accepted], np.nan), label=name)
        ax_def.semilogy(it[accepted], np.asarray(t["trace"]["defect"], float)[accepted], color=line.get_color())
    ax_gap.set(xlabel="iteration", ylabel="|J - J_final| / |J_final|",
               title="cost against its final value (accepted steps)")
    ax_def.set(xlabel="iteration", ylabel="max scaled defect", title="dynamics defect (accepted steps)")
    ax_gap.legend(fontsize=8)
    for ax in (ax_gap, ax_def):
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("Reference UGV problem (26), shipped settings")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--label", default="this checkout", help="name of this run's trace")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/ugv_convergence")
    parser.add_argument("--compare", action="append", default=[], metavar="LABEL=TRACE.json",
                        help="another trace to draw beside this one (repeatable)")
    parser.add_argument("--no-solve", action="store_true", help="only draw the --compare traces")
    args = parser.parse_args()
    traces = []
    for item in args.compare:
        label, _, file = item.partition("=")
        if not file:
            parser.error(f"--compare wants LABEL=TRACE.json, got {item!r}")
        data = json.loads(Path(file).read_text())
        data["label"] = label
        traces.append(data)
    if not args.no_solve:
        mine = solve_reference(args.label)
        args.out.mkdir(parents=True, exist_ok=True)
        slug = "".join(ch if ch.isalnum() else "_" for ch in args.label)
        (args.out / f"{slug}.json").write_text(json.dumps(mine, indent=1))
        print(f"{mine['label']}: {mine['status']} after {mine['iterations']} iterations "
              f"({mine['accepted_steps']} accepted), cost {mine['cost']:.6f}, T_f {mine['t_f']:.1f} s, "
              f"warm solve {mine['solve_s']:.1f} s")
        traces.append(mine)
    if traces:
        plot(traces, args.out / "ugv_convergence.png")
        print(f"wrote {args.out / 'ugv_convergence.png'}")


if __name__ == "__main__":
    main()
