"""Online re-planning of a UAV's recovery (issue 17): the recovery problem (28) re-solved during the
station keeping, toward where the disturbed UGV will really be at ``t_r``.

    replanner = Replanner.of(scenario)          # the compiled solver (28), one per process
    attempt = replanner.solve(p_now, p_goal, gamma=..., cap=..., spent=..., guess=previous)
    attempt.adopted, attempt.leg, attempt.record(...)

:func:`problems.monitoring.simulate.simulate_plan` with ``replan=ReplanSettings()`` uses it as follows
(docs/mission.md, "Online re-planning"):

* **Forecast.** Every ``ReplanSettings.period`` seconds from ``t_b`` (and when the UAV stops monitoring on
  energy), the UAV reads the UGV's forecast position at ``t_r``
  (:func:`problems.monitoring.ugv_forecast.forecast`).
* **Trigger.** When it is more than ``trigger`` metres from the point its current recovery ends at (at first
  the plan's ``p_g(t_r)``), it re-solves (28) from its actual state (on station, at rest) to the forecast: the
  compiled solver of the plan (:func:`problems.monitoring.mission.recovery_planner`, built once per process
  and reused, never rebuilt), with the energy cap ``min(gamma_e - reserve, E_(27))`` (the plan's budget,
  less the reserve, and never more than the linear law (27) spends), warm-started from the last adopted
  re-plan. If that does not converge, once more with the cap ``min(E_(27), E_max - E_spent - reserve)``
  (more than the budget, when the forecast asks for it and the battery has it).
* **Check before adoption.** A solution is adopted only if it converged within ``deadline`` seconds of wall
  time ("in time"), fits the time left (``T <= t_r - t``), and passes the checks of ``ptr-mission check``
  on its flight: its first-order-hold inputs flown from the UAV's state by the checker's own integration
  (:func:`problems.monitoring.check.fly_leg`, SciPy, tight tolerances), ``V_c(x(t_r) - (p_goal, 0)) <=
  epsilon``, ``|v| <= v_max`` and ``|a| <= a_max`` at its points (4), and ``E_spent + E <= E_max``.
* **Decision.** The UAV stops monitoring when its spent energy reaches ``E_max - B``, with ``B`` the budget
  of its current recovery: ``gamma_e`` for the plan's (as without re-planning), ``E + reserve`` for an
  adopted re-plan of energy ``E`` (at least ``gamma_e`` when the cap was the budget's), ``E_(27) +
  reserve`` for the law (27). It leaves at ``t_r - T`` (``t_r - T_rec`` for the law), keeping station (at rest:
  no flight energy, Remark 2) in between; the last re-plan runs ``guard`` seconds before that departure.
* **Fallback.** When no re-solve is adopted and at least ``T_rec`` is left before ``t_r``, the linear law
  (27) toward the forecast (budget ``E_(27) + reserve``); later, the current recovery is kept.
* **In flight** the UAV tracks its recovery and, when the forecast moves more than ``deadband`` metres
  from the point it aims at, shifts the reference toward it by the move beyond the deadband
  (:meth:`simulate._Flyer.track_leg`'s offset), so that it aims within ``deadband`` of the forecast; within
  the deadband it does not chase the UGV (the rendezvous check allows 1 m; chasing costs ~20 J per metre).

``reserve`` covers what the re-plan's own energy does not: the tracking of the flown recovery and its
corrections in flight. Its default (``RESERVE``, 30 J) comes from trial runs of the reference plan in the
``noise`` and ``lag+noise+stops`` settings of benchmarks/README.md section 14: with 20 J, the flown returns
used 3-25 J of it and two of 36 sorties went over; ``DEADBAND`` (0.25 m) from the same runs, where 0.75 m
and 0.5 m left recoveries up to 1.4 % over epsilon at the 1 m slack (section 19 measures the defaults).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from problems.monitoring.check import fly_leg
from problems.monitoring.scenario import Scenario

if TYPE_CHECKING:  # ptr (JAX) and the solvers are imported by the first Replanner only
    from problems.monitoring.reachable import RecoveryLaw
    from problems.monitoring.recovery import RecoveryPlanner

RESERVE = 30.0  # J
PERIOD = 10.0  # s
TRIGGER = 2.0  # m
TRIGGER_COMMIT = 0.25  # m
DEADBAND = 0.25  # m
GUARD = 5.0  # s
DEADLINE = 3.0  # s of wall time
BOUND_REL = 1e-6


def positive_setting(value: object, key: str, zero: bool = False, owner: str = "ReplanSettings") -> float:
    """``value`` as a float when it is a finite number > 0 (``zero``: >= 0), else a ValueError naming ``owner.key``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0 or (value == 0 and not zero):
        raise ValueError(f"{owner}.{key} must be a finite number {'>=' if zero else '>'} 0, got {value!r}")
    return float(value)


