"""Seeded random scenarios of the shape of the reference one.

Clusters of targets in visiting order along the x axis, alternating sides of
the straight start-final line by a random amount; obstacles between
consecutive clusters (and between the last cluster and the goal); the UAV
parameters and weights of the case study; the mesh size grows with the
cluster count (about 7 intervals per cluster, as the reference's 34 for 5).

    python -m problems.monitoring.generate --seed 3 --out scenario.toml

Every scenario returned has passed the loader's validation
(:func:`problems.monitoring.scenario.parse_scenario`); a draw that fails it
is redrawn.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from problems.monitoring.scenario import Scenario, ScenarioError, parse_scenario
from problems.monitoring.uav import CASE_STUDY


def _reference() -> dict[str, Any]:
    with CASE_STUDY.open("rb") as fh:
        return tomllib.load(fh)


def random_scenario_data(
    seed: int,
    *,
    clusters: int | None = None,
    max_targets: int | None = None,
    obstacles_between: int | None = None,
    intervals_per_cluster: int | None = None,
) -> dict[str, Any]:
    """One random scenario (a TOML-shaped dict, not yet validated)."""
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


def random_scenario(seed: int, **kwargs: Any) -> tuple[Scenario, dict[str, Any]]:
    """A validated random scenario and its data; redraws (seed, seed + 10^6,
    ...) until the loader accepts one."""
    last = None
    for attempt in range(50):
        data = random_scenario_data(seed + attempt * 1_000_000, **kwargs)
        data["name"] = f"random-{seed}"
        try:
            return parse_scenario(data, f"<random {seed}>"), data
        except ScenarioError as err:
            last = err
    raise ScenarioError(f"random scenario {seed}: no valid draw in 50 attempts (last: {last})")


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
    """``python -m problems.monitoring.generate --seed S --out FILE``: write one random scenario."""
    parser = argparse.ArgumentParser(description="Write a seeded random scenario (TOML).")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    _, data = random_scenario(args.seed)
    args.out.write_text(to_toml(data))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
