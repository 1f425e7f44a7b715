"""The rendezvous sets (20) along the UGV's continuous path during a window.

(20) asks the UGV to stay in every target's rendezvous set at every instant
of its cluster's window ``[t1, t2]``, not only at the window nodes (25).

**The guarantee.** As for the keep-outs (:mod:`keep_out`), every window
interval's path is cut at ``tau_i = i / C`` into ``C`` pieces, and every
point of a piece lies within ``e = CHORD_DEVIATION * l^2 * kappa`` of the
straight chord between its ends (``l``, ``kappa``: the piece's length and
curvature bounds, :func:`keep_out.piece_lengths` and the interval's turn
bound, :data:`keep_out.TURN_BOUND`). A rendezvous set
``{p : |L^T (p - q)| <= sqrt(level)}`` (``Q = L L^T`` the position block of
``P_c`` with level 1, or of ``P_e / gamma_max`` with level ``gamma_e /
gamma_max``) is convex, so a chord whose ends are inside it is inside it;
and ``|L^T (p - q)|`` changes by at most ``sigma = |L|_2 = sqrt(lambda_max(Q))``
per metre. Therefore, if at both ends ``p`` of a piece

    ``(|L^T (p - q)| + sigma e)^2 <= (1 - RENDEZVOUS_PATH_MARGIN) * level``,

every point of the piece is in the set. One row per path point, target and
set; a point shared by two pieces takes the larger of their deviations (a
smooth maximum, above the maximum). Like the keep-outs, the points are the
state integrated from the interval's first node under the first-order-hold
inputs (:func:`keep_out.path_points`), so the rows hold along the whole
window with nothing sampled, whatever the interval's length; the margin
covers RK4's error against the exact flow (sub-millimetre: the keep-outs'
tests) and the solver's tolerances, against the plan checker's 1e-3 relative
slack between the nodes. The checker's re-integration is the independent
proof for every plan.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

import ptr
from problems.monitoring.keep_out import CHORD_DEVIATION, path_points, piece_bounds, piece_lengths, turn_curvature
from ptr import SharedKernel

#: Relative margin of the level the path points keep (RK4 against the exact flow, the solver's tolerances).
RENDEZVOUS_PATH_MARGIN = 1e-4

#: Smoothing of the norms (at the target itself) and of the maximum of two deviations [m].
_EPS_R, _EPS_E = 1e-9, 1e-6

#: Pieces per window interval. On the reference, 32 pieces (100 m each on the
#: guess's longest window interval at v_max) give T_f 6338.2 s and 8 give
#: 6338.8 s (+0.01 %), for 35 % less solve time: windows are where the UGV
#: waits and turns little, so short pieces buy nothing there.
WINDOW_CHORDS = 8


def _lipschitz(Q: np.ndarray) -> float:
    """``sigma = sqrt(lambda_max(Q))``: how much ``|L^T d|`` changes per metre of ``d``."""
    return float(np.sqrt(np.max(np.linalg.eigvalsh(Q))))


def point_deviations(e):
    """``[..., C + 1]``: per path point, the larger deviation of the (one or two) pieces it ends."""
    left = jnp.concatenate([e[..., :1], e], axis=-1)
    right = jnp.concatenate([e, e[..., -1:]], axis=-1)
    return 0.5 * (left + right + jnp.sqrt((left - right) ** 2 + _EPS_E**2))


def rendezvous_path_constraints(
    windows: Sequence[tuple[str, np.ndarray, np.ndarray, tuple[int, int]]],
    Pc: np.ndarray,
    Pe_n: np.ndarray,
    wheelbase: float,
    chords: int,
    margin: float = RENDEZVOUS_PATH_MARGIN,
) -> tuple[ptr.NonconvexConstraint, ...]:
    """One constraint per cluster, the rows of the module docstring on every
    interval of its window: ``windows`` holds per cluster ``(name, targets[n,
    2], target_ids, (k1, k2))``, ``target_ids`` indexing the parameters ``p``
    (``gamma_e / gamma_max``) and ``(k1, k2)`` the window's node indices;
    ``Pc`` and ``Pe_n = P_e / gamma_max`` the position blocks. Values ``<=
    0``: ``[2, n, C + 1]`` flattened (the ``P_c`` rows, then the ``P_e``
    rows), O(1).

    The clusters share one kernel (:class:`ptr.SharedKernel`), their
    targets padded to the largest cluster's count (with copies of their first
    target, whose rows are dropped), so that the solver traces the path's
    integration and its derivatives once for all windows, not once per cluster."""
    if not windows:
        return ()
    n_max = max(len(np.asarray(ids).reshape(-1)) for _, _, ids, _ in windows)
    Qs = jnp.asarray(np.stack([Pc, Pe_n]))  # [2, 2, 2]
    sigma = jnp.asarray([_lipschitz(Pc), _lipschitz(Pe_n)])  # [2]
    keep = 1.0 - margin

    def kernel(data, x_k, u_k, u_next, s_k, p, c):
        q, ids = data  # [n_max, 2], [n_max]
        pts = path_points(x_k, u_k, u_next, s_k, chords, wheelbase)[:, :2]  # [C + 1, 2]
        length = piece_lengths(x_k[3], u_k[0], u_next[0], s_k, chords, jnp)
        e = point_deviations(CHORD_DEVIATION * length**2 * turn_curvature(u_k, wheelbase))  # [C + 1] metres
        d = pts[None, :, :] - q[:, None, :]  # [n_max, C + 1, 2]
        r = jnp.sqrt(jnp.einsum("npi,sij,npj->snp", d, Qs, d) + _EPS_R**2)  # [2, n_max, C + 1]
        levels = jnp.stack([jnp.ones(ids.shape[0]), p[ids]])  # [2, n_max]
        return ((r + sigma[:, None, None] * e[None, None, :]) ** 2 - keep * levels[:, :, None]).reshape(-1)

    out = []
    for name, targets, target_ids, (k1, k2) in windows:
        q = np.asarray(targets, float).reshape(-1, 2)
        ids = np.asarray(target_ids, int).reshape(-1)
        n = ids.size
        q_pad = np.concatenate([q, np.repeat(q[:1], n_max - n, axis=0)])
        ids_pad = np.concatenate([ids, np.repeat(ids[:1], n_max - n)])
        rows = np.arange(2 * n_max * (chords + 1)).reshape(2, n_max, chords + 1)[:, :n].reshape(-1)
        fn = SharedKernel(kernel, (q_pad, ids_pad), rows)
        out.append(ptr.NonconvexConstraint(name=name, fn=fn, nodes=list(range(k1, k2 + 1)), per_interval=True))
    return tuple(out)


def rendezvous_path_constraint(
    name: str,
    targets: np.ndarray,
    target_ids: np.ndarray,
    Pc: np.ndarray,
    Pe_n: np.ndarray,
    window: tuple[int, int],
    wheelbase: float,
    chords: int,
    margin: float = RENDEZVOUS_PATH_MARGIN,
) -> ptr.NonconvexConstraint:
    """The rows of the module docstring on every interval of ``window``
    (node indices ``(k1, k2)``) for one cluster (:func:`rendezvous_path_constraints` for one)."""
    return rendezvous_path_constraints([(name, targets, target_ids, window)], Pc, Pe_n, wheelbase, chords,
                                       margin)[0]


def path_levels(
    targets: np.ndarray, Pc: np.ndarray, Pe_n: np.ndarray, t: np.ndarray, X: np.ndarray, U: np.ndarray,
    window: tuple[int, int], wheelbase: float, chords: int,
) -> np.ndarray:
    """``[2, n]``: the largest guaranteed value of ``(|L^T (p - q)| + sigma e)^2``
    over the pieces of ``window`` (module docstring), per set and target, on the
    RK4 path of a plan (compare with 1 for ``P_c`` and ``gamma_e / gamma_max`` for ``P_e``)."""
    q = np.asarray(targets, float).reshape(-1, 2)
    out = np.full((2, q.shape[0]), -np.inf)
    sigma = np.array([_lipschitz(Pc), _lipschitz(Pe_n)])
    k1, k2 = window
    for k in range(k1, k2):
        s = t[k + 1] - t[k]
        pts = np.asarray(path_points(jnp.asarray(X[k]), jnp.asarray(U[k]), jnp.asarray(U[k + 1]), s, chords,
                                     wheelbase))[:, :2]
        length, kappa = piece_bounds(X[k, 3], U[k, 0], U[k + 1, 0], U[k, 1], U[k + 1, 1], s, chords, wheelbase)
        e = np.asarray(point_deviations(jnp.asarray(CHORD_DEVIATION * length**2 * kappa)))
        for m, Q in enumerate((Pc, Pe_n)):
            d = pts[None, :, :] - q[:, None, :]
            r = np.sqrt(np.einsum("npi,ij,npj->np", d, Q, d))
            out[m] = np.maximum(out[m], np.max((r + sigma[m] * e[None, :]) ** 2, axis=1))
    return out
