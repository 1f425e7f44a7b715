"""The run record of a simulated execution (issue 17): what the viewer and the report need to show one run.

    record = run_record(report, plan)             # from simulate_plan(...) with trace_run = r
    write_run_record("out/run.json", record)      # atomically
    record = read_run_record("out/run.json")      # checked: RunRecordError names the key at fault

``ptr-mission simulate ... --out DIR`` writes it as ``DIR/run.json`` (format ``ptr-mission-run/1``,
docs/mission.md "The run record"), beside the energy figure, ``DIR/simulation.md`` (:func:`problems.monitoring.
report.render_run`) and ``DIR/simulation.html`` (the viewer with the run, :mod:`problems.monitoring.viewer`).
It is a file of its own: the plan format (``ptr-mission-plan/1``) is not changed, and the record names the
plan it executed by its scenario, ``T_f`` and the SHA-256 of its canonical JSON (:func:`plan_digest`).

Contents, all times absolute [s], positions [m], energies [J]:

* ``simulation``: runs, seed, the monitoring model, the early-return policy, the disturbance's and the
  re-planning's parameters (null when off);
* ``summary``: over all runs, the sorties, the rendezvous lost (by why: ``position``, not recovered within
  epsilon at the 1 m slack; ``energy``, over E_max), the failures per item, the re-plans
  (:func:`problems.monitoring.simulate.replan_summary`);
* ``runs``: one row per run (rendezvous lost, total monitoring, the UGV's arrival, lateness, distance from
  its path, stops; the re-plans);
* ``run``: the recorded run (``trace_run``) in full: ``ugv``, its actual trajectory sampled every
  ``UGV_STEP`` seconds from ``T0`` to its arrival (or the end of the driving) and its stops (null when
  the UGV is undisturbed: it is then on its plan); ``sorties``, per sortie of the plan the actual times
  (end of monitoring ``t_depart``, departure ``t_leave``), how it returned, the energies, the rendezvous
  level, whether the rendezvous was lost and why, the failures' messages, the flown path and the energy
  spent (flight and monitoring draw) over the sortie; ``replans``, every re-plan of the run (time, why,
  wall solve time, status, adopted, fallback to the law (27), iterations, forecast move);
  ``ugv_replans``, every re-plan of the rest of the UGV plan (time, why, lateness, wall solve and
  solver-building time, status, adopted, whether launches held for it were re-planned on the plan in force,
  PTR's status and iterations, intervals, the final time before and after), and ``ugv_tracks``, each adopted
  UGV plan's nodes (``t_start``, ``t``, ``x``, ``y``; empty without one). The UGV side's keys are empty lists
  (``summary.ugv_replans`` and ``simulation.ugv_replan`` null) when it is off; a reader of an older record
  without them reads them as such.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from problems.monitoring.outputs import write_atomically

FORMAT = "ptr-mission-run/1"
FILENAME = "run.json"
UGV_STEP = 1.0  # s, the actual UGV's sampling in the record
FLIGHT_EVERY = 2  # every n-th sample of a flown path (and its ends), display only
ENERGY_EVERY = 4  # every n-th sample of an energy trace (and its ends)


class RunRecordError(ValueError):
    """A run record cannot be read or does not follow ``ptr-mission-run/1``; the message names the key."""


def _f(x: Any, digits: int = 4) -> float | None:
    """A float rounded to ``digits`` decimals, None for NaN or infinity (JSON has neither)."""
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _list(a: Any, digits: int) -> list:
    return [_f(v, digits) for v in np.asarray(a, float).ravel()]


def _thin(n: int, every: int) -> np.ndarray:
    keep = np.zeros(n, bool)
    keep[::every] = True
    if n:
        keep[-1] = True
    return keep


def plan_digest(plan: Any) -> str:
    """SHA-256 of the plan's canonical JSON (sorted keys, no spaces): the record names the plan it ran."""
    text = json.dumps(plan, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def lost_because(failures: Any) -> str | None:
    """Why a rendezvous was lost: ``position`` (a ``recovery`` failure), ``energy`` (over E_max), both
    (``position+energy``), or None when it was not."""
    items = {f.item for f in failures}
    why = [name for name, item in (("position", "recovery"), ("energy", "energy")) if item in items]
    return "+".join(why) or None


def _ugv(actual: Any, T0: float, t_end: float) -> dict[str, Any]:
    n = max(math.ceil((t_end - T0) / UGV_STEP - 1e-9), 1)
    times = np.minimum(T0 + UGV_STEP * np.arange(n + 1), t_end)
    X = np.array([actual.state(float(t)) for t in times])
    return {"t": _list(times, 3), "x": _list(X[:, 0], 3), "y": _list(X[:, 1], 3), "theta": _list(X[:, 2], 5),
            "v": _list(X[:, 3], 4), "stops": [[_f(a, 3), _f(d, 3)] for a, d in actual.stops],
            "arrival": None if actual.arrival is None else _f(actual.arrival, 3),
            "lateness": _f(actual.lateness, 3), "deviation": _f(actual.deviation, 3)}


def _sortie(o: Any) -> dict[str, Any]:
    row: dict[str, Any] = {
        "sortie": o.sortie, "target": o.target, "uav": o.uav, "gamma": _f(o.gamma, 3),
        "t_l": _f(o.t_l), "t_b": _f(o.t_b), "t_e": _f(o.t_e), "t_r": _f(o.t_r),
        "t_depart": _f(o.t_depart), "t_leave": _f(o.t_leave if o.t_leave is not None else o.t_depart),
        "left_on_energy": bool(o.early), "mode": o.mode.value, "replans": int(o.replans),
        "energy": {"launch": _f(o.energy_launch, 3), "station": _f(o.energy_station, 3),
                   "monitoring": _f(o.energy_monitoring, 3), "return": _f(o.energy_return, 3),
                   "total": _f(o.energy_total, 3)},
        "V_c": _f(o.V_c, 9), "p_g": _list(o.p_g, 3) if o.p_g is not None else None,
        "x_r": _list(o.x_r, 4) if o.x_r is not None else None,
        "lost": bool(o.lost), "lost_because": lost_because(o.failures),
        "failures": [{"item": f.item, "message": f.message} for f in o.failures],
        "flight": None, "energy_trace": None,
    }
    if o.flight is not None:
        t, P = o.flight
        keep = _thin(t.size, FLIGHT_EVERY)
        row["flight"] = {"t": _list(t[keep], 3), "x": _list(P[keep, 0], 3), "y": _list(P[keep, 1], 3)}
    if o.trace is not None:
        t, E = o.trace
        keep = _thin(t.size, ENERGY_EVERY)
        row["energy_trace"] = {"t": _list(t[keep], 3), "e": _list(E[keep], 2)}
    return row


def _replan(r: Any) -> dict[str, Any]:
    return {"sortie": r.sortie, "target": r.target, "uav": r.uav, "t": _f(r.t), "reason": r.reason,
            "solve_s": _f(r.solve_s, 5), "status": r.status, "adopted": bool(r.adopted), "fallback": bool(r.fallback),
            "given_up": bool(getattr(r, "given_up", False)), "iterations": int(r.iterations),
            "moved": _f(r.moved, 3), "energy": _f(r.energy, 3), "T": _f(r.T, 3), "goal": _list(r.goal, 3)}


def _ugv_replan(r: Any) -> dict[str, Any]:
    return {"t": _f(r.t), "reason": r.reason, "lateness": _f(r.lateness, 3), "solve_s": _f(r.solve_s, 5),
            "compile_s": _f(r.compile_s, 3), "check_s": _f(r.check_s, 4), "status": r.status,
            "adopted": bool(r.adopted), "held": bool(r.held), "ptr_status": r.ptr_status,
            "iterations": int(r.iterations), "intervals": int(r.intervals), "T_f": _f(r.T_f, 3),
            "T_f_before": _f(r.T_f_before, 3)}


def _plain(summary: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (_plain(v) if isinstance(v, Mapping) else (_f(v, 6) if isinstance(v, float) else v))
            for k, v in summary.items()}


def run_record(report: Any, plan: Mapping[str, Any]) -> dict[str, Any]:
    """The record (``ptr-mission-run/1``) of a :class:`~problems.monitoring.simulate.SimulationReport` whose
    ``trace_run`` was kept (``simulate_plan(..., trace_run=r)``); ``plan`` the parsed plan it executed.
    ``ValueError`` when the report kept no run."""
    from problems.monitoring.simulate import replan_summary, ugv_replan_summary

    r = report.trace_run
    mine = [o for o in report.outcomes if o.run == r]
    if r is None or not mine or any(o.trace is None for o in mine):
        raise ValueError("run_record: the report kept no traced run (simulate_plan(..., trace_run=r))")
    counts = {"position": 0, "energy": 0}
    for o in report.outcomes:
        why = lost_because(o.failures) or ""
        for k in counts:
            counts[k] += k in why.split("+")
    T0 = float(plan["ugv"]["t"][0])
    t_end = max([float(plan["T_f"])] + [o.t_r for o in mine])
    actual = report.traced_ugv
    if actual is not None:
        horizon = actual.t0 + actual.dt * (actual.X.shape[0] - 1)
        t_end = min(max(t_end, actual.arrival if actual.arrival is not None else horizon), horizon)
    runs = []
    per_run = {}
    for rec in report.replans:
        per_run[rec.run] = per_run.get(rec.run, 0) + 1
    ugv_records = getattr(report, "ugv_replans", [])
    ugv_per_run: dict[int, int] = {}
    for rec in ugv_records:
        ugv_per_run[rec.run] = ugv_per_run.get(rec.run, 0) + 1
    ugv_settings = getattr(report, "ugv_replan", None)
    for row in report.runs_summary():
        u = row.ugv
        runs.append({"run": row.run, "sorties": row.sorties, "lost": row.lost, "monitoring": _f(row.monitoring, 3),
                     "replans": per_run.get(row.run, 0), "ugv_replans": ugv_per_run.get(row.run, 0),
                     "ugv": None if u is None else {
                         "arrival": None if u.arrival is None else _f(u.arrival, 3), "lateness": _f(u.lateness, 3),
                         "deviation": _f(u.deviation, 3), "stops": u.stops, "stopped": _f(u.stopped, 3)}})
    model = asdict(report.model)
    return {
        "format": FORMAT,
        "scenario": report.scenario,
        "plan": {"scenario": plan.get("scenario"), "T_f": _f(plan["T_f"], 6), "sha256": plan_digest(plan)},
        "simulation": {
            "runs": report.runs, "seed": report.seed, "model": model, "model_text": report.model.describe(),
            "early_return": report.execution.early_return.name.lower(),
            "energy_max": report.energy_max, "epsilon": report.epsilon,
            "disturbance": None if report.disturbance is None else {
                **{k: v for k, v in asdict(report.disturbance).items() if k != "stops"},
                "stops": [list(s) for s in report.disturbance.stops]},
            "disturbance_text": None if report.disturbance is None else report.disturbance.describe(),
            "replan": None if report.replan is None else asdict(report.replan),
            "replan_text": None if report.replan is None else report.replan.describe(),
            "ugv_replan": None if ugv_settings is None else asdict(ugv_settings),
            "ugv_replan_text": None if ugv_settings is None else ugv_settings.describe(),
        },
        "summary": {
            "sorties": len(report.outcomes), "lost": report.lost(), "lost_because": counts,
            "failures": report.counts(), "failed_runs": report.failed_runs,
            "replans": _plain(replan_summary(report)) if report.replan is not None else None,
            "ugv_replans": _plain(ugv_replan_summary(report)) if ugv_settings is not None else None,
        },
        "runs": runs,
        "run": {
            "run": r, "T0": _f(T0), "t_end": _f(t_end),
            "lost": sum(o.lost for o in mine),
            "ugv": None if actual is None else _ugv(actual, T0, t_end),
            "sorties": [_sortie(o) for o in mine],
            "replans": [_replan(x) for x in report.replans if x.run == r],
            "ugv_replans": [_ugv_replan(x) for x in ugv_records if x.run == r],
            "ugv_tracks": [{"t_start": _f(sch.t[0]), "t": _list(sch.t, 3), "x": _list(sch.X[:, 0], 3),
                            "y": _list(sch.X[:, 1], 3)} for sch in getattr(report, "traced_tracks", [])],
        },
    }


def write_run_record(path: str | Path, record: Mapping[str, Any]) -> Path:
    """Write ``record`` as JSON to ``path`` atomically (NaN never appears: :func:`run_record` writes null)."""
    write_atomically(path, json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n")
    return Path(path)


# --------------------------------------------------------------------------------------------------- reading


def _need(obj: Any, key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise RunRecordError(f"{where}{key}: required key is missing")
    value = obj[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise RunRecordError(f"{where}{key}: must be {names}, got {type(value).__name__}")
    return value


def _series(obj: Any, where: str, keys: tuple[str, ...]) -> None:
    n = None
    for k in keys:
        values = _need(obj, k, where, list)
        if any(v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))) for v in values):
            raise RunRecordError(f"{where}{k}: must be a list of numbers")
        if n is not None and len(values) != n:
            raise RunRecordError(f"{where}{k}: {len(values)} values, {keys[0]} has {n}")
        n = len(values)
    t = [v for v in obj[keys[0]] if v is not None]
    if len(t) != len(obj[keys[0]]) or any(b < a for a, b in itertools.pairwise(t)):
        raise RunRecordError(f"{where}{keys[0]}: must be non-decreasing numbers")


def check_run_record(record: Any, plan: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``record`` if it follows ``ptr-mission-run/1`` (the keys the viewer and the report read), else
    ``RunRecordError`` naming the first key at fault; with ``plan``, also that it is the record of that plan."""
    if not isinstance(record, dict):
        raise RunRecordError("not a JSON object")
    fmt = record.get("format")
    if fmt != FORMAT:
        raise RunRecordError(f"format: {fmt!r}, expected {FORMAT!r}")
    _need(record, "scenario", "", str)
    p = _need(record, "plan", "", dict)
    _need(p, "sha256", "plan.", str)
    sim = _need(record, "simulation", "", dict)
    for k in ("runs", "seed"):
        _need(sim, k, "simulation.", int)
    summary = _need(record, "summary", "", dict)
    for k in ("sorties", "lost"):
        _need(summary, k, "summary.", int)
    _need(record, "runs", "", list)
    run = _need(record, "run", "", dict)
    _need(run, "run", "run.", int)
    for k in ("T0", "t_end"):
        _need(run, k, "run.", (int, float))
    if "ugv" not in run:
        raise RunRecordError("run.ugv: required key is missing (null when the UGV is undisturbed)")
    if run["ugv"] is not None:
        _series(_need(run, "ugv", "run.", dict), "run.ugv.", ("t", "x", "y", "theta", "v"))
    for i, s in enumerate(_need(run, "sorties", "run.", list)):
        where = f"run.sorties[{i}]."
        for k in ("sortie", "target", "uav"):
            _need(s, k, where, int)
        for k in ("t_l", "t_b", "t_e", "t_r", "t_depart", "t_leave"):
            _need(s, k, where, (int, float))
        _need(s, "lost", where, bool)
        _need(s, "mode", where, str)
        _need(s, "failures", where, list)
        _series(_need(s, "flight", where, dict), where + "flight.", ("t", "x", "y"))
        _series(_need(s, "energy_trace", where, dict), where + "energy_trace.", ("t", "e"))
    for i, x in enumerate(run.get("ugv_replans", [])):
        where = f"run.ugv_replans[{i}]."
        _need(x, "t", where, (int, float))
        for k in ("reason", "status"):
            _need(x, k, where, str)
        _need(x, "adopted", where, bool)
    for i, x in enumerate(run.get("ugv_tracks", [])):
        _series(x, f"run.ugv_tracks[{i}].", ("t", "x", "y"))
    for i, x in enumerate(_need(run, "replans", "run.", list)):
        where = f"run.replans[{i}]."
        for k in ("sortie", "target", "uav"):
            _need(x, k, where, int)
        _need(x, "t", where, (int, float))
        for k in ("reason", "status"):
            _need(x, k, where, str)
        for k in ("adopted", "fallback", "given_up"):
            _need(x, k, where, bool)
    if plan is not None:
        digest = plan_digest(plan)
        if p["sha256"] != digest:
            raise RunRecordError(f"plan.sha256: the record is of another plan ({p['sha256'][:12]}..., this plan's "
                                 f"is {digest[:12]}...)")
        planned = dict(enumerate(plan.get("sorties", [])))
        for i, s in enumerate(run["sorties"]):
            if s["sortie"] not in planned or planned[s["sortie"]].get("target") != s["target"]:
                raise RunRecordError(f"run.sorties[{i}].sortie = {s['sortie']}: not a sortie of the plan (target "
                                     f"{s['target']})")
    return record


def read_run_record(path: str | Path, plan: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Read and check a run record file (:func:`check_run_record`); ``RunRecordError`` names the file."""
    path = Path(path)
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise RunRecordError(f"{path}: no such run record") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise RunRecordError(f"{path}: not valid JSON ({err})") from None
    try:
        return check_run_record(record, plan)
    except RunRecordError as err:
        raise RunRecordError(f"{path}: {err}") from None


# --------------------------------------------------------------------------------------------------- outputs

REPORT = "simulation.md"
VIEWER = "simulation.html"


def write_run_outputs(out: str | Path, scenario: Any, plan: Mapping[str, Any], report: Any) -> list[Path]:
    """``ptr-mission simulate --out DIR``: the energy figure, ``run.json``, ``simulation.md`` (the report's
    section, :func:`problems.monitoring.report.render_run`) and ``simulation.html`` (the viewer over the run),
    staged and moved into ``out`` together once all are written (:class:`~problems.monitoring.outputs.
    StagedOutputs`): an error or a kill leaves ``out`` as it was. Returns the paths written."""
    from problems.monitoring.outputs import StagedOutputs
    from problems.monitoring.report import render_run
    from problems.monitoring.simulate import FIGURE, energy_figure
    from problems.monitoring.viewer import write_viewer

    record = check_run_record(run_record(report, plan), plan)
    with StagedOutputs(out) as stage:
        energy_figure(report, stage.path(FIGURE), run=report.trace_run)
        write_run_record(stage.path(FILENAME), record)
        text = f"# Simulation of {report.scenario}\n\n" + render_run(record)
        write_atomically(stage.path(REPORT), text)
        write_viewer(stage.path(VIEWER), scenario, plan, None, run=record)
        return stage.commit(order=(FIGURE, REPORT, VIEWER, FILENAME))
