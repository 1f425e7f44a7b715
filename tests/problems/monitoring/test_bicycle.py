"""The planner side's NumPy bicycle (18) and its interval integration, against closed forms and an
independent SciPy solve (another method, its own right-hand side)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from problems.monitoring.bicycle import UgvFlight, bicycle, integrate_interval, solve_interval

L_WB = 2.5


def _mesh(seed: int, N: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(20.0, 60.0, N))])
    X = np.column_stack([rng.uniform(-500, 500, N + 1), rng.uniform(-500, 500, N + 1),
                         rng.uniform(-math.pi, math.pi, N + 1), rng.uniform(2.0, 12.0, N + 1)])
    U = np.column_stack([rng.uniform(-0.5, 0.5, N + 1), rng.uniform(-0.08, 0.08, N + 1)])
    return t, X, U


def test_bicycle_is_equation_18() -> None:
    x, u = np.array([1.0, 2.0, 0.3, 8.0]), np.array([0.4, 0.05])
    np.testing.assert_allclose(bicycle(x, u, L_WB),
                               [8 * math.cos(0.3), 8 * math.sin(0.3), 8 * math.tan(0.05) / L_WB, 0.4], rtol=1e-15)


def test_constant_steering_drives_the_circle() -> None:
    """v constant, delta constant: a circle of radius L / tan(delta), the heading turning at v tan(delta) / L."""
    v, delta, T = 10.0, 0.05, 40.0
    t = np.array([0.0, T])
    X = np.array([[0.0, 0.0, 0.0, v], [0.0, 0.0, 0.0, v]])
    U = np.array([[0.0, delta], [0.0, delta]])
    end = integrate_interval(t, X, U, 0, L_WB)(T)
    R, w = L_WB / math.tan(delta), v * math.tan(delta) / L_WB
    np.testing.assert_allclose(end, [R * math.sin(w * T), R * (1 - math.cos(w * T)), w * T, v], atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_interval_agrees_with_an_independent_solve(seed: int) -> None:
    """Each interval from its own start node with the first-order-hold input, against Radau at
    rtol 1e-12 with the right-hand side written out here: within 1e-5 m, 1e-8 rad, 1e-8 m/s."""
    t, X, U = _mesh(seed)
    flight = UgvFlight(t, X, U, L_WB)
    assert not flight.failed
    for k in range(t.size - 1):
        t0, t1 = t[k], t[k + 1]

        def rhs(time: float, x: np.ndarray, t0: float = t0, t1: float = t1, k: int = k) -> np.ndarray:
            s = (time - t0) / (t1 - t0)
            a, d = U[k] + s * (U[k + 1] - U[k])
            return np.array([x[3] * math.cos(x[2]), x[3] * math.sin(x[2]), x[3] * math.tan(d) / L_WB, a])

        mid = 0.5 * (t0 + t1)
        ref = solve_ivp(rhs, (t0, t1), X[k], method="Radau", rtol=1e-12, atol=1e-12, t_eval=[mid, t1])
        for j, time in enumerate((mid, t1)):
            got = flight.solutions[k].sol(time)
            np.testing.assert_allclose(got[:2], ref.y[:2, j], atol=1e-5)
            np.testing.assert_allclose(got[2:], ref.y[2:, j], atol=1e-8)


def test_state_before_a_node_is_the_end_of_the_interval_that_ends_there() -> None:
    """At a node time the left limit: interval k-1's end, not node k (they differ: the nodes here are random)."""
    t, X, U = _mesh(3)
    flight = UgvFlight(t, X, U, L_WB)
    np.testing.assert_array_equal(flight.state_before(t[2]), flight.solutions[1].y[:, -1])
    assert np.linalg.norm(flight.state_before(t[2])[:2] - X[2, :2]) > 1.0
    np.testing.assert_allclose(flight.state_before(t[0]), X[0], atol=1e-12)


def test_the_options_reach_solve_ivp() -> None:
    t, X, U = _mesh(4)
    grid = np.linspace(t[0], t[1], 5)
    sol = solve_interval(t, X, U, 0, L_WB, method="RK45", rtol=1e-9, atol=1e-6, t_eval=grid)
    np.testing.assert_array_equal(sol.t, grid)
