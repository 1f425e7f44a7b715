"""Version-2 scenarios for the clustering tests: the reference as a flat
``[[targets]]`` list, and seeded random target lists."""

from __future__ import annotations

import copy
import math
import tomllib
from typing import Any

import numpy as np

from problems.monitoring.scenario import Scenario, ScenarioError, parse_scenario
from problems.monitoring.uav import CASE_STUDY

with CASE_STUDY.open("rb") as _fh:
    REFERENCE: dict[str, Any] = tomllib.load(_fh)


def flat_reference() -> dict[str, Any]:
    """The reference scenario with its clusters replaced by the flat list of their 18 targets (format /2)."""
    data = copy.deepcopy(REFERENCE)
    data["format"] = "ptr-mission-scenario/2"
    data["targets"] = [{"position": list(p)} for c in data.pop("clusters") for p in c["targets"]]
    return data


def random_targets_data(seed: int, n: int | None = None, obstacles: bool | None = None) -> dict[str, Any]:
    """A version-2 scenario (not yet validated): ``n`` targets (1-25) uniform in a
    square whose side puts a few to a few dozen of them in reach of each other,
    a random ``uav.count`` (1-5) and ``gamma_max``, 0-2 obstacles."""
    rng = np.random.default_rng([seed, 77])
    data = flat_reference()
    n = n if n is not None else int(rng.integers(1, 26))
    side = float(rng.uniform(1500.0, 9000.0))
    offset = np.array([2000.0, -side / 2])
    pts = rng.uniform(0.0, side, (n, 2)) + offset
    gamma = float(rng.uniform(2500.0, 8000.0))
    data["uav"].update(count=int(rng.integers(1, 6)), gamma_max=round(gamma), energy_max=round(3 * gamma),
                       monitor_reserve=round(0.4 * gamma))
    obs = []
    with_obstacles = obstacles if obstacles is not None else bool(rng.random() < 0.5)
    for _ in range(int(rng.integers(1, 3)) if with_obstacles else 0):
        c = rng.uniform(0.0, side, 2) + offset
        obs.append({"center": [round(float(c[0]), 1), round(float(c[1]), 1)],
                    "semi_axes": [round(float(rng.uniform(200.0, 900.0)), 1),
                                  round(float(rng.uniform(200.0, 900.0)), 1)],
                    "angle_deg": round(float(rng.uniform(-90.0, 90.0)), 1)})
    data["obstacles"] = obs
    keep = []
    for p in pts:
        inside = False
        for o in obs:
            a = math.radians(o["angle_deg"])
            d = p - np.array(o["center"])
            lx = (math.cos(a) * d[0] + math.sin(a) * d[1]) / (o["semi_axes"][0] + 30.0)
            ly = (-math.sin(a) * d[0] + math.cos(a) * d[1]) / (o["semi_axes"][1] + 30.0)
            inside |= lx * lx + ly * ly <= 1.0
        if not inside:
            keep.append([round(float(p[0]), 1), round(float(p[1]), 1)])
    if not keep:
        keep = [[1000.0, 0.0]]
    data["targets"] = [{"position": p} for p in keep]
    data["ugv"]["final"] = [2000.0 + side + 1500.0, 0.0, 0.0, 0.0]
    data["planner"]["intervals"] = max(34, 4 * len(keep) + 2)
    data["name"] = f"targets-{seed}"
    return data


def random_targets(seed: int, **kwargs: Any) -> Scenario:
    """The validated scenario of :func:`random_targets_data` (redrawn with the next seeds until it loads)."""
    for k in range(20):
        try:
            return parse_scenario(random_targets_data(seed + 1000 * k, **kwargs), f"<targets {seed}>")
        except ScenarioError:
            continue
    raise AssertionError(f"no valid random target list for seed {seed}")
