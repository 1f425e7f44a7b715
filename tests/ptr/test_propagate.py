"""The SciPy re-integration used to check solutions, against a closed form."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import ptr  # noqa: F401
from ptr.propagate import propagate


def test_double_integrator_with_foh_ramp() -> None:
    """x'' = u with u ramping linearly from 1 to -1 over [0, 2]: x(2) = 4/3... by hand."""
    t = np.array([0.0, 2.0])
    U = np.array([[1.0], [-1.0]])
    # u(t) = 1 - t; v = t - t^2/2; x = t^2/2 - t^3/6  -> at t = 2: v = 0, x = 2 - 4/3 = 2/3.
    X = np.array([[0.0, 0.0], [2.0 / 3.0, 0.0]])
    prop = propagate(lambda x, u, p, c: jnp.array([x[1], u[0]]), t, X, U, np.zeros(0))
    np.testing.assert_allclose(prop.X[-1], [2.0 / 3.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(prop.error, 0.0, atol=1e-12)


def test_detects_a_node_off_its_dynamics() -> None:
    t = np.array([0.0, 1.0, 2.0])
    U = np.zeros((3, 1))
    X = np.array([[0.0, 1.0], [1.0, 1.0], [2.5, 1.0]])  # the last node should be at x = 2
    prop = propagate(lambda x, u, p, c: jnp.array([x[1], u[0]]), t, X, U, np.zeros(0))
    np.testing.assert_allclose(prop.error[-1], [-0.5, 0.0], atol=1e-10)
