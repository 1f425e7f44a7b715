"""UGV disturbances for the execution simulation (issue 17, first part): a disturbed
kinematic bicycle (18) driven along its plan by a path-following controller.

    d = Disturbance(speed_lag=2.0, stop_rate=1 / 1800, stop_mean=120.0, heading_drift=2e-3)
    path = PlannedPath.of(flight, scenario)               # the plan's continuous path, once
    runs = drive(path, d, [rng0, rng1, ...])              # the actual trajectories, one per rng

**The plant.** The bicycle (18) ``x = [px, py, theta, v]`` with three disturbances:

* *speed-tracking error*: the drive realizes the controller's acceleration command
  ``a_c`` through a first-order lag of time constant ``speed_lag`` (``d a / dt = (a_c +
  w - a) / speed_lag``; equivalently the speed is the commanded speed ``int a_c dt``
  passed through ``1 / (speed_lag s + 1)``), plus a noise acceleration ``w = speed_noise
  xi_k``, ``xi_k ~ N(0, 1)`` held over consecutive spans of ``noise_period`` seconds;
  ``speed_lag = 0`` is no lag (``a = a_c + w``). The realized acceleration is clipped to
  ``[-a_max, a_max]``, and the speed to ``[0, v_max]`` (19a-b).
* *random stops*: a Poisson process of rate ``stop_rate`` [1/s] over the mission, each stop
  lasting an exponentially distributed time of mean ``stop_mean`` [s]; plus the ``stops``
  given explicitly as ``(start, duration)``. While stopped the drive brakes at ``a_max`` to
  rest and stays there; the controller resumes after.
* *heading drift*: a **bias** per run, ``b ~ N(0, heading_drift^2)`` [rad/m], drawn once:
  ``d theta / dt = v tan(delta) / L + b v`` (a steering misalignment: the heading drifts by
  ``b`` per metre travelled, not at rest).

**The controller**, sampled every ``control_period`` seconds and held in between:

* *path following*: rear-wheel position feedback on the planned path (the rear axle, the
  point (18) moves): from the projection of ``(px, py)`` on the path, its arc length ``s``,
  cross-track error ``e`` (positive left) and heading error ``psi = theta - theta_p(s)``,
  the commanded curvature ``kappa_p(s) cos(psi) / (1 - kappa_p e) - K_PSI psi - K_E e
  sin(psi) / psi`` (Lyapunov function ``K_E e^2 / 2 + psi^2 / 2``, non-increasing in
  arc length), ``delta = atan(L kappa)`` clipped to ``steer_max`` (19b);
* *speed tracking by time*: the speed command ``v_c = clip(v_p(t) + K_S (s_p(t) - s), 0,
  v_max)`` (the plan's speed at that time, plus a catch-up term on the distance behind the
  plan), and the acceleration command ``a_c = clip(a_p(t) + K_V (v_c - v), -a_max, a_max)``.

Undisturbed, the feed-forward terms (the plan's curvature, speed and acceleration) keep
the bicycle on the plan (``tests/problems/monitoring/test_disturbance.py`` states the
tolerance). Integration: classical Runge-Kutta, one step per control period (the inputs are held over it).

Outcomes per run (:class:`ActualUgv`): the arrival at the plan's final position (the first
sampled instant within ``ARRIVAL_RADIUS`` of it with the path covered to within that
distance), the largest lateness ``max over s of t_actual(s - 1 m) - t_plan(s)`` (the first
instants the UGV comes within ``ARRIVAL_RADIUS`` behind arc length ``s`` and its plan reaches
``s``: without the radius, a UGV resting a few centimetres behind a resting plan would count
as late until the plan drives on), and the largest distance from the planned path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from problems.monitoring.bicycle import UgvFlight
from problems.monitoring.scenario import Scenario

ARC_STEP = 0.25  # m, spacing of the path table the controller projects on
ARRIVAL_RADIUS = 1.0  # m
K_E = 0.01  # 1/m^2, cross-track gain of the rear-wheel feedback
K_PSI = 0.18  # 1/m, heading gain (damping 0.9 in arc length)
K_S = 0.2  # 1/s, catch-up gain on the distance behind the plan
K_V = 1.0  # 1/s, speed-loop gain
BRAKE = 2.0  # 1/s, braking gain when stopped (a = -min(a_max, BRAKE v))
SUBSTEPS = 1
EXTRA_TIME = 1200.0  # s driven after T_f + the stops' total before giving up on the arrival


class DisturbanceError(ValueError):
    """A disturbance parameter is out of range: ``key`` names it (the field of :class:`Disturbance`)."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key
        self.message = message


