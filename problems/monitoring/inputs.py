"""Reading a scenario and a plan file for the commands that take both
(``ptr-mission check`` and ``simulate``): one message for whatever is wrong."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from problems.monitoring.scenario import Scenario, ScenarioError, load_scenario, with_clusters


class InputError(ValueError):
    """The scenario or the plan file cannot be read; the message says which and why."""


def read_plan_json(plan_path: str | Path) -> Any:
    """The plan file's JSON content (not yet checked against the format), or ``InputError``."""
    path = Path(plan_path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such plan file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
    except json.JSONDecodeError as err:
        raise InputError(f"{path}: not valid JSON: {err}") from None


def read_inputs(scenario_path: str | Path, plan_path: str | Path) -> tuple[Scenario, dict[str, Any]]:
    """The validated scenario and the plan's JSON content, or ``InputError``.
    When the plan's clusters were computed (its ``clustering.source`` is
    ``"computed"``, or the scenario lists targets without clusters), the
    scenario returned has the plan's clusters (:func:`plan_clusters`)."""
    try:
        scenario = load_scenario(scenario_path)
    except ScenarioError as err:
        raise InputError(str(err)) from None
    plan = read_plan_json(plan_path)
    return plan_clusters(scenario, plan, str(plan_path)), plan


def plan_clusters(scenario: Scenario, plan: Any, where: str = "plan") -> Scenario:
    """``scenario`` with the clusters the plan formed, read from its
    ``windows[].targets`` in visiting order, when the plan says they were
    computed or the scenario has none (version 2's ``[[targets]]``);
    ``scenario`` itself otherwise. ``InputError`` when they are not a
    partition of the scenario's targets into clusters of at most ``uav.count``."""
    record = plan.get("clustering") if isinstance(plan, dict) else None
    computed = isinstance(record, dict) and record.get("source") == "computed"
    if not computed and scenario.clustering != "pending":
        return scenario
    windows = plan.get("windows") if isinstance(plan, dict) else None
    if not isinstance(windows, list) or not all(
        isinstance(w, dict) and isinstance(w.get("targets"), list)
        and all(isinstance(j, int) and not isinstance(j, bool) for j in w["targets"]) for w in windows
    ):
        raise InputError(f"{where}: windows[].targets: must be lists of target numbers (the computed clusters)")
    try:
        return with_clusters(scenario, [w["targets"] for w in windows], "computed")
    except ScenarioError as err:
        raise InputError(f"{where}: windows[].targets, the computed clusters: {err}") from None
