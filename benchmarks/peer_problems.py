"""OpenSCvx 0.5.2's example problems written as ``ptr.Problem``s, and the checks
shared by both tools.

Each builder mirrors the example of the same name in OpenSCvx's 0.5.2 source
distribution (see ``benchmarks/openscvx_runner.py``, which builds them with
OpenSCvx itself): the same nodes (OpenSCvx's ``N`` counts nodes, so PTR's
``N`` is one less), dynamics, bounds, boundary values, time-dilation bounds
(OpenSCvx's ``s`` is d t / d tau with tau in [0, 1], so an interval lasts
``s / (n - 1)``), convex constraints and initial guesses. OpenSCvx imposes its
box and obstacle constraints in continuous time (CTCS); here they hold at the
nodes and, as ``between_nodes`` constraints, at ``M`` instants inside every
interval. The numbers the examples derive at run time (the obstacle
ellipsoids, which OpenSCvx draws with its own JAX PRNG in float32) are the ones
recorded in ``shared/peers/openscvx-0.5.2-examples.json``.

Every case also gives the true dynamics in NumPy (written again, not the JAX
function the solver differentiates) for :func:`true_defect`, the scipy
re-integration both tools are judged by, and its path constraints for
:func:`path_violation`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cvxpy as cp
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import ptr


@dataclass(frozen=True)
class PeerCase:
    """One OpenSCvx example as PTR solves it, and how to judge any tool's answer.

    Attributes:
        name: the OpenSCvx runner's case name.
        label: for tables.
        problem: the ``ptr.Problem``.
        settings: PTR settings used for it.
        f_np: ``(x, u) -> xdot`` in NumPy (the true dynamics, for re-integration).
        path: ``(x) -> g[m]`` with ``g <= 0`` required at every instant (state
            bounds, obstacles), in the problem's units.
        t_opt: the known optimum (or best known) final time, None if none.
        t_opt_note: where it comes from.
    """

    name: str
    label: str
    problem: ptr.Problem
    settings: ptr.Settings
    f_np: Callable[[np.ndarray, np.ndarray], np.ndarray]
    path: Callable[[np.ndarray], np.ndarray]
    t_opt: float | None
    t_opt_note: str
    meta: dict = field(default_factory=dict)


def _box_rows(lo: np.ndarray, hi: np.ndarray):
    """Indices and signs of the finite state bounds: ``sign * (x_i - b_i) <= 0``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    up = np.flatnonzero(np.isfinite(hi))
    dn = np.flatnonzero(np.isfinite(lo))
    idx = np.concatenate([up, dn])
    sign = np.concatenate([np.ones(up.size), -np.ones(dn.size)])
    bound = np.concatenate([hi[up], lo[dn]])
    width = np.where(np.isfinite(hi - lo), np.maximum(hi - lo, 1e-9), 1.0)
    return idx, sign, bound, width[idx]


def box_between(lo, hi, between: int, name: str = "box_between") -> ptr.NonconvexConstraint:
    """The state bounds ``lo <= x <= hi`` at ``between`` instants inside every
    interval (the nodes have them as bounds already), scaled by the bound widths:
    the continuous-time counterpart of OpenSCvx's CTCS box constraints."""
    idx, sign, bound, width = _box_rows(lo, hi)

    def fn(x, u, p, c):
        return sign * (x[idx] - bound) / width

    return ptr.NonconvexConstraint(name=name, fn=fn, between_nodes=between, at_nodes=False)


def box_path(lo, hi) -> Callable[[np.ndarray], np.ndarray]:
    idx, sign, bound, _ = _box_rows(lo, hi)
    return lambda x: sign * (x[idx] - bound)


# ---------------------------------------------------------------------------------------------
# Dubins car (examples/car/dubins_car.py): 8 nodes, straight line at full speed is optimal.
# ---------------------------------------------------------------------------------------------

DUBINS = {"n": 8, "total_time": 1.2, "obs_center": (-2.01, 0.0), "obs_radius": 1.0}


