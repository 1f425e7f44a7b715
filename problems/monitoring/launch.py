"""UAV launch (29): from the moving UGV to the target, arriving as early as it can.

As DESIGN.md reads (29): the launch time ``t_l`` is free in
``[t_lo, t_hi]`` (``t_lo``: the UAV's previous recovery, or T0; ``t_hi``: the
recovery departure from this target), the flight time ``T`` is free, the UAV
starts with the UGV's position and velocity at ``t_l`` and stops at rest on
the target, with energy ``E(t_b) <= E_max - gamma_e - monitor_reserve`` and
``t_b = t_l + T <= t_hi``. Cost (29a): ``w_t^l t_b + w_e^l E(t_b)``.

The UGV's state at ``t_l`` comes from a cubic Hermite interpolant of its plan
(positions and velocities at ``M`` sample times), differentiable in ``t_l``;
``t_l`` is the problem's static parameter, and the start condition is a
non-convex equality at node 0 that PTR linearizes. Positions are relative to
the target and the UGV track is a runtime constant of fixed shape, so every
launch of a mission shares one compiled solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr
from problems.monitoring.recovery import SORTIE_SETTINGS, UavTrajectory
from problems.monitoring.uav import UavParameters, energy_augmented_dynamics, energy_curvature


def hermite(track_t, track_p, track_v, t, xp=jnp):
    """UGV position and velocity at time ``t`` from samples ``track_t[M]``,
    ``track_p[M, 2]``, ``track_v[M, 2]`` (cubic Hermite; C1; ``xp`` = jnp or np).
    Times outside the samples extrapolate with the end segments' cubics."""
    k = xp.clip(xp.searchsorted(track_t, t, side="right") - 1, 0, track_t.shape[0] - 2)
    t0, t1 = track_t[k], track_t[k + 1]
    h = t1 - t0
    s = (t - t0) / h
    p0, p1, v0, v1 = track_p[k], track_p[k + 1], track_v[k], track_v[k + 1]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    p = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
    d00 = (6 * s**2 - 6 * s) / h
    d10 = 3 * s**2 - 4 * s + 1
    d01 = (-6 * s**2 + 6 * s) / h
    d11 = 3 * s**2 - 2 * s
    v = d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1
    return p, v