@dataclass(frozen=True, kw_only=True)
class ReplanSettings:
    """The re-planning's parameters (module docstring). Units: ``reserve`` J; ``period``, ``guard``,
    ``deadline`` s; ``trigger``, ``deadband`` m."""

    reserve: float = RESERVE
    period: float = PERIOD
    trigger: float = TRIGGER
    trigger_commit: float = TRIGGER_COMMIT
    deadband: float = DEADBAND
    guard: float = GUARD
    deadline: float = DEADLINE

    def __post_init__(self) -> None:
        for key in ("reserve", "trigger", "trigger_commit", "deadband", "guard"):
            positive_setting(getattr(self, key), key, zero=True)
        for key in ("period", "deadline"):
            positive_setting(getattr(self, key), key)

    def describe(self) -> str:
        return (f"re-planning: every {self.period:g} s when the forecast moves > {self.trigger:g} m (> "
                f"{self.trigger_commit:g} m when the UAV stops monitoring and before it leaves), reserve "
                f"{self.reserve:g} J, last {self.guard:g} s before departure, in flight beyond {self.deadband:g} m, "
                f"in time = converged within {self.deadline:g} s")


@dataclass(frozen=True)
class ReplanRecord:
    """One re-plan: the run, sortie, target and UAV; the simulated time ``t``; ``reason`` (``period``,
    ``energy``: the UAV stopped monitoring, ``departure``: the last one before it leaves); wall ``solve_s``
    (every solve of the attempt); ``status``: ``adopted`` or why not (``not converged (...)``, ``late``, ``too
    long``, ``check: ...``; ``given up: ...`` when the sortie has spent more than E_max, :attr:`given_up`),
    ``fallback`` when the law (27) was taken instead; the PTR iterations; ``moved``
    [m]: how far the forecast was from the current recovery's end; ``energy`` and ``T`` of the adopted
    solution (NaN when none); ``goal``: the forecast it aimed at (the UGV's position at ``t_r``)."""

    run: int
    sortie: int
    target: int
    uav: int
    t: float
    reason: str
    solve_s: float
    status: str
    fallback: bool
    iterations: int
    moved: float
    energy: float
    T: float
    goal: tuple[float, float] = (math.nan, math.nan)

    @property
    def adopted(self) -> bool:
        return self.status == "adopted"

    @property
    def given_up(self) -> bool:
        """Not a solve: the sortie was already over E_max, so no re-plan could end it within E_max; logged once,
        after which that sortie is not re-planned again."""
        return self.status.startswith("given up")


