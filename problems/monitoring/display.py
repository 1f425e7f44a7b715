"""Trajectories thinned for display, never for the plan.

The viewer (:mod:`problems.monitoring.viewer`) moves the UGV along its
integrated path (18) between *knots*: a subset of the dense integration's
samples, with position and velocity, joined by cubic Hermite interpolation
(:func:`hermite`, which the page's script evaluates the same way). The knots
are chosen greedily (:func:`thin_hermite`) so that the interpolation passes
within ``tol`` metres of every dense sample; each interval of the UGV mesh is
thinned on its own, so its two ends (the node it starts from and where its
integration ends) are always knots.
"""

from __future__ import annotations

import numpy as np

#: Largest distance [m] between the displayed and the integrated UGV, at the dense samples.
DISPLAY_TOL = 0.05


def hermite(t0: float, p0: np.ndarray, v0: np.ndarray, t1: float, p1: np.ndarray, v1: np.ndarray,
            times: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation ``[K, d]`` at ``times`` in ``[t0, t1]`` of positions ``p`` with
    derivatives ``v`` at both ends."""
    h = t1 - t0
    s = ((np.asarray(times, float) - t0) / h)[:, None]
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0
            + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1)


def _fits(t: np.ndarray, p: np.ndarray, v: np.ndarray, i: int, j: int, tol: float) -> bool:
    if j <= i + 1:
        return True
    inner = slice(i + 1, j)
    q = hermite(t[i], p[i], v[i], t[j], p[j], v[j], t[inner])
    return bool(np.max(np.linalg.norm(q - p[inner], axis=1)) <= tol)


def thin_hermite(t: np.ndarray, p: np.ndarray, v: np.ndarray, tol: float = DISPLAY_TOL) -> np.ndarray:
    """Indices of knots among the samples ``(t [M], p [M, d], v [M, d])`` (``t`` strictly increasing)
    such that the Hermite interpolation between consecutive knots is within ``tol`` of every sample;
    the first and last samples are knots."""
    t, p, v = np.asarray(t, float), np.asarray(p, float), np.asarray(v, float)
    n = t.size
    if n <= 2:
        return np.arange(n)
    keep, i = [0], 0
    while i < n - 1:
        # grow the step while it fits, then bisect between the last fit and the first miss
        step, good = 1, i + 1
        while good < n - 1 and _fits(t, p, v, i, min(i + 2 * step, n - 1), tol):
            good = min(i + 2 * step, n - 1)
            step *= 2
        lo, hi = good, min(i + 2 * step, n - 1)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if _fits(t, p, v, i, mid, tol):
                lo = mid
            else:
                hi = mid
        keep.append(lo)
        i = lo
    return np.asarray(keep)


def hermite_at(t: np.ndarray, p: np.ndarray, v: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Evaluate knots ``(t, p, v)`` at ``times`` as the page does: the last knot with ``t <= time``
    (at a repeated time, the later knot) and the next one; clipped to the ends."""
    t, p, v = np.asarray(t, float), np.asarray(p, float), np.asarray(v, float)
    times = np.clip(np.atleast_1d(np.asarray(times, float)), t[0], t[-1])
    out = np.empty((times.size, p.shape[1]))
    idx = np.searchsorted(t, times, side="right") - 1
    for n, (time, i) in enumerate(zip(times, idx, strict=True)):
        if i >= t.size - 1:
            out[n] = p[-1]
        else:
            out[n] = hermite(t[i], p[i], v[i], t[i + 1], p[i + 1], v[i + 1], np.array([time]))[0]
    return out
