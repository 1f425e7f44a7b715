"""Every toy problem reaches its analytic optimum, and its returned trajectory is
re-integrated by SciPy (not the solver's RK4) through its nodes."""

from __future__ import annotations

import numpy as np
import pytest

import ptr
from problems import (
    brachistochrone,
    bryson_denham,
    min_energy_double_integrator,
    min_time_double_integrator,
    unicycle_obstacles,
)
from tests.conftest import assert_reintegration_matches, solve_registered


@pytest.mark.parametrize(("d", "T"), [(1.0, 1.0), (3.0, 2.0)])
def test_min_energy_double_integrator(d: float, T: float) -> None:
    problem, result = solve_registered("min_energy_double_integrator", d=d, T=T)
    assert result.converged, result.message
    expected = min_energy_double_integrator.optimal_cost(d, T)
    assert result.cost == pytest.approx(expected, rel=1e-6)  # FOH represents the linear optimum exactly
    t = result.t
    np.testing.assert_allclose(result.U[:, 0], 6 * d / T**2 - 12 * d * t / T**3, atol=1e-4 * 6 * d / T**2)
    assert_reintegration_matches(problem, result)


@pytest.mark.parametrize(
    ("x0", "v0", "mode"),
    [
        (1.0, 0.0, ptr.TimeMode.FREE_SHARED),
        (1.0, 1.0, ptr.TimeMode.FREE_SHARED),
        (1.0, 1.0, ptr.TimeMode.FREE_PER_INTERVAL),
    ],
)
def test_min_time_double_integrator(x0: float, v0: float, mode: ptr.TimeMode) -> None:
    problem, result = solve_registered("min_time_double_integrator", x0=x0, v0=v0, time_mode=mode)
    assert result.converged, result.message
    expected = min_time_double_integrator.optimal_time(x0, v0)
    assert result.tf == pytest.approx(expected, rel=0.01)
    assert result.tf >= expected * (1 - 1e-6)  # no discrete solution beats the continuous optimum
    assert np.all(np.abs(result.U) <= 1 + 1e-7)
    np.testing.assert_allclose(result.X[-1], 0.0, atol=1e-8)
    assert_reintegration_matches(problem, result)


def test_known_optimal_times() -> None:
    assert min_time_double_integrator.optimal_time(1, 0) == pytest.approx(2.0)
    assert min_time_double_integrator.optimal_time(1, 1) == pytest.approx(3.449490, abs=1e-6)
    assert brachistochrone.optimal_time(10, 5) == pytest.approx(1.801603, abs=1e-6)


def test_brachistochrone() -> None:
    problem, result = solve_registered("brachistochrone")
    assert result.converged, result.message
    assert result.tf == pytest.approx(1.801603, rel=0.01)
    np.testing.assert_allclose(result.X[-1, :2], [10.0, 5.0], atol=1e-8)
    # Energy is conserved along the slide: v^2 = 2 g (y0 - y).
    np.testing.assert_allclose(result.X[:, 2] ** 2, 2 * brachistochrone.G * (10.0 - result.X[:, 1]), atol=1e-5)
    assert_reintegration_matches(problem, result)


def test_bryson_denham() -> None:
    problem, result = solve_registered("bryson_denham")
    assert result.converged, result.message
    l = 1.0 / 9.0
    assert result.cost == pytest.approx(bryson_denham.optimal_cost(l), rel=0.01)
    assert np.max(result.X[:, 0]) <= l + 1e-7
    # The constraint is active on the arc [3 l, 1 - 3 l].
    arc = (result.t > 3 * l + 1e-9) & (result.t < 1 - 3 * l - 1e-9)
    np.testing.assert_allclose(result.X[arc, 0], l, atol=1e-5)
    assert_reintegration_matches(problem, result)


def test_unicycle_avoids_both_obstacles() -> None:
    problem, result = solve_registered("unicycle_obstacles")
    assert result.converged, result.message
    for (cx, cy), r in unicycle_obstacles.OBSTACLES:
        dist = np.hypot(result.X[:, 0] - cx, result.X[:, 1] - cy)
        assert np.all(dist >= r * (1 - 1e-6)), f"a node is inside the obstacle at ({cx}, {cy})"
    np.testing.assert_allclose(result.X[-1], [10.0, 0.0, 0.0], atol=1e-8)
    assert result.tf >= 10.0  # no faster than the straight line at full speed
    assert np.all(result.U[:, 0] <= 1 + 1e-7) and np.all(np.abs(result.U[:, 1]) <= 1 + 1e-7)
    assert_reintegration_matches(problem, result)
