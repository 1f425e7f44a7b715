"""Execution of a plan under an unknown monitoring energy draw: Algorithm 1, steps 5-14.

    report = simulate_plan(load_scenario("s.toml"), json.load(open("plan.json")), runs=50, seed=0)
    print(format_simulation(report)); report.ok

Every run executes the whole plan file (``ptr-mission-plan/1``) once:

* **UGV (step 5).** The kinematic bicycle (18) integrated over each interval
  from its start node with the first-order-hold inputs
  (:class:`~problems.monitoring.bicycle.UgvFlight`, i.e. a UGV whose tracking
  keeps it on its nodes). Its position at an instant is the left limit, where
  the integration of the interval ending there has taken it.
  With a :class:`~problems.monitoring.disturbance.Disturbance` (``simulate_plan(...,
  disturbance=...)``, default None: the above) the UGV is instead a disturbed bicycle driven
  along the plan by a path-following controller, one draw per run; the launch starts from
  its actual state, the returns track it (:meth:`_Flyer.track_leg` with the UGV's offset, :meth:`_Flyer.law_to`)
  and the rendezvous is checked against its actual position at ``t_r`` (docs/mission.md,
  "UGV disturbances in simulate").
* **Launch (step 8).** The UAV starts on the UGV (its position and velocity
  ``v (cos theta, sin theta)`` at ``t_l``) and *tracks* the planned launch leg:
  ``u = sat(u_ref + k_p (p_ref - p) + k_d (v_ref - v))``, with ``k_p = w^2``,
  ``k_d = 2 w`` (critical damping, ``w = Execution.tracking_bandwidth``) and
  the command saturated at ``a_max`` (the actuator's limit, (4)). The reference
  is the plan's leg itself: first-order-hold ``u_ref``, and ``p_ref, v_ref``
  propagated exactly from each time point of the leg.
* **Monitoring (steps 9-11).** From ``t_b`` the UAV keeps station at ``p_m``
  with the same PD law (its flight energy by (5) is counted; at rest it is
  zero, Remark 2), and the sensing, processing and transmission draw energy at
  a rate that the plan does not know (:class:`MonitoringModel`). It leaves at
  the first instant its spent energy reaches ``E_max - gamma_e^(j)`` (step 9;
  ``gamma_e^(j)`` of its target, from the plan's windows) or at the planned
  ``t_e``, whichever is first.
* **Return (step 12).** Leaving at ``t_e``: it tracks the planned recovery leg
  (optimized (28), or the held linear law (27)) to ``t_r``. Leaving early at
  ``t_d < t_e`` (:class:`EarlyReturn`, default ``LINEAR_LAW``): the linear law
  (27), ``u = K (x_a - (p_g(t_r), 0))`` toward the *fixed* rendezvous point
  ``p_g(t_r)``, the UGV's position at the planned rendezvous time ``t_r = t_2``
  (the end of the window). This is the paper's guarantee (Sec. III, (15)-(17)):
  from ``(p_m, 0)`` with ``(p_g(t_r), 0)`` in ``R_K(p_m, gamma)`` the law keeps
  the envelope (4), reaches ``V_c <= epsilon`` within ``T_rec`` (17) and spends
  at most ``V_e(dx_0) <= gamma`` however long it flies (the integral (13) of a
  non-negative rate), so leaving at ``E_max - gamma`` ends the sortie with at
  most ``E_max``; flown for ``t_r - t_d >= T_rec`` it has converged by ``t_r``
  and hovers at the rendezvous point until the UGV is there. An optimized
  recovery departs at ``t~_e > t_r - T_rec`` (28), so a departure in ``(t_r -
  T_rec, t~_e)`` leaves the law too little time: then the UAV stops monitoring,
  keeps station at the target until ``t_e`` and flies the planned leg (the
  paper's first option, Sec. V-A; it spends at most ``gamma`` by ``t_r``, (28f)).
  ``EarlyReturn.HOVER`` always does that; ``EarlyReturn.PLANNED_LEG`` flies the
  planned leg at once, started at ``t_d`` (the dynamics are time-invariant and
  its end point is fixed), and holds the UAV at the rendezvous point with the
  law (27) until ``t_r``. That last policy is *not* covered by the budget: (28f)
  bounds the energy by ``t_r`` of a leg that ends with ``V_c = epsilon``, still
  moving, and coming to rest from there costs up to ``V_e(dx) <= epsilon
  lambda_max(P_c^-1 P_e)`` more (about 1.35 J with the case-study law), which
  the simulation reports as an ``energy`` failure when it exceeds ``ENERGY_TOL``.

All flights are integrated with SciPy's ``solve_ivp`` (DOP853, ``rtol = atol
= 1e-9``) with the spent energy (5), ``c2 |v|^2 + c1 |a|^2``, as a fifth state,
restarting at every time point of a leg (where its input has a kink). The
monitoring draw adds to the energy but not to the motion, so it is summed in
closed form on top of the integrated flight energy, and the departure instant
is found by root-finding on their (monotone) sum. For the same reason the
launch, the station keeping and the return from ``t_e`` are flown once per
sortie and shared by every run; only the early returns are flown per run.

Checks, per run and per sortie (:class:`Failure` items; a number that is not finite fails its check):

``launch``
    At ``t_b`` the UAV is on its target at rest: 0.5 m and 0.05 m/s (the plan
    format's UAV tolerances).
``recovery``
    ``V_c(x_a(t_r) - (p, 0)) <= epsilon`` (1e-6 relative) for some ``p`` within
    1 m of the UGV's position ``p_g(t_r)`` (the plan format's 1 m slack).
``energy``
    The sortie's total energy (launch flight + station keeping + monitoring
    draw + return flight) ``<= E_max + ENERGY_TOL`` (1 J, the plan's own energy
    precision as the checker allows it).
``envelope``
    ``|v| <= v_max`` and ``|a| <= a_max`` (1e-6 relative) densely along the
    whole flight, ``Execution.samples_per_interval`` instants per leg interval
    and one per second on the law's and the station-keeping flights.

:func:`main_simulate` is the command-line entry (exit 0, 1 or 2).
"""

from __future__ import annotations

import enum
import functools
import itertools
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from problems.monitoring.bicycle import UgvFlight
from problems.monitoring.disturbance import ActualUgv, Disturbance, PlannedPath, drive
from problems.monitoring.inputs import InputError, read_inputs
from problems.monitoring.outputs import write_figure
from problems.monitoring.plan_reader import Leg, PlanReadError, TargetSortie, UgvNodes, read_plan
from problems.monitoring.replan import Replanner, ReplanRecord, ReplanSettings
from problems.monitoring.scenario import Scenario
from problems.monitoring.ugv_forecast import forecast
from problems.monitoring.ugv_replan import UgvReplanRecord, UgvReplanSettings

RTOL = ATOL = 1e-9  # solve_ivp (DOP853), the UAV flights
UGV_RTOL = UGV_ATOL = 1e-10  # the UGV's (18) (DOP853)
RENDEZVOUS_SLACK = 1.0  # m, the position slack of V_c(x_a - (p_g(t_r), 0)) <= epsilon
BOUND_REL = 1e-6  # V_c <= epsilon, |v| <= v_max, |a| <= a_max
ARRIVAL_POSITION_TOL = 0.5  # m, the UAV on its target at t_b
ARRIVAL_VELOCITY_TOL = 0.05  # m/s
ENERGY_TOL = 1.0  # J over E_max allowed (the checker's ENERGY_ABS: the plan's own energy precision)
TIME_TOL = 1e-6  # s
AIM_PERIOD = 10.0  # s, how often a returning UAV's linear law updates its aim at the disturbed UGV
DRIVE_BATCH = 25  # disturbed UGV runs driven together (vectorized)
FIGURE = "simulation_energy.png"
DPI = 120

ITEMS = ("launch", "recovery", "energy", "envelope")


class SimulationInputError(ValueError):
    """The plan cannot be read or executed; the message names the key or sortie."""


# --------------------------------------------------------------------------------------------------- settings


@dataclass(frozen=True, kw_only=True)
class MonitoringModel:
    """The unknown monitoring energy draw (Sec. II: sensing, processing and
    transmission, "hard to predict"; the plan does not rely on it).

    Per run and per sortie a power level ``P = f * P_ref`` is drawn with ``f ~
    Uniform[low, high]``; over the monitoring it fluctuates piecewise constant,
    ``P_k = P * max(0, 1 + noise * xi_k)``, ``xi_k ~ N(0, 1)``, on consecutive
    spans of ``period`` seconds from ``t_b``.

    With ``relative`` (the default) ``P_ref`` is the sortie's *break-even*
    power, the plan's energy margin spread over its planned monitoring,
    ``P_ref = (E_max - gamma_e^(j) - E_launch) / (t_e - t_b)`` (``E_launch`` the
    plan's declared launch energy; 0 when no monitoring is planned): ``f > 1``
    exhausts the margin before ``t_e`` and sends the UAV back early, ``f < 1``
    lets it stay to ``t_e``, and ``f`` above ``(t_e - t_b) / (t_r - T_rec - t_b)``
    leaves early enough for the linear law (27). The margins differ a lot from
    sortie to sortie, so one absolute range would make some sorties always return
    early and others never; ``[0.5, 2]`` gives, on every sortie, runs that stay
    to ``t_e`` (about a third) and runs that leave early, some early enough for
    the law.
    With ``relative = False``, ``low`` and ``high`` are powers in watts.
    """

    low: float = 0.5
    high: float = 2.0
    relative: bool = True
    noise: float = 0.2
    period: float = 30.0

    def __post_init__(self) -> None:
        for name in ("low", "high", "noise"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"MonitoringModel.{name} must be a finite number >= 0, got {value!r}")
        if self.high < self.low:
            raise ValueError(f"MonitoringModel.high = {self.high!r} must be >= low = {self.low!r}")
        if not (isinstance(self.period, (int, float)) and math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"MonitoringModel.period must be a finite number > 0, got {self.period!r}")

    def describe(self) -> str:
        """One line for the table's header."""
        unit = " x break-even power" if self.relative else " W"
        return (f"monitoring power ~ U[{self.low:g}, {self.high:g}]{unit}, x max(0, 1 + {self.noise:g} N(0,1)) "
                f"per {self.period:g} s")


