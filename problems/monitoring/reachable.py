"""Reachable sets of the recovery control law (paper Sec. III, eqs. 9-17).

One SDP, solved with Clarabel, gives the gain ``K`` of the linear law (9) and
the Lyapunov matrix ``P_c`` of (11). In ``Q = P_c^{-1}`` and ``Y = K Q``:

    A Q + Q A^T + B Y + Y^T B^T + alpha Q  <= 0     (decay (11))
    C_v Q C_v^T                            <= v_max^2 I   (|v| <= v_max on S_c)
    [[a_max^2 I, Y], [Y^T, Q]]             >= 0     (|K dx| <= a_max on S_c)

The paper does not state the objective. We maximize the radius ``r`` of the
largest zero-velocity disk ``{(dp, 0): |dp| <= r}`` inside ``S_c`` (so the
rendezvous set R_c (12) is as large as it can be in every direction):
minimize ``s = 1/r^2`` subject to ``[[s I, E^T], [E, Q]] >= 0`` with
``E = [I; 0]`` (Schur complement of ``E^T Q^{-1} E <= s I``). The SDP is solved
in units scaled by ``L = v_max / alpha``, ``v_max`` and ``a_max`` so that every
entry is O(1).

``P_e`` solves the Lyapunov equation
``P_e A_cl + A_cl^T P_e = -(Q_e + K^T R_e K)`` (13), so ``dx^T P_e dx`` is the
energy the law spends from ``dx`` to the equilibrium.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from problems.monitoring.uav import C_V, A, B, UavParameters


class ReachableSetError(RuntimeError):
    """The SDP of the reachable set could not be solved."""


@dataclass(frozen=True)
class Ellipse:
    """``{p : (p - center)^T M (p - center) <= level}`` in the plane."""

    center: np.ndarray
    M: np.ndarray
    level: float

    def contains(self, p: np.ndarray, tol: float = 0.0) -> np.ndarray:
        d = np.asarray(p, dtype=float) - self.center
        return np.einsum("...i,ij,...j->...", d, self.M, d) <= self.level * (1 + tol)

    def boundary(self, n: int = 200) -> np.ndarray:
        """``[n, 2]`` points on the boundary (for plotting)."""
        w, V = np.linalg.eigh(self.M / self.level)
        theta = np.linspace(0, 2 * np.pi, n)
        circle = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        return self.center + (circle / np.sqrt(w)) @ V.T


@dataclass(frozen=True)
class RecoveryLaw:
    """The linear law (9) and its Lyapunov functions.

    Attributes:
        K: ``[2, 4]`` gain, ``u = K (x_a - x_s)``.
        P_c: ``[4, 4]`` Lyapunov matrix of (11), ``S_c = {dx: dx^T P_c dx <= 1}``.
        P_e: ``[4, 4]`` energy matrix of (13).
        A_cl: ``A + B K`` (10).
        uav: the parameters it was built for.
        disk_radius: the radius of the zero-velocity disk the SDP maximized.
    """

    K: np.ndarray
    P_c: np.ndarray
    P_e: np.ndarray
    A_cl: np.ndarray
    uav: UavParameters
    disk_radius: float

    @property
    def T_rec(self) -> float:
        """(17): ``-ln(epsilon) / alpha``."""
        return self.uav.T_rec

    def R_c(self, p_m: np.ndarray) -> Ellipse:
        """Position slice of R_c(p_m) (12): equilibria reachable within the envelope."""
        return Ellipse(np.asarray(p_m, dtype=float), self.P_c[:2, :2], 1.0)

    def R_e(self, p_m: np.ndarray, gamma: float) -> Ellipse:
        """Position slice of R_e(p_m, gamma) (14): reachable with energy <= gamma."""
        return Ellipse(np.asarray(p_m, dtype=float), self.P_e[:2, :2], float(gamma))

    def in_R_K(self, p_m: np.ndarray, gamma: float, p: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Membership of rendezvous positions ``p[..., 2]`` in R_K(p_m, gamma) (15)."""
        return self.R_c(p_m).contains(p, tol) & self.R_e(p_m, gamma).contains(p, tol)

    def V_c(self, dx: np.ndarray) -> np.ndarray:
        """``dx^T P_c dx`` for ``dx[..., 4]``."""
        return np.einsum("...i,ij,...j->...", dx, self.P_c, dx)

    def border_point(self, p_m: np.ndarray, gamma: float, direction: np.ndarray, frac: float = 1.0) -> np.ndarray:
        """The point ``p_m + frac * r d`` where ``p_m + r d`` is on the boundary of
        R_K(p_m, gamma) in the (normalized) ``direction`` d."""
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        r = min(1 / np.sqrt(d @ self.P_c[:2, :2] @ d), np.sqrt(gamma / (d @ self.P_e[:2, :2] @ d)))
        return np.asarray(p_m, float) + frac * r * d

    def common_rendezvous_point(self, targets: np.ndarray, gamma: float) -> tuple[np.ndarray, float]:
        """The point that minimizes the largest level ``max_j max(V_c, V_e / gamma)``
        over the targets' sets (a small convex problem, solved with Clarabel), and
        that level: at most 1 exactly when every R_K(p_m^j, gamma) contains it.

        Raises ``ReachableSetError`` when Clarabel fails.
        """
        targets = np.atleast_2d(np.asarray(targets, float))
        L = self.uav.v_max / self.uav.alpha  # work in units of the sets' size
        Pc, Pe = self.P_c[:2, :2] * L**2, self.P_e[:2, :2] * L**2 / gamma
        centre = targets.mean(axis=0)
        z, t = cp.Variable(2), cp.Variable()
        cons = []
        for q in (targets - centre) / L:
            cons += [cp.quad_form(z - q, Pc) <= t, cp.quad_form(z - q, Pe) <= t]
        problem = cp.Problem(cp.Minimize(t), cons)
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as err:
            raise ReachableSetError(f"common rendezvous point: Clarabel failed: {err}") from None
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise ReachableSetError(f"common rendezvous point: Clarabel status {problem.status!r}")
        return centre + L * z.value, float(t.value)


