"""Independent re-integration of a solution with SciPy (not the solver's RK4).

Checks what a user cares about: fed the returned first-order-hold inputs and
node times, do the true dynamics pass through the returned nodes?
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp


class Propagation(NamedTuple):
    """``X[N+1, nx]`` the re-integrated node states; ``error[N+1, nx]`` their
    difference from the solution's nodes."""

    X: np.ndarray
    error: np.ndarray


def propagate(
    dynamics: Callable[..., Any],
    t: np.ndarray,
    X: np.ndarray,
    U: np.ndarray,
    p: np.ndarray,
    constants: Mapping[str, Any] | None = None,
    *,
    single_shooting: bool = True,
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> Propagation:
    """Integrate ``x' = f(x, u_FOH(t), p, c)`` with ``solve_ivp`` (DOP853).

    Args:
        t: ``[N+1]`` node times; X: ``[N+1, nx]`` nodes; U: ``[N+1, nu]`` inputs.
        single_shooting: integrate the whole horizon from ``X[0]`` (default);
            else restart every interval from its node (multiple shooting).
    """
    c = {k: jnp.asarray(v) for k, v in (constants or {}).items()}
    p_j = jnp.asarray(p)
    f = jax.jit(lambda x, u: dynamics(x, u, p_j, c))
    t = np.asarray(t, dtype=float)
    U = np.asarray(U, dtype=float)

    def rhs_on(k: int) -> Callable[[float, np.ndarray], np.ndarray]:
        t0, t1 = t[k], t[k + 1]
        span = t1 - t0

        def rhs(time: float, x: np.ndarray) -> np.ndarray:
            tau = 0.0 if span <= 0 else min(max((time - t0) / span, 0.0), 1.0)
            u = (1.0 - tau) * U[k] + tau * U[k + 1]
            return np.asarray(f(x, u))

        return rhs

    out = np.empty_like(np.asarray(X, dtype=float))
    out[0] = X[0]
    x = np.asarray(X[0], dtype=float)
    for k in range(len(t) - 1):
        start = x if single_shooting else np.asarray(X[k], dtype=float)
        if t[k + 1] > t[k]:
            sol = solve_ivp(rhs_on(k), (t[k], t[k + 1]), start, method="DOP853", rtol=rtol, atol=atol)
            x = sol.y[:, -1]
        else:
            x = start
        out[k + 1] = x
    return Propagation(out, out - np.asarray(X, dtype=float))