class EarlyReturn(enum.Enum):
    """What a UAV does when its energy reaches ``E_max - gamma`` before ``t_e`` (Sec. V-A lists the options)."""

    LINEAR_LAW = "fly the linear law (27) to p_g(t_r) at once if T_rec is left before t_r, else as HOVER"
    PLANNED_LEG = "fly the planned recovery leg at once, then hold at p_g(t_r) with the law (27)"
    HOVER = "stop monitoring, keep station until t_e, then fly the planned recovery leg"


class ReturnMode(enum.Enum):
    """How one sortie returned (its value is the table's wording)."""

    PLANNED_LEG = "planned leg at t_e"
    LINEAR_LAW = "linear law (27), early"
    PLANNED_LEG_EARLY = "planned leg, early"
    HOVER = "hover, planned leg at t_e"
    REPLANNED = "re-solved recovery (28)"
    REPLANNED_LAW = "linear law (27), re-plan fallback"


@dataclass(frozen=True, kw_only=True)
class Execution:
    """How the vehicles execute the plan.

    Attributes:
        early_return: the policy of an early return (:class:`EarlyReturn`).
        tracking_bandwidth: ``w`` [rad/s] of the PD tracking of the planned legs
            and of the station keeping at the target (``k_p = w^2``, ``k_d = 2 w``).
        samples_per_interval: instants per leg interval at which the envelope is checked.
    """

    early_return: EarlyReturn = EarlyReturn.LINEAR_LAW
    tracking_bandwidth: float = 0.5
    samples_per_interval: int = 20

    def __post_init__(self) -> None:
        if not isinstance(self.early_return, EarlyReturn):
            raise ValueError(f"Execution.early_return must be an EarlyReturn, got {self.early_return!r}")
        w = self.tracking_bandwidth
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
            raise ValueError(f"Execution.tracking_bandwidth must be a finite number > 0, got {w!r}")
        n = self.samples_per_interval
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"Execution.samples_per_interval must be an integer >= 1, got {n!r}")


# --------------------------------------------------------------------------------------------------- report


@dataclass(frozen=True)
class Failure:
    """One failed check of one sortie in one run: ``item`` (one of :data:`ITEMS`) and the numbers."""

    run: int
    target: int
    uav: int
    item: str
    message: str

    def __str__(self) -> str:
        return f"[{self.item}] run {self.run}, target {self.target} (UAV {self.uav}): {self.message}"


@dataclass(frozen=True)
class SortieOutcome:
    """One sortie of one run.

    Times in absolute seconds, energies in J. ``monitoring = t_depart - t_b``;
    ``energy_station`` is the flight energy (5) of the station keeping while
    monitoring, ``energy_monitoring`` the unknown draw; ``V_c`` the rendezvous
    level at ``t_r`` (the least within 1 m of ``p_g(t_r)``); ``arrival`` the
    first sampled instant with ``V_c <= epsilon`` toward the rendezvous point
    (None if never); ``arrival_miss`` the position [m] and velocity [m/s] off
    ``(p_m, 0)`` at ``t_b``; ``trace`` the energy ``(t, E)`` over the sortie
    (kept for one run, for the figure).
    """

    run: int
    sortie: int
    uav: int
    target: int
    gamma: float
    power: float
    t_l: float
    t_b: float
    t_e: float
    t_depart: float
    t_r: float
    mode: ReturnMode
    energy_launch: float
    energy_station: float
    energy_monitoring: float
    energy_return: float
    V_c: float
    arrival: float | None
    arrival_miss: tuple[float, float]
    speed_max: float
    accel_max: float
    failures: tuple[Failure, ...]
    trace: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)
    # The flown path (t, positions [n, 2]) over the sortie, launch to t_r (kept with the trace, for the run record).
    flight: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)
    x_r: np.ndarray | None = field(default=None, repr=False, compare=False)  # the UAV's state at t_r
    p_g: np.ndarray | None = field(default=None, repr=False, compare=False)  # the UGV's position at t_r
    # Re-planned runs only: whether the monitoring stopped on energy, when the UAV left (t_depart is the end
    # of its monitoring), its re-plans, and the recovery it flew when it was a re-solved one (28).
    left_on_energy: bool | None = None
    t_leave: float | None = None
    replans: int = 0
    replanned: Leg | None = field(default=None, repr=False, compare=False)

    @property
    def early(self) -> bool:
        """True when the UAV left on energy before the planned ``t_e`` (re-planned: stopped monitoring on energy)."""
        if self.left_on_energy is not None:
            return self.left_on_energy
        return self.mode is not ReturnMode.PLANNED_LEG

    @property
    def lost(self) -> bool:
        """The rendezvous is lost: not recovered within epsilon (1 m slack), or over E_max."""
        return any(f.item in ("recovery", "energy") for f in self.failures)

    @property
    def monitoring(self) -> float:
        return self.t_depart - self.t_b

    @property
    def planned_monitoring(self) -> float:
        return self.t_e - self.t_b

    @property
    def energy_total(self) -> float:
        return self.energy_launch + self.energy_station + self.energy_monitoring + self.energy_return


@dataclass(frozen=True)
class TargetSummary:
    """One target over all runs."""

    target: int
    uav: int
    gamma: float
    planned: float
    mean: float
    min: float
    max: float
    early: int
    runs: int
    modes: dict[ReturnMode, int]
    worst_vc: float
    min_energy_margin: float
    failures: int


@dataclass(frozen=True)
class UgvOutcome:
    """The disturbed UGV of one run: arrival at the final position (None: not within the time driven),
    largest lateness against the plan [s], largest distance from the planned path [m], its stops."""

    run: int
    arrival: float | None
    lateness: float
    deviation: float
    stops: int
    stopped: float


@dataclass(frozen=True)
class RunOutcome:
    """One run: sorties, rendezvous lost, total monitoring time [s], the UGV's outcome (None undisturbed)."""

    run: int
    sorties: int
    lost: int
    monitoring: float
    ugv: UgvOutcome | None


@dataclass
class SimulationReport:
    """The outcome of :func:`simulate_plan`: every sortie of every run, in run then plan order."""

    scenario: str
    runs: int
    seed: int
    model: MonitoringModel
    execution: Execution
    energy_max: float
    epsilon: float
    outcomes: list[SortieOutcome] = field(default_factory=list)
    disturbance: Disturbance | None = None
    ugv: list[UgvOutcome] = field(default_factory=list)
    replan: ReplanSettings | None = None
    replans: list[ReplanRecord] = field(default_factory=list)
    #: The traced run's disturbed UGV (``trace_run``; None undisturbed or without a traced run), for the run record.
    traced_ugv: ActualUgv | None = field(default=None, repr=False, compare=False)
    trace_run: int | None = None
    #: Online re-planning of the rest of the UGV plan (None: off), every attempt in ``ugv_replans``; the traced
    #: run's adopted UGV plans (:class:`~problems.monitoring.ugv_replan.UgvSchedule`, in order) and the sorties
    #: it flew (each as last planned), for the run record.
    ugv_replan: UgvReplanSettings | None = None
    ugv_replans: list[UgvReplanRecord] = field(default_factory=list)
    traced_tracks: list[Any] = field(default_factory=list, repr=False, compare=False)
    traced_sorties: list[TargetSortie] = field(default_factory=list, repr=False, compare=False)

    def lost(self, run: int | None = None) -> int:
        """Rendezvous lost (a sortie with a ``recovery`` or ``energy`` failure), in ``run`` or in all runs."""
        return sum(o.lost for o in self.outcomes if run is None or o.run == run)

    def runs_summary(self) -> list[RunOutcome]:
        """Per run: rendezvous lost, total monitoring time and the UGV's outcomes (when disturbed)."""
        ugv = {u.run: u for u in self.ugv}
        out = []
        for run in range(self.runs):
            mine = [o for o in self.outcomes if o.run == run]
            u = ugv.get(run)
            out.append(RunOutcome(run=run, sorties=len(mine), lost=sum(o.lost for o in mine),
                                  monitoring=float(sum(o.monitoring for o in mine)), ugv=u))
        return out

    @property
    def failures(self) -> list[Failure]:
        return [f for o in self.outcomes for f in o.failures]

    @property
    def ok(self) -> bool:
        return not self.failures

    @property
    def failed_runs(self) -> int:
        """Runs with at least one failure."""
        return len({f.run for f in self.failures})

    @property
    def early_returns(self) -> int:
        return sum(o.early for o in self.outcomes)

    def counts(self) -> dict[str, int]:
        """Failures per item."""
        out = dict.fromkeys(ITEMS, 0)
        for f in self.failures:
            out[f.item] = out.get(f.item, 0) + 1
        return out

    def targets(self) -> list[TargetSummary]:
        """Per target (in plan order): monitoring achieved against planned, early returns, worst margins."""
        by: dict[int, list[SortieOutcome]] = {}
        for o in self.outcomes:
            by.setdefault(o.sortie, []).append(o)
        out = []
        for group in by.values():
            m = np.array([o.monitoring for o in group])
            modes = {mode: sum(o.mode is mode for o in group) for mode in ReturnMode}
            first = group[0]
            out.append(TargetSummary(
                target=first.target, uav=first.uav, gamma=first.gamma, planned=first.planned_monitoring,
                mean=float(m.mean()), min=float(m.min()), max=float(m.max()),
                early=sum(o.early for o in group), runs=len(group), modes=modes,
                # np.max / np.min keep a NaN (Python's max and min drop one that is not first).
                worst_vc=float(np.max([o.V_c for o in group])),
                min_energy_margin=float(np.min([self.energy_max - o.energy_total for o in group])),
                failures=sum(len(o.failures) for o in group),
            ))
        return out


