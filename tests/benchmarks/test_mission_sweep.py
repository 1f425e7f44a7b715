"""The mission sweep benchmark's machinery (seed ranges, the process pool,
the table), without planning: fast."""

from __future__ import annotations

import math

import pytest

from benchmarks._seeds import map_seeds, parse_seeds
from benchmarks.mission_sweep import markdown_table


def test_seed_ranges_parse_and_bad_ones_are_named() -> None:
    assert parse_seeds("1000:1003") == [1000, 1001, 1002]
    assert parse_seeds("4, 9,12") == [4, 9, 12]
    for bad in ("a:b", "5:5", "-2:3", ""):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def _task(seed: int, scale: int = 1) -> dict:
    if seed == 2:
        raise RuntimeError("scenario 2 broke")
    return {"seed": seed, "value": seed * scale}


def test_map_seeds_keeps_seed_order_and_reports_a_raising_task() -> None:
    seen = []
    rows = map_seeds(_task, [3, 2, 1], workers=1, on_row=seen.append, scale=10)
    assert [r["seed"] for r in rows] == [3, 2, 1] and len(seen) == 3
    assert rows[0]["value"] == 30 and rows[2]["value"] == 10
    assert "scenario 2 broke" in rows[1]["error"]


def _row(seed, ok, converged, starts, its, ipopt="continuous", tf=5000.0, tf_ipopt=4900.0, tf_plugin=4950.0):
    return {"seed": seed, "clusters": 3, "targets": 7, "obstacles": 2, "N": 30, "window_nodes": 3, "T0": 100.0,
            "explicit_windows": False, "ugv_status": "converged" if converged else "stalled", "converged": converged,
            "starts": starts, "iterations": sum(its), "iterations_per_start": its, "ugv_s": 0.1 * sum(its),
            "T_f": tf, "check": ("ok" if ok else "FAIL") if converged else "skipped", "ok": ok,
            "ipopt_status": ipopt, "ipopt_T_f": tf_ipopt if ipopt == "continuous" else math.nan,
            "ipopt_T_f_plugin": tf_plugin, "ipopt_s": 30.0}


def test_table_counts_passes_failures_and_certificates() -> None:
    rows = [_row(1, True, True, 1, [100]), _row(2, False, False, 3, [50, 800, 40]),
            _row(3, True, True, 2, [60, 200]), _row(4, False, True, 1, [90], ipopt="failed", tf_plugin=math.nan),
            {"seed": 5, "error": "RuntimeError: boom"}]
    table = markdown_table(rows)
    assert "**2/5 planned, converged and passed the check** (3 converged, 2 of them from the first start; " \
           "1 tasks raised)" in table
    assert "Failures: 2 (stalled, IPOPT continuous), 4 (converged, check FAIL, IPOPT failed), 5" not in table
    assert "Failures: 2 (stalled, IPOPT continuous), 4 (converged, check FAIL, IPOPT failed)." in table
    assert "| 2 | 3 | 7 | 2 | 30 | 3 | 100 | placed | stalled | 3 | 50+800+40 |" in table
    assert "median 100, min 90, max 260" in table  # converged: 100, 260, 90
    assert "certified feasible along the continuous trajectory on 3/4 (of the 2 PTR failures: 1)" in table
    assert "PTR's own NLP solved on 3/4 (of the PTR failures: 1)" in table
    # seeds 1 and 3 pass: (5000 - 100) / (4950 - 100) - 1 = +1.03 %
    assert "median +1.03 %" in table
    assert "| 5 | error: RuntimeError: boom |" in table
    assert "Passed by clusters: 3: 2/4." in table


def test_certificate_table_counts_statuses() -> None:
    from benchmarks.ipopt_certify import markdown_table as certificate_table

    def row(seed, status, tf, tf_plugin):
        return {"seed": seed, "clusters": 2, "targets": 3, "obstacles": 1, "N": 20, "window_nodes": 2,
                "status": status, "T_f": tf, "T_f_plugin": tf_plugin, "start": "plugin guess", "solves": 2,
                "ipopt_iterations": 300, "refinements": 1, "seconds": 40.0}

    table = certificate_table([row(1, "continuous", 100.0, 101.0), row(2, "nlp-only", math.nan, 90.0),
                               row(3, "failed", math.nan, math.nan), {"seed": 4, "error": "ValueError: x"}])
    assert "1/4 certified along the continuous trajectory (1 more solved but failing the dense re-check)" in table
    assert "IPOPT solved PTR's own NLP on 2/4; 1 tasks raised; median 40.0 s per scenario." in table
    assert "| 3 | 2 | 3 | 1 | 20 | 2 | failed | nan | nan |" in table


def test_failures_are_classified_by_the_ugv_outcome_then_the_check() -> None:
    from benchmarks.mission_sweep import classify

    base = {"ok": False, "ugv_status": "converged", "defect": 1e-9, "violation": 0.0, "check": "ok",
            "check_items": [], "violations": 0, "check_errors": ""}
    assert classify({**base, "ok": True}) == ""
    assert classify({**base, "ugv_status": "stalled", "defect": 5.4e-6}).startswith(
        "UGV stall at a point short of the tolerances by < 10x (defect 5.4e-06")
    assert classify({**base, "ugv_status": "stalled"}).startswith("UGV stall at a feasible point")
    assert classify({**base, "ugv_status": "max_iterations", "check": "FAIL", "check_items": ["speed"],
                     "violations": 2}).endswith("; check violation: speed (2 violations)")
    assert classify({**base, "ugv_status": "subproblem_failed"}).startswith("UGV subproblem failure")
    assert classify({**base, "check": "FAIL", "check_items": ["obstacle", "rendezvous"], "violations": 3}) == \
        "check violation: obstacle, rendezvous (3 violations)"
    assert classify({**base, "check": "error", "check_errors": "sorties or check raised ValueError: x"}) == \
        "sortie failure: sorties or check raised ValueError: x"
    assert classify({"seed": 3, "error": "RuntimeError: boom"}) == "task raised: RuntimeError: boom"
    assert classify({**base, "ugv_status": "stalled", "violation": 3e-4}).startswith(
        "UGV stall at an infeasible point")


def test_certificates_merge_from_either_benchmark() -> None:
    from benchmarks.mission_sweep import _certificate_of

    sweep_row = {"seed": 1, "ugv_status": "stalled", "ipopt_status": "continuous", "ipopt_T_f": 10.0, "ipopt_s": 3.0}
    assert _certificate_of(sweep_row) == {"ipopt_status": "continuous", "ipopt_T_f": 10.0, "ipopt_s": 3.0}
    cert_row = {"seed": 1, "status": "failed", "T_f": math.nan, "T_f_plugin": 9.0, "seconds": 4.0, "message": "m"}
    assert _certificate_of(cert_row)["ipopt_status"] == "failed" and _certificate_of(cert_row)["ipopt_s"] == 4.0
    assert _certificate_of({"seed": 1, "ugv_status": "converged"}) == {}
