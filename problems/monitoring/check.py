"""An independent checker of a plan file ``ptr-mission-plan/1``.

    report = check_plan(load_scenario("scenario.toml"), json.load(open("plan.json")))
    print(format_report(report)); report.ok

It re-tests every item of the list "What the checker tests, with the
tolerances it allows" of ``shared/spec/plan-format.md`` from the numbers in the
plan alone, with its own reading of the paper: the kinematic bicycle (18)
and the double integrator (3) are written here and integrated with SciPy's
``solve_ivp`` (DOP853, ``rtol = atol = 1e-10``) under first-order-hold inputs,
and the reachable-set conditions (9)-(17) are re-derived here. Nothing of the
planner (its dynamics, reachable sets, recovery or launch code) is imported;
only the scenario loader is shared.

Checks, by item (``CheckReport.checks`` counts how many of each ran):

``format``
    Required keys, types and shapes; the format tag; the scenario name; a
    known ``status`` (recorded in the report, not judged); ``T_f = t[N]``. A
    malformed section is one violation naming the key, and the checks that
    need it are skipped (``CheckReport.skipped`` says which).
``ugv.mesh``
    ``t[0] = T0``, strictly increasing node times, ``N`` equal to the
    scenario's ``planner.intervals``.
``ugv.dynamics``
    (18) integrated over each interval from its start node with the held
    inputs reaches the next node within 1 m, 0.01 rad, 0.05 m/s.
``ugv.start_final``
    ``x[0]``, ``x[N]`` equal the scenario's start and final states within the
    same tolerances (headings compared modulo 2 pi).
``ugv.node_bounds``
    (19) at the nodes: ``0 <= v <= v_max``, ``|a| <= a_max``, ``|delta| <=
    steer_max``, 1e-6 relative to the bound.
``ugv.node_obstacles``
    (6) at the nodes: ``level(p) >= 1 - 1e-6`` for every obstacle.
``ugv.path_obstacles``, ``ugv.path_speed``
    Between the nodes, on ``samples_per_interval`` instants of each interval's
    integration (plus the integrator's own steps): the penetration depth into
    every obstacle (the Euclidean distance from the point to the ellipse,
    :func:`penetration_depth`) is at most 1 m; ``-0.05 <= v <= v_max + 0.05``.
``windows.structure``
    One window per cluster in visiting order, its targets those of the
    cluster, ``0 <= k1 < k2 <= N``, ``k2 - k1 + 1 >= planner.window_nodes``,
    the scenario's fixed ``window`` if it has one, windows not overlapping,
    ``t1 = t[k1]``, ``t2 = t[k2]`` (1e-6 s).
``windows.duration``, ``windows.gamma``
    ``t2 - t1 >= T_min - 1e-6`` (20); ``gamma <= gamma_max`` (1e-6 relative).
``windows.nodes``, ``windows.path``
    (25) and (20): for every target of the cluster, ``(p - p_m)' Pe_pp (p - p_m)
    <= gamma`` and ``(p - p_m)' Pc_pp (p - p_m) <= 1`` with the plan's position
    blocks, at the nodes k1..k2 (1e-6 relative) and densely on ``[t1, t2]``
    (1e-3 relative).
``reachable_set``
    ``P_c`` symmetric positive definite; ``A + B K`` Hurwitz; the decay (11),
    ``A_cl' P_c + P_c A_cl + alpha P_c <= 1e-6 alpha P_c`` (the largest
    generalized eigenvalue, i.e. ``dV_c/dt <= -alpha (1 - 1e-6) V_c``); the
    ellipsoid ``{dx' P_c dx <= 1}`` inside the envelope (4):
    ``C_v P_c^-1 C_v' <= v_max^2 I`` and ``K P_c^-1 K' <= a_max^2 I`` (1e-6
    relative); ``P_e`` equal to the solution of ``P_e A_cl + A_cl' P_e =
    -(Q_e + K' R_e K)`` (13) with ``Q_e = diag(0, 0, c2, c2)``, ``R_e = c1 I``,
    i.e. ``|dx' (P_e - P_e*) dx| <= 1e-6 dx' P_e* dx`` for every ``dx``;
    ``T_rec = -ln(epsilon) / alpha`` (17), 1e-6 relative.
``sorties.coverage``, ``sorties.timing``, ``sorties.overlap``
    Every target has exactly one sortie, of its own cluster, flown by a UAV
    ``0 <= uav < uav.count``; ``T0 <= t_l <= t_b <= t_e <= t_r <= T_f``, the
    launch leg spans ``[t_l, t_b]`` and the recovery leg ``[t_e, t_r]`` with
    strictly increasing times; ``t1 <= t_r <= t2`` of its window; one UAV's
    ``[t_l, t_r]`` do not overlap (all 1e-6 s).
``sorties.launch``, ``sorties.recovery``
    The launch starts at the UGV's position (1 m) and velocity ``v (cos
    theta, sin theta)`` (0.05 m/s) at ``t_l``, the UGV state coming from this
    checker's own integration of the UGV plan; it ends at ``(p_m, 0)`` (0.5 m,
    0.05 m/s, the UAV's own tolerances). The recovery starts at ``(p_m, 0)``
    (0.5 m, 0.05 m/s) and ends with ``V_c(x_a - (p, 0)) <= epsilon`` (1e-6
    relative) for some ``p`` within 1 m of ``p_g(t_r)`` (the 1 m slack in
    position: the least ``V_c`` over that disk is computed exactly).
``sorties.dynamics``
    Each leg is integrated open loop from its first point with the held
    inputs (the flight those inputs produce, restarted at each time point only
    to resolve the input's kinks, never reset to the plan's state); every
    state of the leg is reproduced within 0.5 m and 0.05 m/s.
``sorties.envelope``
    ``|v| <= v_max`` and ``|a| <= a_max`` at every point of each leg (1e-6
    relative).
``sorties.energy``
    The recovery's declared energy ``<= gamma`` of its target, the launch's
    ``<= energy_max - gamma - monitor_reserve`` (1e-6 relative); each leg's
    declared energy equals the integral of the rate (5), ``c2 |v|^2 + c1
    |a|^2``, along the integrated flight within ``ENERGY_REL`` (1e-3) relative
    or ``ENERGY_ABS`` (1 J), whichever is larger.
``guarantee``
    The paper's guarantee itself (Sec. III, (15)-(17), (27)): from every window
    node k1..k2 and for every target of the cluster, the linear law
    ``u = K (x_a - (p_k, 0))`` flown from ``(p_m, 0)`` for ``T_rec`` reaches
    ``V_c <= epsilon``, keeps ``|v| <= v_max`` and ``|u| <= a_max``, and spends
    at most ``gamma`` of that target, all within ``GUARANTEE_REL`` (1e-4)
    relative. The rendezvous point is fixed (the node), as the project reads
    (27).

Where the spec leaves a reading open, this checker reads it so:

* The UGV's state at an arbitrary time (launch start, rendezvous) is this
  checker's integration of the interval that contains it, from its start
  node; at a node time it is that node.
* The UAV legs are flown open loop from their first point (single shooting),
  not interval by interval: "reproduces the states" is read as "these inputs
  fly this trajectory". A violation also states the largest per-interval
  defect, which tells drift from a local inconsistency apart.
* The budgets are tested on the declared energies; the declared energies are
  tested separately against the integral of (5).
* The guarantee is skipped when ``P_c`` is not positive definite or ``A + B K``
  is not Hurwitz (both already violations of ``reachable_set``).
* A number this checker computes that is not finite (an integration that
  fails, an overflow) violates the check that uses it: every comparison
  fails on a NaN, and reductions keep it (``np.maximum``, never Python's
  ``max(0.0, nan) == 0.0``).

Targets, clusters, obstacles, nodes, sorties and UAVs are numbered from 0, as in
the files. :func:`main_check` is the command-line entry (exit 0, 1 or 2).
"""

from __future__ import annotations

import itertools
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import eigh, solve_continuous_lyapunov

from problems.monitoring.inputs import InputError, read_inputs
from problems.monitoring.scenario import Obstacle, Scenario

FORMAT = "ptr-mission-plan/1"
STATUSES = ("converged", "max_iterations", "infeasible", "failed")

