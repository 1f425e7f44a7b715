"""Progress bars: done/total, failures so far and an ETA on a terminal (forced here with PTR_PROGRESS=1),
nothing in a log unless asked; ``simulate --runs N`` shows one."""

from __future__ import annotations

import copy
import io
import json

import pytest

from problems.monitoring.generate import to_toml
from problems.monitoring.progress import ENV, enabled, progress_bar, write_line
from problems.monitoring.reachable import recovery_law
from problems.monitoring.scenario import parse_scenario
from problems.monitoring.simulate import main_simulate
from tests.problems.monitoring.test_check import SCENARIO, build_plan


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_shows_done_total_failures_and_eta(monkeypatch) -> None:
    monkeypatch.delenv(ENV, raising=False)
    out = _Tty()
    failures = 0
    with progress_bar(total=4, desc="sweep", unit="scenario", file=out, mininterval=0) as bar:
        for failed in (False, True, False, True):
            failures += failed
            bar.update(1)
            bar.set_postfix(failed=failures)
    last = out.getvalue().split("\r")[-1]
    assert last.startswith("sweep: 100%") and "4/4" in last and "failed=2" in last
    assert "<00:00" in last  # elapsed < remaining (the ETA)
    assert "2/4" in out.getvalue() and "failed=1" in out.getvalue()  # as it went


def test_bar_is_off_in_a_log_unless_asked(monkeypatch, capsys) -> None:
    monkeypatch.delenv(ENV, raising=False)
    log = io.StringIO()
    assert not enabled(log)
    with progress_bar(total=3, desc="simulate", unit="run", file=log) as bar:
        bar.update(3)
        write_line(bar, "a line")
    assert log.getvalue() == "" and capsys.readouterr().out == "a line\n"
    monkeypatch.setenv(ENV, "1")
    assert enabled(log)
    monkeypatch.setenv(ENV, "0")
    assert not enabled(_Tty())


def test_simulate_runs_show_a_bar(tmp_path, monkeypatch, capsys) -> None:
    scenario = parse_scenario(copy.deepcopy(SCENARIO))
    (tmp_path / "s.toml").write_text(to_toml(SCENARIO))
    (tmp_path / "plan.json").write_text(json.dumps(build_plan(recovery_law(scenario.uav), scenario)))
    monkeypatch.setenv(ENV, "1")
    code = main_simulate(tmp_path / "s.toml", tmp_path / "plan.json", runs=7, seed=1)
    captured = capsys.readouterr()
    assert code in (0, 1)
    assert "simulate" in captured.err and "7/7" in captured.err and "failed=" in captured.err
    assert "Simulation of" in captured.out  # the table still goes to stdout


@pytest.mark.parametrize("value", ["0", "1"])
def test_env_setting_wins(monkeypatch, value) -> None:
    monkeypatch.setenv(ENV, value)
    assert enabled(io.StringIO()) is (value == "1")