def _nonneg(value: object, key: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0 or (positive and value == 0):
        raise DisturbanceError(key, f"must be a finite number {'>' if positive else '>='} 0, got {value!r}")
    return float(value)


@dataclass(frozen=True, kw_only=True)
class Disturbance:
    """The UGV's disturbances and its controller's rate (module docstring). Units: ``speed_lag`` s,
    ``speed_noise`` m/s^2, ``noise_period`` s, ``stop_rate`` 1/s, ``stop_mean`` s, ``heading_drift``
    rad/m, ``stops`` ``((start s, duration s), ...)``, ``control_period`` s."""

    speed_lag: float = 0.0
    speed_noise: float = 0.0
    noise_period: float = 10.0
    stop_rate: float = 0.0
    stop_mean: float = 60.0
    heading_drift: float = 0.0
    stops: tuple[tuple[float, float], ...] = ()
    control_period: float = 0.2

    def __post_init__(self) -> None:
        for name in ("speed_lag", "speed_noise", "stop_rate", "heading_drift"):
            _nonneg(getattr(self, name), name)
        for name in ("noise_period", "stop_mean", "control_period"):
            _nonneg(getattr(self, name), name, positive=True)
        if self.control_period > 1.0:
            raise DisturbanceError("control_period", f"must be <= 1 s, got {self.control_period!r}")
        if not isinstance(self.stops, tuple):
            raise DisturbanceError("stops", f"must be a tuple of (start, duration) pairs, got {self.stops!r}")
        for i, stop in enumerate(self.stops):
            if not (isinstance(stop, tuple) and len(stop) == 2):
                raise DisturbanceError(f"stops[{i}]", f"must be a (start, duration) pair, got {stop!r}")
            start, duration = stop
            if isinstance(start, bool) or not isinstance(start, (int, float)) or not math.isfinite(start):
                raise DisturbanceError(f"stops[{i}]", f"start must be a finite number, got {start!r}")
            _nonneg(duration, f"stops[{i}]", positive=True)

    @property
    def zero(self) -> bool:
        """No disturbance at all (the controller would still drive)."""
        return (self.speed_lag == 0 and self.speed_noise == 0 and self.stop_rate == 0 and self.heading_drift == 0
                and not self.stops)

    def describe(self) -> str:
        parts = [f"speed lag {self.speed_lag:g} s", f"noise {self.speed_noise:g} m/s^2 per {self.noise_period:g} s",
                 f"stops {self.stop_rate * 3600:g}/h of mean {self.stop_mean:g} s",
                 f"heading drift {self.heading_drift:g} rad/m"]
        if self.stops:
            parts.append("forced stops " + ", ".join(f"{a:g}+{d:g} s" for a, d in self.stops))
        return "UGV disturbance: " + ", ".join(parts)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


# --------------------------------------------------------------------------------------------------- the plan


@dataclass(frozen=True)
class PlannedPath:
    """The plan's continuous path, as the controller reads it.

    By time, on the control grid ``t0 + k dt`` (up to ``T_f``): positions ``P[k]``, speeds
    ``v[k]``, accelerations ``a[k]`` and arc lengths ``s[k]`` (chords summed). By arc length,
    every ``ARC_STEP`` metres: ``X, Y, TH`` (unwrapped heading) and the curvature ``KAPPA =
    tan(delta) / L`` of the plan's steering input."""

    dt: float
    t0: float
    T_f: float
    P: np.ndarray
    v: np.ndarray
    a: np.ndarray
    s: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    TH: np.ndarray
    KAPPA: np.ndarray
    start: np.ndarray  # the plan's state at t0
    wheelbase: float
    v_max: float
    a_max: float
    steer_max: float

    @property
    def length(self) -> float:
        return float(self.s[-1])

    @classmethod
    def of(cls, flight: UgvFlight, scenario: Scenario, dt: float) -> PlannedPath:
        t_nodes, U = flight.t, flight.U
        t0, T_f = float(t_nodes[0]), float(t_nodes[-1])
        n = max(math.ceil((T_f - t0) / dt - 1e-9), 1)
        times = t0 + dt * np.arange(n + 1)
        times[-1] = min(times[-1], T_f)
        k = np.clip(np.searchsorted(t_nodes, times, side="right") - 1, 0, t_nodes.size - 2)
        states = np.empty((times.size, 4))
        for j in np.unique(k):
            sel = k == j
            states[sel] = np.asarray(flight.solutions[j].sol(times[sel]), float).T
        h = t_nodes[k + 1] - t_nodes[k]
        tau = np.clip((times - t_nodes[k]) / h, 0.0, 1.0)[:, None]
        u = (1 - tau) * U[k] + tau * U[k + 1]
        P = states[:, :2]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
        theta = np.unwrap(states[:, 2])
        L = scenario.ugv_wheelbase
        moving = np.concatenate([[True], np.diff(s) > 1e-9])
        s_m = s[moving]
        grid = np.linspace(0.0, s[-1], max(math.ceil(s[-1] / ARC_STEP), 1) + 1)
        return cls(
            dt=dt, t0=t0, T_f=T_f, P=P, v=states[:, 3], a=u[:, 0], s=s,
            X=np.interp(grid, s_m, P[moving, 0]), Y=np.interp(grid, s_m, P[moving, 1]),
            TH=np.interp(grid, s_m, theta[moving]), KAPPA=np.interp(grid, s_m, np.tan(u[moving, 1]) / L),
            start=states[0].copy(), wheelbase=L, v_max=float(scenario.ugv_v_max), a_max=float(scenario.ugv_a_max),
            steer_max=float(scenario.ugv_steer_max),
        )

    def time_reaching(self, arc: np.ndarray) -> np.ndarray:
        """The first instant the plan reaches arc length ``arc`` (``T_f`` beyond its end)."""
        running = np.maximum.accumulate(self.s)
        i = np.minimum(np.searchsorted(running, arc - 1e-9, side="left"), running.size - 1)
        return self.t0 + self.dt * i


# --------------------------------------------------------------------------------------------------- the runs


@dataclass(frozen=True)
class ActualUgv:
    """One run's actual UGV: states ``X[n, 4]`` at the control instants ``t0 + k dt`` and the outcomes."""

    t0: float
    dt: float
    X: np.ndarray
    plan_p: np.ndarray  # the plan's positions on the same grid (held at the end after T_f)
    arrival: float | None
    lateness: float
    deviation: float
    stops: tuple[tuple[float, float], ...]
    heading_bias: float
    #: Arc length [m] of the UGV's projection on the planned path at the same instants (for a forecast).
    arc: np.ndarray | None = None

    def state(self, t: float) -> np.ndarray:
        """The state at ``t`` (linear between control instants)."""
        x = (t - self.t0) / self.dt
        k = int(min(max(math.floor(x), 0), self.X.shape[0] - 2))
        w = min(max(x - k, 0.0), 1.0)
        return (1 - w) * self.X[k] + w * self.X[k + 1]

    def offset(self, t: float) -> np.ndarray:
        """Where the UGV is minus where its plan is at ``t``."""
        x = (t - self.t0) / self.dt
        k = int(min(max(math.floor(x), 0), self.X.shape[0] - 2))
        w = min(max(x - k, 0.0), 1.0)
        return (1 - w) * (self.X[k, :2] - self.plan_p[k]) + w * (self.X[k + 1, :2] - self.plan_p[k + 1])


def draw_stops(d: Disturbance, rng: np.random.Generator, t0: float, t1: float) -> tuple[tuple[float, float], ...]:
    """The forced stops and a Poisson process of rate ``stop_rate`` on ``[t0, t1]``, exponential durations."""
    out = list(d.stops)
    if d.stop_rate > 0:
        t = t0
        while True:
            t += rng.exponential(1.0 / d.stop_rate)
            if t >= t1:
                break
            out.append((float(t), float(rng.exponential(d.stop_mean))))
    return tuple(sorted(out))


def draw_runs(path: PlannedPath, d: Disturbance, rngs: list[np.random.Generator]
              ) -> tuple[list[float], list[tuple[tuple[float, float], ...]], list[np.ndarray]]:
    """Each generator's draws, in this order: the heading bias, the stops and the speed noise."""
    horizon0 = path.T_f - path.t0
    biases, stop_lists, noises = [], [], []
    for rng in rngs:
        biases.append(float(rng.normal(0.0, d.heading_drift)) if d.heading_drift > 0 else 0.0)
        stop_lists.append(draw_stops(d, rng, path.t0, path.T_f))
        stops_total = sum(dur for _a, dur in stop_lists[-1])
        n_noise = math.ceil((horizon0 + stops_total + EXTRA_TIME) / d.noise_period) + 1
        noises.append(d.speed_noise * rng.standard_normal(n_noise) if d.speed_noise > 0 else np.zeros(n_noise))
    return biases, stop_lists, noises


class Driver:
    """The disturbed bicycles of ``R`` runs and their controller (module docstring), stepped one control period
    at a time along a planned path, which :meth:`follow` may replace between two steps (an online re-plan
    of the UGV: the new path starts at the UGV's state then, at a control instant). The control grid is
    ``t0 + k dt`` of the first path; ``record``, ``arcs`` (along the path followed then) and ``devs`` hold
    every step's state, arc length and distance from the path."""

    def __init__(self, path: PlannedPath, d: Disturbance, biases: list[float],
                 stop_lists: list[tuple[tuple[float, float], ...]], noises: list[np.ndarray]) -> None:
        R = len(biases)
        self.d, self.R, self.dt, self.t0 = d, R, path.dt, path.t0
        horizon0 = path.T_f - path.t0
        extra = max((sum(dur for _a, dur in st) for st in stop_lists), default=0.0) + EXTRA_TIME
        self.n_steps = n_steps = math.ceil((horizon0 + extra) / path.dt)
        self.b = np.array(biases)
        self.L, self.v_max, self.a_max, self.steer_max = path.wheelbase, path.v_max, path.a_max, path.steer_max
        self.x = np.tile(path.start, (R, 1)).astype(float)
        self.a_r = np.full(R, float(path.a[0]))
        self.rows = np.arange(R)
        self.window = np.arange(-4, 9)
        self.record = np.empty((n_steps + 1, R, 4))
        self.record[0] = self.x
        self.arcs = np.empty((n_steps + 1, R))
        self.devs = np.empty((n_steps + 1, R))
        self.arrived = np.full(R, -1, dtype=int)
        dt = path.dt
        self.noise_idx_per_step = (np.arange(n_steps + 1) * dt / d.noise_period).astype(int)
        last = self.noise_idx_per_step[-1]
        self.noise_table = np.array([nz[:last + 1] if nz.size > last else np.pad(nz, (0, last + 1 - nz.size))
                                     for nz in noises])
        self.stopped_table = np.zeros((n_steps + 1, R), dtype=bool)
        step_times = path.t0 + dt * np.arange(n_steps + 1)
        for r, st in enumerate(stop_lists):
            for start, dur in st:
                self.stopped_table[(step_times >= start) & (step_times < start + dur), r] = True
        self.follow(path, 0)

    def follow(self, path: PlannedPath, step: int, now: int | None = None) -> None:
        """Follow ``path`` from control step ``step`` on (its ``t0`` is that step's instant). ``now``: the
        current step when it is later (a re-plan adopted after its start): the UGV's projection is then sought
        on the part of the path it can have covered since ``step`` at ``v_max`` (and 10 m more)."""
        self.path, self.k0 = path, int(step)
        self.idx = np.zeros(self.R, dtype=int)
        self.end = np.array([path.X[-1], path.Y[-1]])
        if now is not None and now > step:
            reach = min(int(((now - step) * self.dt * self.v_max + 10.0) / ARC_STEP) + 1, path.X.size)
            d2 = (path.X[None, :reach] - self.x[:, 0:1]) ** 2 + (path.Y[None, :reach] - self.x[:, 1:2]) ** 2
            self.idx = np.argmin(d2, axis=1).astype(int)

    def project(self, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """Arc length, cross-track error, path heading and curvature of the projection of ``p`` on the path."""
        path, R, rows = self.path, self.R, self.rows
        n_arc = path.X.size
        cand = np.clip(self.idx[:, None] + self.window[None, :], 0, n_arc - 1)
        d2 = (path.X[cand] - p[:, 0:1]) ** 2 + (path.Y[cand] - p[:, 1:2]) ** 2
        j = cand[rows, np.argmin(d2, axis=1)]
        # The nearest point on the segments either side of the nearest vertex.
        best_d = np.full(R, np.inf)
        best_i = j.copy()
        best_w = np.zeros(R)
        for lo in (np.maximum(j - 1, 0), j):
            hi = np.minimum(lo + 1, n_arc - 1)
            ax, ay = path.X[lo], path.Y[lo]
            ex, ey = path.X[hi] - ax, path.Y[hi] - ay
            ll = ex * ex + ey * ey
            w = np.where(ll > 0, np.clip(((p[:, 0] - ax) * ex + (p[:, 1] - ay) * ey) / np.where(ll > 0, ll, 1.0),
                                         0.0, 1.0), 0.0)
            fx, fy = ax + w * ex, ay + w * ey
            dd = (p[:, 0] - fx) ** 2 + (p[:, 1] - fy) ** 2
            better = dd < best_d
            best_d = np.where(better, dd, best_d)
            best_i = np.where(better, lo, best_i)
            best_w = np.where(better, w, best_w)
        self.idx = j
        hi = np.minimum(best_i + 1, n_arc - 1)
        th = (1 - best_w) * path.TH[best_i] + best_w * path.TH[hi]
        kap = (1 - best_w) * path.KAPPA[best_i] + best_w * path.KAPPA[hi]
        fx = (1 - best_w) * path.X[best_i] + best_w * path.X[hi]
        fy = (1 - best_w) * path.Y[best_i] + best_w * path.Y[hi]
        e = -(p[:, 0] - fx) * np.sin(th) + (p[:, 1] - fy) * np.cos(th)
        s = (best_i + best_w) * (path.length / max(n_arc - 1, 1))
        return s, e, th, kap

    def _rhs(self, z: np.ndarray, ar: np.ndarray, a_cmd: np.ndarray, tan_delta: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
        lag, a_max, v_max = self.d.speed_lag, self.a_max, self.v_max
        v = z[:, 3]
        acc = np.clip(ar if lag > 0 else a_cmd, -a_max, a_max)
        acc = np.where(((v <= 0) & (acc < 0)) | ((v >= v_max) & (acc > 0)), 0.0, acc)
        dz = np.empty_like(z)
        dz[:, 0] = v * np.cos(z[:, 2])
        dz[:, 1] = v * np.sin(z[:, 2])
        dz[:, 2] = v * (tan_delta / self.L + self.b)
        dz[:, 3] = acc
        dar = (a_cmd - ar) / lag if lag > 0 else np.zeros_like(ar)
        return dz, dar

    def step(self, k: int) -> None:
        """Control step ``k`` (from ``t0 + k dt`` to the next instant)."""
        path, x = self.path, self.x
        L, v_max, a_max, steer_max = self.L, self.v_max, self.a_max, self.steer_max
        s, e, th, kap = self.project(x[:, :2])
        self.arcs[k] = s
        self.devs[k] = np.abs(e)
        n_plan = path.s.size
        kl = k - self.k0
        kp = min(kl, n_plan - 1)
        v_p, a_p, s_p = (path.v[kp], path.a[kp], path.s[kp]) if kl < n_plan else (0.0, 0.0, path.length)
        v = x[:, 3]
        v_c = np.clip(v_p + K_S * (s_p - s), 0.0, v_max)
        a_c = np.clip(a_p + K_V * (v_c - v), -a_max, a_max)
        stopped = self.stopped_table[k]
        a_c = np.where(stopped, -np.minimum(a_max, BRAKE * v), a_c)
        a_c = a_c + self.noise_table[:, self.noise_idx_per_step[k]] * ~stopped
        psi = np.angle(np.exp(1j * (x[:, 2] - th)))
        sinc = np.where(np.abs(psi) > 1e-9, np.sin(psi) / np.where(np.abs(psi) > 1e-9, psi, 1.0), 1.0)
        kappa = kap * np.cos(psi) / np.maximum(1.0 - kap * e, 0.2) - K_PSI * psi - K_E * e * sinc
        delta = np.clip(np.arctan(L * kappa), -steer_max, steer_max)
        end = self.end
        near = (np.hypot(x[:, 0] - end[0], x[:, 1] - end[1]) <= ARRIVAL_RADIUS) & (s >= path.length - ARRIVAL_RADIUS)
        self.arrived = np.where((self.arrived < 0) & near, k, self.arrived)
        tan_delta = np.tan(delta)
        h = self.dt / SUBSTEPS
        a_r = self.a_r
        for _ in range(SUBSTEPS):  # classical Runge-Kutta, inputs held
            k1, q1 = self._rhs(x, a_r, a_c, tan_delta)
            k2, q2 = self._rhs(x + 0.5 * h * k1, a_r + 0.5 * h * q1, a_c, tan_delta)
            k3, q3 = self._rhs(x + 0.5 * h * k2, a_r + 0.5 * h * q2, a_c, tan_delta)
            k4, q4 = self._rhs(x + h * k3, a_r + h * q3, a_c, tan_delta)
            x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
            a_r = a_r + (h / 6) * (q1 + 2 * q2 + 2 * q3 + q4)
            x[:, 3] = np.clip(x[:, 3], 0.0, v_max)
        self.x, self.a_r = x, a_r
        self.record[k + 1] = x

    def finish(self) -> None:
        """The last instant's projection and arrival."""
        x, n_steps, path = self.x, self.n_steps, self.path
        s, e, _th, _kap = self.project(x[:, :2])
        self.arcs[n_steps], self.devs[n_steps] = s, np.abs(e)
        end = self.end
        near = (np.hypot(x[:, 0] - end[0], x[:, 1] - end[1]) <= ARRIVAL_RADIUS) & (s >= path.length - ARRIVAL_RADIUS)
        self.arrived = np.where((self.arrived < 0) & near, n_steps, self.arrived)


def lateness_along(path: PlannedPath, t0: float, dt: float, arcs: np.ndarray, beyond: float | None = None) -> float:
    """The largest lateness [s] of a UGV whose arc lengths along ``path`` at ``t0 + k dt`` are ``arcs``
    (module docstring: the first instants it comes within ``ARRIVAL_RADIUS`` behind each arc length, against
    the plan's); ``beyond``: over the arc lengths from it on only."""
    grid = np.arange(0.0, path.length, ARC_STEP)
    t_plan = path.time_reaching(grid)
    running = np.maximum.accumulate(arcs)
    reach = grid[grid <= running[-1]]
    first = np.searchsorted(running, reach - ARRIVAL_RADIUS - 1e-9, side="left")
    late = t0 + dt * first - t_plan[: reach.size]
    if beyond is not None:  # only the arc lengths the UGV reached after t0
        late = late[reach >= beyond]
    return float(np.max(late)) if late.size else 0.0


def held_plan(path: PlannedPath, n: int) -> np.ndarray:
    """The plan's positions on ``n`` control instants from its ``t0`` (held at the end after ``T_f``)."""
    n_plan = path.s.size
    return np.vstack([path.P, np.repeat(path.P[-1:], n - n_plan, axis=0)]) if n > n_plan else path.P[:n]


def drive(path: PlannedPath, d: Disturbance, rngs: list[np.random.Generator]) -> list[ActualUgv]:
    """Drive one disturbed bicycle per generator along ``path`` (all at once, vectorized over runs).

    Each generator draws, in this order, the heading bias, the stops and the speed noise (:func:`draw_runs`)."""
    biases, stop_lists, noises = draw_runs(path, d, rngs)
    drv = Driver(path, d, biases, stop_lists, noises)
    n_steps, dt = drv.n_steps, path.dt
    for k in range(n_steps):
        drv.step(k)
    drv.finish()
    plan_p = held_plan(path, n_steps + 1)
    out = []
    for r in range(len(rngs)):
        last = drv.arrived[r] if drv.arrived[r] >= 0 else n_steps
        out.append(ActualUgv(
            t0=path.t0, dt=dt, X=drv.record[:, r].copy(), plan_p=plan_p,
            lateness=lateness_along(path, path.t0, dt, drv.arcs[: last + 1, r]),
            arrival=float(path.t0 + dt * drv.arrived[r]) if drv.arrived[r] >= 0 else None,
            deviation=float(np.max(drv.devs[: last + 1, r])), stops=stop_lists[r], heading_bias=biases[r],
            arc=drv.arcs[:, r].copy(),
        ))
    return out


# --------------------------------------------------------------------------------------------------- inputs

#: The scalar parameters and their command-line options.
OPTIONS = {name: "--ugv-" + name.replace("_", "-") for name in
           ("speed_lag", "speed_noise", "noise_period", "stop_rate", "stop_mean", "heading_drift", "control_period")}
STOP_OPTION = "--ugv-stop"


def read_disturbance_file(path: str | Path) -> dict[str, Any]:
    """The parameters of a disturbance TOML file: top-level keys named as :class:`Disturbance`'s fields
    (``stops = [[start, duration], ...]``). Raises :class:`DisturbanceError` naming the file and key."""
    import tomllib

    name = str(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise DisturbanceError(name, "no such disturbance file") from None
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise DisturbanceError(name, f"cannot be read as TOML: {err}") from None
    for key in data:
        if key not in Disturbance.keys():
            raise DisturbanceError(f"{name}: {key}", f"unknown key (known: {', '.join(Disturbance.keys())})")
    if "stops" in data:
        stops = data["stops"]
        if not isinstance(stops, list) or not all(isinstance(p, list) and len(p) == 2 for p in stops):
            raise DisturbanceError(f"{name}: stops", f"must be a list of [start, duration] pairs, got {stops!r}")
        data["stops"] = tuple(tuple(p) for p in stops)
    return data


def parse_stop(text: str) -> tuple[float, float]:
    """``START:DURATION`` (seconds) of ``--ugv-stop``."""
    try:
        start, duration = (float(x) for x in text.split(":"))
    except ValueError:
        raise DisturbanceError(STOP_OPTION, f"must be START:DURATION in seconds, got {text!r}") from None
    return start, duration


def disturbance_from(options: dict[str, Any], stops: list[str] | None, file: str | Path | None) -> Disturbance | None:
    """The disturbance of the command line: the file's parameters (if any), overridden by the options given
    (None values are not given) and the ``--ugv-stop`` list. None when nothing is disturbed (no option, or
    every strength zero: the plan followed perfectly). A bad value raises :class:`DisturbanceError` naming
    the option, or the file and key."""
    values = read_disturbance_file(file) if file is not None else {}
    source = dict.fromkeys(values, f"{file}: ")
    for key, value in options.items():
        if value is not None:
            values[key], source[key] = value, ""
    if stops:
        values["stops"] = tuple(parse_stop(s) for s in stops)
        source["stops"] = ""
    if not values:
        return None
    try:
        d = Disturbance(**values)
    except DisturbanceError as err:
        base = err.key.split("[")[0]
        where = source.get(base, "")
        raise DisturbanceError(f"{where}{err.key}" if where else OPTIONS.get(base, STOP_OPTION), err.message) from None
    except TypeError as err:  # a value of the wrong type in the file (e.g. a string)
        raise DisturbanceError(str(file), str(err)) from None
    return None if d.zero else d
