"""The kinematic bicycle (18) under first-order-hold inputs, by quadrature.

    p_x' = v cos(theta), p_y' = v sin(theta), theta' = v tan(delta) / L, v' = a   (18)

On an interval of duration ``s`` with ``a`` and ``delta`` linear in time, the
system is a cascade: the speed is a known quadratic in time, the heading the
integral of ``v tan(delta) / L`` (no state in it), and the position the
integral of ``v (cos theta, sin theta)``. This module evaluates those
integrals with composite Gauss-Legendre rules (the heading at the position
rule's nodes by a nested rule), to about machine precision for the smooth
integrands of (18), vectorized over any leading batch dimensions. Every
interval is computed in its own frame (heading 0, origin 0) and the chain of
intervals composed afterwards, so a whole trajectory (and every finite
difference of it) is one batch of array operations.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Cells of the composite rule per interval, and Gauss-Legendre nodes per cell.
CELLS = 8
ORDER = 6

_XI, _W = np.polynomial.legendre.leggauss(ORDER)
_XI = 0.5 * (_XI + 1.0)  # nodes on [0, 1]
_W = 0.5 * _W


class LocalFlow(NamedTuple):
    """One interval's motion in its own frame (heading 0 and origin 0 at its
    start), at ``tau = j / cells``, ``j = 0..cells``: the heading change
    ``heading[..., cells + 1]`` and the displacement ``position[..., cells + 1, 2]``."""

    heading: np.ndarray
    position: np.ndarray


def speed(v0, a0, a1, s, tau):
    """``v(tau) = v0 + s a0 tau + s (a1 - a0) tau^2 / 2`` (broadcast over ``tau``'s last axis)."""
    v0, a0, a1, s = (np.asarray(z, float)[..., None] for z in (v0, a0, a1, s))
    return v0 + s * a0 * tau + 0.5 * s * (a1 - a0) * tau**2


def local_flow(v0, a0, a1, d0, d1, s, wheelbase: float, cells: int = CELLS) -> LocalFlow:
    """The motion over one interval (arguments broadcast together): start
    speed ``v0``, accelerations ``a0 -> a1``, steering ``d0 -> d1``, duration ``s``."""
    v0, a0, a1, d0, d1, s = np.broadcast_arrays(*(np.asarray(z, float) for z in (v0, a0, a1, d0, d1, s)))
    h = 1.0 / cells
    starts = np.arange(cells) * h  # [J]

    def omega(tau):  # d theta / d tau at tau[m]
        delta = d0[..., None] + (d1 - d0)[..., None] * tau
        return s[..., None] * speed(v0, a0, a1, s, tau) * np.tan(delta) / wheelbase

    nodes = (starts[:, None] + h * _XI[None, :]).reshape(-1)  # [J * G]
    cell_int = (omega(nodes).reshape(*s.shape, cells, ORDER) * _W).sum(-1) * h  # [..., J]
    heading = np.concatenate([np.zeros((*s.shape, 1)), np.cumsum(cell_int, axis=-1)], axis=-1)  # [..., J+1]
    # The heading at each node of the position rule, from its cell's start by a nested rule.
    inner = (starts[:, None, None] + h * _XI[None, :, None] * _XI[None, None, :]).reshape(-1)  # [J * G * G]
    part = (omega(inner).reshape(*s.shape, cells, ORDER, ORDER) * _W).sum(-1) * h * _XI  # [..., J, G]
    theta = heading[..., :-1, None] + part  # [..., J, G]
    vel = s[..., None, None] * speed(v0, a0, a1, s, nodes).reshape(*s.shape, cells, ORDER)
    cell_pos = np.stack([(vel * np.cos(theta) * _W).sum(-1) * h, (vel * np.sin(theta) * _W).sum(-1) * h], axis=-1)
    position = np.concatenate([np.zeros((*s.shape, 1, 2)), np.cumsum(cell_pos, axis=-2)], axis=-2)
    return LocalFlow(heading, position)


def rotate(angle, vec):
    """``R(angle) vec`` for ``vec[..., 2]`` (``angle`` broadcast against ``vec[..., 0]``)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * vec[..., 0] - s * vec[..., 1], s * vec[..., 0] + c * vec[..., 1]], axis=-1)


class Trajectory(NamedTuple):
    """A chain of intervals from one state: node states ``X[..., n + 1, 4]``
    and the positions ``points[..., n, cells + 1, 2]`` and headings
    ``headings[..., n, cells + 1]`` at ``tau = j / cells`` of every interval."""

    X: np.ndarray
    points: np.ndarray
    headings: np.ndarray


def simulate(
    x0: np.ndarray, accel: np.ndarray, steer: np.ndarray, s: np.ndarray, wheelbase: float, cells: int = CELLS
) -> Trajectory:
    """(18) from ``x0 [..., 4]`` over ``n`` intervals with node inputs
    ``accel, steer [..., n + 1]`` and durations ``s [..., n]``."""
    x0, accel, steer, s = (np.asarray(z, float) for z in (x0, accel, steer, s))
    batch = np.broadcast_shapes(x0.shape[:-1], accel.shape[:-1], steer.shape[:-1], s.shape[:-1])
    x0 = np.broadcast_to(x0, (*batch, 4))
    accel = np.broadcast_to(accel, (*batch, accel.shape[-1]))
    steer = np.broadcast_to(steer, (*batch, steer.shape[-1]))
    s = np.broadcast_to(s, (*batch, s.shape[-1]))
    zero = np.zeros((*batch, 1))
    v = x0[..., 3:4] + np.concatenate([zero, np.cumsum(s * 0.5 * (accel[..., :-1] + accel[..., 1:]), axis=-1)], -1)
    flow = local_flow(v[..., :-1], accel[..., :-1], accel[..., 1:], steer[..., :-1], steer[..., 1:], s, wheelbase,
                      cells)
    theta = x0[..., 2:3] + np.concatenate([zero, np.cumsum(flow.heading[..., -1], axis=-1)], axis=-1)
    step = rotate(theta[..., :-1], flow.position[..., -1, :])  # [..., n, 2]
    p = x0[..., None, :2] + np.concatenate([np.zeros((*batch, 1, 2)), np.cumsum(step, axis=-2)], axis=-2)
    X = np.concatenate([p, theta[..., None], v[..., None]], axis=-1)
    points = p[..., :-1, None, :] + rotate(theta[..., :-1, None], flow.position)
    return Trajectory(X, points, theta[..., :-1, None] + flow.heading)
