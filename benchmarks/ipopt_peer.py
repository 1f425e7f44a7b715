"""PTR vs CasADi + IPOPT on the same transcription.

    python -m benchmarks.ipopt_peer [--cases ...] [--repeats 3] [--out benchmarks/results/ipopt_peer.json]

Needs ``casadi`` (``pip install casadi``; IPOPT ships inside its wheel); without
it the script says so and exits 0.

The NLP IPOPT solves is PTR's transcription, written again in CasADi: the same
``N`` intervals and ``N + 1`` nodes, first-order-hold inputs, the interval flow
integrated by RK4 with PTR's ``rk4_substeps`` steps in normalized time
(``dx/dtau = s_k f(x, u_k + tau (u_{k+1} - u_k))``, as ``ptr/integrate.py``),
one dilation per interval or one shared (as the problem's ``time_mode``), the
same bounds, boundary values, constraints (convex and non-convex, at the same
nodes; norm bounds squared, to be smooth), the same cost and the same initial
guess.

Each answer (PTR's and IPOPT's) is re-checked here, independently of both:
the cost recomputed from the returned nodes, the largest violation of the
transcription's constraints (bounds, boundary values, the problem's
constraints, in the problem's units) and of its RK4 dynamics, and the true
dynamics defect from a scipy re-integration (``peer_problems.true_defect``).
Timings: IPOPT's wall time of ``solve`` (the NLP built beforehand, no JIT), and
PTR's warm solve (median of ``--repeats``, compiled solver).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks._results import bar_chart, write_results

ROOT = Path(__file__).resolve().parent.parent


@dataclass
class Spec:
    """A case: its ptr problem and settings, what IPOPT needs on top of the
    generic transcription, and its own numpy checks.

    ``f_ca(x, u, p)``: dynamics in CasADi. ``cost_ca(V)``/``cost_np(Z)``: the
    cost; ``cons_ca(V)``: list of ``(expr, lo, hi)``; ``viol_np(Z)``: dict of
    violations (> 0 violated) in the problem's units. ``V``/``Z`` have fields
    ``X, U, s, p, tf`` (CasADi resp. numpy); ``s`` is per interval.
    ``info``: whatever else a caller of the spec needs (the UGV's scenario,
    windows and recovery law).
    """

    label: str
    problem: object
    settings: object
    f_ca: Callable
    cost_ca: Callable
    cost_np: Callable
    cons_ca: Callable = lambda V: []
    viol_np: Callable = lambda Z: {}
    constants: dict = field(default_factory=dict)
    guess: object = None
    optimum: float | None = None
    info: dict = field(default_factory=dict)


class Z:
    def __init__(self, X, U, s, p):
        self.X, self.U, self.s, self.p = (np.asarray(a, float) for a in (X, U, s, p))
        self.tf = float(np.sum(self.s))


# -- the cases ----------------------------------------------------------------------------------------------------

def _foh_energy_ca(U, dt):
    u0, u1 = U[:-1, 0], U[1:, 0]
    import casadi as ca
    return dt / 6.0 * (ca.sumsqr(u0) + ca.sumsqr(u1) + ca.sumsqr(u0 + u1))


def _foh_energy_np(U, dt):
    u0, u1 = U[:-1, 0], U[1:, 0]
    return dt / 6.0 * (np.sum(u0**2) + np.sum(u1**2) + np.sum((u0 + u1) ** 2))


def _di(x, u, p):
    import casadi as ca
    return ca.vertcat(x[1], u[0])


def toy_specs() -> dict[str, Callable[[], Spec]]:
    import casadi as ca

    import ptr
    from problems import unicycle_obstacles as uo
    from problems.brachistochrone import G as G_BR
    from problems.brachistochrone import optimal_time as brach_opt
    from problems.min_time_double_integrator import optimal_time as mt_opt
    from ptr.registry import recommended_settings

    def settings(name):
        return ptr.Settings(**recommended_settings(name), verbose=False)

    def min_energy():
        pb = ptr.get("min_energy_double_integrator")()
        dt = pb.final_time / pb.N
        return Spec("min-energy double integrator (J* = 12)", pb, settings("min_energy_double_integrator"), _di,
                    lambda V: _foh_energy_ca(V.U, dt), lambda Z: _foh_energy_np(Z.U, dt), optimum=12.0)

    def min_time(x0, v0, mode):
        def make():
            pb = ptr.get("min_time_double_integrator")(x0=x0, v0=v0, N=50, time_mode=mode)
            tag = "one dilation per interval" if mode is ptr.TimeMode.FREE_PER_INTERVAL else "shared dilation"
            return Spec(f"min-time double integrator ({x0:g},{v0:g}), {tag}", pb,
                        settings("min_time_double_integrator"), _di, lambda V: V.tf, lambda Z: Z.tf,
                        optimum=mt_opt(x0, v0))
        return make

    def brach():
        pb = ptr.get("brachistochrone")()

        def f(x, u, p):
            return ca.vertcat(x[2] * ca.sin(u[0]), -x[2] * ca.cos(u[0]), G_BR * ca.cos(u[0]))

        return Spec("brachistochrone", pb, settings("brachistochrone"), f, lambda V: V.tf, lambda Z: Z.tf,
                    optimum=brach_opt(10.0, 5.0))

    def bryson():
        pb = ptr.get("bryson_denham")()
        dt, l = pb.final_time / pb.N, 1.0 / 9.0
        return Spec("Bryson-Denham, l = 1/9 (J* = 4)", pb, settings("bryson_denham"), _di,
                    lambda V: 0.5 * _foh_energy_ca(V.U, dt), lambda Z: 0.5 * _foh_energy_np(Z.U, dt),
                    cons_ca=lambda V: [(V.X[:, 0] - l, -np.inf, 0.0)],
                    viol_np=lambda Z: {"x_le_l": float(np.max(Z.X[:, 0] - l))}, optimum=4.0)

    def unicycle():
        pb = ptr.get("unicycle_obstacles")()
        N = pb.N

        def f(x, u, p):
            return ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])

        def cons(V):
            return [(r**2 - (V.X[:, 0] - c[0]) ** 2 - (V.X[:, 1] - c[1]) ** 2, -np.inf, 0.0) for c, r in uo.OBSTACLES]

        def viol(Z):
            return {f"obstacle_{i}": float(np.max(r**2 - (Z.X[:, 0] - c[0]) ** 2 - (Z.X[:, 1] - c[1]) ** 2))
                    for i, (c, r) in enumerate(uo.OBSTACLES)}

        w = uo.OMEGA_WEIGHT
        return Spec("unicycle around two obstacles", pb, settings("unicycle_obstacles"), f,
                    lambda V: V.tf + w * ca.sumsqr(V.U[:, 1]) / (N + 1),
                    lambda Z: Z.tf + w * float(np.sum(Z.U[:, 1] ** 2)) / (N + 1), cons_ca=cons, viol_np=viol)

    return {
        "min_energy_double_integrator": min_energy,
        "min_time_10": min_time(1.0, 0.0, ptr.TimeMode.FREE_SHARED),
        "min_time_11": min_time(1.0, 1.0, ptr.TimeMode.FREE_SHARED),
        "min_time_11_per_interval": min_time(1.0, 1.0, ptr.TimeMode.FREE_PER_INTERVAL),
        "min_time_10_per_interval": min_time(1.0, 0.0, ptr.TimeMode.FREE_PER_INTERVAL),
        "brachistochrone": brach,
        "bryson_denham": bryson,
        "unicycle_obstacles": unicycle,
    }


def _uav_f(uav):
    import casadi as ca

    def f(x, u, p):
        v = x[2:4]
        return ca.vertcat(v, u, uav.c2 * ca.dot(v, v) + uav.c1 * ca.dot(u, u))

    return f


def recovery_spec() -> Spec:
    """The case-study recovery from the border of R_K (benchmarks/uav_sorties.py)."""
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.recovery import SORTIE_SETTINGS, TERMINAL_MARGIN, linear_recovery_energy, recovery_problem
    from problems.monitoring.uav import case_study_uav

    uav = case_study_uav()
    law = recovery_law(uav)
    pb = recovery_problem(law)
    N = pb.N
    p_m, gamma = np.array([3000.0, 2000.0]), uav.gamma_max
    p_r = law.border_point(p_m, gamma, [1.0, 0.35], frac=1.0 - 1e-6)
    cap = min(gamma, linear_recovery_energy(law, p_m, p_r))
    constants = {"dp0": p_m - p_r, "energy_cap": np.array(cap)}
    scale = 1.0 * law.T_rec + 0.1 * uav.gamma_max
    eps = (1.0 - TERMINAL_MARGIN) * uav.epsilon
    P_c = law.P_c

    def cons(V):
        import casadi as ca
        out = [(V.X[0, 0:2].T - constants["dp0"], 0.0, 0.0), (V.X[0, 2:5].T, 0.0, 0.0),
               (ca.sum2(V.X[:, 2:4] ** 2) - uav.v_max**2, -np.inf, 0.0),
               (ca.sum2(V.U**2) - uav.a_max**2, -np.inf, 0.0),
               (ca.mtimes([V.X[N, 0:4], P_c, V.X[N, 0:4].T]) - eps, -np.inf, 0.0),
               (V.X[N, 4] - cap, -np.inf, 0.0), (V.X[:, 4], 0.0, np.inf)]
        return out

    def viol(Z):
        x = Z.X
        return {
            "start": float(max(np.max(np.abs(x[0, 0:2] - constants["dp0"])), np.max(np.abs(x[0, 2:5])))),
            "speed": float(np.max(np.linalg.norm(x[:, 2:4], axis=1)) - uav.v_max),
            "acceleration": float(np.max(np.linalg.norm(Z.U, axis=1)) - uav.a_max),
            "rendezvous": float(x[N, 0:4] @ P_c @ x[N, 0:4] - eps),
            "energy_cap": float(x[N, 4] - cap),
            "energy_nonneg": float(np.max(-x[:, 4])),
        }

    return Spec("UAV recovery (28), case study, from the border of R_K", pb, SORTIE_SETTINGS, _uav_f(uav),
                lambda V: (V.tf + 0.1 * V.X[N, 4]) / scale, lambda Z: (Z.tf + 0.1 * Z.X[N, 4]) / scale,
                cons_ca=cons, viol_np=viol, constants=constants)


def launch_spec() -> Spec:
    """The case-study launch from a UGV at 10 m/s (benchmarks/uav_sorties.py), with the planner's guess."""
    import casadi as ca

    from problems.monitoring import launch as lm
    from problems.monitoring.uav import case_study_uav

    uav = case_study_uav()
    horizon, samples, N = 4000.0, 200, 20
    planner = lm.LaunchPlanner(uav, horizon, samples, N)
    pb = planner.problem
    t = np.linspace(0.0, horizon, samples)
    track = (t, np.column_stack([10.0 * t, np.zeros(samples)]),
             np.column_stack([np.full(samples, 10.0), np.zeros(samples)]))
    p_m = np.array([5000.0, 800.0])
    t_lo, t_hi = 100.0, 1500.0
    budget = uav.energy_max - uav.gamma_max - uav.monitor_reserve  # gamma = gamma_max, as the case study
    constants = {"track_t": track[0], "track_p": track[1], "track_v": track[2], "p_m": p_m,
                 "t_lo": np.array(t_lo), "t_hi": np.array(t_hi), "energy_budget": np.array(budget)}
    s_lo, s_hi = pb.s_bounds
    f = lm.launch_flight(uav, N, constants, 1.0, 0.0, (N * s_lo, N * s_hi), (t_lo, t_hi), planner.flights)
    guess = lm.as_guess(f)
    Lr = uav.v_max / uav.alpha
    cost_scale = uav.T_rec

    def hermite_ca(tq):  # the cubic Hermite of problems.monitoring.launch.hermite, segment by segment
        tt, P, Vv = track
        pos, vel = ca.MX.zeros(2), ca.MX.zeros(2)
        for k in range(len(tt) - 1):
            h = tt[k + 1] - tt[k]
            s = (tq - tt[k]) / h
            inside = ca.logic_and(tq >= tt[k], tq < tt[k + 1]) if 0 < k < len(tt) - 2 else (
                tq < tt[1] if k == 0 else tq >= tt[k])
            h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
            d00, d10, d01, d11 = (6 * s**2 - 6 * s) / h, 3 * s**2 - 4 * s + 1, (-6 * s**2 + 6 * s) / h, 3 * s**2 - 2 * s
            pk = h00 * P[k] + h10 * h * Vv[k] + h01 * P[k + 1] + h11 * h * Vv[k + 1]
            vk = d00 * P[k] + d10 * Vv[k] + d01 * P[k + 1] + d11 * Vv[k + 1]
            pos = ca.if_else(inside, pk, pos)
            vel = ca.if_else(inside, vk, vel)
        return pos, vel

    def cons(V):
        X, U = V.X, V.U
        pg, vg = hermite_ca(V.p[0])
        out = [(X[0, 4], 0.0, 0.0), (X[N, 0:4].T, 0.0, 0.0),
               ((X[0, 0:2].T - (pg - p_m)) / Lr, 0.0, 0.0), ((X[0, 2:4].T - vg) / uav.v_max, 0.0, 0.0),
               (ca.sum2(X[:, 2:4] ** 2) - uav.v_max**2, -np.inf, 0.0), (ca.sum2(U**2) - uav.a_max**2, -np.inf, 0.0),
               (X[:, 4], 0.0, np.inf), (X[N, 4] - budget, -np.inf, 0.0),
               (V.p[0] - t_lo, 0.0, np.inf), (V.p[0] + V.tf - t_hi, -np.inf, 0.0)]
        for k in range(N):  # the Bezier control points of the velocity on both halves of every interval
            v0, u0, u1, s = X[k, 2:4].T, U[k, :].T, U[k + 1, :].T, V.s[k]
            v_half = v0 + s * (3 * u0 + u1) / 8
            for q in (v0 + s * u0 / 4, v_half, v_half + s * (u0 + u1) / 8):
                out.append((ca.sumsqr(q) / uav.v_max**2 - 1.0, -np.inf, 0.0))
        return out

    def viol(Z):
        from problems.monitoring.recovery import UavTrajectory
        traj = UavTrajectory(t=Z.p[0] + np.concatenate([[0.0], np.cumsum(Z.s)]), X=Z.X[:, :4] + np.r_[p_m, 0, 0],
                             U=Z.U, E=Z.X[:, 4])
        v = lm.launch_violations(uav, traj, track, p_m, t_lo, t_hi, budget)
        return {k: float(x) for k, x in v.as_dict().items()}

    return Spec("UAV launch (29), case study, UGV at 10 m/s", pb, lm.LAUNCH_SETTINGS, _uav_f(uav),
                lambda V: (V.p[0] + V.tf) / cost_scale, lambda Z: (float(Z.p[0]) + Z.tf) / cost_scale,
                cons_ca=cons, viol_np=viol, constants=constants, guess=guess)


