"""Reading a scenario and a plan file for the commands that take both
(``ptr-mission check`` and ``simulate``): one message for whatever is wrong."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from problems.monitoring.scenario import Scenario, ScenarioError, load_scenario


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
    """The validated scenario and the plan's JSON content, or ``InputError``."""
    try:
        scenario = load_scenario(scenario_path)
    except ScenarioError as err:
        raise InputError(str(err)) from None
    return scenario, read_plan_json(plan_path)
