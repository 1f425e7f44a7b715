"""The paper's Fig. 2: the reachable sets, their envelope, and the two recoveries.

    python -m problems.monitoring.figure2 [--out fig2.png] [--gamma 6000]

Panels: (a) position slices of R_c (12) and R_e(gamma) (14) around the target,
with the linear-law (27) and optimized (28) recoveries to a rendezvous point
on the border of R_K (15); (b) the velocity projection of R_c against v_max;
(c) the acceleration projection ``K R_c`` against a_max; (d) the energy spent
over time by both recoveries, with T_rec and the optimized recovery time.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from problems.monitoring.reachable import Ellipse, RecoveryLaw, recovery_law
from problems.monitoring.recovery import RecoveryPlan, RecoveryPlanner
from problems.monitoring.uav import UavParameters, case_study_uav


def projection(P: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Matrix M of the projection ``{y = rows x : x^T P x <= 1} = {y^T M y <= 1}``."""
    Q = np.linalg.inv(P)
    return np.linalg.inv(rows @ Q @ rows.T)


def draw(law: RecoveryLaw, plan: RecoveryPlan, gamma: float, out: Path) -> Path:
    """Render Fig. 2 to ``out`` (PNG), written beside and then renamed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    uav: UavParameters = law.uav
    p_m = plan.linear.X[0, :2]
    fig, axes = plt.subplots(2, 2, figsize=(11, 9.5))
    ax = axes[0, 0]
    for ell, label, style in (
        (law.R_c(p_m), r"$\mathcal{R}_c$ (12)", "-"),
        (law.R_e(p_m, gamma), rf"$\mathcal{{R}}_e(\gamma={gamma:g})$ (14)", "--"),
    ):
        b = ell.boundary(400)
        ax.plot(b[:, 0], b[:, 1], style, label=label)
    ax.plot(*plan.linear.X[:, :2].T, color="tab:red", lw=5, alpha=0.45, label="linear law (27)")
    if plan.optimized:
        ax.plot(*plan.trajectory.X[:, :2].T, "o-", ms=3, color="tab:green", label="optimized (28)")
    ax.plot(*p_m, "k*", ms=12, label="target $p_m$")
    ax.plot(*plan.linear.X[-1, :2], "ks", ms=7, label="rendezvous (border of $\\mathcal{R}_K$)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("(a) position slices and recoveries")
    ax.legend(fontsize=8, loc="lower left")

    rows_v = np.hstack([np.zeros((2, 2)), np.eye(2)])
    for ax, M, bound, title, unit in (
        (axes[0, 1], projection(law.P_c, rows_v), uav.v_max, "(b) velocity projection of $\\mathcal{R}_c$", "m/s"),
        (axes[1, 0], np.linalg.inv(law.K @ np.linalg.inv(law.P_c) @ law.K.T), uav.a_max,
         "(c) acceleration $K\\,\\mathcal{R}_c$", "m/s$^2$"),
    ):
        b = Ellipse(np.zeros(2), M, 1.0).boundary(400)
        ax.plot(b[:, 0], b[:, 1], label="projection")
        theta = np.linspace(0, 2 * np.pi, 400)
        ax.plot(bound * np.cos(theta), bound * np.sin(theta), "k--", label=f"bound {bound:g} {unit}")
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xlabel(f"x [{unit}]")
        ax.set_ylabel(f"y [{unit}]")
        ax.legend(fontsize=8)

    ax = axes[1, 1]
    t0 = plan.linear.t[0]
    ax.plot(plan.linear.t - t0, plan.linear.E, color="tab:red", label="linear law (27)")
    if plan.optimized:
        ax.plot(plan.trajectory.t - t0, plan.trajectory.E, "o-", ms=3, color="tab:green", label="optimized (28)")
        ax.axvline(plan.t_e - t0, color="tab:green", ls=":", label=rf"$\tilde t_e$: $\tilde T_{{rec}}$ = "
                   f"{plan.t_r - plan.t_e:.1f} s")
    ax.axvline(0.0, color="tab:red", ls=":", label=f"$t_e$: $T_{{rec}}$ = {law.T_rec:.1f} s")
    ax.axhline(gamma, color="k", ls="--", label=rf"$\gamma$ = {gamma:g}")
    ax.set_xlabel("time since $t_e = t_r - T_{rec}$ [s]")
    ax.set_ylabel("energy spent")
    ax.set_title("(d) energy over time")
    ax.legend(fontsize=8, loc="lower right")
    fig.suptitle("Reachable sets and recoveries (paper Fig. 2)")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, out)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m problems.monitoring.figure2 [--out PNG] [--gamma G]``: draw Fig. 2."""
    parser = argparse.ArgumentParser(description="Draw the paper's Fig. 2 for the case-study UAV.")
    parser.add_argument("--out", type=Path, default=Path("out/fig2_reachable_sets.png"))
    parser.add_argument("--gamma", type=float, default=None, help="return budget (default: gamma_max)")
    args = parser.parse_args(argv)
    uav = case_study_uav()
    gamma = uav.gamma_max if args.gamma is None else args.gamma
    if not 0 < gamma <= uav.gamma_max:
        parser.error(f"--gamma must lie in (0, gamma_max = {uav.gamma_max}], got {gamma}")
    law = recovery_law(uav)
    p_m = np.zeros(2)
    p_r = law.border_point(p_m, gamma, np.array([1.0, 0.35]), frac=1 - 1e-6)
    plan = RecoveryPlanner(law).plan(p_m, p_r, law.T_rec, gamma)
    path = draw(law, plan, gamma, args.out)
    print(f"{path}: T_rec {law.T_rec:.1f} s, optimized recovery {plan.t_r - plan.t_e:.1f} s; "
          f"energy {plan.linear.E[-1]:.0f} (27) vs {plan.energy:.0f} ({'28' if plan.optimized else '27'}); "
          f"{plan.message}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
