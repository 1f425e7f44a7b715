"""The planner side's typed reader of a plan file ``ptr-mission-plan/1`` (``shared/spec/plan-format.md``).

    plan = read_plan(json.load(open("plan.json")), scenario="paper-case-study")
    plan.ugv.t, plan.reachable_set.P_c, plan.windows[0].gamma, plan.sorties[0].launch.X

One reading of the file's parts for the simulation (:mod:`problems.monitoring.simulate`) and the
figures (:mod:`problems.monitoring.figures`): each part is a frozen dataclass of finite float arrays
of the format's shapes, and a part that is not so raises :class:`PlanReadError`, one message naming
the key at fault (``sorties[3].launch.x: must be 12 x 4, got 12 x 3``). The readers of the parts are
public too, for the figures, which draw a plan with parts missing.

The checker (:mod:`problems.monitoring.check`) keeps its own reader, by design: it is the independent
check of the planner's output and imports none of the planner's code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

FORMAT = "ptr-mission-plan/1"


class PlanReadError(ValueError):
    """A required key is missing or has the wrong type or shape: ``key`` names it, ``message`` says what."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key
        self.message = message


# --------------------------------------------------------------------------------------------------- parts


@dataclass(frozen=True)
class Leg:
    """A launch or recovery leg: times ``t[M]``, UAV states ``X[M, 4]`` (``[px, py, vx, vy]``), first-order-hold
    inputs ``U[M, 2]`` and the leg's flight energy (5)."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    energy: float


@dataclass(frozen=True)
class ReachableSet:
    """The recovery law (9) ``K[2, 4]``, ``V_c = dx' P_c dx`` (12), ``V_e = dx' P_e dx`` (14), ``T_rec`` (17)."""

    K: np.ndarray
    P_c: np.ndarray
    P_e: np.ndarray
    T_rec: float


@dataclass(frozen=True)
class UgvNodes:
    """The UGV plan (26): strictly increasing node times ``t[N+1]``, states ``X[N+1, 4]`` (``[px, py, theta,
    v]``) and first-order-hold inputs ``U[N+1, 2]`` (``[a, delta]``)."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray


@dataclass(frozen=True)
class Window:
    """One cluster's rendezvous window (20): nodes ``k1..k2``, times ``t1, t2``, and ``gamma_e`` per target."""

    cluster: int
    targets: tuple[int, ...]
    k1: int
    k2: int
    t1: float
    t2: float
    gamma: tuple[float, ...]


@dataclass(frozen=True)
class Sortie:
    """One sortie (``index``: its place in ``sorties``): the UAV, its target, the instants (20), (27)-(29)
    and the two legs."""

    index: int
    uav: int
    target: int
    cluster: int
    t_l: float
    t_b: float
    t_e: float
    t_r: float
    launch: Leg
    recovery: Leg

    @property
    def times(self) -> tuple[float, float, float, float]:
        """``(t_l, t_b, t_e, t_r)``."""
        return self.t_l, self.t_b, self.t_e, self.t_r


@dataclass(frozen=True)
class TargetSortie(Sortie):
    """A sortie with what the scenario and the windows say of its target: its position ``p_m`` and
    ``gamma_e``, the return budget (15)."""

    p_m: np.ndarray
    gamma: float

    @classmethod
    def of(cls, sortie: Sortie, p_m: np.ndarray, gamma: float) -> TargetSortie:
        return cls(**{f.name: getattr(sortie, f.name) for f in fields(Sortie)}, p_m=np.asarray(p_m, float),
                   gamma=float(gamma))


@dataclass(frozen=True)
class PlanFile:
    """A whole plan file, read."""

    scenario: str
    status: str
    T_f: float
    reachable_set: ReachableSet
    ugv: UgvNodes
    windows: tuple[Window, ...]
    sorties: tuple[Sortie, ...]

    def gammas(self) -> dict[int, float]:
        """``gamma_e`` of every target that a window lists."""
        return {j: g for w in self.windows for j, g in zip(w.targets, w.gamma, strict=True)}


# --------------------------------------------------------------------------------------------------- values


def _get(obj: Any, key: str, path: str) -> Any:
    if not isinstance(obj, dict):
        raise PlanReadError(path or "plan", f"must be an object, got {type(obj).__name__}")
    if key not in obj:
        raise PlanReadError(f"{path}.{key}" if path else key, "required key is missing")
    return obj[key]


