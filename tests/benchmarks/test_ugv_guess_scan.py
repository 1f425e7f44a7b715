"""``benchmarks.ugv_guess_scan``: one seed's row from the real guess, and the summary's sorting of faults."""

from __future__ import annotations

from benchmarks.ugv_guess_scan import FINAL_TOLERANCE, scan_seed, summary


def test_a_row_reports_the_real_guess() -> None:
    row = scan_seed(1014)
    assert row["driven"] and row["final_error"] < 1e-6
    # broad 1014's guess is known to cut into an obstacle (benchmarks/README.md section 26)
    assert row["obstacle_clearance"] is not None and row["obstacle_clearance"] < 0.0
    assert summary([row])["path enters an obstacle"] == [1014]


def test_the_summary_sorts_each_fault() -> None:
    good = {"seed": 1, "driven": True, "reason": "", "final_error": 0.0, "window_level": 0.5,
            "obstacle_clearance": None}
    rows = [good,
            {**good, "seed": 2, "final_error": 2 * FINAL_TOLERANCE},
            {**good, "seed": 3, "window_level": 1.5},
            {**good, "seed": 4, "obstacle_clearance": -3.0},
            {**good, "seed": 5, "driven": False, "reason": "no speed profile"},
            {"seed": 6, "error": "ValueError: x"}]
    faults = summary(rows)
    assert faults["raised"] == [6]
    assert faults["not driven"] == [5]
    assert faults[f"final state missed by more than {FINAL_TOLERANCE:g}"] == [2]
    assert faults["window node outside its sets"] == [3]
    assert faults["path enters an obstacle"] == [4]
