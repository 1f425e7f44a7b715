"""The ``ptr`` command line."""

from __future__ import annotations

import json

from ptr.cli import main


def test_list(capsys) -> None:
    assert main(["list"]) == 0
    assert "brachistochrone" in capsys.readouterr().out.split()


def test_solve_writes_json(tmp_path, capsys) -> None:
    out = tmp_path / "sol.json"
    assert main(["solve", "min_energy_double_integrator", "--quiet", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["status"] == "converged"
    assert abs(data["cost"] - 12.0) < 1e-5
    assert "converged" in capsys.readouterr().out


def test_unknown_problem_exits_2(capsys) -> None:
    assert main(["solve", "nope"]) == 2
    assert "no problem named 'nope'" in capsys.readouterr().err