# Tolerances of the spec's list (shared/spec/plan-format.md), and this checker's own where it leaves them open.
UGV_POSITION_TOL = 1.0  # m, re-integration, start / final
UGV_HEADING_TOL = 0.01  # rad
UGV_SPEED_TOL = 0.05  # m/s
BOUND_REL = 1e-6  # node bounds, gamma <= gamma_max, UAV envelope, energy budgets, V_c <= epsilon at t_r
OBSTACLE_SLACK = 1.0  # m of penetration allowed between nodes
NODE_OBSTACLE_REL = 1e-6  # level(p) >= 1 - 1e-6 at the nodes
PATH_SPEED_SLACK = 0.05  # m/s between nodes
T_MIN_TOL = 1e-6  # s
NODE_SET_REL = 1e-6  # rendezvous sets at the nodes
PATH_SET_REL = 1e-3  # rendezvous sets between the nodes
REACHABLE_REL = 1e-6  # reachable-set conditions
UAV_POSITION_TOL = 0.5  # m, leg integration; launch end and recovery start at (p_m, 0)
UAV_VELOCITY_TOL = 0.05  # m/s
RENDEZVOUS_SLACK = 1.0  # m, the position slack of V_c(x_a - (p_g(t_r), 0)) <= epsilon
TIME_TOL = 1e-6  # s, equalities and orderings of times
ENERGY_REL = 1e-3  # declared leg energy against the integral of (5)
ENERGY_ABS = 1.0  # J, ditto
GUARANTEE_REL = 1e-4  # simulated linear-law recoveries from the window nodes
GUARANTEE_SAMPLES = 2001  # instants of [0, T_rec] at which |v| and |u| are evaluated
RTOL = ATOL = 1e-10  # solve_ivp (DOP853)

#: The double integrator (3): x = [px, py, vx, vy], u = [ax, ay].
A_UAV = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
B_UAV = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
C_V = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

# What an item needs, besides the scenario: the plan's sections it reads, and what other checks
# establish about them.
RS, UGV, WINDOWS, SORTIES = "reachable_set", "ugv", "windows", "sorties"
NODE_TIMES = "increasing UGV node times"  # the UGV's integration between nodes exists
PC_DEFINITE = "a positive definite P_c"
HURWITZ = "a Hurwitz A + B K"


@dataclass(frozen=True)
class Item:
    """One item of the checks (module docstring): its ``name`` and what it ``needs``; when any of those is
    missing (a malformed section, a failed prerequisite) the item skips itself (:meth:`CheckReport.lacks`)."""

    name: str
    needs: frozenset[str] = frozenset()


def _item(name: str, *needs: str) -> Item:
    return Item(name, frozenset(needs))


#: Every item, in the report's order.
CHECK_ITEMS = (
    _item("format"),
    _item("ugv.mesh", UGV), _item("ugv.dynamics", UGV, NODE_TIMES), _item("ugv.start_final", UGV),
    _item("ugv.node_bounds", UGV), _item("ugv.node_obstacles", UGV), _item("ugv.path_obstacles", UGV, NODE_TIMES),
    _item("ugv.path_speed", UGV, NODE_TIMES),
    _item("windows.structure", WINDOWS), _item("windows.duration", WINDOWS), _item("windows.gamma", WINDOWS),
    _item("windows.nodes", RS, UGV, WINDOWS), _item("windows.path", RS, UGV, WINDOWS, NODE_TIMES),
    _item("reachable_set", RS),
    _item("sorties.coverage", SORTIES), _item("sorties.timing", SORTIES), _item("sorties.overlap", SORTIES),
    _item("sorties.launch", UGV, SORTIES, NODE_TIMES), _item("sorties.recovery", UGV, SORTIES, NODE_TIMES),
    _item("sorties.dynamics", SORTIES), _item("sorties.envelope", SORTIES), _item("sorties.energy", SORTIES),
    _item("guarantee", RS, UGV, WINDOWS, PC_DEFINITE, HURWITZ),
)
ITEMS = tuple(i.name for i in CHECK_ITEMS)


# --------------------------------------------------------------------------------------------------- report


@dataclass(frozen=True)
class Violation:
    """One failed check: ``item`` (see the module docstring), ``where`` (target,
    cluster, node, obstacle, sortie or UAV) and ``message`` (the numbers against
    the limit)."""

    item: str
    where: str
    message: str

    def __str__(self) -> str:
        return f"[{self.item}] {self.where}: {self.message}"


@dataclass
class CheckReport:
    """The outcome of :func:`check_plan`.

    Attributes:
        violations: every failed check, in the order found.
        checks: number of checks run per item (an item absent or 0 was not run).
        skipped: items not run, or not run for every part, with the reason (a malformed section they need).
        scenario: the scenario's name; status: the plan's ``status`` (None if unreadable).
    """

    violations: list[Violation] = field(default_factory=list)
    checks: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    scenario: str = ""
    status: str | None = None
    missing: set[str] = field(default_factory=set, repr=False)  # needs (see Item) found missing

    @property
    def ok(self) -> bool:
        """True when every check ran and held."""
        return not self.violations and not self.skipped

    @property
    def malformed(self) -> list[Violation]:
        """The ``format`` violations (the plan does not follow the format)."""
        return [v for v in self.violations if v.item == "format"]

    def count(self, item: str, n: int = 1) -> None:
        self.checks[item] = self.checks.get(item, 0) + n

    def fail(self, item: str, where: str, message: str) -> None:
        self.violations.append(Violation(item, where, message))

    def skip(self, items: Sequence[str], reason: str) -> None:
        for item in items:
            self.skipped.setdefault(item, reason)

    def lacks(self, need: str, reason: str) -> None:
        """``need`` is missing: every item that needs it is skipped, with ``reason`` (the item named like
        the need first, then in the report's order)."""
        self.missing.add(need)
        dependents = sorted((i for i in CHECK_ITEMS if need in i.needs), key=lambda i: i.name != need)
        self.skip([i.name for i in dependents], reason)

    def ready(self, item: str) -> bool:
        """Whether nothing that ``item`` needs is missing."""
        return not next(i for i in CHECK_ITEMS if i.name == item).needs & self.missing


def format_report(report: CheckReport) -> str:
    """One line per violation, then one summary line per item and a verdict."""
    lines = [str(v) for v in report.violations]
    if lines:
        lines.append("")
    by_item: dict[str, int] = {}
    for v in report.violations:
        by_item[v.item] = by_item.get(v.item, 0) + 1
    for item in ITEMS:
        n, bad = report.checks.get(item, 0), by_item.get(item, 0)
        if not (n or bad or item in report.skipped):
            continue
        line = f"{item:22s} {n:6d} checks, " + (f"{bad} violations" if bad else "ok")
        if item in report.skipped:
            reason = report.skipped[item]
            line = f"{line}, partly skipped ({reason})" if n else f"{item:22s} skipped ({reason})"
        lines.append(line)
    total = sum(report.checks.values())
    status = f", plan status {report.status!r}" if report.status is not None else ""
    verdict = "OK" if report.ok else "FAILED"
    lines.append(
        f"{verdict}: {len(report.violations)} violations in {total} checks, {len(report.skipped)} items skipped "
        f"(scenario {report.scenario!r}{status})"
    )
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------------- reading


class _MalformedError(ValueError):
    """A required key is missing or has the wrong type or shape."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key
        self.message = message


def _get(obj: Any, key: str, path: str) -> Any:
    full = f"{path}.{key}" if path else key
    if not isinstance(obj, dict):
        raise _MalformedError(path or "plan", f"must be an object, got {type(obj).__name__}")
    if key not in obj:
        raise _MalformedError(full, "required key is missing")
    return obj[key]


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _MalformedError(key, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise _MalformedError(key, f"must be finite, got {value!r}")
    return float(value)


def _integer(value: Any, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _MalformedError(key, f"must be an integer, got {value!r}")
    return value


def _array(value: Any, key: str, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    """``value`` as a finite float array of ``shape`` (None: any length >= 1); ``what`` names it in messages."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _MalformedError(key, f"must be {what} of numbers") from None
    if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape, strict=True)):
        got = "x".join(str(m) for m in arr.shape) or "a scalar"
        raise _MalformedError(key, f"must be {what}, got shape {got}")
    if arr.size == 0:
        raise _MalformedError(key, f"must be {what}, got an empty list")
    if not np.all(np.isfinite(arr)):
        raise _MalformedError(key, "must hold finite numbers only")
    return arr


@dataclass(frozen=True)
class _ReachableSet:
    K: np.ndarray
    P_c: np.ndarray
    P_e: np.ndarray
    T_rec: float


@dataclass(frozen=True)
class _UgvPlan:
    t: np.ndarray
    X: np.ndarray
    U: np.ndarray


@dataclass(frozen=True)
class _Window:
    cluster: int
    targets: tuple[int, ...]
    k1: int
    k2: int
    t1: float
    t2: float
    gamma: tuple[float, ...]


@dataclass(frozen=True)
class _Leg:
    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    energy: float


@dataclass(frozen=True)
class _Sortie:
    index: int
    uav: int
    target: int
    cluster: int
    t_l: float
    t_b: float
    t_e: float
    t_r: float
    launch: _Leg
    recovery: _Leg


