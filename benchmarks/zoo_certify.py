"""Independent certificates of the zoo's optima (``problems/zoo.py`` records their numbers).

    python -m benchmarks.zoo_certify [--only NAME] [--fine 5] [--out benchmarks/results/zoo_certificates.json]

None of these methods is PTR, and none shares its code beyond the problem's
declaration (bounds, boundary values, guess) and, for IPOPT, the transcription
of ``benchmarks/ipopt_peer.py``, which re-implements PTR's RK4 first-order-hold
discretization in CasADi:

* ``linear_min_time``: linear dynamics, box input, free final time on a
  uniform mesh: for a given ``T`` the discrete problem is a feasibility LP
  (exact first-order-hold discretization by a matrix exponential); bisection
  on ``T`` gives the discrete optimum to 1e-10, and on a fine mesh the
  continuous one;
* ``chain_switch_times``: the bang-bang optimum of a chain of integrators
  (``n - 1`` switches, Feldbaum), its arc lengths solved by root finding;
* ``linear_qp``: the fixed-time linear-quadratic and Bryson-Denham problems as
  the convex QPs they are on the exact discretization (CVXPY + Clarabel);
* ``shear_zermelo`` and ``linear_tangent``: shooting on Pontryagin's
  conditions (SciPy ``solve_ivp`` + ``fsolve``), multi-start;
* ``hypersensitive_bvp``: Pontryagin's two-point boundary-value problem with
  ``solve_bvp``;
* ``lossless_descent_fuel``: lossless convexification of the powered descent
  (Acikmese & Ploen 2007) at a given ``t_f`` (a cross-check of IPOPT's);
* ``ipopt_optimum``: CasADi + IPOPT on the problem's own transcription (same
  ``N``, same RK4 substeps) from several starts (the guess, the guess with
  its durations scaled by 0.7 and 1.5, and the guess with its inputs
  perturbed), and the same on a mesh ``--fine`` times finer.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.linalg import expm

ROOT = Path(__file__).resolve().parent.parent


# -- linear problems: exact discretization -----------------------------------------------------------------------

def foh_matrices(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x_{k+1} = Ad x_k + Bm u_k + Bp u_{k+1}`` for ``x' = A x + B u``, ``u`` linear over a step ``h``
    (one matrix exponential of ``[[A, B, 0], [0, 0, I], [0, 0, 0]]``)."""
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n], M[:n, n:n + m], M[n:n + m, n + m:] = A, B, np.eye(m)
    E = expm(M * h)
    Ad, E12, E13 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    # state [x, u, w] with u' = w: x(h) = Ad x + E12 u_k + E13 (u_{k+1} - u_k) / h
    return Ad, E12 - E13 / h, E13 / h


