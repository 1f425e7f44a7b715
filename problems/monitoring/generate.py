"""Seeded random scenarios: the shapes a user writes (``style="broad"``, the
default) or the shape of the reference one (``style="reference"``).

    python -m problems.monitoring.generate --seed 3 --out scenario.toml [--style reference]
    scenario, data = random_scenario(1000)                     # broad
    scenario, data = random_scenario(1004, style="reference")  # the old draw, unchanged

Every scenario returned has passed the loader's validation
(:func:`problems.monitoring.scenario.parse_scenario`, the format of
``shared/spec/scenario-format.md``, version 1); a draw that fails it is
redrawn from the next stream of the same seed (``attempt`` 1, 2, ...), so
a seed always gives the same scenario.

Seed ranges (broad style):

* :data:`TEST_SEEDS` (0-199): what tests draw and may be tuned on;
* :data:`BENCHMARK_SEEDS` (1000-1099): what benchmarks measure and
  ``ptr-mission sweep`` plans by default; never tuned on.

Broad draws (``style="broad"``; stream ``numpy.random.default_rng([seed, attempt])``).
``U(a, b)`` is uniform, ``p`` a probability; lengths in metres.

* **Route.** 2 to 6 clusters (uniform). The start position is the origin
  (p 0.5) or ``U(-5000, 5000)`` in each coordinate. Hop after hop (start to
  the first cluster, cluster to cluster) the route direction turns by
  ``U(-120, 120)`` degrees (the first direction ``U(-180, 180)``), and a hop
  is ``U(5000, 9000)`` long, or a short one of ``U(2500, 3500)`` (p 0.2).
  A cluster centre closer than 2500 to the start or to an earlier centre is
  redrawn. The final position is back at the start (a round trip, p 0.2,
  when the last centre is far enough) or one more hop of ``U(3000, 8000)``
  after a turn of ``U(-120, 120)`` degrees, at least 1500 from every centre.
* **Targets.** 1 to ``min(5, uav.count)`` per cluster (uniform), uniform
  over the disk of radius 500 around the centre.
* **Start and final states.** Start heading ``U(-pi, pi)`` independent of
  the route; start speed 0 (p 0.35) or ``U(0, ugv.v_max)``. Final heading
  ``U(-pi, pi)``; final speed 0 (p 0.5) or ``U(0, ugv.v_max)``.
* **Time.** ``T0 = 0`` (p 0.5) or ``U(100, 40000)`` s.
* **Mesh.** ``planner.window_nodes`` W in {2, 3, 4} (uniform). The route
  length per transit interval (the spacing) is log-uniform in [300, 1800]
  narrowed to what keeps N in range, and ``N = n_clusters (W - 1) +
  round(route length / spacing)``, clipped to ``[max(20, n_clusters (W + 1)
  + 1), 60]``: coarse meshes (transits of 6-9 intervals of about 1 km, or
  fewer and longer) as well as fine ones (300-500 m).
* **Windows.** Left to the planner (p 0.7), or explicit (p 0.3): placed by
  the clusters' share of the route's length, each W or W + 1 nodes wide
  (p 0.7 / 0.3), moved by -1, 0 or +1 node, every gap between windows at
  least 3/4 of its proportional length (else the draw keeps no windows).
* **Obstacles.** 0 to 4 (uniform). Each on a leg of the route (start,
  centres, final; a leg uniformly): across it (p 0.5: centre at ``U(0.3,
  0.7)`` of the leg plus a normal offset of sd 150, major axis across the
  leg within ``U(-30, 30)`` degrees, or, p 0.3, at a uniform angle) or near it
  (centre ``U(0.1, 0.9)`` along and ``U(minor + 200, 2500)`` to a random side,
  uniform angle). Aspect ``U(1, 3.5)``, major semi-axis
  ``U(300 aspect, 1300)``, minor = major / aspect (so both in [300, 1300]).
  An obstacle is redrawn (40 times, then dropped) when its ellipse comes
  within 500 of the start or the final position, 900 of a cluster centre,
  400 of a target or 300 of another obstacle.
* **Vehicles and weights** (each block independently). The reference's
  values (p 0.7) or, p 0.3, the UGV's ``wheelbase U(1.5, 3.5)``, ``v_max
  U(6, 14)``, ``a_max U(0.5, 2)``, ``steer_max_deg U(4, 20)``; p 0.3, the
  UAVs' ``count`` in 3..6, ``v_max U(18, 32)``, ``a_max U(6, 14)``, ``c1 U(0.1,
  0.4)``, ``c2 U(0.6, 1.5)``, ``alpha U(0.02, 0.035)``, ``epsilon =
  10^U(-5, -3)``, ``gamma_max U(4500, 8000)``, ``energy_max = gamma_max
  U(2.6, 3.6)``, ``monitor_reserve = gamma_max U(0.3, 0.6)``; p 0.3, the
  weights ``planner.T_min U(300, 900)``, ``w_input = 10^U(-2.5, -1)``,
  ``w_gamma U(50, 400)``, ``recovery.w_energy U(0, 0.3)``,
  ``launch.w_energy U(0, 0.1)`` (every ``w_time`` stays 1).

Reference draws (``style="reference"``, the generator's only draw before;
stream ``default_rng(seed + 10^6 attempt)``, unchanged so that old seeds give
old scenarios): 3 to 6 clusters in visiting order along the x axis,
alternating sides of the straight start-final line; start and final at rest
with heading 0; ``T0 = 0``; 0 or 1 obstacle between consecutive waypoints; the
case study's UAV parameters and weights; about 7 intervals per cluster.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from problems.monitoring.scenario import Scenario, ScenarioError, parse_scenario
from problems.monitoring.uav import CASE_STUDY

#: Seeds tests draw (broad style); they may be looked at and tuned on.
TEST_SEEDS = range(0, 200)
#: Seeds benchmarks and ``ptr-mission sweep`` draw (broad style); disjoint
#: from :data:`TEST_SEEDS` and never tuned on.
BENCHMARK_SEEDS = range(1000, 1100)

Style = Literal["broad", "reference"]
STYLES: tuple[str, ...] = ("broad", "reference")

#: Redraws of a seed before giving up.
ATTEMPTS = 50


def _reference() -> dict[str, Any]:
    with CASE_STUDY.open("rb") as fh:
        return tomllib.load(fh)


# -- the reference-like draw ---------------------------------------------------------------------------------------

def reference_scenario_data(
    seed: int,
    *,
    clusters: int | None = None,
    max_targets: int | None = None,
    obstacles_between: int | None = None,
    intervals_per_cluster: int | None = None,
) -> dict[str, Any]:
    """One reference-like scenario (a TOML-shaped dict, not yet validated)."""
    rng = np.random.default_rng(seed)
    ref = _reference()
    n_c = clusters if clusters is not None else int(rng.integers(3, 7))
    per = intervals_per_cluster if intervals_per_cluster is not None else int(rng.integers(6, 9))
    n_uav = int(ref["uav"]["count"])
    max_t = max_targets if max_targets is not None else n_uav
    n_obs = obstacles_between if obstacles_between is not None else int(rng.integers(0, 2))
    spacing = rng.uniform(3800.0, 5200.0)
    centres = []
    for i in range(n_c):
        side = 1.0 if i % 2 == 0 else -1.0
        centres.append([(i + 0.6) * spacing + rng.uniform(-400, 400), side * rng.uniform(1200.0, 2800.0)])
    centres = np.array(centres)
    x_final = (n_c + 0.3) * spacing
    cluster_tables = []
    for c in centres:
        n_t = int(rng.integers(2, max_t + 1))
        angles = rng.uniform(0, 2 * math.pi, n_t)
        radii = rng.uniform(150.0, 550.0, n_t)
        pts = c + np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        cluster_tables.append({"targets": [[round(float(x), 1), round(float(y), 1)] for x, y in pts]})
    waypoints = np.vstack([[0.0, 0.0], centres, [x_final, 0.0]])
    obstacle_tables = []
    for a, b in itertools.pairwise(waypoints):
        for _ in range(n_obs):
            for _attempt in range(20):
                f = rng.uniform(0.35, 0.65)
                centre = a + f * (b - a) + rng.normal(0.0, 300.0, 2)
                axes = rng.uniform([600.0, 400.0], [1500.0, 1200.0])
                far = np.min(np.linalg.norm(np.vstack([centres, waypoints]) - centre, axis=1))
                if far > float(np.max(axes)) + 1400.0:
                    obstacle_tables.append({
                        "center": [round(float(centre[0]), 1), round(float(centre[1]), 1)],
                        "semi_axes": [round(float(axes[0]), 1), round(float(axes[1]), 1)],
                        "angle_deg": round(float(rng.uniform(-90.0, 90.0)), 1),
                    })
                    break
    data = {
        "format": ref["format"],
        "name": f"random-{seed}",
        "T0": 0.0,
        "ugv": {**ref["ugv"], "final": [round(float(x_final), 1), 0.0, 0.0, 0.0]},
        "uav": dict(ref["uav"]),
        "planner": {**ref["planner"], "intervals": per * n_c},
        "recovery": dict(ref["recovery"]),
        "launch": dict(ref["launch"]),
        "obstacles": obstacle_tables,
        "clusters": cluster_tables,
    }
    return data


# -- the broad draw ------------------------------------------------------------------------------------------------

_BOUNDARY = np.linspace(0.0, 2.0 * math.pi, 720, endpoint=False)


def _ellipse_boundary(centre: np.ndarray, a: float, b: float, angle: float) -> np.ndarray:
    """``[720, 2]`` points on the ellipse's boundary."""
    c, s = math.cos(angle), math.sin(angle)
    x, y = a * np.cos(_BOUNDARY), b * np.sin(_BOUNDARY)
    return centre + np.column_stack([c * x - s * y, s * x + c * y])


