"""The UGV's kinematic bicycle (18) in NumPy, and its integration over one interval of a plan.

    sol = solve_interval(t, X, U, k, wheelbase)       # scipy OdeResult over [t_k, t_k+1]
    sol.sol(time)                                      # the state [px, py, theta, v] in between

The planner side's one copy (mission.py's UGV track for the launches (29c),
the figures' continuous path, the simulation's UGV): each interval ``k`` is
integrated from its start node ``x_k`` (not from where the previous interval
ended) with the first-order-hold input ``u(t) = (1 - tau) u_k + tau u_k+1``,
``tau = (t - t_k) / h_k`` clipped to ``[0, 1]``, as the plan format and its
checker read the plan. The JAX model the optimizer differentiates is
``problems/monitoring/ugv.py``; the checker (``check.py``) keeps its own,
independent copy of both (18) and its integration, by design.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

#: The planner's integration tolerances (DOP853).
RTOL = 1e-10
ATOL = 1e-8
#: The least interval length integrated (a zero-length interval is integrated over this).
MIN_SPAN = 1e-12


def bicycle(x: np.ndarray, u: np.ndarray, wheelbase: float) -> np.ndarray:
    """The kinematic bicycle (18): ``x = [px, py, theta, v]``, ``u = [a, delta]``, ``L = wheelbase``:
    ``d/dt x = (v cos theta, v sin theta, v tan(delta) / L, a)``."""
    return np.array([x[3] * np.cos(x[2]), x[3] * np.sin(x[2]), x[3] * np.tan(u[1]) / wheelbase, u[0]])


def solve_interval(
    t: np.ndarray,
    X: np.ndarray,
    U: np.ndarray,
    k: int,
    wheelbase: float,
    *,
    method: str = "DOP853",
    rtol: float = RTOL,
    atol: float = ATOL,
    **options: Any,
) -> Any:
    """(18) over interval ``k`` of the node times ``t[N+1]``, from node ``X[k]``, with the held
    inputs ``U[k] -> U[k+1]``: SciPy's ``solve_ivp`` result (dense output; ``options`` are passed on,
    e.g. ``t_eval``, ``max_step``). An interval shorter than ``MIN_SPAN`` is integrated over ``MIN_SPAN``."""
    t0, t1 = float(t[k]), float(t[k + 1])
    if not t1 - t0 > MIN_SPAN:
        t1 = t0 + MIN_SPAN
    span = t1 - t0
    u0, u1 = U[k], U[k + 1]

    def rhs(time: float, x: np.ndarray) -> np.ndarray:
        tau = min(max((time - t0) / span, 0.0), 1.0)
        return bicycle(x, (1 - tau) * u0 + tau * u1, wheelbase)

    return solve_ivp(rhs, (t0, t1), X[k], method=method, rtol=rtol, atol=atol, dense_output=True, **options)


def integrate_interval(t: np.ndarray, X: np.ndarray, U: np.ndarray, k: int, wheelbase: float) -> Any:
    """Dense solution (callable: ``time -> state``) of (18) over interval ``k`` from node ``k`` (DOP853,
    the planner's tolerances)."""
    return solve_interval(t, X, U, k, wheelbase).sol


class UgvFlight:
    """A UGV plan flown: :func:`solve_interval` over every interval of the node times ``t[N+1]``,
    states ``X[N+1, 4]`` and inputs ``U[N+1, 2]``. ``solutions[k]`` is interval ``k``'s result;
    ``failed`` maps the intervals the integrator could not finish to its message."""

    def __init__(self, t: np.ndarray, X: np.ndarray, U: np.ndarray, wheelbase: float, *, rtol: float = RTOL,
                 atol: float = ATOL) -> None:
        self.t, self.X, self.U = t, X, U
        self.solutions = [solve_interval(t, X, U, k, wheelbase, rtol=rtol, atol=atol) for k in range(t.size - 1)]
        self.failed = {k: str(sol.message) for k, sol in enumerate(self.solutions) if not sol.success}

    def state_before(self, time: float) -> np.ndarray:
        """Where the integration has taken the UGV at ``time``: at a node time the left limit, the end of the
        interval that ends there (the first interval's start at ``t_0``; times outside extrapolate the end
        intervals)."""
        k = int(np.clip(np.searchsorted(self.t, time, side="left") - 1, 0, self.t.size - 2))
        return np.asarray(self.solutions[k].sol(time), float)