def chain_matrices(order: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the chain of ``order`` integrators driven by its last state's rate."""
    A = np.diag(np.ones(order - 1), 1)
    B = np.zeros((order, 1))
    B[-1, 0] = 1.0
    return A, B


def linear_min_time(A, B, x0, xf, u_max: float, N: int, x_lo=None, x_hi=None, t_hi: float = 100.0,
                    rtol: float = 1e-9) -> float:
    """The least ``T`` for which ``x0 -> xf`` is feasible on a uniform mesh of ``N`` FOH intervals with
    ``|u| <= u_max`` (and the node bounds ``x_lo <= x_k <= x_hi``). For a given ``T`` an LP finds the least
    input bound that reaches ``xf``; it falls as ``T`` grows, and bisection finds where it meets ``u_max``
    (more robust than bisecting on feasibility, whose LPs degenerate at the boundary)."""
    import cvxpy as cp

    A, B = np.asarray(A, float), np.asarray(B, float)
    n, m = B.shape

    X, U, b = cp.Variable((N + 1, n)), cp.Variable((N + 1, m)), cp.Variable()
    Ad, Bm, Bp = cp.Parameter((n, n)), cp.Parameter((n, m)), cp.Parameter((n, m))
    cons = [X[0] == x0, X[N] == xf, cp.abs(U) <= b, X[1:].T == Ad @ X[:-1].T + Bm @ U[:-1].T + Bp @ U[1:].T]
    if x_lo is not None:
        for i in np.flatnonzero(np.isfinite(x_lo)):
            cons.append(X[:, i] >= x_lo[i])
    if x_hi is not None:
        for i in np.flatnonzero(np.isfinite(x_hi)):
            cons.append(X[:, i] <= x_hi[i])
    prob = cp.Problem(cp.Minimize(b), cons)

    def least_bound(T: float) -> float:
        Ad.value, Bm.value, Bp.value = foh_matrices(A, B, T / N)
        try:
            prob.solve(solver=cp.HIGHS)
        except (cp.error.SolverError, ValueError):
            prob.solve(solver=cp.CLARABEL)
        if prob.status == cp.INFEASIBLE:
            return math.inf
        if prob.status != cp.OPTIMAL:
            raise RuntimeError(f"the LP at T = {T} ended {prob.status}")
        return float(b.value)

    lo, hi = 0.0, t_hi
    if least_bound(hi) > u_max:
        raise ValueError(f"infeasible even in T = {t_hi}")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if least_bound(mid) <= u_max else (mid, hi)
    return hi


def chain_switch_times(start) -> tuple[float, np.ndarray]:
    """Minimum time of the chain of integrators ``x^(n) = u``, ``|u| <= 1``, from ``start`` to rest at the
    origin: bang-bang with ``n - 1`` switches; the ``n`` arc durations solved from the end condition
    (both first signs, many starts), the shortest valid one returned with its durations."""
    from scipy.optimize import fsolve

    x0 = np.asarray(start, float)
    n = x0.size
    A, B = chain_matrices(n)

    def end_state(durations, sign):
        x = x0.copy()
        for i, d in enumerate(durations):
            Ad, Bm, Bp = foh_matrices(A, B, d)
            u = sign * (-1.0) ** i
            x = Ad @ x + (Bm + Bp)[:, 0] * u
        return x

    best = (math.inf, np.zeros(n))
    rng = np.random.default_rng(0)
    for sign in (1.0, -1.0):
        for _ in range(60):
            z0 = rng.uniform(0.05, 3.0, n)
            z, _, ier, _ = fsolve(lambda z, s=sign: end_state(np.abs(z), s), z0, full_output=True, xtol=1e-14)
            if ier == 1 and np.max(np.abs(end_state(np.abs(z), sign))) < 1e-11 and np.abs(z).sum() < best[0] - 1e-12:
                best = (float(np.abs(z).sum()), np.abs(z))
    return best


def linear_qp(A, B, Q, R, x0, xf, T: float, N: int, x_hi=None, P_T=None) -> float:
    """The discrete optimum of the fixed-time LQ problem as the zoo writes it (trapezoidal state cost,
    exact FOH input cost), on the exact discretization, with CVXPY + Clarabel."""
    import cvxpy as cp

    A, B, Q, R = (np.atleast_2d(np.asarray(z, float)) for z in (A, B, Q, R))
    n, m = B.shape
    h = T / N
    Ad, Bm, Bp = foh_matrices(A, B, h)
    X, U = cp.Variable((N + 1, n)), cp.Variable((N + 1, m))
    cons = [X[0] == np.asarray(x0, float), X[1:].T == Ad @ X[:-1].T + Bm @ U[:-1].T + Bp @ U[1:].T]
    if xf is not None:
        cons.append(X[N] == np.asarray(xf, float))
    if x_hi is not None:
        for i in np.flatnonzero(np.isfinite(x_hi)):
            cons.append(X[:, i] <= x_hi[i])
    Lr = np.linalg.cholesky(R)
    Ru = U @ Lr  # |row k|^2 = u_k' R u_k
    # int over [t_k, t_k+1] of u'Ru under the FOH: h/3 (a'Ra + a'Rb + b'Rb) = h/6 (|a|^2 + |b|^2 + |a + b|^2)
    J = h / 6.0 * (cp.sum_squares(Ru[:-1]) + cp.sum_squares(Ru[1:]) + cp.sum_squares(Ru[:-1] + Ru[1:]))
    if np.any(Q):
        w = np.sqrt(np.r_[0.5, np.ones(N - 1), 0.5] * h)
        J += cp.sum_squares(cp.multiply(w[:, None], X @ np.linalg.cholesky(Q)))
    if P_T is not None:
        J += cp.quad_form(X[N], np.asarray(P_T, float))
    prob = cp.Problem(cp.Minimize(J), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    if prob.status != cp.OPTIMAL:
        raise RuntimeError(f"the QP ended {prob.status}")
    return float(prob.value)


# -- shooting and boundary-value certificates ----------------------------------------------------------------------

def shear_zermelo(p0, p1, shear: float, speed: float = 1.0) -> tuple[float, float]:
    """Minimum time in the current ``(-shear y, 0)``: ``theta' = shear cos^2(theta)``; shooting on
    ``(theta_0, T)`` with ``solve_ivp`` from a grid of starts; returns ``(T, theta_0)``."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve

    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)

    def rhs(t, z):
        return [speed * math.cos(z[2]) - shear * z[1], speed * math.sin(z[2]), shear * math.cos(z[2]) ** 2]

    def miss(q):
        T = abs(q[1])
        sol = solve_ivp(rhs, (0.0, T), [p0[0], p0[1], q[0]], method="DOP853", rtol=1e-12, atol=1e-12)
        return sol.y[:2, -1] - p1

    d = float(np.linalg.norm(p1 - p0))
    best = (math.inf, 0.0)
    for th in np.linspace(-1.5, 1.5, 13):
        for T in (0.6 * d, d, 1.5 * d, 2.5 * d):
            q, _, ier, _ = fsolve(miss, [th, T], full_output=True, xtol=1e-13)
            if ier == 1 and np.max(np.abs(miss(q))) < 1e-9 and abs(q[1]) < best[0] - 1e-12:
                best = (abs(float(q[1])), float(q[0]))
    return best


def linear_tangent(accel: float, altitude: float, speed: float, g: float) -> tuple[float, float, float]:
    """Minimum time of the flat-Moon ascent: ``tan(theta) = tan(theta_0) - c t``; shooting on
    ``(theta_0, c, T)`` for ``y(T) = h``, ``v_x(T) = V``, ``v_y(T) = 0``; returns ``(T, theta_0, c)``."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve

    def rhs(t, z, th0, c):
        th = math.atan(math.tan(th0) - c * t)
        return [z[2], z[3], accel * math.cos(th), accel * math.sin(th) - g]

    def miss(q):
        th0, c, T = q
        sol = solve_ivp(rhs, (0.0, T), np.zeros(4), args=(th0, c), method="DOP853", rtol=1e-12, atol=1e-9)
        y, vx, vy = sol.y[1, -1], sol.y[2, -1], sol.y[3, -1]
        return [y / altitude - 1.0, vx / speed - 1.0, vy / speed]

    t0 = speed / accel
    best = (math.inf, 0.0, 0.0)
    for th in (0.2, 0.5, 0.9, 1.2):
        for c in (0.5 / t0, 2.0 / t0, 5.0 / t0):
            for T in (t0, 1.3 * t0):
                q, _, ier, _ = fsolve(miss, [th, c, T], full_output=True, xtol=1e-13)
                if ier == 1 and max(abs(e) for e in miss(q)) < 1e-10 and 0 < q[2] < best[0] - 1e-9:
                    best = (float(q[2]), float(q[0]), float(q[1]))
    return best


def hypersensitive_bvp(t_final: float, x0: float, xf: float) -> float:
    """``1/2 int (x^2 + u^2)`` along the extremal: ``x' = -x^3 - lam``, ``lam' = -x + 3 x^2 lam``, ``u = -lam``
    (``solve_bvp`` to 1e-10, the cost by the integral carried as a third state)."""
    from scipy.integrate import solve_bvp, solve_ivp

    def f(t, y):
        x, lam = y
        return np.vstack([-x**3 - lam, -x + 3 * x**2 * lam])

    t = np.linspace(0.0, t_final, 2001)
    y0 = np.vstack([x0 + (xf - x0) * t / t_final, np.zeros_like(t)])
    sol = solve_bvp(f, lambda a, b: np.array([a[0] - x0, b[0] - xf]), t, y0, tol=1e-10, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(sol.message)
    lam0 = sol.sol(0.0)[1]

    def g(t, z):  # the same extremal, integrated forward with its cost
        x, lam, _ = z
        return [-x**3 - lam, -x + 3 * x**2 * lam, 0.5 * (x**2 + lam**2)]

    # the forward integration is unstable over long horizons: integrate the cost along the BVP solution instead
    tt = np.linspace(0.0, t_final, 200001)
    x, lam = sol.sol(tt)
    J = float(np.trapezoid(0.5 * (x**2 + lam**2), tt))
    short = solve_ivp(g, (0.0, min(t_final, 2.0)), [x0, lam0, 0.0], rtol=1e-12, atol=1e-12)
    assert abs(short.y[0, -1] - sol.sol(min(t_final, 2.0))[0]) < 1e-6  # the BVP solution is an extremal
    return J


def lossless_descent_fuel(r0, v0, tf: float, N: int = 200) -> tuple[float, float]:
    """Least fuel of the powered descent in a fixed ``t_f`` by lossless convexification, ``(fuel, slack)``;
    ``slack`` is the largest ``sigma - |u|`` over the largest ``sigma`` (0 when the relaxation is lossless).

    ``z = ln m``, ``u = T / m``, ``sigma >= |u|``; ``r'' = u + g``, ``z' = -alpha sigma``,
    ``T_min e^{-z} <= sigma`` (an exponential cone, exact) and ``sigma <= T_max e^{-z_ref} (1 - (z - z_ref))``
    (the tangent of the convex ``e^{-z}``, inner, re-linearized about the solution's own ``z`` until it stops
    moving: then it is exact there, with the same gradient); the glide slope as its cone. ``u`` and ``sigma``
    piecewise linear on ``N`` steps, integrated exactly."""
    import cvxpy as cp

    from problems import powered_descent as pd

    r0, v0 = np.asarray(r0, float), np.asarray(v0, float)
    g = pd.GRAVITY
    h = tf / N
    t = np.linspace(0.0, tf, N + 1)
    z_ref = np.log(np.maximum(pd.M_WET - pd.ALPHA * pd.T_MAX * t, pd.M_DRY))
    val, slack = math.inf, math.inf
    for _ in range(12):
        r, v, z = cp.Variable((N + 1, 3)), cp.Variable((N + 1, 3)), cp.Variable(N + 1)
        u, sig = cp.Variable((N + 1, 3)), cp.Variable(N + 1)
        cons = [r[0] == r0, v[0] == v0, z[0] == math.log(pd.M_WET), r[N] == 0, v[N] == 0,
                v[1:] == v[:-1] + h / 2 * (u[1:] + u[:-1]) + h * g,
                r[1:] == r[:-1] + h * v[:-1] + h**2 / 6 * (2 * u[:-1] + u[1:]) + h**2 / 2 * g,
                z[1:] == z[:-1] - pd.ALPHA * h / 2 * (sig[1:] + sig[:-1]),
                cp.norm(u, 2, axis=1) <= sig, z >= math.log(pd.M_DRY),
                cp.norm(r[:, 0:2], 2, axis=1) <= r[:, 2] / math.tan(pd.GLIDE_SLOPE),
                sig <= cp.multiply(pd.T_MAX * np.exp(-z_ref), 1 - (z - z_ref)),
                cp.ExpCone(math.log(pd.T_MIN) - z, np.ones(N + 1), sig)]
        prob = cp.Problem(cp.Maximize(z[N]), cons)
        prob.solve(solver=cp.CLARABEL)
        if prob.status != cp.OPTIMAL:
            raise RuntimeError(f"the convex problem at t_f = {tf} ended {prob.status}")
        new = pd.M_WET - math.exp(float(z.value[N]))
        moved = float(np.max(np.abs(z.value - z_ref)))
        z_ref = z.value.copy()
        slack = float(np.max(sig.value - np.linalg.norm(u.value, axis=1)) / np.max(sig.value))
        done = abs(new - val) < 1e-9 * new and moved < 1e-9
        val = new
        if done:
            break
    return val, slack


#: the optimal t_f [s] of the zoo's descent, from IPOPT on N = 200 (``benchmarks.zoo_certify --only powered_descent``)
DESCENT_TF = 38.6

# -- IPOPT on the problem's own transcription ----------------------------------------------------------------------

def _casadi_model(family: str, kwargs: dict):
    """``(f_ca, cost_ca, cons_ca)`` of a zoo family, written again in CasADi."""
    import casadi as ca

    from problems import (
        brachistochrone_variants,
        dubins,
        goddard,
        hypersensitive,
        linear_tangent,
        orbit_raising,
        parking,
        powered_descent,
    )

    def tf_cost(V):
        return V.tf

    def no_cons(V):
        return []

    if family == "zoo_brachistochrone":
        g = brachistochrone_variants.G

        def f(x, u, p):
            return ca.vertcat(x[2] * ca.sin(u[0]), -x[2] * ca.cos(u[0]), g * ca.cos(u[0]))

        return f, tf_cost, no_cons
    if family == "zoo_zermelo":
        w = np.asarray(kwargs.get("current", (0.0, 0.0)), float)
        shear = float(kwargs.get("shear", 0.0))
        vector = kwargs.get("heading", "angle") == "vector"

        def f(x, u, p):
            e = u if vector else ca.vertcat(ca.cos(u[0]), ca.sin(u[0]))
            return e + ca.vertcat(w[0] - shear * x[1], w[1])

        return f, tf_cost, ((lambda V: [(ca.sum2(V.U**2) - 1.0, -np.inf, 0.0)]) if vector else no_cons)
    if family == "zoo_parking":
        L = parking.WHEELBASE

        def f(x, u, p):
            return ca.vertcat(x[3] * ca.cos(x[2]), x[3] * ca.sin(x[2]), x[3] * ca.tan(u[1]) / L, u[0])

        return f, tf_cost, no_cons
    if family == "zoo_powered_descent":
        pd = powered_descent

        def f(x, u, p):
            return ca.vertcat(x[3:6], u / x[6] + pd.GRAVITY, -pd.ALPHA * ca.sqrt(ca.sumsqr(u)))

        def cons(V):
            thrust2 = ca.sum2(V.U**2)
            cone = ca.sum2(V.X[:, 0:2] ** 2) - (V.X[:, 2] / math.tan(pd.GLIDE_SLOPE)) ** 2
            return [(thrust2 / pd.T_MAX**2, -np.inf, 1.0), (thrust2 / pd.T_MIN**2, 1.0, np.inf),
                    (cone / 1e6, -np.inf, 0.0)]

        return f, (lambda V: pd.M_WET - V.X[V.X.shape[0] - 1, 6]), cons
    if family == "zoo_orbit_raising":
        T, mdot = orbit_raising.THRUST, orbit_raising.MASS_RATE

        def f(x, u, p):
            r, ur, vt, m = x[0], x[1], x[2], x[3]
            return ca.vertcat(ur, vt**2 / r - 1 / r**2 + T * ca.sin(u[0]) / m, -ur * vt / r + T * ca.cos(u[0]) / m,
                              -mdot)

        def cons(V):
            n = V.X.shape[0] - 1
            return [(V.X[n, 2] - 1 / ca.sqrt(V.X[n, 0]), 0.0, 0.0)]

        return f, (lambda V: -V.X[V.X.shape[0] - 1, 0]), cons
    if family == "zoo_disk_detour":
        o = np.asarray(kwargs.get("center", (5.0, 0.3)), float)
        R = float(kwargs.get("radius", 2.0))
        vmax = float(kwargs.get("v_max", 1.0))

        def f(x, u, p):
            return u

        def cons(V):
            out = [(ca.sum2(V.U**2) / vmax**2, -np.inf, 1.0),
                   (((V.X[:, 0] - o[0]) ** 2 + (V.X[:, 1] - o[1]) ** 2) / R**2, 1.0, np.inf)]
            for tau in (0.25, 0.5, 0.75):
                n = V.X.shape[0] - 1
                P = V.X[:n, :] + ca.repmat(V.s, 1, 2) * (V.U[:n, :] * tau + (V.U[1:, :] - V.U[:n, :]) * tau**2 / 2)
                out.append((((P[:, 0] - o[0]) ** 2 + (P[:, 1] - o[1]) ** 2) / R**2, 1.0, np.inf))
            return out

        return f, tf_cost, cons
    if family == "zoo_dubins":
        speed = float(kwargs.get("speed", 1.0))
        del dubins

        def f(x, u, p):
            return ca.vertcat(speed * ca.cos(x[2]), speed * ca.sin(x[2]), u[0])

        return f, tf_cost, no_cons
    if family == "zoo_hypersensitive":
        tfin = float(kwargs.get("t_final", 10.0))
        del hypersensitive

        def f(x, u, p):
            return -x**3 + u

        def cost(V):
            n = V.X.shape[0] - 1
            dt = tfin / n
            u0, u1 = V.U[:n, 0], V.U[1:, 0]
            w = np.r_[0.5, np.ones(n - 1), 0.5]
            return 0.5 * (dt * ca.sum1(w * V.X[:, 0] ** 2)
                          + dt / 6 * (ca.sumsqr(u0) + ca.sumsqr(u1) + ca.sumsqr(u0 + u1)))

        return f, cost, no_cons
    if family == "zoo_goddard":
        gd = goddard

        def f(x, u, p):
            drag = gd.D_C * x[1] ** 2 * ca.exp(-gd.H_C * (x[0] - 1.0))
            return ca.vertcat(x[1], (u[0] - drag) / x[2] - 1 / x[0] ** 2, -u[0] / gd.EXHAUST)

        return f, (lambda V: -V.X[V.X.shape[0] - 1, 0]), no_cons
    if family == "zoo_linear_tangent":
        a = float(kwargs.get("accel", 3 * linear_tangent.G_MOON))
        g = float(kwargs.get("g", linear_tangent.G_MOON))

        def f(x, u, p):
            return ca.vertcat(x[2], x[3], a * ca.cos(u[0]), a * ca.sin(u[0]) - g)

        return f, tf_cost, no_cons
    raise KeyError(f"no CasADi model for {family!r}")


def ipopt_optimum(family: str, kwargs: dict, starts: int = 4, seed: int = 0) -> dict:
    """IPOPT on the problem's own transcription from ``starts`` starts: the best cost, and every start's."""
    import ptr
    from benchmarks.ipopt_peer import Spec, transcribe

    problem = ptr.get(family)(**kwargs)
    f, cost, cons = _casadi_model(family, kwargs)
    settings = ptr.Settings(verbose=False)
    base = problem.guess(problem.constant_values())
    rng = np.random.default_rng(seed)
    guesses = [base, base._replace(s=0.7 * base.s), base._replace(s=1.5 * base.s)]
    lo, hi = problem.u_bounds if problem.u_bounds is not None else (None, None)
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0) if lo is not None else 1.0
    while len(guesses) < starts:
        U = base.U + 0.1 * span * rng.standard_normal(base.U.shape)
        if lo is not None:
            U = np.clip(U, lo, hi)
        guesses.append(base._replace(U=U))
    runs = []
    for guess in guesses[:starts]:
        spec = Spec(label=family, problem=problem, settings=settings, f_ca=f, cost_ca=cost,
                    cost_np=lambda Z: 0.0, cons_ca=cons, guess=guess)
        opti, (_, _, s, _), _ = transcribe(spec, settings.rk4_substeps)
        opti.solver("ipopt", {"print_time": False},
                    {"print_level": 0, "max_iter": 3000, "sb": "yes", "tol": 1e-10, "acceptable_tol": 1e-8})
        try:
            sol = opti.solve()
            runs.append({"cost": float(sol.value(opti.f)), "success": True, "tf": float(np.sum(sol.value(s)))})
        except RuntimeError:
            runs.append({"cost": float(opti.debug.value(opti.f)), "success": False})
    good = [r["cost"] for r in runs if r["success"]]
    best = min(good) if good else math.nan
    agree = sum(1 for c in good if abs(c - best) <= 1e-7 * max(1.0, abs(best)))
    return {"optimum": best, "starts": len(runs), "succeeded": len(good), "agree_1e-7": agree, "runs": runs}


# -- the command line ----------------------------------------------------------------------------------------------

def certify_case(case, fine: int) -> dict:
    """Every certificate that applies to a zoo case (``problems.zoo.ZooCase``)."""
    out: dict = {"case": case.name, "recorded": case.optimum, "recorded_continuous": case.continuous}
    for label, fn in case_certifiers(case, fine).items():
        try:
            out[label] = fn()
        except Exception as exc:  # one method failing must not lose the others' results
            out[label] = {"error": f"{type(exc).__name__}: {exc}"}
        print(f"  {case.name}: {label} = {out[label]}", flush=True)
    return out


def case_certifiers(case, fine: int) -> dict[str, Callable[[], object]]:
    """The independent methods for one case (see the module docstring)."""
    kw = dict(case.kwargs)
    fam = case.family
    found: dict[str, Callable[[], object]] = {}
    N = int(kw.get("N", 40))
    if fam == "zoo_integrator_chain":
        import ptr

        start = np.asarray(kw["start"], float)
        A, B = chain_matrices(start.size)
        v_max = kw.get("v_max")
        lo = hi = None
        if v_max is not None:
            lo, hi = np.full(start.size, -np.inf), np.full(start.size, np.inf)
            lo[1], hi[1] = -v_max, v_max
        u_max = kw.get("u_max", 1.0)
        if kw.get("time_mode", ptr.TimeMode.FREE_SHARED) is ptr.TimeMode.FREE_SHARED:
            found["lp_bisection_same_mesh"] = lambda: linear_min_time(A, B, start, np.zeros(start.size), u_max, N,
                                                                      lo, hi)
        found["lp_bisection_fine_mesh"] = lambda: linear_min_time(A, B, start, np.zeros(start.size), u_max,
                                                                  N * fine * 2, lo, hi)
        if v_max is None and u_max == 1.0:
            found["switch_times"] = lambda: chain_switch_times(start)[0]
    elif fam == "zoo_bryson_denham":
        l = kw["l"]
        found["qp_same_mesh"] = lambda: linear_qp([[0, 1], [0, 0]], [[0], [1]], np.zeros((2, 2)), [[0.5]],
                                                  [0, 1], [0, -1], 1.0, N, x_hi=np.array([l, np.inf]))
        found["qp_fine_mesh"] = lambda: linear_qp([[0, 1], [0, 0]], [[0], [1]], np.zeros((2, 2)), [[0.5]],
                                                  [0, 1], [0, -1], 1.0, 2000, x_hi=np.array([l, np.inf]))
    elif fam == "zoo_linear_quadratic":
        args = (kw["A"], kw.get("B", ((0.0,), (1.0,))), kw["Q"], kw.get("R", ((1.0,),)), kw.get("x0", (1.0, 0.0)),
                kw.get("xf", (0.0, 0.0)), kw.get("T", 3.0))
        found["qp_same_mesh"] = lambda: linear_qp(*args, N, P_T=kw.get("P_T"))
        found["qp_fine_mesh"] = lambda: linear_qp(*args, N * fine * 10, P_T=kw.get("P_T"))
    elif fam == "zoo_hypersensitive":
        found["bvp"] = lambda: hypersensitive_bvp(kw.get("t_final", 10.0), kw.get("x0", 1.0), kw.get("xf", 1.5))
    elif fam == "zoo_zermelo" and kw.get("shear", 0.0):
        found["shooting"] = lambda: shear_zermelo(kw.get("p0", (0.0, 0.0)), kw.get("p1", (6.0, 2.0)),
                                                  kw["shear"])[0]
    elif fam == "zoo_linear_tangent":
        from problems.linear_tangent import G_MOON

        found["shooting"] = lambda: linear_tangent(kw.get("accel", 3 * G_MOON), kw.get("altitude", 15e3),
                                                   kw.get("speed", 1680.0), kw.get("g", G_MOON))[0]
    elif fam == "zoo_powered_descent":  # at IPOPT's fine-mesh t_f, on two meshes
        for n in (100, 200):
            found[f"lossless_convexification_N{n}"] = lambda n=n: lossless_descent_fuel(
                kw.get("r0", (2000.0, 500.0, 1500.0)), kw.get("v0", (-60.0, 10.0, -50.0)), DESCENT_TF, n)
    if fam not in ("zoo_integrator_chain", "zoo_bryson_denham", "zoo_linear_quadratic"):
        found["ipopt_same_mesh"] = lambda: ipopt_optimum(fam, kw)
        if fine > 1:
            found["ipopt_fine_mesh"] = lambda: ipopt_optimum(fam, {**kw, "N": N * fine}, starts=2)
    return found


def main() -> None:
    """The command line (see the module docstring)."""
    from benchmarks._results import write_results
    from problems.zoo import CASES

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default=None, help="comma-separated case names (default: all)")
    parser.add_argument("--fine", type=int, default=5,
                        help="the fine mesh has this many times more intervals (IPOPT's fine mesh: 1 skips it)")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/zoo_certificates.json")
    args = parser.parse_args()
    names = set(args.only.split(",")) if args.only else None
    rows = [certify_case(c, args.fine) for c in CASES if names is None or c.name in names]
    write_results(args.out, json.dumps({"machine_cores": os.cpu_count(), "cases": rows}, indent=1, default=str))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