@dataclass(frozen=True)
class UgvTranscription:
    """How :func:`ugv_spec` writes problem (26) for IPOPT.

    ``between_nodes`` points inside every interval carry the obstacle
    keep-outs and the speed bound's middle Bernstein coefficient (none of
    them at 0: the paper's node-wise (24)-(25)); ``rendezvous_points`` points
    inside every window interval carry the rendezvous sets (20), shrunk by
    ``rendezvous_margin`` (relative). ``margins``: metres added to each
    obstacle's semi-axes (``None``: the plugin's chord-sagitta margin,
    ``ugv.obstacle_margin``, on every obstacle). ``cap_free_intervals``: the
    plugin's cap ``s_cap`` on the intervals outside windows."""

    between_nodes: int
    rendezvous_points: int
    rendezvous_margin: float
    margins: tuple[float, ...] | None
    cap_free_intervals: bool

    @classmethod
    def plugin(cls, between_nodes: int | None = None) -> UgvTranscription:
        """Exactly what ``problems.monitoring.ugv.ugv_problem(between_nodes=...)`` gives PTR."""
        from problems.monitoring import ugv as ugv_mod

        M = ugv_mod.BETWEEN_NODES if between_nodes is None else between_nodes
        return cls(M, ugv_mod.rendezvous_constraint_points(M), ugv_mod.RENDEZVOUS_MARGIN if M else 0.0,
                   None if M else (), bool(M))