def format_simulation(report: SimulationReport, max_failures: int = 20) -> str:
    """A short table (one row per target), the failures (at most ``max_failures``), a verdict line."""
    eps = report.epsilon
    lines = [
        f"Simulation of {report.scenario!r}: {report.runs} runs, seed {report.seed}; {report.model.describe()}; "
        f"early return: {report.execution.early_return.name.lower()}",
        "",
        f"{'target':>6} {'UAV':>3} {'gamma':>7} {'planned':>8} {'mean':>7} {'min':>7} {'early':>7} "
        f"{'law':>4} {'leg':>4} {'hov':>4} {'V_c/eps':>8} {'E margin':>9} {'fail':>4}",
    ]
    summaries = report.targets()
    for s in summaries:
        lines.append(
            f"{s.target:6d} {s.uav:3d} {s.gamma:7.0f} {s.planned:8.1f} {s.mean:7.1f} {s.min:7.1f} "
            f"{s.early:3d}/{s.runs:<3d} {s.modes[ReturnMode.LINEAR_LAW]:4d} "
            f"{s.modes[ReturnMode.PLANNED_LEG_EARLY]:4d} {s.modes[ReturnMode.HOVER]:4d} "
            f"{s.worst_vc / eps:8.3g} {s.min_energy_margin:9.2f} {s.failures:4d}"
        )
    if summaries:
        planned = sum(s.planned for s in summaries)
        mean = sum(s.mean for s in summaries)
        lines.append(f"{'total':>6} {'':3} {'':7} {planned:8.1f} {mean:7.1f}")
    lines.append("(monitoring [s]: planned t_e - t_b, achieved mean / min over runs; early: returns on energy, by "
                 "linear law / planned leg early / hover; V_c/eps: worst at t_r; E margin: least E_max - E [J])")
    failures = report.failures
    if failures:
        lines.append("")
        lines.extend(str(f) for f in failures[:max_failures])
        if len(failures) > max_failures:
            lines.append(f"... and {len(failures) - max_failures} more")
    if report.disturbance is not None:
        lines.append("")
        lines.extend(format_runs(report))
    elif report.replan is not None or report.ugv_replan is not None:
        lines.append("")
        lines.append("Re-planning: the UGV is undisturbed, on its plan: its forecast is the plan, nothing re-planned")
    counts = report.counts()
    verdict = "OK" if report.ok else "FAILED"
    by_item = ", ".join(f"{item} {n}" for item, n in counts.items())
    n_sorties = len(report.outcomes)
    lines.append("")
    lines.append(
        f"{verdict}: {len(failures)} failures ({by_item}) in {report.failed_runs} of {report.runs} runs; "
        f"{report.early_returns} of {n_sorties} sorties returned early on energy"
    )
    return "\n".join(lines)


def format_runs(report: SimulationReport, max_rows: int = 10) -> list[str]:
    """The disturbed runs: the disturbance, one row per run (the ``max_rows`` with the most rendezvous lost,
    then the latest), and the sums over runs."""
    runs = report.runs_summary()
    lines = [report.disturbance.describe() if report.disturbance is not None else "UGV undisturbed",
             f"{'run':>5} {'lost':>4} {'monitoring':>10} {'arrival':>8} {'late':>7} {'off path':>8} {'stops':>5}"]
    shown = sorted(runs, key=lambda r: (-r.lost, -(r.ugv.lateness if r.ugv else 0.0), r.run))[:max_rows]
    for r in sorted(shown, key=lambda r: r.run):
        u = r.ugv
        arrival = "never" if u is None or u.arrival is None else f"{u.arrival:8.1f}"
        lines.append(f"{r.run:5d} {r.lost:4d} {r.monitoring:10.1f} {arrival:>8} "
                     f"{u.lateness if u else 0.0:7.1f} {u.deviation if u else 0.0:8.2f} {u.stops if u else 0:5d}")
    if len(runs) > len(shown):
        lines.append(f"({len(runs) - len(shown)} more runs not shown)")
    sorties = sum(r.sorties for r in runs)
    lost = sum(r.lost for r in runs)
    ugv = [r.ugv for r in runs if r.ugv is not None]
    arrivals = [u.arrival for u in ugv if u.arrival is not None]
    monitoring = np.array([r.monitoring for r in runs])
    lines.append(f"Rendezvous lost: {lost} of {sorties} ({100.0 * lost / max(sorties, 1):.2f} %) in "
                 f"{sum(r.lost > 0 for r in runs)} of {len(runs)} runs; total monitoring mean "
                 f"{monitoring.mean():.1f} s "
                 f"(min {monitoring.min():.1f} s)")
    if ugv:
        late = np.array([u.lateness for u in ugv])
        off = np.array([u.deviation for u in ugv])
        arrived = (f"arrival mean {np.mean(arrivals):.1f} s, latest {np.max(arrivals):.1f} s" if arrivals
                   else "no arrival")
        lines.append(f"UGV: {arrived} ({len(ugv) - len(arrivals)} never arrived); largest lateness mean "
                     f"{late.mean():.1f} s, max {late.max():.1f} s; largest distance from the path mean "
                     f"{off.mean():.2f} m, max {off.max():.2f} m")
    lines.append("(per run: lost: rendezvous not recovered within epsilon (1 m slack) or over E_max; monitoring: "
                 "total [s]; arrival at the final position [s]; late: largest lateness against the plan [s]; "
                 "off path: largest distance from the planned path [m])")
    if report.replan is not None:
        lines.extend(format_replans(report))
    if report.ugv_replan is not None:
        lines.extend(format_ugv_replans(report))
    return lines


def ugv_replan_summary(report: SimulationReport) -> dict[str, Any]:
    """The UGV re-plans of a report (every attempt): how many, adopted, by reason, by status (the text before
    any parenthesis or colon), and their wall solve time [s] (median, max; NaN without any), the solvers' building
    time [s] (new shapes only) and the PTR iterations at the median."""
    records = report.ugv_replans
    times = np.array([r.solve_s for r in records])
    statuses: dict[str, int] = {}
    for r in records:
        key = r.status.split(" (")[0].split(":")[0]
        statuses[key] = statuses.get(key, 0) + 1
    return {"count": len(records), "adopted": sum(r.adopted for r in records),
            "reasons": {reason: sum(r.reason == reason for r in records) for reason in ("period", "late")},
            "statuses": statuses,
            "solve_median_s": float(np.median(times)) if times.size else math.nan,
            "solve_max_s": float(times.max()) if times.size else math.nan,
            "compile_s": float(sum(r.compile_s for r in records)),
            "compiled": sum(r.compile_s > 0 for r in records),
            "iterations_median": float(np.median([r.iterations for r in records])) if records else math.nan}


def format_ugv_replans(report: SimulationReport) -> list[str]:
    """The UGV re-planning's lines of :func:`format_runs`."""
    assert report.ugv_replan is not None
    n = ugv_replan_summary(report)
    lines = [report.ugv_replan.describe()]
    if not n["count"]:
        return [*lines, "UGV re-plans: none (never late beyond the trigger while no UAV was out)"]
    reasons = ", ".join(f"{k} {v}" for k, v in n["reasons"].items())
    statuses = ", ".join(f"{k} {v}" for k, v in n["statuses"].items())
    lines.append(f"UGV re-plans: {n['count']} ({n['count'] / report.runs:.1f} per run; {reasons}): {statuses}; "
                 f"solve time median {n['solve_median_s']:.3f} s, max {n['solve_max_s']:.3f} s, "
                 f"{n['iterations_median']:.0f} PTR iterations at the median; {n['compiled']} solvers built "
                 f"({n['compile_s']:.1f} s, not counted in the solve times)")
    return lines


def replan_summary(report: SimulationReport) -> dict[str, Any]:
    """The re-plans of a report: how many, adopted, falling back to the law (27), by reason, and their wall solve
    time [s] (median, max; NaN without re-plans); ``given_up``: the sorties given up (over E_max, logged once,
    not counted as re-plans)."""
    given_up = sum(r.given_up for r in report.replans)
    records = [r for r in report.replans if not r.given_up]
    times = np.array([r.solve_s for r in records])
    reasons = {reason: sum(r.reason == reason for r in records) for reason in ("period", "energy", "departure")}
    return {"count": len(records), "adopted": sum(r.adopted for r in records),
            "fallback": sum(r.fallback for r in records), "late": sum(r.status.startswith("late") for r in records),
            "reasons": reasons, "solve_median_s": float(np.median(times)) if times.size else math.nan,
            "solve_max_s": float(times.max()) if times.size else math.nan,
            "iterations_median": float(np.median([r.iterations for r in records])) if records else math.nan,
            "given_up": given_up}


