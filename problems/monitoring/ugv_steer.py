"""The UGV guess's steering: follow the route, under first-order-hold steering.

Given the speed profile (:mod:`problems.monitoring.ugv_speed`), the guess is
driven segment by segment, a segment being a run of intervals between two
stops (a parked interval, or a node at rest). On a segment from node ``ks`` to
``ke`` the node steering angles ``delta_ks .. delta_ke`` are chosen, and the
states follow from them by integrating (18) (:mod:`problems.monitoring.ugv_flow`):
the guess is dynamically consistent by construction. The steering follows the
route (:mod:`problems.monitoring.route`) in two steps:

1. **Heading fit** (linear least squares, bounded): the heading, as a function
   of arc length, is the integral of a curvature ``tan(delta) / L`` linear
   between the nodes; the node curvatures are fitted so that the heading
   follows the route's direction (the UGV's own heading at the start; at the
   end the final heading, or at a stop the bisector of the directions in and
   out, since a parked UGV cannot turn).
2. **Path fit** (non-linear least squares on the integrated positions, from
   the heading fit): cross-track distance to the route, clearance of the
   obstacles (:func:`chord_clearance`, which keeps every chord between
   neighbouring points ``OBSTACLE_CLEARANCE`` away), the end point (the
   segment's target: the rendezvous point, or the final position and heading),
   and small steering angles.

The final segment then meets the final position and heading to rounding
(Gauss-Newton on its steering, minimum-norm steps, :func:`polish_end`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, lsq_linear

from problems.monitoring.keep_out import CHORD_DEVIATION, frame, piece_bounds
from problems.monitoring.keep_out import chord_clearance as keep_out_chord_clearance
from problems.monitoring.route import arc_lengths, distance_to
from problems.monitoring.scenario import Obstacle
from problems.monitoring.ugv_flow import Trajectory, simulate

#: Points per interval where the path fit measures the path.
FIT_CELLS = 8

#: Scales of the path fit's terms: cross-track distance to the route [m]
#: (weak: the route only says which way round), end point [m] (stops; the
#: final segment ``FINAL_SIGMA``), end heading [rad] (stops: the bisector).
ROUTE_SIGMA = 100.0
END_SIGMA = 1.0
FINAL_SIGMA = 0.1
STOP_HEADING_SIGMA = 0.05
FINAL_HEADING_SIGMA = 1e-2

#: Clearance [m] of the obstacles the path fit asks for, beyond the bound on
#: the path's distance from its chords (the route keeps
#: ``ugv_guess.ROUTE_CLEARANCE``, twice this), and its scale [m].
OBSTACLE_CLEARANCE = 20.0
OBSTACLE_SIGMA = 1.0

@dataclass(frozen=True)
class Ellipse:
    """An obstacle as ``{p : |A (p - c)| <= 1}`` (:func:`keep_out.frame`)."""

    A: np.ndarray
    c: np.ndarray

    @staticmethod
    def of(ob: Obstacle) -> Ellipse:
        return Ellipse(*frame(ob))


def chord_clearance(ell: Ellipse, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """A lower bound [m] on the distance from each chord ``[p, q]`` (``[..., 2]``)
    to the ellipse (negative: the chord may enter it); :func:`keep_out.chord_clearance`."""
    return keep_out_chord_clearance(ell.A, ell.c, p, q)


@dataclass(frozen=True)
class Segment:
    """One run of intervals between stops, nodes ``ks..ke``: what to steer for.

    Attributes:
        route: ``[m, 2]`` the route from the segment's start to its end.
        target: ``[2]`` where the segment should end.
        heading: the heading wanted at the end (final: exact; stop: soft).
        exact: the end must be met to rounding (the final state).
        delta_first: the steering at ``ks`` when an earlier segment fixed it.
        delta_last: the steering at ``ke`` when the next segment starts there
            in motion (a stop at a node, not a parked interval): 0, which
            turns nothing at the stop itself, instead of whatever the end
            heading asked of it, which the next interval (minutes long, in
            motion) would wind round and round with.
        anchors: ``[m, 2]`` where the segment's inner nodes ``anchor_nodes``
            (counted from ``ks``) should be: window nodes the UGV drives
            through (the speed profile's fallback does not park), at their
            places on the route.
    """

    ks: int
    ke: int
    route: np.ndarray
    target: np.ndarray
    heading: float
    exact: bool
    delta_first: float | None
    delta_last: float | None = None
    anchor_nodes: tuple[int, ...] = ()
    anchors: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def _unwrap_to(angle: float, ref: float) -> float:
    return ref + math.remainder(angle - ref, 2 * math.pi)


def heading_fit(
    seg: Segment, x0: np.ndarray, accel: np.ndarray, s: np.ndarray, wheelbase: float, delta_max: float
) -> np.ndarray:
    """Step 1: node steering ``[n + 1]`` whose heading follows the route's direction.

    With ``tan(delta) ~ delta``, the heading at time ``t`` of interval ``k`` is
    ``theta_k + (delta_k I_k(t) + delta_{k+1} K_k(t)) / L`` with
    ``I = int v (1 - t / s)``, ``K = int v t / s`` (the speed is known): linear
    in the node angles. The route's direction is sampled at the arc length
    driven; samples weigh by the length they stand for."""
    n = s.size
    m = 8
    v = x0[3] + np.concatenate([[0.0], np.cumsum(s * 0.5 * (accel[:-1] + accel[1:]))])
    # Sample times (cell midpoints) and the integrals I, K there, by Gauss-Legendre on [0, t].
    xi, w = np.polynomial.legendre.leggauss(6)
    xi, w = 0.5 * (xi + 1), 0.5 * w
    frac = (np.arange(m) + 0.5) / m  # [m]
    ends = np.concatenate([frac, [1.0]])  # samples and the interval's end
    t = s[:, None] * ends[None, :]  # [n, m + 1]
    tq = t[..., None] * xi  # [n, m+1, 6]
    sk = s[:, None, None]
    vq = v[:-1, None, None] + accel[:-1, None, None] * tq + 0.5 * (accel[1:] - accel[:-1])[:, None, None] * tq**2 / sk
    I = (vq * (1 - tq / sk) * w).sum(-1) * t  # [n, m + 1]
    K = (vq * (tq / sk) * w).sum(-1) * t
    vt = v[:-1, None] + accel[:-1, None] * t + 0.5 * (accel[1:] - accel[:-1])[:, None] * t**2 / s[:, None]
    ds = np.abs(vt[:, :m]) * (s[:, None] / m)  # arc length each sample stands for
    seg_len = s * v[:-1] + s * s * (2 * accel[:-1] + accel[1:]) / 6
    sigma0 = np.concatenate([[0.0], np.cumsum(seg_len)])
    drive = sigma0[:-1, None] + np.cumsum(np.concatenate([np.zeros((n, 1)), ds[:, :-1]], axis=1), axis=1) + ds / 2
    total = max(sigma0[-1], 1e-9)
    route = seg.route
    cum = arc_lengths(route)
    scale = cum[-1] / total if cum[-1] > 0 else 1.0
    dirs, prev = [], float(x0[2])
    for a, b in itertools.pairwise(route):
        ang = math.atan2(b[1] - a[1], b[0] - a[0]) if np.linalg.norm(b - a) > 1e-9 else prev
        prev = _unwrap_to(ang, prev)
        dirs.append(prev)
    dirs = np.array(dirs) if dirs else np.array([float(x0[2])])
    L = wheelbase
    rows, rhs, weights = [], [], []
    start_row = np.zeros(n + 1)  # theta_k - theta_0 as a row in the node angles
    for k in range(n):
        for j in range(m):
            r = start_row.copy()
            r[k] += I[k, j] / L
            r[k + 1] += K[k, j] / L
            i = min(max(int(np.searchsorted(cum, drive[k, j] * scale, side="right")) - 1, 0), len(dirs) - 1)
            rows.append(r)
            rhs.append(dirs[i] - x0[2])
            weights.append(math.sqrt(max(ds[k, j], 1e-9) / total))
        start_row = start_row.copy()
        start_row[k] += I[k, m] / L
        start_row[k + 1] += K[k, m] / L
    goal = _unwrap_to(seg.heading, float(dirs[-1]))
    rows.append(start_row)
    rhs.append(goal - x0[2])
    weights.append(10.0 if seg.exact else 1.0)
    A = np.array(rows) * np.array(weights)[:, None]
    b = np.array(rhs) * np.array(weights)
    reg = 1e-3 * np.ones(n + 1)  # off the bounds where the samples do not need them
    A = np.vstack([A, np.diag(reg)])
    b = np.concatenate([b, np.zeros(n + 1)])
    lo, hi = np.full(n + 1, -0.95 * delta_max), np.full(n + 1, 0.95 * delta_max)
    if seg.delta_first is not None:
        lo[0], hi[0] = seg.delta_first - 1e-12, seg.delta_first + 1e-12
    if seg.delta_last is not None:
        lo[-1], hi[-1] = seg.delta_last - 1e-12, seg.delta_last + 1e-12
    return lsq_linear(A, b, bounds=(lo, hi), method="bvls").x


def chord_deviation(traj_v: np.ndarray, accel: np.ndarray, s: np.ndarray, steer: np.ndarray, cells: int,
                    wheelbase: float) -> np.ndarray:
    """``[..., n, cells]``: the bound ``CHORD_DEVIATION l^2 kappa`` on the path's
    distance from the chord between neighbouring points ``tau = j / cells``
    (the keep-out's, :func:`keep_out.piece_bounds`)."""
    length, kappa = piece_bounds(traj_v[..., :-1], accel[..., :-1], accel[..., 1:], steer[..., :-1], steer[..., 1:],
                                 s, cells, wheelbase)
    return CHORD_DEVIATION * length**2 * kappa


def _residuals(
    seg: Segment, traj: Trajectory, accel: np.ndarray, s: np.ndarray, delta: np.ndarray,
    obstacles: list[Ellipse], delta_max: float, wheelbase: float,
) -> np.ndarray:
    """The path fit's residuals for a batch of trajectories ``[B, ...]``."""
    pts = traj.points  # [B, n, J + 1, 2]
    B, _, J1, _ = pts.shape
    inner = pts[:, :, 1:, :].reshape(B, -1, 2)
    cross = distance_to(seg.route, inner.reshape(-1, 2)).reshape(B, -1) / ROUTE_SIGMA
    parts = [cross]
    if obstacles:
        dev = chord_deviation(traj.X[..., 3], accel, s, delta, J1 - 1, wheelbase).reshape(B, -1)
        start, stop = pts[:, :, :-1, :].reshape(B, -1, 2), pts[:, :, 1:, :].reshape(B, -1, 2)
        for ell in obstacles:
            gap = chord_clearance(ell, start, stop) - dev
            parts.append(np.maximum(OBSTACLE_CLEARANCE - gap, 0.0) / OBSTACLE_SIGMA)
    if seg.anchor_nodes:
        parts.append(((traj.X[:, list(seg.anchor_nodes), :2] - seg.anchors) / END_SIGMA).reshape(B, -1))
    end = traj.X[:, -1]
    parts.append((end[:, :2] - seg.target) / (FINAL_SIGMA if seg.exact else END_SIGMA))
    parts.append((end[:, 2:3] - seg.heading) / (FINAL_HEADING_SIGMA if seg.exact else STOP_HEADING_SIGMA))
    parts.append(delta / (3 * delta_max))
    return np.concatenate(parts, axis=1)


def path_fit(
    seg: Segment, x0: np.ndarray, accel: np.ndarray, s: np.ndarray, wheelbase: float, delta_max: float,
    delta_init: np.ndarray, obstacles: list[Ellipse],
) -> np.ndarray:
    """Step 2: refine the node steering on the integrated positions."""
    free = np.ones(delta_init.size, bool)
    if seg.delta_first is not None:
        free[0] = False
    if seg.delta_last is not None:
        free[-1] = False

    def full(z: np.ndarray) -> np.ndarray:
        out = np.broadcast_to(delta_init, (*z.shape[:-1], delta_init.size)).copy()
        out[..., free] = z
        if seg.delta_first is not None:
            out[..., 0] = seg.delta_first
        if seg.delta_last is not None:
            out[..., -1] = seg.delta_last
        return out

    def run(zb: np.ndarray) -> np.ndarray:
        d = full(zb)
        traj = simulate(x0[None], accel[None], d, s[None], wheelbase, FIT_CELLS)
        return _residuals(seg, traj, accel, s, d, obstacles, delta_max, wheelbase)

    def fun(z: np.ndarray) -> np.ndarray:
        return run(z[None])[0]

    def jac(z: np.ndarray) -> np.ndarray:
        h = 1e-8
        zb = np.vstack([z, z + h * np.eye(z.size)])
        r = run(zb)
        return ((r[1:] - r[0]) / h).T

    z0 = np.clip(delta_init[free], -0.97 * delta_max, 0.97 * delta_max)
    if z0.size == 0:
        return full(z0)
    res = least_squares(fun, z0, jac=jac, bounds=(-0.98 * delta_max, 0.98 * delta_max), x_scale="jac",
                        method="dogbox", max_nfev=200, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    return full(res.x)


def length_knob(accel: np.ndarray, s: np.ndarray) -> int:
    """The interval whose duration sets a segment's length without touching its
    speeds elsewhere: the longest cruise interval (no acceleration at either
    end), else the last one (its end acceleration then keeps the end speed)."""
    cruise = np.flatnonzero((accel[:-1] == 0.0) & (accel[1:] == 0.0))
    return int(cruise[np.argmax(s[cruise])]) if cruise.size else s.size - 1


def polish_end(
    seg: Segment, x0: np.ndarray, accel: np.ndarray, s: np.ndarray, wheelbase: float, delta_max: float,
    delta: np.ndarray, a_max: float, iterations: int = 40,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Newton's method with minimum-norm steps (halved until the error falls)
    on the segment's free steering and the duration of its :func:`length_knob`
    (steering cannot move the end along the path), so that its end meets
    ``(target, heading)`` at the same end speed; returns the steering, the
    accelerations, the durations and the remaining error (metres and
    radians, the largest)."""
    free = np.arange(delta.size) if seg.delta_first is None else np.arange(1, delta.size)
    knob = length_knob(accel, s)
    last = knob == s.size - 1 and not (accel[-2] == 0.0 and accel[-1] == 0.0)
    v_end = x0[3] + float(np.sum(s * 0.5 * (accel[:-1] + accel[1:])))
    goal = np.array([*seg.target, seg.heading])
    bound = 0.99 * delta_max

    def unpack(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``z [B, n_free + 1]`` -> steering, accelerations and durations."""
        d = np.broadcast_to(delta, (z.shape[0], delta.size)).copy()
        d[:, free] = z[:, :-1]
        dur = np.broadcast_to(s, (z.shape[0], s.size)).copy()
        dur[:, knob] = z[:, -1]
        acc = np.broadcast_to(accel, (z.shape[0], accel.size)).copy()
        if last:  # keep the end speed with the end acceleration
            v_before = v_end - s[-1] * 0.5 * (accel[-2] + accel[-1])
            acc[:, -1] = 2 * (v_end - v_before) / dur[:, -1] - accel[-2]
        return d, acc, dur

    def ends(z: np.ndarray) -> np.ndarray:
        d, acc, dur = unpack(z)
        return simulate(x0[None], acc, d, dur, wheelbase, FIT_CELLS).X[:, -1, :3] - goal

    z = np.concatenate([delta[free], [s[knob]]])
    # First a least-squares fit that moves the path as little as it can
    # (the Newton steps alone lean on the long intervals and overshoot) ...
    d0, acc0, dur0 = unpack(z[None])
    ref = simulate(x0[None], acc0, d0, dur0, wheelbase, FIT_CELLS).points.reshape(1, -1)
    h = np.concatenate([np.full(free.size, 1e-8), [1e-6 * max(s[knob], 1.0)]])

    def fit(zb: np.ndarray) -> np.ndarray:
        d, acc, dur = unpack(zb)
        traj = simulate(x0[None], acc, d, dur, wheelbase, FIT_CELLS)
        end = traj.X[:, -1, :3] - goal
        return np.concatenate([end[:, :2] / 1e-2, end[:, 2:] / 1e-4,
                               (traj.points.reshape(zb.shape[0], -1) - ref) / 10.0], axis=1)

    lo = np.concatenate([np.full(free.size, -bound), [1.0]])
    hi = np.concatenate([np.full(free.size, bound), [np.inf]])
    res = least_squares(lambda zz: fit(zz[None])[0], np.clip(z, lo, hi), bounds=(lo, hi),
                        jac=lambda zz: ((fit(np.vstack([zz, zz + np.diag(h)]))[1:] - fit(zz[None])) / h[:, None]).T,
                        x_scale="jac", method="dogbox", max_nfev=100)
    z = res.x
    F = ends(z[None])[0]
    # ... then Newton's method for the last digits.
    for _ in range(iterations):
        if np.max(np.abs(F)) < 1e-10:
            break
        E = ends(np.vstack([z, z + np.diag(h)]))
        J = ((E[1:] - E[0]) / h[:, None]).T  # [3, n_free + 1]
        step = -np.linalg.lstsq(J, F, rcond=None)[0]  # minimum norm: leans on the angles that reach far
        t = 1.0
        while t > 1e-6:
            trial = z + t * step
            trial[:-1] = np.clip(trial[:-1], -bound, bound)
            trial[-1] = max(trial[-1], 1.0)
            F_new = ends(trial[None])[0]
            if np.linalg.norm(F_new) < np.linalg.norm(F):
                z, F = trial, F_new
                break
            t *= 0.5
        else:
            break
    d, acc, dur = unpack(z[None])
    if last and abs(acc[0, -1]) > a_max:  # the end acceleration left its bound: keep the segment as it was
        return delta, accel, s, float(np.max(np.abs(ends(np.concatenate([delta[free], [s[knob]]])[None])[0])))
    return d[0], acc[0], dur[0], float(np.max(np.abs(F)))
