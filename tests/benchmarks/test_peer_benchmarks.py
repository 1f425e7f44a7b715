"""The peer benchmarks' own machinery: problem builders, the independent
checks, the CasADi transcription and the plots. Fast; the parts that need an
optional dependency (casadi, OpenSCvx's virtualenv) skip without it."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

import ptr
from benchmarks import peer_problems as pp
from benchmarks.openscvx_peer import OPENSCVX_ENV, OPENSCVX_VENV, openscvx_missing, openscvx_python

PEERS_JSON = Path(__file__).resolve().parents[3] / "shared" / "peers" / "openscvx-0.5.2-examples.json"
OPENSCVX_PYTHON, _ = openscvx_python()  # $PTR_OPENSCVX_PYTHON, else the project's .venv-openscvx


@pytest.mark.parametrize("name", sorted(pp.CASES))
def test_peer_problems_build_with_openscvx_shapes(name):
    case = pp.CASES[name]()
    pb = case.problem
    guess = pb.guess(pb.constant_values())
    n = {"dubins_car": 8, "brachistochrone": 2, "drone_racing": 22, "obstacle_avoidance": 6}[name]
    assert pb.N == n - 1  # OpenSCvx's N counts nodes
    assert guess.X.shape == (n, pb.nx) and guess.U.shape == (n, pb.nu)
    assert case.path(guess.X[0]).ndim == 1


@pytest.mark.skipif(not PEERS_JSON.exists(), reason="shared/peers JSON not present")
def test_peer_data_match_the_recorded_openscvx_examples():
    data = json.loads(PEERS_JSON.read_text())
    np.testing.assert_allclose(pp.A_OBS, data["obstacle_avoidance"]["A_obs"], rtol=0, atol=0)
    np.testing.assert_allclose(pp.OBS_CENTERS, data["obstacle_avoidance"]["centers"])
    np.testing.assert_allclose(pp.GATES, data["dr_double_integrator"]["gate_centers_shifted"], atol=1e-12)
    racing = pp.drone_racing().problem
    g = racing.guess(racing.constant_values())
    np.testing.assert_allclose(g.X[:, :3], data["dr_double_integrator"]["position_guess"], atol=1e-3)
    dub = pp.dubins_car().problem
    gd = dub.guess(dub.constant_values())
    np.testing.assert_allclose(gd.X, np.array(data["dubins_car"]["x_guess"])[:, :3], atol=1e-12)
    lo, hi = dub.s_bounds
    assert math.isclose(lo * dub.N, data["dubins_car"]["u_min"][2])
    assert math.isclose(hi * dub.N, data["dubins_car"]["u_max"][2])


def test_true_defect_is_zero_on_an_exact_first_order_hold_flight():
    # double integrator, u linear on each interval: the exact flow is a cubic in t
    f = lambda x, u: np.array([x[1], u[0]])  # noqa: E731
    t = np.array([0.0, 0.5, 1.5])
    U = np.array([[1.0], [-2.0], [0.5]])
    X = [np.array([0.3, -0.2])]
    for k in range(2):
        h, u0, u1 = t[k + 1] - t[k], U[k, 0], U[k + 1, 0]
        x, v = X[-1]
        X.append(np.array([x + v * h + u0 * h**2 / 3 + u1 * h**2 / 6, v + 0.5 * h * (u0 + u1)]))
    X = np.array(X)
    d = pp.true_defect(f, t, X, U)
    assert d["multiple_shooting"] < 1e-12 and d["single_shooting"] < 1e-12
    # the same nodes under OpenSCvx 0.5.2's input slope n / (n - 1) are off
    assert pp.true_defect(f, t, X, U, slope=1.5)["multiple_shooting"] > 1e-2
    X2 = X.copy()
    X2[2, 0] += 1e-3
    assert math.isclose(pp.true_defect(f, t, X2, U)["multiple_shooting"], 1e-3, rel_tol=1e-6)


def test_path_violation_sees_an_obstacle_crossed_between_the_nodes():
    case = pp.dubins_car()
    # straight through the obstacle at (-2.01, 0): nodes outside it, the segment inside
    t = np.array([0.0, 1.0])
    X = np.array([[-2.01, -1.5, 0.0], [-2.01, 1.5, 0.0]])
    U = np.array([[3.0, 0.0], [3.0, 0.0]])
    assert pp.path_violation(case.f_np, case.path, t, X, U) > 0.9


@pytest.mark.skipif(importlib.util.find_spec("casadi") is None, reason="casadi not installed")
def test_ipopt_transcription_solves_min_energy_to_its_optimum():
    from benchmarks import ipopt_peer

    spec = ipopt_peer.toy_specs()["min_energy_double_integrator"]()
    r = ipopt_peer.run_ipopt(spec)
    assert r["success"]
    assert r["cost"] == pytest.approx(12.0, rel=1e-8)
    assert r["max_violation"] < 1e-8 and r["true_defect"] < 1e-10


def test_convergence_plot_writes_a_png(tmp_path):
    from benchmarks.convergence_plots import plot

    problem = ptr.get("min_energy_double_integrator")(N=10)
    result = ptr.Solver(problem, ptr.Settings(verbose=False)).solve()
    path = tmp_path / "min_energy.png"
    plot(result, "min energy", path)
    assert path.stat().st_size > 1000


def test_bar_chart_skips_missing_values_and_writes_a_png(tmp_path):
    from benchmarks._results import bar_chart

    path = tmp_path / "bars.png"
    bar_chart(path, "t", ["a", "b"], [("s", {"x": [1.0, None], "y": [float("nan"), 2.0]}, True),
                                      ("n", {"x": [3, 4]}, False)])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_backends_benchmark_runs_clarabel_both_ways_and_writes_json_and_png(tmp_path):
    """The direct rows and the all-CVXPY path, side by side, agree on the optimum."""
    from benchmarks.backends import main

    out = tmp_path / "backends.json"
    main(["--cases", "min_energy_double_integrator", "--repeats", "1", "--out", str(out)])
    rows = {r["backend"]: r for r in json.loads(out.read_text())["rows"]}
    assert rows["CLARABEL"]["status"] == rows["CLARABEL cvxpy"]["status"] == "converged"
    assert rows["CLARABEL"]["cost"] == pytest.approx(rows["CLARABEL cvxpy"]["cost"], rel=1e-9)
    assert rows["CLARABEL"]["cost"] == pytest.approx(12.0, rel=1e-6)
    assert out.with_suffix(".png").stat().st_size > 1000


@pytest.mark.slow
def test_ptr_solves_openscvx_dubins_car_to_the_straight_line():
    case = pp.dubins_car()
    r = ptr.Solver(case.problem, case.settings).solve()
    assert r.converged and r.tf == pytest.approx(0.4, rel=1e-6)
    assert pp.true_defect(case.f_np, r.t, r.X, r.U)["multiple_shooting"] < 1e-8


def test_the_openscvx_interpreter_is_the_option_else_the_variable_else_the_projects_venv():
    env = {OPENSCVX_ENV: "/env/bin/python"}
    assert openscvx_python("/opt/bin/python", env) == (Path("/opt/bin/python"), "--openscvx-python")
    assert openscvx_python(None, env) == (Path("/env/bin/python"), f"${OPENSCVX_ENV}")
    assert openscvx_python(None, {}) == (OPENSCVX_VENV / "bin" / "python", "the default")
    assert OPENSCVX_VENV == Path(__file__).resolve().parents[2] / ".venv-openscvx"


def test_a_missing_openscvx_interpreter_is_one_message_saying_how_to_set_it_up(tmp_path, monkeypatch, capsys):
    from benchmarks.openscvx_peer import main

    monkeypatch.setenv(OPENSCVX_ENV, str(tmp_path / "nowhere" / "python"))
    out = tmp_path / "peer.json"
    assert main(["--cases", "brachistochrone", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and captured.out == ""
    assert f"{tmp_path / 'nowhere' / 'python'} does not exist (from ${OPENSCVX_ENV})" in lines[0]
    assert "bash scripts/openscvx-venv" in lines[0] and "--ptr-only" in lines[0]
    assert not out.exists()  # stopped before running anything


def test_an_interpreter_without_openscvx_is_refused(tmp_path):
    import sys

    assert openscvx_missing(tmp_path / "absent") == f"{tmp_path / 'absent'} does not exist"
    if importlib.util.find_spec("openscvx") is None:  # the project's own environment never has it
        assert openscvx_missing(Path(sys.executable)) == f"{sys.executable} has no openscvx package"


@pytest.mark.slow
@pytest.mark.skipif(openscvx_missing(OPENSCVX_PYTHON) is not None, reason="no OpenSCvx 0.5.2 virtualenv "
                    "(bash scripts/openscvx-venv, or PTR_OPENSCVX_PYTHON)")
def test_openscvx_runner_returns_json():
    import subprocess

    runner = Path(__file__).resolve().parents[2] / "benchmarks" / "openscvx_runner.py"
    out = subprocess.run([str(OPENSCVX_PYTHON), str(runner), "brachistochrone", "--cold"], capture_output=True,
                         text=True, check=True)
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["converged"] and len(d["X"]) == 2
