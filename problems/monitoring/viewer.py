"""The mission viewer: one self-contained HTML page that plays a plan in time.

    ptr-mission view PLAN [--scenario SCENARIO] [--out mission.html] [--run RUN_JSON]

(``ptr-mission plan`` writes ``mission.html`` beside ``plan.json`` as well; ``ptr-mission simulate --out DIR``
writes ``DIR/simulation.html``, the page over a simulated run.)

With a run record (``--run``, :mod:`problems.monitoring.run_record`) the page shows the simulated run over
the plan: the UGV's actual path and the UAVs' flown paths, the vehicles moving as they did in the run (the
planned UGV beside the actual one), the re-plans and the rendezvous lost (docs/mission.md, "The viewer").

The page shows the map (obstacles (6), targets coloured by cluster, each
target's rendezvous set R_K(p_m, gamma_e) (15), the integrated UGV path (18)
with its nodes, the window nodes of (20) filled, every launch and recovery
leg), a time slider and a play button that move the UGV and every UAV along
their integrated trajectories (:mod:`problems.monitoring.timeline`), each
UAV's phase (on the UGV, launch, monitoring, recovery) as a colour on the map
and as a line of text, and three panels on the same time axis with a cursor
at the current time: the UAVs' phases, the UGV's speed against (19a), and the
selected UAV's flight energy (5) against its budgets (E_max, E_max - gamma_e
of (15), the launch budget of (29)). Hovering a target gives its gamma_e,
t_l, t_b, t_e, t_r and monitoring time. When the plan fails the independent
check (:mod:`problems.monitoring.check`), the page says so at the top and
marks every violation it can place (:mod:`problems.monitoring.violation_places`)
on the map; a click on one moves the time there.

Built with Bokeh: its standalone output inlines BokehJS (about 1.7 MB with the
widgets), so the page opens offline with no server and makes no network
request, and its ``CustomJS`` callbacks let one small script
(``viewer.js``) evaluate the trajectories at any instant in the browser, so
the time resolution does not depend on the file's size. (Plotly's inlined
library alone is 4.8 MB, nearly the whole 5 MB budget, and its animation
frames would each carry a copy of the moving data.)

The page carries the trajectories thinned for display only
(:mod:`problems.monitoring.display`): the UGV as Hermite knots within
``DISPLAY_TOL`` of its integration, the UAV legs as the plan's own points
(exact, the double integrator under first-order hold being a cubic per step).
"""

from __future__ import annotations

import argparse
import html
import json
import math
import sys
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from problems.monitoring.display import DISPLAY_TOL, thin_hermite
from problems.monitoring.figures import (
    integrate_uav_leg,
    position_blocks,
    rendezvous_boundary,
    target_gammas,
)
from problems.monitoring.outputs import write_atomically
from problems.monitoring.plan_reader import Leg
from problems.monitoring.run_record import FORMAT
from problems.monitoring.scenario import Scenario
from problems.monitoring.timeline import Timeline
from problems.monitoring.violation_places import Place, locate

#: Output name beside plan.json.
FILENAME = "mission.html"
#: Playback speeds offered (simulated seconds per second); the default is the smallest that plays the
#: whole mission in at most ``PLAYBACK_S`` seconds.
SPEEDS = (1, 2, 5, 10, 20, 50, 100, 150, 200, 300, 500, 1000, 2000, 5000, 10000, 20000, 50000)
PLAYBACK_S = 45.0

PHASE_COLORS = {"on_ugv": "#7f7f7f", "launch": "#1f77b4", "monitoring": "#2ca02c", "recovery": "#d62728"}
PHASE_NAMES = {"on_ugv": "on the UGV", "launch": "launch", "monitoring": "monitoring", "recovery": "recovery"}
UGV_COLOR = "#ff7f0e"
OBSTACLE_COLOR = "#8c6d46"
# cluster colours: none of the phase colours, the UGV's orange nor the obstacles' brown
CLUSTER_COLORS = ("#9467bd", "#17becf", "#e377c2", "#bcbd22", "#393b79", "#637939", "#7b4173", "#3182bd")
VIOLATION_COLOR = "#e6004c"
MAP_WIDTH, SIDE_WIDTH, PANEL_HEIGHT = 980, 470, 165

_CSS = """
.ptr-readout { font: 12px/1.35 system-ui, sans-serif; }
.ptr-readout .ptr-time { font-size: 15px; font-weight: 600; margin-bottom: 4px; }
.ptr-readout .dim { color: #666; font-weight: 400; font-size: 12px; }
.ptr-readout table { border-collapse: collapse; width: 100%; }
.ptr-readout th { text-align: right; font-weight: 500; color: #555; border-bottom: 1px solid #ccc; padding: 1px 4px;
  white-space: nowrap; }
.ptr-readout td { padding: 2px 4px; vertical-align: top; border-bottom: 1px solid #eee; }
.ptr-readout td.x, .ptr-readout td.y, .ptr-readout td.v, .ptr-readout td.e { text-align: right;
  font-variant-numeric: tabular-nums; white-space: nowrap; }
.ptr-readout td.who { white-space: nowrap; font-weight: 600; }
.ptr-readout tr.sel td { background: #fff7d6; }
.ptr-readout .sw { display: inline-block; width: 10px; height: 10px; border-radius: 5px; margin-right: 4px; }
.ptr-head { font: 13px/1.4 system-ui, sans-serif; }
.ptr-head h2 { font-size: 17px; margin: 2px 0 4px 0; }
.ptr-verdict { padding: 4px 8px; border-radius: 4px; margin: 2px 0; }
.ptr-ok { background: #e3f4e1; border: 1px solid #8bc48a; }
.ptr-fail { background: #fde4e4; border: 1px solid #e08a8a; }
.ptr-none { background: #eee; border: 1px solid #bbb; }
.ptr-verdict ul { max-height: 230px; overflow-y: auto; margin: 4px 0; }
.ptr-verdict li { margin: 1px 0; }
.ptr-verdict a { color: #a00; cursor: pointer; text-decoration: underline; }
"""


class ViewerInputError(ValueError):
    """The plan cannot be shown; the message names the file or key at fault."""


# --------------------------------------------------------------------------------------------------- data


def _r(a: Any, digits: int) -> list:
    """A list of floats rounded to ``digits`` (None for NaN), for the page's JSON."""
    return [None if not math.isfinite(v) else round(float(v), digits) for v in np.asarray(a, float).ravel()]


def _a(a: Any, digits: int) -> np.ndarray:
    """A float array rounded to ``digits`` (NaN kept: it breaks Bokeh's lines), for the page's glyphs."""
    return np.round(np.asarray(a, float), digits)


