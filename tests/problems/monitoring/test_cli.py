"""``ptr-mission``: the whole reference mission planned once through the
command line, its outputs, and bad input (exit 2, nothing written)."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import ptr
from problems.monitoring.check import STATUSES, check_plan, format_report
from problems.monitoring.cli import main
from problems.monitoring.scenario import load_scenario
from problems.monitoring.uav import CASE_STUDY

REQUIRED = {"format", "scenario", "status", "T_f", "reachable_set", "ugv", "windows", "sorties", "solver"}


@pytest.fixture(scope="module")
def planned(planned_mission):
    code, out, _ = planned_mission
    return code, out


def test_plan_exits_0_and_writes_plan_figures_viewer_and_report(planned) -> None:
    code, out = planned
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert {"plan.json", "report.md", "fig3_mission_map.png", "fig4_zoom.png", "fig5_speeds.png",
            "mission.html"} <= names
    assert not [n for n in names if n.endswith(".tmp")], "a temporary file was left behind"
    assert not [n for n in names if n.startswith(".")], "a staging folder or hidden file was left behind"


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_a_run_failing_while_writing_leaves_the_previous_outputs_untouched(planned_mission, monkeypatch,
                                                                          tmp_path) -> None:
    import shutil

    import problems.monitoring.mission as mission_module
    import problems.monitoring.report as report_module

    _, first, mission = planned_mission
    out = tmp_path / "out"
    shutil.copytree(first, out)
    before = _snapshot(out)
    monkeypatch.setattr(mission_module, "plan_mission", lambda *a, **k: mission)

    def broken(*args, **kwargs):
        raise RuntimeError("disk full (simulated)")

    # The plan and the figures are written, then the report fails: nothing of
    # the second run may show, nothing of the first may change.
    monkeypatch.setattr(report_module, "render_report", broken)
    with pytest.raises(RuntimeError, match="simulated"):
        main(["plan", "--out", str(out), "--quiet"])
    assert _snapshot(out) == before

    # A clean second run over the same folder replaces the first cleanly.
    monkeypatch.undo()
    monkeypatch.setattr(mission_module, "plan_mission", lambda *a, **k: mission)
    (out / "plan.json").write_text("{}")  # so that the replacement is visible
    assert main(["plan", "--out", str(out), "--quiet"]) == 0
    after = _snapshot(out)
    assert set(after) == set(before)
    assert json.loads(after["plan.json"])["format"] == "ptr-mission-plan/1"


@pytest.mark.parametrize("module", ["problems.monitoring.check", "problems.monitoring.figures"])
def test_a_package_module_that_does_not_import_is_an_error_not_a_skipped_check(
    planned_mission, monkeypatch, tmp_path, module
) -> None:
    """Review P10: ``plan`` swallowed the ImportError of its own checker or
    figures, skipped them and exited 0. Now the import fails first: nothing is
    planned, nothing is written."""
    import problems.monitoring.mission as mission_module

    _, _, mission = planned_mission
    calls = []
    monkeypatch.setattr(mission_module, "plan_mission", lambda *a, **k: calls.append(1) or mission)
    monkeypatch.setitem(sys.modules, module, None)  # its import now raises ImportError
    out = tmp_path / "out"
    with pytest.raises(ImportError, match=module.replace(".", r"\.")):
        main(["plan", "--out", str(out), "--quiet"])
    assert not calls and not out.exists()


def test_a_ugv_solve_that_stalled_keeps_its_ptr_status_in_the_plan_file(planned_mission, monkeypatch,
                                                                       tmp_path) -> None:
    """Review P10: the plan format's ``status`` has four values and folds
    stalled, subproblem_failed and subproblem_unbounded into "failed"; the
    extra key ``status_detail`` keeps ptr's label. The reference mission with
    its UGV result marked stalled: exit 1, status "failed", status_detail
    "stalled", and the independent checker still reads the plan without a
    format complaint."""
    import problems.monitoring.mission as mission_module

    _, _, mission = planned_mission
    result = dataclasses.replace(mission.ugv.result, status=ptr.Status.STALLED, message=ptr.Status.STALLED.message)
    stalled = dataclasses.replace(mission, ugv=dataclasses.replace(mission.ugv, result=result))
    monkeypatch.setattr(mission_module, "plan_mission", lambda *a, **k: stalled)
    out = tmp_path / "out"
    assert main(["plan", "--out", str(out), "--quiet"]) == 1
    plan = json.loads((out / "plan.json").read_text())
    assert plan["status"] == "failed" and plan["status_detail"] == "stalled"
    assert plan["solver"]["ugv"]["converged"] is False
    report = check_plan(load_scenario(CASE_STUDY), plan)
    assert not report.malformed and report.status == "failed"
    assert report.ok, format_report(report)  # the same trajectory as the converged plan


@pytest.mark.parametrize("status", list(ptr.Status))
def test_the_plan_status_is_one_of_the_formats_and_the_detail_is_ptrs_label(planned_mission, status) -> None:
    _, _, mission = planned_mission
    result = dataclasses.replace(mission.ugv.result, status=status)
    m = dataclasses.replace(mission, ugv=dataclasses.replace(mission.ugv, result=result))
    assert m.status in STATUSES
    assert m.status_detail == status.label
    assert (m.status == "failed") == (status not in (ptr.Status.CONVERGED, ptr.Status.MAX_ITERATIONS,
                                                     ptr.Status.SUBPROBLEM_INFEASIBLE))


def test_plan_file_follows_the_format(planned) -> None:
    _, out = planned
    plan = json.loads((out / "plan.json").read_text())
    assert REQUIRED <= plan.keys()
    assert plan["format"] == "ptr-mission-plan/1" and plan["status"] == "converged"
    scenario = load_scenario(CASE_STUDY)
    N = scenario.N
    assert len(plan["ugv"]["t"]) == N + 1 and len(plan["ugv"]["x"][0]) == 4 and len(plan["ugv"]["u"][0]) == 2
    assert plan["T_f"] == plan["ugv"]["t"][-1]
    assert [w["cluster"] for w in plan["windows"]] == list(range(len(scenario.clusters)))
    assert sorted(s["target"] for s in plan["sorties"]) == list(range(len(scenario.targets)))
    for key in ("iterations", "converged", "time_s", "compile_s"):
        assert key in plan["solver"]["ugv"]


def test_planned_mission_passes_the_independent_check(planned) -> None:
    _, out = planned
    plan = json.loads((out / "plan.json").read_text())
    report = check_plan(load_scenario(CASE_STUDY), plan)
    assert report.ok, "\n".join(v.message for v in report.violations)


def test_report_has_the_monitoring_times_and_the_check(planned) -> None:
    _, out = planned
    text = (out / "report.md").read_text()
    plan = json.loads((out / "plan.json").read_text())
    assert "Total monitoring time" in text and "Independent check:** passed" in text
    for s in plan["sorties"]:
        assert s["t_e"] - s["t_b"] == pytest.approx(s["monitoring_s"])
        # The optimized recovery leaves no earlier than the linear law's t_r - T_rec.
        assert s["monitoring_s"] >= s["monitoring_linear_s"] - 1e-6


def test_check_command_passes_the_plan(planned, capsys) -> None:
    _, out = planned
    assert main(["check", str(CASE_STUDY), str(out / "plan.json")]) == 0


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda t: t.replace("v_max = 10.0", "v_max = -10.0", 1), "ugv.v_max"),
        (lambda t: t.replace("intervals = 34", "intervals = 3.5"), "planner.intervals"),
        (lambda t: t + "\n[bogus]\nx = 1\n", "bogus"),
    ],
)
def test_bad_scenario_exits_2_and_writes_nothing(tmp_path: Path, capsys, edit, needle) -> None:
    scenario = tmp_path / "bad.toml"
    scenario.write_text(edit(CASE_STUDY.read_text()))
    out = tmp_path / "out"
    assert main(["plan", str(scenario), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_missing_scenario_exits_2(tmp_path: Path, capsys) -> None:
    assert main(["plan", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "out")]) == 2
    assert "no such scenario file" in capsys.readouterr().err


def test_a_target_without_a_feasible_sortie_is_one_message_and_nothing_written(planned_mission, monkeypatch,
                                                                               tmp_path, capsys) -> None:
    """A UGV plan that leaves a target no feasible launch (seen on a generated
    scenario) ends ``plan`` with exit 1 and one message naming the target, its
    cluster and UAV: no traceback, no file."""
    import problems.monitoring.launch as launch_module
    import problems.monitoring.mission as mission_module

    _, _, mission = planned_mission
    monkeypatch.setattr(mission_module, "plan_ugv", lambda *a, **k: mission.ugv)
    real = launch_module.LaunchPlanner.plan

    def infeasible_for_target_7(self, p_m, *args, **kwargs):
        if np.allclose(p_m, mission.scenario.targets[7]):
            raise ValueError("no feasible launch to p_m (simulated)")
        return real(self, p_m, *args, **kwargs)

    monkeypatch.setattr(launch_module.LaunchPlanner, "plan", infeasible_for_target_7)
    out = tmp_path / "out"
    assert main(["plan", "--out", str(out), "--quiet", "--workers", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    target = next(s for s in mission.sorties if s.target == 7)
    assert err == [f"ptr-mission: the UAV sorties cannot be planned: target 7 (cluster {target.cluster}, "
                   f"UAV {target.uav}): no feasible launch to p_m (simulated)"]
    assert not out.exists() or not any(out.iterdir())