def _read_reachable_set(plan: dict) -> _ReachableSet:
    rs = _get(plan, "reachable_set", "")
    return _ReachableSet(
        K=_array(_get(rs, "K", "reachable_set"), "reachable_set.K", (2, 4), "a 2 x 4 matrix"),
        P_c=_array(_get(rs, "P_c", "reachable_set"), "reachable_set.P_c", (4, 4), "a 4 x 4 matrix"),
        P_e=_array(_get(rs, "P_e", "reachable_set"), "reachable_set.P_e", (4, 4), "a 4 x 4 matrix"),
        T_rec=_number(_get(rs, "T_rec", "reachable_set"), "reachable_set.T_rec"),
    )


def _read_ugv(plan: dict) -> _UgvPlan:
    ugv = _get(plan, "ugv", "")
    t = _array(_get(ugv, "t", "ugv"), "ugv.t", (None,), "a list of node times")
    n = t.size
    if n < 2:
        raise _MalformedError("ugv.t", f"must hold at least 2 node times, got {n}")
    X = _array(_get(ugv, "x", "ugv"), "ugv.x", (n, 4), f"a {n} x 4 list (one [px, py, theta, v] per node time)")
    U = _array(_get(ugv, "u", "ugv"), "ugv.u", (n, 2), f"a {n} x 2 list (one [a, delta] per node time)")
    return _UgvPlan(t, X, U)


def _read_windows(plan: dict) -> list[_Window]:
    raw = _get(plan, "windows", "")
    if not isinstance(raw, list):
        raise _MalformedError("windows", f"must be a list, got {type(raw).__name__}")
    out = []
    for i, w in enumerate(raw):
        path = f"windows[{i}]"
        targets_raw = _get(w, "targets", path)
        if not isinstance(targets_raw, list):
            raise _MalformedError(f"{path}.targets", "must be a list of target indices")
        targets = tuple(_integer(j, f"{path}.targets[{m}]") for m, j in enumerate(targets_raw))
        gamma_raw = _get(w, "gamma", path)
        if not isinstance(gamma_raw, list) or len(gamma_raw) != len(targets):
            raise _MalformedError(f"{path}.gamma", f"must be a list of {len(targets)} numbers (one per target)")
        gamma = tuple(_number(g, f"{path}.gamma[{m}]") for m, g in enumerate(gamma_raw))
        out.append(_Window(
            cluster=_integer(_get(w, "cluster", path), f"{path}.cluster"),
            targets=targets,
            k1=_integer(_get(w, "k1", path), f"{path}.k1"),
            k2=_integer(_get(w, "k2", path), f"{path}.k2"),
            t1=_number(_get(w, "t1", path), f"{path}.t1"),
            t2=_number(_get(w, "t2", path), f"{path}.t2"),
            gamma=gamma,
        ))
    return out


def _read_leg(s: Any, name: str, path: str) -> _Leg:
    leg = _get(s, name, path)
    p = f"{path}.{name}"
    t = _array(_get(leg, "t", p), f"{p}.t", (None,), "a list of times")
    m = t.size
    if m < 2:
        raise _MalformedError(f"{p}.t", f"must hold at least 2 times, got {m}")
    return _Leg(
        t=t,
        X=_array(_get(leg, "x", p), f"{p}.x", (m, 4), f"a {m} x 4 list (one [px, py, vx, vy] per time)"),
        U=_array(_get(leg, "u", p), f"{p}.u", (m, 2), f"a {m} x 2 list (one [ax, ay] per time)"),
        energy=_number(_get(leg, "energy", p), f"{p}.energy"),
    )


def _read_sortie(s: Any, i: int) -> _Sortie:
    path = f"sorties[{i}]"
    return _Sortie(
        index=i,
        uav=_integer(_get(s, "uav", path), f"{path}.uav"),
        target=_integer(_get(s, "target", path), f"{path}.target"),
        cluster=_integer(_get(s, "cluster", path), f"{path}.cluster"),
        t_l=_number(_get(s, "t_l", path), f"{path}.t_l"),
        t_b=_number(_get(s, "t_b", path), f"{path}.t_b"),
        t_e=_number(_get(s, "t_e", path), f"{path}.t_e"),
        t_r=_number(_get(s, "t_r", path), f"{path}.t_r"),
        launch=_read_leg(s, "launch", path),
        recovery=_read_leg(s, "recovery", path),
    )


# --------------------------------------------------------------------------------------------------- geometry


def penetration_depth(obstacle: Obstacle, p: np.ndarray) -> np.ndarray:
    """Depth [m] of each point ``p[..., 2]`` inside the ellipse ``obstacle`` (6):
    its Euclidean distance to the boundary, 0 outside.

    The closest boundary point of an interior point ``y`` (in the ellipse's
    frame, first quadrant, semi-axes ``e0 >= e1``) is ``x_i = e_i^2 y_i /
    (t + e_i^2)`` where ``t`` in ``(-e1^2, 0)`` solves ``sum (e_i y_i / (t +
    e_i^2))^2 = 1`` (Eberly, "Distance from a point to an ellipse"), found
    here by bisection in ``s = t / e1^2``.
    """
    p = np.asarray(p, float)
    c, s = math.cos(obstacle.angle), math.sin(obstacle.angle)
    d = p - obstacle.center
    y0 = np.abs(c * d[..., 0] + s * d[..., 1])
    y1 = np.abs(-s * d[..., 0] + c * d[..., 1])
    e0, e1 = (float(a) for a in obstacle.semi_axes)
    if e0 < e1:
        y0, y1, e0, e1 = y1, y0, e1, e0
    depth = np.where(np.isfinite(y0) & np.isfinite(y1), 0.0, np.nan)  # a non-finite point is never "outside"
    inside = (y0 / e0) ** 2 + (y1 / e1) ** 2 < 1.0
    if not np.any(inside):
        return depth
    q0 = y0[inside]
    q1 = np.maximum(y1[inside], 1e-6)  # on the major axis the closest point is off it: approach from y1 > 0
    z0, z1 = q0 / e0, q1 / e1
    r0 = (e0 / e1) ** 2
    n0 = r0 * z0
    lo, hi = z1 - 1.0, np.zeros_like(z1)  # the root function is >= 0 at lo, < 0 at hi
    for _ in range(110):
        mid = 0.5 * (lo + hi)
        g = (n0 / (mid + r0)) ** 2 + (z1 / (mid + 1.0)) ** 2 - 1.0
        lo = np.where(g > 0, mid, lo)
        hi = np.where(g > 0, hi, mid)
    sbar = 0.5 * (lo + hi)
    x0 = r0 * q0 / (sbar + r0)
    x1 = q1 / (sbar + 1.0)
    depth[inside] = np.hypot(x0 - q0, x1 - q1)
    return depth


def least_vc_in_disk(P: np.ndarray, dx: np.ndarray, radius: float) -> float:
    """``min over |d| <= radius of (dx - (d, 0))' P (dx - (d, 0))`` for symmetric
    ``P`` with a positive definite position block (a trust-region problem:
    ``w = -(H + lam I)^-1 q`` with ``lam >= 0`` from ``|w| = radius``)."""
    H = P[:2, :2]
    f0 = float(dx @ P @ dx)
    q = H @ dx[:2] + P[:2, 2:] @ dx[2:]

    def step(lam: float) -> np.ndarray:
        return -np.linalg.solve(H + lam * np.eye(2), q)

    w = step(0.0)
    if np.linalg.norm(w) > radius:
        lo, hi = 0.0, float(np.linalg.norm(q)) / radius
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if np.linalg.norm(step(mid)) > radius:
                lo = mid
            else:
                hi = mid
        w = step(hi)
    return float(np.maximum(f0 + float(w @ H @ w + 2 * w @ q), 0.0))  # np.maximum keeps a NaN