def _every(n: int, *arrays: np.ndarray) -> list[np.ndarray]:
    """Every ``n``-th sample of each array, the first and last, and the NaN separators with the samples on
    either side of them (so that each piece of a NaN-separated line keeps its ends); display only."""
    size = len(arrays[0])
    keep = np.zeros(size, bool)
    keep[::n] = True
    if size:
        keep[[0, -1]] = True
    gaps = np.flatnonzero(np.any([np.isnan(np.asarray(a, float)).reshape(size, -1).any(axis=1) for a in arrays],
                                 axis=0))
    for offset in (-1, 0, 1):
        idx = gaps + offset
        keep[idx[(idx >= 0) & (idx < size)]] = True
    return [np.asarray(a)[keep] for a in arrays]


def default_speed(duration: float) -> int:
    """The smallest of ``SPEEDS`` that plays ``duration`` simulated seconds in at most ``PLAYBACK_S``."""
    return next((s for s in SPEEDS if duration / s <= PLAYBACK_S), SPEEDS[-1])


def ugv_knots(timeline: Timeline, tol: float = DISPLAY_TOL) -> dict[str, np.ndarray]:
    """The UGV path as Hermite knots, interval by interval (both ends of each kept): ``t, x, y, vx, vy,
    theta`` (theta unwrapped, so that it can be interpolated)."""
    u = timeline.ugv
    parts = []
    for k in range(len(u.t_nodes) - 1):
        sel = u.interval == k
        t, x = u.t[sel], u.x[sel]
        if t.size < 2 or t[-1] <= t[0]:
            continue
        v = np.column_stack([x[:, 3] * np.cos(x[:, 2]), x[:, 3] * np.sin(x[:, 2])])
        idx = thin_hermite(t, x[:, :2], v, tol)
        parts.append(np.column_stack([t[idx], x[idx, :2], v[idx], x[idx, 2]]))
    k = np.vstack(parts)
    k[:, 5] = np.unwrap(k[:, 5])
    return dict(zip(("t", "x", "y", "vx", "vy", "theta"), k.T, strict=True))


def _leg(leg: Leg) -> dict[str, list]:
    t, x, u = leg.t, leg.X, leg.U
    return {"t": _r(t, 4), "x": _r(x[:, 0], 3), "y": _r(x[:, 1], 3), "vx": _r(x[:, 2], 5), "vy": _r(x[:, 3], 5),
            "ax": _r(u[:, 0], 6), "ay": _r(u[:, 1], 6)}


def energy_series(timeline: Timeline, uav: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, E)`` of ``uav`` over the mission: each sortie's flight energy since launch, NaN between sorties."""
    ts, es = [], []
    for s in timeline.sorties_of(uav):
        t, e = _every(4, *timeline.energy_curve(s))
        ts += [t, [np.nan]]
        es += [e, [np.nan]]
    if not ts:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(ts), np.concatenate(es)


def page_data(timeline: Timeline) -> dict[str, Any]:
    """What the page's script needs (``viewer.js``): the UGV's knots, the sorties with their legs, the
    UAVs' sorties in order, the energies, the colours."""
    knots = ugv_knots(timeline)
    sorties = []
    for s in timeline.sorties:
        sorties.append({
            "index": s.index, "uav": s.uav, "target": s.target, "cluster": s.cluster,
            "t_l": round(s.t_l, 4), "t_b": round(s.t_b, 4), "t_e": round(s.t_e, 4), "t_r": round(s.t_r, 4),
            "pm": _r(s.p_m, 3), "L": _leg(s.launch), "R": _leg(s.recovery),
        })
    position = {s.index: n for n, s in enumerate(timeline.sorties)}
    energy = []
    for i in range(timeline.uav_count):
        curves = [_every(4, *timeline.energy_curve(s)) for s in timeline.sorties_of(i)]
        energy.append([{"t": _r(t, 3), "e": _r(e, 1)} for t, e in curves])
    duration = timeline.T_f - timeline.T0
    return {
        "T0": timeline.T0, "T_f": timeline.T_f, "speed": default_speed(duration),
        "ugv": {"t": _r(knots["t"], 4), "x": _r(knots["x"], 3), "y": _r(knots["y"], 3),
                "vx": _r(knots["vx"], 5), "vy": _r(knots["vy"], 5), "theta": _r(knots["theta"], 5)},
        "sorties": sorties,
        "by_uav": [[position[s.index] for s in timeline.sorties_of(i)] for i in range(timeline.uav_count)],
        "energy": energy,
        "energy_titles": [_energy_title(timeline, i) for i in range(timeline.uav_count)],
        "colors": {**PHASE_COLORS, "ugv": UGV_COLOR},
        "phase_names": PHASE_NAMES,
    }


def run_page_data(run: Mapping[str, Any]) -> dict[str, Any]:
    """What the page's script needs of a run record (``ptr-mission-run/1``, :mod:`problems.monitoring.run_record`):
    the actual UGV samples (None: on its plan), and per sortie of the plan (by its index) the actual times, how
    it returned, whether its rendezvous was lost and why, its flown path and its energy (flight and draw)."""
    r = run["run"]
    sorties = {}
    for s in r["sorties"]:
        sorties[str(s["sortie"])] = {
            "t_d": s["t_depart"], "t_leave": s["t_leave"], "t_r": s["t_r"], "mode": s["mode"], "lost": s["lost"],
            "why": s.get("lost_because"), "early": s.get("left_on_energy", False), "F": s["flight"],
            "E": s["energy_trace"],
        }
    u = r["ugv"]
    return {"run": r["run"], "t_end": r["t_end"], "sorties": sorties,
            "ugv": None if u is None else {k: u[k] for k in ("t", "x", "y", "theta")}}


def _energy_title(timeline: Timeline, uav: int) -> str:
    n = len(timeline.sorties_of(uav))
    e_max = timeline.scenario.uav.energy_max
    return (f"UAV {uav}: flight energy (5) since launch, {n} sorties, against E_max = {e_max:g} J, "
            f"E_max - gamma_e (leave for the UGV) and the launch budget E_max - gamma_e - reserve (29)")


# --------------------------------------------------------------------------------------------------- page


def _cluster_color(c: int) -> str:
    return CLUSTER_COLORS[c % len(CLUSTER_COLORS)]


