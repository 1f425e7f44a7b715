"""Scenario loading and validation, exactly as ``spec/scenario-format.md`` says.

    scenario = load_scenario("paper_case_study.toml")   # or raises ScenarioError

Two stages, both before any solve:

1. **Form** (pydantic, strict): every required key present, no unknown key,
   the right types, ranges and finiteness. The first problem found becomes one
   message naming the key path and the value, e.g.
   ``uav.epsilon = 1.5: must be in (0, 1)``.
2. **Physics**: a cluster with more targets than UAVs, a start or final state
   inside an obstacle, windows that overlap or do not fit in N (or are shorter
   than ``planner.window_nodes`` requires), targets of one cluster whose
   rendezvous sets R_K(p_m, gamma_max) have no common point (checked with the
   reachable set of the scenario's own UAV).

Two versions are read. ``ptr-mission-scenario/1`` gives ``[[clusters]]`` in
visiting order. ``ptr-mission-scenario/2`` gives either that or a flat
``[[targets]]`` list (``position = [x, y]``, optional ``name``), from which the
planner forms the clusters and their order (:mod:`problems.monitoring.clustering`,
:mod:`problems.monitoring.ordering`); such a scenario loads with no clusters
(``Scenario.clusters == ()``, ``Scenario.clustering == "pending"``) and its
targets are checked one by one: no two at the same place, none inside an
obstacle, each with a rendezvous set R_K(p_m, gamma_max) not wholly covered
by the obstacles (else no UGV position could serve it), and enough intervals
for the fewest clusters the targets can form.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from problems.monitoring.uav import UavParameters

FORMAT = "ptr-mission-scenario/1"
FORMAT_V2 = "ptr-mission-scenario/2"
FORMATS = (FORMAT, FORMAT_V2)

#: Two targets closer than this [m] are the same place (a duplicate).
DUPLICATE_DISTANCE = 1e-6


class ScenarioError(ValueError):
    """A scenario was rejected; the message names the key (or target, cluster) and value."""


Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Point = Annotated[list[Finite], Field(min_length=2, max_length=2)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class _Ugv(_Strict):
    wheelbase: Positive
    v_max: Positive
    a_max: Positive
    steer_max_deg: Annotated[float, Field(gt=0, lt=90, allow_inf_nan=False)]
    start: Annotated[list[Finite], Field(min_length=4, max_length=4)]
    final: Annotated[list[Finite], Field(min_length=4, max_length=4)]


class _Uav(_Strict):
    count: Annotated[int, Field(ge=1)]
    v_max: Positive
    a_max: Positive
    c1: Positive
    c2: Positive
    alpha: Positive
    epsilon: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]
    gamma_max: Positive
    energy_max: Positive
    monitor_reserve: NonNegative


class _Planner(_Strict):
    intervals: Annotated[int, Field(ge=2)]
    window_nodes: Annotated[int, Field(ge=2)]
    T_min: Positive
    w_time: NonNegative
    w_input: NonNegative
    w_gamma: NonNegative


class _Weights(_Strict):
    w_time: NonNegative
    w_energy: NonNegative


class _Obstacle(_Strict):
    center: Point
    semi_axes: Annotated[list[Positive], Field(min_length=2, max_length=2)]
    angle_deg: Finite


class _Cluster(_Strict):
    targets: Annotated[list[Point], Field(min_length=1)]
    window: Annotated[list[int], Field(min_length=2, max_length=2)] | None = None


class _Target(_Strict):
    position: Point
    name: str | None = None


class _Scenario(_Strict):
    format: str
    name: str
    T0: Finite
    ugv: _Ugv
    uav: _Uav
    planner: _Planner
    recovery: _Weights
    launch: _Weights
    obstacles: list[_Obstacle] = Field(default_factory=list)
    clusters: Annotated[list[_Cluster], Field(min_length=1)]

    @field_validator("format")
    @classmethod
    def _format(cls, value: str) -> str:
        if value != FORMAT:
            raise ValueError(f"must be {FORMAT!r} (or {FORMAT_V2!r})")
        return value


class _ScenarioV2(_Scenario):
    """Version 2: ``clusters`` as in version 1, or ``targets`` instead (exactly one)."""

    clusters: Annotated[list[_Cluster], Field(min_length=1)] | None = None
    targets: Annotated[list[_Target], Field(min_length=1)] | None = None

    @field_validator("format")
    @classmethod
    def _format(cls, value: str) -> str:
        if value != FORMAT_V2:
            raise ValueError(f"must be {FORMAT_V2!r}")
        return value


@dataclass(frozen=True)
class Obstacle:
    """Ellipse ``norm(diag(1/a, 1/b) R(-angle) (p - center)) <= 1`` (6)."""

    center: np.ndarray
    semi_axes: np.ndarray
    angle: float

    def level(self, p: np.ndarray) -> np.ndarray:
        """``norm(...)^2`` at ``p[..., 2]``: < 1 inside."""
        c, s = math.cos(self.angle), math.sin(self.angle)
        d = np.asarray(p, float) - self.center
        local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
        return np.sum((local / self.semi_axes) ** 2, axis=-1)


@dataclass(frozen=True)
class Cluster:
    """Targets ``[n, 2]`` (global indices ``target_ids``) visited in one window."""

    index: int
    targets: np.ndarray
    target_ids: tuple[int, ...]
    window: tuple[int, int] | None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (SI units, angles in radians)."""

    name: str
    T0: float
    ugv_wheelbase: float
    ugv_v_max: float
    ugv_a_max: float
    ugv_steer_max: float
    ugv_start: np.ndarray
    ugv_final: np.ndarray
    uav_count: int
    uav: UavParameters
    N: int
    window_nodes: int
    T_min: float
    w_time: float
    w_input: float
    w_gamma: float
    recovery_weights: tuple[float, float]
    launch_weights: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    clusters: tuple[Cluster, ...]
    source: str = ""
    #: Every target ``[N_m, 2]`` by its number (the order written); ``None``: from the clusters.
    target_positions: np.ndarray | None = None
    #: Per target, its optional ``name`` (version 2's ``[[targets]]``), else ``None``.
    target_names: tuple[str | None, ...] = ()
    #: ``"given"`` (the scenario's clusters), ``"pending"`` (a ``[[targets]]``
    #: list, no clusters yet) or ``"computed"`` (formed by the planner,
    #: :func:`problems.monitoring.clustering.with_clusters`).
    clustering: str = "given"
    #: The format version read (1 or 2).
    version: int = 1

    @property
    def targets(self) -> np.ndarray:
        """All targets ``[N_m, 2]`` in their global order (their numbers)."""
        if self.target_positions is not None:
            return self.target_positions
        ids = np.concatenate([c.target_ids for c in self.clusters])
        return np.vstack([c.targets for c in self.clusters])[np.argsort(ids)]

    def target_label(self, j: int) -> str:
        """``target 3`` or ``target 3 'hill'``: how messages name target ``j``."""
        name = self.target_names[j] if j < len(self.target_names) else None
        return f"target {j}" + (f" {name!r}" if name else "")


