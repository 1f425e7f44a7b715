"""``benchmarks.iteration_overhead``: the bit-identity comparison of two runs, and one worker run."""

from __future__ import annotations

import numpy as np

from benchmarks.iteration_overhead import _identical, run_worker


def test_identical_names_every_array_that_differs_in_any_bit(tmp_path) -> None:
    a = {"x/0/X": np.array([1.0, 2.0]), "x/0/iterations": np.array(3), "y/0/X": np.zeros(2)}
    np.savez(tmp_path / "a.npz", **a)
    np.savez(tmp_path / "same.npz", **a)
    np.savez(tmp_path / "b.npz", **{**a, "x/0/X": np.array([1.0, np.nextafter(2.0, 3.0)]),
                                    "y/0/X": np.array([0.0, -0.0])})
    np.savez(tmp_path / "c.npz", **{k: v for k, v in a.items() if k != "y/0/X"})
    assert _identical(tmp_path / "a.npz", tmp_path / "same.npz") == []
    assert _identical(tmp_path / "a.npz", tmp_path / "b.npz") == ["x/0/X", "y/0/X"]
    assert _identical(tmp_path / "a.npz", tmp_path / "c.npz") == ["y/0/X"]


def test_a_worker_run_reports_the_split_and_saves_the_solutions(tmp_path) -> None:
    report = run_worker(["brachistochrone"], 1, tmp_path / "ugv.pkl", tmp_path / "out.npz", None)
    case = report["brachistochrone"]
    assert case["solves"] == 5 and case["iterations"] > 0
    assert case["subproblem_calls"] >= case["iterations"]
    assert 0 < case["cpu_ms_clarabel_per_subproblem_solve"] < case["cpu_ms_per_subproblem_solve"]
    saved = np.load(tmp_path / "out.npz")
    assert saved["brachistochrone/0/X"].shape == saved["brachistochrone/4/X"].shape
    assert int(saved["brachistochrone/0/iterations"]) * 5 == case["iterations"]