@dataclass(frozen=True)
class LaunchPlan:
    """One launch sortie: ``trajectory`` from ``t_l`` to ``t_b`` (arrival at the
    target), ``energy`` spent, ``converged`` (PTR's status), ``message``."""

    trajectory: UavTrajectory
    t_l: float
    t_b: float
    energy: float
    converged: bool
    message: str
    iterations: int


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
    ``p_m[2]``, ``t_lo``, ``t_hi``, ``energy_budget``.
    """
    if w_time < 0 or w_energy < 0 or w_time + w_energy == 0:
        raise ValueError(f"launch weights must be >= 0 and not both 0, got w_time={w_time}, w_energy={w_energy}")
    L = uav.v_max / uav.alpha
    T_rec = uav.T_rec
    cost_scale = w_time * T_rec + w_energy * uav.gamma_max

    dynamics = energy_augmented_dynamics(uav)

    def start_matches_ugv(x, u, p, c):
        pg, vg = hermite(c["track_t"], c["track_p"], c["track_v"], p[0])
        return jnp.concatenate([(x[0:2] - (pg - c["p_m"])) / L, (x[2:4] - vg) / uav.v_max])

    def guess(c):
        return launch_guess(uav, N, {k: np.asarray(v) for k, v in c.items()})

    def constraints(v):
        X, U = v.X, v.U
        return [
            X[0, 4] == 0,
            X[N, 0:4] == 0,
            cp.norm(X[:, 2:4], 2, axis=1) <= uav.v_max,
            cp.norm(U, 2, axis=1) <= uav.a_max,
            X[:, 4] >= 0,
            X[N, 4] <= v.c["energy_budget"],
            v.p[0] >= v.c["t_lo"],
            v.p[0] + v.tf <= v.c["t_hi"],
        ]

    # Curvature of the energy about the reference, as a trust-region metric: it
    # vanishes at the reference, so its weight changes the steps, not the
    # solution. With w_e^l = 0 the energy still shapes the problem through its
    # budget, whose multiplier is of the order of 0.01 s of arrival time per
    # unit of energy here; too small a weight (1e-3) leaves the iterates
    # wandering along the budget's boundary, too large (0.1) makes them crawl.
    w_curv = max(w_energy, 0.01 * w_time)

    def cost(v):
        curvature = w_curv * energy_curvature(v, uav, T_rec / N)
        return (w_time * (v.p[0] + v.tf) + w_energy * v.X[N, 4] + curvature) / cost_scale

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
        s_bounds=(max_flight_time / N / 1000.0, max_flight_time / N),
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


def _cubic_flight(p0: np.ndarray, v0: np.ndarray, T: float, tau: np.ndarray) -> tuple[np.ndarray, ...]:
    """Cubic from ``(p0, v0)`` to ``(0, 0)`` in time ``T``: positions, velocities,
    accelerations at normalized times ``tau`` (linear acceleration: exact under FOH)."""
    s = tau[:, None]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    p = h00 * p0 + h10 * T * v0
    v = (6 * s**2 - 6 * s) / T * p0 + (3 * s**2 - 4 * s + 1) * v0
    a = (12 * s - 6) / T**2 * p0 + (6 * s - 4) / T * v0
    return p, v, a


def launch_guess(uav: UavParameters, N: int, c: dict[str, np.ndarray]) -> ptr.Guess:
    """A launch guess from the scenario alone: the earliest arrival over the
    UGV's samples in ``[t_lo, t_hi]`` of a cubic flight at a cruise speed the
    energy budget affords (drag energy ~ c2 v d over a distance d)."""
    track_t, track_p, track_v = c["track_t"], c["track_p"], c["track_v"]
    t_lo, t_hi, budget = float(c["t_lo"]), float(c["t_hi"]), float(c["energy_budget"])
    candidates = np.linspace(t_lo, t_hi, 60)
    best = None
    for t_l in candidates:
        pg, vg = hermite(track_t, track_p, track_v, t_l, xp=np)
        d = float(np.linalg.norm(pg - c["p_m"]))
        v_c = min(0.4 * uav.v_max, 0.4 * budget / (uav.c2 * max(d, 1.0)))
        T = 1.5 * d / v_c + 30.0
        if t_l + T <= t_hi and (best is None or t_l + T < best[0] + best[1]):
            best = (t_l, T, pg, vg)
    if best is None:
        t_l = t_lo
        pg, vg = hermite(track_t, track_p, track_v, t_l, xp=np)
        best = (t_l, max(t_hi - t_lo, 60.0), pg, vg)
    t_l, T, pg, vg = best
    tau = np.linspace(0.0, 1.0, N + 1)
    p, v, a = _cubic_flight(pg - c["p_m"], vg, T, tau)
    rate = uav.c2 * np.sum(v**2, axis=1) + uav.c1 * np.sum(a**2, axis=1)
    E = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * T / N)])
    return ptr.Guess(X=np.column_stack([p, v, E]), U=a, s=np.full(N, T / N), p=np.array([t_l]))


class LaunchPlanner:
    """Plans launch sorties with one compiled PTR solver for all of them.

    UGV tracks are resampled to ``samples`` points (the compiled shape).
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
        self.samples = samples
        self.problem = launch_problem(uav, horizon, samples, N, w_time, w_energy)
        self.solver = ptr.Solver(self.problem, settings or SORTIE_SETTINGS)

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
        leaving ``gamma`` (the return budget) and the monitoring reserve."""
        track_t = np.asarray(track_t, float)
        if track_t.size != self.samples:
            t_new = np.linspace(track_t[0], track_t[-1], self.samples)
            track_p = np.column_stack([np.interp(t_new, track_t, np.asarray(track_p)[:, i]) for i in range(2)])
            track_v = np.column_stack([np.interp(t_new, track_t, np.asarray(track_v)[:, i]) for i in range(2)])
            track_t = t_new
        if not t_lo < t_hi:
            raise ValueError(f"launch window is empty: t_lo = {t_lo} >= t_hi = {t_hi}")
        budget = self.uav.energy_max - gamma - self.uav.monitor_reserve
        if budget <= 0:
            raise ValueError(f"no launch energy left: E_max - gamma - monitor_reserve = {budget}")
        constants = {
            "track_t": track_t, "track_p": np.asarray(track_p, float), "track_v": np.asarray(track_v, float),
            "p_m": np.asarray(p_m, float), "t_lo": np.array(float(t_lo)), "t_hi": np.array(float(t_hi)),
            "energy_budget": np.array(budget),
        }
        result = self.solver.solve(constants=constants)
        t_l = float(result.p[0])
        traj = UavTrajectory(
            t=t_l + result.t,
            X=result.X[:, :4] + np.concatenate([np.asarray(p_m, float), np.zeros(2)]),
            U=result.U,
            E=result.X[:, 4],
        )
        message = "optimized (29)" if result.converged else f"PTR did not converge: {result.status.label}"
        return LaunchPlan(traj, t_l, t_l + result.tf, float(result.X[-1, 4]), result.converged, message,
                          result.iterations)