def format_replans(report: SimulationReport) -> list[str]:
    """The re-planning's lines of :func:`format_runs`."""
    assert report.replan is not None
    n = replan_summary(report)
    lines = [report.replan.describe()]
    gave_up = (f"; {n['given_up']} sorties given up, already over E_max (not re-planned again)" if n["given_up"]
               else "")
    if not n["count"]:
        why = "every triggered sortie was already over E_max" if n["given_up"] else \
            "the forecast never moved beyond the triggers"
        return [*lines, f"Re-plans: none ({why})" + gave_up]
    reasons = ", ".join(f"{k} {v}" for k, v in n["reasons"].items())
    lines.append(f"Re-plans: {n['count']} ({n['count'] / report.runs:.1f} per run; {reasons}): {n['adopted']} adopted, "
                 f"{n['fallback']} fell back to the law (27), {n['count'] - n['adopted'] - n['fallback']} kept the "
                 f"current recovery ({n['late']} late); solve time median {n['solve_median_s']:.3f} s, max "
                 f"{n['solve_max_s']:.3f} s; {n['iterations_median']:.0f} PTR iterations at the median" + gave_up)
    return lines


# --------------------------------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class _Plan:
    K: np.ndarray
    P_c: np.ndarray
    ugv: UgvNodes
    sorties: tuple[TargetSortie, ...]
    windows: dict[int, tuple[int, int]] = field(default_factory=dict)  # cluster -> (k1, k2)
    gamma: np.ndarray = field(default_factory=lambda: np.zeros(0))  # every target's gamma_e [J]


def _read_plan(scenario: Scenario, plan: Any) -> _Plan:
    """What the execution needs from ``plan``; ``SimulationInputError`` names the first unusable key."""
    try:
        data = read_plan(plan, scenario.name)
    except PlanReadError as err:
        raise SimulationInputError(str(err)) from None
    t = data.ugv.t
    gamma = data.gammas()
    position = {j: c.targets[c.target_ids.index(j)] for c in scenario.clusters for j in c.target_ids}
    sorties = []
    for s in data.sorties:
        path, j = f"sorties[{s.index}]", s.target
        if j not in position:
            raise SimulationInputError(f"{path}.target = {j}: not a target of the scenario")
        if j not in gamma:
            raise SimulationInputError(f"{path}.target = {j}: no window gives its gamma")
        times = list(s.times)
        if any(a > b + TIME_TOL for a, b in itertools.pairwise(times)):
            raise SimulationInputError(f"{path}: cannot be executed, t_l <= t_b <= t_e <= t_r fails: {times}")
        for name, leg, a, b in (("launch", s.launch, s.t_l, s.t_b), ("recovery", s.recovery, s.t_e, s.t_r)):
            if abs(leg.t[0] - a) > TIME_TOL or abs(leg.t[-1] - b) > TIME_TOL:
                raise SimulationInputError(f"{path}.{name}: spans [{leg.t[0]}, {leg.t[-1]}] s, not {[a, b]}")
        if s.t_l < t[0] - TIME_TOL or s.t_r > t[-1] + TIME_TOL:
            raise SimulationInputError(f"{path}: [t_l, t_r] = [{s.t_l}, {s.t_r}] s outside the UGV's plan")
        sorties.append(TargetSortie.of(s, position[j], gamma[j]))
    P_c = data.reachable_set.P_c
    budgets = np.zeros(max(gamma, default=-1) + 1)
    for j, g in gamma.items():
        budgets[j] = g
    return _Plan(K=data.reachable_set.K, P_c=(P_c + P_c.T) / 2, ugv=data.ugv, sorties=tuple(sorties),
                 windows={w.cluster: (w.k1, w.k2) for w in data.windows}, gamma=budgets)


# --------------------------------------------------------------------------------------------------- flight