def _solve_sdp(uav: UavParameters) -> tuple[np.ndarray, np.ndarray, float]:
    """The SDP above, in scaled units; returns ``(K, P_c, disk radius)`` in SI."""
    L = uav.v_max / uav.alpha
    D = np.diag([L, L, uav.v_max, uav.v_max])  # dx = D dx_tilde
    D_inv = np.linalg.inv(D)
    A_t = D_inv @ A @ D  # d/dt dx_tilde = A_t dx_tilde + B_t u_tilde, u = a_max u_tilde
    B_t = D_inv @ B * uav.a_max
    Cv_t = C_V @ D / uav.v_max  # |v| / v_max
    E = np.vstack([np.eye(2), np.zeros((2, 2))])

    Q = cp.Variable((4, 4), symmetric=True)
    Y = cp.Variable((2, 4))
    s = cp.Variable()
    decay = A_t @ Q + Q @ A_t.T + B_t @ Y + Y.T @ B_t.T + uav.alpha * Q
    constraints = [
        -(decay + decay.T) / 2 >> 0,
        np.eye(2) - Cv_t @ Q @ Cv_t.T >> 0,
        cp.bmat([[np.eye(2), Y], [Y.T, Q]]) >> 0,
        cp.bmat([[s * np.eye(2), E.T], [E, Q]]) >> 0,
        Q >> 1e-9 * np.eye(4),
    ]
    problem = cp.Problem(cp.Minimize(s), constraints)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as err:
        raise ReachableSetError(f"reachable-set SDP: Clarabel failed: {err}") from None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or Q.value is None:
        raise ReachableSetError(f"reachable-set SDP: Clarabel status {problem.status!r}")
    Q_t = (Q.value + Q.value.T) / 2
    K_t = Y.value @ np.linalg.inv(Q_t)
    K = uav.a_max * K_t @ D_inv
    P_c = D_inv.T @ np.linalg.inv(Q_t) @ D_inv
    radius = L / math.sqrt(float(s.value))
    return K, (P_c + P_c.T) / 2, radius


def energy_matrix(K: np.ndarray, uav: UavParameters) -> np.ndarray:
    """``P_e`` of (13): ``P_e A_cl + A_cl^T P_e = -(Q_e + K^T R_e K)``."""
    A_cl = A + B @ K
    P_e = solve_continuous_lyapunov(A_cl.T, -(uav.Q_e + K.T @ uav.R_e @ K))
    return (P_e + P_e.T) / 2


def recovery_law(uav: UavParameters) -> RecoveryLaw:
    """Build K, P_c (SDP) and P_e (Lyapunov equation) for ``uav``."""
    K, P_c, radius = _solve_sdp(uav)
    return RecoveryLaw(K=K, P_c=P_c, P_e=energy_matrix(K, uav), A_cl=A + B @ K, uav=uav, disk_radius=radius)