def dubins_car(between: int = 4) -> PeerCase:
    n, T = DUBINS["n"], DUBINS["total_time"]
    N = n - 1
    cx, cy = DUBINS["obs_center"]
    r = DUBINS["obs_radius"]
    x_lo, x_hi = np.array([-5.0, -5.0, -2 * math.pi]), np.array([5.0, 5.0, 2 * math.pi])

    def dynamics(x, u, p, c):
        return jnp.array([u[0] * jnp.sin(x[2]), u[0] * jnp.cos(x[2]), u[1]])

    def f_np(x, u):
        return np.array([u[0] * math.sin(x[2]), u[0] * math.cos(x[2]), u[1]])

    def keep_out(x, u, p, c):
        return (r**2 - (x[0] - cx) ** 2 - (x[1] - cy) ** 2) / r**2

    def guess(c):
        tau = np.linspace(0.0, 1.0, n)[:, None]
        X = np.array([0.0, -2.0, 0.0]) + tau * np.array([0.0, 4.0, 0.0])
        return ptr.Guess(X=X, U=np.zeros((n, 2)), s=np.full(N, T / N), p=np.zeros(0))

    problem = ptr.Problem(
        name="openscvx_dubins_car", nx=3, nu=2, N=N, dynamics=dynamics, guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.02 * T / N, 3.0 * T / N),  # OpenSCvx: time_dilation_min = 0.02 T, max = 3 T (default)
        x_bounds=(x_lo, x_hi),
        u_bounds=(np.array([0.0, -5.0]), np.array([10.0, 5.0])),
        initial_state=np.array([0.0, -2.0, 0.0]),
        final_state=np.array([0.0, 2.0, np.nan]),
        convex_cost=lambda v: v.tf,
        convex_constraints=lambda v: [v.tf <= 20.0],
        nonconvex_constraints=(
            ptr.NonconvexConstraint(name="obstacle", fn=keep_out, between_nodes=between),
            box_between(x_lo, x_hi, between),
        ),
    )

    def path(x):
        return np.concatenate([box_path(x_lo, x_hi)(x), [r - math.hypot(x[0] - cx, x[1] - cy)]])

    settings = ptr.Settings(verbose=False, rk4_substeps=10)
    return PeerCase("dubins_car", "Dubins car, 8 nodes", problem, settings, f_np, path, 0.4,
                    "straight line at full speed: 4 m / 10 m/s")


# ---------------------------------------------------------------------------------------------
# Brachistochrone (examples/abstract/brachistochrone.py): 2 nodes, g = 9.81.
# ---------------------------------------------------------------------------------------------

G_BRACH = 9.81


def cycloid_time(dx: float, dy: float, g: float) -> float:
    from scipy.optimize import brentq

    phi = brentq(lambda f: (f - math.sin(f)) / (1 - math.cos(f)) - dx / dy, 1e-3, 2 * math.pi - 1e-3)
    return phi * math.sqrt(dy / (1 - math.cos(phi)) / g)


def brachistochrone(between: int = 29, substeps: int = 60) -> PeerCase:
    n, T, g = 2, 2.0, G_BRACH
    N = n - 1
    x_lo, x_hi = np.zeros(3), np.full(3, 10.0)
    th_max = 100.5 * math.pi / 180

    def dynamics(x, u, p, c):
        return jnp.array([x[2] * jnp.sin(u[0]), -x[2] * jnp.cos(u[0]), g * jnp.cos(u[0])])

    def f_np(x, u):
        return np.array([x[2] * math.sin(u[0]), -x[2] * math.cos(u[0]), g * math.cos(u[0])])

    def guess(c):
        X = np.array([[0.0, 10.0, 0.0], [10.0, 5.0, 10.0]])
        U = np.linspace(5 * math.pi / 180, th_max, n).reshape(-1, 1)
        return ptr.Guess(X=X, U=U, s=np.full(N, T / N), p=np.zeros(0))

    problem = ptr.Problem(
        name="openscvx_brachistochrone", nx=3, nu=1, N=N, dynamics=dynamics, guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.3 * T / N, 3.0 * T / N),  # OpenSCvx's default dilation bounds
        x_bounds=(x_lo, x_hi),
        u_bounds=(np.array([0.0]), np.array([th_max])),
        initial_state=np.array([0.0, 10.0, 0.0]),
        final_state=np.array([10.0, 5.0, np.nan]),
        convex_cost=lambda v: v.tf,
        convex_constraints=lambda v: [v.tf <= T],
        nonconvex_constraints=(box_between(x_lo, x_hi, between),),
    )
    settings = ptr.Settings(verbose=False, rk4_substeps=substeps)
    t_opt = cycloid_time(10.0, 5.0, g)
    return PeerCase("brachistochrone", "brachistochrone, 2 nodes", problem, settings, f_np,
                    box_path(x_lo, x_hi), t_opt,
                    "cycloid (the 10 m/s speed bound is active near the bottom, so the constrained optimum is a "
                    "little above it)")


