"""The paper's mission figures (Sec. VI, Figs. 3, 4, 5), drawn from a plan file.

    python -m problems.monitoring.figures plan.json [--scenario s.toml] [--out DIR]

Everything is read from the plan dictionary (``spec/plan-format.md``, as loaded
by :func:`json.load`) and the validated scenario; nothing is re-optimized.
Between its nodes the UGV path is the *continuous* one: the kinematic bicycle
(18) is integrated interval by interval from each node with the first-order-hold
inputs, so what is drawn is where the held inputs really take the vehicle (any
gap between an interval's end and the next node is drawn as a dotted segment).
The UAV legs are integrated likewise, exactly, as double integrators (3) with
first-order-hold accelerations between their own time points.

- :func:`figure3`: mission map (Fig. 3): obstacles (6), targets, rendezvous sets
  R_K (15) at each target's gamma_e, the UGV path with its nodes, launch and
  recovery paths.
- :func:`figure4`: zoom on two targets (Fig. 4) with the instants t^l, t^b,
  t^e, t^r of their sorties and the window edges t_1, t_2 of (20).
- :func:`figure5`: (a) UGV speed over the mission against (19a), (b) one UAV's
  speed over a whole sortie against (4).

Every PNG is rendered into a temporary file beside its target and then renamed
into place, so no figure is ever left half-written.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from problems.monitoring.bicycle import solve_interval
from problems.monitoring.outputs import write_figure
from problems.monitoring.plan_reader import Leg, read_leg_motion, read_reachable_set, read_ugv, read_windows
from problems.monitoring.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

DPI = 150
UGV_COLOR = "tab:orange"
LAUNCH_COLOR = "tab:blue"
RECOVERY_COLOR = "tab:red"
OBSTACLE_COLOR = "#8c6d46"
INSTANTS = ("t_l", "t_b", "t_e", "t_r")
_INSTANT_MARKERS = {"t_l": "^", "t_b": "s", "t_e": "D", "t_r": "v", "t1": "<", "t2": ">"}
_INSTANT_TEX = {"t_l": "t^l", "t_b": "t^b", "t_e": "t^e", "t_r": "t^r", "t1": "t_1", "t2": "t_2"}

Plan = Mapping[str, Any]
#: A launch or recovery leg: read (:class:`~problems.monitoring.plan_reader.Leg`), as the plan dictionary holds it,
#: or missing.
LegLike = Leg | Mapping[str, Any] | None


# --------------------------------------------------------------------------- dynamics


@dataclass(frozen=True)
class UgvPath:
    """The UGV's continuous path: (18) integrated over every interval from its start node.

    ``t``, ``x`` are the dense samples of all intervals, concatenated (each
    interval's samples include both of its ends, so a time appears twice at a
    node); ``interval[i]`` is the interval of sample ``i``. ``end`` holds the
    integrated state at the end of each interval, to compare with the next node
    (``defects``). ``state_at`` evaluates the integration at any time.
    """

    t_nodes: np.ndarray
    x_nodes: np.ndarray
    t: np.ndarray
    x: np.ndarray
    interval: np.ndarray
    end: np.ndarray
    _solutions: tuple[Callable[[float], np.ndarray], ...]

    @property
    def defects(self) -> np.ndarray:
        """Per interval, ``end - x_nodes[k + 1]`` (heading wrapped to (-pi, pi]) ``[N, 4]``."""
        d = self.end - self.x_nodes[1:]
        d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
        return d

    def state_at(self, time: float) -> np.ndarray:
        """The integrated state at ``time`` (clipped to ``[t_0, t_N]``), from the start node of its interval."""
        time = float(np.clip(time, self.t_nodes[0], self.t_nodes[-1]))
        k = int(np.clip(np.searchsorted(self.t_nodes, time, side="right") - 1, 0, len(self.t_nodes) - 2))
        return self._solutions[k](time)

    def polyline(self, column: int | slice = slice(0, 2)) -> tuple[np.ndarray, np.ndarray]:
        """``(t, x[:, column])`` with NaN rows between intervals, for plotting without chords across gaps."""
        ts, xs = [], []
        for k in range(len(self.t_nodes) - 1):
            sel = self.interval == k
            ts += [self.t[sel], [np.nan]]
            xk = self.x[sel][:, column]
            xs += [xk, np.full((1, *xk.shape[1:]), np.nan)]
        return np.concatenate(ts), np.concatenate(xs)


def integrate_ugv(plan: Plan, wheelbase: float, max_dt: float = 2.0, min_samples: int = 8) -> UgvPath:
    """Integrate the bicycle (18) over each interval of ``plan["ugv"]`` with first-order-hold inputs.

    Each interval ``[t_k, t_k+1]`` starts from node ``x_k`` (not from the end of
    the previous interval), with ``u(t) = u_k + (t - t_k) / h_k (u_k+1 - u_k)``,
    as the plan checker does. Samples are at most ``max_dt`` seconds apart.
    """
    ugv = read_ugv(plan)
    t_nodes, x_nodes, u_nodes = ugv.t, ugv.X, ugv.U
    ts, xs, ks, ends, sols = [], [], [], [], []
    for k in range(len(t_nodes) - 1):
        t0, t1 = t_nodes[k], t_nodes[k + 1]
        h = t1 - t0
        n = max(min_samples, math.ceil(h / max_dt) + 1)
        grid = np.linspace(t0, t1, n)
        if h > 0:
            sol = solve_interval(t_nodes, x_nodes, u_nodes, k, wheelbase, method="RK45", rtol=1e-9, atol=1e-6,
                                 t_eval=grid, max_step=max(h / 20, 1e-3))
            X = sol.y.T
            sols.append(lambda time, s=sol: s.sol(time))
        else:
            X = np.tile(x_nodes[k], (n, 1))
            sols.append(lambda time, x=x_nodes[k]: x.copy())
        ts.append(grid)
        xs.append(X)
        ks.append(np.full(n, k))
        ends.append(X[-1])
    return UgvPath(t_nodes, x_nodes, np.concatenate(ts), np.vstack(xs), np.concatenate(ks),
                   np.array(ends).reshape(-1, 4), tuple(sols))


def _leg_arrays(leg: LegLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t [M], x [M, 4], u [M, 2])`` of a launch/recovery leg, read or as in the plan dictionary (empty
    arrays for a missing or empty leg)."""
    if isinstance(leg, Leg):
        return leg.t, leg.X, leg.U
    if not leg or len(leg.get("t", ())) == 0:
        return np.zeros(0), np.zeros((0, 4)), np.zeros((0, 2))
    return read_leg_motion(leg, "leg", min_times=1)


