"""The launch's closed-form flights: the guess of (29) and its certified backup.

For a given ``(t_l, T)`` the flight of least energy on the solver's own mesh
(first-order-hold input on ``N`` equal intervals, exact energy (5)) solves an
equality-constrained quadratic program in closed form: one small linear solve
per flight time, shared by every launch time (:class:`FohFlights`). A search
over ``(t_l, T)`` of these flights, and of flights that weigh the acceleration
more (down to the cubic of least ``|a|^2``, :data:`FAMILIES`), for the least
cost (29a) among those that meet every constraint of (29) (:func:`search`),
gives both PTR's initial guess and, when PTR does not converge, the backup
launch. The backup is certified everywhere, not only at the nodes: its speed by
a Bezier hull (:class:`FohFlights`), its acceleration by its node values (it is
piecewise linear), its energy integrated exactly; and
:func:`problems.monitoring.launch.certify.launch_violations` re-checks all of
(29) on a dense grid before it is used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import ptr
from problems.monitoring.launch.track import hermite
from problems.monitoring.uav import UavParameters

#: Relative margin of the backup flight inside the speed, acceleration and
#: energy bounds (its own arithmetic is off by far less).
BACKUP_MARGIN = 1e-6

#: Gauss-Legendre nodes and weights on [0, 1]: three points integrate the
#: quartic |v|^2 of a first-order-hold flight exactly.
GAUSS_TAU = 0.5 + np.array([-1.0, 0.0, 1.0]) * np.sqrt(15.0) / 10.0
GAUSS_W = np.array([5.0, 8.0, 5.0]) / 18.0

#: Acceleration weights of the flight families, relative to c1 (inf: the
#: cubic of least integrated |a|^2). Heavier weights trade energy for a lower
#: peak acceleration.
FAMILIES = (1.0, 4.0, 16.0, 64.0, np.inf)


class FohFlights:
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

        g = velocity(GAUSS_TAU)
        self.Gv = np.einsum("g,kgi,kgj->kij", GAUSS_W, g, g)  # [N, n, n]: int_0^1 v^2 dtau per interval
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
        ``FAMILIES[family]`` on intervals of length ``h`` (per axis; ``h`` and
        ``family`` broadcast)."""
        h, family = np.broadcast_arrays(np.asarray(h, float), np.asarray(family, int))
        rho = np.array(FAMILIES)[family][..., None, None]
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

    def maps(self, h: np.ndarray, family: np.ndarray, uav: UavParameters) -> FlightMaps:
        """What :meth:`measure` needs of the flights of ``FAMILIES[family]`` on
        intervals ``h`` (broadcast): the energy's form ``S[..., 2, 2]`` (the
        energy of one axis is ``q^T S q``, ``q = (p_0 / h, v_0)``), the speed
        certificate's rows ``R[..., r, 2]`` and the node accelerations
        ``A[..., N + 1, 2]``."""
        h, family = np.broadcast_arrays(np.asarray(h, float), np.asarray(family, int))
        Y = self.gains(h, family, uav)
        hh = h[..., None, None]
        F = uav.c2 * hh * self._Gv + uav.c1 / hh * self._Ga
        return FlightMaps(S=np.swapaxes(Y, -1, -2) @ F @ Y, R=self.speed_rows @ Y, A=Y[..., 2:, :] / hh)

    @staticmethod
    def measure(m: FlightMaps, q: np.ndarray) -> FlightMeasures:
        """Energy, certified peak speed and peak acceleration of the flights
        ``m`` (see :meth:`maps`) from ``q[..., axis, 2]``, elementwise over the
        broadcast leading shapes (written out: over two components that is
        cheaper than products of stacked small matrices)."""
        qx, qy = q[..., 0, :], q[..., 1, :]

        def sq_norm(M: np.ndarray) -> np.ndarray:  # |M q|^2 summed over the axes: [..., rows]
            a = M[..., 0] * qx[..., 0, None] + M[..., 1] * qx[..., 1, None]
            b = M[..., 0] * qy[..., 0, None] + M[..., 1] * qy[..., 1, None]
            return a * a + b * b

        S = m.S
        E = sum(S[..., i, j] * (qx[..., i] * qx[..., j] + qy[..., i] * qy[..., j]) for i in range(2) for j in range(2))
        return FlightMeasures(E=E, speed=np.sqrt(np.max(sq_norm(m.R), axis=-1)),
                              accel=np.sqrt(np.max(sq_norm(m.A), axis=-1)))

    def flight(self, h: float, family: int, q: np.ndarray, uav: UavParameters) -> tuple[np.ndarray, ...]:
        """Node states ``X[N+1, 4]`` (relative to the target), inputs
        ``U[N+1, 2]`` and cumulative energy ``E[N+1]`` of one flight."""
        y = q @ self.gains(np.array(h), np.array(family), uav).T  # [axis, n]
        X = np.column_stack([h * (y @ self.P.T).T, (y @ self.V.T).T])
        U = (y[:, 2:] / h).T
        e = np.einsum("ai,kij,aj->k", y, uav.c2 * h * self.Gv + uav.c1 / h * self.Ga, y)
        return X, U, np.concatenate([[0.0], np.cumsum(e)])


