"""The UGV problem (26): kinematic bicycle, obstacles, rendezvous windows.

    x_g = (p_x, p_y, theta, v),  u_g = (a, delta)
    p_x' = v cos(theta), p_y' = v sin(theta), theta' = v tan(delta) / L, v' = a   (18)
    0 <= v <= v_max, |a| <= a_max, |delta| <= delta_max                          (19)
    outside every obstacle ellipse (6): linearized every PTR iteration
    per cluster, window nodes k1..k2:  sum s_k >= T_w and, for every target j
    of the cluster and every window node k,
        (p_k - p_m^j)^T P_c,pp (p_k - p_m^j) <= 1,
        (p_k - p_m^j)^T P_e,pp (p_k - p_m^j) <= gamma_e^(j) <= gamma_max     (25)
    cost (26a): w_t sum s_k + w_u sum u_k^T u_k + w_gamma sum gamma_e^(j) / gamma_max
    (the static parameters ``p`` of the problem are gamma_e / gamma_max)

The problem's inputs are ``(a, delta, mu)``: ``mu_k``, the turn bound of
interval ``k`` (:data:`keep_out.TURN_BOUND`), is an epigraph variable with the
convex constraints ``mu_k >= |delta_k|, |delta_{k+1}|``; the keep-outs and the
window rows bound the path's curvature by ``tan(mu_k) / L``. The dynamics do
not read it, the cost (26a) does not count it, and a plan (``UgvPlan``, the
plan file) holds only ``(a, delta)``.

``T_w`` (:func:`window_duration`) is ``T_min``, or, when that is shorter,
the recovery flight's ``T_rec`` (17) plus a bound on a launch flight from
the window to its target: a window shorter than that leaves no launch (29)
that reaches its target before the recovery (27) leaves it.

The rendezvous constraints are convex in (p_k, gamma) and are passed to the
subproblem as such at the window nodes (vectorized over all window nodes and
targets). The cost is written in its own units (seconds): the core
normalizes it (``ptr.Result.cost_scale``).

Between the nodes (DESIGN.md: intervals are minutes long against the UGV's
seconds-long dynamics), by default:

* the speed bound holds on the whole interval exactly: under FOH acceleration
  the speed is a quadratic in time whose middle Bernstein coefficient
  ``v_k + s_k a_k / 2`` is bounded to ``[0, v_max]`` (a per-interval
  constraint, linearized in ``(v_k, a_k, s_k)``);
* the obstacle keep-outs hold on the whole path, with
  :data:`keep_out.MARGIN` metres to spare: each interval's path, integrated
  in the constraint, is cut into pieces whose chords keep clear of every
  ellipse by their own bound on the path's distance from the chord
  (:mod:`problems.monitoring.keep_out` states the guarantee);
* during each window, every target's rendezvous set (20) holds on the whole
  path: each window interval's path, integrated in the constraint, is cut
  into pieces whose ends keep inside every set by the pieces' own bound on
  the path's distance from the chord
  (:mod:`problems.monitoring.rendezvous_path` states the guarantee;
  ``gamma_e`` is the problem's static parameter vector, so these
  constraints can use it). ``rendezvous="points"`` gives the former
  transcription for comparison: the sets shrunk by ``RENDEZVOUS_MARGIN`` at
  ``rendezvous_constraint_points(BETWEEN_NODES)`` points per window
  interval, which a path can leave between two points.

``between_nodes=0`` gives the paper's node-wise (24)-(25) for comparison; its
plans leave the speed bound, the obstacles and the rendezvous sets between
the nodes.

The guess drives (:mod:`problems.monitoring.ugv_guess`: the bicycle
integrated under stop-and-go speeds and route-following steering);
``guess="polyline"`` gives the route at 0.9 v_max instead
(:func:`ugv_guess.polyline_guess`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr
from problems.monitoring.keep_out import keep_out_constraint, turn_bound_constraints, with_turn_bound
from problems.monitoring.reachable import RecoveryLaw
from problems.monitoring.rendezvous_path import WINDOW_CHORDS, rendezvous_path_constraints
from problems.monitoring.scenario import Scenario
from problems.monitoring.ugv_guess import DrivenGuess, GuessReport, auto_windows, drive_guess, polyline_guess

#: PTR settings for the UGV plan: 40 RK4 substeps per (minutes-long) interval
#: keep the turning dynamics accurate to millimetres; a predicted decrease of
#: 1e-5 of the cost (about 0.07 s of T_f) ends the long, nearly flat valley
#: where the braking and acceleration intervals are still shortening;
#: Clarabel's iterative refinement on demand: no UGV subproblem measured
#: needed it, and it was 40 % of Clarabel's time (benchmarks/README.md, section 24).
UGV_SETTINGS = ptr.Settings(verbose=False, rk4_substeps=40, tol_optimality=1e-5, refinement_on_demand=True)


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


def window_layout(scenario: Scenario, law: RecoveryLaw) -> WindowLayout:
    """Windows from the scenario, or placed so that every leg between them has
    intervals for its phases (:func:`ugv_guess.auto_windows`)."""
    rv = rendezvous_points(scenario, law)
    if scenario.clusters[0].window is not None:
        return WindowLayout(tuple(c.window for c in scenario.clusters), rv)
    return WindowLayout(auto_windows(scenario, rv), rv)


def launch_flight_bound(scenario: Scenario, law: RecoveryLaw) -> float:
    """An upper bound [s] on the launch flight (29) from any UGV position in a
    rendezvous set R_K(p_m, gamma_max) (16) to a hover at p_m: a flight that
    first brakes the UGV's velocity (at most ``ugv.v_max``) to rest, then
    flies rest to rest under the UAV's bounds (4) over the set's largest
    distance from p_m plus the braking distance (bang-coast-bang, or
    bang-bang when ``v_max`` is not reached)."""
    uav = scenario.uav
    reach = [1.0 / math.sqrt(float(np.linalg.eigvalsh(law.P_c[:2, :2])[0])),
             math.sqrt(uav.gamma_max / float(np.linalg.eigvalsh(law.P_e[:2, :2])[0]))]
    v_g, a, v = scenario.ugv_v_max, uav.a_max, uav.v_max
    distance = min(reach) + v_g**2 / (2.0 * a)
    rest_to_rest = distance / v + v / a if distance >= v**2 / a else 2.0 * math.sqrt(distance / a)
    return v_g / a + rest_to_rest


def window_duration(scenario: Scenario, law: RecoveryLaw) -> float:
    """The least duration [s] of every rendezvous window (20) in the UGV plan:
    ``T_min``, or, when longer, the recovery flight's bound ``T_rec`` (17)
    plus :func:`launch_flight_bound`.

    The recovery (27) leaves its target at ``t_e = t_2 - T_rec``, and the
    launch (29) must reach the target before then. A UAV launched when the
    UGV enters the window (``t_1``, the UGV inside R_K, at most
    ``launch_flight_bound`` from the target at the UAV's top speed) then has
    the time to arrive by ``t_e``. A shorter ``T_min`` let the plan reach
    a cluster so early that no launch could (a generated scenario whose
    ``T_min`` is shorter than ``T_rec``: the first cluster's launches
    infeasible). This is about time only: it does not make the launch's
    energy suffice (a flight at top speed costs more than the budget on
    some scenarios; then the launch must leave earlier, from further away)."""
    return max(scenario.T_min, law.T_rec + launch_flight_bound(scenario, law))


def ugv_guess(scenario: Scenario, layout: WindowLayout, law: RecoveryLaw | None = None) -> ptr.Guess:
    """The driven guess of :func:`ugv_problem` (``guess="driven"``; :func:`ugv_guess.drive_guess`: stop and
    go along the route, integrated; ``p`` empty). ``law`` defaults to the
    scenario's UAV's (:func:`problems.monitoring.reachable.recovery_law`)."""
    from problems.monitoring.reachable import recovery_law

    return drive_guess(scenario, law or recovery_law(scenario.uav), layout.windows, layout.rendezvous).guess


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
    """The former inflation [m] of every obstacle by the largest chord sagitta
    ``(v_max dt / (M + 1))^2 / (8 rho_min) + 2`` (``ugv_problem`` uses it
    only with ``obstacles="sagitta"``, for comparison; and
    ``benchmarks/ipopt_peer.py``'s transcription of the former problem)."""
    if between_nodes == 0 or not scenario.obstacles:
        return 0.0
    d = scenario.ugv_v_max * dt / (between_nodes + 1)
    rho = min(float(np.min(ob.semi_axes) ** 2 / np.max(ob.semi_axes)) for ob in scenario.obstacles)
    return d**2 / (8 * rho) + 2.0


#: The keep-outs' pieces are at most this long [m] on the guess's longest
#: interval (``keep_out_chords``).
PIECE_LENGTH = 200.0


def keep_out_chords(guess: ptr.Guess, v_max: float, lo: int = 8, hi: int = 64) -> int:
    """Pieces per interval of the keep-outs (:mod:`keep_out`): the guess's
    longest interval (at ``v_max``) in pieces of ``PIECE_LENGTH``, within
    ``[lo, hi]``. Their chord deviation ``0.18 l^2 kappa`` is then about a
    metre where the path is straight and a few where it turns."""
    longest = float(np.max(guess.s)) * v_max if guess.s.size else 0.0
    moving = guess.s[np.abs(guess.X[:-1, 3]) + np.abs(guess.X[1:, 3]) > 0]
    longest = float(np.max(moving)) * v_max if moving.size else longest
    return int(min(max(math.ceil(longest / PIECE_LENGTH), lo), hi))


def final_heading_constraint(theta_f: float, N: int) -> ptr.NonconvexConstraint:
    """The final heading of (26) up to whole turns: ``(cos theta_N, sin theta_N)
    = (cos theta_f, sin theta_f)`` at the final node, an equality PTR
    linearizes, in place of the boundary value ``theta_N = theta_f``.

    A heading is an angle, but the bicycle's state (18) integrates it without
    wrapping, so a boundary value fixes the number of whole turns the plan
    makes. PTR cannot change that number: a plan that winds once more than
    the boundary value (a loop its steps made around a window) has to unwind
    it on its last interval, and stalls with the virtual control there
    (scattered list 1042 of ``benchmarks.clustering``: 402 iterations,
    stalled, with a 2.3 km defect on the last interval; converged with this).

    The pair rather than ``sin(theta_N - theta_f) = 0`` with ``cos >= 0``,
    whose linearization errs only at third order at the solution: with that
    form scattered list 1042 kept its 0.19 defect for 500 iterations. Not
    examined further; likely, the sine's linearization pulls a heading near
    ``theta_f + pi`` towards the reversed heading, where the cosine's row
    has no slope to push it back, while the pair's points at the nearest
    ``theta_f + 2 pi k`` from everywhere but the reversed heading itself."""
    cos_f, sin_f = math.cos(theta_f), math.sin(theta_f)

    def fn(x, u, p, c):
        return jnp.array([jnp.cos(x[2]) - cos_f, jnp.sin(x[2]) - sin_f])

    return ptr.NonconvexConstraint(name="final_heading", fn=fn, nodes=[N], kind=ptr.ConstraintKind.EQUALITY)


@dataclass(frozen=True)
class RestOfPlan:
    """What makes :func:`ugv_problem` the *rest* of (26), re-solved online from the UGV's actual state
    (:mod:`problems.monitoring.ugv_replan`): the scenario passed is the rest's (``N`` its remaining intervals,
    ``T0`` the re-plan's time, ``ugv_start`` the state, ``clusters`` the windows still to come), and

    * the start state is the runtime constant ``"x0"`` (a convex equality on node 0, not a boundary value
      baked into the subproblem), so that one compiled solver serves every start of the same shape;
    * the static parameters ``p`` are fixed to ``gamma``: every target's ``gamma_e / gamma_max`` already
      promised by the plan in force (the rendezvous constraints (25) and the path's (20) keep them).
    """

    gamma: np.ndarray  # [N_m], every target's (done windows' too: their entries are unused)


def ugv_problem(
    scenario: Scenario,
    law: RecoveryLaw,
    layout: WindowLayout | None = None,
    between_nodes: int = BETWEEN_NODES,
    accel_scale: float | None = None,
    driven: DrivenGuess | None = None,
    chords: int | None = None,
    guess: str = "driven",
    obstacles: str = "keep_out",
    rendezvous: str = "chords",
    final_heading: str = "modulo",
    rest: RestOfPlan | None = None,
) -> ptr.Problem:
    """Problem (26) for ``scenario``.

    The obstacle keep-outs hold on the whole path (:mod:`keep_out`, in
    ``chords`` pieces per interval, default :func:`keep_out_chords`);
    inside every window interval, ``2 between_nodes + 1`` points
    (:func:`rendezvous_constraint_points`) carry the rendezvous sets (20),
    on the state integrated from the interval's first node; the speed
    bound holds on whole intervals through its Bernstein coefficient: the
    constraints then hold along the continuous trajectory, not only at the
    nodes. ``between_nodes=0`` gives the paper's node-wise (24)-(25), whose
    plans leave the bounds between the nodes.

    The static parameters ``p[N_m]`` are ``gamma_e^(j) / gamma_max``.

    ``guess``: ``"driven"`` (the default, :func:`ugv_guess.drive_guess`: the
    bicycle integrated along the route), or ``"polyline"`` (the route at
    0.9 v_max, window nodes parked, zero inputs, not dynamically consistent;
    :func:`ugv_guess.polyline_guess`). The driven guess takes the reference
    to 18 iterations (63 from the polyline). Of 9 generated scenarios, 3
    ended unconverged from it and 2 from the polyline, but not the same
    ones (benchmarks/README.md, section 9).

    ``obstacles``: ``"keep_out"`` (:mod:`keep_out`, the whole path), or
    ``"sagitta"``, the former transcription for comparison: the ellipses
    inflated by :func:`obstacle_margin` at ``between_nodes`` points inside
    every interval, the intervals outside the windows capped in length so
    that the margin bounds the chord sagitta between the points.

    ``final_heading``: ``"modulo"`` (the default, :func:`final_heading_constraint`:
    the scenario's final heading up to whole turns, as the plan checker reads
    it), or ``"turns"``, the former boundary value for comparison: the
    heading fixed to the guess's unwrapped final heading, so that the plan
    has to make the guess's whole turns.

    ``rest``: the rest of the plan from an online re-plan's start (:class:`RestOfPlan`); None (the
    default) is the whole problem (26).
    """
    if final_heading not in ("modulo", "turns"):
        raise ValueError(f"ugv_problem: final_heading must be 'modulo' or 'turns', not {final_heading!r}")
    if rendezvous not in ("chords", "points"):
        raise ValueError(f"ugv_problem: rendezvous must be 'chords' or 'points', not {rendezvous!r}")
    if obstacles not in ("keep_out", "sagitta"):
        raise ValueError(f"ugv_problem: obstacles must be 'keep_out' or 'sagitta', not {obstacles!r}")
    obstacle_mode = obstacles
    layout = layout or window_layout(scenario, law)
    T_w = window_duration(scenario, law)
    if T_w > scenario.T_min:
        # Every window (20) long enough for a launch and the recovery flight; the guess plans for it too.
        scenario = dataclasses.replace(scenario, T_min=T_w)
    N, L_wb = scenario.N, scenario.ugv_wheelbase
    if guess not in ("polyline", "driven"):
        raise ValueError(f"ugv_problem: guess must be 'driven' or 'polyline', not {guess!r}")
    if driven is None and guess == "polyline":
        g = polyline_guess(scenario, layout.windows, layout.rendezvous)
        driven = DrivenGuess(g, float(g.X[-1, 2]), GuessReport(driven=False, reason="the polyline guess"))
    driven = driven or drive_guess(scenario, law, layout.windows, layout.rendezvous)
    guess = driven.guess
    T_ref = float(np.sum(guess.s))
    gamma_max = scenario.uav.gamma_max
    n_targets = sum(len(c.target_ids) for c in scenario.clusters) if rest is None else int(rest.gamma.size)
    node_rows, target_rows, target_pos = rendezvous_rows(scenario, layout.windows)
    Pc = law.P_c[:2, :2]
    Pe_n = law.P_e[:2, :2] / gamma_max
    Lc = np.linalg.cholesky(Pc)  # P = Lc Lc^T
    # gamma is carried normalized, g = gamma / gamma_max in [0, 1], so every
    # number in these constraints is O(1).
    Le = np.linalg.cholesky(Pe_n)
    dt_ref = T_ref / N

    def dynamics(x, u, p, c):
        return jnp.array([
            x[3] * jnp.cos(x[2]),
            x[3] * jnp.sin(x[2]),
            x[3] * jnp.tan(u[1]) / L_wb,
            u[0],
        ])

    # obstacles="sagitta": intervals outside the windows capped at s_cap, and
    # the ellipses inflated by the largest sagitta between the points.
    in_window = np.zeros(N, bool)
    for k1, k2 in layout.windows:
        in_window[k1:k2] = True
    free = np.flatnonzero(~in_window)
    sagitta = obstacle_mode == "sagitta" and between_nodes > 0 and bool(scenario.obstacles)
    s_cap = max(2.0 * dt_ref, 1.1 * float(np.max(guess.s[free]))) if free.size else np.inf
    inflate = obstacle_margin(scenario, between_nodes, s_cap) if sagitta else 0.0

    def node_keep_out(ob):  # the node-wise (24), between_nodes = 0; or inflated ("sagitta")
        cth, sth = math.cos(ob.angle), math.sin(ob.angle)
        a, b = ob.semi_axes + inflate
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
        if sagitta and free.size:
            cons.append(v.s[free] <= s_cap)
        if rest is not None:
            cons += [v.X[0] == v.c["x0"], v.p == rest.gamma]
        return cons + turn_bound_constraints(v.U)

    def cost(v):  # (26): the inputs (a, delta); the turn bound is not one
        return (scenario.w_time * v.tf + scenario.w_input * cp.sum_squares(v.U[:, :2])
                + scenario.w_gamma * cp.sum(v.p))

    s_max = max(4.0 * T_ref / N, 1.5 * scenario.T_min, 1.25 * float(np.max(guess.s)))
    v_max = scenario.ugv_v_max
    # The guess's return budgets: the largest level over its window nodes.
    g0 = np.zeros(n_targets)
    lvl = np.einsum("ri,ik,rk->r", guess.X[node_rows, :2] - target_pos, Pe_n, guess.X[node_rows, :2] - target_pos)
    np.maximum.at(g0, target_rows, lvl)
    guess = ptr.Guess(X=guess.X, U=with_turn_bound(guess.U), s=guess.s,
                      p=np.clip(g0, 0.0, 1.0) if rest is None else np.asarray(rest.gamma, float))
    obstacles: tuple[ptr.NonconvexConstraint, ...] = ()
    if sagitta:
        obstacles = tuple(ptr.NonconvexConstraint(name=f"obstacle_{i}", fn=node_keep_out(ob),
                                                  between_nodes=between_nodes)
                          for i, ob in enumerate(scenario.obstacles))
    elif scenario.obstacles and between_nodes:
        chords = chords or keep_out_chords(guess, v_max)
        obstacles = (keep_out_constraint(scenario.obstacles, L_wb, chords),)
    elif scenario.obstacles:
        obstacles = tuple(ptr.NonconvexConstraint(name=f"obstacle_{i}", fn=node_keep_out(ob))
                          for i, ob in enumerate(scenario.obstacles))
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
        )
        if rendezvous == "chords":
            # One kernel for every window, traced once (not once per cluster).
            continuous += rendezvous_path_constraints(
                [(f"rendezvous_{c.index}", c.targets, c.target_ids, window)
                 for c, window in zip(scenario.clusters, layout.windows, strict=True)],
                Pc, Pe_n, L_wb, WINDOW_CHORDS)
        else:
            continuous += tuple(
                ptr.NonconvexConstraint(
                    name=f"rendezvous_{c.index}",
                    fn=in_rendezvous_sets(c),
                    nodes=list(range(k1, k2 + 1)),
                    at_nodes=False,  # convex constraints at the window nodes
                    between_nodes=rendezvous_constraint_points(between_nodes),
                )
                for c, (k1, k2) in zip(scenario.clusters, layout.windows, strict=True)
            )
    theta_f = float(driven.final_heading)
    terminal: tuple[ptr.NonconvexConstraint, ...] = ()
    if final_heading == "modulo":
        terminal, theta_f = (final_heading_constraint(theta_f, N),), math.nan
    return ptr.Problem(
        name="ugv",
        nx=4,
        nu=3,  # (a, delta) and the turn bound mu (keep_out.TURN_BOUND), which the dynamics do not read
        n_params=n_targets,
        N=N,
        dynamics=dynamics,
        guess=lambda c: guess,
        time_mode=ptr.TimeMode.FREE_PER_INTERVAL,
        s_bounds=(1.0, s_max),
        x_bounds=(np.array([-np.inf, -np.inf, -np.inf, 0.0]), np.array([np.inf, np.inf, np.inf, scenario.ugv_v_max])),
        u_bounds=(
            np.array([-scenario.ugv_a_max, -scenario.ugv_steer_max, 0.0]),
            np.array([scenario.ugv_a_max, scenario.ugv_steer_max, scenario.ugv_steer_max]),
        ),
        p_bounds=(np.zeros(n_targets), np.ones(n_targets)),
        initial_state=scenario.ugv_start if rest is None else None,
        constants={} if rest is None else {"x0": np.asarray(scenario.ugv_start, float)},
        # The final heading up to whole turns: the guess's (the scenario's plus
        # the turns its route makes; the plan checker compares headings modulo 2 pi).
        final_state=np.array([*scenario.ugv_final[:2], theta_f, scenario.ugv_final[3]]),
        convex_cost=cost,
        convex_constraints=constraints,
        nonconvex_constraints=obstacles + continuous + terminal,
        time_offset=scenario.T0,
        # Inputs act through intervals of minutes: a steering angle of
        # L / (v_max * dt) already turns the UGV by a radian over one interval,
        # and an acceleration of v_max / dt changes its speed by v_max. Scale
        # them to those sizes (not to their bounds, 10-100 times larger), so
        # that the trust region weighs their effect, not their range.
        scaling=ptr.Scaling(
            s_scale=s_max / 2,
            s_center=s_max / 2,
            u_scale=np.array([accel_scale or scenario.ugv_v_max / dt_ref, L_wb / (scenario.ugv_v_max * dt_ref),
                              L_wb / (scenario.ugv_v_max * dt_ref)]),
            u_center=np.zeros(3),
            p_scale=np.full(n_targets, 0.5),
            p_center=np.full(n_targets, 0.5),
        ),
    )