# ---------------------------------------------------------------------------------------------
# Drone racing, double integrator (examples/drone/dr_double_integrator.py): 22 nodes, 10 gates.
# ---------------------------------------------------------------------------------------------

#: Gate centers after the example's +2.5 m shift in x and z.
GATES = np.array([
    [61.936, 0.000, 22.5], [95.464, -23.750, 28.024], [95.464, -29.274, 22.5], [95.464, -23.750, 22.5],
    [132.650, -23.750, 22.5], [154.900, -73.152, 22.5], [95.464, -75.080, 22.5], [95.464, -68.556, 22.5],
    [61.936, -81.358, 22.5], [24.750, -42.672, 22.5],
])
F_MAX = 4.179446268 * 9.81
G_DRONE = -9.18


def _gate_matrix() -> np.ndarray:
    rot = np.array([[math.cos(math.pi / 2), math.sin(math.pi / 2), 0],
                    [-math.sin(math.pi / 2), math.cos(math.pi / 2), 0], [0, 0, 1]])
    return rot @ np.diag(1 / np.array([2.5, 1e-4, 2.5])) @ rot.T


def drone_racing(between: int = 0) -> PeerCase:
    n, T = 22, 24.0
    N = n - 1
    gate_nodes = np.arange(2, n, 2)
    A_gate = _gate_matrix()
    x_lo = np.array([-200.0, -100, 15, -100, -100, -100])
    x_hi = np.array([200.0, 100, 50, 100, 100, 100])
    start = np.array([10.0, 0, 20])

    def dynamics(x, u, p, c):
        return jnp.concatenate([x[3:6], u + jnp.array([0.0, 0.0, G_DRONE])])

    def f_np(x, u):
        return np.concatenate([x[3:6], u + np.array([0.0, 0.0, G_DRONE])])

    def guess(c):
        keys = np.vstack([start, GATES, start])
        nodes = np.concatenate([[0], gate_nodes, [n - 1]])
        P = np.column_stack([np.interp(np.arange(n), nodes, keys[:, i]) for i in range(3)])
        X = np.column_stack([P, np.zeros((n, 3))])
        U = np.tile([0.0, 0.0, 10.0], (n, 1))
        return ptr.Guess(X=X, U=U, s=np.full(N, T / N), p=np.zeros(0))

    def constraints(v):
        out = [v.tf <= T]
        for k, gate in zip(gate_nodes, GATES, strict=True):
            out.append(cp.norm(A_gate @ v.X[k, 0:3] - A_gate @ gate, "inf") <= 1.0)
        return out

    problem = ptr.Problem(
        name="openscvx_drone_racing", nx=6, nu=3, N=N, dynamics=dynamics, guess=guess,
        time_mode=ptr.TimeMode.FREE_PER_INTERVAL,
        s_bounds=(0.3 * T / N, 3.0 * T / N),
        x_bounds=(x_lo, x_hi),
        u_bounds=(np.full(3, -F_MAX), np.full(3, F_MAX)),
        initial_state=np.concatenate([start, np.zeros(3)]),
        final_state=np.concatenate([start, np.full(3, np.nan)]),
        convex_cost=lambda v: v.tf / 10.0,
        convex_constraints=constraints,
        nonconvex_constraints=(box_between(x_lo, x_hi, between),) if between else (),
        # The speeds reach ~30 m/s, not the 100 m/s bound; positions move by tens of metres.
        scaling=ptr.Scaling(x_scale=np.array([50.0, 50.0, 10.0, 20.0, 20.0, 10.0]),
                            x_center=np.array([80.0, -40.0, 25.0, 0.0, 0.0, 0.0])),
    )
    settings = ptr.Settings(verbose=False, rk4_substeps=4)
    return PeerCase("drone_racing", "drone racing, 10 gates, 22 nodes", problem, settings, f_np,
                    box_path(x_lo, x_hi), None, "no closed form",
                    {"gate_nodes": gate_nodes.tolist(), "tf_per_cost": 10.0})


# ---------------------------------------------------------------------------------------------
# 6-DoF quadrotor around 3 ellipsoids (examples/drone/obstacle_avoidance.py): 6 nodes.
# ---------------------------------------------------------------------------------------------

