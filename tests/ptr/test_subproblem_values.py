"""How the subproblem stores parameter values (``ptr.subproblem._assign``,
``_set_if_changed``): the same object CVXPY's setter stores, and CVXPY's own
error for a value its check refuses."""

from __future__ import annotations

import re

import cvxpy as cp
import numpy as np
import pytest

from ptr.assembly import Values
from ptr.subproblem import _assign, _set_if_changed


@pytest.mark.parametrize("nonneg", [False, True])
def test_assign_stores_what_the_setter_stores(nonneg) -> None:
    value = np.abs(np.random.default_rng(0).normal(size=(3, 2)))
    value[0, 0] = np.inf
    a, b = cp.Parameter((3, 2), nonneg=nonneg), cp.Parameter((3, 2), nonneg=nonneg)
    _assign(a, value)
    b.value = value
    assert a.value is value and b.value is value


@pytest.mark.parametrize("bad", [np.array([[1.0, np.nan]]), np.array([[1.0, -1.0]]), np.ones((2, 1)),
                                 np.array([[1, 2]])])
def test_assign_leaves_what_the_check_might_refuse_to_cvxpy(bad) -> None:
    ours, theirs = cp.Parameter((1, 2), nonneg=True), cp.Parameter((1, 2), nonneg=True)
    try:
        theirs.value = bad
    except ValueError as err:
        with pytest.raises(ValueError, match=re.escape(str(err))):
            _assign(ours, bad)
    else:  # accepted (the int array, converted): stored alike
        _assign(ours, bad)
        assert ours.value.dtype == theirs.value.dtype and np.array_equal(ours.value, theirs.value)


def test_assign_sets_plain_values_slots() -> None:
    slot = Values((2,), "v")
    _assign(slot, [1.0, 2.0])
    assert slot.value == [1.0, 2.0]


def test_set_if_changed_keeps_equal_bits_and_takes_any_other() -> None:
    p = cp.Parameter(2)
    first = np.array([0.0, 1.0])
    _set_if_changed(p, first)
    _set_if_changed(p, np.array([0.0, 1.0]))
    assert p.value is first  # unchanged bits: not set again
    _set_if_changed(p, np.array([-0.0, 1.0]))  # equal, but not the same bits
    assert np.signbit(p.value[0])
    _set_if_changed(p, np.array([2.0, 1.0]))
    assert p.value[0] == 2.0
    w = cp.Parameter(nonneg=True)
    _set_if_changed(w, 3.0)
    _set_if_changed(w, 4.0)
    assert w.value == 4.0