@dataclass(frozen=True)
class _Track:
    """A flown piece: samples ``t[n]``, states ``X[n, 4]``, inputs ``U[n, 2]``,
    energy ``E[n]`` spent since the piece began; ``end`` the exact final state
    ``(x, E)``."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    E: np.ndarray

    @property
    def end(self) -> np.ndarray:
        return np.concatenate([self.X[-1], [self.E[-1]]])


def _join(tracks: Sequence[_Track]) -> _Track:
    """Tracks flown one after the other, their energies accumulated."""
    offset = 0.0
    Es = []
    for tr in tracks:
        Es.append(tr.E + offset)
        offset += float(tr.E[-1])
    return _Track(np.concatenate([tr.t for tr in tracks]), np.vstack([tr.X for tr in tracks]),
                  np.vstack([tr.U for tr in tracks]), np.concatenate(Es))


Control = Callable[[float, np.ndarray], np.ndarray]


class _Flyer:
    """Integrates the double integrator (3) with the energy (5) as a fifth state under a feedback ``u(t, x)``."""

    def __init__(self, scenario: Scenario, K: np.ndarray, execution: Execution) -> None:
        uav = scenario.uav
        self.c1, self.c2, self.a_max = uav.c1, uav.c2, uav.a_max
        self.K = K
        w = execution.tracking_bandwidth
        self.kp, self.kd = w * w, 2.0 * w
        self.samples = execution.samples_per_interval

    def fly(self, control: Control, t0: float, t1: float, y0: np.ndarray, n: int) -> tuple[_Track, Any]:
        """Fly ``[t0, t1]`` from ``y0 = (x, 0)``; ``n + 1`` samples; returns the track and the dense solution."""
        c1, c2 = self.c1, self.c2

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            u = control(t, y)
            rate = c2 * (y[2] * y[2] + y[3] * y[3]) + c1 * (u[0] * u[0] + u[1] * u[1])
            return np.array([y[2], y[3], u[0], u[1], rate])

        sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=RTOL, atol=ATOL, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{t0:.3f}, {t1:.3f}] s: {sol.message}")
        times = np.linspace(t0, t1, n + 1)
        Y = sol.sol(times).T
        Y[-1] = sol.y[:, -1]
        U = np.array([control(t, y) for t, y in zip(times, Y, strict=True)])
        return _Track(times, Y[:, :4], U, Y[:, 4]), sol.sol

    def saturate(self, ax: float, ay: float) -> np.ndarray:
        n = math.hypot(ax, ay)
        if n > self.a_max:
            return np.array([ax * self.a_max / n, ay * self.a_max / n])
        return np.array([ax, ay])

    def track_leg(self, leg: Leg, x0: np.ndarray, shift: float = 0.0,
                  offset: Callable[[float], np.ndarray] | None = None) -> _Track:
        """Track ``leg`` (its time points moved by ``shift``) from ``x0``: PD on the exact
        first-order-hold reference, saturated at ``a_max``, one integration per interval.

        With ``offset`` (the disturbed UGV's offset from its plan), toward where the UGV is: the
        reference is the leg plus ``sigma(t) D_k``, ``D_k = offset(t_k)`` read at the start of each
        leg interval and held over it, and ``sigma`` the smoothstep ``3 tau^2 - 2 tau^3`` over the
        leg's span (0 at its start, 1 at its end), its derivatives added to the velocity and input
        references."""
        y = np.concatenate([x0, [0.0]])
        pieces = []
        t_start, span = float(leg.t[0]), float(leg.t[-1] - leg.t[0])
        for k in range(leg.t.size - 1):
            tk, h = float(leg.t[k]), float(leg.t[k + 1] - leg.t[k])
            pk, vk, uk = leg.X[k, :2], leg.X[k, 2:], leg.U[k]
            du = leg.U[k + 1] - uk
            D = None if offset is None else np.asarray(offset(tk + shift), float)

            def control(t: float, z: np.ndarray, tk: float = tk, h: float = h, pk=pk, vk=vk, uk=uk,
                        du=du, D=D) -> np.ndarray:
                tau = t - shift - tk
                u_ref = uk + du * (tau / h)
                v_ref = vk + uk * tau + du * (tau * tau / (2 * h))
                p_ref = pk + vk * tau + uk * (tau * tau / 2) + du * (tau**3 / (6 * h))
                if D is not None:
                    r = min(max((t - shift - t_start) / span, 0.0), 1.0)
                    u_ref = u_ref + (6 - 12 * r) / (span * span) * D
                    v_ref = v_ref + 6 * r * (1 - r) / span * D
                    p_ref = p_ref + r * r * (3 - 2 * r) * D
                return self.saturate(u_ref[0] + self.kp * (p_ref[0] - z[0]) + self.kd * (v_ref[0] - z[2]),
                                     u_ref[1] + self.kp * (p_ref[1] - z[1]) + self.kd * (v_ref[1] - z[3]))

            tr, _ = self.fly(control, tk + shift, tk + h + shift, y, self.samples)
            y = np.concatenate([tr.X[-1], [0.0]])
            pieces.append(tr)
        return _join(pieces)

    def station(self, p: np.ndarray, t0: float, t1: float, x0: np.ndarray) -> tuple[_Track, Any]:
        """Keep station at ``p`` (PD, saturated) over ``[t0, t1]``: the UAV while monitoring."""
        px, py = float(p[0]), float(p[1])

        def control(_t: float, z: np.ndarray) -> np.ndarray:
            return self.saturate(self.kp * (px - z[0]) - self.kd * z[2], self.kp * (py - z[1]) - self.kd * z[3])

        return self.fly(control, t0, t1, np.concatenate([x0, [0.0]]), max(math.ceil(t1 - t0), 1))

    def law(self, p_r: np.ndarray, t0: float, t1: float, x0: np.ndarray) -> _Track:
        """The linear law (27), ``u = K (x_a - (p_r, 0))``, unsaturated (the guarantee says it needs none)."""
        xs = np.array([p_r[0], p_r[1], 0.0, 0.0])
        K = self.K

        def control(_t: float, z: np.ndarray) -> np.ndarray:
            return K @ (z[:4] - xs)

        tr, _ = self.fly(control, t0, t1, np.concatenate([x0, [0.0]]), max(math.ceil(t1 - t0), 1))
        return tr

    def law_to(self, aim: Callable[[float], np.ndarray], t0: float, t1: float, x0: np.ndarray) -> _Track:
        """The linear law (27) toward the disturbed UGV: over consecutive spans of ``AIM_PERIOD`` seconds
        (the last one shorter), toward ``aim(start of the span)``, where the UGV will be at ``t_r`` if it stays
        as far off its plan as it is now."""
        edges = np.append(np.arange(t0, t1, AIM_PERIOD), t1)
        if edges.size >= 3 and edges[-1] - edges[-2] < 1e-6:
            edges = np.delete(edges, -2)
        pieces, x = [], x0
        for a, b in itertools.pairwise(edges):
            tr = self.law(np.asarray(aim(float(a)), float), float(a), float(b), x)
            pieces.append(tr)
            x = tr.X[-1]
        return _join(pieces)


def _least_vc_in_disk(P: np.ndarray, dx: np.ndarray, radius: float) -> float:
    """``min over |d| <= radius of V_c(dx - (d, 0))`` (a trust-region problem in ``d``, solved by bisection)."""
    H = P[:2, :2]
    q = H @ dx[:2] + P[:2, 2:] @ dx[2:]
    f0 = float(dx @ P @ dx)

    def step(lam: float) -> np.ndarray:
        return -np.linalg.solve(H + lam * np.eye(2), q)

    w = step(0.0)
    if np.linalg.norm(w) > radius:
        lo, hi = 0.0, float(np.linalg.norm(q)) / radius
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.linalg.norm(step(mid)) > radius else (lo, mid)
        w = step(hi)
    return float(np.maximum(f0 + float(w @ H @ w + 2 * w @ q), 0.0))  # np.maximum keeps a NaN


@dataclass(frozen=True)
class _Draw:
    """A monitoring draw: piecewise-constant power ``power[k]`` on ``[edges[k], edges[k+1])``."""

    edges: np.ndarray
    power: np.ndarray

    def energy(self, t: float | np.ndarray) -> np.ndarray:
        """Energy drawn from ``edges[0]`` to ``t``."""
        t = np.asarray(t, float)
        spans = np.clip(t[..., None] - self.edges[None, :-1], 0.0, np.diff(self.edges)[None, :])
        return (spans * self.power).sum(axis=-1).reshape(t.shape)

    def energy_on(self, t: float) -> float:
        """:meth:`energy`, the last span's power going on after ``edges[-1]`` (a re-planned UAV may monitor
        past the planned ``t_e``; the draws are those of the plan's span, so the same seed draws the same)."""
        return float(self.energy(t)) + float(self.power[-1]) * max(float(t) - float(self.edges[-1]), 0.0)


def _draw(model: MonitoringModel, rng: np.random.Generator, s: TargetSortie, energy_max: float,
          like: TargetSortie | None = None) -> _Draw:
    """The monitoring draw of sortie ``s``. ``like``: the plan file's sortie when ``s`` is its online re-plan
    (:mod:`problems.monitoring.ugv_online`): the generator draws as many numbers as for ``like`` (so the runs'
    later draws are those without re-planning), the last one held over any longer monitoring of ``s``."""
    duration = s.t_e - s.t_b
    f = rng.uniform(model.low, model.high)
    n = max(math.ceil(duration / model.period), 1)
    if like is None:
        xi = rng.standard_normal(n)
    else:
        drawn = rng.standard_normal(max(math.ceil((like.t_e - like.t_b) / model.period), 1))
        xi = np.concatenate([drawn, np.full(max(n - drawn.size, 0), drawn[-1])])[:n]
    if model.relative:
        margin = max(energy_max - s.gamma - s.launch.energy, 0.0)
        base = f * margin / duration if duration > TIME_TOL else 0.0
    else:
        base = f
    edges = s.t_b + model.period * np.arange(n + 1, dtype=float)
    edges[-1] = max(edges[-1], s.t_e)
    return _Draw(edges, base * np.maximum(0.0, 1.0 + model.noise * xi))


# --------------------------------------------------------------------------------------------------- execution


@dataclass(frozen=True)
class _Prepared:
    """The parts of a sortie that no draw changes: the launch, the station keeping over
    ``[t_b, t_e]`` (its dense solution), the planned return from ``t_e``, and the rendezvous
    point ``p_r = p_g(t_r)``, where the UGV's integration is at ``t_r`` (the law aims at it and
    the rendezvous is checked against it)."""

    plan: TargetSortie
    launch: _Track
    station: _Track
    station_sol: Any
    planned_return: _Track
    p_r: np.ndarray
    aim: Callable[[float], np.ndarray] | None = None
    offset: Callable[[float], np.ndarray] | None = None
    p_plan: np.ndarray | None = None  # the plan's p_g(t_r) (disturbed runs)


def _launch_and_station(s: TargetSortie, g: np.ndarray, flyer: _Flyer) -> tuple[_Track, _Track, Any]:
    """The launch leg flown from the UGV state ``g`` at ``t_l``, and the station keeping that follows it
    (its track and dense solution; none for a zero-length stay)."""
    x0 = np.array([g[0], g[1], g[3] * math.cos(g[2]), g[3] * math.sin(g[2])])
    launch = flyer.track_leg(s.launch, x0)
    if s.t_e > s.t_b + TIME_TOL:
        station, sol = flyer.station(s.p_m, s.t_b, s.t_e, launch.X[-1])
        return launch, station, sol
    return launch, _Track(np.array([s.t_b]), launch.X[-1:].copy(), np.zeros((1, 2)), np.zeros(1)), None


def _prepare(s: TargetSortie, traj: UgvFlight, flyer: _Flyer) -> _Prepared:
    launch, station, sol = _launch_and_station(s, traj.state_before(s.t_l), flyer)
    planned_return = flyer.track_leg(s.recovery, station.X[-1])
    return _Prepared(s, launch, station, sol, planned_return, p_r=traj.state_before(s.t_r)[:2])


def _prepare_disturbed(s: TargetSortie, traj: UgvFlight, actual: ActualUgv, flyer: _Flyer) -> _Prepared:
    """:func:`_prepare` with the disturbed UGV: the launch from where the UGV really is at ``t_l``, the
    planned return tracked toward the UGV (:meth:`_Flyer.track_leg` with its offset), the rendezvous judged at the
    UGV's actual position at ``t_r``; ``aim`` (for the law (27)) is the plan's ``p_g(t_r)`` moved by the
    UGV's current offset from its plan."""
    launch, station, sol = _launch_and_station(s, actual.state(s.t_l), flyer)
    planned_return = flyer.track_leg(s.recovery, station.X[-1], offset=actual.offset)
    p_plan = traj.state_before(s.t_r)[:2]

    def aim(t: float) -> np.ndarray:
        return p_plan + actual.offset(t)

    return _Prepared(s, launch, station, sol, planned_return, p_r=actual.state(s.t_r)[:2], aim=aim,
                     offset=actual.offset, p_plan=p_plan)


def _station_state(prep: _Prepared, t: float) -> np.ndarray:
    """``(x, E)`` of the station keeping at ``t`` in ``[t_b, t_e]``."""
    if prep.station_sol is None or t >= prep.plan.t_e:
        return prep.station.end
    return np.asarray(prep.station_sol(t), float)


def _until(track: _Track, t: float) -> _Track:
    """The samples of ``track`` strictly before ``t``."""
    keep = track.t < t - 1e-12
    return _Track(track.t[keep], track.X[keep], track.U[keep], track.E[keep])


def _execute(
    prep: _Prepared,
    draw: _Draw,
    run: int,
    scenario: Scenario,
    plan: _Plan,
    flyer: _Flyer,
    execution: Execution,
    keep_trace: bool,
) -> SortieOutcome:
    """Steps 8-12 of Algorithm 1 for one sortie under one monitoring draw, and its checks."""
    s = prep.plan
    uav = scenario.uav
    E_launch = float(prep.launch.E[-1])
    threshold = uav.energy_max - s.gamma

    def spent(t: float) -> float:
        return E_launch + float(_station_state(prep, t)[4]) + float(draw.energy(t))

    # Step 9: monitor while E <= E_max - gamma and t < t_e.
    if spent(s.t_b) >= threshold:
        t_d = s.t_b
    elif spent(s.t_e) < threshold:
        t_d = s.t_e
    else:
        t_d = float(brentq(lambda t: spent(t) - threshold, s.t_b, s.t_e, xtol=1e-9, rtol=1e-14))
    early = t_d < s.t_e - TIME_TOL
    y_d = _station_state(prep, t_d)
    E_station = float(y_d[4])
    E_monitoring = float(draw.energy(t_d))
    monitor_part = _until(prep.station, t_d)
    monitor_part = _Track(np.append(monitor_part.t, t_d), np.vstack([monitor_part.X, y_d[:4]]),
                          np.vstack([monitor_part.U, np.zeros((1, 2))]), np.append(monitor_part.E, y_d[4]))

    # Step 12: return.
    T_rec = uav.T_rec
    if not early:
        mode, ret = ReturnMode.PLANNED_LEG, prep.planned_return
    elif execution.early_return is EarlyReturn.PLANNED_LEG:
        mode = ReturnMode.PLANNED_LEG_EARLY
        shift = t_d - s.t_e
        if prep.offset is None:
            leg = flyer.track_leg(s.recovery, y_d[:4], shift=shift)
            ret = _join([leg, flyer.law(prep.p_r, s.t_r + shift, s.t_r, leg.X[-1])]) if -shift > TIME_TOL else leg
        else:
            leg = flyer.track_leg(s.recovery, y_d[:4], shift=shift, offset=prep.offset)
            ret = _join([leg, flyer.law_to(prep.aim, s.t_r + shift, s.t_r, leg.X[-1])]) if -shift > TIME_TOL else leg
    elif execution.early_return is EarlyReturn.LINEAR_LAW and s.t_r - t_d >= T_rec * (1 - 1e-9):
        mode = ReturnMode.LINEAR_LAW
        ret = (flyer.law(prep.p_r, t_d, s.t_r, y_d[:4]) if prep.aim is None
               else flyer.law_to(prep.aim, t_d, s.t_r, y_d[:4]))
    else:  # HOVER, or LINEAR_LAW with less than T_rec left before t_r
        mode = ReturnMode.HOVER
        rest = prep.station
        keep = rest.t > t_d
        hover = _Track(np.concatenate([[t_d], rest.t[keep]]), np.vstack([y_d[:4], rest.X[keep]]),
                       np.vstack([np.zeros((1, 2)), rest.U[keep]]), np.concatenate([[0.0], rest.E[keep] - y_d[4]]))
        ret = _join([hover, prep.planned_return])
    return _outcome(prep, run, scenario, plan, mode, t_d, ret, monitor_part, E_station, E_monitoring,
                    draw.energy, keep_trace, power=float(draw.power[0]))


def _outcome(
    prep: _Prepared,
    run: int,
    scenario: Scenario,
    plan: _Plan,
    mode: ReturnMode,
    t_d: float,
    ret: _Track,
    monitor_part: _Track,
    E_station: float,
    E_monitoring: float,
    drawn: Callable[[np.ndarray], np.ndarray],
    keep_trace: bool,
    power: float,
    **extra: Any,
) -> SortieOutcome:
    """The checks of one executed sortie (module docstring): the monitoring ended at ``t_d``, ``monitor_part``
    is the station keeping from ``t_b`` to the departure, ``ret`` the return; ``drawn(t)`` the monitoring energy
    drawn by ``t`` (for the trace); ``extra``: the re-planning's fields of :class:`SortieOutcome`."""
    s = prep.plan
    uav = scenario.uav
    eps = uav.epsilon
    E_launch = float(prep.launch.E[-1])
    E_return = float(ret.E[-1])

    # Checks (each written so that a NaN fails it).
    failures = []

    def fail(item: str, message: str) -> None:
        failures.append(Failure(run, s.target, s.uav, item, message))

    x_b = prep.launch.X[-1]
    miss = (float(np.linalg.norm(x_b[:2] - s.p_m)), float(np.linalg.norm(x_b[2:])))
    if not (miss[0] <= ARRIVAL_POSITION_TOL and miss[1] <= ARRIVAL_VELOCITY_TOL):
        fail("launch", f"at t_b = {s.t_b:.2f} s the UAV is {miss[0]:.3g} m and {miss[1]:.3g} m/s off (p_m, 0) "
             f"(tolerance {ARRIVAL_POSITION_TOL:g} m, {ARRIVAL_VELOCITY_TOL:g} m/s)")
    x_r = ret.X[-1]
    dx = x_r - np.concatenate([prep.p_r, [0.0, 0.0]])
    vc = _least_vc_in_disk(plan.P_c, dx, RENDEZVOUS_SLACK)
    if not vc <= eps * (1 + BOUND_REL):
        fail("recovery", f"not recovered ({mode.value}, left at {t_d:.1f} s): V_c(x_a(t_r) - (p_g(t_r), 0)) = "
             f"{float(dx @ plan.P_c @ dx):.4g} ({vc:.4g} at best within {RENDEZVOUS_SLACK:g} m) > epsilon = {eps:g}; "
             f"at t_r = {s.t_r:.1f} s the UAV is {float(np.linalg.norm(dx[:2])):.3g} m from the UGV")
    E_total = E_launch + E_station + E_monitoring + E_return
    if not E_total <= uav.energy_max + ENERGY_TOL:
        fail("energy", f"spent {E_total:.1f} > E_max = {uav.energy_max:g} (launch {E_launch:.1f}, monitoring "
             f"{E_monitoring:.1f} + {E_station:.2g} station keeping, return {E_return:.1f} by {mode.value}, "
             f"gamma {s.gamma:.1f})")
    flight = _join([prep.launch, monitor_part, ret])
    speed = np.linalg.norm(flight.X[:, 2:], axis=1)
    accel = np.linalg.norm(flight.U, axis=1)
    i, m = int(np.argmax(speed)), int(np.argmax(accel))  # the first NaN, if any
    if not speed[i] <= uav.v_max * (1 + BOUND_REL):
        fail("envelope", f"|v| = {speed[i]:.6g} m/s > v_max = {uav.v_max:g} at t = {flight.t[i]:.1f} s (4)")
    if not accel[m] <= uav.a_max * (1 + BOUND_REL):
        fail("envelope", f"|a| = {accel[m]:.6g} m/s^2 > a_max = {uav.a_max:g} at t = {flight.t[m]:.1f} s (4)")
    # Arrival: the first sample of the return with V_c <= epsilon toward the rendezvous point.
    dxr = ret.X - np.concatenate([prep.p_r, [0.0, 0.0]])
    at = np.flatnonzero(np.einsum("ni,ij,nj->n", dxr, plan.P_c, dxr) <= eps)
    arrival = float(ret.t[at[0]]) if at.size else None

    trace = flown = None
    if keep_trace:
        flown = (flight.t.copy(), flight.X[:, :2].copy())
        E_mon = np.zeros(flight.t.size)
        n_l, n_m = prep.launch.t.size, monitor_part.t.size
        E_mon[n_l:n_l + n_m] = drawn(monitor_part.t)
        E_mon[n_l + n_m:] = E_monitoring
        trace = (flight.t, flight.E + E_mon)
    duration = t_d - s.t_b
    return SortieOutcome(
        run=run, sortie=s.index, uav=s.uav, target=s.target, gamma=s.gamma,
        power=E_monitoring / duration if duration > TIME_TOL else power,
        t_l=s.t_l, t_b=s.t_b, t_e=s.t_e, t_depart=t_d, t_r=s.t_r, mode=mode,
        energy_launch=E_launch, energy_station=E_station, energy_monitoring=E_monitoring, energy_return=E_return,
        V_c=vc, arrival=arrival, arrival_miss=miss, speed_max=float(speed[i]), accel_max=float(accel[m]),
        failures=tuple(failures), trace=trace, flight=flown, x_r=x_r.copy(), p_g=np.asarray(prep.p_r, float).copy(),
        **extra,
    )


# --------------------------------------------------------------------------------------------------- re-planning


FORECAST_STEP = 2.0  # s, how often the UGV's forecast at t_r is made during a sortie


@dataclass(frozen=True)
class _Forecasts:
    """One run's forecasts of the UGV's position at each sortie's ``t_r``
    (:func:`problems.monitoring.ugv_forecast.forecast`), made every ``FORECAST_STEP`` seconds from ``t_b``
    to ``t_r``."""

    starts: tuple[float, ...]
    points: tuple[np.ndarray, ...]

    @classmethod
    def of(cls, path: PlannedPath, actual: ActualUgv, sorties: Sequence[TargetSortie]) -> _Forecasts:
        times, until, sizes = [], [], []
        for s in sorties:
            n = math.floor((s.t_r - s.t_b) / FORECAST_STEP + 1e-9) + 1
            times.append(s.t_b + FORECAST_STEP * np.arange(n))
            until.append(np.full(n, s.t_r))
            sizes.append(n)
        points = forecast(path, actual, np.concatenate(times), np.concatenate(until))
        return cls(tuple(s.t_b for s in sorties), tuple(np.split(points, np.cumsum(sizes)[:-1])))

    def at(self, i: int, t: float) -> np.ndarray:
        """Sortie ``i``'s latest forecast made at or before ``t``."""
        pts = self.points[i]
        j = int(min(max(math.floor((t - self.starts[i]) / FORECAST_STEP + 1e-9), 0), pts.shape[0] - 1))
        return pts[j]


@dataclass
class _Recovery:
    """The recovery a UAV would fly now: ``kind`` ``plan`` (the plan's leg), ``solved`` (an adopted re-plan
    ``leg``) or ``law`` (27); the point it ends at, its duration ``T`` (it leaves at ``t_r - T``) and the
    budget ``B`` it needs (the UAV stops monitoring at ``E_max - B``)."""

    kind: str
    goal: np.ndarray
    T: float
    budget: float
    leg: Any = None  # ReplanLeg


def _execute_replanned(
    prep: _Prepared,
    draw: _Draw,
    run: int,
    scenario: Scenario,
    plan: _Plan,
    flyer: _Flyer,
    keep_trace: bool,
    settings: ReplanSettings,
    where: Callable[[float], np.ndarray],
    replanner: Callable[[], Replanner],
    log: list[ReplanRecord],
) -> SortieOutcome:
    """:func:`_execute` with online re-planning (:mod:`problems.monitoring.replan`): the decisions at every
    ``settings.period`` from ``t_b``, when the monitoring stops on energy, and ``settings.guard`` before the
    departure; ``where(t)`` the forecast of the UGV at ``t_r`` made by ``t``."""
    s = prep.plan
    uav = scenario.uav
    E_max, T_rec = uav.energy_max, uav.T_rec
    E_launch = float(prep.launch.E[-1])
    assert prep.p_plan is not None
    cur = _Recovery("plan", np.asarray(prep.p_plan, float), s.t_r - s.t_e, s.gamma)
    stopped: float | None = None  # when the monitoring stopped on energy
    count = 0
    given_up = False  # no re-plan can end within E_max: logged once, never re-planned again

    def station_energy(t: float) -> float:
        return float(_station_state(prep, t)[4])

    def spent(t: float) -> float:
        """Energy spent by ``t`` (the monitoring draw only while monitoring)."""
        return E_launch + station_energy(t) + draw.energy_on(t if stopped is None else min(t, stopped))

    def decide(t: float, reason: str) -> None:
        nonlocal cur, count, given_up
        if given_up:
            return
        goal = np.asarray(where(t), float)
        moved = float(np.linalg.norm(goal - cur.goal))
        if not moved > (settings.trigger if reason == "period" else settings.trigger_commit):
            return
        E_now = spent(t)
        if E_now > E_max:
            # Every recovery spends E >= 0 (5) and the spent energy never falls: no re-plan, now or later, can
            # end this sortie within E_max (the check's E_spent + E <= E_max), nor can the law (27).
            given_up = True
            log.append(ReplanRecord(run=run, sortie=s.index, target=s.target, uav=s.uav, t=t, reason=reason,
                                    solve_s=0.0, status=f"given up: spent {E_now:.1f} > E_max = {E_max:g} (no "
                                    "recovery can end within E_max)", fallback=False, iterations=0, moved=moved,
                                    energy=math.nan, T=math.nan, goal=(float(goal[0]), float(goal[1]))))
            return
        p_now = _station_state(prep, t)[:2]
        solver = replanner()
        e_lin = solver.linear_energy(p_now, goal)
        caps = [min(s.gamma - settings.reserve, e_lin)]
        second = min(e_lin, E_max - E_now - settings.reserve)
        if second > caps[0] + 1e-6:
            caps.append(second)
        attempt = solver.solve(p_now, goal, t, s.t_r, caps, E_now, settings.deadline,
                               guess=cur.leg.solution if cur.kind == "solved" else None)
        fallback = False
        status = attempt.status
        if attempt.adopted:
            leg = attempt.leg
            cur = _Recovery("solved", goal, leg.T, leg.energy + settings.reserve, leg)
        elif s.t_r - t >= T_rec * (1 - 1e-9):
            # The law (27) converges within T_rec (17) and spends at most V_e(dx_0) (13) however long it flies:
            # adopted when the battery has that.
            dx = np.concatenate([p_now - goal, [0.0, 0.0]])
            V_e = float(dx @ solver.law.P_e @ dx)
            if E_now + V_e <= E_max:
                cur = _Recovery("law", goal, T_rec, V_e + settings.reserve)
                fallback = True
            else:
                status += f"; nor the law (27): {E_now:.1f} + V_e {V_e:.1f} > E_max"
        count += 1
        log.append(ReplanRecord(run=run, sortie=s.index, target=s.target, uav=s.uav, t=t, reason=reason,
                                solve_s=attempt.solve_s, status=status, fallback=fallback,
                                iterations=attempt.iterations, moved=moved,
                                energy=attempt.leg.energy if attempt.adopted else math.nan,
                                T=attempt.leg.T if attempt.adopted else math.nan,
                                goal=(float(goal[0]), float(goal[1]))))

    t = s.t_b
    next_decision = s.t_b
    final = False
    while True:
        t_dep = s.t_r - cur.T
        t_next = t_dep if final else min(next_decision, max(t_dep - settings.guard, s.t_b))
        t_next = max(t_next, t)
        if stopped is None:  # monitor until the budget's threshold
            threshold = E_max - cur.budget
            if spent(t) >= threshold:
                stopped = t
                decide(t, "energy")
                continue
            if spent(t_next) >= threshold:
                stopped = float(brentq(lambda x, e=threshold: spent(x) - e, t, t_next, xtol=1e-9, rtol=1e-14))
                t = stopped
                decide(t, "energy")
                continue
        t = t_next
        if final and t >= s.t_r - cur.T - TIME_TOL:
            break
        if t >= s.t_r - cur.T - settings.guard - TIME_TOL:
            final = True
            decide(t, "departure")
        else:
            decide(t, "period")
            next_decision = t + settings.period
    t_d = s.t_r - cur.T  # the departure
    t_mon = t_d if stopped is None else stopped  # the end of the monitoring
    y_d = _station_state(prep, t_d)
    E_station = float(y_d[4])
    E_monitoring = draw.energy_on(t_mon)
    part = _until(prep.station, t_d)
    monitor_part = _Track(np.append(part.t, t_d), np.vstack([part.X, y_d[:4]]), np.vstack([part.U, np.zeros((1, 2))]),
                          np.append(part.E, y_d[4]))

    def correction(t: float) -> np.ndarray:
        """The forecast's move beyond the deadband (none within it): the aim stays within the deadband of it."""
        d = np.asarray(where(t), float) - cur.goal
        n = float(np.linalg.norm(d))
        return d * ((n - settings.deadband) / n) if n > settings.deadband else np.zeros(2)

    flown = None
    if cur.kind == "law":
        mode = ReturnMode.REPLANNED_LAW
        ret = flyer.law_to(lambda t: cur.goal + correction(t), t_d, s.t_r, y_d[:4])
    elif cur.kind == "solved":
        mode = ReturnMode.REPLANNED
        flown = Leg(cur.leg.t, cur.leg.X, cur.leg.U, cur.leg.energy)
        ret = flyer.track_leg(flown, y_d[:4], offset=correction)
    else:
        mode = ReturnMode.PLANNED_LEG if stopped is None else ReturnMode.HOVER
        ret = flyer.track_leg(s.recovery, y_d[:4], offset=correction)

    def drawn(times: np.ndarray) -> np.ndarray:
        return np.array([draw.energy_on(min(float(x), t_mon)) for x in np.atleast_1d(times)])

    return _outcome(prep, run, scenario, plan, mode, t_mon, ret, monitor_part, E_station, E_monitoring, drawn,
                    keep_trace, power=float(draw.power[0]), left_on_energy=stopped is not None, t_leave=t_d,
                    replans=count, replanned=flown)


def simulate_plan(
    scenario: Scenario,
    plan: Any,
    *,
    runs: int = 50,
    seed: int = 0,
    model: MonitoringModel | None = None,
    execution: Execution | None = None,
    trace_run: int | None = 0,
    on_run: Callable[[int, bool], None] | None = None,
    disturbance: Disturbance | None = None,
    replan: ReplanSettings | None = None,
    ugv_replan: UgvReplanSettings | None = None,
    only: Sequence[int] | None = None,
) -> SimulationReport:
    """Execute ``plan`` (a parsed ``plan.json``) ``runs`` times, Algorithm 1 steps 5-14, each run
    with its own monitoring draws (:class:`MonitoringModel`), and check every sortie (module docstring).

    Run ``r`` draws from ``SeedSequence(seed).spawn(runs)[r]``: the same seed gives the same report,
    and run ``r`` is the same whatever ``runs``. ``trace_run``: the run whose energy traces are kept
    (for :func:`energy_figure`), None for none. ``on_run(run, failed)`` is called after each run (for a
    progress bar; ``failed``: the run has a failure). Raises ``SimulationInputError`` when the plan
    cannot be read or executed, ``ValueError`` on bad arguments.

    ``disturbance`` (None: the UGV follows its plan perfectly, as above): the UGV is the disturbed
    bicycle of :mod:`problems.monitoring.disturbance` driven along the plan, run ``r``'s drawn from
    ``SeedSequence(seed).spawn(runs)[r].spawn(1)[0]`` (so the monitoring draws are those of the
    undisturbed run); every sortie is then flown against it (:func:`_prepare_disturbed`), and
    ``report.ugv`` holds the UGV's outcomes per run.

    ``replan`` (None: the plan is executed as it is): online re-planning of the UAVs' recoveries toward the
    disturbed UGV's forecast (:mod:`problems.monitoring.replan`, :func:`_execute_replanned`), every re-plan in
    ``report.replans``. Without a disturbance the UGV is on its plan, its forecast is the plan and no re-plan
    is triggered: the runs are those without ``replan``.

    ``ugv_replan`` (None: the UGV follows the plan file's plan): online re-planning of the rest of the UGV plan
    when it falls behind (:mod:`problems.monitoring.ugv_online`, :mod:`problems.monitoring.ugv_replan`), every
    attempt in ``report.ugv_replans``; the sorties still to come are re-planned on each adopted plan and flown
    against it (with ``replan``, the UAVs' forecasts follow it too). Without a disturbance the UGV is on its
    plan and nothing is re-planned: the runs are those without it.

    ``only``: simulate these runs only (each the same as in the whole set; for splitting a benchmark across
    processes); the report's per-run summaries then list the others empty.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    model = model if model is not None else MonitoringModel()
    execution = execution if execution is not None else Execution()
    data = _read_plan(scenario, plan)
    traj = UgvFlight(data.ugv.t, data.ugv.X, data.ugv.U, scenario.ugv_wheelbase, rtol=UGV_RTOL, atol=UGV_ATOL)
    if traj.failed:
        k, message = next(iter(traj.failed.items()))
        raise SimulationInputError(f"ugv: (18) cannot be integrated over interval {k}: {message}")
    flyer = _Flyer(scenario, data.K, execution)
    prepared = [_prepare(s, traj, flyer) for s in data.sorties] if disturbance is None else []
    if replan is not None and not isinstance(replan, ReplanSettings):
        raise ValueError(f"replan must be a ReplanSettings or None, got {replan!r}")
    if ugv_replan is not None and not isinstance(ugv_replan, UgvReplanSettings):
        raise ValueError(f"ugv_replan must be a UgvReplanSettings or None, got {ugv_replan!r}")
    report = SimulationReport(scenario=scenario.name, runs=runs, seed=seed, model=model, execution=execution,
                              energy_max=scenario.uav.energy_max, epsilon=scenario.uav.epsilon,
                              disturbance=disturbance, replan=replan, trace_run=trace_run, ugv_replan=ugv_replan)
    online = disturbance is not None and ugv_replan is not None
    children = np.random.SeedSequence(seed).spawn(runs)
    if disturbance is not None:
        path = PlannedPath.of(traj, scenario, disturbance.control_period)
        ugv_seeds = [child.spawn(1)[0] for child in children]
        batch: list[ActualUgv] = []
    if online:
        from problems.monitoring.ugv_online import drive_replanned
        from problems.monitoring.ugv_replan import UgvReplanner, UgvSchedule

        schedule = UgvSchedule(data.ugv.t, data.ugv.X, data.ugv.U, dict(data.windows), data.gamma, data.sorties)
        ugv_replanner = UgvReplanner.of(scenario, schedule.T_f)
    batch_of = -1
    for run, child in enumerate(children):
        if only is not None and run not in only:
            continue
        rng = np.random.default_rng(child)
        failed = False
        likes: list[TargetSortie | None] = [None] * len(data.sorties)
        if online:
            urun = drive_replanned(scenario, schedule, traj, path, disturbance, np.random.default_rng(ugv_seeds[run]),
                                   ugv_replan, ugv_replanner, run)
            first = urun.segments[0].actual
            if run == trace_run:
                report.traced_ugv = first
                report.traced_tracks = [b.schedule for a, b in itertools.pairwise(urun.segments)
                                        if b.path is not a.path]
                report.traced_sorties = [s for s, _seg in urun.sorties()]
            report.ugv.append(UgvOutcome(run=run, arrival=urun.arrival, lateness=urun.lateness,
                                         deviation=urun.deviation, stops=len(urun.stops),
                                         stopped=float(sum(d for _a, d in urun.stops))))
            report.ugv_replans.extend(urun.records)
            pairs = urun.sorties()
            prepared = [_prepare_disturbed(s, seg.flight, seg.actual, flyer) for s, seg in pairs]
            likes = [data.sorties[i] if seg.step > 0 else None for i, (_s, seg) in enumerate(pairs)]
            if replan is not None:
                per_sortie = [_Forecasts.of(seg.path, seg.actual, [s]) for s, seg in pairs]
        elif disturbance is not None:
            if run // DRIVE_BATCH != batch_of:
                batch_of = run // DRIVE_BATCH
                seeds = ugv_seeds[batch_of * DRIVE_BATCH:(batch_of + 1) * DRIVE_BATCH]
                batch = drive(path, disturbance, [np.random.default_rng(q) for q in seeds])
            actual = batch[run % DRIVE_BATCH]
            if run == trace_run:
                report.traced_ugv = actual
            report.ugv.append(UgvOutcome(run=run, arrival=actual.arrival, lateness=actual.lateness,
                                         deviation=actual.deviation, stops=len(actual.stops),
                                         stopped=float(sum(d for _a, d in actual.stops))))
            prepared = [_prepare_disturbed(s, traj, actual, flyer) for s in data.sorties]
            forecasts = _Forecasts.of(path, actual, data.sorties) if replan is not None else None
        for i, prep in enumerate(prepared):
            draw = _draw(model, rng, prep.plan, scenario.uav.energy_max, like=likes[i])
            if replan is not None and disturbance is not None:
                where = functools.partial(per_sortie[i].at, 0) if online else functools.partial(forecasts.at, i)
                outcome = _execute_replanned(prep, draw, run, scenario, data, flyer, run == trace_run, replan,
                                             where, functools.partial(Replanner.of, scenario), report.replans)
            else:
                outcome = _execute(prep, draw, run, scenario, data, flyer, execution, run == trace_run)
            report.outcomes.append(outcome)
            failed = failed or bool(outcome.failures)
        if on_run is not None:
            on_run(run, failed)
    return report


# --------------------------------------------------------------------------------------------------- figure


def energy_figure(report: SimulationReport, path: str | Path, run: int | None = None) -> Path:
    """Energy spent over time per UAV in one run (the report's traced run by default): one panel per UAV,
    each sortie's curve, its ``E_max - gamma_e`` (dashed) and ``E_max``; a cross where a UAV left on energy.
    Rendered to a temporary PNG beside ``path``, then renamed into place."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traced = [o for o in report.outcomes if o.trace is not None and (run is None or o.run == run)]
    if not traced:
        raise ValueError("no energy traces in the report for that run (simulate with trace_run set)")
    run = traced[0].run
    traced = [o for o in traced if o.run == run]
    uavs = sorted({o.uav for o in traced})
    fig, axes = plt.subplots(len(uavs), 1, figsize=(10, 1.9 * len(uavs) + 1.0), sharex=True, squeeze=False)
    E_max = report.energy_max
    for ax, i in zip(axes[:, 0], uavs, strict=True):
        for o in (o for o in traced if o.uav == i):
            t, E = o.trace
            ax.plot(t, E, color="tab:blue", lw=1.2)
            ax.hlines(E_max - o.gamma, o.t_l, o.t_r, colors="tab:orange", linestyles="--", lw=1.0)
            k = int(np.searchsorted(t, o.t_depart))
            e_d = float(np.interp(o.t_depart, t, E)) if k < t.size else float(E[-1])
            ax.plot([o.t_depart], [e_d], "x" if o.early else "o", color="tab:red" if o.early else "tab:green", ms=6)
            ax.text(o.t_l, 0.05 * E_max, f"{o.target}", fontsize=7, color="0.3")
        ax.axhline(E_max, color="tab:red", lw=1.0)
        ax.set_ylim(0, 1.08 * E_max)
        ax.set_ylabel(f"UAV {i}\nE [J]")
        ax.grid(alpha=0.3)
    handles = [
        matplotlib.lines.Line2D([], [], color="tab:blue", label="energy spent (5) + monitoring draw"),
        matplotlib.lines.Line2D([], [], color="tab:red", label="E_max"),
        matplotlib.lines.Line2D([], [], color="tab:orange", ls="--", label="E_max - gamma_e (leave on energy)"),
        matplotlib.lines.Line2D([], [], color="tab:red", marker="x", ls="", label="left early on energy"),
        matplotlib.lines.Line2D([], [], color="tab:green", marker="o", ls="", label="left at planned t_e"),
    ]
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{report.scenario}: UAV energy, run {run} of {report.runs} (seed {report.seed}); "
                 f"{report.model.describe()}", fontsize=9)
    top = 1.0 - 0.9 / fig.get_figheight()
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, top + 0.35 / fig.get_figheight()), ncol=3,
               fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, top))
    try:
        return write_figure(fig, path, DPI)
    finally:
        plt.close(fig)


