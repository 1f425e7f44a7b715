"""The continuous keep-out (6) of :mod:`problems.monitoring.keep_out`, each
step of its guarantee against an independent computation: SciPy's DOP853 on
the bicycle (18) under first-order-hold inputs, and dense sampling of chords
and ellipses."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from problems.monitoring.check import bicycle_rhs, penetration_depth
from problems.monitoring.keep_out import (
    CHORD_DEVIATION,
    MARGIN,
    chord_clearance,
    frame,
    keep_out_constraint,
    path_points,
    piece_bounds,
    turn_bound_constraints,
    with_turn_bound,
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
    u = jnp.zeros(3)  # (a, delta, mu): straight, and a turn bound of zero
    for gap, sign in ((30.0, -1.0), (0.5, 1.0)):
        x0 = jnp.array([0.0, 300.0 + gap, 0.0, 10.0])
        val = np.asarray(con.fn(x0, u, u, 200.0, jnp.zeros(0), {}))
        worst = float(np.max(val))
        assert math.copysign(1.0, worst) == sign
        if sign < 0:
            # straight, and the turn bound 0: no chord deviation, so 100 * value = margin - gap
            assert worst * 100.0 == pytest.approx(1.0 - gap, abs=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_rows_at_or_below_zero_keep_the_dense_exact_path_out(seed: int) -> None:
    """The whole guarantee on random intervals: with the least turn bound
    (``with_turn_bound``) and an obstacle moved out from the path (bisection)
    until the rows are just <= 0, every point of the exactly integrated path
    (DOP853, 4001 instants) is outside the ellipse by at least ``MARGIN``,
    less the boundary's sampling; a larger turn bound only raises the rows."""
    rng = np.random.default_rng(300 + seed)
    chords = int(rng.integers(2, 17))
    x0, u0, u1, s = _random_interval(rng, s_max=200.0)
    u0, u1 = with_turn_bound(np.stack([u0, u1]))
    assert u0[2] == max(abs(u0[1]), abs(u1[1]))  # interval 0's bound; mu_N = |delta_N|
    dense = _dense(x0, u0[:2], u1[:2], s, 0).sol(np.linspace(0.0, s, 4001)).T[:, :2]
    mid, angle = dense[2000], float(rng.uniform(-math.pi, math.pi))
    normal = np.array([-np.sin(x0[2]), np.cos(x0[2])])
    semi = np.array([200.0, 120.0])

    def obstacle(off: float) -> Obstacle:
        return Obstacle(center=mid + off * normal, semi_axes=semi, angle=angle)

    fn = jax.jit(keep_out_constraint([obstacle(0.0)], L_WB, chords).fn)

    def rows(off: float, a=u0, b=u1) -> np.ndarray:  # the obstacle moved out by off: the path moved in
        x = jnp.asarray(x0).at[:2].add(-off * jnp.asarray(normal))
        return np.asarray(fn(x, jnp.asarray(a), jnp.asarray(b), s, jnp.zeros(0), {}))

    lo, hi = 0.0, 5000.0  # the obstacle on the path's middle point; kilometres away
    assert rows(lo).max() > 0.0 >= rows(hi).max()
    for _ in range(26):  # to 1e-4 m
        lo, hi = (lo, 0.5 * (lo + hi)) if rows(0.5 * (lo + hi)).max() <= 0.0 else (0.5 * (lo + hi), hi)
    ob = obstacle(hi)
    A, c = frame(ob)
    assert np.all(np.linalg.norm((dense - c) @ A.T, axis=1) > 1.0)  # outside
    phi = np.linspace(0.0, 2 * math.pi, 40000, endpoint=False)
    boundary = c + np.linalg.solve(A, np.stack([np.cos(phi), np.sin(phi)])).T  # spacing < 0.04 m
    gap = min(float(np.min(np.linalg.norm(boundary - q, axis=1))) for q in dense[::4])
    assert gap >= MARGIN - 0.05, gap
    wider = u0.copy(), u1.copy()
    wider[0][2] = wider[1][2] = u0[2] + 0.01
    assert np.all(rows(hi, *wider) >= rows(hi) - 1e-12)


def test_the_turn_bound_constraints_are_the_steerings_magnitude_at_both_nodes() -> None:
    """``mu_k >= |delta_k|, |delta_{k+1}|`` as convex constraints: the least
    feasible ``mu`` is ``with_turn_bound``'s, whatever the steering's signs."""
    import cvxpy as cp

    delta = np.array([0.02, -0.03, 0.0, 1e-7, -1e-7, 0.01])
    U = cp.Variable((delta.size, 3))
    prob = cp.Problem(cp.Minimize(cp.sum(U[:, 2])), [U[:, 1] == delta, U[:, 0] == 0.0, *turn_bound_constraints(U)])
    prob.solve(solver=cp.CLARABEL)
    expected = with_turn_bound(np.column_stack([np.zeros_like(delta), delta]))[:, 2]
    np.testing.assert_allclose(U.value[:, 2], expected, atol=1e-8)
    np.testing.assert_allclose(expected, [0.03, 0.03, 1e-7, 1e-7, 0.01, 0.01])
