"""Progress bars for the long commands (``ptr-mission sweep``, ``simulate --runs N``), with tqdm.

    with progress_bar(total=100, desc="sweep", unit="scenario") as bar:
        ...; bar.update(1); bar.set_postfix(failed=2)

The bar goes to standard error and shows done/total, the rate, the elapsed
time and the ETA, with the failures so far as a postfix. It is drawn only when
standard error is a terminal (a log file gets no carriage-return noise),
unless the environment variable ``PTR_PROGRESS`` says otherwise: ``1`` always,
``0`` never.
"""

from __future__ import annotations

import os
import sys
from typing import IO, Any

from tqdm import tqdm

ENV = "PTR_PROGRESS"


def enabled(stream: IO[str] | None = None) -> bool:
    """Whether to draw a bar on ``stream`` (default standard error): ``PTR_PROGRESS`` if set, else whether
    the stream is a terminal."""
    setting = os.environ.get(ENV, "").strip()
    if setting in ("0", "1"):
        return setting == "1"
    stream = stream if stream is not None else sys.stderr
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def progress_bar(total: int, desc: str, unit: str, file: IO[str] | None = None, **kwargs: Any) -> tqdm:
    """A tqdm bar over ``total`` items (disabled where :func:`enabled` says so)."""
    file = file if file is not None else sys.stderr
    return tqdm(total=total, desc=desc, unit=unit, file=file, disable=not enabled(file), dynamic_ncols=True,
                smoothing=0.1, **kwargs)


def write_line(bar: tqdm, text: str) -> None:
    """Print ``text`` on standard output without breaking the bar."""
    if bar.disable:
        print(text, flush=True)
    else:
        bar.write(text, file=sys.stdout)
