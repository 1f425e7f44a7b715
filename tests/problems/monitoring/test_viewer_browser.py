"""The viewer in a real browser (headless Chromium, see ``browser.py``), on the reference mission that
``ptr-mission plan`` wrote (out/mission.html): the slider moves every vehicle to where the plan's
integrated trajectories put it (within a metre), the play button plays, the page makes no console error
and no network request; a plan that fails the check shows its verdict and its violations on the map; the
sweep's index sorts."""

from __future__ import annotations

import copy
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from problems.monitoring.check import check_plan
from problems.monitoring.cli import main
from problems.monitoring.scenario import load_scenario
from problems.monitoring.sweep import SweepRow
from problems.monitoring.sweep_index import write_index
from problems.monitoring.timeline import Timeline
from problems.monitoring.uav import CASE_STUDY
from problems.monitoring.viewer import PLAYBACK_S
from tests.problems.monitoring.browser import chromium, open_file

POSITION_TOL = 1.0  # m, what the page shows against the plan's integrated trajectories


@pytest.fixture(scope="module")
def browser():
    with chromium() as b:
        yield b


@pytest.fixture(scope="module")
def reference(planned_mission):
    code, out, _ = planned_mission
    assert code == 0
    scenario = load_scenario(CASE_STUDY)
    plan = json.loads((out / "plan.json").read_text())
    return out / "mission.html", scenario, plan, Timeline(scenario, plan)


def _shown(page) -> dict:
    """What the readout displays: the time and, per vehicle, x, y and (for the UAVs) the phase."""
    t = float(page.locator("#ptr-t").text_content())
    rows = {}
    for tr in page.locator("tr[data-vehicle]").all():
        who = tr.get_attribute("data-vehicle")
        rows[who] = (float(tr.locator("td.x").text_content()), float(tr.locator("td.y").text_content()),
                     tr.get_attribute("data-phase"))
    return {"t": t, "rows": rows}


def _assert_matches_plan(shown: dict, timeline: Timeline) -> set[str]:
    """Every displayed position within POSITION_TOL of the plan's integration at the displayed time, and
    every displayed phase the plan's; returns the UAV phases seen."""
    t = shown["t"]
    rows = shown["rows"]
    assert set(rows) == {"UGV", *(f"UAV {i}" for i in range(timeline.uav_count))}
    g = timeline.ugv_state(t)
    assert np.hypot(rows["UGV"][0] - g[0], rows["UGV"][1] - g[1]) <= POSITION_TOL, (t, rows["UGV"], g[:2])
    phases = set()
    for i in range(timeline.uav_count):
        x, y, phase = rows[f"UAV {i}"]
        p = timeline.uav_position(i, t)
        expected_phase = timeline.phase(i, t)[0]
        assert phase == expected_phase, f"t = {t}: UAV {i} shown {phase}, planned {expected_phase}"
        assert np.hypot(x - p[0], y - p[1]) <= POSITION_TOL, f"t = {t}: UAV {i} shown at ({x}, {y}), plan {p}"
        phases.add(phase)
    return phases


def _markers(page) -> dict:
    return page.evaluate("""() => {
        const doc = Bokeh.documents[0];
        const u = doc.get_model_by_name('uav_markers').data, g = doc.get_model_by_name('ugv_marker').data;
        return {ugv: [g.x[0], g.y[0]], uavs: Array.from(u.x).map((x, i) => [x, u.y[i]])};
    }""")


def _set_slider(page, t: float) -> None:
    """Move the slider's value as a drag does (the model's value; the page's callbacks do the rest)."""
    page.evaluate("(t) => { Bokeh.documents[0].get_model_by_name('time_slider').value = t; }", t)
    page.wait_for_function("(t) => window.ptrViewer.state() !== null && Math.abs(window.ptrViewer.state().t - t) "
                           "< 1e-6", arg=t)


