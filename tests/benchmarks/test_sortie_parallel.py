"""benchmarks/sortie_parallel.py: its comparison of two runs' flights."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from benchmarks.sortie_parallel import same_flights


def _sortie(shift: float = 0.0):
    def leg():
        return SimpleNamespace(trajectory=SimpleNamespace(t=np.arange(3.0), X=np.zeros((3, 4)), U=np.zeros((3, 2))))

    s = SimpleNamespace(launch=leg(), recovery=leg())
    s.recovery.trajectory.X[1, 0] += shift
    return s


def test_same_flights_is_bit_for_bit() -> None:
    assert same_flights(_sortie(), _sortie())
    assert not same_flights(_sortie(), _sortie(1e-300))
