"""The obstacle keep-outs (6) of the UGV along its continuous path.

**The guarantee.** On every interval ``k`` the UGV's path is cut at
``tau_i = i / C``, ``i = 0..C`` (``C = chords``), into ``C`` pieces, and for
each piece and each obstacle ellipse ``E = {p : |A (p - c)| <= 1}``:

1. *The piece stays near its chord.* A piece of length ``l`` whose curvature
   is at most ``kappa`` stays within ``e = CHORD_DEVIATION * l^2 * kappa`` of
   the straight chord between its ends. (Schur's comparison theorem: the
   chord is at least ``(2 / kappa) sin(l kappa / 2)`` long when ``l kappa <=
   pi``, so a point of the piece, within ``s`` and ``l - s`` of its ends, is
   within ``(1 / 2) sqrt(l^2 - chord^2) <= l^2 kappa / (4 sqrt 3)`` of the
   chord; and always within ``l / 2``; ``0.18 l^2 kappa`` is above both.)
   ``l`` is bounded by the integral of ``|v|`` over the piece (the speed's
   Bernstein coefficients on it: the acceleration is linear, the speed
   quadratic), and ``kappa`` by ``tan(mu_k) / L``, ``mu_k`` the interval's
   turn bound (:data:`TURN_BOUND`, at least ``|delta|`` at both of its nodes:
   the steering is linear in time, so ``|delta|`` peaks at a node).
2. *The chord keeps clear of the ellipse.* With ``u(lambda) = A (p_i +
   lambda (p_{i+1} - p_i) - c)`` and ``u*`` its point nearest the origin on
   ``[0, 1]`` (closed form), the chord lies in the half-plane ``n . u >=
   |u*|`` (``n = u* / |u*|``) and the ellipse in ``n . u <= 1``: two
   parallel lines ``(|u*| - 1) / |A^T n|`` metres apart.

The constraint ``e + margin - (|u*| - 1) / |A^T n| <= 0`` per piece and
obstacle (metres) therefore keeps every point of the path at least
``margin`` metres out of every obstacle, with no other inflation than the
piece's own chord deviation ``e`` (a fraction of a metre on straight
stretches; for a 200 m piece turning at a 2 km radius, 3.6 m). One row per
piece takes a smooth maximum over the obstacles (above the maximum, so still
sufficient; :data:`SOFT_MAX`). It is
exact for the path the states ``p_i`` come from: (18) integrated from the
interval's first node with ``RK4_PER_CHORD`` classical RK4 steps per piece
under the first-order-hold inputs. The exact flow (what the plan checker
integrates, from the same node) differs from those points by RK4's error,
which is not bounded here but small where it matters: the heading is a
quadrature (nothing in (18) feeds back into it) and the position one along
it, so the error per step grows like the step's length times the fourth
power of its turn; below a millimetre while a piece turns by less than a
radian (``tests/.../test_keep_out.py``; on the reference plan, pieces turn by
at most 0.07 rad and the points are within 2.3e-5 m of DOP853). ``margin``
covers that and the solver's tolerances; the checker's re-integration is the
independent proof for every plan.

The states are integrated inside the constraint (a ``per_interval``
:class:`ptr.NonconvexConstraint`: a function of ``(x_k, u_k, u_{k+1}, s_k)``),
so no point of the path goes unchecked between the nodes and no interval
needs a cap on its length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

import ptr
from problems.monitoring.scenario import Obstacle

#: The bound ``e = CHORD_DEVIATION l^2 kappa`` on a piece's distance from its chord.
CHORD_DEVIATION = 0.18

#: RK4 steps per piece of the path.
RK4_PER_CHORD = 2

#: Clearance [m] every point of the path keeps from every obstacle.
MARGIN = 1.0

#: Smoothing [m/s] of the speed's absolute value in the length bound (keeps it differentiable;
#: its kink at a standstill is of second order in the rows, which grow with the length squared).
_EPS_V = 1e-3

#: Index of the UGV's turn bound among its inputs: ``u_k[TURN_BOUND] = mu_k``,
#: with the convex constraints ``mu_k >= |delta_k|`` and ``mu_k >= |delta_{k+1}|``
#: (:func:`turn_bound_constraints`), bounds the steering on all of interval ``k``
#: (it is linear in time there), so that ``tan(mu_k) / L`` bounds every piece's
#: curvature. An epigraph variable, so that the rows are smooth where a plan drives
#: straight: a smoothed ``|tan delta|`` has a kink there, which the subproblem's
#: linearization cannot see and the steps cross back and forth (benchmarks/README.md,
#: sections 22 and 25). The dynamics do not read it.
TURN_BOUND = 2


def frame(ob: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """``(A, c)`` with the ellipse ``{p : |A (p - c)| <= 1}``."""
    cth, sth = math.cos(ob.angle), math.sin(ob.angle)
    R = np.array([[cth, -sth], [sth, cth]])
    return np.diag(1.0 / np.asarray(ob.semi_axes, float)) @ R.T, np.asarray(ob.center, float)


def chord_gap(A, c, p, q, xp=np):
    """``(|u*|, |A^T n|)`` of item 2 for chords ``[p, q]`` (``[..., 2]``):
    the chord is at least ``(|u*| - 1) / |A^T n|`` metres from the ellipse."""
    u = (p - c) @ A.T
    w = (q - c) @ A.T
    d = w - u
    dd = xp.sum(d * d, axis=-1)
    # (+1e-12: a chord of no length, as when parked, keeps finite derivatives)
    lam = xp.clip(-xp.sum(u * d, axis=-1) / (dd + 1e-12), 0.0, 1.0)
    near = u + lam[..., None] * d
    r = xp.sqrt(xp.sum(near * near, axis=-1))
    n = near / xp.maximum(r, 1e-12)[..., None]
    return r, xp.sqrt(xp.sum((n @ A) ** 2, axis=-1))


def chord_clearance(A: np.ndarray, c: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """A lower bound [m] on the distance from each chord ``[p, q]`` to the
    ellipse (negative: the chord may enter it)."""
    r, g = chord_gap(A, c, p, q)
    return (r - 1.0) / g


def piece_lengths(v0, a0, a1, s, chords: int, xp=np):
    """``[..., chords]``: upper bounds on each piece's length for an interval
    with start speed ``v0``, accelerations ``a0 -> a1`` and duration ``s``
    (the speed's Bernstein coefficients on the piece)."""
    tau = xp.arange(chords + 1) / chords
    v0, a0, a1, s = (xp.asarray(z)[..., None] for z in (v0, a0, a1, s))
    v = v0 + s * a0 * tau + 0.5 * s * (a1 - a0) * tau**2
    acc = a0 + (a1 - a0) * tau
    dt = s / chords

    def soft_abs(z):
        return xp.sqrt(z * z + _EPS_V * _EPS_V)

    b0, b2 = v[..., :-1], v[..., 1:]
    b1 = b0 + 0.5 * dt * acc[..., :-1]  # Bernstein coefficients of the speed on each piece
    return dt * (soft_abs(b0) + soft_abs(b1) + soft_abs(b2)) / 3


def piece_bounds(v0, a0, a1, d0, d1, s, chords: int, wheelbase: float, xp=np):
    """``(length, kappa)`` ``[..., chords]``: upper bounds on each piece's
    length and curvature for an interval with start speed ``v0``,
    accelerations ``a0 -> a1``, steering ``d0 -> d1`` and duration ``s``
    (:func:`piece_lengths`; ``kappa = max |tan delta| / L`` at the piece's
    ends, where it peaks: the steering is linear in time). What a plan's
    pieces guarantee (:func:`path_clearance`); the rows bound ``kappa`` on
    the whole interval instead, by the turn bound (:data:`TURN_BOUND`)."""
    tau = xp.arange(chords + 1) / chords
    d0, d1 = xp.asarray(d0)[..., None], xp.asarray(d1)[..., None]
    k = xp.abs(xp.tan(d0 + (d1 - d0) * tau)) / wheelbase
    return piece_lengths(v0, a0, a1, s, chords, xp), xp.maximum(k[..., :-1], k[..., 1:])


def turn_curvature(u_k, wheelbase: float):
    """``tan(mu_k) / L``: the curvature bound on interval ``k`` from its turn bound (:data:`TURN_BOUND`)."""
    return jnp.tan(u_k[TURN_BOUND]) / wheelbase


def turn_bound_constraints(U) -> list:
    """The convex constraints ``mu_k >= |delta_k|``, ``mu_k >= |delta_{k+1}|``
    (CVXPY, ``U`` the inputs ``[N + 1, 3]``) that make ``mu_k`` bound the
    steering on interval ``k`` (:data:`TURN_BOUND`); ``mu_N`` bounds ``delta_N``."""
    import cvxpy as cp

    mu, delta = U[:, TURN_BOUND], U[:, 1]
    return [mu >= cp.abs(delta), mu[:-1] >= cp.abs(delta[1:])]


def with_turn_bound(U: np.ndarray) -> np.ndarray:
    """``[N + 1, 3]``: inputs ``(a, delta)`` with the least turn bound
    (``mu_k = max(|delta_k|, |delta_{k+1}|)``, ``mu_N = |delta_N|``) appended."""
    U = np.asarray(U, float)
    d = np.abs(U[:, 1])
    mu = np.maximum(d, np.append(d[1:], d[-1:]))
    return np.column_stack([U[:, :2], mu])


def _bicycle(x, u, wheelbase):
    return jnp.array([x[3] * jnp.cos(x[2]), x[3] * jnp.sin(x[2]), x[3] * jnp.tan(u[1]) / wheelbase, u[0]])


def path_points(x_k, u_k, u_next, s_k, chords: int, wheelbase: float):
    """States ``[chords + 1, 4]`` at ``tau = i / chords`` (JAX, RK4)."""
    per = RK4_PER_CHORD
    h = 1.0 / (chords * per)

    def rhs(tau, x):
        return s_k * _bicycle(x, u_k + tau * (u_next - u_k), wheelbase)

    def step(tau, x):
        k1 = rhs(tau, x)
        k2 = rhs(tau + 0.5 * h, x + 0.5 * h * k1)
        k3 = rhs(tau + 0.5 * h, x + 0.5 * h * k2)
        k4 = rhs(tau + h, x + h * k3)
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)

    def piece(x, j):
        x = jax.lax.fori_loop(0, per, lambda i, xx: step((j * per + i) * h, xx), x)
        return x, x

    _, xs = jax.lax.scan(piece, x_k, jnp.arange(chords))
    return jnp.concatenate([x_k[None], xs], axis=0)