def test_slider_moves_every_vehicle_along_its_integrated_trajectory(browser, reference, tmp_path) -> None:
    path, _, _, timeline = reference
    opened = open_file(browser, path)
    page = opened.page
    # three times in the middle of a launch, a monitoring and a recovery, rounded to the slider's step
    s = timeline.sorties[len(timeline.sorties) // 2]
    times = [round((s.t_l + s.t_b) / 2, 1), round((s.t_b + s.t_e) / 2, 1), round((s.t_e + s.t_r) / 2, 1)]
    seen = set()
    for t in times:
        _set_slider(page, t)
        shown = _shown(page)
        assert shown["t"] == pytest.approx(t, abs=1e-9)
        seen |= _assert_matches_plan(shown, timeline)
        markers = _markers(page)  # the map's markers are where the readout says
        assert markers["ugv"] == pytest.approx(list(shown["rows"]["UGV"][:2]), abs=0.01)
        for i, xy in enumerate(markers["uavs"]):
            assert xy == pytest.approx(list(shown["rows"][f"UAV {i}"][:2]), abs=0.01)

    # the mouse: clicks on the slider's track, at three places
    track = page.locator(".noUi-target").first
    box = track.bounding_box()
    previous = None
    for frac in (0.2, 0.5, 0.8):
        page.mouse.click(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)
        page.wait_for_function("(p) => window.ptrViewer.state().t !== p", arg=previous if previous is not None
                               else -1.0)
        page.wait_for_timeout(350)  # the slider ignores a second tap within its 300 ms transition
        shown = _shown(page)
        T0, T_f = timeline.T0, timeline.T_f
        assert abs(shown["t"] - (T0 + frac * (T_f - T0))) < 0.03 * (T_f - T0), (frac, shown["t"])
        seen |= _assert_matches_plan(shown, timeline)
        previous = shown["t"]
    assert {"launch", "monitoring", "recovery", "on_ugv"} <= seen, seen
    shot = tmp_path / "viewer.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
    if os.environ.get("PTR_VIEWER_SCREENSHOT"):
        shutil.copy(shot, os.environ["PTR_VIEWER_SCREENSHOT"])
    assert opened.console_errors == []
    assert opened.other_requests == []
    page.close()


def test_play_button_plays_the_mission_in_under_a_minute_and_pauses(browser, reference) -> None:
    path, _, _, timeline = reference
    opened = open_file(browser, path)
    page = opened.page
    speed = float(page.evaluate("Bokeh.documents[0].get_model_by_name('speed_select').value"))
    duration = timeline.T_f - timeline.T0
    assert duration / speed <= PLAYBACK_S < 60.0  # the default speed plays the whole mission in under a minute
    assert page.get_by_text(f"whole mission plays in {duration / speed:.0f} s").count() == 1
    page.get_by_role("button", name="\u25B6 Play").click()
    page.wait_for_function(f"window.ptrViewer.state().t > {timeline.T0 + 2 * speed}")
    page.get_by_role("button", name="\u275A\u275A Pause").click()
    stopped = page.evaluate("window.ptrViewer.state().t")
    page.wait_for_timeout(400)
    assert page.evaluate("window.ptrViewer.state().t") == stopped
    assert not page.evaluate("window.ptrViewer.playing()")
    _assert_matches_plan(_shown(page), timeline)
    # played from near the end, it stops at T_f
    _set_slider(page, round(timeline.T_f - speed, 1))
    page.get_by_role("button", name="\u25B6 Play").click()
    page.wait_for_function("!window.ptrViewer.playing()", timeout=30_000)
    assert _shown(page)["t"] == pytest.approx(timeline.T_f, abs=0.01)
    assert opened.console_errors == [] and opened.other_requests == []
    page.close()


def test_panels_follow_the_time_and_the_selected_uav(browser, reference) -> None:
    path, _, _, timeline = reference
    opened = open_file(browser, path)
    page = opened.page
    s = timeline.sorties[3]
    t = round((s.t_b + s.t_e) / 2, 1)
    _set_slider(page, t)
    locations = page.evaluate("""() => ['cursor_phases', 'cursor_speed', 'cursor_energy'].map(
        n => Bokeh.documents[0].get_model_by_name(n).location)""")
    assert locations == pytest.approx([t, t, t])
    page.get_by_role("button", name=f"UAV {s.uav}", exact=True).click()
    page.wait_for_function(f"Bokeh.documents[0].get_model_by_name('uav_pick').active === {s.uav}")
    title = page.evaluate("Bokeh.documents[0].get_model_by_name('energy').title.text")
    assert title.startswith(f"UAV {s.uav}:")
    row = page.locator(f"tr[data-vehicle='UAV {s.uav}']")
    assert row.get_attribute("class") == "sel"
    # the energy shown is the flight energy since launch, flat while monitoring: the launch's
    energy = float(row.locator("td.e").text_content())
    launch_energy = float(timeline.energy_curve(s)[1][np.searchsorted(timeline.energy_curve(s)[0], s.t_b) - 1])
    assert energy == pytest.approx(launch_energy, rel=2e-3)
    assert "monitoring" in row.locator("td.phase").text_content()
    # "follow the UGV" keeps the map centred on it as the time moves
    page.get_by_text("follow the UGV").click()
    later = round(t + 600.0, 1)
    _set_slider(page, later)
    centre = page.evaluate("""() => {
        const fig = Bokeh.documents[0].get_model_by_name('map');
        return [(fig.x_range.start + fig.x_range.end) / 2, (fig.y_range.start + fig.y_range.end) / 2];
    }""")
    assert centre == pytest.approx(list(timeline.ugv_state(later)[:2]), abs=POSITION_TOL)
    assert opened.console_errors == []
    page.close()


def test_hover_on_a_target_shows_its_budget_and_times(browser, reference) -> None:
    path, _, _, timeline = reference
    opened = open_file(browser, path)
    page = opened.page
    s = timeline.sorties[0]
    xy = page.evaluate("""([x, y]) => {
        const fig = Bokeh.documents[0].get_model_by_name('map');
        const view = Bokeh.index.find_one(fig);
        const r = view.canvas_view.el.getBoundingClientRect();
        return [r.left + view.frame.x_scale.compute(x), r.top + view.frame.y_scale.compute(y)];
    }""", [float(s.p_m[0]), float(s.p_m[1])])
    page.mouse.move(xy[0] + 1, xy[1] + 1)
    page.mouse.move(xy[0], xy[1])
    tip = page.locator(".bk-tooltip-content").filter(has_text="gamma_e").first
    tip.wait_for(state="visible", timeout=10_000)
    text = tip.inner_text()
    for value in (f"{s.gamma:.1f}", f"{s.t_b:.1f}", f"{s.t_e:.1f}", f"{s.monitoring:.1f}"):
        assert value in text, (value, text)
    assert f"{s.target} (cluster {s.cluster})" in text
    page.close()


def test_a_plan_failing_the_check_shows_the_verdict_and_its_violations_on_the_map(browser, reference,
                                                                                  tmp_path) -> None:
    _, scenario, plan, _ = reference
    bad = copy.deepcopy(plan)
    k = 10
    bad["ugv"]["x"][k][1] += 300.0  # node 10 moved 300 m sideways: (18) misses it, and the next one
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "plan.json").write_text(json.dumps(bad))
    assert main(["view", str(folder / "plan.json"), "--scenario", str(CASE_STUDY)]) == 0
    report = check_plan(scenario, bad)
    assert not report.ok
    opened = open_file(browser, folder / "mission.html")
    page = opened.page
    verdict = page.locator("[data-verdict]")
    assert verdict.get_attribute("data-verdict") == "FAILED"
    assert f"{len(report.violations)} violations" in verdict.text_content()
    marks = page.evaluate("""() => {
        const d = Bokeh.documents[0].get_model_by_name('violations').data;
        return Array.from(d.x).map((x, i) => [x, d.y[i], d.where[i]]);
    }""")
    assert marks, "no violation marked on the map"
    node = np.array(bad["ugv"]["x"][k][:2])
    near = [m for m in marks if m[2] == f"node {k}" and np.hypot(m[0] - node[0], m[1] - node[1]) < 1.0]
    assert near, f"no mark at node {k} {node}: {marks}"
    # a click on a violation in the list moves the time to it
    page.locator("[data-verdict] a").filter(has_text=f"node {k}:").first.click()
    page.wait_for_function(f"Math.abs(window.ptrViewer.state().t - {bad['ugv']['t'][k]}) < 0.01")
    assert opened.console_errors == [] and opened.other_requests == []
    page.close()