def _location(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _lookup(data: Any, loc: tuple[Any, ...]) -> Any:
    for part in loc:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return None
    return data


def _form(data: dict[str, Any]) -> _Scenario:
    model = _ScenarioV2 if isinstance(data, dict) and data.get("format") == FORMAT_V2 else _Scenario
    if model is _Scenario and isinstance(data, dict) and data.get("format") == FORMAT and "targets" in data:
        raise ScenarioError(f"targets: unknown key in format {FORMAT!r} (a [[targets]] list needs "
                            f"format = {FORMAT_V2!r})")
    if model is _ScenarioV2 and isinstance(data.get("targets"), list):
        for j, t in enumerate(data["targets"]):
            if isinstance(t, dict) and "window" in t:
                raise ScenarioError(
                    f"targets[{j}].window: windows cannot be given with targets (the planner forms the clusters "
                    "and places their windows; give [[clusters]] to fix windows)"
                )
    try:
        form = model.model_validate(data)
    except ValidationError as err:
        first = err.errors(include_url=False)[0]
        loc = tuple(first["loc"])
        key = _location(loc) or "<scenario>"
        if first["type"] == "missing":
            raise ScenarioError(f"{key}: required key is missing") from None
        if first["type"] == "extra_forbidden":
            raise ScenarioError(f"{key}: unknown key (a typo?)") from None
        value = first.get("input", _lookup(data, loc))
        message = first["msg"].removeprefix("Value error, ")
        raise ScenarioError(f"{key} = {value!r}: {message}") from None
    if isinstance(form, _ScenarioV2) and (form.clusters is None) == (form.targets is None):
        both = "both" if form.clusters is not None else "neither"
        raise ScenarioError(f"clusters, targets: give exactly one of them ({both} given)")
    return form


def _build(model: _Scenario, source: str) -> Scenario:
    u = model.uav
    uav = UavParameters(
        v_max=u.v_max, a_max=u.a_max, c1=u.c1, c2=u.c2, alpha=u.alpha, epsilon=u.epsilon,
        gamma_max=u.gamma_max, energy_max=u.energy_max, monitor_reserve=u.monitor_reserve,
    )
    clusters, next_id = [], 0
    for i, c in enumerate(model.clusters or ()):
        ids = tuple(range(next_id, next_id + len(c.targets)))
        next_id += len(c.targets)
        window = tuple(c.window) if c.window is not None else None
        clusters.append(Cluster(i, np.array(c.targets, float), ids, window))
    listed = getattr(model, "targets", None)
    if listed is not None:
        positions = np.array([t.position for t in listed], float).reshape(-1, 2)
        names = tuple(t.name for t in listed)
    else:
        positions = np.vstack([c.targets for c in clusters])
        names = (None,) * len(positions)
    g = model.ugv
    return Scenario(
        name=model.name, T0=model.T0, ugv_wheelbase=g.wheelbase, ugv_v_max=g.v_max, ugv_a_max=g.a_max,
        ugv_steer_max=math.radians(g.steer_max_deg), ugv_start=np.array(g.start, float),
        ugv_final=np.array(g.final, float), uav_count=u.count, uav=uav, N=model.planner.intervals,
        window_nodes=model.planner.window_nodes, T_min=model.planner.T_min, w_time=model.planner.w_time,
        w_input=model.planner.w_input, w_gamma=model.planner.w_gamma,
        recovery_weights=(model.recovery.w_time, model.recovery.w_energy),
        launch_weights=(model.launch.w_time, model.launch.w_energy),
        obstacles=tuple(
            Obstacle(np.array(o.center, float), np.array(o.semi_axes, float), math.radians(o.angle_deg))
            for o in model.obstacles
        ),
        clusters=tuple(clusters),
        source=source,
        target_positions=positions,
        target_names=names,
        clustering="pending" if listed is not None else "given",
        version=2 if isinstance(model, _ScenarioV2) else 1,
    )


def _physics(s: Scenario) -> None:
    if not s.uav.energy_max > 2 * s.uav.gamma_max:
        raise ScenarioError(
            f"uav.energy_max = {s.uav.energy_max}: must exceed 2 * uav.gamma_max = {2 * s.uav.gamma_max}"
        )
    for c in s.clusters:
        if len(c.target_ids) > s.uav_count:
            raise ScenarioError(
                f"clusters[{c.index}].targets: {len(c.target_ids)} targets but uav.count = {s.uav_count} "
                "(one UAV per target of a cluster)"
            )
    for label, state in (("ugv.start", s.ugv_start), ("ugv.final", s.ugv_final)):
        if not 0 <= state[3] <= s.ugv_v_max:
            raise ScenarioError(f"{label} = {state.tolist()}: speed {state[3]} outside [0, ugv.v_max = {s.ugv_v_max}]")
        for i, ob in enumerate(s.obstacles):
            if ob.level(state[:2]) <= 1.0:
                raise ScenarioError(f"{label} = {state[:2].tolist()}: inside obstacles[{i}]")
    if s.clustering == "pending":
        _targets_servable(s)
        return
    windows = [(c.index, c.window) for c in s.clusters if c.window is not None]
    if windows and len(windows) != len(s.clusters):
        missing = next(c.index for c in s.clusters if c.window is None)
        raise ScenarioError(f"clusters[{missing}].window: give a window for every cluster or for none")
    last = -1
    for i, (k1, k2) in windows:
        if not 0 <= k1 < k2 <= s.N:
            raise ScenarioError(f"clusters[{i}].window = [{k1}, {k2}]: must satisfy 0 <= k1 < k2 <= N = {s.N}")
        if k2 - k1 + 1 < s.window_nodes:
            raise ScenarioError(
                f"clusters[{i}].window = [{k1}, {k2}]: {k2 - k1 + 1} nodes, fewer than "
                f"planner.window_nodes = {s.window_nodes}"
            )
        if k1 <= last:
            raise ScenarioError(f"clusters[{i}].window = [{k1}, {k2}]: overlaps the previous cluster's window")
        last = k2
    if not windows and len(s.clusters) * s.window_nodes > s.N + 1:
        raise ScenarioError(
            f"planner.intervals = {s.N}: {len(s.clusters)} windows of planner.window_nodes = {s.window_nodes} "
            f"nodes do not fit in {s.N + 1} nodes"
        )
    _rendezvous_sets_meet(s)


def min_window_intervals(n_clusters: int, window_nodes: int) -> int:
    """The fewest intervals N that hold ``n_clusters`` windows of
    ``window_nodes`` nodes placed by the planner, with at least one interval
    on every leg (start to the first window, between windows, the last to
    the final state): ``n_clusters * window_nodes + 1``."""
    return n_clusters * window_nodes + 1


def _targets_servable(s: Scenario) -> None:
    """Version 2's ``[[targets]]``: no duplicates, none inside an obstacle (6),
    each one reachable by the UGV from its start (a target outside the
    obstacles has free points of its R_K(p_m, gamma_max) (15) around it, so
    this is what "no UGV position can serve it" comes to), and intervals for
    the fewest clusters ``ceil(N_m / uav.count)``."""
    P = s.targets
    named: dict[str, int] = {}
    for j, name in enumerate(s.target_names):
        if name is not None and name in named:
            raise ScenarioError(f"targets[{j}].name = {name!r}: duplicates the name of targets[{named[name]}]")
        if name is not None:
            named[name] = j
    for j in range(len(P)):
        d = np.linalg.norm(P[:j] - P[j], axis=1)
        if d.size and d.min() <= DUPLICATE_DISTANCE:
            i = int(np.argmin(d))
            raise ScenarioError(f"targets[{j}].position = {P[j].tolist()} ({s.target_label(j)}): duplicates "
                                f"{s.target_label(i)}")
        for o, ob in enumerate(s.obstacles):
            if ob.level(P[j]) <= 1.0:
                raise ScenarioError(f"targets[{j}].position = {P[j].tolist()} ({s.target_label(j)}): inside "
                                    f"obstacles[{o}]")
    for j in range(len(P)):
        if not reachable(s.obstacles, s.ugv_start[:2], P[j]):
            raise ScenarioError(
                f"targets[{j}].position = {P[j].tolist()} ({s.target_label(j)}): no UAV can serve it, the UGV "
                "cannot reach its rendezvous set R_K(p_m, gamma_max) from ugv.start (the obstacles wall it in)"
            )
    fewest = -(-len(P) // s.uav_count)
    need = min_window_intervals(fewest, s.window_nodes)
    if s.N < need:
        raise ScenarioError(
            f"planner.intervals = {s.N}: {len(P)} targets need at least {fewest} clusters of at most uav.count = "
            f"{s.uav_count}, whose windows of planner.window_nodes = {s.window_nodes} nodes need N >= {need}"
        )


def reachable(obstacles: tuple[Obstacle, ...], a: np.ndarray, b: np.ndarray) -> bool:
    """Whether a path outside every obstacle joins ``a`` to ``b`` (both
    outside them): the visibility graph of :func:`problems.monitoring.route.shortest_path`
    with no clearance finds one, every segment checked against every ellipse."""
    from problems.monitoring.route import _frame, segment_level, shortest_path

    path = shortest_path(obstacles, a, b, clearance=0.0)
    for ob in obstacles:
        A, c = _frame(ob, 0.0)
        if np.any(segment_level(A, c, path[:-1], path[1:]) < 1.0 - 1e-9):
            return False
    return True


def _rendezvous_sets_meet(s: Scenario) -> None:
    """Each cluster's R_K(p_m^j, gamma_max) must share a point (25)."""
    from problems.monitoring.reachable import ReachableSetError, recovery_law

    law = recovery_law(s.uav)
    for c in s.clusters:
        if len(c.target_ids) == 1:
            continue
        try:
            _, level = law.common_rendezvous_point(c.targets, s.uav.gamma_max)
        except ReachableSetError as err:
            raise ScenarioError(f"clusters[{c.index}].targets: could not check their rendezvous sets ({err})") from None
        if level > 1.0:
            ids = ", ".join(str(j) for j in c.target_ids)
            raise ScenarioError(
                f"clusters[{c.index}].targets (targets {ids}): their rendezvous sets R_K(p_m, gamma_max) have no "
                f"common point (the smallest common level is {level:.3g} > 1)"
            )


def parse_scenario(data: dict[str, Any], source: str = "") -> Scenario:
    """Validate a parsed TOML document (see :func:`load_scenario`)."""
    scenario = _build(_form(data), source)
    _physics(scenario)
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; ``ScenarioError`` names what is wrong."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from None
    return parse_scenario(data, str(path))


def with_clusters(scenario: Scenario, groups: Sequence[Sequence[int]], clustering: str = "computed") -> Scenario:
    """``scenario`` with the clusters ``groups`` (target numbers, in visiting
    order; no fixed windows): the scenario object a version-1 file with these
    clusters would give, the targets keeping their numbers. ``ScenarioError``
    names the cluster when ``groups`` is not a partition of the targets into
    clusters of at most ``uav.count``."""
    P = scenario.targets
    n = len(P)
    seen: dict[int, int] = {}
    clusters = []
    for c, group in enumerate(groups):
        ids = tuple(int(j) for j in group)
        if not ids:
            raise ScenarioError(f"cluster {c}: no targets")
        if len(ids) > scenario.uav_count:
            raise ScenarioError(f"cluster {c}: {len(ids)} targets but uav.count = {scenario.uav_count}")
        for j in ids:
            if not 0 <= j < n:
                raise ScenarioError(f"cluster {c}: target {j} does not exist (targets 0..{n - 1})")
            if j in seen:
                raise ScenarioError(f"cluster {c}: target {j} is already in cluster {seen[j]}")
            seen[j] = c
        clusters.append(Cluster(c, P[list(ids)].copy(), ids, None))
    missing = [j for j in range(n) if j not in seen]
    if missing:
        raise ScenarioError(f"targets {', '.join(map(str, missing))}: in no cluster")
    return dataclasses.replace(scenario, clusters=tuple(clusters), clustering=clustering)