def ugv_spec(scenario=None, transcription: UgvTranscription | None = None, guess=None) -> Spec:
    """Problem (26) of ``scenario`` (default: the reference one) as
    ``transcription`` says (default: the plugin's, with its between-node
    constraints: the obstacle keep-outs at ``BETWEEN_NODES`` points of every
    interval and, inside the windows, the rendezvous sets at
    ``rendezvous_constraint_points(BETWEEN_NODES)`` points (on the flow
    integrated from the interval's first node, with the RK4 steps of
    ``ptr.integrate.foh_flow_points``), the speed bound on whole intervals
    (its Bernstein coefficient) and every convex constraint of
    ``problems.monitoring.ugv.ugv_problem``, whose derived numbers are
    recomputed here the same way). The windows are the plugin's
    (``ugv.window_layout``: the scenario's, or placed by it), the initial
    guess the plugin's unless ``guess`` is given."""
    import casadi as ca
    import jax
    import jax.numpy as jnp

    from problems.monitoring import ugv as ugv_mod
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.scenario import load_scenario
    from problems.monitoring.uav import CASE_STUDY
    from ptr.integrate import foh_flow_points

    sc = scenario if scenario is not None else load_scenario(CASE_STUDY)
    tr = transcription or UgvTranscription.plugin()
    law = recovery_law(sc.uav)
    layout = ugv_mod.window_layout(sc, law)
    M, MR = tr.between_nodes, tr.rendezvous_points
    # The final heading as a boundary value (the guess's whole turns): this NLP takes the plugin's
    # boundary values, not its non-convex constraints, so "modulo" would leave the heading free.
    pb = ugv_mod.ugv_problem(sc, law, layout, between_nodes=M, final_heading="turns")
    N, L_wb, v_max = sc.N, sc.ugv_wheelbase, sc.ugv_v_max
    guess = guess if guess is not None else pb.guess({})
    plugin_guess = ugv_mod.ugv_guess(sc, layout)
    T_ref = float(np.sum(plugin_guess.s))
    gamma_max = sc.uav.gamma_max
    node_rows, target_rows, target_pos = ugv_mod.rendezvous_rows(sc, layout.windows)
    Pc, Pe_n = law.P_c[:2, :2], law.P_e[:2, :2] / gamma_max
    in_window = np.zeros(N, bool)
    for k1, k2 in layout.windows:
        in_window[k1:k2] = True
    free = np.flatnonzero(~in_window)
    s_cap = max(2.0 * T_ref / N, 1.1 * float(np.max(plugin_guess.s[free])))
    if tr.margins is None:
        margins = [ugv_mod.obstacle_margin(sc, M, s_cap)] * len(sc.obstacles)
    else:
        margins = list(tr.margins) + [0.0] * (len(sc.obstacles) - len(tr.margins))
    shrink = 1.0 - tr.rendezvous_margin
    substeps = ugv_mod.UGV_SETTINGS.rk4_substeps
    obstacles = [(math.cos(ob.angle), math.sin(ob.angle), *(ob.semi_axes + m), *ob.center)
                 for ob, m in zip(sc.obstacles, margins, strict=True)]

    def f(x, u, p):
        return ca.vertcat(x[3] * ca.cos(x[2]), x[3] * ca.sin(x[2]), x[3] * ca.tan(u[1]) / L_wb, u[0])

    def keep_out(px, py, ob):
        cth, sth, a, b, cx, cy = ob
        dx, dy = px - cx, py - cy
        return 1.0 - (((cth * dx + sth * dy) / a) ** 2 + ((-sth * dx + cth * dy) / b) ** 2)

    # the states at the M points of every interval, as foh_flow_points
    xs, u0s, u1s, ss = ca.SX.sym("x", 4), ca.SX.sym("u0", pb.nu), ca.SX.sym("u1", pb.nu), ca.SX.sym("s")

    def flow_points(m_points: int, intervals: int):
        per = max(2, -(-substeps // (m_points + 1)))
        h = 1.0 / ((m_points + 1) * per)
        x, pts, i = xs, [], 0
        for _ in range(m_points):
            for _ in range(per):
                tau = i * h
                rhs = lambda t, y: ss * f(y, u0s + t * (u1s - u0s), None)  # noqa: E731
                k1 = rhs(tau, x)
                k2 = rhs(tau + 0.5 * h, x + 0.5 * h * k1)
                k3 = rhs(tau + 0.5 * h, x + 0.5 * h * k2)
                k4 = rhs(tau + h, x + h * k3)
                x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
                i += 1
            pts.append(x)
        return ca.Function("points", [xs, u0s, u1s, ss], [ca.horzcat(*pts)]).map(intervals)

    # the obstacles at M points of every interval, the rendezvous sets at MR points of the window intervals
    window_k = [k for k1, k2 in layout.windows for k in range(k1, k2)]
    points = flow_points(M, N) if M and obstacles else None
    points_r = flow_points(MR, len(window_k)) if MR else None

    def cons(V):
        X, U, s, p = V.X, V.U, V.s, V.p
        out = []
        for r, (k, j) in enumerate(zip(node_rows.tolist(), target_rows.tolist(), strict=True)):
            d = X[k, 0:2].T - target_pos[r]
            out.append((ca.mtimes([d.T, Pc, d]) - 1.0, -np.inf, 0.0))
            out.append((ca.mtimes([d.T, Pe_n, d]) - p[j], -np.inf, 0.0))
        for k1, k2 in layout.windows:
            out.append((ca.sum1(s[k1:k2]) - sc.T_min, 0.0, np.inf))
        if tr.cap_free_intervals:
            out.append((s[[int(k) for k in free]] - s_cap, -np.inf, 0.0))
        for ob in obstacles:
            out.append((keep_out(X[:, 0], X[:, 1], ob), -np.inf, 0.0))
        if points is not None:
            P = points(X[:-1, :].T, U[:-1, :].T, U[1:, :].T, s.T)  # [4, N * M], interval-major
            for ob in obstacles:
                out.append((keep_out(P[0, :], P[1, :], ob), -np.inf, 0.0))
        if M:
            out.append(((X[:-1, 3] + 0.5 * s * U[:-1, 0] - v_max) / v_max, -np.inf, 0.0))
            out.append(((-X[:-1, 3] - 0.5 * s * U[:-1, 0]) / v_max, -np.inf, 0.0))
        if MR:
            wk = window_k
            PR = points_r(X[wk, :].T, U[wk, :].T, U[[k + 1 for k in wk], :].T, s[wk].T)  # [4, len(wk) * MR]
            for c, (k1, k2) in zip(sc.clusters, layout.windows, strict=True):
                for k in range(k1, k2):
                    for m in range(MR):
                        y = PR[0:2, wk.index(k) * MR + m]
                        for q, j in zip(c.targets, c.target_ids, strict=True):
                            d = y - q
                            out.append((ca.mtimes([d.T, Pc, d]) - shrink, -np.inf, 0.0))
                            out.append((ca.mtimes([d.T, Pe_n, d]) - shrink * p[j], -np.inf, 0.0))
        return out

    def numpy_points(m_points: int):
        return jax.jit(jax.vmap(lambda x, u0, u1, s_: foh_flow_points(
            pb.dynamics, x, u0, u1, s_, jnp.zeros(0), {}, substeps, m_points)))

    pts_np = numpy_points(M) if M else None
    pts_r_np = numpy_points(MR) if MR else None

    def viol(Z):
        X, U, s, p = Z.X, Z.U, Z.s, Z.p
        D = X[node_rows, 0:2] - target_pos
        out = {"rendezvous_c": float(np.max(np.einsum("ri,ij,rj->r", D, Pc, D) - 1.0)),
               "rendezvous_e": float(np.max(np.einsum("ri,ij,rj->r", D, Pe_n, D) - p[target_rows])),
               "window_T_min": float(max(sc.T_min - np.sum(s[k1:k2]) for k1, k2 in layout.windows))}
        if tr.cap_free_intervals:
            out["s_cap"] = float(np.max(s[free] - s_cap))
        ko = [keep_out(X[:, 0], X[:, 1], ob) for ob in obstacles]
        if M:
            P = np.asarray(pts_np(X[:-1], U[:-1], U[1:], s))  # [N, M, 4]
            ko += [keep_out(P[..., 0], P[..., 1], ob) for ob in obstacles]
            mid = X[:-1, 3] + 0.5 * s * U[:-1, 0]  # the middle Bernstein coefficient of the speed
            out["speed_between"] = float(max(np.max(mid - v_max), np.max(-mid)))
        out["obstacles"] = float(max(np.max(v) for v in ko)) if ko else 0.0
        if MR:
            worst = -np.inf
            P = np.asarray(pts_r_np(X[:-1], U[:-1], U[1:], s))  # [N, MR, 4]
            for c, (k1, k2) in zip(sc.clusters, layout.windows, strict=True):
                q = np.asarray(c.targets)
                ids = np.asarray(c.target_ids)
                for k in range(k1, k2):
                    d = P[k][:, None, 0:2] - q[None]
                    worst = max(worst, float(np.max(np.einsum("mji,ik,mjk->mj", d, Pc, d) - shrink)),
                                float(np.max(np.einsum("mji,ik,mjk->mj", d, Pe_n, d) - shrink * p[ids][None])))
            out["rendezvous_between"] = worst
        return out

    def cost_ca(V):  # the inputs (a, delta): not the plugin's turn bound (keep_out.TURN_BOUND), unused here
        return (sc.w_time * V.tf + sc.w_input * ca.sumsqr(V.U[:, :2]) + sc.w_gamma * ca.sum1(V.p)) / T_ref

    def cost_np(Z):
        return float((sc.w_time * Z.tf + sc.w_input * np.sum(Z.U[:, :2] ** 2) + sc.w_gamma * np.sum(Z.p)) / T_ref)

    where = "reference scenario" if scenario is None else sc.name
    how = (f"{M} points between nodes ({MR} in the windows)" if M else "node-wise")
    return Spec(f"UGV (26), {where}, {how}", pb, ugv_mod.UGV_SETTINGS, f, cost_ca, cost_np,
                cons_ca=cons, viol_np=viol, guess=guess, info={"scenario": sc, "layout": layout, "law": law})


# -- the generic transcription ------------------------------------------------------------------------------------

class _V:
    pass


#: IPOPT's options for every solve here (``transcribe``'s ``ipopt_options`` add to them).
IPOPT_OPTIONS = {"print_level": 0, "max_iter": 3000, "sb": "yes"}


def transcribe(spec: Spec, substeps: int, ipopt_options: dict | None = None):
    """The CasADi Opti NLP of ``spec``'s problem; returns (opti, variables, guess)."""
    import casadi as ca

    import ptr

    pb = spec.problem
    N, nx, nu, n_p = pb.N, pb.nx, pb.nu, pb.n_params
    c = pb.constant_values(spec.constants)
    guess = spec.guess if spec.guess is not None else pb.guess(c)
    opti = ca.Opti()
    X = opti.variable(N + 1, nx)
    U = opti.variable(N + 1, nu)
    p = opti.variable(n_p) if n_p else ca.MX.zeros(0)
    mode = pb.time_mode
    if mode is ptr.TimeMode.FIXED:
        s = ca.MX.ones(N) * (pb.final_time / N)
        s_var = None
    elif mode is ptr.TimeMode.FREE_SHARED:
        s_var = opti.variable()
        s = ca.repmat(s_var, N, 1)
    else:
        s_var = opti.variable(N)
        s = s_var

    # RK4 in normalized time, exactly as ptr/integrate.py foh_flow
    xs, u0s, u1s, ss = ca.SX.sym("x", nx), ca.SX.sym("u0", nu), ca.SX.sym("u1", nu), ca.SX.sym("s")
    ps = ca.SX.sym("p", n_p)
    h = 1.0 / substeps

    def rhs(tau, x):
        return ss * spec.f_ca(x, u0s + tau * (u1s - u0s), ps)

    x = xs
    for i in range(substeps):
        tau = i * h
        k1 = rhs(tau, x)
        k2 = rhs(tau + 0.5 * h, x + 0.5 * h * k1)
        k3 = rhs(tau + 0.5 * h, x + 0.5 * h * k2)
        k4 = rhs(tau + h, x + h * k3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    flow = ca.Function("flow", [xs, u0s, u1s, ss, ps], [x]).map(N)
    P = ca.repmat(p, 1, N) if n_p else ca.MX.zeros(0, N)
    opti.subject_to(flow(X[:-1, :].T, U[:-1, :].T, U[1:, :].T, s.T, P) == X[1:, :].T)

    def bounds(var, b, n):
        if b is None:
            return
        lo = np.broadcast_to(np.asarray(b[0], float), var.shape)
        hi = np.broadcast_to(np.asarray(b[1], float), var.shape)
        for i in range(var.shape[0]):
            for j in range(var.shape[1]):
                if np.isfinite(lo[i, j]) and lo[i, j] == hi[i, j]:
                    opti.subject_to(var[i, j] == lo[i, j])
                else:
                    if np.isfinite(lo[i, j]):
                        opti.subject_to(var[i, j] >= lo[i, j])
                    if np.isfinite(hi[i, j]):
                        opti.subject_to(var[i, j] <= hi[i, j])

    bounds(X, pb.x_bounds, nx)
    bounds(U, pb.u_bounds, nu)
    if n_p:
        bounds(p.T, pb.p_bounds, n_p)
    for node, state in ((0, pb.initial_state), (N, pb.final_state)):
        if state is not None:
            for i in np.flatnonzero(np.isfinite(state)):
                opti.subject_to(X[node, int(i)] == float(state[i]))
    if s_var is not None:
        lo, hi = pb.s_bounds
        opti.subject_to(opti.bounded(lo, s_var, hi))
    V = _V()
    V.X, V.U, V.s, V.p, V.tf = X, U, s, p, ca.sum1(s)
    for expr, lo, hi in spec.cons_ca(V):
        if lo == hi:
            opti.subject_to(ca.vec(expr) == lo)
        elif np.isfinite(lo) and np.isfinite(hi):
            opti.subject_to(opti.bounded(lo, ca.vec(expr), hi))
        elif np.isfinite(lo):
            opti.subject_to(ca.vec(expr) >= lo)
        else:
            opti.subject_to(ca.vec(expr) <= hi)
    opti.minimize(spec.cost_ca(V))
    opti.set_initial(X, guess.X)
    opti.set_initial(U, guess.U)
    if n_p:
        opti.set_initial(p, guess.p)
    if s_var is not None:
        opti.set_initial(s_var, guess.s if mode is ptr.TimeMode.FREE_PER_INTERVAL else float(np.mean(guess.s)))
    opti.solver("ipopt", {"print_time": False}, {**IPOPT_OPTIONS, **(ipopt_options or {})})
    return opti, (X, U, s, p), guess


# -- independent checks -------------------------------------------------------------------------------------------

def check(spec: Spec, sol: Z, substeps: int) -> dict:
    """Cost, largest constraint violation of the transcription (problem units),
    RK4 defect and the true (scipy) defect, all recomputed from the nodes."""
    import jax
    import jax.numpy as jnp

    import ptr
    from benchmarks.peer_problems import state_scale, true_defect
    from ptr.integrate import foh_flow

    pb = spec.problem
    c = {k: jnp.asarray(v) for k, v in pb.constant_values(spec.constants).items()}
    viol = dict(spec.viol_np(sol))

    def bound_viol(A, b):
        if b is None:
            return 0.0
        lo = np.broadcast_to(np.asarray(b[0], float), A.shape)
        hi = np.broadcast_to(np.asarray(b[1], float), A.shape)
        below = np.max(np.where(np.isfinite(lo), lo - A, -np.inf))
        above = np.max(np.where(np.isfinite(hi), A - hi, -np.inf))
        return float(max(below, above, 0.0))

    viol["x_bounds"] = bound_viol(sol.X, pb.x_bounds)
    viol["u_bounds"] = bound_viol(sol.U, pb.u_bounds)
    if pb.n_params:
        viol["p_bounds"] = bound_viol(sol.p[None], pb.p_bounds)
    bv = 0.0
    for node, state in ((0, pb.initial_state), (pb.N, pb.final_state)):
        if state is not None:
            m = np.isfinite(state)
            bv = max(bv, float(np.max(np.abs(sol.X[node, m] - np.asarray(state)[m]), initial=0.0)))
    viol["boundary"] = bv
    if pb.time_mode is not ptr.TimeMode.FIXED:
        lo, hi = pb.s_bounds
        viol["s_bounds"] = float(max(np.max(lo - sol.s), np.max(sol.s - hi), 0.0))
    p = jnp.asarray(sol.p)
    f = jax.jit(jax.vmap(lambda x, u0, u1, s: foh_flow(pb.dynamics, x, u0, u1, s, p, c, substeps)))
    x_next = np.asarray(f(sol.X[:-1], sol.U[:-1], sol.U[1:], sol.s))
    rk4 = float(np.max(np.abs(x_next - sol.X[1:]) / state_scale(sol.X)))
    fj = jax.jit(lambda x, u: pb.dynamics(x, u, p, c))
    t = np.concatenate([[0.0], np.cumsum(sol.s)])
    true = true_defect(lambda x, u: np.asarray(fj(x, u)), t, sol.X, sol.U)
    worst = max((v for v in viol.values()), default=0.0)
    return {"cost": float(spec.cost_np(sol)), "max_violation": max(worst, 0.0),
            "violations": viol, "rk4_defect": rk4, "true_defect": true["multiple_shooting"]}


# -- runs -------------------------------------------------------------------------------------------------------------

#: IPOPT's options for a start from a solution of a problem of the same shape (with its multipliers).
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-9,
                      "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9}


def solve_ipopt(spec: Spec, ipopt_options: dict | None = None, lam_g: np.ndarray | None = None) -> tuple[Z, dict]:
    """Transcribe ``spec`` and solve it with IPOPT from its guess: the answer
    (the last iterate when IPOPT fails) and IPOPT's status, success,
    iterations, build / solve seconds and constraint multipliers
    (``lam_g``). ``lam_g``: multipliers to start from (an earlier answer's of
    an NLP with the same constraints; with :data:`WARM_START_OPTIONS`)."""
    substeps = spec.settings.rk4_substeps
    t0 = time.perf_counter()
    opti, (X, U, s, p), _ = transcribe(spec, substeps, ipopt_options)
    if lam_g is not None:
        opti.set_initial(opti.lam_g, lam_g)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        sol = opti.solve()
        ok = True
    except RuntimeError:
        sol = opti.debug
        ok = False
    wall = time.perf_counter() - t0
    stats = opti.stats()
    val = sol.value
    pb = spec.problem
    Zs = Z(np.reshape(val(X), (pb.N + 1, pb.nx)), np.reshape(val(U), (pb.N + 1, pb.nu)),
           np.reshape(val(s), (pb.N,)), np.reshape(val(p), (pb.n_params,)) if pb.n_params else np.zeros(0))
    return Zs, {"status": stats.get("return_status"), "success": ok and bool(stats.get("success")),
                "iterations": int(stats.get("iter_count", -1)), "build_s": t_build, "solve_s": wall,
                "ipopt_s": float(stats.get("t_wall_total", float("nan"))),
                "lam_g": np.asarray(sol.value(opti.lam_g), float).ravel()}


def run_ipopt(spec: Spec) -> dict:
    Zs, info = solve_ipopt(spec)
    info.pop("lam_g")
    return {**info, **check(spec, Zs, spec.settings.rk4_substeps)}


def run_ptr(spec: Spec, repeats: int) -> dict:
    import ptr

    c = spec.problem.constant_values(spec.constants)
    guess = spec.guess if spec.guess is not None else spec.problem.guess(c)
    t0 = time.perf_counter()
    solver = ptr.Solver(spec.problem, dataclasses.replace(spec.settings, verbose=False))
    t_build = time.perf_counter() - t0
    first = solver.solve(constants=spec.constants or None, guess=guess)
    warm = [solver.solve(constants=spec.constants or None, guess=guess) for _ in range(repeats)]
    times = [r.timings["total"] for r in warm]
    r = warm[sorted(range(repeats), key=lambda i: times[i])[repeats // 2]]
    return {"status": r.status.label, "success": r.converged, "iterations": r.iterations,
            "build_s": t_build, "first_solve_s": first.timings["total"], "solve_s": statistics.median(times),
            **check(spec, Z(r.X, r.U, r.s, r.p), spec.settings.rk4_substeps)}


def all_specs() -> dict[str, Callable[[], Spec]]:
    specs = dict(toy_specs())
    specs["uav_recovery"] = recovery_spec
    specs["uav_launch"] = launch_spec
    specs["ugv"] = ugv_spec
    return specs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default=None, help="comma-separated (default: all)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/ipopt_peer.json")
    args = parser.parse_args()
    if importlib.util.find_spec("casadi") is None:
        print("casadi is not installed (pip install casadi): nothing to compare")
        return
    specs = all_specs()
    names = args.cases.split(",") if args.cases else list(specs)
    rows = []
    for name in names:
        spec = specs[name]()
        row = {"case": name, "label": spec.label, "optimum": spec.optimum,
               "ptr": run_ptr(spec, args.repeats), "ipopt": run_ipopt(spec)}
        rows.append(row)
        print(f"done {name}", flush=True)
    header = (f"{'case':56s} {'tool':5s} {'status':>18s} {'cost':>12s} {'viol':>8s} {'rk4 def':>8s} "
              f"{'true def':>8s} {'iters':>5s} {'solve ms':>9s}")
    print(header)
    print("-" * len(header))
    for row in rows:
        label = row["label"] + (f" (J* {row['optimum']:.6g})" if row["optimum"] else "")
        for tool in ("ptr", "ipopt"):
            r = row[tool]
            print(f"{label if tool == 'ptr' else '':56s} {tool:5s} {str(r['status'])[:18]:>18s} {r['cost']:12.6f} "
                  f"{r['max_violation']:8.1e} {r['rk4_defect']:8.1e} {r['true_defect']:8.1e} {r['iterations']:5d} "
                  f"{1e3 * r['solve_s']:9.1f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, json.dumps({"machine_cores": os.cpu_count(), "cases": rows}, indent=1, default=str))
    cats = [r["case"] for r in rows]
    tools = (("PTR", "ptr"), ("CasADi + IPOPT", "ipopt"))
    rel = {t: [r[k]["cost"] / min(r["ptr"]["cost"], r["ipopt"]["cost"]) - 1.0 if r[k]["cost"] else None
               for r in rows] for t, k in tools}
    bar_chart(args.out.with_suffix(".png"), "PTR vs CasADi + IPOPT on the same transcription (same run)", cats,
              [("warm solve [s]", {t: [r[k]["solve_s"] for r in rows] for t, k in tools}, True),
               ("iterations", {t: [r[k]["iterations"] for r in rows] for t, k in tools}, True),
               ("cost above the better of the two", rel, False),
               ("true defect (re-integrated)", {t: [r[k]["true_defect"] for r in rows] for t, k in tools}, True)])
    print(f"wrote {args.out} and {args.out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
