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

Guess and backup. For a given ``(t_l, T)`` the flight of least energy on the
solver's own mesh (first-order-hold input on ``N`` equal intervals, exact
energy (5)) solves an equality-constrained quadratic program in closed form:
one small linear solve per flight time, shared by every launch time. A search
over ``(t_l, T)`` of these flights, and of flights that weigh the acceleration
more (down to the cubic of least ``|a|^2``), for the least cost (29a) among
those that meet every constraint of (29), gives both PTR's initial guess and,
when PTR does not converge, the backup launch. The backup is certified
everywhere, not only at the nodes: its speed by the same Bezier hull, its
acceleration by its node values (it is piecewise linear), its energy
integrated exactly; and :func:`launch_violations` re-checks all of (29) on a
dense grid before it is used.

Why PTR needed more than the old cubic guess (measured on 24 random launches
from a straight track, ``benchmarks/uav_sorties.py``; 15/24 converged before):
the guess was far off (arrival minutes late, energy a fifth of the budget);
the energy budget is active and the energy is a state that the subproblem sees
linearized, so its curvature (the Hessian of the Lagrangian of (29)) must be
put back with the budget's multiplier, which differs from launch to launch
(:func:`curvature_weight`); with the core's penalty weights (1e3, 1e4) and a
small trust-region weight, Clarabel hit its iteration limit on most
subproblems (``optimal_inaccurate``), so the launch uses lighter exact
penalties (the multipliers are below 1 here) and lets the trust region relax
much further (``LAUNCH_SETTINGS``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr
from problems.monitoring.recovery import SORTIE_SETTINGS, UavTrajectory
from problems.monitoring.uav import UavParameters, energy_augmented_dynamics

#: PTR settings for launches (29): those of the sorties (recovery.py).
LAUNCH_SETTINGS = SORTIE_SETTINGS

#: Least weight of the energy's curvature (s of arrival per unit of energy,
#: times w_t^l; an active budget's multiplier is ~1 / v^2, ~3e-3 here): with
#: 1e-6 Clarabel failed on launches whose budget is not active.
CURVATURE_FLOOR = 1e-4

#: Relative margin of the backup flight inside the speed, acceleration and
#: energy bounds (its own arithmetic is off by far less).
BACKUP_MARGIN = 1e-6

#: Tolerances of :func:`launch_violations` for PTR's solution to be used:
#: start on the UGV (29c) within 1 cm and 1 mm/s, at rest on the target (29d)
#: within 1 mm and 0.1 mm/s, speed (everywhere), acceleration and energy
#: bounds within a relative 1e-6, times within 1 ms.
ACCEPT = {
    "start_position": 1e-2, "start_velocity": 1e-3, "end_position": 1e-3, "end_velocity": 1e-4,
    "node_speed": 1e-6, "speed": 1e-6, "acceleration": 1e-6, "energy": 1e-6, "t_lo": 1e-3, "t_hi": 1e-3,
}

#: The backup's dense re-check (:func:`launch_violations`): every bound met
#: (everywhere, not only at the nodes), the boundary conditions to round-off.
BACKUP_ACCEPT = {
    "start_position": 1e-6, "start_velocity": 1e-8, "end_position": 1e-6, "end_velocity": 1e-8,
    "node_speed": 0.0, "speed": 0.0, "acceleration": 0.0, "energy": 0.0, "t_lo": 0.0, "t_hi": 0.0,
}


def hermite(track_t, track_p, track_v, t, xp=jnp):
    """UGV position and velocity at time ``t`` from samples ``track_t[M]``,
    ``track_p[M, 2]``, ``track_v[M, 2]`` (cubic Hermite; C1; ``xp`` = jnp or np).
    ``t`` may be an array (``[...]`` -> ``[..., 2]``). Times outside the
    samples extrapolate with the end segments' cubics."""
    k = xp.clip(xp.searchsorted(track_t, t, side="right") - 1, 0, track_t.shape[0] - 2)
    t0, t1 = track_t[k], track_t[k + 1]
    h = (t1 - t0)[..., None]
    s = ((t - t0) / (t1 - t0))[..., None]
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


# -- least-energy flights on the solver's mesh ------------------------------------------------------

#: Gauss-Legendre nodes and weights on [0, 1]: three points integrate the
#: quartic |v|^2 of a first-order-hold flight exactly.
_GAUSS_TAU = 0.5 + np.array([-1.0, 0.0, 1.0]) * np.sqrt(15.0) / 10.0
_GAUSS_W = np.array([5.0, 8.0, 5.0]) / 18.0

#: Acceleration weights of the flight families, relative to c1 (inf: the
#: cubic of least integrated |a|^2). Heavier weights trade energy for a lower
#: peak acceleration.
_FAMILIES = (1.0, 4.0, 16.0, 64.0, np.inf)


class _FohFlights:
    """First-order-hold flights of the double integrator (3) on ``N`` equal
    intervals of length ``h``, per axis, as linear maps of
    ``y = (p_0 / h, v_0, h u_0, ..., h u_N)``: in these variables the node
    positions (over ``h``), the node velocities and the quadratic forms of the
    energy (5) do not depend on ``h``. The flights end at rest at the origin
    (the target)."""

    def __init__(self, N: int) -> None:
        n = N + 3
        eye = np.eye(n)
        V = np.zeros((N + 1, n))
        P = np.zeros((N + 1, n))
        V[0, 1] = P[0, 0] = 1.0
        for k in range(N):
            V[k + 1] = V[k] + 0.5 * (eye[2 + k] + eye[3 + k])
            P[k + 1] = P[k] + V[k] + eye[2 + k] / 3 + eye[3 + k] / 6
        w0, w1 = eye[2 : 2 + N][:, None, :], eye[3 : 3 + N][:, None, :]

        def velocity(tau: np.ndarray) -> np.ndarray:  # [N, len(tau), n]: v at tau of every interval
            tau = np.asarray(tau, float)[None, :, None]
            return V[:-1, None, :] + w0 * (tau - tau**2 / 2) + w1 * tau**2 / 2

        g = velocity(_GAUSS_TAU)
        self.Gv = np.einsum("g,kgi,kgj->kij", _GAUSS_W, g, g)  # [N, n, n]: int_0^1 v^2 dtau per interval
        self.Ga = np.zeros((N, n, n))  # int_0^1 (h u)^2 dtau per interval
        for k in range(N):
            i, j = 2 + k, 3 + k
            self.Ga[k, i, i] = self.Ga[k, j, j] = 1.0 / 3.0
            self.Ga[k, i, j] = self.Ga[k, j, i] = 1.0 / 6.0
        # Speed certificate: on each half interval the velocity is a quadratic
        # Bezier curve with control points v(a), v(a) + v'(a) / 4, v(a + 1/2)
        # (v' = dv/dtau), so it stays in their convex hull.
        tau = np.array([0.0, 0.5])
        rate = w0 * (1 - tau[None, :, None]) + w1 * tau[None, :, None]
        rows = np.concatenate([velocity(tau), velocity(tau) + 0.25 * rate], axis=1).reshape(-1, n)
        self.speed_rows = np.vstack([rows, V[-1]])
        self.N, self.V, self.P = N, V, P
        self._Gv, self._Ga = self.Gv.sum(axis=0), self.Ga.sum(axis=0)
        self.C = np.vstack([V[N], P[N]])  # at rest on the target: v_N = 0, p_N = 0

    def gains(self, h: np.ndarray, family: np.ndarray, uav: UavParameters) -> np.ndarray:
        """``Y[..., N + 3, 2]``: ``y = Y (p_0 / h, v_0)`` is the flight of
        ``_FAMILIES[family]`` on intervals of length ``h`` (per axis; ``h`` and
        ``family`` broadcast)."""
        h, family = np.broadcast_arrays(np.asarray(h, float), np.asarray(family, int))
        rho = np.array(_FAMILIES)[family][..., None, None]
        cubic = np.isinf(rho)
        wv = np.where(cubic, 0.0, uav.c2)
        wa = np.where(cubic, 1.0, np.where(cubic, 0.0, rho) * uav.c1 / h[..., None, None] ** 2)
        H = wv * self._Gv + wa * self._Ga
        n = self.N + 3
        kkt = np.zeros((*h.shape, n, n))
        kkt[..., : n - 2, : n - 2] = H[..., 2:, 2:]
        kkt[..., : n - 2, n - 2 :] = self.C[:, 2:].T
        kkt[..., n - 2 :, : n - 2] = self.C[:, 2:]
        rhs = np.concatenate([-H[..., 2:, :2], np.broadcast_to(-self.C[:, :2], (*h.shape, 2, 2))], axis=-2)
        K = np.linalg.solve(kkt, rhs)[..., : n - 2, :]
        return np.concatenate([np.broadcast_to(np.eye(2), (*h.shape, 2, 2)), K], axis=-2)

    def maps(self, h: np.ndarray, family: np.ndarray, uav: UavParameters) -> dict[str, np.ndarray]:
        """What :meth:`measure` needs of the flights of ``_FAMILIES[family]`` on
        intervals ``h`` (broadcast): the energy's form ``S[..., 2, 2]`` (the
        energy of one axis is ``q^T S q``, ``q = (p_0 / h, v_0)``), the speed
        certificate's rows ``R[..., r, 2]`` and the node accelerations
        ``A[..., N + 1, 2]``."""
        h, family = np.broadcast_arrays(np.asarray(h, float), np.asarray(family, int))
        Y = self.gains(h, family, uav)
        hh = h[..., None, None]
        F = uav.c2 * hh * self._Gv + uav.c1 / hh * self._Ga
        return {"S": np.swapaxes(Y, -1, -2) @ F @ Y, "R": self.speed_rows @ Y, "A": Y[..., 2:, :] / hh}

    @staticmethod
    def measure(m: dict[str, np.ndarray], q: np.ndarray) -> dict[str, np.ndarray]:
        """Energy, certified peak speed and peak acceleration of the flights
        ``m`` (see :meth:`maps`) from ``q[..., axis, 2]``, elementwise over the
        broadcast leading shapes (written out: over two components that is
        cheaper than products of stacked small matrices)."""
        qx, qy = q[..., 0, :], q[..., 1, :]

        def sq_norm(M: np.ndarray) -> np.ndarray:  # |M q|^2 summed over the axes: [..., rows]
            a = M[..., 0] * qx[..., 0, None] + M[..., 1] * qx[..., 1, None]
            b = M[..., 0] * qy[..., 0, None] + M[..., 1] * qy[..., 1, None]
            return a * a + b * b

        S = m["S"]
        E = sum(S[..., i, j] * (qx[..., i] * qx[..., j] + qy[..., i] * qy[..., j]) for i in range(2) for j in range(2))
        return {
            "E": E,
            "speed": np.sqrt(np.max(sq_norm(m["R"]), axis=-1)),
            "accel": np.sqrt(np.max(sq_norm(m["A"]), axis=-1)),
        }

    def flight(self, h: float, family: int, q: np.ndarray, uav: UavParameters) -> tuple[np.ndarray, ...]:
        """Node states ``X[N+1, 4]`` (relative to the target), inputs
        ``U[N+1, 2]`` and cumulative energy ``E[N+1]`` of one flight."""
        y = q @ self.gains(np.array(h), np.array(family), uav).T  # [axis, n]
        X = np.column_stack([h * (y @ self.P.T).T, (y @ self.V.T).T])
        U = (y[:, 2:] / h).T
        e = np.einsum("ai,kij,aj->k", y, uav.c2 * h * self.Gv + uav.c1 / h * self.Ga, y)
        return X, U, np.concatenate([[0.0], np.cumsum(e)])


@dataclass(frozen=True)
class _Flight:
    """The flight a search chose: ``X[N+1, 4]`` relative to the target, ``U``,
    ``E``, its cost (29a), its certified peaks, whether it meets every
    constraint (with ``BACKUP_MARGIN``), and the slope ``dE/dT`` of the least
    energy in the flight time at its ``(t_l, T)``."""

    t_l: float
    T: float
    X: np.ndarray
    U: np.ndarray
    E: np.ndarray
    cost: float
    speed: float
    accel: float
    feasible: bool
    slope: float


def _search(
    uav: UavParameters,
    fl: _FohFlights,
    start: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    t_range: tuple[float, float],
    t_hi: float,
    budget: float,
    T_range: tuple[float, float],
    w_time: float,
    w_energy: float,
) -> _Flight:
    """The least-cost flight over launch times in ``t_range``, flight times in
    ``T_range`` and the families: among those that meet every bound with
    ``BACKUP_MARGIN`` if any, else the least infeasible.

    ``start(t_l) -> (p_0, v_0)``, relative to the target. On a grid of launch
    times, every family and a geometric grid of flight times; then, for the
    most promising (launch time, family) pairs, the shortest feasible flight
    time by bisection (the earliest arrival is at the edge of feasibility);
    the same again on finer launch-time grids about the best."""
    N, F = fl.N, len(_FAMILIES)
    lo = 1.0 - BACKUP_MARGIN
    a_lo, a_hi = t_range
    T_lo, T_hi = T_range

    def judge(t_l: np.ndarray, T: np.ndarray, g: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Cost (29a) and the largest relative violation (<= 0: feasible)."""
        late = np.broadcast_to((t_l + T - t_hi) / max(t_hi - a_lo, 1.0), g["E"].shape)
        violation = np.maximum.reduce([
            g["E"] / (lo * budget) - 1.0, g["speed"] / (lo * uav.v_max) - 1.0, g["accel"] / (lo * uav.a_max) - 1.0,
            late, np.zeros_like(late),
        ])
        return w_time * (t_l + T) + w_energy * g["E"], violation

    def start_q(t_l: np.ndarray, h: np.ndarray) -> np.ndarray:  # [..., axis, 2]
        p0, v0 = start(t_l)
        return np.stack(np.broadcast_arrays(p0 / np.asarray(h)[..., None], v0), axis=-1)

    T_grid = np.geomspace(T_lo, max(min(T_hi, t_hi - a_lo), T_lo), 16)
    grid = fl.maps(T_grid[:, None, None] / N, np.arange(F)[None, :, None], uav)  # [nT, F, 1, ...]

    def best_over(t_grid: np.ndarray) -> tuple[float, float, int, float, float]:
        q = start_q(t_grid[None, None, :], T_grid[:, None, None] / N)  # [nT, 1, M, axis, 2]
        cost, viol = judge(t_grid[None, None, :], T_grid[:, None, None], fl.measure(grid, q))  # [nT, F, M]
        idx = np.indices(cost.shape).reshape(3, -1)
        cands = [(cost.ravel(), viol.ravel(), t_grid[idx[2]], T_grid[idx[0]], idx[1])]
        ok = viol <= 0.0
        first = np.argmax(ok, axis=0)  # [F, M]: the first feasible flight time
        has = ok.any(axis=0) & (first > 0)
        if has.any():
            f_i, m_i = np.nonzero(has)
            k = first[f_i, m_i]
            top = np.argsort(cost[k, f_i, m_i])[:30]
            f_i, m_i, k = f_i[top], m_i[top], k[top]
            t_m = t_grid[m_i]
            p0, v0 = start(t_m)
            T_bad, T_good = T_grid[k - 1], T_grid[k]
            for _ in range(10):
                T_mid = np.sqrt(T_bad * T_good)
                g = fl.measure(fl.maps(T_mid / N, f_i, uav), np.stack([p0 * N / T_mid[:, None], v0], axis=-1))
                good = judge(t_m, T_mid, g)[1] <= 0.0
                T_good, T_bad = np.where(good, T_mid, T_good), np.where(good, T_bad, T_mid)
            g = fl.measure(fl.maps(T_good / N, f_i, uav), np.stack([p0 * N / T_good[:, None], v0], axis=-1))
            cands.append((*judge(t_m, T_good, g), t_m, T_good, f_i))
        cost, viol, t_l, T, fam = (np.concatenate([c[j] for c in cands]) for j in range(5))
        key = np.where(viol <= 0.0, cost, np.inf) if np.any(viol <= 0.0) else viol
        i = int(np.argmin(key))
        return float(t_l[i]), float(T[i]), int(fam[i]), float(cost[i]), float(viol[i])

    def better(a: tuple, b: tuple) -> bool:
        if a[4] <= 0.0 or b[4] <= 0.0:
            return a[4] <= 0.0 and (b[4] > 0.0 or a[3] < b[3])
        return a[4] < b[4]

    M = 25
    best = best_over(np.linspace(a_lo, a_hi, M))
    dt = (a_hi - a_lo) / (M - 1)
    for _ in range(2):  # finer launch-time grids about the best
        cand = best_over(np.unique(np.clip(best[0] + dt * np.linspace(-1.0, 1.0, 9), a_lo, a_hi)))
        if better(cand, best):
            best = cand
        dt /= 8
    t_l, T, fam, cost, viol = best
    h = T / N
    q = start_q(np.array(t_l), np.array(h))  # [axis, 2]
    X, U, E = fl.flight(h, fam, q, uav)
    g = fl.measure(fl.maps(np.array(h), np.array(fam), uav), q)
    # The slope of the least energy (family 0) in T: the energy's multiplier
    # in (29) is about -w_t / slope where T trades with the energy.
    h_pm = h * np.array([1.0 - 1e-4, 1.0 + 1e-4])
    E_pm = fl.measure(fl.maps(h_pm, np.zeros(2, int), uav), start_q(np.full(2, t_l), h_pm))["E"]
    return _Flight(t_l, T, X, U, E, cost, float(g["speed"]), float(g["accel"]), viol <= 0.0,
                   float((E_pm[1] - E_pm[0]) / (2e-4 * T)))


def _launch_flight(
    uav: UavParameters,
    N: int,
    c: dict[str, np.ndarray],
    w_time: float = 1.0,
    w_energy: float = 0.0,
    T_range: tuple[float, float] = (1.2, 1200.0),
    t_range: tuple[float, float] | None = None,
    flights: _FohFlights | None = None,
) -> _Flight:
    """The search of the module's docstring for the runtime constants ``c`` of
    (29), launch times in ``t_range`` (default ``[t_lo, t_hi]``)."""
    track_t, track_p, track_v = (np.asarray(c[k], float) for k in ("track_t", "track_p", "track_v"))
    t_lo, t_hi, budget = float(c["t_lo"]), float(c["t_hi"]), float(c["energy_budget"])
    p_m = np.asarray(c["p_m"], float)

    def start(t_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pg, vg = hermite(track_t, track_p, track_v, t_l, xp=np)
        return pg - p_m, vg

    return _search(uav, flights or _FohFlights(N), start, t_range or (t_lo, t_hi), t_hi, budget, T_range,
                   w_time, w_energy)


def _as_guess(f: _Flight) -> ptr.Guess:
    N = f.U.shape[0] - 1
    return ptr.Guess(X=np.column_stack([f.X, f.E]), U=f.U, s=np.full(N, f.T / N), p=np.array([f.t_l]))


def launch_guess(
    uav: UavParameters, N: int, c: dict[str, np.ndarray], w_time: float = 1.0, w_energy: float = 0.0
) -> ptr.Guess:
    """A guess for (29) from the scenario alone (runtime constants ``c``): the
    least-cost flight of least energy on the mesh that meets every constraint,
    else the least infeasible one (see the module's docstring). Exact under
    first-order hold."""
    return _as_guess(_launch_flight(uav, N, c, w_time, w_energy))


def curvature_weight(slope: float, energy: float, budget: float, w_time: float, w_energy: float) -> float:
    """The weight of the energy's curvature in the subproblem of (29), from the guess.

    The subproblem sees the energy (a state) linearized; its curvature about
    the reference, weighted by the energy's multiplier in the Lagrangian of
    (29), restores the second-order model of an SQP step (and vanishes at the
    reference: it changes the steps, not the solution). That multiplier is
    ``w_e^l`` plus the budget's, about ``-w_t^l / (dE/dT)`` when the budget is
    active, with ``dE/dT`` the slope of the least energy in the flight time
    (an arrival later by dT buys -dE/dT dT of energy). Measured: half of it
    leaves PTR wandering along the budget, twice or more makes it crawl; the
    old fixed weight (0.01 s per unit of energy over T_rec / N) was 4 to 40
    times too large for the launches of the benchmark. At least
    ``CURVATURE_FLOOR`` (a budget that is not active needs none, but the cone
    that carries the term is ill-conditioned for vanishing weights).
    """
    w = w_energy
    if energy >= 0.98 * budget and slope < 0:
        w = max(w, -w_time / slope)
    return max(w, CURVATURE_FLOOR * w_time)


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
    ``p_m[2]``, ``t_lo``, ``t_hi``, ``energy_budget``, and ``curvature_inv``,
    the inverse of the energy curvature's weight times the interval length
    (see :func:`curvature_weight`; :class:`LaunchPlanner` sets it per launch).
    """
    if w_time < 0 or w_energy < 0 or w_time + w_energy == 0:
        raise ValueError(f"launch weights must be >= 0 and not both 0, got w_time={w_time}, w_energy={w_energy}")
    L = uav.v_max / uav.alpha
    T_rec = uav.T_rec
    cost_scale = w_time * T_rec + w_energy * uav.gamma_max
    s_bounds = (max_flight_time / N / 1000.0, max_flight_time / N)
    flights = _FohFlights(N)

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
        return _as_guess(_launch_flight(uav, N, c, w_time, w_energy, (N * s_bounds[0], N * s_bounds[1]),
                                        flights=flights))

    def constraints(v):
        X, U = v.X, v.U
        # The energy's curvature about the reference, dt * (c2 |dV|^2 + c1 |dU|^2)
        # weighted (see curvature_weight): a cone t_c * curvature_inv >= |dz|^2,
        # DPP in the runtime weight.
        t_c, y = v.extra["curvature"], v.c["curvature_inv"]
        dz = cp.hstack([
            np.sqrt(uav.c2) * cp.vec(X[:, 2:4] - v.ref.X[:, 2:4], order="C"),
            np.sqrt(uav.c1) * cp.vec(U - v.ref.U, order="C"),
        ])
        return [
            X[0, 4] == 0,
            X[N, 0:4] == 0,  # (29d)
            cp.norm(X[:, 2:4], 2, axis=1) <= uav.v_max,  # (4)
            cp.norm(U, 2, axis=1) <= uav.a_max,
            X[:, 4] >= 0,
            X[N, 4] <= v.c["energy_budget"],
            v.p[0] >= v.c["t_lo"],
            v.p[0] + v.tf <= v.c["t_hi"],
            cp.SOC(t_c + y, cp.hstack([2 * dz, cp.reshape(t_c - y, (1,), order="C")])),
        ]

    def cost(v):  # (29a), normalized, plus the curvature term
        return (w_time * (v.p[0] + v.tf) + w_energy * v.X[N, 4] + v.extra["curvature"]) / cost_scale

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
            "curvature_inv": np.array(1.0 / (max(w_energy, 0.01 * w_time) * T_rec / N)),
        },
        extra_variables={"curvature": ()},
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


def launch_violations(
    uav: UavParameters,
    traj: UavTrajectory,
    track: tuple[np.ndarray, np.ndarray, np.ndarray],
    p_m: np.ndarray,
    t_lo: float,
    t_hi: float,
    budget: float,
    per_interval: int = 64,
) -> dict[str, float]:
    """How far ``traj`` is from meeting each constraint of (29) (<= 0: met).

    From the node times, states and first-order-hold inputs alone: the start
    on the UGV's Hermite track (29c) and the rest on the target (29d) (norms,
    m and m/s), the speed at the nodes and on ``per_interval`` points of every
    interval, the acceleration (piecewise linear: its node values bound it),
    the energy (5) integrated exactly, all relative to their bounds
    (``|v| / v_max - 1``, ...), and ``t_lo - t_l``, ``t_b - t_hi`` (s)."""
    t, X, U = np.asarray(traj.t, float), np.asarray(traj.X, float), np.asarray(traj.U, float)
    pg, vg = hermite(*(np.asarray(a, float) for a in track), t[0], xp=np)
    h = np.diff(t)[:, None, None]
    tau = np.linspace(0.0, 1.0, per_interval + 1)[None, :, None]

    def velocity(tau: np.ndarray) -> np.ndarray:  # [N, len(tau), 2]
        return X[:-1, None, 2:] + h * (U[:-1, None] * tau + (U[1:, None] - U[:-1, None]) * tau**2 / 2)

    gauss = velocity(_GAUSS_TAU[None, :, None])
    a2 = (np.sum(U[:-1] ** 2, 1) + np.sum(U[:-1] * U[1:], 1) + np.sum(U[1:] ** 2, 1)) / 3
    energy = float(np.sum(h[:, 0, 0] * (uav.c2 * np.einsum("g,kg->k", _GAUSS_W, np.sum(gauss**2, -1)) + uav.c1 * a2)))
    return {
        "start_position": float(np.linalg.norm(X[0, :2] - pg)),
        "start_velocity": float(np.linalg.norm(X[0, 2:] - vg)),
        "end_position": float(np.linalg.norm(X[-1, :2] - np.asarray(p_m, float))),
        "end_velocity": float(np.linalg.norm(X[-1, 2:])),
        "node_speed": float(np.max(np.linalg.norm(X[:, 2:], axis=1))) / uav.v_max - 1.0,
        "speed": float(np.max(np.linalg.norm(velocity(tau), axis=-1))) / uav.v_max - 1.0,
        "acceleration": float(np.max(np.linalg.norm(U, axis=1))) / uav.a_max - 1.0,
        "energy": energy / budget - 1.0,
        "t_lo": t_lo - t[0],
        "t_hi": t[-1] - t_hi,
    }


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
        self.flights = _FohFlights(N)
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
        f = _launch_flight(uav, N, constants, self.w_time, self.w_energy, (N * s_lo, N * s_hi), (a_lo, a_hi),
                           self.flights)
        shift = np.concatenate([p_m, np.zeros(2)])
        backup = UavTrajectory(t=f.t_l + np.linspace(0.0, f.T, N + 1), X=f.X + shift, U=f.U, E=f.E)

        def misses(traj: UavTrajectory, tolerances: dict[str, float]) -> dict[str, float]:
            worst = launch_violations(uav, traj, (track_t, track_p, track_v), p_m, float(t_lo), float(t_hi), budget)
            return {k: v for k, v in worst.items() if k in tolerances and not v <= tolerances[k]}  # NaN misses

        if f.feasible and misses(backup, BACKUP_ACCEPT):
            f = dataclasses.replace(f, feasible=False)  # the dense re-check disagrees: not certified
        w = curvature_weight(f.slope, float(f.E[-1]), budget, self.w_time, self.w_energy)
        constants["curvature_inv"] = np.array(1.0 / (w * f.T / N))
        result = self.solver.solve(constants=constants, guess=_as_guess(f))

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
