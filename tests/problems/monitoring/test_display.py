"""Thinning for display: Hermite knots within the tolerance of every sample, exact on a cubic, the
later knot at a repeated time (a node), and the reference UGV path within DISPLAY_TOL everywhere."""

from __future__ import annotations

import numpy as np

from problems.monitoring.display import DISPLAY_TOL, hermite, hermite_at, thin_hermite


def test_a_cubic_needs_only_its_two_ends() -> None:
    t = np.linspace(0.0, 50.0, 400)
    p = np.column_stack([0.01 * t**3 - t, 2 * t**2])
    v = np.column_stack([0.03 * t**2 - 1, 4 * t])
    idx = thin_hermite(t, p, v, tol=1e-9)
    assert idx.tolist() == [0, t.size - 1]
    np.testing.assert_allclose(hermite(t[0], p[0], v[0], t[-1], p[-1], v[-1], t), p, atol=1e-8)


def test_a_circle_is_kept_within_the_tolerance() -> None:
    t = np.linspace(0.0, 600.0, 3001)  # a 10 m/s vehicle on a 25 m radius: a tight turn
    w = 10.0 / 25.0
    p = 25.0 * np.column_stack([np.cos(w * t), np.sin(w * t)])
    v = 10.0 * np.column_stack([-np.sin(w * t), np.cos(w * t)])
    for tol in (0.5, DISPLAY_TOL, 0.01):
        idx = thin_hermite(t, p, v, tol)
        assert idx[0] == 0 and idx[-1] == t.size - 1 and np.all(np.diff(idx) > 0)
        err = np.linalg.norm(hermite_at(t[idx], p[idx], v[idx], t) - p, axis=1)
        assert err.max() <= tol
        assert idx.size < t.size / 3  # it does thin


def test_at_a_repeated_time_the_later_knot_wins() -> None:
    t = np.array([0.0, 1.0, 1.0, 2.0])
    p = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [6.0, 0.0]])
    v = np.array([[1.0, 0.0]] * 4)
    out = hermite_at(t, p, v, [0.5, 1.0, 1.5, 3.0])
    np.testing.assert_allclose(out[:, 0], [0.5, 5.0, 5.5, 6.0])
