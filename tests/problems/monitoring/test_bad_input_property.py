"""Property: any mutation of the reference scenario that breaks a rule of the
scenario format makes ``ptr-mission plan`` exit with status 2, print one
message naming the key at fault, no traceback, and write nothing."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from problems.monitoring.cli import main
from problems.monitoring.generate import to_toml
from problems.monitoring.uav import CASE_STUDY

with CASE_STUDY.open("rb") as fh:
    REFERENCE = tomllib.load(fh)

#: Keys whose value must be a float > 0 (or, for weights, >= 0).
POSITIVE = [
    "ugv.wheelbase", "ugv.v_max", "ugv.a_max", "uav.v_max", "uav.a_max", "uav.c1", "uav.c2", "uav.alpha",
    "uav.gamma_max", "planner.T_min",
]
NON_NEGATIVE = ["planner.w_time", "planner.w_input", "planner.w_gamma", "recovery.w_time", "recovery.w_energy",
                "launch.w_time", "launch.w_energy", "uav.monitor_reserve"]
REQUIRED = POSITIVE + NON_NEGATIVE + ["ugv.start", "ugv.final", "uav.count", "uav.epsilon", "uav.energy_max",
                                      "planner.intervals", "planner.window_nodes", "T0", "name", "format"]
TABLES = ["ugv", "uav", "planner", "recovery", "launch"]


def _set(data: dict, key: str, value: object) -> None:
    *head, last = key.split(".")
    node = data
    for part in head:
        node = node[part]
    if value is ...:
        del node[last]
    else:
        node[last] = value


mutations = st.one_of(
    st.tuples(st.just("missing"), st.sampled_from(REQUIRED), st.just(...)),
    st.tuples(st.just("negative"), st.sampled_from(POSITIVE),
              st.one_of(st.floats(max_value=0.0, allow_nan=False), st.just(float("inf")), st.just(float("nan")))),
    st.tuples(st.just("negative"), st.sampled_from(NON_NEGATIVE),
              st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False)),
    st.tuples(
        st.just("type"), st.sampled_from(POSITIVE + NON_NEGATIVE), st.text(alphabet="abcxyz", min_size=1, max_size=5)
    ),
    st.tuples(st.just("unknown"), st.sampled_from(TABLES),
              st.from_regex(r"[a-z]{3,8}", fullmatch=True).filter(lambda s: s not in {"count", "start", "final"})),
    st.tuples(st.just("count"), st.just("uav.count"), st.integers(max_value=0)),
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutation=mutations)
def test_mutated_scenario_exits_2_names_the_key_and_writes_nothing(tmp_path: Path, capsys, mutation) -> None:
    kind, key, value = mutation
    data = copy.deepcopy(REFERENCE)
    if kind == "unknown":
        if value in data[key]:
            return  # not a mutation
        data[key][value] = 1.0
        key = f"{key}.{value}"
    else:
        _set(data, key, value)
    folder = tmp_path / f"case{abs(hash(repr(mutation))) % 10**9}"
    folder.mkdir()
    scenario = folder / "bad.toml"
    scenario.write_text(to_toml(data))
    out = folder / "out"
    code = main(["plan", str(scenario), "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert code == 2, (mutation, captured.out[-500:])
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert key in lines[0], (key, lines[0])
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists()


def test_to_toml_round_trips_the_reference() -> None:
    assert tomllib.loads(to_toml(REFERENCE)) == REFERENCE


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_number_is_written_as_toml(value: float) -> None:
    data = copy.deepcopy(REFERENCE)
    data["T0"] = value
    text = to_toml(data)
    assert "T0 = " in text
    loaded = tomllib.loads(text)["T0"]
    assert loaded != loaded if value != value else loaded == value
