"""The zoo's certificates, checked independently of PTR: closed forms against literature
values and against other methods, and the recorded numbers of ``problems/zoo.py``
re-derived (the cheap ones here, the IPOPT, LP-bisection and convexification ones
under ``-m slow``)."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from benchmarks import zoo_certify as zc
from problems import (
    brachistochrone_variants,
    bryson_denham_bounds,
    disk_detour,
    dubins,
    integrator_chain,
    linear_quadratic,
    zermelo,
)
from problems.zoo import CASES, LQ_CASES, RECORDED, by_name

needs_casadi = pytest.mark.skipif(importlib.util.find_spec("casadi") is None, reason="needs casadi (the peers extra)")


# -- closed forms ------------------------------------------------------------------------------------------------

def test_cycloid_matches_the_classic_value_and_the_free_end_is_the_best_fixed_end() -> None:
    from scipy.optimize import minimize_scalar

    assert brachistochrone_variants.optimal_time((10.0, -5.0), g=9.80665) == pytest.approx(1.801603, abs=1e-6)
    # free end on x = 5: no fixed end point on that line is faster, and the best one is as fast
    best = minimize_scalar(lambda y: brachistochrone_variants.optimal_time((5.0, y)), bounds=(-8.0, -0.2),
                           method="bounded", options={"xatol": 1e-10})
    assert best.fun == pytest.approx(brachistochrone_variants.optimal_time((5.0, None)), rel=1e-9)
    assert best.x == pytest.approx(-2 * 5.0 / math.pi, rel=1e-4)  # the bottom of the cycloid, depth 2 r


def test_bryson_denham_branches_meet() -> None:
    f = bryson_denham_bounds.optimal_cost
    assert f(1.0 / 9.0) == pytest.approx(4.0)
    assert f(1.0 / 6.0) == pytest.approx(4.0 / (9.0 / 6.0))
    assert f(1.0 / 6.0 + 1e-12) == pytest.approx(f(1.0 / 6.0 - 1e-12), rel=1e-9)
    assert f(0.25 - 1e-12) == pytest.approx(2.0, rel=1e-9)
    assert f(0.3) == 2.0


def test_zermelo_closed_forms() -> None:
    from scipy.integrate import solve_ivp

    assert zermelo.constant_current_time((0, 0), (4, 3), (-0.4, 0.3)) == pytest.approx(6.781790, abs=1e-6)
    # Bryson & Ho's closed-form path is the solution of the extremal's equations
    shear, th0 = 0.25, -0.4
    T = 3.0
    sol = solve_ivp(lambda t, z: [math.cos(z[2]) - shear * z[1], math.sin(z[2]), shear * math.cos(z[2]) ** 2],
                    (0.0, T), [0.0, 0.0, th0], rtol=1e-12, atol=1e-12)
    th_T = sol.y[2, -1]
    assert math.tan(th_T) - math.tan(th0) == pytest.approx(shear * T, rel=1e-9)
    np.testing.assert_allclose(zermelo.shear_path(th0, th_T, shear, (0.0, 0.0)), sol.y[:2, -1], atol=1e-9)


def test_recorded_shear_optimum_by_the_closed_form_path() -> None:
    from scipy.optimize import fsolve

    th0, thf = fsolve(lambda z: zermelo.shear_path(z[0], z[1], 0.25, (0.0, 0.0)) - np.array([6.0, 2.0]), [-0.5, 0.9],
                      xtol=1e-13)
    assert (math.tan(thf) - math.tan(th0)) / 0.25 == pytest.approx(RECORDED["zermelo_shear_continuous"], rel=1e-8)


def test_dubins_words_on_known_paths() -> None:
    assert dubins.optimal_time((0, 0, 0), (4, 0, 0)) == pytest.approx(4.0, abs=1e-9)
    assert dubins.optimal_time((0, 0, 0), (0, 2, math.pi)) == pytest.approx(math.pi, abs=1e-9)  # a half circle
    length, word, segments = dubins.dubins_length((0, 0, 0), (4, 3, math.pi), 1.0)
    end = dubins._follow(np.zeros(3), word, segments, 1.0)
    np.testing.assert_allclose(end[:2], [4, 3], atol=1e-9)
    assert math.cos(end[2] - math.pi) == pytest.approx(1.0)
    assert length >= math.hypot(4, 3)


def test_disk_detour_against_a_numerically_shortest_polyline() -> None:
    from scipy.optimize import minimize

    a, b, o, R = np.array([0.0, 0.0]), np.array([10.0, 0.0]), np.array([5.0, 0.3]), 2.0
    K = 80
    t = np.linspace(0, 1, K + 2)[1:-1]
    start = np.stack([10 * t, -2.5 * np.sin(np.pi * t)], axis=1).ravel()

    def length(z):
        P = np.vstack([a, z.reshape(K, 2), b])
        return np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1))

    def outside(z):  # every waypoint and every segment midpoint outside the disk
        P = np.vstack([a, z.reshape(K, 2), b])
        M = 0.5 * (P[1:] + P[:-1])
        return np.concatenate([np.sum((P - o) ** 2, axis=1), np.sum((M - o) ** 2, axis=1)]) - R**2

    res = minimize(length, start, constraints=[{"type": "ineq", "fun": outside}], method="SLSQP",
                   options={"maxiter": 500, "ftol": 1e-12})
    exact = disk_detour.optimal_time(a, b, o, R)
    assert res.fun == pytest.approx(exact, rel=2e-4)  # the polyline cuts the arc's chords a little
    assert disk_detour.optimal_time(a, b, (5.0, 3.0), 2.0) == pytest.approx(10.0)  # the line misses the disk


def test_lq_closed_forms_match_the_qp_on_a_fine_mesh() -> None:
    for kw in LQ_CASES.values():
        args = (kw["A"], ((0.0,), (1.0,)), kw["Q"], ((1.0,),), kw["x0"], kw["xf"], kw["T"])
        assert zc.linear_qp(*args, 2000) == pytest.approx(linear_quadratic.optimal_cost(*args), rel=1e-6)


def test_bang_bang_switch_times() -> None:
    assert zc.chain_switch_times((1.0, 0.0))[0] == pytest.approx(2.0, abs=1e-10)
    assert zc.chain_switch_times((1.0, 1.0))[0] == pytest.approx(1.0 + math.sqrt(6.0), abs=1e-10)
    assert zc.chain_switch_times((1.0, 0.0, 0.0))[0] == pytest.approx(integrator_chain.optimal_time((1, 0, 0)))
    assert zc.chain_switch_times((1.0, 1.0, 0.0))[0] == pytest.approx(RECORDED["triple_moving"], rel=1e-9)


def test_rk4_is_exact_for_a_chain_under_a_linear_input() -> None:
    """The argument that a per-interval mesh reaches the continuous optimum exactly."""
    A, B = zc.chain_matrices(3)
    h, x, u0, u1 = 0.7, np.array([0.3, -1.2, 0.5]), 1.0, -1.0
    Ad, Bm, Bp = zc.foh_matrices(A, B, h)
    exact = Ad @ x + (Bm * u0 + Bp * u1)[:, 0]
    y, steps = x.copy(), 10
    dt = h / steps
    f = lambda t, y: A @ y + B[:, 0] * (u0 + (u1 - u0) * t / h)  # noqa: E731
    for i in range(steps):
        t = i * dt
        k1 = f(t, y)
        k2 = f(t + dt / 2, y + dt / 2 * k1)
        k3 = f(t + dt / 2, y + dt / 2 * k2)
        k4 = f(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(y, exact, atol=1e-14)


# -- recorded discrete optima: the cheap re-derivations -------------------------------------------------------------

@pytest.mark.parametrize("name", [c.name for c in CASES if c.family in ("zoo_bryson_denham", "zoo_linear_quadratic")])
def test_recorded_qp_optimum(name: str) -> None:
    case = by_name(name)
    kw = dict(case.kwargs)
    if case.family == "zoo_bryson_denham":
        value = zc.linear_qp([[0, 1], [0, 0]], [[0], [1]], np.zeros((2, 2)), [[0.5]], [0, 1], [0, -1], 1.0, 40,
                             x_hi=np.array([kw["l"], np.inf]))
    else:
        value = zc.linear_qp(kw["A"], ((0.0,), (1.0,)), kw["Q"], ((1.0,),), kw["x0"], kw["xf"], kw["T"], 40)
    assert value == pytest.approx(case.optimum, rel=1e-7)
    assert case.relative_error(case.continuous) < 1e-3  # the discretization error is on record, and small


def test_hypersensitive_boundary_value_problem() -> None:
    assert zc.hypersensitive_bvp(10.0, 1.0, 1.5) == pytest.approx(RECORDED["hypersensitive"][1], rel=1e-7)


# -- the expensive re-derivations ------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", [c.name for c in CASES if c.family == "zoo_integrator_chain"
                                  and c.kwargs.get("time_mode") is None])
def test_recorded_lp_optimum(name: str) -> None:
    case = by_name(name)
    start = np.asarray(case.kwargs["start"], float)
    A, B = zc.chain_matrices(start.size)
    lo = hi = None
    if case.kwargs.get("v_max") is not None:
        lo, hi = np.full(start.size, -np.inf), np.full(start.size, np.inf)
        lo[1], hi[1] = -case.kwargs["v_max"], case.kwargs["v_max"]
    assert zc.linear_min_time(A, B, start, np.zeros(start.size), 1.0, 40, lo, hi) == pytest.approx(case.optimum,
                                                                                                    rel=1e-8)
    fine = zc.linear_min_time(A, B, start, np.zeros(start.size), 1.0, 400, lo, hi)
    assert fine == pytest.approx(case.continuous, rel=2e-5)  # the fine mesh approaches the closed form


@pytest.mark.slow
@needs_casadi
@pytest.mark.parametrize("name", [c.name for c in CASES if "IPOPT" in c.certificate])
def test_recorded_ipopt_optimum(name: str) -> None:
    case = by_name(name)
    found = zc.ipopt_optimum(case.family, dict(case.kwargs))
    assert found["succeeded"] >= 2
    assert found["optimum"] == pytest.approx(case.optimum, rel=1e-6)


@pytest.mark.slow
def test_lossless_convexification_of_the_descent() -> None:
    """At IPOPT's optimal t_f, the convexified problem (another discretization, another method) needs the same
    fuel within 0.05 %, and is lossless there."""
    fuel, slack = zc.lossless_descent_fuel((2000.0, 500.0, 1500.0), (-60.0, 10.0, -50.0), zc.DESCENT_TF, 200)
    assert slack < 1e-4
    assert fuel == pytest.approx(RECORDED["descent"][1], rel=5e-4)


@pytest.mark.slow
def test_linear_tangent_shooting() -> None:
    from problems.linear_tangent import G_MOON

    T, _, _ = zc.linear_tangent(3 * G_MOON, 15e3, 1680.0, G_MOON)
    assert T == pytest.approx(RECORDED["tangent"][1], rel=1e-8)


@pytest.mark.slow
def test_shear_zermelo_shooting() -> None:
    T, _ = zc.shear_zermelo((0.0, 0.0), (6.0, 2.0), 0.25)
    assert T == pytest.approx(RECORDED["zermelo_shear_continuous"], rel=1e-8)


# -- the benchmark's own machinery ---------------------------------------------------------------------------------

def test_zoo_benchmark_row_and_table(tmp_path) -> None:
    """One cheap case through ``benchmarks.zoo``: the row's numbers and the markdown table."""
    from benchmarks import zoo as bench

    row = bench.run_case(by_name("bryson_denham_l0p3"), repeats=1)
    assert row["status"] == "converged" and row["passes"]
    assert row["cost"] == pytest.approx(2.0, rel=1e-9) and row["relative_error"] < 1e-9
    failing = {**row, "case": "made_up", "status": "max_iterations", "passes": False}
    text = bench.markdown([row, failing])
    assert row["defect"] <= 1e-6
    assert "| bryson_denham_l0p3 | converged |" in text and "| made_up | max_iterations |" in text
    assert "1 of 2 pass" in text


def test_constraint_check_catches_a_violation() -> None:
    """The independent constraint check is not vacuous: a trajectory pushed over a bound is reported."""
    import ptr
    from benchmarks.zoo_checks import constraint_violations

    case = by_name("bryson_denham_l1_9")
    problem = case.problem()
    g = problem.guess(problem.constant_values())  # the unconstrained parabola: x reaches 1/4 > 1/9
    fake = ptr.Result(status=ptr.Status.CONVERGED, message="", X=g.X, U=g.U, s=g.s, p=g.p, extra={},
                      t=np.concatenate([[0.0], np.cumsum(g.s)]), cost=0.0, iterations=0, history=(), timings={},
                      defect=0.0, violation=0.0)
    worst = constraint_violations(problem, fake)
    assert worst["x_bounds"] == pytest.approx(0.25 - 1.0 / 9.0, rel=1e-6)
    assert worst["initial_state"] == 0.0 and worst["final_state"] == 0.0