def _ellipse_level(centre: np.ndarray, a: float, b: float, angle: float, p: np.ndarray) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    d = np.atleast_2d(p) - centre
    return ((c * d[:, 0] + s * d[:, 1]) / a) ** 2 + ((-s * d[:, 0] + c * d[:, 1]) / b) ** 2


def _clearance(ellipse: tuple, points: np.ndarray) -> float:
    """Smallest distance from ``points [n, 2]`` to the ellipse (negative: one is inside)."""
    points = np.atleast_2d(points)
    if points.size == 0:
        return math.inf
    if np.any(_ellipse_level(*ellipse, points) <= 1.0):
        return -1.0
    edge = _ellipse_boundary(*ellipse)
    return float(np.min(np.linalg.norm(points[:, None, :] - edge[None, :, :], axis=2)))


def _ellipses_apart(e1: tuple, e2: tuple) -> float:
    """Smallest distance between two ellipses' boundaries (negative: they overlap or nest)."""
    b1, b2 = _ellipse_boundary(*e1), _ellipse_boundary(*e2)
    if np.any(_ellipse_level(*e1, b2) <= 1.0) or np.any(_ellipse_level(*e2, b1) <= 1.0):
        return -1.0
    return float(np.min(np.linalg.norm(b1[::4, None, :] - b2[None, ::4, :], axis=2)))


