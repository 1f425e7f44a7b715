"""Problem registry: plugins found by name.

A plugin registers a *factory* (keyword arguments -> :class:`ptr.Problem`)
either in code, with :func:`register`, or from any installed package through
the entry-point group ``ptr.problems``::

    [project.entry-points."ptr.problems"]
    my_problem = "my_package.my_module:make_problem"

Entry points are read lazily, the first time a name is looked up or listed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib.metadata import entry_points
from typing import Any

ENTRY_POINT_GROUP = "ptr.problems"

Factory = Callable[..., Any]
_factories: dict[str, Factory] = {}
_settings: dict[str, dict[str, Any]] = {}
_entry_points_loaded = False


def register(name: str, settings: Mapping[str, Any] | None = None) -> Callable[[Factory], Factory]:
    """Decorator registering a problem factory under ``name``.

    ``settings`` are the keyword arguments of :class:`ptr.Settings` the problem
    was tuned with (see :func:`recommended_settings`).
    """

    def decorate(factory: Factory) -> Factory:
        existing = _factories.get(name)
        if existing is not None and existing is not factory:
            raise ValueError(f"a problem named {name!r} is already registered ({existing.__module__})")
        _factories[name] = factory
        _settings[name] = dict(settings or {})
        return factory

    return decorate


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in _factories:
            _factories[ep.name] = ep.load()


def available() -> list[str]:
    """Names of every registered problem, sorted."""
    _load_entry_points()
    return sorted(_factories)


def get(name: str) -> Factory:
    """The factory registered under ``name``; ``KeyError`` lists the known ones."""
    _load_entry_points()
    try:
        return _factories[name]
    except KeyError:
        raise KeyError(f"no problem named {name!r}; registered: {', '.join(available()) or 'none'}") from None


def recommended_settings(name: str) -> dict[str, Any]:
    """The ``ptr.Settings`` keyword arguments registered with problem ``name``."""
    get(name)
    return dict(_settings.get(name, {}))