#: Temperature [m] of the smooth maximum over the obstacles (log-sum-exp,
#: above the maximum by at most ``SOFT_MAX * ln(n_obstacles)``, and by about
#: nothing when one obstacle is nearer than the others by a few of it).
SOFT_MAX = 1.0

#: Metres per unit of the constraint's value in the subproblem.
VALUE_SCALE = 100.0


def keep_out_constraint(
    obstacles: Sequence[Obstacle], wheelbase: float, chords: int, margin: float = MARGIN
) -> ptr.NonconvexConstraint:
    """The keep-outs on every piece of every interval (module docstring), the
    pieces' curvature bounded by the interval's turn bound (:data:`TURN_BOUND`):
    ``[chords]`` values ``<= 0`` per interval, each the smooth maximum
    (``SOFT_MAX``) over the obstacles of ``e + margin - (|u*| - 1) / |A^T n|``
    metres (the piece's deviation bound plus the margin, minus its chord's
    distance bound), in units of ``VALUE_SCALE``. The smooth maximum is above
    the largest term, so its ``<= 0`` implies each term's."""
    frames = [frame(ob) for ob in obstacles]
    As = jnp.asarray(np.stack([A for A, _ in frames]))  # [O, 2, 2]
    cs = jnp.asarray(np.stack([c for _, c in frames]))  # [O, 2]

    def fn(x_k, u_k, u_next, s_k, p, c):
        pts = path_points(x_k, u_k, u_next, s_k, chords, wheelbase)[:, :2]  # [C + 1, 2]
        length = piece_lengths(x_k[3], u_k[0], u_next[0], s_k, chords, jnp)
        need = CHORD_DEVIATION * length**2 * turn_curvature(u_k, wheelbase) + margin  # [C] metres

        def one(A, cc):
            r, g = chord_gap(A, cc, pts[:-1], pts[1:], jnp)
            return need - (r - 1.0) / g  # [C] metres

        h = jax.vmap(one)(As, cs)  # [O, C]
        top = jax.lax.stop_gradient(jnp.max(h, axis=0))
        return (top + SOFT_MAX * jnp.log(jnp.sum(jnp.exp((h - top) / SOFT_MAX), axis=0))) / VALUE_SCALE

    return ptr.NonconvexConstraint(name="obstacles", fn=fn, per_interval=True)


def path_clearance(
    obstacles: Sequence[Obstacle], t: np.ndarray, X: np.ndarray, U: np.ndarray, wheelbase: float, chords: int
) -> np.ndarray:
    """``[N, n_obstacles]``: per interval and obstacle, the guaranteed
    clearance [m] of the module docstring (the least over the pieces of the
    chord's distance bound minus its chord deviation), on the RK4 path."""
    f = jax.jit(jax.vmap(lambda x, u0, u1, s: path_points(x, u0, u1, s, chords, wheelbase)))
    s = np.diff(t)
    pts = np.asarray(f(jnp.asarray(X[:-1]), jnp.asarray(U[:-1]), jnp.asarray(U[1:]), jnp.asarray(s)))[..., :2]
    length, kappa = piece_bounds(X[:-1, 3], U[:-1, 0], U[1:, 0], U[:-1, 1], U[1:, 1], s, chords, wheelbase)
    dev = CHORD_DEVIATION * length**2 * kappa
    out = np.empty((s.size, len(obstacles)))
    for o, ob in enumerate(obstacles):
        A, c = frame(ob)
        out[:, o] = np.min(chord_clearance(A, c, pts[:, :-1], pts[:, 1:]) - dev, axis=1)
    return out
