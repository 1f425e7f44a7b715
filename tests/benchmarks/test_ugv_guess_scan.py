"""``benchmarks.ugv_guess_scan``: one seed's row from the real guess, and the summary's sorting of faults."""

from __future__ import annotations

from benchmarks.ugv_guess_scan import FINAL_TOLERANCE, scan_seed, summary


def test_a_row_reports_the_real_guess() -> None:
    """The row is ``drive_guess``'s own report on the generated scenario (computed here apart), and
    the summary files the seed under each fault the report shows. Broad 1014's guess cuts into an
    obstacle (benchmarks/README.md section 26), so at least that kind is exercised while it does."""
    from problems.monitoring.generate import random_scenario
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.ugv import window_layout
    from problems.monitoring.ugv_guess import drive_guess

    scenario = random_scenario(1014, style="broad")[0]
    law = recovery_law(scenario.uav)
    layout = window_layout(scenario, law)
    report = drive_guess(scenario, law, layout.windows, layout.rendezvous).report
    row = scan_seed(1014)
    assert row["driven"] == report.driven and row["final_error"] == report.final_error
    assert row["window_level"] == report.window_level and row["obstacle_clearance"] == report.obstacle_clearance
    faults = summary([row])
    assert (faults["path enters an obstacle"] == [1014]) == (report.obstacle_clearance < 0.0)
    assert (faults["window node outside its sets"] == [1014]) == (report.window_level > 1.0)
    assert (faults[f"final state missed by more than {FINAL_TOLERANCE:g}"] == [1014]) == (
        report.final_error > FINAL_TOLERANCE)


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
