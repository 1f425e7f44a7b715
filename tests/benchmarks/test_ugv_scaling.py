"""The UGV scaling benchmark's machinery: scaled scenarios, the exponent fit,
the table (the measurements themselves run in ``benchmarks/``, not here)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.ugv_scaling import fit_exponent, format_table, scaled_scenario
from problems.monitoring.scenario import load_scenario
from problems.monitoring.uav import CASE_STUDY


def test_repeated_scenario_copies_the_layout_end_to_end() -> None:
    ref = load_scenario(CASE_STUDY)
    twice = scaled_scenario(68, repeat=2)
    assert twice.N == 68
    assert len(twice.clusters) == 2 * len(ref.clusters)
    assert len(twice.targets) == 2 * len(ref.targets)
    assert len(twice.obstacles) == 2 * len(ref.obstacles)
    shift = ref.ugv_final[:2] - ref.ugv_start[:2]
    np.testing.assert_allclose(twice.ugv_final[:2], ref.ugv_start[:2] + 2 * shift)
    np.testing.assert_allclose(twice.clusters[len(ref.clusters)].targets, ref.clusters[0].targets + shift)
    np.testing.assert_allclose(twice.obstacles[len(ref.obstacles)].center, ref.obstacles[0].center + shift)
    assert scaled_scenario(136).N == 136 and len(scaled_scenario(136).clusters) == len(ref.clusters)


def _row(n: int, ms: float) -> dict:
    split = {"ms_discretize": 0.1 * ms, "ms_update": 0.05 * ms, "ms_cvxpy": 0.05 * ms, "ms_backend": 0.75 * ms,
             "ms_other": 0.05 * ms}
    return {"case": f"x1, N = {n}", "N": n, "repeat": 1, "targets": 18, "constraint_rows": 10 * n,
            "parameter_entries": 100 * n, "jit_s": 1.0, "cvxpy_s": 2.0, "peak_rss_gb": 1.0,
            "ms_per_iteration": ms, **split}


def test_exponent_fit_recovers_a_power_law() -> None:
    rows = [_row(n, 3.0 * n**1.3) for n in (34, 68, 136, 272)]
    assert fit_exponent(rows) == pytest.approx(1.3)
    assert fit_exponent(rows[:1]) is None
    table = format_table([*rows, {"case": "x4, N = 136", "N": 136, "repeat": 4, "error": "MemoryError"}])
    assert "N^1.30" in table and "failed: MemoryError" in table
    assert table.splitlines()[2].split()[-1] == "75"  # the backend's share, percent
