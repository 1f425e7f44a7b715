"""Online re-planning of the rest of the UGV plan (26) when the disturbed UGV falls behind (issue 17, the UGV
side).

    replanner = UgvReplanner.of(scenario, law, T_f)   # one per process; compiled solvers cached per shape
    attempt = replanner.solve(schedule, t_d, x_d, lateness, free_at)
    attempt.adopted, attempt.schedule, attempt.sorties, attempt.record(...)

**The problem.** At time ``t_d`` the UGV is at ``x_d``, where the plan in force was at ``tau = t_d -
lateness`` (the time the plan passed the UGV's projection on the planned path), inside the plan's interval
``k`` (``t_k <= tau < t_(k+1)``). The rest of (26) has the plan's remaining nodes ``k+1..N`` behind a new
first node (the UGV's state at ``t_d``, the runtime constant ``"x0"``): ``N - k`` intervals, the windows still
to come at their node indices less ``k``, each keeping its R_K constraints (25) and the path's (20) with the
``gamma_e`` already promised (fixed: :class:`problems.monitoring.ugv.RestOfPlan`), its least duration (20),
the obstacles (6), the bounds (19) and the final state, minimizing (26a) (:func:`ugv.ugv_problem` with
``rest``). A window under way is never broken: the simulation re-plans only when no UAV is out nor about to
launch (between one cluster's recoveries and, less the deadline, the next's first launch), so every window is
either over or still to come.

**Warm start.** The remaining plan itself from where the UGV is along it: the nodes ``k+1..N`` and their
inputs, the first interval what is left of the plan's interval ``k`` after ``tau`` (``t_(k+1) - tau``). For a
UGV that has only been held up (a stop) this is the plan delayed by the lateness, which PTR refines in a few
iterations.

**Compiled once per shape.** A solver is built (JAX compilation, the CVXPY subproblem) the first time a shape is
needed: the number of remaining intervals, the remaining windows' node indices, the fixed budgets; then kept
for the process (:attr:`UgvReplanner.solvers`) and reused for every later re-plan of that shape, in this run
and the next; the start state is a runtime constant. Within one plan a shape is the interval ``k`` the re-plan
starts in, so there are at most ``N`` of them (the building cost is logged, ``compile_s``, apart from the solve).

**Checked before adoption** by the code of ``ptr-mission check`` (:mod:`problems.monitoring.check`): the rest's
own dynamics re-integrated (18) from each node, the start state (the UGV's), the final state, the bounds (19)
at the nodes and between them, the obstacles (6) at the nodes and along the path, each remaining window's
duration (20), and its R_K conditions at its nodes (25) and along its path (20) with the promised ``gamma_e``.
Then the sorties of the remaining clusters are re-planned on the new track (recovery (28), then launch (29),
the plan's own solvers; a launch no earlier than the adoption, nor than its UAV's return from its previous
sortie). A re-plan that does not converge, fails a check, or leaves a sortie that cannot be planned is not
adopted: the plan in force is kept.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from problems.monitoring.check import (
    CheckReport,
    _check_ugv,
    _check_windows,
    _ReachableSet,
    _UgvPlan,
    _Window,
)
from problems.monitoring.plan_reader import Leg, TargetSortie
from problems.monitoring.replan import positive_setting
from problems.monitoring.scenario import Scenario

if TYPE_CHECKING:  # ptr (JAX) and the solvers are imported by the first UgvReplanner only
    from problems.monitoring.launch import LaunchPlanner
    from problems.monitoring.reachable import RecoveryLaw
    from problems.monitoring.recovery import RecoveryPlanner

PERIOD = 600.0  # s between the fixed decision times
PERIOD_LATENESS = 2.0  # s behind the plan below which a fixed decision time keeps the plan
LATENESS = 20.0  # s behind the plan that triggers a re-plan
RETRY = 60.0  # s before a lateness re-plan is tried again after one
CHECK_EVERY = 5.0  # s between two looks at the UGV's lateness
DEADLINE = 10.0  # s of wall time within which a re-plan must be solved
LATENCY = 10.0  # s (simulated) from a re-plan's start state to its adoption
SETTLE = 30.0  # s after the adoption before a re-planned launch: the UGV's controller settles on the new plan
HORIZON_MARGIN = 3600.0  # s of launch times beyond the plan's T_f the launch solver (29) allows
CHECK_SAMPLES = 50  # instants per interval where the checker samples the path
MIN_FIRST = 2.0  # s, the least first interval of the warm start


@dataclass(frozen=True, kw_only=True)
class UgvReplanSettings:
    """When the rest of the UGV plan is re-planned (module docstring). Units: seconds."""

    period: float = PERIOD
    period_lateness: float = PERIOD_LATENESS
    lateness: float = LATENESS
    retry: float = RETRY
    check_every: float = CHECK_EVERY
    deadline: float = DEADLINE
    latency: float = LATENCY
    settle: float = SETTLE

    def __post_init__(self) -> None:
        for key in ("period", "period_lateness", "lateness", "retry", "check_every", "deadline", "latency", "settle"):
            positive_setting(getattr(self, key), key, owner="UgvReplanSettings")

    def describe(self) -> str:
        return (f"UGV re-planning: every {self.period:g} s when more than {self.period_lateness:g} s behind the "
                f"plan, and when more than {self.lateness:g} s behind "
                f"(looked at every {self.check_every:g} s, retried after {self.retry:g} s), only while no UAV is "
                f"out; adopted {self.latency:g} s after its start if solved within {self.deadline:g} s, its launches "
                f"{self.settle:g} s later at the earliest")


@dataclass(frozen=True)
class UgvSchedule:
    """The UGV plan in force: nodes ``t[n+1]``, ``X``, ``U`` (absolute times), ``windows`` (cluster index ->
    ``(k1, k2)`` in these nodes; the clusters still in this plan), the promised budgets ``gamma[N_m]`` (J), and
    its sorties (those of its windows; the original plan's: all of them)."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    windows: dict[int, tuple[int, int]]
    gamma: np.ndarray
    sorties: tuple[TargetSortie, ...]

    @property
    def T_f(self) -> float:
        return float(self.t[-1])


@dataclass(frozen=True)
class UgvReplanRecord:
    """One UGV re-plan: the run, the time ``t`` of its start state, ``reason`` (``period``, ``late``), the
    UGV's lateness then [s], wall ``solve_s`` (PTR) and ``compile_s`` (building the solver of a new shape, 0 when
    reused), ``status`` (``adopted`` or why not), PTR's own status and iterations, the remaining intervals, the
    new final time (NaN when none) and the one it replaces."""

    run: int
    t: float
    reason: str
    lateness: float
    solve_s: float
    compile_s: float
    check_s: float
    status: str
    ptr_status: str
    iterations: int
    intervals: int
    T_f: float
    T_f_before: float
    #: Not adopted, and the launches held for it were re-planned on the plan in force instead.
    held: bool = False

    @property
    def adopted(self) -> bool:
        return self.status == "adopted"


@dataclass(frozen=True)
class UgvAttempt:
    """The outcome of :meth:`UgvReplanner.solve`: the new schedule (None when not adopted), status, times."""

    schedule: UgvSchedule | None
    status: str
    ptr_status: str
    solve_s: float
    compile_s: float
    check_s: float
    iterations: int
    intervals: int

    @property
    def adopted(self) -> bool:
        return self.schedule is not None

    def record(self, run: int, t: float, reason: str, lateness: float, before: UgvSchedule,
               held: bool = False) -> UgvReplanRecord:
        return UgvReplanRecord(run=run, t=t, reason=reason, lateness=lateness, solve_s=self.solve_s,
                               compile_s=self.compile_s, check_s=self.check_s, status=self.status,
                               ptr_status=self.ptr_status, iterations=self.iterations, intervals=self.intervals,
                               T_f=self.schedule.T_f if self.schedule is not None else math.nan,
                               T_f_before=before.T_f, held=held)


@dataclass
class _Shape:
    solver: Any  # ptr.Solver
    problem: Any  # ptr.Problem
    scenario: Scenario


@dataclass
class RestOfPlanProblem:
    """The rest of (26) from interval ``k`` of ``schedule``: the rest's scenario, windows and warm start."""

    k: int
    scenario: Scenario
    clusters: tuple[int, ...]  # the original cluster indices still to come, in order
    windows: tuple[tuple[int, int], ...]  # theirs, in the rest's nodes
    guess: Any  # ptr.Guess


def rest_problem(scenario: Scenario, schedule: UgvSchedule, t_d: float, x_d: np.ndarray, tau: float,
                 done: frozenset[int] = frozenset()) -> RestOfPlanProblem | None:
    """The rest's data (module docstring) from the UGV's state ``x_d`` at ``t_d``, where the plan in force was
    at ``tau <= t_d`` (the UGV's progress: ``t_d - tau`` is its lateness); the clusters ``done`` are over. None
    when nothing is left to re-plan (past the last node, no window to come, or a window to come whose first
    node the UGV has already passed)."""
    import ptr

    t, X, U = schedule.t, schedule.X, schedule.U
    tau = float(min(max(tau, t[0]), t_d))
    if not tau < t[-1]:
        return None
    k = int(np.clip(np.searchsorted(t, tau, side="right") - 1, 0, t.size - 2))
    coming = [c for c, _w in sorted(schedule.windows.items(), key=lambda kv: kv[1][0]) if c not in done]
    if not coming or any(schedule.windows[c][0] < k + 1 for c in coming):
        return None
    windows = tuple((schedule.windows[c][0] - k, schedule.windows[c][1] - k) for c in coming)
    clusters = tuple(dataclasses.replace(scenario.clusters[c], index=i, window=w)
                     for i, (c, w) in enumerate(zip(coming, windows, strict=True)))
    rest = dataclasses.replace(scenario, N=t.size - 1 - k, T0=float(t_d), ugv_start=np.asarray(x_d, float).copy(),
                               clusters=clusters)
    h = (tau - t[k]) / (t[k + 1] - t[k])
    u_d = (1 - h) * U[k] + h * U[k + 1]
    # The remaining plan from where the UGV is along it: the same nodes, the first interval what is left of it.
    first = max(float(t[k + 1] - tau), MIN_FIRST)
    guess = ptr.Guess(X=np.vstack([x_d, X[k + 1:]]), U=np.vstack([u_d, U[k + 1:]]),
                      s=np.concatenate([[first], np.diff(t[k + 1:])]), p=np.zeros(0))
    return RestOfPlanProblem(k, rest, tuple(coming), windows, guess)


def check_rest(law: RecoveryLaw, rest: Scenario, t: np.ndarray, X: np.ndarray, U: np.ndarray,
               windows: tuple[tuple[int, int], ...], gamma: np.ndarray,
               samples: int = CHECK_SAMPLES) -> list[str]:
    """The checks of ``ptr-mission check`` on the rest ``(t, X, U)`` of a UGV plan (module docstring), against
    the rest's scenario (its ``T0``, ``N``, start state and remaining clusters). Returns the failures (empty:
    it holds)."""
    report = CheckReport(scenario=rest.name)
    traj = _check_ugv(_UgvPlan(t, X, U), rest, samples, report)
    wins = [_Window(cluster=c.index, targets=tuple(c.target_ids), k1=k1, k2=k2, t1=float(t[k1]), t2=float(t[k2]),
                    gamma=tuple(float(gamma[j]) for j in c.target_ids))
            for c, (k1, k2) in zip(rest.clusters, windows, strict=True)]
    rs = _ReachableSet(K=law.K, P_c=law.P_c, P_e=law.P_e, T_rec=law.T_rec)
    _check_windows(wins, _UgvPlan(t, X, U), traj, rs, rest, samples, report)
    return [str(v) for v in report.violations]


class UgvReplanner:
    """The compiled solvers of the rest of (26), one per shape, and the sortie solvers (28), (29) that re-plan
    the remaining sorties on a new track; one per process and scenario (:meth:`of`)."""

    _cache: ClassVar[dict[tuple, UgvReplanner]] = {}

    def __init__(self, scenario: Scenario, law: RecoveryLaw | None, T_f: float) -> None:
        from problems.monitoring.launch import LaunchPlanner
        from problems.monitoring.mission import recovery_planner
        from problems.monitoring.reachable import recovery_law

        self.scenario = scenario
        self.law = law if law is not None else recovery_law(scenario.uav)
        self.solvers: dict[tuple, _Shape] = {}
        self.recovery: RecoveryPlanner = recovery_planner(scenario, self.law)
        w_tl, w_el = scenario.launch_weights
        self.launch: LaunchPlanner = LaunchPlanner(scenario.uav, horizon=float(T_f) + HORIZON_MARGIN, w_time=w_tl,
                                                   w_energy=w_el)
        self.compile_s = 0.0

    @classmethod
    def of(cls, scenario: Scenario, T_f: float) -> UgvReplanner:
        """The process's UGV replanner for this scenario (built on first use, then reused)."""
        key = (scenario.name, scenario.uav, float(T_f))
        if key not in cls._cache:
            cls._cache[key] = cls(scenario, None, T_f)
        return cls._cache[key]

    def _shape(self, rp: RestOfPlanProblem, gamma: np.ndarray) -> tuple[_Shape, float]:
        import ptr
        from problems.monitoring.ugv import UGV_SETTINGS, RestOfPlan, WindowLayout, ugv_problem
        from problems.monitoring.ugv_guess import DrivenGuess, GuessReport

        key = (rp.scenario.N, rp.windows, rp.clusters, tuple(np.round(gamma, 9)))
        if key in self.solvers:
            return self.solvers[key], 0.0
        start = time.perf_counter()
        layout = WindowLayout(rp.windows, np.zeros((len(rp.windows), 2)))
        driven = DrivenGuess(rp.guess, float(rp.guess.X[-1, 2]), GuessReport(driven=False,
                                                                             reason="the remaining plan"))
        problem = ugv_problem(rp.scenario, self.law, layout, driven=driven,
                              rest=RestOfPlan(np.asarray(gamma, float) / self.scenario.uav.gamma_max))
        shape = _Shape(ptr.Solver(problem, UGV_SETTINGS), problem, rp.scenario)
        self.solvers[key] = shape
        spent = time.perf_counter() - start
        self.compile_s += spent
        return shape, spent

    def solve(self, schedule: UgvSchedule, t_d: float, x_d: np.ndarray, tau: float, done: frozenset[int],
              free_at: dict[int, float], deadline: float, t_adopt: float) -> UgvAttempt:
        """Re-solve the rest of (26) from ``x_d`` at ``t_d`` (module docstring), check it, and re-plan the
        remaining sorties on it (launches from ``t_adopt``; ``free_at``: when each UAV is back from its last
        sortie). Not adopted when PTR does not converge, the solve takes more than ``deadline`` s, a check fails,
        or a sortie cannot be planned."""
        import ptr
        from problems.monitoring.keep_out import with_turn_bound

        rp = rest_problem(self.scenario, schedule, t_d, x_d, tau, done)
        if rp is None:
            return UgvAttempt(None, "nothing to re-plan", "", 0.0, 0.0, 0.0, 0, 0)
        shape, compile_s = self._shape(rp, schedule.gamma)
        guess = ptr.Guess(X=rp.guess.X, U=with_turn_bound(rp.guess.U), s=rp.guess.s,
                          p=np.asarray(schedule.gamma, float) / self.scenario.uav.gamma_max)
        start = time.perf_counter()
        result = shape.solver.solve(constants={"x0": np.asarray(x_d, float)}, guess=guess)
        solve_s = time.perf_counter() - start
        n = rp.scenario.N

        def failed(status: str, check_s: float = 0.0) -> UgvAttempt:
            return UgvAttempt(None, status, result.status.label, solve_s, compile_s, check_s, result.iterations, n)

        if not result.converged:
            return failed(f"not converged ({result.status.label})")
        if solve_s > deadline:
            return failed(f"late ({solve_s:.1f} s > {deadline:g} s)")
        t = float(t_d) + np.concatenate([[0.0], np.cumsum(np.diff(np.asarray(result.t, float)))])
        X, U = np.asarray(result.X, float), np.asarray(result.U, float)[:, :2]  # (a, delta): not the turn bound
        start = time.perf_counter()
        problems = check_rest(self.law, rp.scenario, t, X, U, rp.windows, schedule.gamma)
        check_s = time.perf_counter() - start
        if problems:
            return failed(f"check: {problems[0]}" + (f" (and {len(problems) - 1} more)" if len(problems) > 1
                                                     else ""), check_s)
        windows = dict(zip(rp.clusters, rp.windows, strict=True))
        try:
            sorties = self.plan_sorties(t, X, U, windows, schedule, free_at, t_adopt)
        except ValueError as err:
            return failed(f"sorties: {err}", check_s)
        new = UgvSchedule(t, X, U, windows, schedule.gamma, sorties)
        return UgvAttempt(new, "adopted", result.status.label, solve_s, compile_s, check_s, result.iterations, n)

    def replan_sorties(self, schedule: UgvSchedule, done: frozenset[int], free_at: dict[int, float],
                       t_adopt: float) -> UgvSchedule | None:
        """The plan in force with the sorties of its clusters still to come re-planned from ``t_adopt`` (launches
        held while a re-plan was solved, which was not adopted); None when one cannot be planned."""
        windows = {c: w for c, w in schedule.windows.items() if c not in done}
        try:
            sorties = self.plan_sorties(schedule.t, schedule.X, schedule.U, windows, schedule, free_at, t_adopt)
        except ValueError:
            return None
        return UgvSchedule(schedule.t, schedule.X, schedule.U, windows, schedule.gamma, sorties)

    def plan_sorties(self, t: np.ndarray, X: np.ndarray, U: np.ndarray, windows: dict[int, tuple[int, int]],
                     schedule: UgvSchedule, free_at: dict[int, float], t_adopt: float) -> tuple[TargetSortie, ...]:
        """The remaining clusters' sorties on the new track (recovery (28), then launch (29), as
        :class:`problems.monitoring.mission.SortiePlanner` plans them), in the plan's sortie order; raises
        ``ValueError`` naming the target when one cannot be planned."""
        from problems.monitoring.mission import SortiePlanner, SortieTask, UgvPlan

        ugv = UgvPlan(t, X, U, tuple(windows.values()), schedule.gamma, None, 0.0,  # type: ignore[arg-type]
                      self.scenario.ugv_wheelbase)
        planner = SortiePlanner(self.scenario, self.law, ugv, recovery=self.recovery, launch=self.launch)
        free = dict(free_at)
        out = []
        for old in sorted((s for s in schedule.sorties if s.cluster in windows), key=lambda s: s.index):
            k2 = windows[old.cluster][1]
            task = SortieTask(old.uav, old.target, old.cluster, np.asarray(old.p_m, float), X[k2, :2].copy(),
                              float(t[k2]), float(old.gamma), max(float(free.get(old.uav, t_adopt)), t_adopt))
            try:
                s = planner.plan(task)
            except ValueError as err:
                raise ValueError(f"target {old.target} (cluster {old.cluster}, UAV {old.uav}): {err}") from None
            free[old.uav] = float(t[k2])
            lau, rec = s.launch, s.recovery
            out.append(TargetSortie(
                index=old.index, uav=old.uav, target=old.target, cluster=old.cluster, t_l=float(lau.t_l),
                t_b=float(lau.t_b), t_e=float(rec.t_e), t_r=float(rec.t_r),
                launch=Leg(lau.trajectory.t, lau.trajectory.X, lau.trajectory.U, float(lau.energy)),
                recovery=Leg(rec.trajectory.t, rec.trajectory.X, rec.trajectory.U, float(rec.energy)),
                p_m=np.asarray(old.p_m, float), gamma=float(old.gamma)))
        return tuple(out)


@dataclass
class UgvSegment:
    """A span of a run under one UGV plan: from ``t_start`` (the plan's start; the run's ``T0`` for the
    original), the plan, and the control step the UGV switched to it."""

    t_start: float
    schedule: UgvSchedule
    step: int
    extra: dict = field(default_factory=dict)
