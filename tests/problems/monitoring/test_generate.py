"""Random scenarios (``problems.monitoring.generate``): every draw passes the
loader, a seed always gives the same scenario, the reference-like draw is
unchanged, and the broad draws cover the shapes of the module docstring over
the test seeds (``TEST_SEEDS``; the first 40 in CI, all with ``-m slow``)."""

from __future__ import annotations

import itertools
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from problems.monitoring.generate import (
    BENCHMARK_SEEDS,
    TEST_SEEDS,
    main,
    random_scenario,
    random_scenario_data,
    to_toml,
)
from problems.monitoring.scenario import Scenario, ScenarioError, load_scenario, parse_scenario


def test_seed_ranges_are_disjoint() -> None:
    assert not set(TEST_SEEDS) & set(BENCHMARK_SEEDS)
    assert len(BENCHMARK_SEEDS) >= 100 and len(TEST_SEEDS) >= 100


@pytest.mark.parametrize("style", ["broad", "reference"])
def test_a_seed_gives_the_same_scenario_and_its_toml_loads_back(style: str, tmp_path: Path) -> None:
    for seed in (TEST_SEEDS[3], TEST_SEEDS[17]):
        first, data = random_scenario(seed, style=style)
        again, data_again = random_scenario(seed, style=style)
        assert data == data_again
        path = tmp_path / f"{style}-{seed}.toml"
        path.write_text(to_toml(data))
        assert tomllib.loads(path.read_text()) == {k: v for k, v in data.items() if v != []}  # no [[obstacles]]
        loaded = load_scenario(path)
        np.testing.assert_array_equal(loaded.targets, first.targets)
        np.testing.assert_array_equal(loaded.ugv_start, again.ugv_start)
        assert loaded.N == first.N and loaded.T0 == first.T0


def test_styles_and_seeds_draw_different_scenarios() -> None:
    broad = random_scenario_data(5)
    assert broad != random_scenario_data(6)
    assert broad != random_scenario_data(5, style="reference")
    assert broad != random_scenario_data(5, attempt=1)


def test_reference_style_is_the_old_draw() -> None:
    # seeds 1 and 2 of the old generator (tests/problems/monitoring/test_other_scenarios.py)
    for seed, clusters, obstacles, N in ((1, 4, 3, 28), (2, 6, 0, 36)):
        scenario, data = random_scenario(seed, style="reference")
        assert (len(scenario.clusters), len(scenario.obstacles), scenario.N) == (clusters, obstacles, N)
        assert scenario.T0 == 0.0 and scenario.ugv_start.tolist() == [0.0, 0.0, 0.0, 0.0]
        assert data["name"] == f"random-{seed}"
        xs = [c.targets[:, 0].mean() for c in scenario.clusters]
        assert xs == sorted(xs)


def test_unknown_style_and_negative_seed_are_refused() -> None:
    with pytest.raises(ValueError, match="style = 'wild'"):
        random_scenario(1, style="wild")
    with pytest.raises(ValueError, match="seed = -1"):
        random_scenario(-1)


def test_generate_command_writes_a_loadable_file(tmp_path: Path, capsys) -> None:
    out = tmp_path / "s.toml"
    assert main(["--seed", "7", "--out", str(out)]) == 0
    assert load_scenario(out).name == "broad-7"
    assert main(["--seed", "7", "--style", "reference", "--out", str(out)]) == 0
    assert load_scenario(out).name == "random-7"
    with pytest.raises(SystemExit):
        main(["--seed", "-3", "--out", str(out)])
    assert "--seed -3" in capsys.readouterr().err


def test_sweep_defaults_to_the_benchmark_seeds_broad_style() -> None:
    from problems.monitoring.cli import _parser

    args = _parser().parse_args(["sweep"])
    assert (args.seed, args.count, args.style) == (BENCHMARK_SEEDS.start, len(BENCHMARK_SEEDS), "broad")
    assert list(range(args.seed, args.seed + args.count)) == list(BENCHMARK_SEEDS)


# -- what the broad draws cover ------------------------------------------------------------------------------------

def _waypoints(s: Scenario) -> np.ndarray:
    """Start, the clusters' target means, final."""
    return np.vstack([s.ugv_start[:2], *[c.targets.mean(axis=0) for c in s.clusters], s.ugv_final[:2]])


