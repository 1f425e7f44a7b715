"""UAV launch (29): from the moving UGV to the target, arriving as early as it can.

As DESIGN.md reads (29): the launch time ``t_l`` is free in
``[t_lo, t_hi]`` (``t_lo``: the UAV's previous recovery, or T0; ``t_hi``: the
recovery departure from this target), the flight time ``T`` is free, the UAV
starts with the UGV's position and velocity at ``t_l`` (29c) and stops at rest
on the target (29d), under (3), (4) (29b), with energy
``E(t_b) <= E_max - gamma_e - monitor_reserve`` and ``t_b = t_l + T <= t_hi``.
Cost (29a): ``w_t^l t_b + w_e^l E(t_b)``.

The UGV's state at ``t_l`` comes from a cubic Hermite interpolant of its plan
(positions and velocities at ``M`` sample times), differentiable in ``t_l``;
``t_l`` is the problem's static parameter, and the start condition (29c) is a
non-convex equality at node 0 that PTR linearizes. The speed bound (4) holds
at the nodes (a convex constraint) and between them: on each half interval
the first-order-hold velocity is a quadratic Bezier curve, inside the hull of
its control points, whose norms are a per-interval constraint (bilinear in the
interval length and the inputs, linearized). Positions are relative to the
target and the UGV track is a runtime constant of fixed shape, so every launch
of a mission shares one compiled solver.

Guess and backup: :mod:`problems.monitoring.launch.backup` (closed-form
least-energy flights on the solver's mesh, searched over ``(t_l, T)``);
certification: :mod:`problems.monitoring.launch.certify`.

The energy budget is usually active and the energy is a state that the
subproblem sees linearized; its curvature reaches the subproblem through the
core's Hessian of the Lagrangian (the energy row's multiplier carries the
budget's), so the problem adds none of its own.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr
from problems.monitoring.launch.backup import FohFlights, as_guess, launch_flight
from problems.monitoring.launch.certify import ACCEPT, BACKUP_ACCEPT, LaunchConditions, launch_violations
from problems.monitoring.launch.track import hermite
from problems.monitoring.recovery import SORTIE_SETTINGS, UavTrajectory
from problems.monitoring.uav import UavParameters, energy_augmented_dynamics

#: PTR settings for launches (29): those of the sorties (recovery.py).
LAUNCH_SETTINGS = SORTIE_SETTINGS

@dataclass(frozen=True)
class LaunchPlan:
    """One launch sortie (29).

    Attributes:
        trajectory: the flight from ``t_l`` to ``t_b`` (at rest on the target),
            node states and first-order-hold inputs.
        t_l, t_b: launch and arrival times; energy: energy spent by ``t_b``.
        converged: PTR's status (True: it converged).
        message: which flight the plan uses and why.
        iterations: PTR iterations run.
        optimized: True when the trajectory is PTR's solution of (29), False
            when it is the backup flight (see the module's docstring).
        backup: the backup flight (PTR's guess), or None when the search found
            none that meets every constraint.
    """

    trajectory: UavTrajectory
    t_l: float
    t_b: float
    energy: float
    converged: bool
    message: str
    iterations: int
    optimized: bool = False
    backup: UavTrajectory | None = None


def launch_problem(
    uav: UavParameters,
    horizon: float,
    samples: int,
    N: int = 20,
    w_time: float = 1.0,
    w_energy: float = 0.0,
    max_flight_time: float = 1200.0,
) -> ptr.Problem:
    """Problem (29) on ``N`` intervals, for UGV tracks of ``samples`` points and
    launch times within ``[0, horizon]``.

    Runtime constants: ``track_t[M]``, ``track_p[M, 2]``, ``track_v[M, 2]``,
    ``p_m[2]``, ``t_lo``, ``t_hi`` and ``energy_budget``.
    """
    if w_time < 0 or w_energy < 0 or w_time + w_energy == 0:
        raise ValueError(f"launch weights must be >= 0 and not both 0, got w_time={w_time}, w_energy={w_energy}")
    L = uav.v_max / uav.alpha
    T_rec = uav.T_rec
    cost_scale = w_time * T_rec + w_energy * uav.gamma_max
    s_bounds = (max_flight_time / N / 1000.0, max_flight_time / N)
    flights = FohFlights(N)

    dynamics = energy_augmented_dynamics(uav)

    def start_matches_ugv(x, u, p, c):  # (29c)
        pg, vg = hermite(c["track_t"], c["track_p"], c["track_v"], p[0])
        return jnp.concatenate([(x[0:2] - (pg - c["p_m"])) / L, (x[2:4] - vg) / uav.v_max])

    def speed_between_nodes(x, u0, u1, s, p, c):  # (4) on whole intervals
        # The velocity on each half interval is a quadratic Bezier curve; its
        # control points bound it (the end points are nodes, bounded anyway).
        v0 = x[2:4]
        v_half = v0 + s * (3 * u0 + u1) / 8
        points = jnp.stack([v0 + s * u0 / 4, v_half, v_half + s * (u0 + u1) / 8])
        return jnp.sum(points**2, axis=1) / uav.v_max**2 - 1.0

    def guess(c):
        c = {k: np.asarray(v) for k, v in c.items()}
        return as_guess(launch_flight(uav, N, c, w_time, w_energy, (N * s_bounds[0], N * s_bounds[1]),
                                        flights=flights))

    def constraints(v):
        X, U = v.X, v.U
        return [
            X[0, 4] == 0,
            X[N, 0:4] == 0,  # (29d)
            cp.norm(X[:, 2:4], 2, axis=1) <= uav.v_max,  # (4)
            cp.norm(U, 2, axis=1) <= uav.a_max,
            X[:, 4] >= 0,
            X[N, 4] <= v.c["energy_budget"],
            v.p[0] >= v.c["t_lo"],
            v.p[0] + v.tf <= v.c["t_hi"],
        ]

    def cost(v):  # (29a), normalized
        return (w_time * (v.p[0] + v.tf) + w_energy * v.X[N, 4]) / cost_scale

    t = np.linspace(0.0, horizon, samples)
    default_track = {
        "track_t": t,
        "track_p": np.column_stack([10.0 * t, np.zeros(samples)]),
        "track_v": np.column_stack([np.full(samples, 10.0), np.zeros(samples)]),
    }
    return ptr.Problem(
        name="uav_launch",
        nx=5,
        nu=2,
        n_params=1,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=s_bounds,
        p_bounds=(np.array([0.0]), np.array([horizon])),
        constants={
            **default_track,
            "p_m": np.array([0.5 * 10.0 * horizon, 500.0]),
            "t_lo": np.array(0.0),
            "t_hi": np.array(horizon),
            "energy_budget": np.array(uav.energy_max - uav.gamma_max - uav.monitor_reserve),
        },
        convex_constraints=constraints,
        convex_cost=cost,
        nonconvex_constraints=(
            ptr.NonconvexConstraint(
                name="start_at_ugv", fn=start_matches_ugv, nodes=[0], kind=ptr.ConstraintKind.EQUALITY
            ),
            ptr.NonconvexConstraint(name="speed_between_nodes", fn=speed_between_nodes, per_interval=True),
        ),
        scaling=ptr.Scaling(
            x_scale=np.array([L, L, uav.v_max / 2, uav.v_max / 2, uav.gamma_max / 2]),
            x_center=np.array([0.0, 0.0, 0.0, 0.0, uav.gamma_max / 2]),
            u_scale=np.array([uav.a_max / 10, uav.a_max / 10]),
            u_center=np.zeros(2),
            s_scale=max_flight_time / N / 4,
            s_center=max_flight_time / N / 4,
            # The launch time moves over the minutes of a flight, not over the
            # whole mission: scale it like the flight time.
            p_scale=np.array([T_rec / 2]),
            p_center=np.array([horizon / 2]),
        ),
    )


class LaunchPlanner:
    """Plans launch sorties (29) with one compiled PTR solver for all of them,
    and a certified backup flight for when PTR does not converge.

    UGV tracks are resampled to ``samples`` points (the compiled shape) with
    their Hermite interpolant.
    """

    def __init__(
        self,
        uav: UavParameters,
        horizon: float,
        samples: int = 200,
        N: int = 20,
        w_time: float = 1.0,
        w_energy: float = 0.0,
        settings: ptr.Settings | None = None,
    ) -> None:
        self.uav = uav
        self.horizon = float(horizon)
        self.samples = samples
        self.N = N
        self.w_time, self.w_energy = w_time, w_energy
        self.flights = FohFlights(N)
        self.problem = launch_problem(uav, horizon, samples, N, w_time, w_energy)
        self.solver = ptr.Solver(self.problem, settings or LAUNCH_SETTINGS)

    def plan(
        self,
        p_m: np.ndarray,
        track_t: np.ndarray,
        track_p: np.ndarray,
        track_v: np.ndarray,
        t_lo: float,
        t_hi: float,
        gamma: float,
    ) -> LaunchPlan:
        """Launch to target ``p_m`` from the UGV track, within ``[t_lo, t_hi]``,
        leaving ``gamma`` (the return budget) and the monitoring reserve.

        PTR's solution of (29) when it converges, meets every constraint
        (``ACCEPT``) and costs (29a) no more than the backup; else the backup
        flight (``optimized`` False, ``message`` says why). ``ValueError``
        (with the numbers) when there is neither.
        """
        uav, N = self.uav, self.N
        if not t_lo < t_hi:
            raise ValueError(f"launch window is empty: t_lo = {t_lo} >= t_hi = {t_hi}")
        budget = uav.energy_max - gamma - uav.monitor_reserve
        if budget <= 0:
            raise ValueError(f"no launch energy left: E_max - gamma - monitor_reserve = {budget}")
        track_t, track_p, track_v = self._resample(track_t, track_p, track_v)
        a_lo, a_hi = max(float(t_lo), float(track_t[0]), 0.0), min(float(t_hi), float(track_t[-1]), self.horizon)
        if not a_lo < a_hi:
            raise ValueError(
                f"launch window [{t_lo}, {t_hi}] does not meet the UGV track [{track_t[0]}, {track_t[-1]}] "
                f"within the planner's horizon [0, {self.horizon}]"
            )
        p_m = np.asarray(p_m, float)
        constants = {
            "track_t": track_t, "track_p": track_p, "track_v": track_v,
            "p_m": p_m, "t_lo": np.array(float(t_lo)), "t_hi": np.array(float(t_hi)),
            "energy_budget": np.array(budget),
        }
        s_lo, s_hi = self.problem.s_bounds
        f = launch_flight(uav, N, constants, self.w_time, self.w_energy, (N * s_lo, N * s_hi), (a_lo, a_hi),
                           self.flights)
        shift = np.concatenate([p_m, np.zeros(2)])
        backup = UavTrajectory(t=f.t_l + np.linspace(0.0, f.T, N + 1), X=f.X + shift, U=f.U, E=f.E)

        def misses(traj: UavTrajectory, tolerances: LaunchConditions) -> dict[str, float]:
            worst = launch_violations(uav, traj, (track_t, track_p, track_v), p_m, float(t_lo), float(t_hi), budget)
            return worst.beyond(tolerances)  # NaN misses

        if f.feasible and misses(backup, BACKUP_ACCEPT):
            f = dataclasses.replace(f, feasible=False)  # the dense re-check disagrees: not certified
        result = self.solver.solve(constants=constants, guess=as_guess(f))

        t_l = float(result.p[0])
        traj = UavTrajectory(t=t_l + result.t, X=result.X[:, :4] + shift, U=result.U, E=result.X[:, 4])
        energy = float(result.X[-1, 4])
        cost = self.w_time * (t_l + result.tf) + self.w_energy * energy
        if result.converged:
            bad = misses(traj, ACCEPT)
            if not bad and (not f.feasible or cost <= f.cost * (1 + 1e-9)):
                return LaunchPlan(traj, t_l, t_l + result.tf, energy, True,
                                  f"optimized (29): PTR converged in {result.iterations} iterations",
                                  result.iterations, True, backup if f.feasible else None)
            why = (f"PTR converged but its solution misses {', '.join(f'{k} by {v:.3g}' for k, v in bad.items())}"
                   if bad else f"PTR converged to a later arrival (cost {cost:.6g} > {f.cost:.6g})")
        else:
            why = f"PTR did not converge ({result.status.label} after {result.iterations} iterations)"
        if not f.feasible:
            raise ValueError(
                f"no feasible launch to p_m = {p_m.tolist()} within [t_lo, t_hi] = [{t_lo}, {t_hi}]: {why}, "
                f"and the closest backup flight (t_l = {f.t_l:.1f} s, T = {f.T:.1f} s) arrives at "
                f"t_b = {f.t_l + f.T:.1f} s (t_hi {float(t_hi):.1f} s) with energy {f.E[-1]:.1f} (budget "
                f"{budget:.1f}), speed {f.speed:.2f} m/s (v_max {uav.v_max}), acceleration {f.accel:.2f} m/s^2 "
                f"(a_max {uav.a_max})"
            )
        return LaunchPlan(backup, f.t_l, f.t_l + f.T, float(f.E[-1]), result.converged,
                          f"backup: the least-cost certified least-energy flight; {why}",
                          result.iterations, False, backup)

    def _resample(self, track_t: np.ndarray, track_p: np.ndarray, track_v: np.ndarray) -> tuple[np.ndarray, ...]:
        """The track on ``samples`` equally spaced times, from its Hermite interpolant."""
        track_t, track_p, track_v = (np.asarray(a, float) for a in (track_t, track_p, track_v))
        M = track_t.shape[0] if track_t.ndim == 1 else 0
        if M < 2 or track_p.shape != (M, 2) or track_v.shape != (M, 2):
            raise ValueError(
                f"the UGV track needs track_t[M >= 2], track_p[M, 2], track_v[M, 2]; got shapes "
                f"{track_t.shape}, {track_p.shape}, {track_v.shape}"
            )
        if np.any(np.diff(track_t) <= 0):
            raise ValueError("the UGV track's times must increase strictly")
        if track_t.size == self.samples:
            return track_t, track_p, track_v
        t_new = np.linspace(track_t[0], track_t[-1], self.samples)
        p, v = hermite(track_t, track_p, track_v, t_new, xp=np)
        return t_new, p, v
