"""The viewer page without a browser: its data against the plan's integration, its size, and the
``view`` command (beside the plan, the scenario found or given, bad input: exit 2 and nothing written).
The page itself, in Chromium: test_viewer_browser.py."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import numpy as np
import pytest

from problems.monitoring.cli import main
from problems.monitoring.display import DISPLAY_TOL, hermite_at
from problems.monitoring.generate import to_toml
from problems.monitoring.scenario import load_scenario
from problems.monitoring.timeline import Timeline
from problems.monitoring.uav import CASE_STUDY
from problems.monitoring.viewer import PLAYBACK_S, SPEEDS, default_speed, render_html, ugv_knots
from tests.problems.monitoring.test_check import SCENARIO


@pytest.fixture()
def files(tmp_path: Path, plan: dict) -> tuple[Path, Path]:
    scenario_file = tmp_path / "check-test.toml"
    scenario_file.write_text(to_toml(SCENARIO))
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps(plan))
    return scenario_file, plan_file


def _knots_error(timeline: Timeline, times: np.ndarray) -> float:
    k = ugv_knots(timeline)
    p, v = np.column_stack([k["x"], k["y"]]), np.column_stack([k["vx"], k["vy"]])
    shown = hermite_at(k["t"], p, v, times)
    truth = np.array([timeline.ugv_state(t)[:2] for t in times])
    return float(np.max(np.linalg.norm(shown - truth, axis=1)))


def test_ugv_knots_follow_the_integration(scenario, plan) -> None:
    timeline = Timeline(scenario, plan)
    times = np.random.default_rng(1).uniform(timeline.T0, timeline.T_f, 500)
    assert _knots_error(timeline, times) <= DISPLAY_TOL + 1e-6


def test_reference_page_is_small_and_its_knots_follow_the_integration(planned_mission) -> None:
    code, out, _ = planned_mission
    page = out / "mission.html"
    assert code == 0 and page.is_file()
    size = page.stat().st_size
    assert size < 5_000_000, f"mission.html is {size / 1e6:.2f} MB"
    plan = json.loads((out / "plan.json").read_text())
    timeline = Timeline(load_scenario(CASE_STUDY), plan)
    times = np.random.default_rng(2).uniform(timeline.T0, timeline.T_f, 400)
    assert _knots_error(timeline, times) <= DISPLAY_TOL + 1e-6
    data = json.loads(re.search(r'<script id="ptr-mission-data" type="application/json">(.*?)</script>',
                                page.read_text(), re.S).group(1))
    assert len(data["sorties"]) == len(plan["sorties"]) and data["T_f"] == pytest.approx(plan["T_f"])
    assert (data["T_f"] - data["T0"]) / data["speed"] <= PLAYBACK_S


def test_page_carries_its_libraries_and_data_inline(scenario, plan) -> None:
    text = render_html(scenario, plan)
    assert "<script src=" not in text and "<link " not in text
    assert "window.ptrViewer" in text and "Bokeh" in text
    data = json.loads(re.search(r'id="ptr-mission-data" type="application/json">(.*?)</script>', text, re.S).group(1))
    assert data["by_uav"] == [[0], [1]]
    assert "Independent check not run" in text


@pytest.mark.parametrize("duration", [60.0, 1000.0, 6533.5, 40_000.0])
def test_default_speed_plays_a_mission_in_under_a_minute(duration: float) -> None:
    speed = default_speed(duration)
    assert speed in SPEEDS and duration / speed <= PLAYBACK_S
    smaller = [s for s in SPEEDS if s < speed]
    assert not smaller or duration / smaller[-1] > PLAYBACK_S  # the slowest such speed


def test_view_writes_beside_the_plan_with_the_given_scenario(files, capsys) -> None:
    scenario_file, plan_file = files
    assert main(["view", str(plan_file), "--scenario", str(scenario_file)]) == 0
    page = plan_file.parent / "mission.html"
    assert page.is_file() and "passes the check" in capsys.readouterr().out
    assert "data-verdict='OK'" in page.read_text()
    assert not [p for p in plan_file.parent.iterdir() if p.name.startswith(".")]


def test_view_finds_scenario_toml_beside_the_plan_and_writes_to_out(files, tmp_path) -> None:
    scenario_file, plan_file = files
    scenario_file.rename(plan_file.parent / "scenario.toml")
    assert main(["view", str(plan_file), "--out", str(tmp_path / "elsewhere.html")]) == 0
    assert (tmp_path / "elsewhere.html").is_file() and not (plan_file.parent / "mission.html").exists()


def test_view_shows_a_failing_plan_with_exit_0(files, plan, capsys) -> None:
    scenario_file, plan_file = files
    bad = copy.deepcopy(plan)
    bad["ugv"]["x"][5][:2] = [1000.0, -400.0]
    plan_file.write_text(json.dumps(bad))
    assert main(["view", str(plan_file), "--scenario", str(scenario_file)]) == 0
    assert "FAILS the check" in capsys.readouterr().out
    text = (plan_file.parent / "mission.html").read_text()
    assert "data-verdict='FAILED'" in text and "ugv.node_obstacles" in text


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda p, d: p.unlink(), "no such plan file"),
        (lambda p, d: p.write_text("{not json"), "not valid JSON"),
        (lambda p, d: p.write_text(json.dumps({k: v for k, v in d.items() if k != "ugv"})), "ugv"),
        (lambda p, d: p.write_text(json.dumps({**d, "ugv": {**d["ugv"], "x": "nope"}})), "ugv.x"),
        (lambda p, d: p.write_text(json.dumps({**d, "scenario": "elsewhere"})), "elsewhere"),
    ],
)
def test_view_bad_input_exits_2_and_writes_nothing(files, plan, capsys, edit, needle) -> None:
    scenario_file, plan_file = files
    edit(plan_file, plan)
    assert main(["view", str(plan_file), "--scenario", str(scenario_file)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (plan_file.parent / "mission.html").exists()


def test_view_without_scenario_needs_a_known_name(files, capsys) -> None:
    _, plan_file = files  # scenario "check-test": neither beside the plan nor shipped
    assert main(["view", str(plan_file)]) == 2
    err = capsys.readouterr().err
    assert "'check-test'" in err and "--scenario" in err
    assert not (plan_file.parent / "mission.html").exists()


def test_view_without_scenario_reports_an_unreadable_plan_first(tmp_path, capsys) -> None:
    assert main(["view", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert "no such plan file" in err and len(err.strip().splitlines()) == 1


def test_view_finds_the_shipped_scenario_of_the_plans_name(tmp_path, capsys) -> None:
    # a plan of the reference scenario that the check rejects (no sorties, a short mesh): still shown
    plan = {"format": "ptr-mission-plan/1", "scenario": "paper-case-study", "status": "failed", "T_f": 10.0,
            "reachable_set": {"K": [[0.0] * 4] * 2, "P_c": np.eye(4).tolist(), "P_e": np.eye(4).tolist(),
                              "T_rec": 1.0},
            "ugv": {"t": [0.0, 10.0], "x": [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]], "u": [[0.0, 0.0]] * 2},
            "windows": [], "sorties": [], "solver": {"ugv": {"iterations": 0, "converged": False, "time_s": 0.0,
                                                            "compile_s": 0.0}}}
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    assert main(["view", str(tmp_path / "plan.json")]) == 0
    assert "FAILS the check" in capsys.readouterr().out
    text = (tmp_path / "mission.html").read_text()
    assert "data-verdict='FAILED'" in text and "no sortie serves it" in text
