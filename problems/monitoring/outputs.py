"""Output files that are never seen half-written.

- :func:`write_atomically`: one file, through a temporary file in the same
  folder, ``fsync`` and ``os.replace``: a reader sees the old file or the
  whole new one, whatever kills the writer.
- :func:`write_figure`: a Matplotlib figure, rendered in memory, then written
  as above.
- :class:`StagedOutputs`: a whole set of files (``plan.json``, the figures,
  ``report.md``) staged in a hidden folder beside them and moved into place
  only when every one is written. A run that fails or is killed before that
  leaves the previous run's files as they were; a staging folder left behind
  by a killed run is removed by the next one.
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

#: Prefix of the staging folders (hidden, inside the output folder).
STAGING_PREFIX = ".ptr-staging-"


def write_atomically(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder
    and an atomic rename: readers see the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = data.encode() if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o644)  # mkstemp creates 0600; outputs are meant to be shared
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_figure(fig: Any, path: str | Path, dpi: int) -> Path:
    """Render the Matplotlib figure ``fig`` as PNG in memory and write it to
    ``path`` atomically."""
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=dpi, format="png")
    write_atomically(path, buffer.getvalue())
    return Path(path)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True


def remove_stale_staging(out: str | Path) -> list[Path]:
    """Remove the staging folders in ``out`` whose process is gone (a run
    killed before it committed); return them."""
    removed = []
    for d in Path(out).glob(f"{STAGING_PREFIX}*"):
        try:
            pid = int(d.name[len(STAGING_PREFIX):].split("-", 1)[0])
        except ValueError:
            continue
        if d.is_dir() and not _pid_alive(pid):
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    return removed


class StagedOutputs:
    """Stage a set of output files and move them into ``out`` together.

    Use as a context manager::

        with StagedOutputs(out) as stage:
            write_atomically(stage.path("plan.json"), text)
            ...
            stage.commit(order=["report.md", "plan.json"])

    Files are written under :attr:`dir` (a hidden folder inside ``out``, on
    the same file system, so the moves are renames). :meth:`commit` moves
    them into ``out``, the ones named in ``order`` last and in that order;
    leaving the block without committing (an exception, a signal) removes the
    staging folder and touches nothing in ``out``.
    """

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)
        self.dir: Path | None = None
        self.committed: list[Path] = []

    def __enter__(self) -> StagedOutputs:
        self.out.mkdir(parents=True, exist_ok=True)
        remove_stale_staging(self.out)
        self.dir = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-", dir=self.out))
        return self

    def path(self, name: str) -> Path:
        """Where to write the output ``name`` while staging."""
        if self.dir is None:
            raise RuntimeError("StagedOutputs: use it as a context manager")
        return self.dir / name

    def commit(self, order: tuple[str, ...] | list[str] = ()) -> list[Path]:
        """Move every staged file into ``out`` (``order`` last, in order) and
        return their final paths."""
        if self.dir is None:
            raise RuntimeError("StagedOutputs: use it as a context manager")
        staged = sorted(p.name for p in self.dir.iterdir() if p.is_file() and not p.name.endswith(".tmp"))
        last = [n for n in order if n in staged]
        names = [n for n in staged if n not in last] + last
        for name in names:
            os.replace(self.dir / name, self.out / name)
            self.committed.append(self.out / name)
        fd = os.open(self.out, os.O_RDONLY)
        try:
            os.fsync(fd)  # make the renames durable
        finally:
            os.close(fd)
        return list(self.committed)

    def __exit__(self, *exc: object) -> None:
        if self.dir is not None:
            shutil.rmtree(self.dir, ignore_errors=True)
            self.dir = None