def _hop(rng: np.random.Generator) -> float:
    return float(rng.uniform(2500.0, 3500.0) if rng.random() < 0.2 else rng.uniform(5000.0, 9000.0))


def _turn(rng: np.random.Generator) -> float:
    return float(rng.uniform(-2.0 * math.pi / 3.0, 2.0 * math.pi / 3.0))


def _point(p: np.ndarray) -> list[float]:
    return [round(float(p[0]), 1), round(float(p[1]), 1)]


def _route(rng: np.random.Generator, n_c: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start position, cluster centres ``[n_c, 2]`` and final position."""
    start = np.zeros(2) if rng.random() < 0.5 else np.round(rng.uniform(-5000.0, 5000.0, 2), 1)
    heading = float(rng.uniform(-math.pi, math.pi))
    centres: list[np.ndarray] = []
    prev = start
    for i in range(n_c):
        for _ in range(60):
            direction = heading + (_turn(rng) if i else 0.0)
            c = prev + _hop(rng) * np.array([math.cos(direction), math.sin(direction)])
            others = np.array([start, *centres[:-1]])
            if np.min(np.linalg.norm(others - c, axis=1)) >= 2500.0:
                break
        centres.append(c)
        heading, prev = direction, c
    cs = np.array(centres)
    final = None
    if rng.random() < 0.2 and np.linalg.norm(cs[-1] - start) >= 2500.0:
        final = start.copy()
    else:
        for _ in range(60):
            direction = heading + _turn(rng)
            f = cs[-1] + rng.uniform(3000.0, 8000.0) * np.array([math.cos(direction), math.sin(direction)])
            if np.min(np.linalg.norm(cs - f, axis=1)) >= 1500.0:
                final = f
                break
        if final is None:
            final = f
    return start, cs, final


def _obstacle(
    rng: np.random.Generator, legs: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, float, float, float]:
    """One candidate ellipse ``(centre, major, minor, angle [rad])`` on or near a leg."""
    a_pt, b_pt = legs[int(rng.integers(len(legs)))]
    along = b_pt - a_pt
    length = float(np.linalg.norm(along))
    u = along / max(length, 1e-9)
    normal = np.array([-u[1], u[0]])
    leg_dir = math.atan2(u[1], u[0])
    aspect = float(rng.uniform(1.0, 3.5))
    major = float(rng.uniform(300.0 * aspect, 1300.0))
    minor = major / aspect
    if rng.random() < 0.5:  # across the straight line
        centre = a_pt + rng.uniform(0.3, 0.7) * along + rng.normal(0.0, 150.0) * normal
        if rng.random() < 0.7:
            angle = leg_dir + math.pi / 2 + math.radians(float(rng.uniform(-30.0, 30.0)))
        else:
            angle = float(rng.uniform(-math.pi, math.pi))
    else:  # near it
        side = 1.0 if rng.random() < 0.5 else -1.0
        centre = a_pt + rng.uniform(0.1, 0.9) * along + side * rng.uniform(minor + 200.0, 2500.0) * normal
        angle = float(rng.uniform(-math.pi, math.pi))
    return centre, major, minor, angle


def _windows(
    rng: np.random.Generator, waypoints: np.ndarray, N: int, W: int
) -> list[tuple[int, int]] | None:
    """Explicit windows placed by the clusters' share of the route, or None
    when a gap (or the tail after the last window) would shrink below 3/4 of
    its proportional length or below one interval."""
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
    frac = cum[1:-1] / cum[-1]
    widths = [W + int(rng.random() < 0.3) for _ in frac]
    ideal = [round(f * N - (w - 1) / 2) for f, w in zip(frac, widths, strict=True)]
    windows: list[tuple[int, int]] = []
    prev_end, prev_ideal_end = 0, 0
    for k_ideal, w in zip(ideal, widths, strict=True):
        gap = max(1, math.ceil(0.75 * (k_ideal - prev_ideal_end)))
        k1 = max(k_ideal + int(rng.integers(-1, 2)), prev_end + gap)
        windows.append((k1, k1 + w - 1))
        prev_end, prev_ideal_end = k1 + w - 1, k_ideal + w - 1
    if N - prev_end < max(1, math.ceil(0.75 * (N - prev_ideal_end))):
        return None
    return windows


def broad_scenario_data(
    seed: int, attempt: int = 0, *, clusters: int | None = None, obstacles: int | None = None
) -> dict[str, Any]:
    """One broad scenario (a TOML-shaped dict, not yet validated): the
    distributions of the module docstring, from stream ``(seed, attempt)``.
    ``clusters`` / ``obstacles`` fix those counts."""
    rng = np.random.default_rng([seed, attempt])
    ref = _reference()
    ugv, uav, planner = dict(ref["ugv"]), dict(ref["uav"]), dict(ref["planner"])
    recovery, launch = dict(ref["recovery"]), dict(ref["launch"])
    if rng.random() < 0.3:
        ugv.update(
            wheelbase=round(float(rng.uniform(1.5, 3.5)), 2), v_max=round(float(rng.uniform(6.0, 14.0)), 2),
            a_max=round(float(rng.uniform(0.5, 2.0)), 2), steer_max_deg=round(float(rng.uniform(4.0, 20.0)), 2),
        )
    if rng.random() < 0.3:
        gamma_max = round(float(rng.uniform(4500.0, 8000.0)))
        uav.update(
            count=int(rng.integers(3, 7)), v_max=round(float(rng.uniform(18.0, 32.0)), 2),
            a_max=round(float(rng.uniform(6.0, 14.0)), 2), c1=round(float(rng.uniform(0.1, 0.4)), 3),
            c2=round(float(rng.uniform(0.6, 1.5)), 3), alpha=round(float(rng.uniform(0.02, 0.035)), 4),
            epsilon=float(f"{10.0 ** rng.uniform(-5.0, -3.0):.3g}"), gamma_max=float(gamma_max),
            energy_max=float(round(gamma_max * rng.uniform(2.6, 3.6))),
            monitor_reserve=float(round(gamma_max * rng.uniform(0.3, 0.6))),
        )
    if rng.random() < 0.3:
        planner.update(
            T_min=round(float(rng.uniform(300.0, 900.0)), 1), w_input=float(f"{10.0 ** rng.uniform(-2.5, -1.0):.3g}"),
            w_gamma=round(float(rng.uniform(50.0, 400.0)), 1),
        )
        recovery["w_energy"] = round(float(rng.uniform(0.0, 0.3)), 3)
        launch["w_energy"] = round(float(rng.uniform(0.0, 0.1)), 3)

    n_c = clusters if clusters is not None else int(rng.integers(2, 7))
    start, centres, final = _route(rng, n_c)
    max_t = min(5, int(uav["count"]))
    cluster_tables, targets = [], []
    for c in centres:
        n_t = int(rng.integers(1, max_t + 1))
        r = 500.0 * np.sqrt(rng.uniform(0.0, 1.0, n_t))
        phi = rng.uniform(0.0, 2.0 * math.pi, n_t)
        pts = c + np.column_stack([r * np.cos(phi), r * np.sin(phi)])
        cluster_tables.append({"targets": [_point(p) for p in pts]})
        targets.append(pts)
    all_targets = np.vstack(targets)

    v_max = float(ugv["v_max"])
    start_speed = 0.0 if rng.random() < 0.35 else round(float(rng.uniform(0.0, v_max)), 2)
    final_speed = 0.0 if rng.random() < 0.5 else round(float(rng.uniform(0.0, v_max)), 2)
    ugv["start"] = [*_point(start), round(float(rng.uniform(-math.pi, math.pi)), 4), start_speed]
    ugv["final"] = [*_point(final), round(float(rng.uniform(-math.pi, math.pi)), 4), final_speed]
    T0 = 0.0 if rng.random() < 0.5 else round(float(rng.uniform(100.0, 40000.0)), 1)

    W = int(rng.integers(2, 5))
    waypoints = np.vstack([start, centres, final])
    route_length = float(np.sum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1)))
    in_windows = n_c * (W - 1)
    n_lo = max(20, n_c * (W + 1) + 1)
    s_hi = min(1800.0, route_length / max(n_lo - in_windows, 1))
    s_lo = max(300.0, route_length / (60 - in_windows))
    spacing = math.exp(rng.uniform(math.log(s_lo), math.log(s_hi))) if s_lo < s_hi else s_hi
    N = int(min(max(in_windows + round(route_length / spacing), n_lo), 60))
    planner.update(intervals=N, window_nodes=W)
    if rng.random() < 0.3:
        windows = _windows(rng, waypoints, N, W)
        if windows is not None:
            for table, (k1, k2) in zip(cluster_tables, windows, strict=True):
                table["window"] = [int(k1), int(k2)]

    n_obs = obstacles if obstacles is not None else int(rng.integers(0, 5))
    legs = list(itertools.pairwise(waypoints))
    placed: list[tuple[np.ndarray, float, float, float]] = []
    for _ in range(n_obs):
        for _try in range(40):
            cand = _obstacle(rng, legs)
            if (_clearance(cand, np.array([start, final])) >= 500.0 and _clearance(cand, centres) >= 900.0
                    and _clearance(cand, all_targets) >= 400.0
                    and all(_ellipses_apart(cand, other) >= 300.0 for other in placed)):
                placed.append(cand)
                break
    obstacle_tables = [
        {"center": _point(c), "semi_axes": [round(a, 1), round(b, 1)],
         "angle_deg": round(math.degrees(math.remainder(angle, math.pi)), 1)}
        for c, a, b, angle in placed
    ]
    return {
        "format": ref["format"],
        "name": f"broad-{seed}",
        "T0": T0,
        "ugv": ugv,
        "uav": uav,
        "planner": planner,
        "recovery": recovery,
        "launch": launch,
        "obstacles": obstacle_tables,
        "clusters": cluster_tables,
    }


# -- public entry points -------------------------------------------------------------------------------------------

def random_scenario_data(seed: int, *, style: Style = "broad", attempt: int = 0, **kwargs: Any) -> dict[str, Any]:
    """One random scenario of ``style`` (a TOML-shaped dict, not yet validated).

    ``broad`` takes ``clusters``, ``obstacles``; ``reference`` takes
    ``clusters``, ``max_targets``, ``obstacles_between``, ``intervals_per_cluster``."""
    if style == "broad":
        return broad_scenario_data(seed, attempt, **kwargs)
    if style == "reference":
        return reference_scenario_data(seed + attempt * 1_000_000, **kwargs)
    raise ValueError(f"style = {style!r}: must be one of {', '.join(STYLES)}")


def random_scenario(seed: int, *, style: Style = "broad", **kwargs: Any) -> tuple[Scenario, dict[str, Any]]:
    """A validated random scenario of ``style`` and its data: the draws of
    stream ``(seed, 0)``, ``(seed, 1)``, ... until the loader accepts one."""
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed = {seed!r}: must be an integer >= 0")
    last = None
    for attempt in range(ATTEMPTS):
        data = random_scenario_data(seed, style=style, attempt=attempt, **kwargs)
        data["name"] = f"{'broad' if style == 'broad' else 'random'}-{seed}"
        try:
            return parse_scenario(data, f"<random {style} {seed}>"), data
        except ScenarioError as err:
            last = err
    raise ScenarioError(f"random scenario {seed} ({style}): no valid draw in {ATTEMPTS} attempts (last: {last})")


def to_toml(data: dict[str, Any]) -> str:
    """The scenario as TOML text (the subset of TOML scenarios use)."""

    def value(v: Any) -> str:
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = [f"{k} = {value(v)}" for k, v in data.items() if not isinstance(v, (dict, list))]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {value(vv)}" for kk, vv in v.items()]
    for k, v in data.items():
        if isinstance(v, list):
            for item in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {value(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m problems.monitoring.generate --seed S --out FILE [--style broad|reference]``."""
    parser = argparse.ArgumentParser(description="Write a seeded random scenario (TOML).")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--style", choices=STYLES, default="broad",
                        help="broad (the shapes users write, default) or reference (shaped like the case study)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error(f"--seed {args.seed}: must be >= 0")
    _, data = random_scenario(args.seed, style=args.style)
    args.out.write_text(to_toml(data))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