def _wrap(angle: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


# --------------------------------------------------------------------------------------------------- dynamics


def bicycle_rhs(x: np.ndarray, u: np.ndarray, wheelbase: float) -> np.ndarray:
    """The kinematic bicycle (18): ``x = [px, py, theta, v]``, ``u = [a, delta]``."""
    return np.array([x[3] * math.cos(x[2]), x[3] * math.sin(x[2]), x[3] * math.tan(u[1]) / wheelbase, u[0]])


class UgvTrajectory:
    """The UGV plan as this checker flies it: (18) over each interval ``k`` from
    node ``k`` with the first-order-hold input ``u_k -> u_{k+1}``. ``state(t)``
    at a node time is that node (the start of its interval). ``failed`` maps
    the intervals the integrator could not finish to its message."""

    def __init__(self, t: np.ndarray, X: np.ndarray, U: np.ndarray, wheelbase: float) -> None:
        self.t, self.X, self.U = t, X, U
        self.solutions = []
        self.failed: dict[int, str] = {}
        for k in range(t.size - 1):
            t0, t1 = float(t[k]), float(t[k + 1])
            u0, u1 = U[k], U[k + 1]
            h = t1 - t0

            def rhs(time: float, x: np.ndarray, t0: float = t0, h: float = h, u0=u0, u1=u1) -> np.ndarray:
                tau = min(max((time - t0) / h, 0.0), 1.0)
                return bicycle_rhs(x, (1 - tau) * u0 + tau * u1, wheelbase)

            sol = solve_ivp(rhs, (t0, t1), X[k], method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)
            if not sol.success:
                self.failed[k] = str(sol.message)
            self.solutions.append(sol)

    def end_of_interval(self, k: int) -> np.ndarray:
        """The integrated state at ``t[k + 1]`` (from node ``k``)."""
        return self.solutions[k].y[:, -1]

    def interval_samples(self, k: int, samples: int) -> tuple[np.ndarray, np.ndarray]:
        """Times and states ``[M, 4]`` densely over interval ``k`` (both ends, the integrator's steps)."""
        sol = self.solutions[k]
        times = np.union1d(np.linspace(self.t[k], self.t[k + 1], samples + 1), sol.t)
        return times, sol.sol(times).T

    def state(self, time: float) -> np.ndarray:
        """``[px, py, theta, v]`` at ``time`` in ``[t_0, t_N]``."""
        k = int(np.searchsorted(self.t, time, side="right") - 1)
        if k >= self.t.size - 1:
            return self.X[-1].copy()
        return self.solutions[max(k, 0)].sol(time)


def fly_leg(t: np.ndarray, x0: np.ndarray, U: np.ndarray, c1: float, c2: float) -> tuple[np.ndarray, np.ndarray]:
    """The double integrator (3) with the first-order-hold input ``U[M, 2]`` on
    ``t[M]``, flown open loop from ``x0``, and the energy (5) ``E' = c2 |v|^2 +
    c1 |a|^2`` spent: states ``[M, 4]`` and energy ``[M]`` at the times ``t``.
    The integration restarts at every time point (where the input has a kink)
    from its own state, never from the plan's. Where it fails, the states and
    energies from there on are NaN."""
    X = np.empty((t.size, 4))
    E = np.zeros(t.size)
    X[0] = x0
    z = np.concatenate([x0, [0.0]])
    for k in range(t.size - 1):
        t0, t1 = float(t[k]), float(t[k + 1])
        u0, u1 = U[k], U[k + 1]
        h = t1 - t0

        def rhs(time: float, y: np.ndarray, t0: float = t0, h: float = h, u0=u0, u1=u1) -> np.ndarray:
            tau = (time - t0) / h
            a = (1 - tau) * u0 + tau * u1
            dx = A_UAV @ y[:4] + B_UAV @ a
            return np.concatenate([dx, [c2 * (y[2] ** 2 + y[3] ** 2) + c1 * (a[0] ** 2 + a[1] ** 2)]])

        sol = solve_ivp(rhs, (t0, t1), z, method="DOP853", rtol=RTOL, atol=ATOL)
        if not sol.success:  # never the state where it stopped: NaN from here on, which every check rejects
            X[k + 1 :], E[k + 1 :] = np.nan, np.nan
            break
        z = sol.y[:, -1]
        X[k + 1], E[k + 1] = z[:4], z[4]
    return X, E


def _interval_defects(t: np.ndarray, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per interval, the miss in position and velocity of (3) flown from the
    interval's own first point with the held input (closed form of the double
    integrator under first-order hold; a diagnostic for the messages)."""
    h = np.diff(t)[:, None]
    p = X[:-1, :2] + X[:-1, 2:] * h + h**2 * (U[:-1] / 3 + U[1:] / 6)
    v = X[:-1, 2:] + h * (U[:-1] + U[1:]) / 2
    return np.linalg.norm(p - X[1:, :2], axis=1), np.linalg.norm(v - X[1:, 2:], axis=1)


# --------------------------------------------------------------------------------------------------- checks


def _exceeds(value: float, limit: float) -> bool:
    """``value > limit``, and True for a NaN: a number this checker computed
    that is not finite is a violation, never a pass."""
    return not value <= limit


def _rel_exceeds(value: float, bound: float, rel: float) -> bool:
    """``value`` above ``bound`` by more than ``rel`` of it (a NaN exceeds every bound)."""
    return _exceeds(value, bound + rel * abs(bound))


def _excess(value: float, bound: float, rel: float = BOUND_REL) -> str:
    """`` (by 3.1e-06 relative, tolerance 1e-06)`` for a value over its bound."""
    return f" (by {(value - bound) / abs(bound):.2g} relative, tolerance {rel:g})" if bound else ""


def _check_header(plan: dict, scenario: Scenario, report: CheckReport) -> None:
    report.count("format")
    fmt = plan.get("format")
    if fmt != FORMAT:
        report.fail("format", "format", f"= {fmt!r}: must be {FORMAT!r}")
    report.count("format")
    name = plan.get("scenario")
    if name != scenario.name:
        report.fail("format", "scenario", f"= {name!r}: the scenario checked against is {scenario.name!r}")
    report.count("format")
    status = plan.get("status")
    if status not in STATUSES:
        report.fail("format", "status", f"= {status!r}: must be one of {', '.join(STATUSES)}")
    else:
        report.status = status
    report.count("format")
    try:
        ugv = _get(_get(plan, "solver", ""), "ugv", "solver")
        _integer(_get(ugv, "iterations", "solver.ugv"), "solver.ugv.iterations")
        if not isinstance(_get(ugv, "converged", "solver.ugv"), bool):
            raise _MalformedError("solver.ugv.converged", "must be true or false")
        _number(_get(ugv, "time_s", "solver.ugv"), "solver.ugv.time_s")
        _number(_get(ugv, "compile_s", "solver.ugv"), "solver.ugv.compile_s")
    except _MalformedError as err:
        report.fail("format", err.key, err.message)


def _check_reachable_set(rs: _ReachableSet, scenario: Scenario, report: CheckReport) -> tuple[bool, bool]:
    """Sec. III, (9)-(17). Returns whether ``P_c`` is positive definite and whether ``A + B K`` is Hurwitz."""
    uav = scenario.uav
    item, where = "reachable_set", "reachable_set"
    K = rs.K
    P_c = (rs.P_c + rs.P_c.T) / 2
    P_e = (rs.P_e + rs.P_e.T) / 2
    for name, P in (("P_c", rs.P_c), ("P_e", rs.P_e)):
        report.count(item)
        asym = float(np.linalg.norm(P - P.T) / np.maximum(np.linalg.norm(P), 1e-300))
        if _exceeds(asym, REACHABLE_REL):
            report.fail(item, where, f"{name} is not symmetric (relative asymmetry {asym:.3g} > {REACHABLE_REL:g})")
    report.count(item)
    eig_c = np.linalg.eigvalsh(P_c)
    usable = bool(eig_c.min() > 0)
    if not usable:
        report.fail(item, where, f"P_c is not positive definite (smallest eigenvalue {eig_c.min():.3g})")

    A_cl = A_UAV + B_UAV @ K
    report.count(item)
    poles = np.linalg.eigvals(A_cl)
    hurwitz = bool(poles.real.max() < 0)
    if not hurwitz:
        worst = poles[np.argmax(poles.real)]
        report.fail(item, where, f"A + B K is not Hurwitz: eigenvalue {worst:.4g} has real part >= 0 (10)")

    if usable:
        # Decay (11): A_cl' P_c + P_c A_cl + alpha P_c <= 0, relative to alpha P_c.
        report.count(item)
        M = A_cl.T @ P_c + P_c @ A_cl + uav.alpha * P_c
        rate = float(eigh((M + M.T) / 2, P_c, eigvals_only=True).max())
        if _exceeds(rate, REACHABLE_REL * uav.alpha):
            report.fail(
                item, where,
                f"V_c does not decay at rate alpha = {uav.alpha:g} (11): A_cl' P_c + P_c A_cl + alpha P_c has "
                f"largest generalized eigenvalue {rate:.4g} (relative to P_c) > {REACHABLE_REL:g} * alpha; "
                f"V_c decays only at {uav.alpha - rate:.6g}",
            )
        Q = np.linalg.inv(P_c)
        for label, C, bound, what in (
            ("velocity", C_V, uav.v_max, "C_v P_c^-1 C_v'"),
            ("acceleration", K, uav.a_max, "K P_c^-1 K'"),
        ):
            report.count(item)
            peak = float(np.linalg.eigvalsh(C @ Q @ C.T).max())
            if _rel_exceeds(peak, bound**2, REACHABLE_REL):
                report.fail(
                    item, where,
                    f"the ellipsoid V_c <= 1 leaves the {label} bound: {what} has largest eigenvalue {peak:.6g} > "
                    f"{bound:g}^2 = {bound**2:.6g} (so |{'v' if label == 'velocity' else 'K dx'}| reaches "
                    f"{math.sqrt(peak):.6g} on it)",
                )
    # P_e: the energy (13) of the law, by the Lyapunov equation.
    report.count(item)
    if not hurwitz:
        report.fail(item, where, "P_e not checked: A + B K is not Hurwitz, so the energy (13) is unbounded")
    else:
        S = uav.c2 * C_V.T @ C_V + uav.c1 * K.T @ K  # Q_e + K' R_e K
        P_star = solve_continuous_lyapunov(A_cl.T, -S)
        P_star = (P_star + P_star.T) / 2
        residual = P_e @ A_cl + A_cl.T @ P_e + S
        try:
            dev = eigh(P_e - P_star, P_star, eigvals_only=True)
            err = float(np.abs(dev).max())
            measure = "relative (generalized eigenvalues of P_e - P_e* against P_e*)"
        except np.linalg.LinAlgError:  # P_e* only semidefinite: compare in norm
            err = float(np.linalg.norm(P_e - P_star) / np.maximum(np.linalg.norm(P_star), 1e-300))
            measure = "relative in norm"
        if _exceeds(err, REACHABLE_REL):
            report.fail(
                item, where,
                f"P_e does not solve P_e A_cl + A_cl' P_e = -(Q_e + K' R_e K) (13): it differs from the solution by "
                f"{err:.3g} {measure} > {REACHABLE_REL:g}; residual norm {np.linalg.norm(residual):.3g}",
            )
    report.count(item)
    T_rec = -math.log(uav.epsilon) / uav.alpha
    if abs(rs.T_rec - T_rec) > REACHABLE_REL * T_rec:
        report.fail(item, where, f"T_rec = {rs.T_rec:.6g} s, but -ln(epsilon)/alpha = {T_rec:.6g} s (17)")
    return usable, hurwitz


def _check_ugv(ugv: _UgvPlan, scenario: Scenario, samples: int, report: CheckReport) -> UgvTrajectory | None:
    """(18), (19), (6), (21c) on the plan's mesh; returns the integrated trajectory
    (None when the node times are unusable)."""
    t, X, U = ugv.t, ugv.X, ugv.U
    N = t.size - 1
    report.count("ugv.mesh", 3)
    if abs(t[0] - scenario.T0) > TIME_TOL:
        report.fail("ugv.mesh", "node 0", f"t_0 = {t[0]:.6f} s, but the scenario's T0 = {scenario.T0:.6f} s")
    if N != scenario.N:
        report.fail("ugv.mesh", "ugv.t", f"{N + 1} nodes, but planner.intervals = {scenario.N} means {scenario.N + 1}")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        report.fail("ugv.mesh", f"nodes {k}-{k + 1}", f"node times not increasing: {t[k]:.6f} s then {t[k + 1]:.6f} s")
        report.lacks(NODE_TIMES, "the UGV node times do not increase")
        traj = None
    else:
        traj = UgvTrajectory(t, X, U, scenario.ugv_wheelbase)

    # Start and final states (21c).
    for label, k, target in (("start", 0, scenario.ugv_start), ("final", N, scenario.ugv_final)):
        report.count("ugv.start_final")
        msg = _state_mismatch(X[k], target)
        if msg:
            report.fail("ugv.start_final", f"node {k}", f"x[{k}] differs from the scenario's {label} state: {msg}")

    # Node bounds (19).
    v_max, a_max, d_max = scenario.ugv_v_max, scenario.ugv_a_max, scenario.ugv_steer_max
    for k in range(N + 1):
        report.count("ugv.node_bounds", 3)
        v, a, delta = X[k, 3], U[k, 0], U[k, 1]
        if v < -BOUND_REL * v_max or _rel_exceeds(v, v_max, BOUND_REL):
            report.fail("ugv.node_bounds", f"node {k}", f"speed {v:.6g} m/s outside [0, v_max = {v_max:g}] (19a)")
        if _rel_exceeds(abs(a), a_max, BOUND_REL):
            report.fail("ugv.node_bounds", f"node {k}", f"|a| = {abs(a):.6g} m/s^2 > a_max = {a_max:g} (19b)")
        if _rel_exceeds(abs(delta), d_max, BOUND_REL):
            report.fail(
                "ugv.node_bounds", f"node {k}",
                f"|delta| = {abs(delta):.6g} rad ({math.degrees(abs(delta)):.4g} deg) > steer_max = {d_max:.6g} rad "
                f"({math.degrees(d_max):.4g} deg) (19b)",
            )

    # Obstacles at the nodes (6), (24).
    for o, ob in enumerate(scenario.obstacles):
        levels = ob.level(X[:, :2])
        depth = penetration_depth(ob, X[:, :2])
        report.count("ugv.node_obstacles", N + 1)
        for k in np.flatnonzero(levels < 1.0 - NODE_OBSTACLE_REL):
            report.fail(
                "ugv.node_obstacles", f"obstacle {o}",
                f"node {k} at ({X[k, 0]:.1f}, {X[k, 1]:.1f}) is {depth[k]:.3g} m inside (level {levels[k]:.6g} < 1)",
            )
    if traj is None:
        return None

    # Each interval from its start node reaches the next node (18), (23).
    for k in range(N):
        report.count("ugv.dynamics")
        if k in traj.failed:
            report.fail("ugv.dynamics", f"node {k + 1}", f"(18) could not be integrated over interval {k}-{k + 1} "
                        f"from node {k}: {traj.failed[k]}")
            continue
        msg = _state_mismatch(traj.end_of_interval(k), X[k + 1])
        if msg:
            report.fail(
                "ugv.dynamics", f"node {k + 1}",
                f"integrating (18) over interval {k}-{k + 1} from node {k} misses node {k + 1}: {msg}",
            )

    # Between the nodes: obstacles with 1 m slack, speed with 0.05 m/s slack.
    for k in range(N):
        if k in traj.failed:
            continue
        times, states = traj.interval_samples(k, samples)
        for o, ob in enumerate(scenario.obstacles):
            report.count("ugv.path_obstacles")
            depth = penetration_depth(ob, states[:, :2])
            i = int(np.argmax(depth))  # the first NaN, if any
            if _exceeds(depth[i], OBSTACLE_SLACK):
                report.fail(
                    "ugv.path_obstacles", f"obstacle {o}",
                    f"between nodes {k}-{k + 1}, the path goes {depth[i]:.3g} m inside (slack {OBSTACLE_SLACK:g} m), "
                    f"deepest at t = {times[i]:.2f} s, ({states[i, 0]:.1f}, {states[i, 1]:.1f})",
                )
        report.count("ugv.path_speed")
        v = states[:, 3]
        hi, lo = int(np.argmax(v)), int(np.argmin(v))  # the first NaN, if any: reported as a speed excess
        if _exceeds(v[hi], v_max + PATH_SPEED_SLACK):
            report.fail(
                "ugv.path_speed", f"nodes {k}-{k + 1}",
                f"speed reaches {v[hi]:.4g} m/s at t = {times[hi]:.2f} s > v_max = {v_max:g} "
                f"(slack {PATH_SPEED_SLACK:g} m/s)",
            )
        if v[lo] < -PATH_SPEED_SLACK:
            report.fail(
                "ugv.path_speed", f"nodes {k}-{k + 1}",
                f"speed falls to {v[lo]:.4g} m/s at t = {times[lo]:.2f} s < 0 (slack {PATH_SPEED_SLACK:g} m/s)",
            )
    return traj


def _state_mismatch(x: np.ndarray, ref: np.ndarray) -> str:
    """'' when ``x`` matches ``ref`` within the UGV's tolerances, else the numbers."""
    dp = float(np.hypot(*(x[:2] - ref[:2])))
    dth = abs(float(_wrap(x[2] - ref[2])))
    dv = abs(float(x[3] - ref[3]))
    parts = []
    if _exceeds(dp, UGV_POSITION_TOL):
        parts.append(f"position off by {dp:.3g} m (> {UGV_POSITION_TOL:g} m)")
    if _exceeds(dth, UGV_HEADING_TOL):
        parts.append(f"heading off by {dth:.3g} rad (> {UGV_HEADING_TOL:g} rad)")
    if _exceeds(dv, UGV_SPEED_TOL):
        parts.append(f"speed off by {dv:.3g} m/s (> {UGV_SPEED_TOL:g} m/s)")
    return ", ".join(parts)


def _target_name(scenario: Scenario, j: int) -> str:
    for c in scenario.clusters:
        if j in c.target_ids:
            return f"target {j} (cluster {c.index})"
    return f"target {j}"


def _target_position(scenario: Scenario, j: int) -> np.ndarray | None:
    for c in scenario.clusters:
        if j in c.target_ids:
            return c.targets[c.target_ids.index(j)]
    return None


def _check_windows(
    windows: list[_Window],
    ugv: _UgvPlan | None,
    traj: UgvTrajectory | None,
    rs: _ReachableSet | None,
    scenario: Scenario,
    samples: int,
    report: CheckReport,
) -> dict[int, _Window]:
    """(20), (25). Returns the usable windows by cluster index."""
    item = "windows.structure"
    usable: dict[int, _Window] = {}
    report.count(item)
    if len(windows) != len(scenario.clusters):
        report.fail(item, "windows", f"{len(windows)} windows for {len(scenario.clusters)} clusters (one per cluster)")
    N = ugv.t.size - 1 if ugv is not None else None
    last_k2 = -1
    for i, w in enumerate(windows):
        where = f"cluster {w.cluster}"
        report.count(item, 4)
        if not 0 <= w.cluster < len(scenario.clusters):
            report.fail(item, f"windows[{i}]",
                        f"cluster = {w.cluster}: the scenario has clusters 0..{len(scenario.clusters) - 1}")
            continue
        if w.cluster in usable:
            report.fail(item, where, f"windows[{i}] repeats the window of cluster {w.cluster}")
            continue
        if w.cluster != i:
            report.fail(item, where,
                        f"windows[{i}] is cluster {w.cluster}: windows must list the clusters in visiting order")
        c = scenario.clusters[w.cluster]
        if tuple(w.targets) != tuple(c.target_ids):
            report.fail(item, where, f"targets {list(w.targets)}, but the cluster's targets are {list(c.target_ids)}")
            continue
        if not (0 <= w.k1 < w.k2 and (N is None or w.k2 <= N)):
            report.fail(item, where, f"k1 = {w.k1}, k2 = {w.k2}: must satisfy 0 <= k1 < k2 <= N = {N}")
            continue
        report.count(item, 3)
        if w.k2 - w.k1 + 1 < scenario.window_nodes:
            report.fail(item, where, f"{w.k2 - w.k1 + 1} nodes k1..k2 = {w.k1}..{w.k2}, fewer than "
                        f"planner.window_nodes = {scenario.window_nodes}")
        if c.window is not None and tuple(c.window) != (w.k1, w.k2):
            report.fail(item, where, f"(k1, k2) = ({w.k1}, {w.k2}), but the scenario fixes window = {list(c.window)}")
        if w.k1 <= last_k2:
            report.fail(item, where, f"k1 = {w.k1} <= k2 = {last_k2} of the previous window: windows overlap")
        last_k2 = max(last_k2, w.k2)
        if ugv is not None:
            report.count(item, 2)
            for name, value, k in (("t1", w.t1, w.k1), ("t2", w.t2, w.k2)):
                if abs(value - ugv.t[k]) > TIME_TOL:
                    report.fail(item, where, f"{name} = {value:.6f} s, but ugv.t[{k}] = {ugv.t[k]:.6f} s")
        usable[w.cluster] = w

        # (20): duration and budgets.
        report.count("windows.duration")
        duration = w.t2 - w.t1
        if duration < scenario.T_min - T_MIN_TOL:
            report.fail("windows.duration", where, f"t2 - t1 = {duration:.6g} s < T_min = {scenario.T_min:g} s (20)")
        for j, g in zip(w.targets, w.gamma, strict=True):
            report.count("windows.gamma")
            if _rel_exceeds(g, scenario.uav.gamma_max, BOUND_REL):
                report.fail("windows.gamma", _target_name(scenario, j),
                            f"gamma {g:.6g} > gamma_max {scenario.uav.gamma_max:g} (20)")

        if ugv is None or rs is None:
            continue
        Pe, Pc = rs.P_e[:2, :2], rs.P_c[:2, :2]
        for j, g in zip(w.targets, w.gamma, strict=True):
            p_m = c.targets[c.target_ids.index(j)]
            name = _target_name(scenario, j)
            # At the nodes k1..k2 (25).
            for k in range(w.k1, w.k2 + 1):
                d = ugv.X[k, :2] - p_m
                ve, vc = float(d @ Pe @ d), float(d @ Pc @ d)
                report.count("windows.nodes", 2)
                if _rel_exceeds(ve, g, NODE_SET_REL):
                    report.fail("windows.nodes", name, f"at node {k}, (p - p_m)' Pe_pp (p - p_m) = {ve:.6g} > gamma "
                                f"{g:.6g} (25)")
                if _rel_exceeds(vc, 1.0, NODE_SET_REL):
                    report.fail("windows.nodes", name, f"at node {k}, (p - p_m)' Pc_pp (p - p_m) = {vc:.6g} > 1 (25)")
            # Densely on [t1, t2] (20).
            if traj is None:
                continue
            for k in range(w.k1, w.k2):
                if k in traj.failed:
                    continue
                times, states = traj.interval_samples(k, samples)
                d = states[:, :2] - p_m
                ve = np.einsum("ni,ij,nj->n", d, Pe, d)
                vc = np.einsum("ni,ij,nj->n", d, Pc, d)
                report.count("windows.path", 2)
                ie, ic = int(np.argmax(ve)), int(np.argmax(vc))
                if _rel_exceeds(float(ve[ie]), g, PATH_SET_REL):
                    report.fail("windows.path", name, f"between nodes {k}-{k + 1}, at t = {times[ie]:.2f} s, "
                                f"(p - p_m)' Pe_pp (p - p_m) = {ve[ie]:.6g} > gamma {g:.6g} (slack "
                                f"{PATH_SET_REL:g} relative) (20)")
                if _rel_exceeds(float(vc[ic]), 1.0, PATH_SET_REL):
                    report.fail("windows.path", name, f"between nodes {k}-{k + 1}, at t = {times[ic]:.2f} s, "
                                f"(p - p_m)' Pc_pp (p - p_m) = {vc[ic]:.6g} > 1 (slack {PATH_SET_REL:g} relative) (20)")
    return usable


@dataclass(frozen=True)
class _SortieContext:
    """What the sortie checks read besides the sorties: the scenario, the report they write, the targets of
    unreadable sorties (already a ``format`` violation, not "no sortie"), and the plan's other parts as this
    checker read them (None: malformed): the UGV nodes and their integration, the usable windows by
    cluster, the reachable set and whether its ``P_c`` is positive definite."""

    scenario: Scenario
    report: CheckReport
    unreadable: set[int]
    ugv: _UgvPlan | None
    traj: UgvTrajectory | None
    windows: dict[int, _Window] | None
    rs: _ReachableSet | None
    rs_usable: bool


def _check_sorties(sorties: list[_Sortie], ctx: _SortieContext) -> None:
    """Problem 1's timing and UAV conditions, (3)-(5), (27)-(29)."""
    scenario, report, unreadable, ugv, windows = ctx.scenario, ctx.report, ctx.unreadable, ctx.ugv, ctx.windows
    uav = scenario.uav
    all_targets = [j for c in scenario.clusters for j in c.target_ids]
    cluster_of = {j: c.index for c in scenario.clusters for j in c.target_ids}

    # Coverage.
    by_target: dict[int, list[int]] = {}
    for s in sorties:
        by_target.setdefault(s.target, []).append(s.index)
    for j in all_targets:
        report.count("sorties.coverage")
        n = len(by_target.get(j, []))
        if n == 0 and j not in unreadable:
            report.fail("sorties.coverage", _target_name(scenario, j), "no sortie serves it")
        elif n > 1:
            listed = ", ".join(f"sorties[{i}]" for i in by_target[j])
            report.fail("sorties.coverage", _target_name(scenario, j), f"{n} sorties serve it ({listed}), one expected")
    valid = []
    for s in sorties:
        report.count("sorties.coverage", 2)
        if s.target not in cluster_of:
            report.fail("sorties.coverage", f"sorties[{s.index}]", f"target {s.target} is not a target of the scenario")
            continue
        if s.cluster != cluster_of[s.target]:
            report.fail("sorties.coverage", _target_name(scenario, s.target),
                        f"sorties[{s.index}] says cluster {s.cluster}")
        if not 0 <= s.uav < scenario.uav_count:
            report.fail("sorties.coverage", _target_name(scenario, s.target),
                        f"UAV {s.uav} does not exist (uav.count = {scenario.uav_count})")
        valid.append(s)

    T_f = float(ugv.t[-1]) if ugv is not None else None
    # Overlap per UAV.
    for i in sorted({s.uav for s in valid}):
        mine = sorted((s for s in valid if s.uav == i), key=lambda s: s.t_l)
        report.count("sorties.overlap")  # one check per UAV: its [t_l, t_r] are pairwise disjoint
        for a, b in itertools.pairwise(mine):
            if b.t_l < a.t_r - TIME_TOL:
                report.fail(
                    "sorties.overlap", f"UAV {i}",
                    f"the sorties to targets {a.target} and {b.target} overlap: [t_l, t_r] = "
                    f"[{a.t_l:.2f}, {a.t_r:.2f}] and [{b.t_l:.2f}, {b.t_r:.2f}] s",
                )

    for s in valid:
        name = _target_name(scenario, s.target)
        p_m = _target_position(scenario, s.target)
        gamma = None
        window = windows.get(cluster_of[s.target]) if windows is not None else None  # the target's own cluster
        if window is not None and s.target in window.targets:
            gamma = window.gamma[window.targets.index(s.target)]
        ok_times = _check_sortie_timing(s, name, window, T_f, scenario, report)
        _check_leg_ends(s, name, p_m, ok_times, ctx)
        for leg_name, leg in (("launch", s.launch), ("recovery", s.recovery)):
            _check_leg_flight(leg, f"{name} {leg_name}", scenario, report)
        # Budgets.
        if gamma is None:
            report.skip(["sorties.energy"], "a sortie's target has no usable window (no gamma)")
            continue
        report.count("sorties.energy", 2)
        if _rel_exceeds(s.recovery.energy, gamma, BOUND_REL):
            report.fail("sorties.energy", name, f"recovery energy {s.recovery.energy:.6g} > gamma {gamma:.6g}")
        budget = uav.energy_max - gamma - uav.monitor_reserve
        if _rel_exceeds(s.launch.energy, budget, BOUND_REL):
            report.fail(
                "sorties.energy", name,
                f"launch energy {s.launch.energy:.6g} > energy_max - gamma - monitor_reserve = {uav.energy_max:g} - "
                f"{gamma:.6g} - {uav.monitor_reserve:g} = {budget:.6g}",
            )


def _check_sortie_timing(
    s: _Sortie, name: str, window: _Window | None, T_f: float | None, scenario: Scenario, report: CheckReport
) -> bool:
    """Problem 1's timing 1) and ``t1 <= t_r <= t2``; returns whether t_l and t_r lie in [T0, T_f]."""
    item = "sorties.timing"
    inside = True
    report.count(item, 3)
    for a_name, a, b_name, b in (("t_l", s.t_l, "t_b", s.t_b), ("t_b", s.t_b, "t_e", s.t_e),
                                 ("t_e", s.t_e, "t_r", s.t_r)):
        if a > b + TIME_TOL:
            report.fail(item, name, f"{a_name} = {a:.6f} s > {b_name} = {b:.6f} s")
    report.count(item)
    if s.t_l < scenario.T0 - TIME_TOL:
        report.fail(item, name, f"t_l = {s.t_l:.6f} s before T0 = {scenario.T0:g} s")
        inside = False
    if T_f is not None:
        report.count(item)
        if s.t_r > T_f + TIME_TOL:
            report.fail(item, name, f"t_r = {s.t_r:.6f} s after T_f = {T_f:.6f} s")
            inside = False
        if s.t_l > T_f + TIME_TOL or s.t_r < scenario.T0 - TIME_TOL:
            inside = False
    for leg_name, leg, start_name, start, end_name, end in (
        ("launch", s.launch, "t_l", s.t_l, "t_b", s.t_b),
        ("recovery", s.recovery, "t_e", s.t_e, "t_r", s.t_r),
    ):
        report.count(item, 3)
        if abs(leg.t[0] - start) > TIME_TOL:
            report.fail(item, name,
                        f"the {leg_name} leg starts at {leg.t[0]:.6f} s, not at {start_name} = {start:.6f} s")
        if abs(leg.t[-1] - end) > TIME_TOL:
            report.fail(item, name, f"the {leg_name} leg ends at {leg.t[-1]:.6f} s, not at {end_name} = {end:.6f} s")
        steps = np.diff(leg.t)
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0))
            report.fail(item, name, f"the {leg_name} leg's times do not increase at points {i}-{i + 1}: "
                        f"{leg.t[i]:.6f} s then {leg.t[i + 1]:.6f} s")
    if window is not None:
        report.count(item)
        if not window.t1 - TIME_TOL <= s.t_r <= window.t2 + TIME_TOL:
            report.fail(item, name, f"t_r = {s.t_r:.6f} s outside the window [t1, t2] = [{window.t1:.6f}, "
                        f"{window.t2:.6f}] s of cluster {window.cluster}")
    return inside


