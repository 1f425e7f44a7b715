"""The disturbed UGV's run with online re-plans of the rest of its plan (issue 17, the UGV side).

    run = drive_replanned(scenario, schedule, flight, path, disturbance, rng, UgvReplanSettings(), replanner, run=0)
    run.records, run.sorties(), run.segments[i].actual

The UGV is the disturbed bicycle of :mod:`problems.monitoring.disturbance` (one run, its draws those of
:func:`~problems.monitoring.disturbance.drive` for the same generator), stepped one control period at a time
(:class:`~problems.monitoring.disturbance.Driver`). Every ``check_every`` seconds, while no UAV is out (a
sortie of the plan in force launched and not yet recovered: its window is not broken), it looks at its
lateness against the plan in force (``t`` less the time the plan passed 1 m beyond the UGV's projection on it).
A launch due before the next look from a UGV more than ``period_lateness`` seconds behind is *held* (the UAV
does not leave from where the plan does not have the UGV). While the UGV is stopped (slower than ``MOVING``)
nothing is re-planned: it does not know when it drives again. Moving, a re-plan
(:class:`~problems.monitoring.ugv_replan.UgvReplanner`) starts from its state when launches are held
(``launch``), when the period's decision time has come and it is more than ``period_lateness`` seconds behind
(``period``; on time, the plan is kept until the next one), or when it is more than ``lateness`` seconds behind
(``late``, not again within ``retry`` seconds). The launches held, or due while the re-plan is solved, leave on
the re-plan when it is adopted, and otherwise are re-planned on the plan in force (the same sortie solvers;
``held`` in the record), in both cases ``settle`` seconds after the adoption at the earliest (the controller's
transient onto the new plan). An adopted re-plan is followed from ``latency`` seconds after its start (the
solve's time, simulated: the UGV drives on along the old plan meanwhile; a re-plan must also be solved within
``deadline`` seconds of wall time), and its sorties replace those of the
clusters still to come. The UGV's motion does not depend on the UAVs, so the whole run of the UGV is driven
first and the sorties are then flown against it, each under the plan it was last planned in
(:meth:`UgvRun.sorties`): no re-plan happens while a sortie is under way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from problems.monitoring.bicycle import UgvFlight
from problems.monitoring.disturbance import (
    ARRIVAL_RADIUS,
    ActualUgv,
    Disturbance,
    Driver,
    PlannedPath,
    draw_runs,
    held_plan,
    lateness_along,
)
from problems.monitoring.plan_reader import TargetSortie
from problems.monitoring.scenario import Scenario
from problems.monitoring.ugv_replan import UgvReplanner, UgvReplanRecord, UgvReplanSettings, UgvSchedule

UGV_RTOL = UGV_ATOL = 1e-10  # the re-planned UGV's (18), as simulate's
MOVING = 0.5  # m/s: slower, the UGV is stopped (or nearly), and is not re-planned from


@dataclass
class Segment:
    """A span of the run under one UGV plan: the plan (``schedule``, its integration ``flight`` and the
    controller's ``path``), the control step of its start state (``step``; 0 for the plan file's) and the step
    the UGV began to follow it (``switch``); ``actual``: the run seen from ``step`` on, with its arc lengths along
    this path (set at the end of the run)."""

    schedule: UgvSchedule
    flight: UgvFlight
    path: PlannedPath
    step: int
    switch: int
    actual: ActualUgv | None = None


@dataclass
class UgvRun:
    """One run's UGV with its re-plans: the segments (the first is the plan file's), every re-plan attempt, and
    the outcomes of :class:`~problems.monitoring.disturbance.ActualUgv` (``lateness`` against the plan in force)."""

    segments: list[Segment]
    records: list[UgvReplanRecord]
    arrival: float | None
    lateness: float
    deviation: float
    stops: tuple[tuple[float, float], ...]
    owner: dict[int, int] = field(default_factory=dict)  # sortie index -> the segment of its last plan

    def sorties(self) -> list[tuple[TargetSortie, Segment]]:
        """Every sortie, in the plan's order, as last planned, with the segment it is flown in."""
        out = []
        for index in sorted(self.owner):
            seg = self.segments[self.owner[index]]
            out.append((next(s for s in seg.schedule.sorties if s.index == index), seg))
        return out


def _launching(schedule: UgvSchedule, t: float, within: float) -> bool:
    """A UAV launches within ``within`` seconds from ``t``."""
    return any(t <= s.t_l < t + within for s in schedule.sorties)


