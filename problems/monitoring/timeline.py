"""The mission in time: where the UGV and every UAV are, and what each UAV is doing, at any instant.

    timeline = Timeline(scenario, plan)          # plan: a parsed plan.json (ptr-mission-plan/1)
    timeline.ugv_state(2900.0)                   # [px, py, theta, v] of the integrated (18)
    timeline.phase(0, 2900.0)                    # ("monitoring", the sortie of UAV 0 flown then)
    timeline.uav_position(0, 2900.0)             # [px, py]

Everything comes from the plan's numbers, integrated as the figures draw them
(:mod:`problems.monitoring.figures`): the UGV is the kinematic bicycle (18)
integrated over each interval from its start node with the first-order-hold
inputs (SciPy, dense output), and each UAV leg is the double integrator (3)
under first-order hold, evaluated exactly from the start point of its step.

A UAV's phases follow Algorithm 1 (steps 7-13) and the plan's instants of each
of its sorties, in the order of their ``t_l``:

- ``on_ugv``: carried by the UGV, before its first launch, between a
  recovery ``t_r`` and the next launch ``t_l``, and after its last recovery;
  its position is the UGV's.
- ``launch`` on ``[t_l, t_b)``: the launch leg (29), from the UGV to its target.
- ``monitoring`` on ``[t_b, t_e)``: on station at the target ``p_m``, at rest
  (the launch ends and the recovery starts at ``(p_m, 0)``).
- ``recovery`` on ``[t_e, t_r]``: the recovery leg (27)/(28) back to the UGV.
  It ends with ``V_c <= epsilon`` (17), a few metres from the UGV (sqrt(epsilon)
  times the radius of ``V_c <= 1``); from ``t_r`` on the UAV counts as recovered
  and is drawn on the UGV.

The energy of a sortie (:meth:`Timeline.energy_curve`) is the flight energy (5),
``c2 |v|^2 + c1 |a|^2`` integrated along the legs; at rest on station it adds
nothing (Remark 2). The monitoring draw itself is not part of the plan (the
plan only keeps ``gamma_e`` for the return and ``monitor_reserve`` for it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from problems.monitoring.figures import UgvPath, integrate_ugv, target_gammas, uav_leg_states
from problems.monitoring.plan_reader import TargetSortie, Window, read_sorties, read_windows
from problems.monitoring.scenario import Scenario

#: The phases of a UAV, in the order of a sortie.
PHASES = ("on_ugv", "launch", "monitoring", "recovery")


@dataclass(frozen=True)
class SortieTimes(TargetSortie):
    """One sortie of the plan, as read (:class:`~problems.monitoring.plan_reader.TargetSortie`: who flies
    it, where to, its instants (20), (27)-(29), its legs, its target's ``p_m`` and ``gamma_e``), in time."""

    @property
    def monitoring(self) -> float:
        """Planned monitoring time ``t_e - t_b`` [s]."""
        return self.t_e - self.t_b

    def phase(self, time: float) -> str | None:
        """The phase at ``time`` within ``[t_l, t_r]``, else None."""
        if time < self.t_l or time > self.t_r:
            return None
        if time < self.t_b:
            return "launch"
        if time < self.t_e:
            return "monitoring"
        return "recovery"


class Timeline:
    """The plan as it plays out over ``[T0, T_f]`` (module docstring).

    ``ugv``: the UGV's integration (:func:`~problems.monitoring.figures.integrate_ugv`),
    made here with samples at most ``max_dt`` seconds apart when not given.
    """

    def __init__(self, scenario: Scenario, plan: Mapping[str, Any], ugv: UgvPath | None = None,
                 max_dt: float = 0.5) -> None:
        self.scenario = scenario
        self.plan = plan
        self.ugv = ugv if ugv is not None else integrate_ugv(plan, scenario.ugv_wheelbase, max_dt=max_dt)
        self.T0 = float(self.ugv.t_nodes[0])
        self.T_f = float(self.ugv.t_nodes[-1])
        self.uav_count = int(scenario.uav_count)
        gammas = target_gammas(scenario, plan)
        self.windows: tuple[Window, ...] = read_windows(plan) if plan.get("windows") is not None else ()
        self.sorties: list[SortieTimes] = []
        for s in read_sorties(plan) if plan.get("sorties") else ():
            j = s.target
            self.sorties.append(SortieTimes.of(s, scenario.targets[j], gammas.get(j, scenario.uav.gamma_max)))
        self._by_uav = {i: sorted((s for s in self.sorties if s.uav == i), key=lambda s: s.t_l)
                        for i in range(self.uav_count)}

    def sorties_of(self, uav: int) -> list[SortieTimes]:
        """The sorties of ``uav``, by launch time."""
        return list(self._by_uav.get(uav, ()))

    def phase(self, uav: int, time: float) -> tuple[str, SortieTimes | None]:
        """``(phase, sortie)`` of ``uav`` at ``time``: the sortie flown then, or, on the UGV, the next one
        (None after the last)."""
        for s in self._by_uav.get(uav, ()):
            if time < s.t_l:
                return "on_ugv", s
            p = s.phase(time)
            if p is not None:
                return p, s
        return "on_ugv", None

    def ugv_state(self, time: float) -> np.ndarray:
        """``[px, py, theta, v]`` of the integrated (18) at ``time`` (clipped to ``[T0, T_f]``)."""
        return np.asarray(self.ugv.state_at(time), float)

    def uav_state(self, uav: int, time: float) -> np.ndarray:
        """``[px, py, vx, vy]`` of ``uav`` at ``time``: on its leg, on station at rest, or carried by the UGV."""
        phase, s = self.phase(uav, time)
        if phase == "launch":
            return uav_leg_states(s.launch, [time])[0][0]
        if phase == "recovery":
            return uav_leg_states(s.recovery, [time])[0][0]
        if phase == "monitoring":
            return np.array([*s.p_m, 0.0, 0.0])
        x = self.ugv_state(time)
        return np.array([x[0], x[1], x[3] * np.cos(x[2]), x[3] * np.sin(x[2])])

    def uav_position(self, uav: int, time: float) -> np.ndarray:
        """``[px, py]`` of ``uav`` at ``time``."""
        return self.uav_state(uav, time)[:2]

    def energy_curve(self, sortie: SortieTimes, substeps: int = 24) -> tuple[np.ndarray, np.ndarray]:
        """``(t, E)``: the flight energy (5) spent since ``t_l`` along the sortie, launch, station, recovery.

        The rate ``c2 |v|^2 + c1 |a|^2`` of the exact legs, integrated by the
        trapezoidal rule on ``substeps`` points per step of each leg; flat on
        ``[t_b, t_e]`` (at rest, Remark 2).
        """
        c1, c2 = float(self.scenario.uav.c1), float(self.scenario.uav.c2)
        ts, es, spent = [], [], 0.0
        for leg in (sortie.launch, sortie.recovery):
            t = leg.t
            frac = np.linspace(0.0, 1.0, substeps + 1)[:-1]
            grid = np.append((t[:-1, None] + np.diff(t)[:, None] * frac[None, :]).ravel(), t[-1])
            x, a = uav_leg_states(leg, grid)
            rate = c2 * np.sum(x[:, 2:] ** 2, axis=1) + c1 * np.sum(a**2, axis=1)
            cum = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(grid))])
            ts.append(grid)
            es.append(spent + cum)
            spent += float(cum[-1])
        return np.concatenate(ts), np.concatenate(es)


def phases_at(timeline: Timeline, time: float) -> list[str]:
    """The phase of every UAV at ``time`` (index = UAV)."""
    return [timeline.phase(i, time)[0] for i in range(timeline.uav_count)]