def _ellipse(o: Any, n: int = 90) -> tuple[list, list]:
    phi = np.linspace(0, 2 * np.pi, n)
    a, b = o.semi_axes
    c, s = math.cos(o.angle), math.sin(o.angle)
    x, y = a * np.cos(phi), b * np.sin(phi)
    return _r(o.center[0] + c * x - s * y, 1), _r(o.center[1] + s * x + c * y, 1)


def _mmss(seconds: float) -> str:
    m, s = divmod(float(seconds), 60.0)
    return f"{int(m)} min {s:.0f} s"


def _header(scenario: Scenario, plan: Mapping[str, Any], timeline: Timeline, report: Any | None,
            places: Sequence[Place | None], run: Mapping[str, Any] | None = None) -> str:
    status = str(plan.get("status", "?"))
    duration = timeline.T_f - timeline.T0
    n_uav = len({s.uav for s in timeline.sorties})
    head = (f"<h2>{html.escape(str(plan.get('scenario', scenario.name)))}: plan "
            f"<span style='color:{'#2a7d2a' if status == 'converged' else '#b00'}'>{html.escape(status)}</span>, "
            f"T_f - T0 = {duration:.1f} s ({_mmss(duration)}), {len(timeline.sorties)} sorties by {n_uav} of "
            f"{timeline.uav_count} UAVs, {len(scenario.targets)} targets in {len(scenario.clusters)} clusters, "
            f"N = {len(timeline.ugv.t_nodes) - 1}</h2>")
    if report is None:
        verdict = "<div class='ptr-verdict ptr-none'>Independent check not run.</div>"
    elif report.ok:
        total = sum(report.checks.values())
        verdict = (f"<div class='ptr-verdict ptr-ok' data-verdict='OK'><b>Independent check: OK</b>, "
                   f"0 violations in {total} checks (<code>ptr-mission check</code>).</div>")
    else:
        on_map = sum(p is not None for p in places)
        items = []
        for v, p in zip(report.violations, places, strict=True):
            text = html.escape(str(v))
            if p is not None and p.t is not None:
                text = f"<a onclick='window.ptrViewer.jumpTo({p.t:.3f})'>{text}</a>"
            items.append(f"<li>{'&#10006; ' if p is not None else ''}{text}</li>")
        skipped = "".join(f"<li>skipped: {html.escape(k)} ({html.escape(r)})</li>" for k, r in report.skipped.items())
        verdict = (f"<div class='ptr-verdict ptr-fail' data-verdict='FAILED'><details open><summary>"
                   f"<b>Independent check FAILED</b>: {len(report.violations)} violations, {on_map} of them marked "
                   f"&#10006; on the map (a click moves the time there)</summary><ul>{''.join(items)}{skipped}</ul>"
                   f"</details></div>")
    return f"<div class='ptr-head'>{head}{verdict}{_run_header(run) if run is not None else ''}</div>"


def _run_header(run: Mapping[str, Any]) -> str:
    """The simulated run's lines: which run, the disturbance and re-planning, the rendezvous lost and why, the
    re-plans."""
    sim, r = run["simulation"], run["run"]
    lost = [s for s in r["sorties"] if s["lost"]]
    rp = r["replans"]
    solves = [x for x in rp if not x.get("given_up")]
    parts = [f"<b>Simulated run {r['run']}</b> of {sim['runs']} (seed {sim['seed']}; <code>ptr-mission simulate"
             f"</code>, <code>{html.escape(FORMAT)}</code>): "
             + html.escape(sim.get("disturbance_text") or "UGV undisturbed, on its plan") + "; "
             + html.escape(sim.get("replan_text") or "no re-planning") + "."]
    why = ", ".join(f"target {s['target']} (UAV {s['uav']}): {html.escape(s['lost_because'] or '')}" for s in lost)
    parts.append(f"Rendezvous lost in this run: <b>{len(lost)}</b> of {len(r['sorties'])}"
                 + (f" ({why}; crosses on the map)" if lost else "")
                 + f". Over all {sim['runs']} runs: {run['summary']['lost']} of {run['summary']['sorties']}.")
    if sim.get("replan") is not None:
        parts.append(f"Re-plans in this run: {len(solves)} ({sum(x['adopted'] for x in solves)} adopted, "
                     f"{sum(x['fallback'] for x in solves)} fell back to the law (27)), "
                     f"{sum(bool(x.get('given_up')) for x in rp)} sorties given up over E_max; "
                     "marked on the map and the phases panel (hover: time, why, solve time, status).")
    u = r["ugv"]
    if u is not None:
        arrival = "never arrived" if u["arrival"] is None else f"arrived at {u['arrival']:.1f} s"
        parts.append(f"UGV (dashed: its actual path): {arrival}, {len(u['stops'])} stops, largest lateness "
                     f"{u['lateness']:.1f} s, largest distance from its path {u['deviation']:.2f} m.")
    cls = "ptr-fail" if lost else "ptr-ok"
    return f"<div class='ptr-verdict {cls}' data-run='{r['run']}'>" + "<br>".join(parts) + "</div>"


def _violation_source(report: Any | None, places: Sequence[Place | None]) -> dict[str, list]:
    cols: dict[str, list] = {"x": [], "y": [], "t": [], "item": [], "where": [], "message": []}
    if report is None:
        return cols
    for v, p in zip(report.violations, places, strict=True):
        if p is None:
            continue
        cols["x"].append(p.x)
        cols["y"].append(p.y)
        cols["t"].append(np.nan if p.t is None else p.t)
        cols["item"].append(v.item)
        cols["where"].append(v.where)
        cols["message"].append(v.message)
    return cols


REPLAN_COLORS = {"adopted": "#2ca02c", "fallback": "#ff7f0e", "kept": "#7f7f7f", "given up": "#000000"}


def _replan_kind(x: Mapping[str, Any]) -> str:
    if x.get("given_up"):
        return "given up"
    return "adopted" if x["adopted"] else "fallback" if x["fallback"] else "kept"


def _replan_columns(run: Mapping[str, Any], scenario: Scenario) -> dict[str, list]:
    """One row per re-plan of the run: where the UAV was (on station at its target), when, why, how long, what
    came of it."""
    cols: dict[str, list] = {k: [] for k in ("x", "y", "t", "uav", "target", "reason", "solve", "status", "kind",
                                             "color", "gx", "gy")}
    for x in run["run"]["replans"]:
        p = scenario.targets[x["target"]]
        kind = _replan_kind(x)
        cols["x"].append(float(p[0]))
        cols["y"].append(float(p[1]))
        cols["t"].append(x["t"])
        cols["uav"].append(x["uav"])
        cols["target"].append(x["target"])
        cols["reason"].append(x["reason"])
        cols["solve"].append(x["solve_s"] if x["solve_s"] is not None else np.nan)
        cols["status"].append(x["status"])
        cols["kind"].append(kind)
        cols["color"].append(REPLAN_COLORS[kind])
        goal = x.get("goal") or [None, None]
        cols["gx"].append(np.nan if goal[0] is None else goal[0])
        cols["gy"].append(np.nan if goal[1] is None else goal[1])
    return cols


