"""``benchmarks.ugv_cases``: the case list and the side-by-side table (no solving here)."""

from __future__ import annotations

from benchmarks.ugv_cases import cases, markdown


def test_the_case_list_names_each_case_once_in_order() -> None:
    names = [name for name, _ in cases(True, [1020, 1021], [1030])]
    assert names == ["reference", "broad 1020", "broad 1021", "scattered 1030"]


def test_the_table_sums_the_iterations_and_flags_what_did_not_converge() -> None:
    a = [{"case": "reference", "status": "converged", "iterations": 20, "T_f": 6338.78},
         {"case": "broad 1020", "status": "stalled", "iterations": 52, "T_f": 8851.2}]
    b = [{"case": "reference", "status": "converged", "iterations": 18, "T_f": 6339.63},
         {"case": "broad 1020", "error": "ScenarioError: bad"}]
    table = markdown([("before", a), ("after", b)])
    assert "| reference | 20, 6338.78 | 18, 6339.63 |" in table
    assert "| broad 1020 | 52, 8851.20 (stalled) | raised: ScenarioError: bad |" in table
    assert table.strip().endswith("| sum of iterations | 72 | 18 |")
