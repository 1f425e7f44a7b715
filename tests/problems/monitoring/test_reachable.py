"""Reachable sets (Sec. III): the SDP's constraints checked on the returned
matrices, the Lyapunov residual, the case-study numbers, and the guarantee
itself by simulation of the linear law (27)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import sqrtm

from problems.monitoring.uav import C_V, A, B


def test_decay_rate_holds(law) -> None:
    """(11): A_cl^T P_c + P_c A_cl + alpha P_c <= 0."""
    M = law.A_cl.T @ law.P_c + law.P_c @ law.A_cl + law.uav.alpha * law.P_c
    # Relative to the size of P_c's entries, in coordinates where P_c = I.
    S = np.linalg.inv(np.real(sqrtm(law.P_c)))
    assert np.max(np.linalg.eigvalsh(S @ M @ S)) <= 1e-7
    assert np.min(np.linalg.eigvalsh(law.P_c)) > 0
    assert np.all(np.real(np.linalg.eigvals(law.A_cl)) < 0)


def test_envelope_holds_on_S_c(law) -> None:
    """On S_c = {dx: dx^T P_c dx <= 1}: max |v| = sqrt(lmax(C_v Q C_v^T)) <= v_max
    and max |K dx| = sqrt(lmax(K Q K^T)) <= a_max."""
    Q = np.linalg.inv(law.P_c)
    assert np.sqrt(np.max(np.linalg.eigvalsh(C_V @ Q @ C_V.T))) <= law.uav.v_max * (1 + 1e-7)
    assert np.sqrt(np.max(np.linalg.eigvalsh(law.K @ Q @ law.K.T))) <= law.uav.a_max * (1 + 1e-7)


def test_energy_matrix_solves_the_lyapunov_equation(law) -> None:
    uav = law.uav
    residual = law.P_e @ law.A_cl + law.A_cl.T @ law.P_e + uav.Q_e + law.K.T @ uav.R_e @ law.K
    assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(uav.Q_e + law.K.T @ uav.R_e @ law.K))
    assert np.min(np.linalg.eigvalsh(law.P_e)) > 0


def test_case_study_numbers(law) -> None:
    assert law.T_rec == pytest.approx(368.4136, abs=1e-3)
    # The zero-velocity slice of R_c is a disk of radius about v_max / alpha = 1000 m.
    radii = 1 / np.sqrt(np.linalg.eigvalsh(law.P_c[:2, :2]))
    assert radii == pytest.approx([1000.0, 1000.0], rel=0.01)
    assert law.disk_radius == pytest.approx(1000.0, rel=0.01)
    assert A.shape == (4, 4) and B.shape == (4, 2)


def test_set_membership(law) -> None:
    p_m = np.array([100.0, -50.0])
    gamma = 2000.0
    r_e = np.sqrt(gamma / law.P_e[0, 0])  # R_e is a disk too (isotropic UAV)
    assert law.in_R_K(p_m, gamma, p_m + np.array([0.99 * r_e, 0.0]))
    assert not law.in_R_K(p_m, gamma, p_m + np.array([1.01 * r_e, 0.0]))
    ring = law.R_e(p_m, gamma).boundary(50)
    assert np.allclose(np.linalg.norm(ring - p_m, axis=1), r_e)


def _sample_R_K(law, gamma: float, rng: np.random.Generator, n: int, on_boundary: bool) -> np.ndarray:
    """Rendezvous offsets p_r - p_m in R_K(0, gamma): on its boundary or inside."""
    return np.array([
        law.border_point(np.zeros(2), gamma, rng.normal(size=2), 1.0 if on_boundary else rng.uniform(0.0, 1.0))
        for _ in range(n)
    ])


@pytest.mark.parametrize("gamma", [6000.0, 1500.0, 1e5])  # 1e5: R_c, not R_e, bounds R_K
def test_guarantee_by_simulation(law, gamma: float) -> None:
    """From rest at p_m, the law (27) to a rendezvous point in R_K(p_m, gamma)
    keeps |v| <= v_max and |a| <= a_max, spends at most gamma, and reaches
    V_c <= epsilon by T_rec (integrated with SciPy, not from the closed form)."""
    uav = law.uav
    rng = np.random.default_rng(7)
    offsets = np.vstack([_sample_R_K(law, gamma, rng, 12, True), _sample_R_K(law, gamma, rng, 12, False)])
    t_eval = np.linspace(0.0, law.T_rec, 2001)
    for off in offsets:
        dx0 = np.concatenate([-off, np.zeros(2)])  # x_a - (p_r, 0) with x_a = (p_m, 0)

        def rhs(t, z):
            dx = z[:4]
            u = law.K @ dx
            return np.concatenate([law.A_cl @ dx, [uav.c2 * dx[2:] @ dx[2:] + uav.c1 * u @ u]])

        sol = solve_ivp(rhs, (0.0, law.T_rec), np.concatenate([dx0, [0.0]]), t_eval=t_eval,
                        rtol=1e-10, atol=1e-9)
        dX, E = sol.y[:4].T, sol.y[4]
        speed = np.linalg.norm(dX[:, 2:], axis=1)
        accel = np.linalg.norm(dX @ law.K.T, axis=1)
        assert speed.max() <= uav.v_max * (1 + 1e-6)
        assert accel.max() <= uav.a_max * (1 + 1e-6)
        assert E[-1] <= gamma * (1 + 1e-6)
        assert law.V_c(dX[-1]) <= uav.epsilon * (1 + 1e-6)


def test_border_point_and_common_rendezvous_point(law) -> None:
    p_m, gamma = np.array([10.0, 20.0]), 3000.0
    for d in ([1.0, 0.0], [0.3, -0.8]):
        p = law.border_point(p_m, gamma, d)
        dp = np.concatenate([p - p_m, [0, 0]])
        level = max(law.V_c(dp), dp @ law.P_e @ dp / gamma)
        assert level == pytest.approx(1.0, rel=1e-9)
    # Two targets 1 km apart: the deepest common point is midway, inside both sets.
    targets = np.array([[0.0, 0.0], [1000.0, 0.0]])
    point, level = law.common_rendezvous_point(targets, 6000.0)
    np.testing.assert_allclose(point, [500.0, 0.0], atol=1e-3)
    assert level < 1 and all(law.in_R_K(q, 6000.0, point) for q in targets)
    _, far = law.common_rendezvous_point(np.array([[0.0, 0.0], [5000.0, 0.0]]), 6000.0)
    assert far > 1
