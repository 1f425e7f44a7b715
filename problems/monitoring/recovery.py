"""UAV recovery: the linear law (27) and its optimization (28).

The UAV leaves the target ``p_m`` at rest and must reach the UGV's position
``p_r = p_g(t_r)`` at the rendezvous time ``t_r`` (the end of the cluster's
window) with ``V_c(x_a(t_r) - (p_r, 0)) <= epsilon``.

* (27): from ``t_e = t_r - T_rec`` the closed loop ``dx' = A_cl dx`` with
  ``dx = x_a - (p_r, 0)``; in closed form ``dx(t) = expm(A_cl (t - t_e)) dx_0``
  and the energy spent by ``t`` is ``dx_0^T (P_e - Phi^T P_e Phi) dx_0``.
  It is the guaranteed backup and the initial guess.
* (28): a free-final-time PTR problem in the flight duration ``T = t_r - t~_e``
  (departure ``t~_e >= t_e`` means ``T <= T_rec``), with the energy as a fifth
  state (rate (5)), the envelope (4) at the nodes, ``V_c <= epsilon`` at the
  end, ``E(t_r) <= gamma_e``; cost ``w_t^r T + w_e^r E(t_r)`` (= (28a) up to the
  constant ``-w_t^r t_r``), divided by ``w_t^r T_rec + w_e^r gamma_max`` to be
  O(1). So that the optimized sortie is never worse than (27) in either
  outcome, its energy is also capped by the linear law's.

Positions are relative to ``p_r``, so every sortie is the same problem up to
runtime constants: one compiled solver serves every sortie of a mission.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy.linalg import expm

import ptr
from problems.monitoring.reachable import RecoveryLaw
from problems.monitoring.uav import energy_augmented_dynamics


@dataclass(frozen=True)
class UavTrajectory:
    """A UAV flight: ``t[n]``, ``X[n, 4]`` (absolute position, velocity),
    ``U[n, 2]`` acceleration, ``E[n]`` energy spent since departure."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    E: np.ndarray


@dataclass(frozen=True)
class RecoveryPlan:
    """One recovery sortie.

    Attributes:
        trajectory: the flight from departure to rendezvous (for (27), its
            held-input form :func:`held_linear_recovery`).
        t_e: departure time (``t~_e`` when optimized); t_r: rendezvous time.
        energy: energy spent by ``t_r``.
        optimized: True when the PTR solution (28) is used, False for (27).
        linear: the linear-law flight (27) in closed form, always computed.
        message: why the linear law is used, or the solver's status.
        iterations: PTR iterations (0 when not optimized).
    """

    trajectory: UavTrajectory
    t_e: float
    t_r: float
    energy: float
    optimized: bool
    linear: UavTrajectory
    message: str
    iterations: int


@functools.lru_cache(maxsize=16)
def _closed_loop_flow(A_cl: bytes, T_rec: float, n: int) -> np.ndarray:
    """``expm(A_cl tau)`` ``[n, 4, 4]`` at ``n`` instants of ``[0, T_rec]``
    (``A_cl`` as the bytes of a 4x4 float array). It depends on the law alone,
    not on the sortie: computed once per mission (each of the ``n`` matrix
    exponentials costs milliseconds, and every sortie asked for 201-402 of them)."""
    A = np.frombuffer(A_cl, dtype=float).reshape(4, 4)
    flow = np.stack([expm(A * s) for s in np.linspace(0.0, T_rec, n)])
    flow.flags.writeable = False
    return flow


def linear_recovery(law: RecoveryLaw, p_m: np.ndarray, p_r: np.ndarray, t_r: float, n: int = 201) -> UavTrajectory:
    """The linear-law recovery (27) sampled at ``n`` instants of ``[t_r - T_rec, t_r]``."""
    dx0 = np.concatenate([np.asarray(p_m, float) - np.asarray(p_r, float), np.zeros(2)])
    tau = np.linspace(0.0, law.T_rec, n)
    Phi = _closed_loop_flow(np.ascontiguousarray(law.A_cl, float).tobytes(), float(law.T_rec), n)  # [n, 4, 4]
    dX = Phi @ dx0
    U = dX @ law.K.T
    E = dx0 @ law.P_e @ dx0 - np.einsum("ni,ij,nj->n", dX, law.P_e, dX)
    X = dX + np.concatenate([np.asarray(p_r, float), np.zeros(2)])
    return UavTrajectory(t=t_r - law.T_rec + tau, X=X, U=U, E=E)