@dataclass(frozen=True)
class ReplanLeg:
    """An adopted recovery: absolute times ``t`` (ending at ``t_r``), states ``X[:, 4]``, FOH inputs ``U``,
    its energy (the checker's integration), the goal point, the raw PTR solution (for a warm start)."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    energy: float
    goal: np.ndarray
    solution: Any  # ptr.Guess

    @property
    def T(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class Attempt:
    """The outcome of :meth:`Replanner.solve`: the leg (None when not adopted), status, wall time, iterations."""

    leg: ReplanLeg | None
    status: str
    solve_s: float
    iterations: int

    @property
    def adopted(self) -> bool:
        return self.leg is not None


class Replanner:
    """The compiled recovery solver (28) of a scenario's UAV and the checks of a re-plan."""

    _cache: ClassVar[dict[tuple, Replanner]] = {}

    def __init__(self, scenario: Scenario, law: RecoveryLaw | None = None) -> None:
        from problems.monitoring.mission import recovery_planner
        from problems.monitoring.reachable import recovery_law

        self.uav = scenario.uav
        self.law = law if law is not None else recovery_law(scenario.uav)
        self.planner: RecoveryPlanner = recovery_planner(scenario, self.law)
        # One solve now, so that the traces and compilations of the first call are not counted as a re-plan's time.
        L = self.uav.v_max / self.uav.alpha
        self.planner.solver.solve(constants={"dp0": np.array([L / 2, 0.0]), "energy_cap": np.array(self.uav.gamma_max)})
        self.solves = 0

    @classmethod
    def of(cls, scenario: Scenario) -> Replanner:
        """The process's replanner for this UAV and recovery weights (compiled on first use, then reused)."""
        key = (scenario.uav, tuple(scenario.recovery_weights))
        if key not in cls._cache:
            cls._cache[key] = cls(scenario)
        return cls._cache[key]

    def linear_energy(self, p_now: np.ndarray, goal: np.ndarray) -> float:
        """``E_(27)``: what the linear law spends from ``(p_now, 0)`` toward ``(goal, 0)`` over ``T_rec``."""
        from problems.monitoring.recovery import linear_recovery_energy

        return linear_recovery_energy(self.law, p_now, goal)

    def solve(self, p_now: np.ndarray, goal: np.ndarray, t_now: float, t_r: float, caps: list[float],
              spent: float, deadline: float, guess: Any = None) -> Attempt:
        """Re-solve (28) from ``(p_now, 0)`` at ``t_now`` to ``(goal, 0)`` at ``t_r``, trying the energy
        ``caps`` in turn; the first converged solution that passes :meth:`check` is adopted. ``guess``: a
        previous adopted solution (``ReplanLeg.solution``) to warm-start from."""
        import ptr

        total_s, iterations, status = 0.0, 0, "no cap"
        p_now, goal = np.asarray(p_now, float), np.asarray(goal, float)
        for cap in caps:
            if not cap > 0:
                continue
            start = time.perf_counter()
            result = self.planner.solver.solve(constants={"dp0": p_now - goal, "energy_cap": np.array(float(cap))},
                                               guess=_shifted(guess, p_now - goal))
            total_s += time.perf_counter() - start
            self.solves += 1
            iterations += result.iterations
            if not result.converged:
                status = f"not converged ({result.status.label})"
                continue
            if total_s > deadline:
                return Attempt(None, f"late ({total_s:.2f} s > {deadline:g} s)", total_s, iterations)
            T = float(result.tf)
            if not T <= t_r - t_now + 1e-9:
                status = f"too long (T = {T:.1f} s > {t_r - t_now:.1f} s left)"
                continue
            t = t_r - T + np.asarray(result.t, float)
            X = np.asarray(result.X[:, :4], float) + np.concatenate([goal, [0.0, 0.0]])
            U = np.asarray(result.U, float)
            failed, energy = self.check(t, X, U, goal, spent)
            if failed:
                status = f"check: {failed}"
                continue
            solution = ptr.Guess(X=np.asarray(result.X, float), U=U, s=np.full(self.planner.problem.N, T /
                                 self.planner.problem.N), p=np.zeros(0))
            return Attempt(ReplanLeg(t, X, U, energy, goal.copy(), solution), "adopted", total_s, iterations)
        return Attempt(None, status, total_s, iterations)

    def check(self, t: np.ndarray, X: np.ndarray, U: np.ndarray, goal: np.ndarray, spent: float) -> tuple[str, float]:
        """The end conditions of a recovery, on its inputs flown by the checker's integration from ``X[0]``:
        ``V_c <= epsilon`` at ``t_r``, the envelope (4) at its points, ``spent + E <= E_max``. Returns
        ``("", E)`` when it holds, else the first failure and E."""
        uav, law = self.uav, self.law
        Y, E = fly_leg(t, X[0], U, uav.c1, uav.c2)
        energy = float(E[-1])
        dx = Y[-1] - np.concatenate([goal, [0.0, 0.0]])
        vc = float(dx @ law.P_c @ dx)
        if not vc <= uav.epsilon * (1 + BOUND_REL):
            return f"V_c = {vc:.3g} > epsilon = {uav.epsilon:g}", energy
        speed = float(np.max(np.linalg.norm(Y[:, 2:], axis=1)))
        accel = float(np.max(np.linalg.norm(U, axis=1)))
        if not speed <= uav.v_max * (1 + BOUND_REL):
            return f"|v| = {speed:.6g} > v_max", energy
        if not accel <= uav.a_max * (1 + BOUND_REL):
            return f"|a| = {accel:.6g} > a_max", energy
        if not spent + energy <= uav.energy_max:
            return f"energy {spent:.1f} + {energy:.1f} > E_max = {uav.energy_max:g}", energy
        return "", energy


def _shifted(guess: Any, dp0: np.ndarray) -> Any:
    """A previous solution as the guess for a new start ``dp0``: its positions moved by the change of start,
    fading linearly to none at the end (the goal is the origin in both)."""
    if guess is None:
        return None
    import ptr

    X = np.array(guess.X, float)
    n = X.shape[0]
    X[:, :2] += np.outer(np.linspace(1.0, 0.0, n), np.asarray(dp0, float) - X[0, :2])
    return ptr.Guess(X=X, U=np.array(guess.U, float), s=np.array(guess.s, float), p=np.array(guess.p, float))