def _from_step_start(t: np.ndarray, x: np.ndarray, u: np.ndarray, k: np.ndarray,
                     times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3) under first-order hold, exactly: states ``[K, 4]`` and accelerations ``[K, 2]`` at ``times``,
    each from the start point ``k`` of its step (position cubic, velocity quadratic in time)."""
    h = (t[k + 1] - t[k])[:, None]
    tau = (times - t[k])[:, None]
    jerk = np.divide(u[k + 1] - u[k], h, out=np.zeros((times.size, 2)), where=h > 0)
    p = x[k, :2] + x[k, 2:] * tau + u[k] * tau**2 / 2 + jerk * tau**3 / 6
    v = x[k, 2:] + u[k] * tau + jerk * tau**2 / 2
    return np.hstack([p, v]), u[k] + jerk * tau


def uav_leg_states(leg: LegLike, times: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """States ``x [K, 4]`` and accelerations ``a [K, 2]`` of a leg of the double integrator (3) at ``times``.

    Each time is evaluated exactly from the start point of the step that
    contains it (at one of the leg's own time points, that point itself);
    times outside the leg are clipped to its ends. Raises ``ValueError`` for a
    leg without time points.
    """
    t, x, u = _leg_arrays(leg)
    if t.size == 0:
        raise ValueError("uav_leg_states: the leg has no time points")
    times = np.clip(np.atleast_1d(np.asarray(times, float)), t[0], t[-1])
    if t.size == 1:
        return np.tile(x[0], (times.size, 1)), np.tile(u[0], (times.size, 1))
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 2)
    at_end = times >= t[-1]
    states, accel = _from_step_start(t, x, u, k, times)
    states[at_end], accel[at_end] = x[-1], u[-1]
    return states, accel


def integrate_uav_leg(leg: LegLike, substeps: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Dense samples ``(t [M], x [M, 4])`` of a launch/recovery leg of the double integrator (3).

    Between its time points the acceleration is first-order hold, so position is
    cubic and velocity quadratic in time; each step is evaluated exactly from its
    own start point (the plan's own states), ``substeps`` samples per step, the
    last at the step's end as that step's flight reaches it.
    Returns empty arrays for a missing or empty leg.
    """
    t, x, u = _leg_arrays(leg)
    if t.size <= 1:
        return t, x
    frac = np.linspace(0.0, 1.0, substeps + 1)[1:]
    k = np.repeat(np.arange(t.size - 1), substeps)
    times = (t[:-1, None] + np.diff(t)[:, None] * frac[None, :]).ravel()
    states, _ = _from_step_start(t, x, u, k, times)
    return np.concatenate([t[:1], times]), np.vstack([x[:1], states])


# --------------------------------------------------------------------------- sets


def rendezvous_boundary(p_m: np.ndarray, Pe_pp: np.ndarray, Pc_pp: np.ndarray, gamma: float,
                        n: int = 361) -> np.ndarray:
    """Boundary ``[n, 2]`` of the rendezvous set R_K(p_m, gamma) (15) in the position plane.

    R_K = {p : (p - p_m)' Pe_pp (p - p_m) <= gamma} ∩ {p : (p - p_m)' Pc_pp (p - p_m) <= 1},
    the position slices of (14) and (12). Both are ellipses centred at p_m, so
    along each direction d the boundary lies at the smaller of the two radii
    ``sqrt(gamma / d'Pe d)`` and ``sqrt(1 / d'Pc d)``; the polygon is closed.
    """
    p_m = np.asarray(p_m, float)
    Pe, Pc = np.asarray(Pe_pp, float), np.asarray(Pc_pp, float)
    phi = np.linspace(0.0, 2 * np.pi, n)
    d = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    r_e = np.sqrt(max(gamma, 0.0) / np.einsum("ni,ij,nj->n", d, Pe, d))
    r_c = np.sqrt(1.0 / np.einsum("ni,ij,nj->n", d, Pc, d))
    return p_m + np.minimum(r_e, r_c)[:, None] * d


def position_blocks(plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """``(Pe_pp, Pc_pp)``: the 2x2 position blocks of ``P_e`` (14) and ``P_c`` (12) of the plan."""
    rs = read_reachable_set(plan)
    return rs.P_e[:2, :2], rs.P_c[:2, :2]


def target_gammas(scenario: Scenario, plan: Plan) -> dict[int, float]:
    """gamma_e of every target, from ``plan["windows"]`` (else its sortie, else gamma_max)."""
    gam = {j: float(scenario.uav.gamma_max) for j in range(len(scenario.targets))}
    for s in plan.get("sorties") or ():
        if "gamma" in s:
            gam[int(s["target"])] = float(s["gamma"])
    if plan.get("windows") is not None:
        for w in read_windows(plan):
            gam.update(zip(w.targets, w.gamma, strict=True))
    return gam


# --------------------------------------------------------------------------- helpers


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` as PNG, atomically, and close it."""
    try:
        return write_figure(fig, path, DPI)
    finally:
        _plt().close(fig)


def _cluster_colors(scenario: Scenario) -> dict[int, Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    # skip tab10's orange/blue/red (UGV, launch, recovery) so clusters never look like paths
    palette = [cmap(i) for i in (2, 4, 5, 6, 8, 9, 7)]
    return {c.index: palette[c.index % len(palette)] for c in scenario.clusters}


def _target_cluster(scenario: Scenario) -> dict[int, int]:
    return {j: c.index for c in scenario.clusters for j in c.target_ids}


def _sorties(plan: Plan) -> list[Mapping[str, Any]]:
    return list(plan.get("sorties") or ())


def _status_note(plan: Plan) -> str:
    status = plan.get("status", "?")
    return "" if status == "converged" else f"  [plan status: {status}]"


def _draw_obstacles(ax: Axes, scenario: Scenario, scale: float, label: bool = True) -> None:
    from matplotlib.patches import Ellipse

    for i, o in enumerate(scenario.obstacles):
        ax.add_patch(Ellipse(tuple(o.center / scale), 2 * o.semi_axes[0] / scale, 2 * o.semi_axes[1] / scale,
                             angle=math.degrees(o.angle), facecolor=OBSTACLE_COLOR, edgecolor="#5a4326",
                             alpha=0.55, zorder=1, label="obstacle (6)" if label and i == 0 else None))


def _draw_ugv(ax: Axes, path: UgvPath, plan: Plan, scale: float, markersize: float = 4.0) -> None:
    _, xy = path.polyline(slice(0, 2))
    ax.plot(xy[:, 0] / scale, xy[:, 1] / scale, color=UGV_COLOR, lw=1.6, zorder=3, label="UGV path (18)")
    gaps = np.linalg.norm(path.defects[:, :2], axis=1) > 1.0
    first = True
    for k in np.flatnonzero(gaps):
        seg = np.array([path.end[k, :2], path.x_nodes[k + 1, :2]]) / scale
        ax.plot(seg[:, 0], seg[:, 1], ":", color="0.35", lw=1.0, zorder=3,
                label="gap: interval end to next node" if first else None)
        first = False
    nodes = path.x_nodes[:, :2] / scale
    ax.plot(nodes[:, 0], nodes[:, 1], "o", ms=markersize, mfc="white", mec=UGV_COLOR, zorder=4,
            label="UGV nodes")
    window_nodes = sorted({k for w in plan.get("windows") or () for k in range(int(w["k1"]), int(w["k2"]) + 1)
                           if 0 <= k < len(nodes)})
    if window_nodes:
        wn = nodes[window_nodes]
        ax.plot(wn[:, 0], wn[:, 1], "o", ms=markersize + 1.5, mfc=UGV_COLOR, mec="k", mew=0.7, zorder=5,
                label="window nodes $k_1..k_2$ (20)")


def _draw_legs(ax: Axes, sorties: Sequence[Mapping[str, Any]], scale: float, lw: float = 1.0) -> None:
    labels = {"launch": "UAV launch", "recovery": "UAV recovery"}
    for s in sorties:
        for leg, color, style in (("launch", LAUNCH_COLOR, "-"), ("recovery", RECOVERY_COLOR, "--")):
            _, x = integrate_uav_leg(s.get(leg))
            if len(x):
                ax.plot(x[:, 0] / scale, x[:, 1] / scale, style, color=color, lw=lw, zorder=6,
                        label=labels.pop(leg, None))


def _draw_sets(ax: Axes, scenario: Scenario, plan: Plan, scale: float, targets: Sequence[int] | None = None,
               colors: Mapping[int, Any] | None = None, label: bool = True, alpha: float = 1.0) -> None:
    Pe, Pc = position_blocks(plan)
    gam = target_gammas(scenario, plan)
    of = _target_cluster(scenario)
    colors = colors or _cluster_colors(scenario)
    P = scenario.targets
    first = True
    for j in range(len(P)) if targets is None else targets:
        b = rendezvous_boundary(P[j], Pe, Pc, gam[j]) / scale
        ax.fill(b[:, 0], b[:, 1], color=colors[of[j]], alpha=0.10 * alpha, zorder=2)
        ax.plot(b[:, 0], b[:, 1], color=colors[of[j]], lw=0.9, alpha=alpha, zorder=2,
                label=r"$\mathcal{R}_K(p_m, \gamma_e)$ (15)" if label and first else None)
        first = False


def _draw_targets(ax: Axes, scenario: Scenario, scale: float, targets: Sequence[int] | None = None,
                  fontsize: float = 7.0) -> None:
    colors = _cluster_colors(scenario)
    of = _target_cluster(scenario)
    P = scenario.targets
    first = True
    for j in range(len(P)) if targets is None else targets:
        ax.plot(*(P[j] / scale), "*", ms=11, color=colors[of[j]], mec="k", mew=0.6, zorder=8,
                label=(f"targets $p_m$ (colour: {'computed ' if scenario.clustering == 'computed' else ''}cluster)"
                       if first else None))
        ax.annotate(str(j), P[j] / scale, textcoords="offset points", xytext=(5, 4), fontsize=fontsize, zorder=9)
        first = False


# --------------------------------------------------------------------------- figures


def figure3(scenario: Scenario, plan: Plan, path: str | Path, ugv: UgvPath | None = None) -> Path:
    """Fig. 3: trajectories of the UGV and UAVs over the whole mission map.

    Obstacles (6), targets numbered and coloured by cluster, each target's
    rendezvous set R_K (15) at its gamma_e, the continuous UGV path of (18) with
    its nodes (those of the windows (20) highlighted), and every sortie's launch
    and recovery path. Axes in km.
    """
    plt = _plt()
    ugv = ugv or integrate_ugv(plan, scenario.ugv_wheelbase)
    km = 1000.0
    fig, ax = plt.subplots(figsize=(13, 5.8))
    _draw_obstacles(ax, scenario, km)
    _draw_sets(ax, scenario, plan, km)
    _draw_ugv(ax, ugv, plan, km, markersize=3.5)
    _draw_legs(ax, _sorties(plan), km, lw=0.9)
    _draw_targets(ax, scenario, km)
    ax.plot(*(scenario.ugv_start[:2] / km), "ks", ms=6, zorder=9, label="UGV start / final")
    ax.plot(*(scenario.ugv_final[:2] / km), "ks", ms=6, zorder=9)
    ax.set_aspect("equal")
    ax.set_xlabel("x [km]")
    ax.set_ylabel("y [km]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    T_f = plan.get("T_f", ugv.t_nodes[-1])
    m, s = divmod(float(T_f) - float(scenario.T0), 60.0)
    ax.set_title(f"Trajectories of UGV and UAVs (paper Fig. 3): {plan.get('scenario', scenario.name)}, "
                 f"$T_f - T_0$ = {int(m)} min {s:.0f} s, N = {len(ugv.t_nodes) - 1}{_status_note(plan)}",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def default_zoom_targets(scenario: Scenario, cluster: int | None = None) -> tuple[int, ...]:
    """The first two targets of ``cluster`` (default: the cluster with most targets, the first on ties)."""
    if cluster is None:
        c = max(scenario.clusters, key=lambda c: len(c.target_ids))
    else:
        c = next(c for c in scenario.clusters if c.index == cluster)
    return tuple(c.target_ids[:2])


def _sortie_for(plan: Plan, target: int) -> Mapping[str, Any] | None:
    return next((s for s in _sorties(plan) if int(s["target"]) == target), None)


def _window_for(plan: Plan, target: int) -> Mapping[str, Any] | None:
    return next((w for w in plan.get("windows") or () if target in [int(j) for j in w.get("targets", ())]), None)


def _uav_position(s: Mapping[str, Any], key: str, p_m: np.ndarray) -> np.ndarray | None:
    """UAV position at instant ``key`` of sortie ``s``: leg ends, or the target while monitoring."""
    if key in ("t_b", "t_e"):
        return p_m
    leg = s.get("launch" if key == "t_l" else "recovery")
    if not leg or not leg.get("x"):
        return None
    return np.asarray(leg["x"][0 if key == "t_l" else -1], float)[:2]


@dataclass(frozen=True)
class _Instant:
    who: str  # "UGV" or "UAV i"
    key: str  # one of INSTANTS, "t1", "t2"
    time: float
    p: np.ndarray


def _draw_instants(ax: Axes, marks: Sequence[_Instant]) -> None:
    """A marker per instant (shape: which instant; UGV filled orange, window edges black, UAV open purple).

    The times go into the legend rather than onto the map, where coincident
    marks (e.g. UGV at t^r = t_2) would make labels overlap.
    """
    for m in marks:
        ugv = m.who == "UGV"
        color = ("k" if m.key in ("t1", "t2") else UGV_COLOR) if ugv else "tab:purple"
        ax.plot(*m.p, _INSTANT_MARKERS[m.key], ms=8 if ugv else 7, color=color, mfc=color if ugv else "white",
                mew=1.4, ls="", zorder=10 if ugv else 11, label=f"{m.who} at ${_INSTANT_TEX[m.key]}$ = {m.time:.0f} s")


def figure4(scenario: Scenario, plan: Plan, path: str | Path, targets: Sequence[int] | None = None,
            cluster: int | None = None, ugv: UgvPath | None = None) -> Path:
    """Fig. 4: zoom on the monitoring missions of two targets, one panel each (top, bottom).

    Each panel shows the target's R_K (15) (the cluster's other sets faint), the
    UGV path segment, the sortie's launch and recovery paths, and the positions
    of the UGV (filled markers) and of the UAV (open markers) at t^l, t^b, t^e,
    t^r, and of the UGV at the window edges t_1, t_2 of (20) (black), their
    times in the legend. ``targets`` defaults to
    :func:`default_zoom_targets` of ``cluster``.
    """
    plt = _plt()
    ugv = ugv or integrate_ugv(plan, scenario.ugv_wheelbase)
    targets = tuple(targets) if targets is not None else default_zoom_targets(scenario, cluster)
    fig, axes = plt.subplots(len(targets), 1, figsize=(10, 5.6 * len(targets)), squeeze=False)
    Pe, Pc = position_blocks(plan)
    gam = target_gammas(scenario, plan)
    of = _target_cluster(scenario)
    colors = _cluster_colors(scenario)
    P = scenario.targets
    for ax, j in zip(axes[:, 0], targets, strict=True):
        s = _sortie_for(plan, j)
        w = _window_for(plan, j)
        mates = next(c.target_ids for c in scenario.clusters if c.index == of[j])
        _draw_obstacles(ax, scenario, 1.0)
        _draw_sets(ax, scenario, plan, 1.0, targets=[m for m in mates if m != j], colors=colors, label=False,
                   alpha=0.35)
        _draw_sets(ax, scenario, plan, 1.0, targets=[j], colors=colors)
        _draw_ugv(ax, ugv, plan, 1.0, markersize=4.5)
        pts = [rendezvous_boundary(P[j], Pe, Pc, gam[j])]
        marks: list[_Instant] = []
        if s is not None:
            _draw_legs(ax, [s], 1.0, lw=1.5)
            for leg in ("launch", "recovery"):
                pts.append(integrate_uav_leg(s.get(leg))[1][:, :2].reshape(-1, 2))
            for key in INSTANTS:
                marks.append(_Instant("UGV", key, float(s[key]), ugv.state_at(float(s[key]))[:2]))
            for key in INSTANTS:
                pa = _uav_position(s, key, P[j])
                if pa is not None:
                    marks.append(_Instant(f"UAV {s['uav']}", key, float(s[key]), pa))
        if w is not None:
            marks += [_Instant("UGV", key, float(w[key]), ugv.state_at(float(w[key]))[:2]) for key in ("t1", "t2")]
        pts += [m.p[None] for m in marks]
        if marks:  # the UGV path segment from the first to the last instant shown
            span = (ugv.t >= min(m.time for m in marks)) & (ugv.t <= max(m.time for m in marks))
            pts.append(ugv.x[span, :2])
        allp = np.vstack(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        half = 0.5 * max(hi - lo) * 1.12 + 50.0
        mid = 0.5 * (lo + hi)
        _draw_instants(ax, marks)
        _draw_targets(ax, scenario, 1.0, targets=mates, fontsize=9)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
        who = f"UAV {s['uav']}" if s is not None else "no sortie in plan"
        ax.set_title(f"target {j} (cluster {of[j]}, $\\gamma_e$ = {gam[j]:.0f}), {who}", fontsize=10)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.suptitle(f"Monitoring missions for two targets (paper Fig. 4){_status_note(plan)}", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


def default_speed_sortie(plan: Plan, uav: int = 0) -> Mapping[str, Any] | None:
    """The first sortie (by ``t_l``) flown by ``uav``, else the first sortie of the plan, else None."""
    sorties = _sorties(plan)
    mine = sorted((s for s in sorties if int(s["uav"]) == uav), key=lambda s: float(s["t_l"]))
    return mine[0] if mine else (sorties[0] if sorties else None)


def sortie_speed(sortie: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``(t, |v|)`` over a whole sortie: launch, monitoring at rest on [t^b, t^e], recovery."""
    tl, xl = integrate_uav_leg(sortie.get("launch"))
    tr, xr = integrate_uav_leg(sortie.get("recovery"))
    t_b, t_e = float(sortie["t_b"]), float(sortie["t_e"])
    t = np.concatenate([tl, [t_b, t_e], tr])
    v = np.concatenate([np.linalg.norm(xl[:, 2:], axis=1), [0.0, 0.0], np.linalg.norm(xr[:, 2:], axis=1)])
    return t, v


def figure5(scenario: Scenario, plan: Plan, path: str | Path, sortie: Mapping[str, Any] | None = None,
            uav: int = 0, ugv: UgvPath | None = None) -> Path:
    """Fig. 5: (a) UGV speed over the mission, (b) one UAV's speed over one whole sortie.

    (a) the speed of the continuous integration of (18), with the bounds
    [0, v_max] of (19a), the nodes (circles) and every window [t_1, t_2] of (20)
    shaded (t_1 dot-dash, t_2 dash). (b) |v| of ``sortie`` (default: ``uav``'s
    first) over launch, monitoring at rest and recovery, against v_max of (4).
    """
    plt = _plt()
    ugv = ugv or integrate_ugv(plan, scenario.ugv_wheelbase)
    sortie = sortie if sortie is not None else default_speed_sortie(plan, uav)
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11, 7.5))
    T0 = float(scenario.T0)
    t, v = ugv.polyline(3)
    ax.plot(t - T0, v, color="tab:blue", lw=1.2, label="UGV speed $v_g$, integrated (18)")
    ax.plot(ugv.t_nodes - T0, ugv.x_nodes[:, 3], "o", ms=4, mfc="white", mec="tab:blue", label="nodes")
    for bound, lab in ((scenario.ugv_v_max, "bounds (19a): 0, $v_{g\\max}$"), (0.0, None)):
        ax.axhline(bound, color="tab:red", ls="--", lw=1.0, label=lab)
    for i, w in enumerate(plan.get("windows") or ()):
        t1, t2 = float(w["t1"]) - T0, float(w["t2"]) - T0
        ax.axvspan(t1, t2, color="0.5", alpha=0.15, lw=0, label="windows $[t_1, t_2]$ (20)" if i == 0 else None)
        ax.axvline(t1, color="k", ls="-.", lw=0.8, label="$t_1$" if i == 0 else None)
        ax.axvline(t2, color="k", ls="--", lw=0.8, label="$t_2$" if i == 0 else None)
    vmax, vmin = float(np.nanmax(v)), float(np.nanmin(v))
    ax.set_ylim(min(-0.05 * scenario.ugv_v_max, vmin - 0.3), max(1.12 * scenario.ugv_v_max, vmax + 0.3))
    ax.set_xlabel("$t - T_0$ [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title(f"(a) UGV speed: max {vmax:.2f}, min {vmin:.2f} m/s between nodes{_status_note(plan)}",
                 fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right", ncol=3)

    if sortie is None:
        bx.text(0.5, 0.5, "no sortie in plan", ha="center", va="center", transform=bx.transAxes)
        bx.set_title("(b) UAV speed")
    else:
        ts, vs = sortie_speed(sortie)
        bx.plot(ts - T0, vs, color="tab:blue", lw=1.3, label="$|v_a|$, integrated (3)")
        for leg, color in (("launch", LAUNCH_COLOR), ("recovery", RECOVERY_COLOR)):
            lg = sortie.get(leg)
            if lg and lg.get("x"):
                x = np.asarray(lg["x"], float)
                bx.plot(np.asarray(lg["t"], float) - T0, np.linalg.norm(x[:, 2:], axis=1), "o", ms=3, color=color,
                        label=f"{leg} points")
        bx.axhline(scenario.uav.v_max, color="tab:red", ls="--", lw=1.0, label="$v_{\\max}$ (4)")
        for key, style in zip(INSTANTS, (":", "-.", "-.", ":"), strict=True):
            tk = float(sortie[key]) - T0
            bx.axvline(tk, color="0.3", ls=style, lw=0.8)
            bx.annotate(f"${_INSTANT_TEX[key]}$", (tk, 1.04 * scenario.uav.v_max), fontsize=8, ha="center")
        bx.set_ylim(-0.5, 1.12 * max(scenario.uav.v_max, float(np.max(vs))))
        bx.set_title(f"(b) UAV {sortie['uav']} speed over its sortie to target {sortie['target']}: "
                     f"max {np.max(vs):.2f} m/s", fontsize=10)
        bx.legend(fontsize=7, loc="center right")
    bx.set_xlabel("$t - T_0$ [s]")
    bx.set_ylabel("speed [m/s]")
    bx.grid(alpha=0.3)
    fig.suptitle("Speeds of UGV and UAV (paper Fig. 5)", fontsize=11)
    fig.tight_layout()
    return _save(fig, path)


FIGURES = {"fig3_mission_map.png": figure3, "fig4_zoom.png": figure4, "fig5_speeds.png": figure5}


def write_figures(scenario: Scenario, plan: Plan, out_dir: str | Path) -> list[Path]:
    """Draw Figs. 3, 4, 5 into ``out_dir`` (created if needed); return the PNG paths in that order."""
    out_dir = Path(out_dir)
    ugv = integrate_ugv(plan, scenario.ugv_wheelbase)
    return [draw(scenario, plan, out_dir / name, ugv=ugv) for name, draw in FIGURES.items()]


def main(argv: list[str] | None = None) -> int:
    """Command line: draw the figures of a plan file."""
    from problems.monitoring.uav import CASE_STUDY

    parser = argparse.ArgumentParser(description="Draw the paper's Figs. 3, 4, 5 from a plan file.")
    parser.add_argument("plan", type=Path, help="plan.json (ptr-mission-plan/1)")
    parser.add_argument("--scenario", type=Path, default=CASE_STUDY, help="scenario TOML (default: case study)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: the plan's folder)")
    args = parser.parse_args(argv)
    from problems.monitoring.inputs import plan_clusters

    plan = json.loads(args.plan.read_text())
    scenario = plan_clusters(load_scenario(args.scenario), plan, str(args.plan))  # computed clusters: the plan's
    for p in write_figures(scenario, plan, args.out or args.plan.parent):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