def drive_replanned(scenario: Scenario, schedule: UgvSchedule, flight: UgvFlight, path: PlannedPath,
                    d: Disturbance, rng: np.random.Generator, settings: UgvReplanSettings,
                    replanner: UgvReplanner, run: int = 0) -> UgvRun:
    """Drive one disturbed UGV along its plan with online re-plans (module docstring)."""
    biases, stop_lists, noises = draw_runs(path, d, [rng])
    drv = Driver(path, d, biases, stop_lists, noises)
    dt, T0, n_steps = path.dt, path.t0, drv.n_steps
    segments = [Segment(schedule, flight, path, 0, 0)]
    owner = {s.index: 0 for s in schedule.sorties}
    records: list[UgvReplanRecord] = []
    every = max(round(settings.check_every / dt), 1)
    delay = max(math.ceil(settings.latency / dt - 1e-9), 1)
    next_period = T0 + settings.period
    next_late = T0
    held: set[int] = set()  # sorties whose launch waits for a re-plan
    pending: Segment | None = None
    for k in range(n_steps):
        if pending is not None and k == pending.switch:
            if pending.path is not drv.path:
                drv.follow(pending.path, pending.step, now=k)
            segments.append(pending)
            for s in pending.schedule.sorties:
                owner[s.index] = len(segments) - 1
            pending = None
        drv.step(k)  # the projection of the state at instant k: arcs[k]
        t = T0 + dt * k
        if pending is not None or k % every or drv.arrived[0] >= 0:
            continue
        cur = segments[-1].schedule
        if not t < cur.T_f:
            continue
        reached = float(drv.path.time_reaching(np.array([drv.arcs[k, 0] + ARRIVAL_RADIUS]))[0])
        lateness = t - reached
        due = [s.index for s in cur.sorties if s.index not in held and t <= s.t_l < t + settings.check_every]
        if due and lateness > settings.period_lateness:
            held |= set(due)  # not launched from a UGV behind its plan: re-planned first
        if any(s.t_l <= t < s.t_r and s.index not in held for s in cur.sorties):
            continue  # a UAV is out: its window is not broken
        moving = drv.record[k, 0, 3] > MOVING
        if t >= next_period and lateness <= settings.period_lateness:  # on time: the plan is kept
            next_period = t + settings.period
        if not moving:
            continue  # stopped: a re-plan from here cannot know when it drives again
        if held:
            reason = "launch"
        elif t >= next_period:
            reason = "period"
        elif lateness > settings.lateness and t >= next_late:
            reason = "late"
        else:
            continue
        done = frozenset(s.cluster for s in cur.sorties if s.t_r <= t)
        if not set(cur.windows) - done:
            held.clear()
            continue
        free_at: dict[int, float] = {}
        for index, i in owner.items():
            s = next(x for x in segments[i].schedule.sorties if x.index == index)
            if s.t_r <= t:
                free_at[s.uav] = max(free_at.get(s.uav, -math.inf), s.t_r)
        t_adopt = T0 + dt * (k + delay)
        x = drv.record[k, 0].copy()
        t_launch = t_adopt + settings.settle
        attempt = replanner.solve(cur, t, x, t - max(lateness, 0.0), done, free_at, settings.deadline, t_launch)
        next_period = t + settings.period
        next_late = t + settings.retry
        if attempt.adopted:
            records.append(attempt.record(run, t, reason, lateness, cur))
            new = attempt.schedule
            fl = UgvFlight(new.t, new.X, new.U, scenario.ugv_wheelbase, rtol=UGV_RTOL, atol=UGV_ATOL)
            pending = Segment(new, fl, PlannedPath.of(fl, scenario, dt), k, k + delay)
        elif held or _launching(cur, t, t_launch - t):
            # The launches held for the re-plan leave from t_launch on the plan in force instead.
            kept = replanner.replan_sorties(cur, done, free_at, t_launch)
            records.append(attempt.record(run, t, reason, lateness, cur, held=kept is not None))
            if kept is not None:
                pending = Segment(kept, segments[-1].flight, segments[-1].path, segments[-1].step, k + delay)
        else:
            records.append(attempt.record(run, t, reason, lateness, cur))
        held.clear()
    drv.finish()
    arrived = int(drv.arrived[0])
    last = arrived if arrived >= 0 else n_steps
    lateness = 0.0
    for i, seg in enumerate(segments):
        hi = segments[i + 1].switch if i + 1 < len(segments) else last + 1
        hi = min(hi, last + 1)
        if hi <= seg.switch:
            continue
        arcs = drv.arcs[seg.switch:hi, 0]
        lateness = max(lateness, lateness_along(seg.path, T0 + dt * seg.switch, dt, arcs,
                                                beyond=None if i == 0 else float(arcs[0])))
    arrival = float(T0 + dt * arrived) if arrived >= 0 else None
    deviation = float(np.max(drv.devs[: last + 1, 0]))
    for seg in segments:
        st = seg.step
        seg.actual = ActualUgv(t0=T0 + dt * st, dt=dt, X=drv.record[st:, 0].copy(),
                               plan_p=held_plan(seg.path, n_steps + 1 - st), arrival=arrival, lateness=lateness,
                               deviation=deviation, stops=stop_lists[0], heading_bias=biases[0],
                               arc=drv.arcs[st:, 0].copy())
    return UgvRun(segments, records, arrival, lateness, deviation, stop_lists[0], owner)
