"""Linear-quadratic problems (zoo) with closed-form optima.

    x' = A x + B u,  x(0) = x0,  [x(T) = xf],
    minimize  integral_0^T (x'Q x + u'R u) dt + x(T)' P_T x(T),   T fixed.

Written as a newcomer would: the state integral by the trapezoidal rule over
the nodes, the input integral exactly for the first-order hold
(``s/3 (u_k'R u_k + u_k'R u_{k+1} + u_{k+1}'R u_{k+1})``, as
``problems/min_energy_double_integrator.py``), zero as the input guess and
the straight line (or, with a free end, the start held) as the state guess.

Certified optima (:func:`optimal_cost`):

* fixed end, ``Q = 0``: ``J* = d' W(T)^{-1} d``, ``d = xf - e^{A T} x0``, with
  the controllability Gramian ``W(T) = int_0^T e^{A t} B R^{-1} B' e^{A' t} dt``
  (from one matrix exponential, Van Loan's method);
* free end: ``J* = x0' P(0) x0``, ``P`` the solution of the Riccati
  differential equation ``-P' = A'P + PA - P B R^{-1} B' P + Q``, ``P(T) = P_T``
  (integrated backwards with SciPy to 1e-12).

Discretization: the optimal input is smooth but not linear, and the state
integral is a trapezoidal sum, so the discrete optimum differs from ``J*``.
The discrete problem is a convex QP (RK4 integrates the FOH input exactly up
to its own truncation, 1e-9 here); ``benchmarks/zoo_certify.py`` solves it
with CVXPY on the exact (matrix-exponential) discretization, and
``problems/zoo.py`` records both optima.
"""

from __future__ import annotations

import cvxpy as cp
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import ptr


def gramian(A: np.ndarray, B: np.ndarray, R: np.ndarray, T: float) -> np.ndarray:
    """``W(T) = int_0^T e^{A t} B R^{-1} B' e^{A' t} dt`` by Van Loan's block exponential."""
    n = A.shape[0]
    Qc = B @ np.linalg.solve(R, B.T)
    M = np.block([[-A, Qc], [np.zeros((n, n)), A.T]])
    E = expm(M * T)
    F22 = E[n:, n:]
    G12 = E[:n, n:]
    return F22.T @ G12


def optimal_cost(A, B, Q, R, x0, xf=None, T: float = 1.0, P_T=None) -> float:
    """The continuous optimum (see the module docstring)."""
    A, B, Q, R = (np.atleast_2d(np.asarray(z, float)) for z in (A, B, Q, R))
    x0 = np.asarray(x0, float)
    n = A.shape[0]
    if xf is not None:
        if np.any(Q):
            raise ValueError("the fixed-end closed form here needs Q = 0")
        d = np.asarray(xf, float) - expm(A * T) @ x0
        return float(d @ np.linalg.solve(gramian(A, B, R, T), d))
    PT = np.zeros((n, n)) if P_T is None else np.asarray(P_T, float)
    Rinv_Bt = np.linalg.solve(R, B.T)

    def riccati(t, p):
        P = p.reshape(n, n)
        return -(A.T @ P + P @ A - P @ B @ Rinv_Bt @ P + Q).ravel()

    sol = solve_ivp(riccati, (T, 0.0), PT.ravel(), method="DOP853", rtol=1e-12, atol=1e-12)
    P0 = sol.y[:, -1].reshape(n, n)
    return float(x0 @ P0 @ x0)


@ptr.register("zoo_linear_quadratic")
def make(
    A=((0.0, 1.0), (-4.0, 0.0)),
    B=((0.0,), (1.0,)),
    Q=((0.0, 0.0), (0.0, 0.0)),
    R=((1.0,),),
    x0=(1.0, 0.0),
    xf=(0.0, 0.0),
    T: float = 3.0,
    P_T=None,
    N: int = 40,
) -> ptr.Problem:
    """The LQ problem on ``N`` intervals of ``[0, T]``; ``xf=None`` leaves the end free."""
    A_, B_, Q_, R_ = (np.atleast_2d(np.asarray(z, float)) for z in (A, B, Q, R))
    nx, nu = B_.shape
    x0a = np.asarray(x0, float)
    xfa = None if xf is None else np.asarray(xf, float)
    PT = None if P_T is None else np.asarray(P_T, float)
    dt = T / N
    A_j, B_j = jnp.asarray(A_), jnp.asarray(B_)

    def dynamics(x, u, p, c):
        """``x' = A x + B u``."""
        return A_j @ x + B_j @ u

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)[:, None]
        X = x0a + (xfa - x0a) * tau if xfa is not None else np.tile(x0a, (N + 1, 1))
        return ptr.Guess(X=X, U=np.zeros((N + 1, nu)), s=np.full(N, dt), p=np.zeros(0))

    Lq = np.linalg.cholesky(Q_) if np.any(Q_) else None
    Lr = np.linalg.cholesky(R_)
    trapezoid = np.sqrt(np.r_[0.5, np.ones(N - 1), 0.5])  # square roots of the trapezoidal weights

    def cost(v):
        Ru = v.U @ Lr  # rows u_k' L, so |row|^2 = u_k' R u_k
        J = dt / 6.0 * (cp.sum_squares(Ru[:-1]) + cp.sum_squares(Ru[1:]) + cp.sum_squares(Ru[:-1] + Ru[1:]))
        if Lq is not None:
            J = J + dt * cp.sum_squares(cp.multiply(trapezoid[:, None], v.X @ Lq))
        if PT is not None:
            J = J + cp.quad_form(v.X[N], PT)
        return J

    return ptr.Problem(
        name="zoo_linear_quadratic",
        nx=nx,
        nu=nu,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FIXED,
        final_time=T,
        initial_state=x0a,
        final_state=xfa,
        convex_cost=cost,
    )