#: The ellipsoids' matrices as OpenSCvx builds them (its float32 QR; from the peers JSON).
A_OBS = np.array([
    ((0.46003812551498413, -0.03103310987353325, -0.07250268757343292),
     (-0.031033119186758995, 0.481626033782959, 0.0031473245471715927),
     (-0.07250268757343292, 0.0031473273411393166, 0.6377045512199402)),
    ((0.4191875159740448, -0.044198255985975266, 0.056656014174222946),
     (-0.044198229908943176, 0.5293793678283691, -0.03646444156765938),
     (0.056656017899513245, -0.036464445292949677, 0.2978796064853668)),
    ((0.49077966809272766, -0.3044274151325226, -0.15649691224098206),
     (-0.3044274151325226, 0.9781422019004822, -0.11116703599691391),
     (-0.15649689733982086, -0.1111670434474945, 0.9350699782371521)),
])
OBS_CENTERS = np.array([[-5.1, 0.1, 2.0], [0.1, 0.1, 2.0], [5.1, 0.1, 2.0]])


def _quad_f(x, u, xp):
    """``(r, v, q, w)' = (v, R(q/|q|) f / m + g, 0.5 Omega(w) q/|q|, J^-1 (tau - w x J w))``, m = 1, J = I."""
    v, q, w = x[3:6], x[6:10], x[10:13]
    q = q / xp.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    R = xp.array([
        [1 - 2 * (qy**2 + qz**2), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx**2 + qz**2), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx**2 + qy**2)],
    ])
    wx, wy, wz = w[0], w[1], w[2]
    Om = xp.array([[0, -wx, -wy, -wz], [wx, 0, wz, -wy], [wy, -wz, 0, wx], [wz, wy, -wx, 0]])
    f, tau = u[0:3], u[3:6]
    v_dot = R @ f + xp.array([0.0, 0.0, G_DRONE])
    q_dot = 0.5 * Om @ q
    w_dot = tau  # J^-1 (tau - w x (J w)) with J = I: w x w = 0
    return xp.concatenate([v, v_dot, q_dot, w_dot])


def obstacle_avoidance(between: int = 4, substeps: int = 30) -> PeerCase:
    n, T = 6, 4.0
    N = n - 1
    x_lo = np.array([-200.0, -100, 0, -100, -100, -100, -1, -1, -1, -1, -10, -10, -10])
    x_hi = np.array([200.0, 10, 20, 100, 100, 100, 1, 1, 1, 1, 10, 10, 10])
    u_lo = np.array([0, 0, 0, -18.665, -18.665, -0.55562])
    u_hi = np.array([0, 0, F_MAX, 18.665, 18.665, 0.55562])
    x0 = np.array([10.0, 0, 2, 0, 0, 0, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan])
    xf = np.array([-10.0, 0, 2] + [np.nan] * 10)

    def dynamics(x, u, p, c):
        return _quad_f(x, u, jnp)

    def f_np(x, u):
        return _quad_f(x, u, np)

    A_obs, centers = jnp.asarray(A_OBS), jnp.asarray(OBS_CENTERS)

    def keep_out(x, u, p, c):  # all three in one constraint: one flow between the nodes, traced once
        d = x[0:3] - centers
        return 1.0 - jnp.einsum("ki,kij,kj->k", d, A_obs, d)

    def guess(c):
        first = np.array([10.0, 0, 2, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0])
        last = np.array([-10.0, 0, 2, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0])
        tau = np.linspace(0.0, 1.0, n)[:, None]
        U = np.tile([0.0, 0.0, F_MAX, 0.0, 0.0, 0.0], (n, 1))
        return ptr.Guess(X=first + tau * (last - first), U=U, s=np.full(N, T / N), p=np.zeros(0))

    problem = ptr.Problem(
        name="openscvx_obstacle_avoidance", nx=13, nu=6, N=N, dynamics=dynamics, guess=guess,
        time_mode=ptr.TimeMode.FREE_PER_INTERVAL,
        s_bounds=(0.3 * T / N, 3.0 * T / N),
        x_bounds=(x_lo, x_hi),
        u_bounds=(u_lo, u_hi),
        initial_state=x0,
        final_state=xf,
        convex_cost=lambda v: v.tf,
        convex_constraints=lambda v: [v.tf <= T],
        nonconvex_constraints=(ptr.NonconvexConstraint(name="obstacles", fn=keep_out, between_nodes=between),),
        scaling=ptr.Scaling(x_scale=np.array([10.0, 2.0, 2.0, 10, 10, 10, 1, 1, 1, 1, 5, 5, 5]),
                            x_center=np.zeros(13)),
    )

    def path(x):
        d = x[0:3] - OBS_CENTERS
        return np.concatenate([box_path(x_lo, x_hi)(x), 1.0 - np.einsum("ki,kij,kj->k", d, A_OBS, d)])

    settings = ptr.Settings(verbose=False, rk4_substeps=substeps)
    return PeerCase("obstacle_avoidance", "6-DoF quadrotor, 3 ellipsoids, 6 nodes", problem, settings, f_np,
                    path, 1.2, "reachable per the issue (best known)")


