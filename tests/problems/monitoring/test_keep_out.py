"""The continuous keep-out (6) of :mod:`problems.monitoring.keep_out`, each
step of its guarantee against an independent computation: SciPy's DOP853 on
the bicycle (18) under first-order-hold inputs, and dense sampling of chords
and ellipses."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from problems.monitoring.check import bicycle_rhs, penetration_depth
from problems.monitoring.keep_out import (
    CHORD_DEVIATION,
    chord_clearance,
    frame,
    keep_out_constraint,
    path_points,
    piece_bounds,
)
from problems.monitoring.scenario import Obstacle

L_WB = 2.0
STEER_MAX = math.radians(5.0)


def _random_interval(rng: np.random.Generator, s_max: float = 400.0,
                     spread: float = 1e3) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A start state (position within ``spread`` of the origin), node inputs
    ``u_k``, ``u_{k+1}`` and a duration up to ``s_max`` whose speed stays in [0, 10]."""
    while True:
        s = float(rng.uniform(5.0, s_max))
        v0 = float(rng.uniform(0.0, 10.0))
        a0, a1 = rng.uniform(-10.0 / s, 10.0 / s, 2)
        tau = np.linspace(0.0, 1.0, 101)
        v = v0 + s * a0 * tau + 0.5 * s * (a1 - a0) * tau**2
        if v.min() >= 0.0 and v.max() <= 10.0:
            break
    d0, d1 = rng.uniform(-STEER_MAX, STEER_MAX, 2) * rng.choice([1.0, 0.05])
    x0 = np.array([*rng.uniform(-spread, spread, 2), rng.uniform(-math.pi, math.pi), v0])
    return x0, np.array([a0, d0]), np.array([a1, d1]), s