def _lost_columns(run: Mapping[str, Any]) -> dict[str, list]:
    """One row per rendezvous lost in the run: at the UGV's actual position at t_r, why (position or energy)."""
    cols: dict[str, list] = {k: [] for k in ("x", "y", "t", "uav", "target", "why", "message")}
    for s in run["run"]["sorties"]:
        if not s["lost"]:
            continue
        p = s["p_g"] or [np.nan, np.nan]
        cols["x"].append(p[0])
        cols["y"].append(p[1])
        cols["t"].append(s["t_r"])
        cols["uav"].append(s["uav"])
        cols["target"].append(s["target"])
        cols["why"].append(s["lost_because"] or "")
        cols["message"].append("; ".join(f["message"] for f in s["failures"] if f["item"] in ("recovery", "energy")))
    return cols


def _run_layers(fmap: Any, run: Mapping[str, Any], scenario: Scenario) -> list[tuple[str, list]]:
    """The map's layers of a simulated run: the UGV's actual path, the UAVs' flown paths, the re-plans and the
    rendezvous lost."""
    from bokeh.models import ColumnDataSource, HoverTool, TapTool

    items: list[tuple[str, list]] = []
    r = run["run"]
    k = r["run"]
    if r["ugv"] is not None:
        line = fmap.line(_a(np.array(r["ugv"]["x"], float), 2), _a(np.array(r["ugv"]["y"], float), 2),
                         line_color="#7a3d00", line_width=2.0, line_dash="dashed", name="ugv_actual")
        items.append((f"UGV path, run {k}", [line]))
    xs = [s["flight"]["x"] for s in r["sorties"] if s["flight"]]
    ys = [s["flight"]["y"] for s in r["sorties"] if s["flight"]]
    if xs:
        flights = fmap.multi_line(xs, ys, line_color="#5a1f7a", line_alpha=0.7, line_width=1.2, name="uav_actual")
        items.append((f"UAV flights, run {k}", [flights]))
    src = ColumnDataSource(_replan_columns(run, scenario), name="replans")
    if src.data["t"]:
        marks = fmap.scatter("x", "y", source=src, marker="diamond", size=11, fill_color="color", line_color="black",
                             fill_alpha=0.8)
        goals = fmap.scatter("gx", "gy", source=src, marker="circle_cross", size=9, fill_color=None,
                             line_color="color")
        fmap.add_tools(HoverTool(renderers=[marks, goals], tooltips=[
            ("re-plan", "UAV @uav, target @target, t = @t{0.0} s (@reason)"),
            ("solve", "@solve{0.000} s"), ("status", "@status"), ("outcome", "@kind")]))
        fmap.add_tools(TapTool(renderers=[marks]))
        items.append(("re-plans (adopted / law (27) / kept / given up)", [marks]))
        items.append(("re-plans' forecasts of the UGV", [goals]))
    lost = ColumnDataSource(_lost_columns(run), name="lost")
    if lost.data["t"]:
        crosses = fmap.scatter("x", "y", source=lost, marker="x", size=20, line_color=VIOLATION_COLOR, line_width=3)
        fmap.add_tools(HoverTool(renderers=[crosses], tooltips=[
            ("rendezvous lost", "target @target (UAV @uav) at t_r = @t{0.0} s"), ("why", "@why"),
            ("", "@message")]))
        fmap.add_tools(TapTool(renderers=[crosses]))
        items.append(("rendezvous lost (the UGV at t_r)", [crosses]))
    from bokeh.models import CustomJS

    for source in (src, lost):
        source.selected.js_on_change("indices", CustomJS(args=dict(src=source), code="""
            const i = src.selected.indices;
            if (i.length > 0) { window.ptrViewer.jumpTo(src.data.t[i[0]]); src.selected.indices = []; }"""))
    return items


def _run_phase_marks(fph: Any, run: Mapping[str, Any]) -> None:
    """The re-plans (diamonds) and the rendezvous lost (crosses) on the phases panel, at their times."""
    from bokeh.models import ColumnDataSource, HoverTool

    rp = run["run"]["replans"]
    if rp:
        cols = {"t": [x["t"] for x in rp], "uav": [x["uav"] + 0.25 for x in rp], "who": [x["uav"] for x in rp],
                "reason": [x["reason"] for x in rp], "status": [x["status"] for x in rp],
                "solve": [np.nan if x["solve_s"] is None else x["solve_s"] for x in rp],
                "color": [REPLAN_COLORS[_replan_kind(x)] for x in rp]}
        marks = fph.scatter("t", "uav", source=ColumnDataSource(cols, name="replans_panel"), marker="diamond",
                            size=8, fill_color="color", line_color="black")
        fph.add_tools(HoverTool(renderers=[marks], tooltips=[("re-plan", "UAV @who, t = @t{0.0} s (@reason)"),
                                                            ("solve", "@solve{0.000} s"), ("status", "@status")]))
    lost = [s for s in run["run"]["sorties"] if s["lost"]]
    if lost:
        cols = {"t": [s["t_r"] for s in lost], "uav": [float(s["uav"]) for s in lost],
                "why": [s["lost_because"] or "" for s in lost], "target": [s["target"] for s in lost]}
        crosses = fph.scatter("t", "uav", source=ColumnDataSource(cols), marker="x", size=14,
                              line_color=VIOLATION_COLOR, line_width=3)
        fph.add_tools(HoverTool(renderers=[crosses], tooltips=[("lost", "target @target at t_r = @t{0.0} s"),
                                                              ("why", "@why")]))