def test_sweep_index_sorts_by_a_column_and_links_the_viewers(browser, tmp_path: Path) -> None:
    rows = [SweepRow(seed=s, ok=s != 3, status="converged", check_ok=s != 3, violations=int(s == 3), T_f=tf,
                     clusters=3, targets=9, N=21, ugv_iterations=50 + s, total_s=40.0)
            for s, tf in ((1, 5000.0), (2, 4000.0), (3, 6000.0))]
    for s in (1, 2, 3):
        (tmp_path / f"v{s}.html").write_text(f"<html><body><p id='who'>viewer {s}</p></body></html>")
    write_index(tmp_path / "index.html", rows, {s: f"v{s}.html" for s in (1, 2, 3)}, pending=[4])
    opened = open_file(browser, tmp_path / "index.html", ready="table#sweep", folder=True)
    page = opened.page

    def seeds() -> list[int]:
        return [int(s) for s in page.locator("tbody tr").evaluate_all("rs => rs.map(r => r.dataset.seed)")]

    assert seeds() == [1, 2, 3]
    header = page.locator("th", has_text="T_f")
    header.click()
    assert seeds() == [2, 1, 3]
    header.click()
    assert seeds() == [3, 1, 2]
    page.locator("th", has_text="ok").first.click()
    assert seeds()[0] == 3  # "NO" sorts before "yes"
    assert "Still running or queued (1): 4" in page.text_content("body")
    page.locator("tr[data-seed='2'] a").click()
    page.wait_for_selector("#who")
    assert page.text_content("#who") == "viewer 2"
    assert opened.console_errors == []
    assert opened.other_requests == [(tmp_path / "v2.html").resolve().as_uri()]
    page.close()


