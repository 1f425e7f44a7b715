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
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from problems.monitoring.uav import UavParameters

FORMAT = "ptr-mission-scenario/1"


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
            raise ValueError(f"must be {FORMAT!r}")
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

    @property
    def targets(self) -> np.ndarray:
        """All targets ``[N_m, 2]`` in their global order."""
        return np.vstack([c.targets for c in self.clusters])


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
    try:
        return _Scenario.model_validate(data)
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


def _build(model: _Scenario, source: str) -> Scenario:
    u = model.uav
    uav = UavParameters(
        v_max=u.v_max, a_max=u.a_max, c1=u.c1, c2=u.c2, alpha=u.alpha, epsilon=u.epsilon,
        gamma_max=u.gamma_max, energy_max=u.energy_max, monitor_reserve=u.monitor_reserve,
    )
    clusters, next_id = [], 0
    for i, c in enumerate(model.clusters):
        ids = tuple(range(next_id, next_id + len(c.targets)))
        next_id += len(c.targets)
        window = tuple(c.window) if c.window is not None else None
        clusters.append(Cluster(i, np.array(c.targets, float), ids, window))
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
