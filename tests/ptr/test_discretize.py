"""FOH discretization (eq. 22-23) against closed forms and finite differences."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import expm

import ptr  # noqa: F401  (64-bit JAX)
from ptr.discretize import make_discretizer

A_LTI = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 1.0], [0.5, 0.0, -1.0]])
B_LTI = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])


def lti(x, u, p, c):
    return jnp.asarray(A_LTI) @ x + jnp.asarray(B_LTI) @ u


def exact_foh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact FOH discretization from the exponential of the augmented matrix.

    With u(t) = u0 + (u1 - u0) t / h: z = (x, u0, du) and
    [[A, B, B/h... ]] -- we use the standard block form
    M = [[A, B, 0], [0, 0, I/h], [0, 0, 0]] acting on (x, u, du_rate).
    """
    nx, nu = B.shape
    M = np.zeros((nx + 2 * nu, nx + 2 * nu))
    M[:nx, :nx] = A
    M[:nx, nx : nx + nu] = B
    M[nx : nx + nu, nx + nu :] = np.eye(nu)
    E = expm(M * h)
    Ad = E[:nx, :nx]
    G1 = E[:nx, nx : nx + nu]  # integral of exp(A(h - s)) B ds
    G2 = E[:nx, nx + nu :]  # integral of exp(A(h - s)) B s ds
    B_plus = G2 / h
    B_minus = G1 - B_plus
    return Ad, B_minus, B_plus


@pytest.mark.parametrize("h", [0.05, 0.4, 1.3])
def test_lti_matches_expm(h: float) -> None:
    N = 4
    disc = make_discretizer(lti, substeps=200)  # RK4 error ~ (h / 200)^4: far below the tolerance
    rng = np.random.default_rng(0)
    X = rng.normal(size=(N + 1, 3))
    U = rng.normal(size=(N + 1, 2))
    s = np.full(N, h)
    d = disc(X, U, s, np.zeros(0), {})
    Ad, Bm, Bp = exact_foh(A_LTI, B_LTI, h)
    for k in range(N):
        np.testing.assert_allclose(d.A[k], Ad, rtol=0, atol=1e-9)
        np.testing.assert_allclose(d.B_minus[k], Bm, rtol=0, atol=1e-9)
        np.testing.assert_allclose(d.B_plus[k], Bp, rtol=0, atol=1e-9)
        x_exact = Ad @ X[k] + Bm @ U[k] + Bp @ U[k + 1]
        np.testing.assert_allclose(d.x_next[k], x_exact, atol=1e-9)
        # The affine model reproduces the propagated state at the reference.
        model = d.A[k] @ X[k] + d.B_minus[k] @ U[k] + d.B_plus[k] @ U[k + 1] + d.S[k] * s[k] + d.w[k]
        np.testing.assert_allclose(model, d.x_next[k], atol=1e-12)
    np.testing.assert_allclose(d.defect, d.x_next - X[1:], atol=0)


def test_lti_dilation_sensitivity_is_dx_dt_at_the_end() -> None:
    """S_k = d x_{k+1} / d s_k; for LTI it is the derivative of the exact map in h."""
    h, dh = 0.7, 1e-6
    disc = make_discretizer(lti, substeps=40)
    X = np.array([[1.0, -0.5, 0.2], [0.0, 0.0, 0.0]])
    U = np.array([[0.3, -0.1], [0.8, 0.4]])
    d = disc(X, U, np.array([h]), np.zeros(0), {})

    def end(hh: float) -> np.ndarray:
        Ad, Bm, Bp = exact_foh(A_LTI, B_LTI, hh)
        return Ad @ X[0] + Bm @ U[0] + Bp @ U[1]

    fd = (end(h + dh) - end(h - dh)) / (2 * dh)
    np.testing.assert_allclose(d.S[0], fd, atol=1e-7)


def pendulum_with_param(x, u, p, c):
    """A nonlinear system with a static parameter and a runtime constant."""
    return jnp.array([x[1], -p[0] * jnp.sin(x[0]) - c["damping"] * x[1] ** 3 + u[0] * jnp.cos(x[0])])


def test_nonlinear_jacobians_match_finite_differences() -> None:
    N, substeps = 3, 20
    disc = make_discretizer(pendulum_with_param, substeps)
    rng = np.random.default_rng(1)
    X = rng.normal(size=(N + 1, 2))
    U = rng.normal(size=(N + 1, 1))
    s = np.array([0.3, 0.5, 0.8])
    p = np.array([9.81])
    c = {"damping": jnp.asarray(0.2)}
    d = disc(X, U, s, p, c)

    def x_next(Xp, Up, sp, pp) -> np.ndarray:
        return np.asarray(disc(Xp, Up, sp, pp, c).x_next)

    eps = 1e-6
    for k in range(N):
        for j in range(2):
            e = np.zeros_like(X)
            e[k, j] = eps
            fd = (x_next(X + e, U, s, p) - x_next(X - e, U, s, p))[k] / (2 * eps)
            np.testing.assert_allclose(d.A[k][:, j], fd, atol=1e-7)
        for node, B in ((k, d.B_minus[k]), (k + 1, d.B_plus[k])):
            e = np.zeros_like(U)
            e[node, 0] = eps
            fd = (x_next(X, U + e, s, p) - x_next(X, U - e, s, p))[k] / (2 * eps)
            np.testing.assert_allclose(B[:, 0], fd, atol=1e-7)
        e = np.zeros_like(s)
        e[k] = eps
        fd = (x_next(X, U, s + e, p) - x_next(X, U, s - e, p))[k] / (2 * eps)
        np.testing.assert_allclose(d.S[k], fd, atol=1e-7)
        fd = (x_next(X, U, s, p + eps) - x_next(X, U, s, p - eps))[k] / (2 * eps)
        np.testing.assert_allclose(d.F[k][:, 0], fd, atol=1e-7)


def test_rk4_converges_to_the_true_flow() -> None:
    """With more substeps the flow of a nonlinear system approaches a tight SciPy solve."""
    from scipy.integrate import solve_ivp

    x0, u0, u1, h, p = np.array([1.0, 0.0]), np.array([0.5]), np.array([-0.5]), 1.2, np.array([9.81])
    c = {"damping": 0.2}

    def rhs(t, x):
        u = u0 + (u1 - u0) * t / h
        return np.asarray(pendulum_with_param(jnp.asarray(x), jnp.asarray(u), p, c))

    truth = solve_ivp(rhs, (0, h), x0, rtol=1e-12, atol=1e-12, method="DOP853").y[:, -1]
    errors = []
    for substeps in (20, 40, 80):
        d = make_discretizer(pendulum_with_param, substeps)(
            np.stack([x0, x0]), np.stack([u0, u1]), np.array([h]), p, {"damping": jnp.asarray(0.2)}
        )
        errors.append(np.max(np.abs(np.asarray(d.x_next[0]) - truth)))
    assert errors[2] < 1e-6
    # Fourth order: doubling the substeps divides the error by about 16.
    assert errors[0] / errors[1] > 10 and errors[1] / errors[2] > 10