def _array(value: Any, key: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """``value`` as a finite, non-empty float array of ``shape`` (None: any length)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlanReadError(key, "must be an array of numbers") from None
    if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape, strict=True)):
        want = " x ".join("M" if n is None else str(n) for n in shape)
        got = " x ".join(str(m) for m in arr.shape) or "a scalar"
        raise PlanReadError(key, f"must be {want}, got {got}")
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise PlanReadError(key, "must hold finite numbers (and not be empty)")
    return arr


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PlanReadError(key, f"must be a finite number, got {value!r}")
    return float(value)


def _integer(value: Any, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise PlanReadError(key, f"must be an integer, got {value!r}")
    return value


def _list(value: Any, key: str) -> list:
    if not isinstance(value, list):
        raise PlanReadError(key, "must be a list")
    return value


# --------------------------------------------------------------------------------------------------- readers


def read_leg_motion(leg: Any, path: str, min_times: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t[M], X[M, 4], U[M, 2])`` of the leg object ``leg`` (``path`` names it in messages), at least
    ``min_times`` strictly increasing times; its energy is not read (what a drawing needs)."""
    t = _array(_get(leg, "t", path), f"{path}.t", (None,))
    if t.size < min_times or np.any(np.diff(t) <= 0):
        raise PlanReadError(f"{path}.t", f"must hold at least {min_times} strictly increasing times")
    return t, _array(_get(leg, "x", path), f"{path}.x", (t.size, 4)), _array(_get(leg, "u", path), f"{path}.u",
                                                                                (t.size, 2))


def read_leg(leg: Any, path: str) -> Leg:
    """The leg object ``leg`` (``path`` names it in messages): at least 2 strictly increasing times."""
    return Leg(*read_leg_motion(leg, path), energy=_number(_get(leg, "energy", path), f"{path}.energy"))


def read_reachable_set(plan: Any) -> ReachableSet:
    """``plan["reachable_set"]``."""
    rs = _get(plan, "reachable_set", "")
    return ReachableSet(
        K=_array(_get(rs, "K", "reachable_set"), "reachable_set.K", (2, 4)),
        P_c=_array(_get(rs, "P_c", "reachable_set"), "reachable_set.P_c", (4, 4)),
        P_e=_array(_get(rs, "P_e", "reachable_set"), "reachable_set.P_e", (4, 4)),
        T_rec=_number(_get(rs, "T_rec", "reachable_set"), "reachable_set.T_rec"),
    )


def read_ugv(plan: Any) -> UgvNodes:
    """``plan["ugv"]``: at least 2 strictly increasing node times."""
    ugv = _get(plan, "ugv", "")
    t = _array(_get(ugv, "t", "ugv"), "ugv.t", (None,))
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise PlanReadError("ugv.t", "must hold at least 2 strictly increasing node times")
    return UgvNodes(t, _array(_get(ugv, "x", "ugv"), "ugv.x", (t.size, 4)),
                    _array(_get(ugv, "u", "ugv"), "ugv.u", (t.size, 2)))


def read_windows(plan: Any) -> tuple[Window, ...]:
    """``plan["windows"]``."""
    out = []
    for i, w in enumerate(_list(_get(plan, "windows", ""), "windows")):
        path = f"windows[{i}]"
        targets, gammas = _get(w, "targets", path), _get(w, "gamma", path)
        if not isinstance(targets, list) or not isinstance(gammas, list) or len(targets) != len(gammas):
            raise PlanReadError(path, "targets and gamma must be lists of the same length")
        out.append(Window(
            cluster=_integer(_get(w, "cluster", path), f"{path}.cluster"),
            targets=tuple(_integer(j, f"{path}.targets[{m}]") for m, j in enumerate(targets)),
            k1=_integer(_get(w, "k1", path), f"{path}.k1"),
            k2=_integer(_get(w, "k2", path), f"{path}.k2"),
            t1=_number(_get(w, "t1", path), f"{path}.t1"),
            t2=_number(_get(w, "t2", path), f"{path}.t2"),
            gamma=tuple(_number(g, f"{path}.gamma[{m}]") for m, g in enumerate(gammas)),
        ))
    return tuple(out)


def read_sortie(s: Any, index: int) -> Sortie:
    """``plan["sorties"][index]``, given as ``s``."""
    path = f"sorties[{index}]"
    return Sortie(
        index=index,
        uav=_integer(_get(s, "uav", path), f"{path}.uav"),
        target=_integer(_get(s, "target", path), f"{path}.target"),
        cluster=_integer(_get(s, "cluster", path), f"{path}.cluster"),
        t_l=_number(_get(s, "t_l", path), f"{path}.t_l"),
        t_b=_number(_get(s, "t_b", path), f"{path}.t_b"),
        t_e=_number(_get(s, "t_e", path), f"{path}.t_e"),
        t_r=_number(_get(s, "t_r", path), f"{path}.t_r"),
        launch=read_leg(_get(s, "launch", path), f"{path}.launch"),
        recovery=read_leg(_get(s, "recovery", path), f"{path}.recovery"),
    )


def read_sorties(plan: Any) -> tuple[Sortie, ...]:
    """``plan["sorties"]``."""
    return tuple(read_sortie(s, i) for i, s in enumerate(_list(_get(plan, "sorties", ""), "sorties")))


def read_plan(plan: Any, scenario: str | None = None) -> PlanFile:
    """Every part of ``plan`` (a parsed ``plan.json``), in the file's order; ``scenario``: the name the
    plan must carry (None: any). Raises :class:`PlanReadError` naming the first unusable key."""
    if not isinstance(plan, dict):
        raise PlanReadError("plan", f"must be a JSON object, got {type(plan).__name__}")
    if plan.get("format") != FORMAT:
        raise PlanReadError(f"format = {plan.get('format')!r}", f"must be {FORMAT!r}")
    name = plan.get("scenario")
    if scenario is not None and name != scenario:
        raise PlanReadError(f"scenario = {name!r}", f"the scenario given is {scenario!r}")
    if not isinstance(name, str):
        raise PlanReadError("scenario", f"must be a string, got {name!r}")
    status = _get(plan, "status", "")
    if not isinstance(status, str):
        raise PlanReadError("status", f"must be a string, got {status!r}")
    return PlanFile(
        scenario=name,
        status=status,
        T_f=_number(_get(plan, "T_f", ""), "T_f"),
        reachable_set=read_reachable_set(plan),
        ugv=read_ugv(plan),
        windows=read_windows(plan),
        sorties=read_sorties(plan),
    )
