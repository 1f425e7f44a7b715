"""Where the disturbed UGV will be: its current state and lateness propagated along the rest of its plan
(issue 17, online re-planning).

    where = forecast(path, actual, times, until)   # [n, 2]: from the state at times[i], the position at until[i]

The forecast knows what the UGV itself knows at ``times[i]``: its state (position, speed) and its progress
along the planned path (the arc length of its projection, ``ActualUgv.arc``), and the path-following
controller of :mod:`problems.monitoring.disturbance` that drives it. It does *not* know the disturbances to
come (the noise, the stops, the heading bias), so it propagates the controller's speed loop without them:
along the path, the arc length ``s`` and the speed ``v`` under ``v_c = clip(v_p(t) + K_S (s_p(t) - s), 0,
v_max)`` and ``a = clip(a_p(t) + K_V (v_c - v), -a_max, a_max)`` (the controller's own law, with the plan's
``v_p, a_p, s_p`` at each control instant; no lag), exactly integrated for the held ``a`` over each control
period (the speed kept in ``[0, v_max]``). A UGV that is late catches up at the speed its controller allows;
one that is stopped is assumed to drive on at once. The position is the path's point at the forecast arc
length, plus the UGV's current offset from its own projection (the cross-track error, held: the
controller removes it slowly, over hundreds of metres).

The propagation is vectorized over the forecasts (one row each), so the forecasts of a whole run are one
call; rows end at their own ``until``.
"""

from __future__ import annotations

import math

import numpy as np

from problems.monitoring.disturbance import K_S, K_V, ActualUgv, PlannedPath


def path_point(path: PlannedPath, s: np.ndarray) -> np.ndarray:
    """The planned path's point ``[n, 2]`` at arc lengths ``s`` (the controller's arc table, linear between)."""
    grid = np.linspace(0.0, path.length, path.X.size)
    return np.column_stack([np.interp(s, grid, path.X), np.interp(s, grid, path.Y)])


def forecast(path: PlannedPath, actual: ActualUgv, times: np.ndarray, until: np.ndarray) -> np.ndarray:
    """The UGV's forecast positions ``[n, 2]`` at ``until[i]``, from its state at ``times[i]`` (the last control
    instant at or before it): the module docstring's propagation. ``until[i] >= times[i]``."""
    if actual.arc is None:
        raise ValueError("forecast: the ActualUgv has no arc lengths (drive() records them)")
    times = np.asarray(times, float)
    until = np.asarray(until, float)
    dt = path.dt
    k0 = np.clip(np.floor((times - actual.t0) / dt + 1e-9).astype(int), 0, actual.X.shape[0] - 1)
    t_k = actual.t0 + dt * k0
    s = actual.arc[k0].astype(float)
    v = actual.X[k0, 3].astype(float)
    lateral = actual.X[k0, :2] - path_point(path, s)
    left = np.maximum(until - t_k, 0.0)
    n_plan = path.s.size
    v_max, a_max = path.v_max, path.a_max
    steps = math.ceil(float(left.max(initial=0.0)) / dt - 1e-9)
    for step in range(steps):
        h = np.clip(left - step * dt, 0.0, dt)
        kp = k0 + step
        inside = kp < n_plan
        kc = np.minimum(kp, n_plan - 1)
        v_p = np.where(inside, path.v[kc], 0.0)
        a_p = np.where(inside, path.a[kc], 0.0)
        s_p = np.where(inside, path.s[kc], path.length)
        v_c = np.clip(v_p + K_S * (s_p - s), 0.0, v_max)
        a = np.clip(a_p + K_V * (v_c - v), -a_max, a_max)
        # The held a over h, the speed stopping at 0 or v_max: the distance in closed form.
        v_end = np.clip(v + a * h, 0.0, v_max)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_sat = np.where(a != 0.0, np.clip((v_end - v) / a, 0.0, h), h)
        s = s + v * t_sat + 0.5 * a * t_sat * t_sat + v_end * (h - t_sat)
        v = v_end
    s = np.clip(s, 0.0, path.length)
    return path_point(path, s) + lateral