def _offsets(dp: float, p_tol: float, dv: float, v_tol: float) -> str:
    """'' when both offsets are within their tolerances, else the failing ones with their numbers."""
    parts = []
    if _exceeds(dp, p_tol):
        parts.append(f"position off by {dp:.3g} m (> {p_tol:g} m)")
    if _exceeds(dv, v_tol):
        parts.append(f"velocity off by {dv:.3g} m/s (> {v_tol:g} m/s)")
    return ", ".join(parts)


def _check_leg_ends(s: _Sortie, name: str, p_m: np.ndarray, times_ok: bool, ctx: _SortieContext) -> None:
    """Launch (29c), (29d); recovery (27c)/(28d) and (28e)."""
    traj, rs, report = ctx.traj, ctx.rs, ctx.report
    for item, leg_name, x in (("sorties.launch", "launch ends", s.launch.X[-1]),
                              ("sorties.recovery", "recovery starts", s.recovery.X[0])):
        report.count(item)
        dp, dv = float(np.linalg.norm(x[:2] - p_m)), float(np.linalg.norm(x[2:]))
        off = _offsets(dp, UAV_POSITION_TOL, dv, UAV_VELOCITY_TOL)
        if off:
            report.fail(item, name, f"the {leg_name} at ({x[0]:.2f}, {x[1]:.2f}) with speed {dv:.3g} m/s, not at "
                        f"rest on the target ({p_m[0]:.2f}, {p_m[1]:.2f}): {off}")
    if traj is None or not times_ok:
        report.skip(["sorties.launch", "sorties.recovery"], "the UGV state at t_l or t_r is unknown")
        return
    # Launch start: the UGV's position and velocity at t_l.
    report.count("sorties.launch")
    g = traj.state(s.t_l)
    vg = g[3] * np.array([math.cos(g[2]), math.sin(g[2])])
    x0 = s.launch.X[0]
    dp, dv = float(np.linalg.norm(x0[:2] - g[:2])), float(np.linalg.norm(x0[2:] - vg))
    off = _offsets(dp, UGV_POSITION_TOL, dv, UGV_SPEED_TOL)
    if off:
        report.fail(
            "sorties.launch", name,
            f"the launch starts at ({x0[0]:.2f}, {x0[1]:.2f}) with velocity ({x0[2]:.3f}, {x0[3]:.3f}), but the UGV at "
            f"t_l = {s.t_l:.2f} s is at ({g[0]:.2f}, {g[1]:.2f}) with velocity ({vg[0]:.3f}, {vg[1]:.3f}): {off}",
        )
    # Recovery end: V_c(x_a - (p_g(t_r), 0)) <= epsilon, with 1 m slack in position.
    if rs is None:
        report.skip(["sorties.recovery"], "reachable_set is malformed (no P_c)")
        return
    report.count("sorties.recovery")
    g = traj.state(s.t_r)
    dx = s.recovery.X[-1] - np.concatenate([g[:2], [0.0, 0.0]])
    P_c = (rs.P_c + rs.P_c.T) / 2
    vc_exact = float(dx @ P_c @ dx)
    vc = least_vc_in_disk(P_c, dx, RENDEZVOUS_SLACK) if ctx.rs_usable else vc_exact
    eps = ctx.scenario.uav.epsilon
    if _rel_exceeds(vc, eps, BOUND_REL):
        report.fail(
            "sorties.recovery", name,
            f"the recovery misses the UGV: V_c(x_a - (p_g(t_r), 0)) = {vc_exact:.4g} ({vc:.4g} at best within "
            f"{RENDEZVOUS_SLACK:g} m of p_g) > epsilon = {eps:g}; at t_r = {s.t_r:.2f} s the UAV is at "
            f"({s.recovery.X[-1, 0]:.2f}, {s.recovery.X[-1, 1]:.2f}), the UGV at ({g[0]:.2f}, {g[1]:.2f})",
        )


