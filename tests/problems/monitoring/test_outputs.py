"""Outputs never seen half-written: atomic files, staged sets of files, and a
writer process killed (SIGKILL) at random instants."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from problems.monitoring import outputs
from problems.monitoring.outputs import STAGING_PREFIX, StagedOutputs, remove_stale_staging, write_atomically


def test_write_atomically_replaces_the_whole_file(tmp_path: Path) -> None:
    path = tmp_path / "plan.json"
    write_atomically(path, "old")
    write_atomically(path, b"new")
    assert path.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
    assert (path.stat().st_mode & 0o777) == 0o644


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "plan.json"
    write_atomically(path, "old")

    def fail(fd: int) -> None:
        raise OSError(28, "No space left on device (simulated)")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match="simulated"):
        write_atomically(path, "new " * 1000)
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]


def test_staged_outputs_move_in_together_in_order(tmp_path: Path, monkeypatch) -> None:
    moved: list[str] = []
    real = os.replace

    def record(src, dst):
        moved.append(Path(dst).name)
        real(src, dst)

    with StagedOutputs(tmp_path) as stage:
        for name in ("plan.json", "report.md", "fig3.png"):
            write_atomically(stage.path(name), name)
        assert sorted(p.name for p in tmp_path.iterdir()) == [stage.dir.name]  # nothing visible yet
        monkeypatch.setattr(outputs.os, "replace", record)
        stage.commit(order=("report.md", "plan.json"))
    assert moved == ["fig3.png", "report.md", "plan.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig3.png", "plan.json", "report.md"]
    assert all((tmp_path / n).read_text() == n for n in moved)


def test_leaving_without_commit_touches_nothing(tmp_path: Path) -> None:
    write_atomically(tmp_path / "plan.json", "first run")
    with pytest.raises(KeyboardInterrupt), StagedOutputs(tmp_path) as stage:
        write_atomically(stage.path("plan.json"), "second run")
        raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
    assert (tmp_path / "plan.json").read_text() == "first run"


def test_stale_staging_of_a_dead_process_is_removed_not_a_live_one(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f"{STAGING_PREFIX}{int(dead.stdout)}-abc"
    live = tmp_path / f"{STAGING_PREFIX}{os.getpid()}-def"
    for d in (stale, live):
        d.mkdir()
        (d / "plan.json").write_text("partial")
    assert remove_stale_staging(tmp_path) == [stale]
    assert not stale.exists() and live.exists()


WRITER = textwrap.dedent(
    """
    import hashlib, json, sys
    from problems.monitoring.outputs import StagedOutputs, write_atomically
    out = sys.argv[1]
    run = 0
    while True:
        run += 1
        with StagedOutputs(out) as stage:
            for name in ("fig3.png", "report.md", "plan.json"):
                body = (name + str(run)) * 200_000  # a few MB: writing takes a while
                digest = hashlib.sha256(body.encode()).hexdigest()
                write_atomically(stage.path(name), json.dumps({"run": run, "body": body, "sha256": digest}))
            stage.commit(order=("report.md", "plan.json"))
        print(run, flush=True)
    """
)


def _complete(path: Path) -> int:
    """The run that wrote ``path``; fails on a truncated or corrupted file."""
    content = json.loads(path.read_text())
    assert hashlib.sha256(content["body"].encode()).hexdigest() == content["sha256"], f"{path.name} is corrupted"
    return int(content["run"])


def test_a_writer_killed_at_random_never_leaves_a_truncated_file(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[3]
    env = {**os.environ, "PYTHONPATH": str(root)}
    rng = np.random.default_rng(5)
    runs_seen = set()
    for delay in rng.uniform(0.3, 2.0, size=6):
        proc = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], env=env, stdout=subprocess.PIPE)
        time.sleep(float(delay))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        visible = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
        runs = {p.name: _complete(p) for p in visible}
        # A kill between two renames of one commit may mix two consecutive runs
        # (plan.json, moved last, is never newer than the others), never more.
        if runs:
            assert set(runs) == {"fig3.png", "report.md", "plan.json"}
            assert max(runs.values()) - min(runs.values()) <= 1
            assert runs["plan.json"] <= min(runs["fig3.png"], runs["report.md"])
            runs_seen.add(runs["plan.json"])
    # The killed writers' staging folders are swept by the next run.
    with StagedOutputs(tmp_path) as stage:
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(STAGING_PREFIX)] == [stage.dir.name]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert runs_seen, "no writer got as far as one commit: lengthen the delays"