class FlightMaps(NamedTuple):
    """What :meth:`FohFlights.measure` needs of a set of flights (leading shapes broadcast): the energy's
    form ``S[..., 2, 2]``, the speed certificate's rows ``R[..., r, 2]``, the node accelerations
    ``A[..., N + 1, 2]``."""

    S: np.ndarray
    R: np.ndarray
    A: np.ndarray


class FlightMeasures(NamedTuple):
    """Energy ``E``, certified peak speed and peak acceleration of a set of flights, elementwise."""

    E: np.ndarray
    speed: np.ndarray
    accel: np.ndarray


class _Candidate(NamedTuple):
    """The best flight of one launch-time grid: launch time, flight time, family (index into
    :data:`FAMILIES`), cost (29a) and largest relative violation (<= 0: feasible)."""

    t_l: float
    T: float
    family: int
    cost: float
    violation: float


@dataclass(frozen=True)
class Flight:
    """The flight a search chose: ``X[N+1, 4]`` relative to the target, ``U``,
    ``E``, its cost (29a), its certified peaks, whether it meets every
    constraint (with ``BACKUP_MARGIN``)."""

    t_l: float
    T: float
    X: np.ndarray
    U: np.ndarray
    E: np.ndarray
    cost: float
    speed: float
    accel: float
    feasible: bool