def _dense(x0, u0, u1, s, samples):
    def rhs(t, x):
        tau = t / s
        return bicycle_rhs(x, (1 - tau) * u0 + tau * u1, L_WB)

    sol = solve_ivp(rhs, (0.0, s), x0, method="DOP853", rtol=1e-11, atol=1e-11, dense_output=True)
    return sol


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    lam = np.clip((p - a) @ d / max(float(d @ d), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a + lam[:, None] * d), axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_every_point_of_a_piece_stays_within_the_chord_deviation_bound(seed: int) -> None:
    """Step 1: the exact path of each piece is within ``0.18 l^2 kappa`` of
    the chord between its exact end points, with ``(l, kappa)`` from
    :func:`piece_bounds`; and those bound the piece's true length and curvature."""
    rng = np.random.default_rng(seed)
    chords = 8
    for _ in range(5):
        x0, u0, u1, s = _random_interval(rng)
        sol = _dense(x0, u0, u1, s, 0)
        length, kappa = piece_bounds(x0[3], u0[0], u1[0], u0[1], u1[1], s, chords, L_WB)
        for i in range(chords):
            t = np.linspace(i * s / chords, (i + 1) * s / chords, 801)
            states = sol.sol(t).T
            true_len = float(np.trapezoid(np.abs(states[:, 3]), t))
            tau = t / s
            true_kappa = float(np.max(np.abs(np.tan((1 - tau) * u0[1] + tau * u1[1]))) / L_WB)
            assert true_len <= length[i] * (1 + 1e-6) + 1e-9
            assert true_kappa <= kappa[i] * (1 + 1e-9) + 1e-12
            dev = _segment_distance(states[:, :2], states[0, :2], states[-1, :2]).max()
            assert dev <= CHORD_DEVIATION * length[i] ** 2 * kappa[i] + 1e-6


def test_a_full_turn_in_one_piece_is_still_bounded() -> None:
    """Beyond Schur's range (``l kappa > pi``) the bound falls back on ``l / 2``."""
    s, v = 40.0, 5.0  # 200 m at the least turning radius 22.9 m: over a full turn
    x0, u = np.array([0.0, 0.0, 0.0, v]), np.array([0.0, STEER_MAX])
    sol = _dense(x0, u, u, s, 0)
    length, kappa = piece_bounds(v, 0.0, 0.0, STEER_MAX, STEER_MAX, s, 1, L_WB)
    assert length[0] * kappa[0] > math.pi
    pts = sol.sol(np.linspace(0.0, s, 4001)).T[:, :2]
    assert _segment_distance(pts, pts[0], pts[-1]).max() <= CHORD_DEVIATION * length[0] ** 2 * kappa[0]


@pytest.mark.parametrize("seed", range(4))
def test_chord_clearance_is_a_lower_bound_on_the_distance_to_the_ellipse(seed: int) -> None:
    """Step 2, against dense sampling of the chord and of the ellipse's boundary."""
    rng = np.random.default_rng(100 + seed)
    ob = Obstacle(center=np.array([0.0, 0.0]), semi_axes=np.array(rng.uniform([400, 200], [1500, 1400])),
                  angle=float(rng.uniform(-math.pi, math.pi)))
    A, c = frame(ob)
    phi = np.linspace(0.0, 2 * math.pi, 20000, endpoint=False)
    bnd = c + np.column_stack([ob.semi_axes[0] * np.cos(phi), ob.semi_axes[1] * np.sin(phi)]) @ np.array(
        [[math.cos(ob.angle), math.sin(ob.angle)], [-math.sin(ob.angle), math.cos(ob.angle)]])
    p = rng.uniform(-3000, 3000, (200, 2))
    q = p + rng.uniform(-600, 600, (200, 2))
    bound = chord_clearance(A, c, p, q)
    for i in range(p.shape[0]):
        seg = p[i] + np.linspace(0.0, 1.0, 400)[:, None] * (q[i] - p[i])
        if np.any(penetration_depth(ob, seg) > 0):
            assert bound[i] < 0.0
            continue
        true = float(np.min(np.linalg.norm(seg[:, None, :] - bnd[None, ::10, :], axis=-1)))
        assert bound[i] <= true + 1.0  # the samples' spacing: 400 points, and every 10th boundary vertex
    # and tight where it should be: a chord parallel to an axis, beyond it
    b = ob.semi_axes[1]
    R = np.array([[math.cos(ob.angle), -math.sin(ob.angle)], [math.sin(ob.angle), math.cos(ob.angle)]])
    p0, q0 = R @ [-100.0, b + 50.0], R @ [100.0, b + 50.0]
    assert chord_clearance(A, c, p0[None], q0[None])[0] == pytest.approx(50.0, rel=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_path_points_follow_the_exact_flow(seed: int) -> None:
    """The points the constraint uses (RK4, ``RK4_PER_CHORD`` steps per piece)
    against DOP853: below a millimetre on intervals that turn gently (the
    plans' case: a radian or less per piece), which :data:`keep_out.MARGIN` covers."""
    rng = np.random.default_rng(200 + seed)
    chords = 16
    for _ in range(5):
        x0, u0, u1, s = _random_interval(rng)
        pts = np.asarray(path_points(jnp.asarray(x0), jnp.asarray(u0), jnp.asarray(u1), s, chords, L_WB))
        length, kappa = piece_bounds(x0[3], u0[0], u1[0], u0[1], u1[1], s, chords, L_WB)
        truth = _dense(x0, u0, u1, s, 0).sol(np.arange(chords + 1) * s / chords).T
        err = np.max(np.linalg.norm(pts[:, :2] - truth[:, :2], axis=1))
        if np.max(length * kappa) <= 1.0:
            assert err < 1e-3


def test_the_constraint_is_positive_exactly_when_a_piece_may_enter() -> None:
    """The constraint's value on an interval driving straight past an ellipse:
    negative (clear) at 30 m, positive at 0.5 m (below the margin), and the
    metres it reports are the chord gap's."""
    ob = Obstacle(center=np.array([1000.0, 0.0]), semi_axes=np.array([500.0, 300.0]), angle=0.0)
    con = keep_out_constraint([ob], L_WB, chords=8)
    u = jnp.zeros(2)
    for gap, sign in ((30.0, -1.0), (0.5, 1.0)):
        x0 = jnp.array([0.0, 300.0 + gap, 0.0, 10.0])
        val = np.asarray(con.fn(x0, u, u, 200.0, jnp.zeros(0), {}))
        worst = float(np.max(val))
        assert math.copysign(1.0, worst) == sign
        if sign < 0:
            # straight: no chord deviation but the smoothing's (a curvature of
            # 1.4e-7 / m on 250 m pieces: 1.6 mm), so 100 * value = margin - gap
            assert worst * 100.0 == pytest.approx(1.0 - gap, abs=5e-3)