def _segment_hits(ob, a: np.ndarray, b: np.ndarray) -> bool:
    f = np.linspace(0.0, 1.0, 400)[:, None]
    return bool(np.min(ob.level(a + f * (b - a))) < 1.0)


def _draws(seeds) -> list[tuple[Scenario, dict]]:
    return [random_scenario(seed) for seed in seeds]


@pytest.fixture(scope="module", params=[
    pytest.param(TEST_SEEDS[:40], id="first-40-test-seeds"),
    pytest.param(TEST_SEEDS, id="all-test-seeds", marks=pytest.mark.slow),
])
def draws(request) -> list[tuple[Scenario, dict]]:
    return _draws(request.param)


def test_every_draw_passes_the_loader_again(draws) -> None:
    for scenario, data in draws:
        again = parse_scenario(data)  # the data returned is the data validated
        assert again.N == scenario.N and len(again.clusters) == len(scenario.clusters)
        assert data["format"] == "ptr-mission-scenario/1"


def test_routes_wander(draws) -> None:
    turns, hops, unsorted = [], [], 0
    for s, _ in draws:
        w = _waypoints(s)
        d = np.diff(w, axis=0)
        ang = np.arctan2(d[:, 1], d[:, 0])
        turns += [abs(math.remainder(b - a, 2 * math.pi)) for a, b in itertools.pairwise(ang)]
        centres = w[1:-1]
        hops += list(np.linalg.norm(np.diff(centres, axis=0), axis=1))
        unsorted += bool(np.any(np.diff(centres[:, 0]) < 0))
    turns, hops = np.degrees(turns), np.array(hops)
    assert np.mean(turns > 45.0) > 0.3 and np.max(turns) > 100.0  # direction changes, some sharp
    assert unsorted > len(draws) / 3  # not in order along the x axis
    # consecutive clusters 5-9 km apart, some short hops of ~3 km (target means: +-500 m of the centres)
    assert np.mean((hops > 4500.0) & (hops < 9500.0)) > 0.6
    assert np.any((hops > 2000.0) & (hops < 4000.0))
    assert np.min(hops) > 1500.0
    counts = {len(s.clusters) for s, _ in draws}
    assert counts == {2, 3, 4, 5, 6}


def test_start_and_final_states_vary(draws) -> None:
    start = np.array([s.ugv_start for s, _ in draws])
    final = np.array([s.ugv_final for s, _ in draws])
    v_max = np.array([s.ugv_v_max for s, _ in draws])
    for states in (start, final):
        assert np.min(states[:, 2]) < -2.5 and np.max(states[:, 2]) > 2.5  # headings across (-pi, pi)
        assert np.all(np.abs(states[:, 2]) <= math.pi + 1e-4)  # rounded to 4 decimals
        assert np.any(states[:, 3] == 0.0) and np.any(states[:, 3] > 0.8 * v_max)
        assert np.all((states[:, 3] >= 0.0) & (states[:, 3] <= v_max))
    assert np.any(np.linalg.norm(start[:, :2], axis=1) > 1000.0)  # not always at the origin
    assert np.any(np.linalg.norm(final[:, :2] - start[:, :2], axis=1) < 1.0)  # round trips


def test_time_mesh_and_windows_vary(draws) -> None:
    T0 = np.array([s.T0 for s, _ in draws])
    assert np.any(T0 == 0.0) and np.mean(T0 != 0.0) > 0.25
    N = np.array([s.N for s, _ in draws])
    assert np.all((N >= 20) & (N <= 60)) and N.min() <= 24 and N.max() >= 55
    assert {s.window_nodes for s, _ in draws} == {2, 3, 4}
    explicit = [s for s, _ in draws if s.clusters[0].window is not None]
    assert 0.1 * len(draws) < len(explicit) < 0.6 * len(draws)
    for s in explicit:
        assert all(c.window[1] - c.window[0] + 1 >= s.window_nodes for c in s.clusters)
    # route length per transit interval: coarse (over 1.3 km) and fine (under 500 m) meshes
    spacing = []
    for s, _ in draws:
        length = np.sum(np.linalg.norm(np.diff(_waypoints(s), axis=0), axis=1))
        spacing.append(length / (s.N - len(s.clusters) * (s.window_nodes - 1)))
    assert np.min(spacing) < 500.0 and np.max(spacing) > 1300.0


