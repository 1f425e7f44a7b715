"""Convergence of PTR, one PNG per problem, from ``result.history``.

    python -m benchmarks.convergence_plots [--out benchmarks/results/plots] [--cases ...]

Four panels against the iteration, log scale: the cost (and its gap to the
final cost, relative), the largest scaled dynamics defect, the l1 norm of the
virtual control, and the infinity norm of the scaled step; the trust-region
weight is drawn on the step panel's right axis. The problems are those of
``benchmarks/backends.py`` (the toys, the case-study UAV recovery and the four
OpenSCvx examples), each solved with its own settings.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _positive(a: np.ndarray) -> np.ndarray:
    """Log-scale friendly: zeros and negatives become NaN (not drawn)."""
    a = np.asarray(a, float)
    return np.where(a > 0, a, np.nan)


def plot(result, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    it = np.array([r.iteration for r in result.history])
    cost = result.trace("cost")
    final = cost[np.isfinite(cost)][-1] if np.any(np.isfinite(cost)) else np.nan
    gap = np.abs(cost - final) / max(1.0, abs(final))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    ax = axes[0, 0]
    if np.all(cost[np.isfinite(cost)] > 0):
        ax.semilogy(it, cost, "o-", ms=3, label="cost")
        ax.set_ylabel("cost")
    else:
        ax.plot(it, cost, "o-", ms=3, label="cost")
        ax.set_ylabel("cost (linear: not all > 0)")
    ax2 = ax.twinx()
    ax2.semilogy(it, _positive(gap), "s--", ms=2, color="tab:orange", label="|J - J_final| / max(1, |J_final|)")
    ax2.set_ylabel("relative gap to final cost", color="tab:orange")
    ax.set_title("cost")
    for ax, name, label in ((axes[0, 1], "defect", "max scaled defect"),
                            (axes[1, 0], "vc", "virtual control, l1"),
                            (axes[1, 1], "step", "scaled step, inf norm")):
        ax.semilogy(it, _positive(result.trace(name)), "o-", ms=3)
        ax.set_title(label)
        ax.grid(True, which="both", alpha=0.3)
    ax = axes[1, 1].twinx()
    ax.semilogy(it, result.trace("w_tr"), color="tab:gray", lw=1, alpha=0.7)
    ax.set_ylabel("w_tr", color="tab:gray")
    axes[0, 0].grid(True, which="both", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("iteration")
    fig.suptitle(f"{title}: {result.status.label} after {result.iterations} iterations")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def slug(label: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")


def main() -> None:
    import dataclasses

    import ptr
    from benchmarks.backends import cases

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/plots")
    parser.add_argument("--cases", default=None, help="comma-separated labels (default: all)")
    args = parser.parse_args()
    all_cases = cases()
    for label in (args.cases.split(",") if args.cases else all_cases):
        problem, settings, constants = all_cases[label]()
        result = ptr.Solver(problem, dataclasses.replace(settings, verbose=False)).solve(constants=constants)
        path = args.out / f"{slug(label)}.png"
        plot(result, label, path)
        print(f"{path}  {result.status.label} {result.iterations} iterations")


if __name__ == "__main__":
    main()