def search(
    uav: UavParameters,
    fl: FohFlights,
    start: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    t_range: tuple[float, float],
    t_hi: float,
    budget: float,
    T_range: tuple[float, float],
    w_time: float,
    w_energy: float,
) -> Flight:
    """The least-cost flight over launch times in ``t_range``, flight times in
    ``T_range`` and the families: among those that meet every bound with
    ``BACKUP_MARGIN`` if any, else the least infeasible.

    ``start(t_l) -> (p_0, v_0)``, relative to the target. On a grid of launch
    times, every family and a geometric grid of flight times; then, for the
    most promising (launch time, family) pairs, the shortest feasible flight
    time by bisection (the earliest arrival is at the edge of feasibility);
    the same again on finer launch-time grids about the best."""
    N, F = fl.N, len(FAMILIES)
    lo = 1.0 - BACKUP_MARGIN
    a_lo, a_hi = t_range
    T_lo, T_hi = T_range

    def judge(t_l: np.ndarray, T: np.ndarray, g: FlightMeasures) -> tuple[np.ndarray, np.ndarray]:
        """Cost (29a) and the largest relative violation (<= 0: feasible)."""
        late = np.broadcast_to((t_l + T - t_hi) / max(t_hi - a_lo, 1.0), g.E.shape)
        violation = np.maximum.reduce([
            g.E / (lo * budget) - 1.0, g.speed / (lo * uav.v_max) - 1.0, g.accel / (lo * uav.a_max) - 1.0,
            late, np.zeros_like(late),
        ])
        return w_time * (t_l + T) + w_energy * g.E, violation

    def start_q(t_l: np.ndarray, h: np.ndarray) -> np.ndarray:  # [..., axis, 2]
        p0, v0 = start(t_l)
        return np.stack(np.broadcast_arrays(p0 / np.asarray(h)[..., None], v0), axis=-1)

    T_grid = np.geomspace(T_lo, max(min(T_hi, t_hi - a_lo), T_lo), 16)
    grid = fl.maps(T_grid[:, None, None] / N, np.arange(F)[None, :, None], uav)  # [nT, F, 1, ...]

    def best_over(t_grid: np.ndarray) -> _Candidate:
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
        return _Candidate(float(t_l[i]), float(T[i]), int(fam[i]), float(cost[i]), float(viol[i]))

    def better(a: _Candidate, b: _Candidate) -> bool:
        """A feasible candidate beats an infeasible one, the cheaper of two feasible ones, the less infeasible."""
        if a.violation <= 0.0 or b.violation <= 0.0:
            return a.violation <= 0.0 and (b.violation > 0.0 or a.cost < b.cost)
        return a.violation < b.violation

    M = 25
    best = best_over(np.linspace(a_lo, a_hi, M))
    dt = (a_hi - a_lo) / (M - 1)
    for _ in range(2):  # finer launch-time grids about the best
        cand = best_over(np.unique(np.clip(best.t_l + dt * np.linspace(-1.0, 1.0, 9), a_lo, a_hi)))
        if better(cand, best):
            best = cand
        dt /= 8
    t_l, T, fam, cost, viol = best
    h = T / N
    q = start_q(np.array(t_l), np.array(h))  # [axis, 2]
    X, U, E = fl.flight(h, fam, q, uav)
    g = fl.measure(fl.maps(np.array(h), np.array(fam), uav), q)
    return Flight(t_l, T, X, U, E, cost, float(g.speed), float(g.accel), viol <= 0.0)


def launch_flight(
    uav: UavParameters,
    N: int,
    c: dict[str, np.ndarray],
    w_time: float = 1.0,
    w_energy: float = 0.0,
    T_range: tuple[float, float] = (1.2, 1200.0),
    t_range: tuple[float, float] | None = None,
    flights: FohFlights | None = None,
) -> Flight:
    """The search of :func:`search` for the runtime constants ``c`` of
    (29), launch times in ``t_range`` (default ``[t_lo, t_hi]``)."""
    track_t, track_p, track_v = (np.asarray(c[k], float) for k in ("track_t", "track_p", "track_v"))
    t_lo, t_hi, budget = float(c["t_lo"]), float(c["t_hi"]), float(c["energy_budget"])
    p_m = np.asarray(c["p_m"], float)

    def start(t_l: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pg, vg = hermite(track_t, track_p, track_v, t_l, xp=np)
        return pg - p_m, vg

    return search(uav, flights or FohFlights(N), start, t_range or (t_lo, t_hi), t_hi, budget, T_range,
                   w_time, w_energy)


def as_guess(f: Flight) -> ptr.Guess:
    N = f.U.shape[0] - 1
    return ptr.Guess(X=np.column_stack([f.X, f.E]), U=f.U, s=np.full(N, f.T / N), p=np.array([f.t_l]))


def launch_guess(
    uav: UavParameters, N: int, c: dict[str, np.ndarray], w_time: float = 1.0, w_energy: float = 0.0
) -> ptr.Guess:
    """A guess for (29) from the scenario alone (runtime constants ``c``): the
    least-cost flight of least energy on the mesh that meets every constraint,
    else the least infeasible one (see :mod:`problems.monitoring.launch.backup`). Exact under
    first-order hold."""
    return as_guess(launch_flight(uav, N, c, w_time, w_energy))