def build_document(scenario: Scenario, plan: Mapping[str, Any], report: Any | None = None,
                   timeline: Timeline | None = None,
                   run: Mapping[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
    """The Bokeh document of the page and the data of its script; with ``run`` (a checked run record,
    :func:`problems.monitoring.run_record.check_run_record`), the simulated run over the plan."""
    from bokeh.document import Document
    from bokeh.events import DocumentReady, Tap
    from bokeh.layouts import column, row
    from bokeh.models import (
        BoxAnnotation,
        Button,
        CheckboxGroup,
        ColumnDataSource,
        CustomJS,
        Div,
        FixedTicker,
        HoverTool,
        Legend,
        LegendItem,
        RadioButtonGroup,
        Range1d,
        Select,
        Slider,
        Span,
        TapTool,
    )
    from bokeh.plotting import figure

    timeline = timeline if timeline is not None else Timeline(scenario, plan)
    data = page_data(timeline)
    T0, T_f = timeline.T0, timeline.T_f
    if run is not None:
        data["run"] = run_page_data(run)
        T_f = max(T_f, float(run["run"]["t_end"]))
        data["T_f"] = T_f
    places = [locate(v, scenario, timeline) for v in report.violations] if report is not None else []

    # --- the map
    fmap = figure(width=MAP_WIDTH, height=560, match_aspect=True, tools="pan,wheel_zoom,box_zoom,reset,save",
                  active_scroll="wheel_zoom", x_axis_label="x [m]", y_axis_label="y [m]",
                  name="map", title="Map: drag to pan, scroll to zoom, hover a target or a node; "
                                    "click a legend entry to hide its layer")
    fmap.toolbar.logo = None
    fmap.xaxis.formatter.use_scientific = False
    fmap.yaxis.formatter.use_scientific = False
    items: list[tuple[str, list]] = []

    if scenario.obstacles:
        xs, ys = zip(*(_ellipse(o) for o in scenario.obstacles), strict=True)
        r = fmap.patches(list(xs), list(ys), fill_color=OBSTACLE_COLOR, fill_alpha=0.5, line_color="#5a4326")
        items.append(("obstacles (6)", [r]))

    Pe, Pc = position_blocks(plan)
    gam = target_gammas(scenario, plan)
    cluster_of = {j: c.index for c in scenario.clusters for j in c.target_ids}
    sortie_of = {s.target: s for s in timeline.sorties}
    sets_x, sets_y, sets_c = [], [], []
    for j in range(len(scenario.targets)):
        b = rendezvous_boundary(scenario.targets[j], Pe, Pc, gam[j], n=121)
        sets_x.append(_r(b[:, 0], 1))
        sets_y.append(_r(b[:, 1], 1))
        sets_c.append(_cluster_color(cluster_of[j]))
    r = fmap.patches(sets_x, sets_y, fill_color=sets_c, fill_alpha=0.10, line_color=sets_c, line_width=1.2)
    items.append(("R_K(p_m, gamma_e) (15)", [r]))

    u = timeline.ugv
    _, xy = _every(4, *u.polyline(slice(0, 2)))
    r = fmap.line(_a(xy[:, 0], 2), _a(xy[:, 1], 2), line_color=UGV_COLOR, line_width=2.2)
    items.append(("UGV path, integrated (18)", [r]))
    gaps = np.flatnonzero(np.linalg.norm(u.defects[:, :2], axis=1) > 1.0)
    if gaps.size:  # where an interval's integration does not reach the next node (a failed plan)
        r = fmap.segment(x0=u.end[gaps, 0], y0=u.end[gaps, 1], x1=u.x_nodes[gaps + 1, 0], y1=u.x_nodes[gaps + 1, 1],
                         line_color="#333", line_dash="dotted", line_width=2)
        items.append(("gap: interval end to next node", [r]))

    window_nodes = {k for w in timeline.windows for k in range(w.k1, w.k2 + 1)}
    node_src = ColumnDataSource({
        "x": u.x_nodes[:, 0], "y": u.x_nodes[:, 1], "k": list(range(len(u.t_nodes))), "t": u.t_nodes,
        "v": u.x_nodes[:, 3], "fill": [UGV_COLOR if k in window_nodes else "white" for k in range(len(u.t_nodes))],
        "window": ["yes" if k in window_nodes else "no" for k in range(len(u.t_nodes))],
    })
    r_nodes = fmap.scatter("x", "y", source=node_src, size=7, fill_color="fill", line_color="#b35900")
    fmap.add_tools(HoverTool(renderers=[r_nodes], tooltips=[("node", "@k"), ("t", "@t{0.0} s"),
                                                            ("v", "@v{0.00} m/s"), ("window node (20)", "@window")]))
    items.append(("UGV nodes (window nodes filled)", [r_nodes]))

    launch_x, launch_y, rec_x, rec_y = [], [], [], []
    for s in timeline.sorties:
        for leg, xs_, ys_ in ((s.launch, launch_x, launch_y), (s.recovery, rec_x, rec_y)):
            _, x = integrate_uav_leg(leg, substeps=6)
            if len(x):
                xs_.append(_r(x[:, 0], 1))
                ys_.append(_r(x[:, 1], 1))
    if launch_x:
        r = fmap.multi_line(launch_x, launch_y, line_color=PHASE_COLORS["launch"], line_alpha=0.45, line_width=1.2)
        items.append(("launch legs (29)", [r]))
    if rec_x:
        r = fmap.multi_line(rec_x, rec_y, line_color=PHASE_COLORS["recovery"], line_alpha=0.45, line_width=1.2,
                            line_dash="dashed")
        items.append(("recovery legs (27)/(28)", [r]))

    P = np.asarray(scenario.targets, float)
    tcols: dict[str, list] = {k: [] for k in ("x", "y", "j", "cluster", "color", "gamma", "uav", "t_l", "t_b", "t_e",
                                              "t_r", "monitoring", "e_launch", "e_recovery")}
    for j in range(len(P)):
        s = sortie_of.get(j)
        tcols["x"].append(float(P[j, 0]))
        tcols["y"].append(float(P[j, 1]))
        tcols["j"].append(str(j))
        tcols["cluster"].append(cluster_of[j])
        tcols["color"].append(_cluster_color(cluster_of[j]))
        tcols["gamma"].append(gam[j])
        tcols["uav"].append("-" if s is None else str(s.uav))
        for key in ("t_l", "t_b", "t_e", "t_r"):
            tcols[key].append(np.nan if s is None else getattr(s, key))
        tcols["monitoring"].append(np.nan if s is None else s.monitoring)
        tcols["e_launch"].append(np.nan if s is None else s.launch.energy)
        tcols["e_recovery"].append(np.nan if s is None else s.recovery.energy)
    tsrc = ColumnDataSource(tcols)
    r_targets = fmap.scatter("x", "y", source=tsrc, marker="star", size=15, fill_color="color", line_color="black")
    fmap.text("x", "y", text="j", source=tsrc, x_offset=7, y_offset=-4, text_font_size="9pt")
    fmap.add_tools(HoverTool(renderers=[r_targets], tooltips=[
        ("target", "@j (cluster @cluster), UAV @uav"),
        ("gamma_e", "@gamma{0.0} J (return budget, (15))"),
        ("t_l, t_b", "@t_l{0.0} s, @t_b{0.0} s"),
        ("t_e, t_r", "@t_e{0.0} s, @t_r{0.0} s"),
        ("monitoring", "@monitoring{0.0} s (t_e - t_b)"),
        ("energy", "launch @e_launch{0} J, recovery @e_recovery{0} J"),
    ]))
    items.append(("targets p_m (colour: cluster)", [r_targets]))

    se = np.array([scenario.ugv_start[:2], scenario.ugv_final[:2]], float)
    r = fmap.scatter(se[:, 0], se[:, 1], marker="square", size=10, color="black")
    items.append(("UGV start / final", [r]))
    if run is not None:
        items += _run_layers(fmap, run, scenario)

    vsrc = ColumnDataSource(_violation_source(report, places), name="violations")
    if report is not None and not report.ok:
        r_viol = fmap.scatter("x", "y", source=vsrc, marker="x", size=22, line_color=VIOLATION_COLOR, line_width=4)
        fmap.add_tools(HoverTool(renderers=[r_viol], tooltips=[("violation", "@item"), ("where", "@where"),
                                                               ("", "@message")]))
        fmap.add_tools(TapTool(renderers=[r_viol]))
        items.append(("check violations (click: go to its time)", [r_viol]))

    g0 = timeline.ugv_state(T0)
    ugv_src = ColumnDataSource({"x": [g0[0]], "y": [g0[1]], "angle": [g0[2] - math.pi / 2], "carried": [""]},
                               name="ugv_marker")
    r_ugv = fmap.scatter("x", "y", angle="angle", source=ugv_src, marker="triangle", size=20, fill_color=UGV_COLOR,
                         line_color="black", line_width=1.5)
    ugv_plan_src = ColumnDataSource({"x": [], "y": [], "angle": []}, name="ugv_plan_marker")
    if run is not None and run["run"]["ugv"] is not None:  # where the plan has the UGV now
        r_plan = fmap.scatter("x", "y", angle="angle", source=ugv_plan_src, marker="triangle", size=16,
                              fill_color="white", fill_alpha=0.6, line_color=UGV_COLOR, line_width=2)
        items.append(("UGV now, planned", [r_plan]))
    fmap.text("x", "y", text="carried", source=ugv_src, x_offset=12, y_offset=-8, text_font_size="9pt",
              text_color="#555")
    uav_src = ColumnDataSource({k: [] for k in ("x", "y", "color", "size", "width", "label", "phase", "uav", "alpha")},
                               name="uav_markers")
    r_uav = fmap.scatter("x", "y", source=uav_src, size="size", fill_color="color", line_color="black",
                         line_width="width", fill_alpha="alpha", line_alpha="alpha")
    fmap.text("x", "y", text="label", source=uav_src, x_offset=8, y_offset=8, text_font_size="10pt",
              text_font_style="bold")
    fmap.add_tools(HoverTool(renderers=[r_uav], tooltips=[("UAV", "@uav"), ("phase", "@phase")]))
    fmap.add_tools(TapTool(renderers=[r_uav]))
    items.append(("UGV now", [r_ugv]))
    items.append(("UAVs now (colour: phase; click: select)", [r_uav]))
    legend = Legend(items=[LegendItem(label=k, renderers=v) for k, v in items], ncols=4, click_policy="hide",
                    label_text_font_size="8pt", spacing=0, padding=2, glyph_height=14, glyph_width=18,
                    border_line_color=None)
    fmap.add_layout(legend, "below")

    # --- the time panels, one x range
    trange = Range1d(T0, T_f, bounds=(T0, T_f))
    panel_kw = dict(width=MAP_WIDTH + SIDE_WIDTH, height=PANEL_HEIGHT, x_range=trange,
                    tools="xpan,xwheel_zoom,reset", active_scroll="xwheel_zoom")
    n_uav = timeline.uav_count
    fph = figure(title="UAV phases over the mission (hover: target; click a time to go there)", y_range=Range1d(
        -0.6, n_uav - 0.4), **{**panel_kw, "height": 40 + 24 * n_uav})
    qcols: dict[str, list] = {k: [] for k in ("left", "right", "bottom", "top", "color", "uav", "target", "phase")}
    for s in timeline.sorties:
        for phase, a, b in (("launch", s.t_l, s.t_b), ("monitoring", s.t_b, s.t_e), ("recovery", s.t_e, s.t_r)):
            qcols["left"].append(a)
            qcols["right"].append(b)
            qcols["bottom"].append(s.uav - 0.38)
            qcols["top"].append(s.uav + 0.38)
            qcols["color"].append(PHASE_COLORS[phase])
            qcols["uav"].append(s.uav)
            qcols["target"].append(s.target)
            qcols["phase"].append(f"{phase} [{a:.1f}, {b:.1f}] s")
    r_q = fph.quad(left="left", right="right", bottom="bottom", top="top", fill_color="color", line_color=None,
                   source=ColumnDataSource(qcols))
    fph.add_tools(HoverTool(renderers=[r_q], tooltips=[("UAV", "@uav, target @target"), ("", "@phase")]))
    if run is not None:
        _run_phase_marks(fph, run)
    fph.yaxis.ticker = FixedTicker(ticks=list(range(n_uav)))
    fph.yaxis.major_label_overrides = {i: f"UAV {i}" for i in range(n_uav)}
    fph.ygrid.grid_line_color = None

    fsp = figure(title=f"UGV speed, integrated (18), against v_max = {scenario.ugv_v_max:g} m/s (19a); "
                       "windows [t1, t2] (20) shaded", y_axis_label="|v| [m/s]", **panel_kw)
    tv, vv = _every(4, *u.polyline(3))
    fsp.line(_a(tv, 2), _a(vv, 3), line_color="#1f77b4", line_width=1.5)
    fsp.scatter(u.t_nodes, u.x_nodes[:, 3], size=5, fill_color="white", line_color="#1f77b4")
    fsp.add_layout(Span(location=scenario.ugv_v_max, dimension="width", line_color="#d62728", line_dash="dashed"))
    if run is not None and run["run"]["ugv"] is not None:
        ua = run["run"]["ugv"]
        fsp.line(_a(np.array(ua["t"], float), 2), _a(np.array(ua["v"], float), 3), line_color="#7a3d00",
                 line_width=1.2, line_dash="dashed", legend_label=f"actual, run {run['run']['run']}")
        fsp.legend.location = "top_left"
        fsp.legend.label_text_font_size = "8pt"
    for w in timeline.windows:
        fsp.add_layout(BoxAnnotation(left=w.t1, right=w.t2, fill_color="#888", fill_alpha=0.15))
    fsp.y_range = Range1d(-0.5, 1.15 * max(scenario.ugv_v_max, float(np.nanmax(vv))))

    e_max = float(scenario.uav.energy_max)
    fen = figure(name="energy", title=data["energy_titles"][0], y_axis_label="E [J]", y_range=Range1d(0, 1.3 * e_max),
                 **{**panel_kw, "height": PANEL_HEIGHT + 30})
    fen.title.text_font_size = "9pt"
    fen.add_layout(Span(location=e_max, dimension="width", line_color="#d62728", line_width=2))
    energy_groups = []
    reserve = float(scenario.uav.monitor_reserve)
    for i in range(n_uav):
        t, e = energy_series(timeline, i)
        mine = timeline.sorties_of(i)
        group = [fen.line(_a(t, 2), _a(e, 1), line_color="#1f77b4", line_width=2)]
        if mine:
            e_b = [float(np.interp(s.t_b, *timeline.energy_curve(s))) for s in mine]
            group.append(fen.quad(left=[s.t_b for s in mine], right=[s.t_e for s in mine], bottom=e_b,
                                  top=[e_max - s.gamma for s in mine], fill_color=PHASE_COLORS["monitoring"],
                                  fill_alpha=0.15, line_color=None))
            group.append(fen.segment(x0=[s.t_l for s in mine], x1=[s.t_r for s in mine],
                                     y0=[e_max - s.gamma for s in mine], y1=[e_max - s.gamma for s in mine],
                                     line_color="#ff7f0e", line_dash="dashed", line_width=1.5))
            group.append(fen.segment(x0=[s.t_l for s in mine], x1=[s.t_b for s in mine],
                                     y0=[e_max - s.gamma - reserve for s in mine],
                                     y1=[e_max - s.gamma - reserve for s in mine],
                                     line_color="#555", line_dash="dotted", line_width=1.5))
        if run is not None:
            traces = [x["energy_trace"] for x in run["run"]["sorties"] if x["uav"] == i and x["energy_trace"]]
            t_a = [v for tr in traces for v in [*tr["t"], None]]
            e_a = [v for tr in traces for v in [*tr["e"], None]]
            group.append(fen.line(_a(np.array(t_a, float), 2), _a(np.array(e_a, float), 1), line_color="#d62728",
                                  line_width=1.5, line_dash="dashed", name=f"energy_actual_{i}"))
        for r in group:
            r.visible = i == 0
        energy_groups.append(group)
    fen.add_layout(Legend(items=[
        LegendItem(label="flight energy (5)", renderers=[energy_groups[0][0]]),
        *([LegendItem(label="available for monitoring (its draw is not in the plan)",
                      renderers=[energy_groups[0][1]]),
           LegendItem(label="E_max - gamma_e", renderers=[energy_groups[0][2]]),
           LegendItem(label="launch budget", renderers=[energy_groups[0][3]])] if len(energy_groups[0]) > 2 else []),
        *([LegendItem(label=f"run {run['run']['run']}: spent, flight and monitoring draw",
                      renderers=[energy_groups[0][-1]])] if run is not None else []),
    ], location="top_left", orientation="horizontal", label_text_font_size="8pt", background_fill_alpha=0.7,
        padding=2, spacing=6))
    for f in (fph, fsp, fen):
        f.toolbar.logo = None
    fen.xaxis.axis_label = "t [s]"

    cursors = []
    for f, name in ((fph, "cursor_phases"), (fsp, "cursor_speed"), (fen, "cursor_energy")):
        c = Span(location=T0, dimension="height", line_color="black", line_width=1.5, name=name)
        f.add_layout(c)
        cursors.append(c)

    # --- widgets
    slider = Slider(start=T0, end=T_f, value=T0, step=0.1, title="t [s]", width=MAP_WIDTH - 330, format="0,0.0",
                    name="time_slider")
    play = Button(label="\u25B6 Play", button_type="success", width=100, name="play_button")
    speeds = [str(s) for s in SPEEDS]
    speed = Select(value=str(data["speed"]), options=[(s, f"{s}\u00d7") for s in speeds], width=90,
                   name="speed_select", title="speed")
    uav_pick = RadioButtonGroup(labels=[f"UAV {i}" for i in range(n_uav)], active=0, name="uav_pick")
    follow = CheckboxGroup(labels=["follow the UGV"], active=[], name="follow")
    readout = Div(text="", width=SIDE_WIDTH, name="readout", stylesheets=[_CSS])
    head = Div(text=_header(scenario, plan, timeline, report, places, run), width=MAP_WIDTH + SIDE_WIDTH, name="header",
               stylesheets=[_CSS])
    help_div = Div(text=(f"<div class='ptr-head'>Default speed {data['speed']}\u00d7: the whole mission plays in "
                         f"{(T_f - T0) / data['speed']:.0f} s. Space: play/pause; arrows: step. Energy of the "
                         "selected UAV below.</div>"), width=SIDE_WIDTH - 20, stylesheets=[_CSS])

    models = dict(slider=slider, play=play, speed=speed, uav_pick=uav_pick, follow=follow, readout=readout,
                  ugv_src=ugv_src, ugv_plan_src=ugv_plan_src, uav_src=uav_src, cursors=cursors,
                  energy_groups=energy_groups, energy_fig=fen,
                  x_range=fmap.x_range, y_range=fmap.y_range)
    slider.js_on_change("value", CustomJS(args=dict(slider=slider),
                                          code="window.ptrViewer.setTime(slider.value);"))
    play.js_on_event("button_click", CustomJS(code="window.ptrViewer.toggle();"))
    uav_pick.js_on_change("active", CustomJS(args=dict(pick=uav_pick),
                                             code="window.ptrViewer.selectUav(pick.active);"))
    follow.js_on_change("active", CustomJS(args=dict(slider=slider),
                                           code="window.ptrViewer.setTime(slider.value);"))
    uav_src.selected.js_on_change("indices", CustomJS(args=dict(src=uav_src, pick=uav_pick), code="""
        const i = src.selected.indices;
        if (i.length > 0) { pick.active = src.data.uav[i[0]]; src.selected.indices = []; }"""))
    vsrc.selected.js_on_change("indices", CustomJS(args=dict(src=vsrc), code="""
        const i = src.selected.indices;
        if (i.length > 0) { window.ptrViewer.jumpTo(src.data.t[i[0]]); }"""))
    for f in (fph, fsp, fen):
        f.js_on_event(Tap, CustomJS(code="window.ptrViewer.jumpTo(cb_obj.x);"))

    layout = column(
        head,
        row(fmap, column(readout, help_div)),
        row(play, slider, speed, column(Div(text="<div class='ptr-head'>energy panel:</div>", stylesheets=[_CSS]),
                                        uav_pick), follow),
        fph, fsp, fen,
    )
    doc = Document()
    doc.add_root(layout)
    doc.title = f"{plan.get('scenario', scenario.name)}: mission viewer"
    doc.js_on_event(DocumentReady, CustomJS(args=models, code="""
        window.ptrViewer.bind({slider, play, speed, uav_pick, follow, readout, ugv_src, ugv_plan_src, uav_src, cursors,
                               energy_groups, energy_fig, x_range, y_range});
        window.ptrViewer.setTime(slider.value);
        document.body.setAttribute("data-ptr-ready", "1");"""))
    return doc, data


_TEMPLATE = """
{% block postamble %}
<script id="ptr-mission-data" type="application/json">{{ mission_data | safe }}</script>
<script>{{ engine_js | safe }}</script>
{% endblock %}
"""


def _script_safe(text: str) -> str:
    """Text that cannot end its <script> element early."""
    return text.replace("</", "<\\/")


def render_html(scenario: Scenario, plan: Mapping[str, Any], report: Any | None = None,
                timeline: Timeline | None = None, run: Mapping[str, Any] | None = None) -> str:
    """The viewer page of ``plan`` (with the check's ``report``, if given; with a simulated ``run``, a checked
    run record, over it) as one self-contained HTML text."""
    from bokeh.embed import file_html
    from bokeh.resources import INLINE

    doc, data = build_document(scenario, plan, report, timeline, run)
    engine = resources.files("problems.monitoring").joinpath("viewer.js").read_text()
    return file_html(doc, resources=INLINE, title=doc.title, template=_TEMPLATE, template_variables={
        "mission_data": _script_safe(json.dumps(data, separators=(",", ":"))),
        "engine_js": _script_safe(engine),
    })


def write_viewer(path: str | Path, scenario: Scenario, plan: Mapping[str, Any], report: Any | None = None,
                 run: Mapping[str, Any] | None = None) -> Path:
    """Write the viewer page to ``path`` atomically (with a simulated ``run``, :func:`render_html`); return it."""
    write_atomically(path, render_html(scenario, plan, report, run=run))
    return Path(path)


# --------------------------------------------------------------------------------------------------- command


def _shipped_scenario(name: str) -> Path | None:
    from problems.monitoring.scenario import ScenarioError, load_scenario

    folder = resources.files("problems.monitoring").joinpath("scenarios")
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            try:
                if load_scenario(Path(str(entry))).name == name:
                    return Path(str(entry))
            except ScenarioError:
                continue
    return None


def _default_scenario(plan_path: Path) -> Path:
    """``scenario.toml`` beside the plan, else the shipped scenario of the plan's name; ``InputError``
    naming the plan (unreadable) or the name (not shipped) otherwise."""
    from problems.monitoring.inputs import InputError, read_plan_json

    beside = plan_path.parent / "scenario.toml"
    if beside.is_file():
        return beside
    plan = read_plan_json(plan_path)
    name = plan.get("scenario") if isinstance(plan, dict) else None
    if not isinstance(name, str):
        raise InputError(f"{plan_path}: no scenario name in the plan (key 'scenario'); give it with --scenario")
    found = _shipped_scenario(name)
    if found is None:
        raise InputError(f"{plan_path}: plan of scenario {name!r}: no scenario.toml beside it and no shipped "
                         "scenario has that name; give it with --scenario")
    return found


def main_view(plan_path: str | Path, scenario_path: str | Path | None = None, out: str | Path | None = None,
              run_path: str | Path | None = None) -> int:
    """``ptr-mission view PLAN [--scenario SCENARIO] [--out FILE] [--run RUN_JSON]``: write the viewer page.

    With ``run_path`` (a run record of this plan, ``ptr-mission-run/1``) the page shows the simulated run over
    the plan, and goes by default to ``simulation.html`` beside the record.

    Without ``--scenario``: ``scenario.toml`` beside the plan if there is one, else the shipped scenario
    of the plan's ``scenario`` name. Exit 0 written (whatever the check says: the page shows it), 2 when
    the plan or scenario cannot be read or the plan does not follow the format (nothing is written).
    """
    from problems.monitoring.check import check_plan
    from problems.monitoring.inputs import InputError, read_inputs

    plan_path = Path(plan_path)
    try:
        if scenario_path is None:
            scenario_path = _default_scenario(plan_path)
        scenario, plan = read_inputs(scenario_path, plan_path)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    run = None
    if run_path is not None:
        from problems.monitoring.run_record import RunRecordError, read_run_record

        try:
            run = read_run_record(run_path, plan)
        except RunRecordError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    report = check_plan(scenario, plan)
    bad = report.malformed
    if bad:
        more = f" (and {len(bad) - 1} more format problems)" if len(bad) > 1 else ""
        print(f"error: {plan_path}: {bad[0].where}: {bad[0].message}{more}; cannot show it", file=sys.stderr)
        return 2
    name = FILENAME if run is None else "simulation.html"
    target = Path(out) if out is not None else (plan_path.parent if run_path is None else Path(run_path).parent) / name
    if target.is_dir():
        target = target / name
    try:
        write_viewer(target, scenario, plan, report, run=run)
    except (ValueError, KeyError, IndexError, TypeError) as err:
        print(f"error: {plan_path}: cannot show the plan: {err!r}", file=sys.stderr)
        return 2
    verdict = "passes the check" if report.ok else f"FAILS the check ({len(report.violations)} violations, shown)"
    print(f"Wrote {target} ({target.stat().st_size / 1e6:.2f} MB); the plan {verdict}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m problems.monitoring.viewer PLAN [--scenario S] [--out FILE]``."""
    parser = argparse.ArgumentParser(description="Write the interactive viewer of a plan (one HTML file).")
    parser.add_argument("plan", help="plan.json")
    parser.add_argument("--scenario", default=None, help="scenario TOML (default: beside the plan, else shipped)")
    parser.add_argument("--out", default=None, help=f"output file (default: {FILENAME} beside the plan)")
    parser.add_argument("--run", default=None, help="a run record of the plan (ptr-mission simulate --out DIR)")
    args = parser.parse_args(argv)
    return main_view(args.plan, args.scenario, args.out, run_path=args.run)


if __name__ == "__main__":
    raise SystemExit(main())