def _check_leg_flight(leg: _Leg, where: str, scenario: Scenario, report: CheckReport) -> None:
    """(3) reproduces the states; (4) at every point; (5) integrates to the declared energy."""
    uav = scenario.uav
    if np.any(np.diff(leg.t) <= 0):
        report.skip(["sorties.dynamics", "sorties.energy"], "a leg's times do not increase")
    else:
        X, E = fly_leg(leg.t, leg.X[0], leg.U, uav.c1, uav.c2)
        report.count("sorties.dynamics", 2)
        ep = np.linalg.norm(X[:, :2] - leg.X[:, :2], axis=1)
        ev = np.linalg.norm(X[:, 2:] - leg.X[:, 2:], axis=1)
        missed = ~((ep <= UAV_POSITION_TOL) & (ev <= UAV_VELOCITY_TOL))  # a NaN (failed integration) misses
        if missed.any():
            i = int(np.argmax(missed))
            dp, dv = _interval_defects(leg.t, leg.X, leg.U)
            failed = "" if np.isfinite(ep[i] + ev[i]) else " ((3) could not be integrated that far)"
            report.fail(
                "sorties.dynamics", where,
                f"flying the held inputs from the first point misses point {i} (t = {leg.t[i]:.2f} s) by "
                f"{ep[i]:.3g} m and {ev[i]:.3g} m/s{failed} (tolerance {UAV_POSITION_TOL:g} m, "
                f"{UAV_VELOCITY_TOL:g} m/s); "
                f"worst {ep.max():.3g} m, {ev.max():.3g} m/s over the leg; interval by interval (each from its own "
                f"point) the largest defect is {dp.max():.3g} m, {dv.max():.3g} m/s",
            )
        report.count("sorties.energy")
        spent = float(E[-1])
        tol = float(np.maximum(ENERGY_REL * np.maximum(abs(spent), abs(leg.energy)), ENERGY_ABS))  # keeps a NaN
        if _exceeds(abs(leg.energy - spent), tol):
            report.fail("sorties.energy", where,
                        f"declared energy {leg.energy:.6g}, but the rate (5) integrates to {spent:.6g} along the "
                        f"flight (tolerance {tol:.3g})")
    report.count("sorties.envelope", 2)
    speed = np.linalg.norm(leg.X[:, 2:], axis=1)
    accel = np.linalg.norm(leg.U, axis=1)
    i = int(np.argmax(speed))
    if _rel_exceeds(float(speed[i]), uav.v_max, BOUND_REL):
        report.fail("sorties.envelope", where,
                    f"|v| = {speed[i]:.9g} m/s > v_max = {uav.v_max:g}{_excess(speed[i], uav.v_max)} at point {i} "
                    f"(t = {leg.t[i]:.2f} s) (4)")
    i = int(np.argmax(accel))
    if _rel_exceeds(float(accel[i]), uav.a_max, BOUND_REL):
        report.fail("sorties.envelope", where,
                    f"|a| = {accel[i]:.9g} m/s^2 > a_max = {uav.a_max:g}{_excess(accel[i], uav.a_max)} at point {i} "
                    f"(t = {leg.t[i]:.2f} s) (4)")


