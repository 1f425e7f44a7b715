"""The rendezvous sets (20) along the window path, :mod:`problems.monitoring.rendezvous_path`:
its guarantee against an independent computation (SciPy's DOP853 on the
bicycle (18) under first-order-hold inputs, densely sampled), on random
intervals, random ellipses and random target placements; and the UGV
problem's plans keep inside the sets between the window nodes."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from problems.monitoring.check import bicycle_rhs
from problems.monitoring.keep_out import CHORD_DEVIATION, path_points, piece_lengths, with_turn_bound
from problems.monitoring.rendezvous_path import (
    RENDEZVOUS_PATH_MARGIN,
    path_levels,
    point_deviations,
    rendezvous_path_constraint,
    rendezvous_path_constraints,
)
from tests.problems.monitoring.test_keep_out import _random_interval as random_interval

L_WB = 2.0  # as in test_keep_out, whose interval draw this reuses


def _random_interval(rng: np.random.Generator):
    """As the keep-outs' tests draw them, with intervals up to 600 s near the origin."""
    return random_interval(rng, s_max=600.0, spread=500.0)


def _random_spd(rng: np.random.Generator, radius: float) -> np.ndarray:
    """A 2x2 ellipse matrix with semi-axes around ``radius`` (aspect up to 4)."""
    angle = rng.uniform(0.0, math.pi)
    R = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    axes = radius * rng.uniform(0.5, 2.0, 2)
    return R @ np.diag(1.0 / axes**2) @ R.T


def _dense_positions(x0, u0, u1, s, n=4001) -> np.ndarray:
    def rhs(t, x):
        tau = t / s
        return bicycle_rhs(x, (1 - tau) * u0 + tau * u1, L_WB)

    sol = solve_ivp(rhs, (0.0, s), x0, method="DOP853", rtol=1e-11, atol=1e-11, dense_output=True)
    return sol.sol(np.linspace(0.0, s, n))[:2].T


@pytest.mark.parametrize("seed", range(12))
def test_rows_at_or_below_zero_keep_the_dense_exact_path_in_every_set(seed: int) -> None:
    """The guarantee itself: wherever the constraint's rows are <= 0 for a
    target and a set, the exactly integrated path stays in that set at every
    one of 4001 instants. Each draw places the targets so that the rows are
    close to their limit (the set's level is set to the rows' own bound plus a
    hair), which is where a false guarantee would show."""
    rng = np.random.default_rng(seed)
    x0, u0, u1, s = _random_interval(rng)
    chords = int(rng.integers(2, 17))
    dense = _dense_positions(x0, u0, u1, s)
    u0, u1 = with_turn_bound(np.stack([u0, u1]))  # the least turn bound the subproblem allows
    centre = dense.mean(axis=0)
    targets = centre + rng.normal(0.0, 50.0, (3, 2))
    radius = float(np.max(np.linalg.norm(dense - centre, axis=1))) + 100.0
    Pc = _random_spd(rng, 3.0 * radius)
    Pe_n = _random_spd(rng, 3.0 * radius)
    fn = rendezvous_path_constraint("r", targets, np.arange(3), Pc, Pe_n, (0, 1), L_WB, chords,
                                    margin=RENDEZVOUS_PATH_MARGIN).fn
    # Levels chosen so that the P_e rows sit right at their limit: p = bound / (1 - margin).
    zero_p = jnp.zeros(3)
    rows = np.asarray(fn(jnp.asarray(x0), jnp.asarray(u0), jnp.asarray(u1), s, zero_p, {})).reshape(2, 3, -1)
    bound_e = rows[1].max(axis=1)  # (r + sigma e)^2 at p = 0
    p = bound_e / (1.0 - RENDEZVOUS_PATH_MARGIN) + 1e-12
    rows = np.asarray(fn(jnp.asarray(x0), jnp.asarray(u0), jnp.asarray(u1), s, jnp.asarray(p), {})).reshape(2, 3, -1)
    assert np.all(rows[1] <= 1e-12)
    for j in range(3):
        d = dense - targets[j]
        level_e = np.einsum("ni,ij,nj->n", d, Pe_n, d)
        assert level_e.max() <= p[j], (j, level_e.max(), p[j])
        # the P_c rows: whatever their sign, the dense path's level is below their bound
        level_c = np.einsum("ni,ij,nj->n", d, Pc, d)
        assert level_c.max() <= rows[0, j].max() + (1.0 - RENDEZVOUS_PATH_MARGIN) + 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_path_levels_bound_the_dense_exact_levels(seed: int) -> None:
    """:func:`path_levels` (the plan-side bound) is above the exact path's level on a 2-interval window."""
    rng = np.random.default_rng(100 + seed)
    x0, u0, u1, s0 = _random_interval(rng)
    dense0 = _dense_positions(x0, u0, u1, s0)

    def rhs(t, x):
        tau = t / s0
        return bicycle_rhs(x, (1 - tau) * u0 + tau * u1, L_WB)

    x1 = solve_ivp(rhs, (0.0, s0), x0, method="DOP853", rtol=1e-11, atol=1e-11).y[:, -1]
    u2 = np.array([0.0, 0.0])
    s1 = 50.0
    dense1 = _dense_positions(x1, u1, u2, s1)
    t = np.array([0.0, s0, s0 + s1])
    X = np.stack([x0, x1, x1])
    U = np.stack([u0, u1, u2])
    targets = dense0.mean(axis=0) + rng.normal(0.0, 50.0, (2, 2))
    Pc, Pe_n = _random_spd(rng, 2000.0), _random_spd(rng, 1500.0)
    bound = path_levels(targets, Pc, Pe_n, t, X, U, (0, 2), L_WB, chords=8)
    dense = np.concatenate([dense0, dense1])
    for j in range(2):
        d = dense - targets[j]
        for m, Q in enumerate((Pc, Pe_n)):
            assert np.einsum("ni,ij,nj->n", d, Q, d).max() <= bound[m, j] * (1 + 1e-9) + 1e-12