CASES: dict[str, Callable[[], PeerCase]] = {
    "dubins_car": dubins_car,
    "brachistochrone": brachistochrone,
    "drone_racing": drone_racing,
    "obstacle_avoidance": obstacle_avoidance,
}


# ---------------------------------------------------------------------------------------------
# Independent checks: scipy re-integration of nodes + first-order-hold inputs.
# ---------------------------------------------------------------------------------------------

def _interval(f_np, x0, u0, u1, t0, t1, dense: int = 0, rtol=1e-12, atol=1e-12, slope: float = 1.0):
    h = t1 - t0
    if h <= 0:
        return np.asarray(x0, float), np.asarray(x0, float)[None]

    def rhs(t, x):
        tau = min(max((t - t0) / h, 0.0), 1.0)
        return f_np(x, u0 + slope * tau * (u1 - u0))

    t_eval = np.linspace(t0, t1, dense + 2)[1:-1] if dense else None
    sol = solve_ivp(rhs, (t0, t1), np.asarray(x0, float), method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
    inner = sol.y.T if dense else np.zeros((0, len(x0)))
    if dense:
        end = solve_ivp(rhs, (t0, t1), np.asarray(x0, float), method="DOP853", rtol=rtol, atol=atol).y[:, -1]
    else:
        end = sol.y[:, -1]
    return end, inner


def state_scale(X: np.ndarray) -> np.ndarray:
    """Per component: ``max(1, max_k |X_ki|)`` (relative for large, absolute for small components)."""
    return np.maximum(1.0, np.max(np.abs(X), axis=0))


def true_defect(f_np, t: np.ndarray, X: np.ndarray, U: np.ndarray, slope: float = 1.0) -> dict:
    """Re-integrate with scipy (DOP853, tol 1e-12) from every node under the
    first-order-hold input over the node times ``t``, and from ``X[0]`` over the
    whole horizon: the largest error against the next node (multiple shooting)
    and against every node (single shooting), per component over
    ``max(1, max |x_i|)``, infinity norm.

    ``slope``: the input on interval k is ``u_k + slope * tau (u_{k+1} - u_k)``,
    ``tau`` in [0, 1]; 1 is the first-order hold. OpenSCvx 0.5.2 integrates
    with ``slope = n / (n - 1)`` (``n`` nodes; see ``benchmarks/README.md``)."""
    t, X, U = (np.asarray(a, float) for a in (t, X, U))
    scale = state_scale(X)
    multi, single = 0.0, 0.0
    x = X[0]
    for k in range(len(t) - 1):
        end, _ = _interval(f_np, X[k], U[k], U[k + 1], t[k], t[k + 1], slope=slope)
        multi = max(multi, float(np.max(np.abs(end - X[k + 1]) / scale)))
        x, _ = _interval(f_np, x, U[k], U[k + 1], t[k], t[k + 1], slope=slope)
        single = max(single, float(np.max(np.abs(x - X[k + 1]) / scale)))
    return {"multiple_shooting": multi, "single_shooting": single}


def path_violation(f_np, path, t, X, U, per_interval: int = 40, slope: float = 1.0) -> float:
    """Largest value of the path constraints ``g(x(t)) <= 0`` (box bounds,
    obstacles) at the nodes and at ``per_interval`` instants of every interval of
    the multiple-shooting re-integration (0 when none is violated); ``slope``
    as in :func:`true_defect`."""
    t, X, U = (np.asarray(a, float) for a in (t, X, U))
    worst = max(float(np.max(path(x))) for x in X)
    for k in range(len(t) - 1):
        _, inner = _interval(f_np, X[k], U[k], U[k + 1], t[k], t[k + 1], dense=per_interval, rtol=1e-10, atol=1e-10,
                             slope=slope)
        for x in inner:
            worst = max(worst, float(np.max(path(x))))
    return max(worst, 0.0)
