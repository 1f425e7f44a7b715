"""The plan file ``ptr-mission-plan/1`` (shared/spec/plan-format.md).

``plan_dict`` turns a :class:`~problems.monitoring.mission.Mission` into the
format's dictionary (required keys exactly as specified, plus a few extra
keys the format allows: ``status_detail``, the UGV problem's PTR outcome
where ``status`` can only say ``failed``; per-sortie monitoring times and
messages; the timings; ``clustering``, whether the clusters in
``windows[].targets`` were given by the scenario or computed by the planner,
with the order chosen). It is written with :func:`~problems.monitoring.outputs.write_atomically`,
so an interrupted run never leaves a truncated file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from problems.monitoring.mission import Mission, Sortie
from problems.monitoring.outputs import write_atomically
from problems.monitoring.recovery import UavTrajectory

FORMAT = "ptr-mission-plan/1"


def _rows(a: np.ndarray) -> list:
    return np.asarray(a, float).tolist()


def _leg(traj: UavTrajectory, energy: float) -> dict[str, Any]:
    return {"t": _rows(traj.t), "x": _rows(traj.X), "u": _rows(traj.U), "energy": float(energy)}


def _sortie(s: Sortie) -> dict[str, Any]:
    rec, lau = s.recovery, s.launch
    return {
        "uav": s.uav,
        "target": s.target,
        "cluster": s.cluster,
        "t_l": float(lau.t_l),
        "t_b": float(lau.t_b),
        "t_e": float(rec.t_e),
        "t_r": float(rec.t_r),
        "launch": _leg(lau.trajectory, lau.energy),
        "recovery": _leg(rec.trajectory, rec.energy),
        # Extra keys (allowed by the format):
        "gamma": s.gamma,
        "monitoring_s": s.monitoring,
        "monitoring_linear_s": s.monitoring_linear,
        "recovery_optimized": bool(rec.optimized),
        "recovery_message": rec.message,
        "launch_message": lau.message,
    }


def plan_dict(mission: Mission) -> dict[str, Any]:
    """The plan file's content for ``mission``."""
    sc, law, ugv = mission.scenario, mission.law, mission.ugv
    res = ugv.result
    windows = []
    for c, (k1, k2) in zip(sc.clusters, ugv.windows, strict=True):
        windows.append({
            "cluster": c.index,
            "targets": list(c.target_ids),
            "k1": int(k1),
            "k2": int(k2),
            "t1": float(ugv.t[k1]),
            "t2": float(ugv.t[k2]),
            "gamma": [float(ugv.gamma[j]) for j in c.target_ids],
        })
    solver: dict[str, Any] = {
        "ugv": {
            "iterations": int(ugv.iterations),
            "converged": bool(res.converged),
            "time_s": ugv.solve_s,
            "compile_s": float(ugv.compile_s),
            "status": res.status.label,
            "message": res.message,
            "attempts": [
                {"w_tr": float(r.history[0].w_tr) if r.history else None, "status": r.status.label,
                 "iterations": int(r.iterations)}
                for r in (ugv.attempts or (res,))
            ],
        }
    }
    for s in mission.sorties:
        solver[f"recovery_{s.target}"] = {
            "iterations": int(s.recovery.iterations),
            "converged": bool(s.recovery.optimized),
            "message": s.recovery.message,
        }
        solver[f"launch_{s.target}"] = {
            "iterations": int(s.launch.iterations),
            "converged": bool(s.launch.converged),
            "message": s.launch.message,
        }
    return {
        "format": FORMAT,
        "scenario": sc.name,
        "status": mission.status,
        "status_detail": mission.status_detail,  # extra key: the PTR outcome that "failed" folds together
        "T_f": float(ugv.t[-1]),
        "reachable_set": {
            "K": _rows(law.K),
            "P_c": _rows(law.P_c),
            "P_e": _rows(law.P_e),
            "T_rec": float(law.T_rec),
        },
        "ugv": {"t": _rows(ugv.t), "x": _rows(ugv.X), "u": _rows(ugv.U)},
        "windows": windows,
        "sorties": [_sortie(s) for s in mission.sorties],
        "solver": solver,
        "monitoring": {
            "total_s": float(sum(s.monitoring for s in mission.sorties)),
            "total_linear_s": float(sum(s.monitoring_linear for s in mission.sorties)),
        },
        "timings": {k: float(v) for k, v in mission.timings.items()},
        # Extra key: whether the clusters (windows[].targets) were given or computed, and their order.
        "clustering": mission.clustering or {"source": "given"},
    }


def write_plan(path: Path, mission: Mission) -> dict[str, Any]:
    """Write ``plan.json`` for ``mission`` atomically; return its content."""
    plan = plan_dict(mission)
    write_atomically(path, json.dumps(plan, indent=1))
    return plan


def read_plan(path: Path) -> dict[str, Any]:
    """Load a plan file and check its format tag."""
    plan = json.loads(Path(path).read_text())
    if plan.get("format") != FORMAT:
        raise ValueError(f"{path}: format = {plan.get('format')!r}: must be {FORMAT!r}")
    return plan