def test_point_deviations_are_the_larger_of_the_adjacent_pieces() -> None:
    e = jnp.array([1.0, 3.0, 2.0])
    got = np.asarray(point_deviations(e))
    assert got.shape == (4,)
    np.testing.assert_allclose(got, [1.0, 3.0, 3.0, 2.0], atol=1e-6)
    assert np.all(got >= np.array([1.0, 3.0, 3.0, 2.0]))


def test_clusters_of_different_sizes_share_one_kernel_and_keep_their_own_rows() -> None:
    """``rendezvous_path_constraints`` pads the targets to the largest cluster:
    each cluster's rows are still the module docstring's for its own targets and
    parameters (against the formula in numpy), and all share one kernel."""
    from ptr.linearize import SharedKernel

    rng = np.random.default_rng(5)
    x0, u0, u1, s = _random_interval(rng)
    chords = 8
    Pc, Pe_n = _random_spd(rng, 2000.0), _random_spd(rng, 1500.0)
    clusters = [(rng.normal(0.0, 300.0, (n, 2)), ids) for n, ids in ((1, [4]), (3, [0, 2, 5]), (2, [1, 3]))]
    cons = rendezvous_path_constraints([(f"r{i}", q, ids, (i, i + 1)) for i, (q, ids) in enumerate(clusters)],
                                       Pc, Pe_n, L_WB, chords)
    assert len({id(con.fn.kernel) for con in cons}) == 1 and all(isinstance(con.fn, SharedKernel) for con in cons)
    p = rng.uniform(0.2, 1.0, 6)
    u0, u1 = with_turn_bound(np.stack([u0, u1]))
    pts = np.asarray(path_points(jnp.asarray(x0), jnp.asarray(u0), jnp.asarray(u1), s, chords, L_WB))[:, :2]
    length = piece_lengths(x0[3], u0[0], u1[0], s, chords)
    kappa = math.tan(max(abs(u0[1]), abs(u1[1]))) / L_WB  # the turn bound's, on every piece
    e = np.asarray(point_deviations(jnp.asarray(CHORD_DEVIATION * length**2 * kappa)))
    sigma = [math.sqrt(np.linalg.eigvalsh(Q).max()) for Q in (Pc, Pe_n)]
    for con, (q, ids) in zip(cons, clusters, strict=True):
        got = np.asarray(con.fn(jnp.asarray(x0), jnp.asarray(u0), jnp.asarray(u1), s, jnp.asarray(p), {}))
        expected = np.empty((2, len(ids), chords + 1))
        for m, Q in enumerate((Pc, Pe_n)):
            for j, (target, idx) in enumerate(zip(q, ids, strict=True)):
                d = pts - target
                r = np.sqrt(np.einsum("ni,ij,nj->n", d, Q, d))
                level = 1.0 if m == 0 else p[idx]
                expected[m, j] = (r + sigma[m] * e) ** 2 - (1.0 - RENDEZVOUS_PATH_MARGIN) * level
        np.testing.assert_allclose(got, expected.reshape(-1), rtol=1e-9, atol=1e-9)