# --------------------------------------------------------------------------------------------------- a simulated run


@pytest.fixture(scope="module")
def run_pages(tmp_path_factory):
    """The viewer over two simulated runs of test_replan's plan with its forced stop (400-700 s): the fixed plan
    (both rendezvous lost) and the re-planned run (both saved); the scenario, the plan and the pages."""
    from problems.monitoring.reachable import recovery_law
    from problems.monitoring.replan import ReplanSettings
    from problems.monitoring.run_record import check_run_record, run_record
    from problems.monitoring.scenario import parse_scenario
    from problems.monitoring.simulate import simulate_plan
    from problems.monitoring.viewer import write_viewer
    from tests.problems.monitoring.test_check import SCENARIO
    from tests.problems.monitoring.test_replan import LOW, STOP, optimized_plan

    scenario = parse_scenario(copy.deepcopy(SCENARIO))
    plan = optimized_plan(scenario, recovery_law(scenario.uav))
    out = tmp_path_factory.mktemp("run_pages")
    pages = {}
    for name, replan in (("fixed", None), ("replanned", ReplanSettings())):
        report = simulate_plan(scenario, plan, runs=1, seed=0, model=LOW, disturbance=STOP, replan=replan)
        record = check_run_record(run_record(report, plan), plan)
        pages[name] = (write_viewer(out / f"{name}.html", scenario, plan, None, run=record), record)
    return scenario, plan, pages


def test_a_simulated_run_moves_the_vehicles_as_they_went_and_marks_replans_and_losses(browser, run_pages) -> None:
    scenario, plan, pages = run_pages
    timeline = Timeline(scenario, plan)
    path, record = pages["replanned"]
    opened = open_file(browser, path)
    page = opened.page
    u = record["run"]["ugv"]
    by_uav = {s["uav"]: s for s in record["run"]["sorties"]}
    for t in (420.0, 690.0, 820.0, 890.0):
        _set_slider(page, t)
        shown = _shown(page)
        rows = shown["rows"]
        assert set(rows) == {"UGV", "UGV plan", "UAV 0", "UAV 1"}
        actual = (np.interp(t, u["t"], u["x"]), np.interp(t, u["t"], u["y"]))
        assert np.hypot(rows["UGV"][0] - actual[0], rows["UGV"][1] - actual[1]) <= POSITION_TOL, (t, rows["UGV"])
        g = timeline.ugv_state(t)
        assert np.hypot(rows["UGV plan"][0] - g[0], rows["UGV plan"][1] - g[1]) <= POSITION_TOL
        for i, s in by_uav.items():
            f = s["flight"]
            x, y, phase = rows[f"UAV {i}"]
            assert np.hypot(x - np.interp(t, f["t"], f["x"]), y - np.interp(t, f["t"], f["y"])) <= POSITION_TOL
            expected = "launch" if t < s["t_b"] else "monitoring" if t < s["t_leave"] else "recovery"
            assert phase == expected, (t, i, phase, s["t_leave"])
    # At 820 s the stopped UGV is ~370 m behind its plan (the UAVs already fly their re-planned recoveries).
    _set_slider(page, 820.0)
    rows = _shown(page)["rows"]
    assert rows["UGV plan"][0] - rows["UGV"][0] == pytest.approx(2 * 300 - 4 * 0 + (820 - 700) * -2, abs=15.0)
    n = page.evaluate("() => Bokeh.documents[0].get_model_by_name('replans').data.t.length")
    assert n == len(record["run"]["replans"]) > 0
    header = page.locator("[data-run]").first.inner_text()
    assert "Simulated run 0" in header and "Rendezvous lost in this run: 0 of 2" in header
    assert opened.console_errors == [] and opened.other_requests == []
    page.close()

    path, record = pages["fixed"]
    opened = open_file(browser, path)
    page = opened.page
    lost = page.evaluate("() => Bokeh.documents[0].get_model_by_name('lost').data")
    assert len(lost["t"]) == 2 and set(lost["why"]) == {"position"}
    for k, s in enumerate(s for s in record["run"]["sorties"] if s["lost"]):  # the crosses at the UGV at t_r
        assert [lost["x"][k], lost["y"][k]] == pytest.approx(s["p_g"], abs=1e-6)
    assert page.evaluate("() => Bokeh.documents[0].get_model_by_name('replans')") is None
    _set_slider(page, 880.0)
    text = page.locator("tr[data-vehicle='UAV 0'] td.phase").inner_text()
    assert "LOST (position)" in text
    assert "Rendezvous lost in this run: 2 of 2" in page.locator("[data-run]").first.inner_text()
    assert opened.console_errors == [] and opened.other_requests == []
    page.close()