def _check_guarantee(
    windows: dict[int, _Window], ugv: _UgvPlan, rs: _ReachableSet, scenario: Scenario, report: CheckReport
) -> None:
    """From every window node, the linear law (27) toward that node meets (4),
    the budget gamma and ``V_c <= epsilon`` after ``T_rec`` (17)."""
    uav = scenario.uav
    K = rs.K
    A_cl = A_UAV + B_UAV @ K
    P_c = (rs.P_c + rs.P_c.T) / 2
    T_rec = -math.log(uav.epsilon) / uav.alpha
    tau = np.linspace(0.0, T_rec, GUARANTEE_SAMPLES)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        dx = y[:4]
        u = K @ dx
        return np.concatenate([A_cl @ dx, [uav.c2 * (dx[2] ** 2 + dx[3] ** 2) + uav.c1 * (u @ u)]])

    lim = 1.0 + GUARANTEE_REL
    for w in windows.values():
        c = scenario.clusters[w.cluster]
        for j, gamma in zip(w.targets, w.gamma, strict=True):
            p_m = c.targets[c.target_ids.index(j)]
            name = _target_name(scenario, j)
            for k in range(w.k1, w.k2 + 1):
                report.count("guarantee", 4)
                dx0 = np.concatenate([p_m - ugv.X[k, :2], [0.0, 0.0, 0.0]])
                sol = solve_ivp(rhs, (0.0, T_rec), dx0, method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)
                Y = sol.sol(tau).T
                if not sol.success or not np.all(np.isfinite(Y)):
                    report.fail("guarantee", f"{name}, node {k}",
                                f"the linear law (27) could not be flown ({sol.message})")
                    continue
                vc = float(Y[-1, :4] @ P_c @ Y[-1, :4])
                speed = np.linalg.norm(Y[:, 2:4], axis=1).max()
                accel = np.linalg.norm(Y[:, :4] @ K.T, axis=1).max()
                energy = float(Y[-1, 4])
                where = f"{name}, node {k}"
                law = f"the linear law (27) from the target to node {k}"
                if vc > uav.epsilon * lim:
                    report.fail("guarantee", where, f"{law} ends with V_c = {vc:.4g} > epsilon = {uav.epsilon:g} "
                                f"after T_rec = {T_rec:.1f} s (17)")
                if speed > uav.v_max * lim:
                    report.fail("guarantee", where, f"{law} reaches |v| = {speed:.5g} > v_max = {uav.v_max:g} (4)")
                if accel > uav.a_max * lim:
                    report.fail("guarantee", where, f"{law} reaches |u| = {accel:.5g} > a_max = {uav.a_max:g} (4)")
                if energy > gamma * lim + 1e-12:
                    report.fail("guarantee", where, f"{law} spends {energy:.6g} > gamma {gamma:.6g} (13)")


