"""The curvature's restriction to free columns (``ptr.curvature.free_curvature_entries``):
a boundary-fixed state contributes no curvature, so the PSD projection cannot
turn its bilinear terms into curvature along a free input."""

from __future__ import annotations

import numpy as np

import ptr
from ptr.curvature import free_curvature_entries, psd_factor


def _problem(initial, final):
    return ptr.Problem(
        name="free_columns", nx=2, nu=1, N=3, dynamics=lambda x, u, p, c: x * 0.0 + u[0],
        guess=lambda c: ptr.Guess(X=np.zeros((4, 2)), U=np.zeros((4, 1)), s=np.ones(3), p=np.zeros(0)),
        time_mode=ptr.TimeMode.FIXED, final_time=3.0,
        initial_state=np.asarray(initial, float), final_state=np.asarray(final, float),
        convex_cost=lambda v: 0.0,
    )


def test_fixed_boundary_states_are_masked_and_free_ones_kept() -> None:
    pb = _problem([0.0, np.nan], [1.0, 1.0])
    cols = np.array([0, 1, 2])  # x0, x1, u_k
    free_i, free_n = free_curvature_entries(pb, cols, cols)
    assert free_i.shape == (3, 3, 3) and free_n.shape == (4, 3, 3)
    # interval 0 and node 0: x0 fixed, x1 (nan) free
    assert np.all(free_i[0][0] == 0) and np.all(free_i[0][:, 0] == 0)
    assert free_i[0][1, 2] == 1 and free_i[0][2, 2] == 1
    assert np.all(free_i[1:] == 1)
    # node N: both states fixed, only the input is free
    assert np.all(free_n[3][:2] == 0) and free_n[3][2, 2] == 1
    assert np.all(free_n[1:3] == 1)


def test_a_bilinear_term_through_a_fixed_state_adds_no_input_curvature() -> None:
    pb = _problem([0.0, 0.0], [np.nan, np.nan])
    cols = np.array([0, 2])  # x0 (fixed at k = 0) and u_k
    free_i, _ = free_curvature_entries(pb, cols, np.array([0]))
    H = np.array([[[0.0, 1.0], [1.0, 0.0]]] * 3)  # the Hessian of x0 * u
    R_masked = psd_factor(H * free_i)
    R_raw = psd_factor(H)
    assert np.allclose((R_masked[0].T @ R_masked[0]), 0.0)  # interval 0: x0 cannot move, nothing left
    assert (R_raw[0].T @ R_raw[0])[1, 1] > 0.4  # projecting first would have put 0.5 on u
    assert np.allclose(R_masked[1].T @ R_masked[1], R_raw[1].T @ R_raw[1])  # free intervals unchanged
