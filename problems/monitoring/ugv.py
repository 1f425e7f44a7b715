"""The UGV problem (26): kinematic bicycle, obstacles, rendezvous windows.

    x_g = (p_x, p_y, theta, v),  u_g = (a, delta)
    p_x' = v cos(theta), p_y' = v sin(theta), theta' = v tan(delta) / L, v' = a   (18)
    0 <= v <= v_max, |a| <= a_max, |delta| <= delta_max                          (19)
    outside every obstacle ellipse (6): linearized every PTR iteration
    per cluster, window nodes k1..k2:  sum s_k >= T_min and, for every target j
    of the cluster and every window node k,
        (p_k - p_m^j)^T P_c,pp (p_k - p_m^j) <= 1,
        (p_k - p_m^j)^T P_e,pp (p_k - p_m^j) <= gamma_e^(j) <= gamma_max     (25)
    cost (26a): w_t sum s_k + w_u sum u_k^T u_k + w_gamma sum gamma_e^(j) / gamma_max
    (the static parameters ``p`` of the problem are gamma_e / gamma_max)

The rendezvous constraints are convex in (p_k, gamma) and are passed to the
subproblem as such at the window nodes (vectorized over all window nodes and
targets). The cost is divided by the guess's duration so that it is O(1);
that does not move the optimum.

Between the nodes (DESIGN.md: intervals are minutes long against the UGV's
seconds-long dynamics), by default:

* the speed bound holds on the whole interval exactly: under FOH acceleration
  the speed is a quadratic in time whose middle Bernstein coefficient
  ``v_k + s_k a_k / 2`` is bounded to ``[0, v_max]`` (a per-interval
  constraint, linearized in ``(v_k, a_k, s_k)``);
* the obstacle keep-outs hold at ``BETWEEN_NODES`` points inside every
  interval on the integrated state, against ellipses inflated by the largest
  chord sagitta between those points (:func:`obstacle_margin`); intervals
  outside windows are capped in length so that the margin is bounded;
* during each window, every target's rendezvous set (20) holds at the same
  points (``gamma_e`` is the problem's static parameter vector, so these
  constraints can use it).

``between_nodes=0`` gives the paper's node-wise (24)-(25) for comparison; its
plans leave the speed bound, the obstacles and the rendezvous sets between
the nodes.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr
from problems.monitoring.reachable import RecoveryLaw
from problems.monitoring.scenario import Scenario

#: PTR settings for the UGV plan: 40 RK4 substeps per (minutes-long) interval
#: keep the turning dynamics accurate to millimetres; a predicted decrease of
#: 1e-5 of the cost (about 0.07 s of T_f) ends the long, nearly flat valley
#: where the braking and acceleration intervals are still shortening.
UGV_SETTINGS = ptr.Settings(verbose=False, rk4_substeps=40, tol_optimality=1e-5)


@dataclass(frozen=True)
class WindowLayout:
    """Window nodes ``(k1, k2)`` per cluster, and the rendezvous point the
    guess uses for each (the most central point of the cluster's R_K sets)."""

    windows: tuple[tuple[int, int], ...]
    rendezvous: np.ndarray


def rendezvous_points(scenario: Scenario, law: RecoveryLaw) -> np.ndarray:
    """Per cluster, the point inside all its targets' R_K(p_m, gamma_max) sets
    that is deepest inside them (see ``RecoveryLaw.common_rendezvous_point``)."""
    return np.array([law.common_rendezvous_point(c.targets, scenario.uav.gamma_max)[0] for c in scenario.clusters])


def _polyline(scenario: Scenario, points: np.ndarray) -> np.ndarray:
    """Push every waypoint out of the obstacles, and add a detour point where a
    straight leg crosses one (one pass per obstacle; enough for convex ellipses
    that do not overlap)."""
    def outside(p: np.ndarray, margin: float = 1.15) -> np.ndarray:
        for ob in scenario.obstacles:
            lvl = ob.level(p)
            if lvl < margin**2:
                p = ob.center + (p - ob.center) * margin / math.sqrt(max(lvl, 1e-12))
        return p

    path = [points[0]]
    for a, b in itertools.pairwise(points):
        for ob in scenario.obstacles:
            s = np.linspace(0.0, 1.0, 200)[:, None]
            seg = a + s * (b - a)
            lvl = ob.level(seg)
            if lvl.min() < 1.0:
                mid = seg[int(np.argmin(lvl))]
                # Go round on the side of the segment's closest point.
                d = mid - ob.center
                if np.linalg.norm(d) < 1e-6:
                    d = np.array([-(b - a)[1], (b - a)[0]])
                detour = ob.center + d / np.linalg.norm(d) * 1.3 * float(np.max(ob.semi_axes))
                path.append(outside(detour))
        path.append(b)
    return np.array(path)


def window_layout(scenario: Scenario, law: RecoveryLaw) -> WindowLayout:
    """Windows from the scenario, or spread along the guess path by arc length."""
    rv = rendezvous_points(scenario, law)
    if scenario.clusters[0].window is not None:
        return WindowLayout(tuple(c.window for c in scenario.clusters), rv)
    N, W = scenario.N, scenario.window_nodes
    pts = np.vstack([scenario.ugv_start[:2], rv, scenario.ugv_final[:2]])
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    frac = cum[1:-1] / cum[-1]
    windows, last = [], -1
    for i, f in enumerate(frac):
        k1 = round(f * N - (W - 1) / 2)
        k1 = max(k1, last + 1, 1)
        k1 = min(k1, N - 1 - (W - 1) - (len(frac) - 1 - i) * W)
        windows.append((k1, k1 + W - 1))
        last = k1 + W - 1
    return WindowLayout(tuple(windows), rv)


def ugv_guess(scenario: Scenario, layout: WindowLayout, cruise: float = 0.9) -> ptr.Guess:
    """A guess from the scenario alone: a polyline start -> each cluster's
    rendezvous point -> final, around the obstacles; window nodes parked on the
    rendezvous point for T_min; elsewhere nodes spread by arc length at
    ``cruise * v_max``."""
    N = scenario.N
    v_c = cruise * scenario.ugv_v_max
    X = np.zeros((N + 1, 4))
    s = np.zeros(N)
    anchors = [(0, scenario.ugv_start[:2])]
    for (k1, k2), p in zip(layout.windows, layout.rendezvous, strict=True):
        anchors += [(k1, p), (k2, p)]
    anchors.append((N, scenario.ugv_final[:2]))
    for (ka, pa), (kb, pb) in itertools.pairwise(anchors):
        if kb == ka:
            continue
        leg = _polyline(scenario, np.array([pa, pb]))
        seg_len = np.linalg.norm(np.diff(leg, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        total = cum[-1]
        for k in range(ka, kb + 1):
            f = (k - ka) / (kb - ka)
            d = f * total
            i = min(int(np.searchsorted(cum, d, side="right")) - 1, len(seg_len) - 1)
            t = (d - cum[i]) / seg_len[i] if seg_len[i] > 0 else 0.0
            X[k, :2] = leg[i] + t * (leg[i + 1] - leg[i])
        if total < 1e-6:  # a window: parked
            s[ka:kb] = scenario.T_min / (kb - ka) * 1.05
        else:
            s[ka:kb] = total / (kb - ka) / v_c
    # Heading along the path; parked (window) nodes keep the heading they arrived with.
    heading = np.empty(N + 1)
    current = float(scenario.ugv_start[2])
    for k in range(N + 1):
        d = X[min(k + 1, N), :2] - X[max(k - 1, 0), :2]
        if np.linalg.norm(d) > 1e-6:
            current = math.atan2(d[1], d[0])
        heading[k] = current
    X[:, 2] = np.unwrap(heading)
    X[0, 2], X[-1, 2] = scenario.ugv_start[2], scenario.ugv_final[2]
    moving = np.concatenate([[0.0], np.linalg.norm(np.diff(X[:, :2], axis=0), axis=1) / s])
    X[:, 3] = np.clip(moving, 0.0, scenario.ugv_v_max)
    X[0, 3], X[-1, 3] = scenario.ugv_start[3], scenario.ugv_final[3]
    return ptr.Guess(X=X, U=np.zeros((N + 1, 2)), s=s, p=np.zeros(0))


#: Points inside every interval where the continuous-time constraints are
#: imposed (speed bound, obstacle keep-outs, rendezvous sets during windows).
BETWEEN_NODES = 7

#: Relative margin of the rendezvous sets at the points between the window
#: nodes: the path between two points may bulge past them (seen: up to 8.4e-3
#: in a sweep of generated scenarios with a 5e-3 margin), against the plan
#: checker's 1e-3 slack. 2e-2 of the level is 1 % of the distance to the target.
RENDEZVOUS_MARGIN = 2e-2


def rendezvous_constraint_points(between_nodes: int) -> int:
    """Points inside every window interval where the rendezvous sets (20) are
    imposed: twice as dense as the keep-outs (``2 M + 1``, so that the
    keep-outs' points are among them). Window intervals are not capped in
    length, and a UGV leaving a set of radius ``r`` across the last interval
    of its window at speed ``v`` bulges past the level between two points by
    about ``(v dt)^2 / (4 r^2)`` (seen: 2.2e-2 with 7 points, generated seed 105);
    halving ``dt`` quarters it, under :data:`RENDEZVOUS_MARGIN`."""
    return 2 * between_nodes + 1 if between_nodes else 0


def rendezvous_rows(
    scenario: Scenario, windows: tuple[tuple[int, int], ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows of the window-node rendezvous constraints (25), one per
    (window node, target) pair: node indices, target indices, target positions ``[R, 2]``."""
    node_rows, target_rows, target_pos = [], [], []
    for c, (k1, k2) in zip(scenario.clusters, windows, strict=True):
        for j, q in zip(c.target_ids, c.targets, strict=True):
            for k in range(k1, k2 + 1):
                node_rows.append(k)
                target_rows.append(j)
                target_pos.append(q)
    return np.array(node_rows, int), np.array(target_rows, int), np.array(target_pos, float).reshape(-1, 2)


def obstacle_margin(scenario: Scenario, between_nodes: int, dt: float) -> float:
    """Inflation [m] of every obstacle so that the path between two constraint
    points cannot cut into the true ellipse: a chord of length ``d`` between
    points outside a convex set of smallest radius of curvature ``rho`` enters
    it by at most the sagitta ``d^2 / (8 rho)``; ``d`` is the distance driven at
    ``v_max`` over the longest interval ``dt`` split by the points."""
    if between_nodes == 0 or not scenario.obstacles:
        return 0.0
    d = scenario.ugv_v_max * dt / (between_nodes + 1)
    rho = min(float(np.min(ob.semi_axes) ** 2 / np.max(ob.semi_axes)) for ob in scenario.obstacles)
    return d**2 / (8 * rho) + 2.0


def ugv_problem(
    scenario: Scenario,
    law: RecoveryLaw,
    layout: WindowLayout | None = None,
    between_nodes: int = BETWEEN_NODES,
    accel_scale: float | None = None,
) -> ptr.Problem:
    """Problem (26) for ``scenario``.

    ``between_nodes`` points inside every interval carry the obstacle
    keep-outs (inflated by :func:`obstacle_margin`) and, inside the windows,
    the rendezvous sets (20), on the state integrated from the interval's
    first node; the speed bound holds on whole intervals through its
    Bernstein coefficient: the constraints then hold along the continuous
    trajectory, not only at the nodes. ``between_nodes=0`` gives the paper's
    node-wise (24)-(25), whose plans leave the bounds between the nodes.

    The static parameters ``p[N_m]`` are ``gamma_e^(j) / gamma_max``.
    """
    layout = layout or window_layout(scenario, law)
    N, L_wb = scenario.N, scenario.ugv_wheelbase
    guess = ugv_guess(scenario, layout)
    T_ref = float(np.sum(guess.s))
    gamma_max = scenario.uav.gamma_max
    n_targets = sum(len(c.target_ids) for c in scenario.clusters)
    node_rows, target_rows, target_pos = rendezvous_rows(scenario, layout.windows)
    Pc = law.P_c[:2, :2]
    Pe_n = law.P_e[:2, :2] / gamma_max
    Lc = np.linalg.cholesky(Pc)  # P = Lc Lc^T
    # gamma is carried normalized, g = gamma / gamma_max in [0, 1], so every
    # number in these constraints is O(1).
    Le = np.linalg.cholesky(Pe_n)
    dt_ref = T_ref / N
    # Intervals outside the windows are at most ``s_cap`` long, which bounds
    # the distance between constraint points and so the obstacles' margin.
    in_window = np.zeros(N, bool)
    for k1, k2 in layout.windows:
        in_window[k1:k2] = True
    free = np.flatnonzero(~in_window)
    s_cap = max(2.0 * dt_ref, 1.1 * float(np.max(guess.s[free])))
    margin = obstacle_margin(scenario, between_nodes, s_cap)

    def dynamics(x, u, p, c):
        return jnp.array([
            x[3] * jnp.cos(x[2]),
            x[3] * jnp.sin(x[2]),
            x[3] * jnp.tan(u[1]) / L_wb,
            u[0],
        ])

    def keep_out(ob):
        cth, sth = math.cos(ob.angle), math.sin(ob.angle)
        a, b = ob.semi_axes + margin
        cx, cy = ob.center

        def fn(x, u, p, c):
            dx, dy = x[0] - cx, x[1] - cy
            lx = (cth * dx + sth * dy) / a
            ly = (-sth * dx + cth * dy) / b
            return 1.0 - (lx**2 + ly**2)

        return fn

    def in_rendezvous_sets(cluster):
        q = jnp.asarray(cluster.targets)
        ids = np.asarray(cluster.target_ids)

        def fn(x, u, p, c):
            d = x[0:2] - q
            vc = jnp.einsum("ji,ik,jk->j", d, Pc, d)
            ve = jnp.einsum("ji,ik,jk->j", d, Pe_n, d)
            shrink = 1.0 - RENDEZVOUS_MARGIN
            return jnp.concatenate([vc - shrink, ve - shrink * p[ids]])

        return fn

    def constraints(v):
        gamma = v.p
        D = v.X[node_rows, 0:2] - target_pos
        cons = [
            cp.sum(cp.square(D @ Lc), axis=1) <= 1.0,
            cp.sum(cp.square(D @ Le), axis=1) <= gamma[target_rows],
        ]
        for k1, k2 in layout.windows:
            cons.append(cp.sum(v.s[k1:k2]) >= scenario.T_min)
        if between_nodes:
            cons.append(v.s[free] <= s_cap)
        return cons

    def cost(v):
        return (
            scenario.w_time * v.tf
            + scenario.w_input * cp.sum_squares(v.U)
            + scenario.w_gamma * cp.sum(v.p)
        ) / T_ref

    s_max = max(4.0 * T_ref / N, 1.5 * scenario.T_min)
    v_max = scenario.ugv_v_max
    # The guess's return budgets: the largest level over its window nodes.
    g0 = np.zeros(n_targets)
    lvl = np.einsum("ri,ik,rk->r", guess.X[node_rows, :2] - target_pos, Pe_n, guess.X[node_rows, :2] - target_pos)
    np.maximum.at(g0, target_rows, lvl)
    guess = ptr.Guess(X=guess.X, U=guess.U, s=guess.s, p=np.clip(g0, 0.0, 1.0))
    continuous: tuple[ptr.NonconvexConstraint, ...] = ()
    if between_nodes:
        continuous = (
            # Under FOH acceleration the speed is quadratic on an interval, with
            # Bernstein coefficients v_k, v_k + s_k a_k / 2, v_{k+1}; the node
            # bounds hold the outer two, and [0, v_max] on the middle one holds
            # the speed there over the whole interval (convex hull property).
            ptr.NonconvexConstraint(
                name="speed_between_nodes",
                fn=lambda x, u, u_next, s, p, c: jnp.array([x[3] + 0.5 * s * u[0] - v_max, -x[3] - 0.5 * s * u[0]])
                / v_max,
                per_interval=True,
            ),
            *(
            ptr.NonconvexConstraint(
                name=f"rendezvous_{c.index}",
                fn=in_rendezvous_sets(c),
                nodes=list(range(k1, k2 + 1)),
                at_nodes=False,  # convex constraints at the window nodes
                between_nodes=rendezvous_constraint_points(between_nodes),
            )
            for c, (k1, k2) in zip(scenario.clusters, layout.windows, strict=True)
            ),
        )
    return ptr.Problem(
        name="ugv",
        nx=4,
        nu=2,
        n_params=n_targets,
        N=N,
        dynamics=dynamics,
        guess=lambda c: guess,
        time_mode=ptr.TimeMode.FREE_PER_INTERVAL,
        s_bounds=(1.0, s_max),
        x_bounds=(np.array([-np.inf, -np.inf, -np.inf, 0.0]), np.array([np.inf, np.inf, np.inf, scenario.ugv_v_max])),
        u_bounds=(
            np.array([-scenario.ugv_a_max, -scenario.ugv_steer_max]),
            np.array([scenario.ugv_a_max, scenario.ugv_steer_max]),
        ),
        p_bounds=(np.zeros(n_targets), np.ones(n_targets)),
        initial_state=scenario.ugv_start,
        final_state=scenario.ugv_final,
        convex_cost=cost,
        convex_constraints=constraints,
        nonconvex_constraints=tuple(
            ptr.NonconvexConstraint(name=f"obstacle_{i}", fn=keep_out(ob), between_nodes=between_nodes)
            for i, ob in enumerate(scenario.obstacles)
        )
        + continuous,
        time_offset=scenario.T0,
        # Inputs act through intervals of minutes: a steering angle of
        # L / (v_max * dt) already turns the UGV by a radian over one interval,
        # and an acceleration of v_max / dt changes its speed by v_max. Scale
        # them to those sizes (not to their bounds, 10-100 times larger), so
        # that the trust region weighs their effect, not their range.
        scaling=ptr.Scaling(
            s_scale=s_max / 2,
            s_center=s_max / 2,
            u_scale=np.array([accel_scale or scenario.ugv_v_max / dt_ref, L_wb / (scenario.ugv_v_max * dt_ref)]),
            u_center=np.zeros(2),
            p_scale=np.full(n_targets, 0.5),
            p_center=np.full(n_targets, 0.5),
        ),
    )