# --------------------------------------------------------------------------------------------------- entry points


def check_plan(scenario: Scenario, plan: Any, *, samples_per_interval: int = 200) -> CheckReport:
    """Check ``plan`` (a parsed ``plan.json``) against ``scenario``: every item of
    the spec's list (see the module docstring). Never raises on a malformed
    plan: each malformed section is one ``format`` violation naming the key,
    and the checks that need it are listed in ``report.skipped``.

    ``samples_per_interval``: instants per UGV interval of the dense checks
    between nodes (obstacles, speed, rendezvous sets), besides the
    integrator's own steps.
    """
    if isinstance(samples_per_interval, bool) or not isinstance(samples_per_interval, int) or samples_per_interval < 1:
        raise ValueError(f"samples_per_interval must be an integer >= 1, got {samples_per_interval!r}")
    report = CheckReport(scenario=scenario.name)
    if not isinstance(plan, dict):
        report.fail("format", "plan", f"must be a JSON object, got {type(plan).__name__}")
        report.skip([i for i in ITEMS if i != "format"], "the plan is not an object")
        return report
    _check_header(plan, scenario, report)

    def read(reader: Callable[[dict], Any], section: str) -> Any:
        try:
            return reader(plan)
        except _MalformedError as err:
            report.fail("format", err.key, err.message)
            report.lacks(section, f"needs {err.key}, which is malformed")
            return None

    rs: _ReachableSet | None = read(_read_reachable_set, RS)
    ugv: _UgvPlan | None = read(_read_ugv, UGV)
    windows: list[_Window] | None = read(_read_windows, WINDOWS)
    sorties: list[_Sortie] | None = None
    unreadable: set[int] = set()  # targets of malformed sorties: already a format violation, not "no sortie"
    raw = plan.get("sorties")
    if "sorties" not in plan:
        report.fail("format", "sorties", "required key is missing")
    elif not isinstance(raw, list):
        report.fail("format", "sorties", f"must be a list, got {type(raw).__name__}")
    else:
        sorties = []
        for i, s in enumerate(raw):
            try:
                sorties.append(_read_sortie(s, i))
            except _MalformedError as err:
                report.fail("format", err.key, err.message)
                report.skip(["sorties.coverage"], f"needs {err.key}, which is malformed")
                if isinstance(s, dict) and isinstance(s.get("target"), int):
                    unreadable.add(s["target"])
    if sorties is None:
        report.lacks(SORTIES, "needs sorties, which is malformed")

    rs_usable = False
    if rs is not None:
        rs_usable, hurwitz = _check_reachable_set(rs, scenario, report)
        if not rs_usable:
            report.lacks(PC_DEFINITE, "P_c is not positive definite")
        elif not hurwitz:
            report.lacks(HURWITZ, "A + B K is not Hurwitz: the linear law (27) diverges")

    traj = None
    if ugv is not None:
        report.count("format")
        T_f = plan.get("T_f")
        if isinstance(T_f, bool) or not isinstance(T_f, (int, float)) or abs(T_f - ugv.t[-1]) > TIME_TOL:
            report.fail("format", "T_f", f"= {T_f!r}: must equal ugv.t[N] = {ugv.t[-1]:.6f}")
        traj = _check_ugv(ugv, scenario, samples_per_interval, report)

    usable_windows = None
    if windows is not None:
        usable_windows = _check_windows(windows, ugv, traj, rs, scenario, samples_per_interval, report)
    if sorties is not None:
        _check_sorties(sorties, _SortieContext(scenario, report, unreadable, ugv, traj, usable_windows, rs,
                                               rs_usable))
    if report.ready("guarantee"):
        _check_guarantee(usable_windows, ugv, rs, scenario, report)
    return report


def main_check(scenario_path: str | Path, plan_path: str | Path) -> int:
    """``ptr-mission check``: print the report; exit status 0 when every check
    holds, 1 on violations, 2 when the scenario or plan cannot be read or the
    plan does not follow the format (one message on stderr)."""
    try:
        scenario, plan = read_inputs(scenario_path, plan_path)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    report = check_plan(scenario, plan)
    print(format_report(report))
    bad = report.malformed
    if bad:
        more = f" (and {len(bad) - 1} more format problems)" if len(bad) > 1 else ""
        print(f"error: {plan_path}: {bad[0].where}: {bad[0].message}{more}", file=sys.stderr)
        return 2
    return 0 if report.ok else 1
