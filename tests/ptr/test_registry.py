"""Plugins are found by name, including through the ``ptr.problems`` entry points."""

from __future__ import annotations

from importlib.metadata import entry_points

import pytest

import ptr
from ptr import registry

TOYS = {
    "min_energy_double_integrator",
    "min_time_double_integrator",
    "brachistochrone",
    "bryson_denham",
    "unicycle_obstacles",
}


def test_toys_are_declared_as_entry_points() -> None:
    declared = {ep.name for ep in entry_points(group=registry.ENTRY_POINT_GROUP)}
    assert TOYS <= declared


def test_every_registered_name_builds_a_problem() -> None:
    assert TOYS <= set(ptr.available())
    for name in TOYS:
        problem = ptr.get(name)()
        assert isinstance(problem, ptr.Problem)
        assert problem.name == name
        ptr.Settings(**registry.recommended_settings(name))  # valid settings


def test_recommended_settings_round_trip() -> None:
    factory = ptr.register("tuned_for_test", settings={"max_iterations": 50})(lambda: None)
    try:
        assert registry.recommended_settings("tuned_for_test") == {"max_iterations": 50}
        assert ptr.Settings(**registry.recommended_settings("tuned_for_test")).max_iterations == 50
    finally:
        registry._factories.pop("tuned_for_test")
        registry._settings.pop("tuned_for_test")
    assert factory() is None


def test_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(KeyError, match=r"no problem named .nope.; registered: .*brachistochrone"):
        ptr.get("nope")


def test_a_second_factory_under_a_taken_name_is_refused() -> None:
    with pytest.raises(ValueError, match="already registered"):
        ptr.register("brachistochrone")(lambda: None)


def test_core_knows_no_plugin_by_name() -> None:
    """No problem name appears anywhere in ptr/ (the core imports nothing from problems/)."""
    from pathlib import Path

    core = Path(ptr.__file__).parent
    text = "\n".join(p.read_text() for p in core.glob("*.py"))
    for name in TOYS:
        assert name not in text
    assert "import problems" not in text and "from problems" not in text
