"""The launch's certification conditions: which are missed, against which tolerances."""

from __future__ import annotations

import dataclasses
import math

from problems.monitoring.launch import ACCEPT, BACKUP_ACCEPT, LaunchConditions


def _all(value: float) -> LaunchConditions:
    return LaunchConditions(**dict.fromkeys((f.name for f in dataclasses.fields(LaunchConditions)), value))


def test_beyond_names_the_missed_conditions_in_order_and_a_nan_is_missed() -> None:
    measured = dataclasses.replace(_all(-1.0), end_velocity=2e-4, energy=math.nan, t_hi=1e-3)
    missed = measured.beyond(ACCEPT)
    assert list(missed) == ["end_velocity", "energy"]  # t_hi = 1e-3 s is within ACCEPT's 1 ms
    assert missed["end_velocity"] == 2e-4 and math.isnan(missed["energy"])
    assert _all(0.0).beyond(BACKUP_ACCEPT) == {}  # every bound met exactly: certified
    assert list(_all(1e-12).beyond(BACKUP_ACCEPT)) == ["node_speed", "speed", "acceleration", "energy", "t_lo",
                                                        "t_hi"]


def test_the_backups_dense_recheck_is_at_least_as_strict_as_ptrs_acceptance() -> None:
    accept, backup = ACCEPT.as_dict(), BACKUP_ACCEPT.as_dict()
    assert accept.keys() == backup.keys()
    assert all(backup[k] <= accept[k] for k in accept)