def _boundary(ob, n: int = 2000) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    c, s = math.cos(ob.angle), math.sin(ob.angle)
    x, y = ob.semi_axes[0] * np.cos(t), ob.semi_axes[1] * np.sin(t)
    return ob.center + np.column_stack([c * x - s * y, s * x + c * y])


def _distance_to_ellipse(ob, points: np.ndarray) -> float:
    """Smallest distance from ``points`` to the ellipse's boundary (sampled at 2000 points: within 0.5 m)."""
    edge = _boundary(ob)
    return float(np.min(np.linalg.norm(np.atleast_2d(points)[:, None] - edge[None], axis=2)))


def test_obstacles_vary_and_keep_clear_of_the_mission(draws) -> None:
    counts = [len(s.obstacles) for s, _ in draws]
    assert set(counts) == {0, 1, 2, 3, 4}
    axes = np.array([ob.semi_axes for s, _ in draws for ob in s.obstacles])
    aspect = axes.max(axis=1) / axes.min(axis=1)
    assert np.all((axes >= 299.9) & (axes <= 1300.1))
    assert aspect.max() > 3.0 and aspect.max() <= 3.5 + 1e-3 and aspect.min() < 1.3
    angles = np.degrees([ob.angle for s, _ in draws for ob in s.obstacles])
    assert angles.min() < -60.0 and angles.max() > 60.0
    across = 0
    for s, _ in draws:
        w = _waypoints(s)
        for ob in s.obstacles:
            across += any(_segment_hits(ob, a, b) for a, b in itertools.pairwise(w))
            # clear of the targets by 400 m, of the start and final positions by 500 m (rounding: 0.2 m)
            assert np.all(ob.level(s.targets) > 1.0) and _distance_to_ellipse(ob, s.targets) > 399.8
            ends = np.array([s.ugv_start[:2], s.ugv_final[:2]])
            assert np.all(ob.level(ends) > 1.0) and _distance_to_ellipse(ob, ends) > 499.8
        for a, b in itertools.combinations(s.obstacles, 2):  # apart from each other
            assert _distance_to_ellipse(a, _boundary(b, 360)) > 299.0 and np.all(a.level(_boundary(b)) > 1.0)
    assert across > 0.2 * sum(counts)  # obstacles that sit across the straight line between waypoints


def test_targets_and_vehicles_vary(draws) -> None:
    per_cluster = [len(c.target_ids) for s, _ in draws for c in s.clusters]
    assert set(per_cluster) == {1, 2, 3, 4, 5}
    for s, _ in draws:
        for c in s.clusters:
            assert len(c.target_ids) <= s.uav_count
            spread = np.linalg.norm(c.targets[:, None] - c.targets[None], axis=2)
            assert spread.max() <= 1000.0 + 1e-6  # within 500 m of one centre
    assert len({s.uav_count for s, _ in draws}) >= 2
    assert len({s.ugv_v_max for s, _ in draws}) >= 2 and len({s.uav.alpha for s, _ in draws}) >= 2
    assert len({s.w_gamma for s, _ in draws}) >= 2 and len({s.T_min for s, _ in draws}) >= 2


def test_a_scenario_failing_the_loader_is_redrawn(monkeypatch) -> None:
    import problems.monitoring.generate as gen

    calls = []
    real = gen.broad_scenario_data

    def first_one_bad(seed, attempt=0, **kwargs):
        calls.append(attempt)
        data = real(seed, attempt, **kwargs)
        if attempt == 0:
            data["planner"]["intervals"] = 1  # refused: intervals >= 2
        return data

    monkeypatch.setattr(gen, "broad_scenario_data", first_one_bad)
    scenario, data = gen.random_scenario(11)
    assert calls == [0, 1] and data == real(11, 1) | {"name": "broad-11"}
    assert scenario.N == data["planner"]["intervals"]
    with pytest.raises(ScenarioError):
        parse_scenario(first_one_bad(11, 0))
