"""The bicycle (18) by quadrature (:mod:`problems.monitoring.ugv_flow`) against SciPy's DOP853."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from problems.monitoring.check import bicycle_rhs
from problems.monitoring.ugv_flow import simulate


def test_simulate_matches_dop853_over_a_chain_of_intervals() -> None:
    rng = np.random.default_rng(7)
    n, L = 6, 2.0
    s = rng.uniform(10.0, 300.0, n)
    accel = rng.uniform(-0.01, 0.01, n + 1)
    # up to 0.25 deg: radii from 460 m, up to 4 rad of turn per interval (the
    # composite rule's 8 cells resolve about half a radian each; the plans turn less)
    steer = rng.uniform(-math.radians(0.25), math.radians(0.25), n + 1)
    x0 = np.array([100.0, -50.0, 0.3, 6.0])
    traj = simulate(x0, accel, steer, s, L)
    x = x0.copy()
    for k in range(n):
        def rhs(t, y, k=k):
            tau = t / s[k]
            return bicycle_rhs(y, np.array([(1 - tau) * accel[k] + tau * accel[k + 1],
                                            (1 - tau) * steer[k] + tau * steer[k + 1]]), L)

        sol = solve_ivp(rhs, (0.0, s[k]), x, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
        inner = sol.sol(np.linspace(0.0, s[k], traj.points.shape[1])).T
        np.testing.assert_allclose(traj.points[k], inner[:, :2], atol=1e-6)
        x = sol.y[:, -1]
        np.testing.assert_allclose(traj.X[k + 1], x, atol=1e-6)