# --------------------------------------------------------------------------------------------------- entry point


def main_simulate(
    scenario_path: str | Path,
    plan_path: str | Path,
    runs: int = 50,
    seed: int = 0,
    out_dir: str | Path | None = None,
    disturbance: Disturbance | None = None,
    replan: ReplanSettings | None = None,
    record_run: int = 0,
    ugv_replan: UgvReplanSettings | None = None,
) -> int:
    """``ptr-mission simulate SCENARIO PLAN [--runs N] [--seed S] [--out DIR] [--record-run R]``: print the table
    (and, with ``out_dir``, write ``out_dir/simulation_energy.png`` and the run record of run ``record_run``,
    ``run.json``, with its report section ``simulation.md`` and viewer ``simulation.html``, all moved into place
    together: :func:`problems.monitoring.run_record.write_run_outputs`). Exit status 0 when no run fails, 1 when
    any does, 2 when the scenario or plan cannot be read or executed (one message on stderr)."""
    try:
        scenario, plan = read_inputs(scenario_path, plan_path)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if isinstance(record_run, bool) or not isinstance(record_run, int) or not 0 <= record_run < max(runs, 1):
        print(f"error: --record-run {record_run}: must be a run, 0 to {runs - 1}", file=sys.stderr)
        return 2
    if out_dir is not None and Path(out_dir).exists() and not Path(out_dir).is_dir():
        print(f"error: --out {out_dir}: exists and is not a folder", file=sys.stderr)
        return 2
    from problems.monitoring.progress import progress_bar

    failed_runs = 0

    def on_run(_run: int, failed: bool) -> None:
        nonlocal failed_runs
        failed_runs += failed
        bar.update(1)
        bar.set_postfix(failed=failed_runs, refresh=False)

    try:
        with progress_bar(total=runs, desc="simulate", unit="run") as bar:
            report = simulate_plan(scenario, plan, runs=runs, seed=seed, on_run=on_run, disturbance=disturbance,
                                   replan=replan, trace_run=record_run, ugv_replan=ugv_replan)
    except SimulationInputError as err:
        print(f"error: {plan_path}: {err}", file=sys.stderr)
        return 2
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(format_simulation(report))
    if out_dir is not None and report.outcomes:
        from problems.monitoring.run_record import write_run_outputs

        written = write_run_outputs(out_dir, scenario, plan, report)
        print(f"Wrote {', '.join(str(p) for p in written)} (run {record_run})")
    return 0 if report.ok else 1
