"""Affine scaling of the decision variables, ``z = scale * z_hat + center``.

The subproblem works in scaled variables so that every component is O(1); the
trust region and the convergence test measure the scaled step. Scales come from
finite bounds (midpoint and half-width), else from the initial guess's range,
unless the plugin's :class:`ptr.problem.Scaling` hints fix them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ptr.problem import Guess, Problem, TimeMode


class AffineScaling(NamedTuple):
    """Scale and center per component: ``x = x_scale * x_hat + x_center``."""

    x_scale: np.ndarray
    x_center: np.ndarray
    u_scale: np.ndarray
    u_center: np.ndarray
    s_scale: float
    s_center: float
    p_scale: np.ndarray
    p_center: np.ndarray

    def to_scaled(
        self, X: np.ndarray, U: np.ndarray, s: np.ndarray, p: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(X, U, s, p)`` in physical units -> ``(Xh, Uh, sh, ph)`` scaled."""
        return (
            (np.asarray(X, float) - self.x_center) / self.x_scale,
            (np.asarray(U, float) - self.u_center) / self.u_scale,
            (np.asarray(s, float) - self.s_center) / self.s_scale,
            (np.asarray(p, float) - self.p_center) / self.p_scale if np.size(p) else np.zeros(0),
        )

    def from_scaled(
        self, Xh: np.ndarray, Uh: np.ndarray, sh: np.ndarray, ph: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(Xh, Uh, sh, ph)`` scaled -> ``(X, U, s, p)`` in physical units."""
        return (
            np.asarray(Xh, float) * self.x_scale + self.x_center,
            np.asarray(Uh, float) * self.u_scale + self.u_center,
            np.asarray(sh, float) * self.s_scale + self.s_center,
            np.asarray(ph, float) * self.p_scale + self.p_center if np.size(ph) else np.zeros(0),
        )


def _component_scaling(
    n: int,
    bounds: tuple | None,
    samples: np.ndarray,
    scale_hint: object,
    center_hint: object,
) -> tuple[np.ndarray, np.ndarray]:
    """Scale and center of ``n`` components (samples: ``[m, n]`` guess values)."""
    scale = np.ones(n)
    center = np.zeros(n)
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    if bounds is not None:
        # Bounds may vary per node: take the loosest over nodes.
        lo_b = np.broadcast_to(np.asarray(bounds[0], dtype=float), (max(len(samples), 1), n))
        hi_b = np.broadcast_to(np.asarray(bounds[1], dtype=float), (max(len(samples), 1), n))
        lo = lo_b.min(axis=0)
        hi = hi_b.max(axis=0)
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    center[finite] = 0.5 * (lo[finite] + hi[finite])
    scale[finite] = 0.5 * (hi[finite] - lo[finite])
    if samples.size:
        smin, smax = samples.min(axis=0), samples.max(axis=0)
        rest = ~finite
        center[rest] = 0.5 * (smin[rest] + smax[rest])
        scale[rest] = np.maximum(0.5 * (smax[rest] - smin[rest]), 1.0)
    if scale_hint is not None:
        scale = np.broadcast_to(np.asarray(scale_hint, dtype=float), (n,)).copy()
    if center_hint is not None:
        center = np.broadcast_to(np.asarray(center_hint, dtype=float), (n,)).copy()
    if np.any(~np.isfinite(scale)) or np.any(scale <= 0):
        raise ValueError(f"scaling: scales must be finite and > 0, got {scale}")
    return scale, center


def make_scaling(problem: Problem, guess: Guess) -> AffineScaling:
    """Derive the scaling of ``problem`` from its bounds, hints and guess."""
    hints = problem.scaling
    x_scale, x_center = _component_scaling(
        problem.nx, problem.x_bounds, np.asarray(guess.X), hints.x_scale, hints.x_center
    )
    u_scale, u_center = _component_scaling(
        problem.nu, problem.u_bounds, np.asarray(guess.U), hints.u_scale, hints.u_center
    )
    if problem.time_mode is TimeMode.FIXED:
        s_scale, s_center = problem.final_time / problem.N, 0.0
    else:
        lo, hi = problem.s_bounds
        s_scale, s_center = 0.5 * (hi - lo), 0.5 * (hi + lo)
    if hints.s_scale is not None:
        s_scale = float(hints.s_scale)
    if hints.s_center is not None:
        s_center = float(hints.s_center)
    if problem.n_params:
        p_scale, p_center = _component_scaling(
            problem.n_params,
            problem.p_bounds,
            np.asarray(guess.p).reshape(1, -1),
            hints.p_scale,
            hints.p_center,
        )
    else:
        p_scale, p_center = np.ones(0), np.zeros(0)
    return AffineScaling(x_scale, x_center, u_scale, u_center, float(s_scale), float(s_center), p_scale, p_center)
