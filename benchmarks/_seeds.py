"""Seed ranges on the command line, and running one task per seed on at most two processes."""

from __future__ import annotations

import functools
import multiprocessing as mp
import traceback
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

#: The most processes a benchmark here runs at once (the machine has 2 cores, shared).
MAX_WORKERS = 2


def parse_seeds(text: str) -> list[int]:
    """``A:B`` (A <= seed < B) or ``A,B,C``; a ``ValueError`` names what is wrong."""
    try:
        if ":" in text:
            a, b = text.split(":", 1)
            seeds = list(range(int(a), int(b)))
        else:
            seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--seeds {text!r}: give A:B or A,B,C (integers)") from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds {text!r}: no seeds, or a negative one")
    return seeds


def _guarded(task: Callable[..., dict], seed: int, **kwargs: Any) -> dict:
    try:
        return task(seed, **kwargs)
    except Exception as err:  # a benchmark row, not a crash of the whole run
        return {"seed": seed, "error": "".join(traceback.format_exception_only(type(err), err)).strip()}


def map_seeds(
    task: Callable[..., dict],
    seeds: list[int],
    workers: int = 1,
    on_row: Callable[[dict], None] | None = None,
    **kwargs: Any,
) -> list[dict]:
    """``task(seed, **kwargs)`` for every seed on ``min(workers, 2)`` spawned
    processes (one: in this process); a task that raises gives a row
    ``{"seed", "error"}``. Rows come back in seed order; ``on_row`` sees
    each as it finishes."""
    workers = max(1, min(MAX_WORKERS, workers))
    fn = functools.partial(_guarded, task, **kwargs)
    rows: dict[int, dict] = {}
    if workers == 1:
        for seed in seeds:
            rows[seed] = fn(seed)
            if on_row is not None:
                on_row(rows[seed])
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(fn, seed): seed for seed in seeds}
            for fut in as_completed(futures):
                rows[futures[fut]] = fut.result()
                if on_row is not None:
                    on_row(rows[futures[fut]])
    return [rows[s] for s in seeds]