def held_linear_recovery(
    law: RecoveryLaw, p_m: np.ndarray, p_r: np.ndarray, t_r: float, n: int = 801
) -> UavTrajectory:
    """The linear law (27) as a flight with first-order-hold inputs: the plan
    file's form of the backup, whose held inputs reproduce its states exactly.

    With ``u_k = K dx_k`` at ``n`` instants ``h`` apart and the double
    integrator's exact FOH step ``dx_{k+1} = Phi dx_k + G0 u_k + G1 u_{k+1}``,
    the closed loop is ``dx_{k+1} = (I - G1 K)^-1 (Phi + G0 K) dx_k``: the
    sampled law, O(h^2) from the continuous (27). Its energy (5) is integrated
    exactly along the held flight (3-point Gauss-Legendre per interval: the rate
    is a quartic in time there).
    """
    uav = law.uav
    h = law.T_rec / (n - 1)
    I2, Z2 = np.eye(2), np.zeros((2, 2))
    Phi = np.block([[I2, h * I2], [Z2, I2]])
    G0 = np.vstack([h**2 / 3 * I2, h / 2 * I2])
    G1 = np.vstack([h**2 / 6 * I2, h / 2 * I2])
    step = np.linalg.solve(np.eye(4) - G1 @ law.K, Phi + G0 @ law.K)
    dX = np.empty((n, 4))
    dX[0] = np.concatenate([np.asarray(p_m, float) - np.asarray(p_r, float), np.zeros(2)])
    for k in range(n - 1):
        dX[k + 1] = step @ dX[k]
    U = dX @ law.K.T
    # Energy: v(t) = v_k + u_k t + (u_{k+1} - u_k) t^2 / (2h) on each interval.
    nodes, weights = np.polynomial.legendre.leggauss(3)
    t = 0.5 * h * (nodes + 1.0)
    u0, u1, v0 = U[:-1, None, :], U[1:, None, :], dX[:-1, None, 2:]
    tt = t[None, :, None]
    u = u0 + (u1 - u0) * tt / h
    v = v0 + u0 * tt + (u1 - u0) * tt**2 / (2 * h)
    rate = uav.c2 * np.sum(v**2, axis=2) + uav.c1 * np.sum(u**2, axis=2)
    E = np.concatenate([[0.0], np.cumsum(0.5 * h * rate @ weights)])
    X = dX + np.concatenate([np.asarray(p_r, float), np.zeros(2)])
    return UavTrajectory(t=t_r - law.T_rec + np.linspace(0.0, law.T_rec, n), X=X, U=U, E=E)


def linear_recovery_energy(law: RecoveryLaw, p_m: np.ndarray, p_r: np.ndarray) -> float:
    """Energy the linear law spends from ``t_e`` to ``t_r = t_e + T_rec``."""
    dx0 = np.concatenate([np.asarray(p_m, float) - np.asarray(p_r, float), np.zeros(2)])
    Phi = expm(law.A_cl * law.T_rec)
    return float(dx0 @ (law.P_e - Phi.T @ law.P_e @ Phi) @ dx0)


#: Relative margin on the rendezvous level epsilon of (28e) in the plan.
TERMINAL_MARGIN = 1e-3


def recovery_problem(law: RecoveryLaw, N: int = 20, w_time: float = 1.0, w_energy: float = 0.1) -> ptr.Problem:
    """Problem (28) on ``N`` intervals; runtime constants ``dp0`` (= p_m - p_r)
    and ``energy_cap`` (= min(gamma_e, energy of (27)))."""
    uav = law.uav
    if w_time < 0 or w_energy < 0 or w_time + w_energy == 0:
        raise ValueError(f"recovery weights must be >= 0 and not both 0, got w_time={w_time}, w_energy={w_energy}")
    T_rec = law.T_rec
    cost_scale = w_time * T_rec + w_energy * uav.gamma_max
    L = uav.v_max / uav.alpha

    dynamics = energy_augmented_dynamics(uav)

    def guess(c):
        dp0 = np.asarray(c["dp0"], float)
        lin = linear_recovery(law, dp0, np.zeros(2), T_rec, n=N + 1)
        X = np.column_stack([lin.X, lin.E])
        return ptr.Guess(X=X, U=lin.U, s=np.full(N, T_rec / N), p=np.zeros(0))

    def cost(v):
        # (28a) up to a constant. The energy is a state: its curvature reaches
        # the subproblem through the core's Hessian of the Lagrangian (the
        # energy row's multiplier weighs the flow's second derivative), so the
        # plugin adds none of its own (a second copy halves every step).
        return (w_time * v.tf + w_energy * v.X[N, 4]) / cost_scale

    def constraints(v):
        X, U = v.X, v.U
        return [
            X[0, 0:2] == v.c["dp0"],
            X[0, 2:5] == 0,
            cp.norm(X[:, 2:4], 2, axis=1) <= uav.v_max,
            cp.norm(U, 2, axis=1) <= uav.a_max,
            # A small margin below epsilon, so that the flown trajectory (not only
            # the plan's last node) meets the rendezvous condition.
            cp.quad_form(X[N, 0:4], cp.psd_wrap(law.P_c)) <= (1.0 - TERMINAL_MARGIN) * uav.epsilon,
            X[N, 4] <= v.c["energy_cap"],
            X[:, 4] >= 0,  # energy spent never decreases from 0 (keeps early linearized steps physical)
        ]

    return ptr.Problem(
        name="uav_recovery",
        nx=5,
        nu=2,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(T_rec / N / 100.0, T_rec / N),
        constants={"dp0": np.array([L / 2, 0.0]), "energy_cap": np.array(uav.gamma_max)},
        convex_constraints=constraints,
        convex_cost=cost,
        # Recoveries fly at a fraction of the envelope (the linear law peaks
        # near v_max / 2 and a_max / 4 from the border of R_K; optimized ones
        # cruise slower): scale to those, not to the bounds, so that the trust
        # region weighs velocity and position steps alike.
        scaling=ptr.Scaling(
            x_scale=np.array([L, L, uav.v_max / 5, uav.v_max / 5, uav.gamma_max / 2]),
            x_center=np.array([0.0, 0.0, 0.0, 0.0, uav.gamma_max / 2]),
            u_scale=np.array([uav.a_max / 10, uav.a_max / 10]),
            u_center=np.zeros(2),
        ),
    )


#: PTR settings for sorties: 20 RK4 substeps and a per-interval defect below
#: 1e-7 (0.1 mm, 0.5 mm/s) keep a single-shooting re-integration of a whole
#: sortie within 1e-6 of its scales.
SORTIE_SETTINGS = ptr.Settings(verbose=False, tol_defect=1e-7, rk4_substeps=20)


class RecoveryPlanner:
    """Plans recovery sorties with one compiled PTR solver for all of them."""

    def __init__(
        self,
        law: RecoveryLaw,
        N: int = 20,
        w_time: float = 1.0,
        w_energy: float = 0.1,
        settings: ptr.Settings | None = None,
    ) -> None:
        self.law = law
        self.problem = recovery_problem(law, N, w_time, w_energy)
        self.solver = ptr.Solver(self.problem, settings or SORTIE_SETTINGS)

    def plan(self, p_m: np.ndarray, p_r: np.ndarray, t_r: float, gamma: float) -> RecoveryPlan:
        """Recovery from target ``p_m`` to the rendezvous ``p_r`` at ``t_r`` within ``gamma``.

        ``(p_r, 0)`` must lie in ``R_K(p_m, gamma)`` (the UGV plan's constraint
        (25)); otherwise even (27) is not guaranteed and ``ValueError`` says so.
        """
        law = self.law
        p_m, p_r = np.asarray(p_m, float), np.asarray(p_r, float)
        if not law.in_R_K(p_m, gamma, p_r, tol=1e-6):
            raise ValueError(
                f"rendezvous point {p_r.tolist()} is outside R_K(p_m={p_m.tolist()}, gamma={gamma}): "
                "the linear law is not guaranteed from there"
            )
        linear = linear_recovery(law, p_m, p_r, t_r)
        e_lin = float(linear.E[-1])
        held = held_linear_recovery(law, p_m, p_r, t_r)
        fallback = RecoveryPlan(held, t_r - law.T_rec, t_r, float(held.E[-1]), False, linear, "", 0)
        result = self.solver.solve(constants={"dp0": p_m - p_r, "energy_cap": np.array(min(gamma, e_lin))})
        if not result.converged:
            message = f"PTR did not converge ({result.status.label}): using the linear law (27)"
            return _replace_message(fallback, message, result.iterations)
        T = result.tf
        energy = float(result.X[-1, 4])
        if not all(np.all(np.isfinite(a)) for a in (result.t, result.X, result.U)):
            return _replace_message(fallback, "PTR converged to non-finite values: using the linear law (27)",
                                    result.iterations)
        if not (T <= law.T_rec * (1 + 1e-9) and energy <= e_lin * (1 + 1e-9) + 1e-9):
            return _replace_message(fallback, "the optimized recovery was not better than (27): using (27)",
                                    result.iterations)
        t = t_r - T + result.t
        X = result.X[:, :4] + np.concatenate([p_r, np.zeros(2)])
        traj = UavTrajectory(t=t, X=X, U=result.U, E=result.X[:, 4])
        return RecoveryPlan(traj, t_r - T, t_r, energy, True, linear, "optimized (28)", result.iterations)


def _replace_message(plan: RecoveryPlan, message: str, iterations: int) -> RecoveryPlan:
    from dataclasses import replace

    return replace(plan, message=message, iterations=iterations)
