"""JAX's configuration for ptr, applied once when ``ptr`` is imported (see the
package docstring): 64-bit floats, and the persistent compilation cache."""

from __future__ import annotations

import os

import jax

if os.environ.get("PTR_KEEP_JAX_PRECISION", "") != "1":
    jax.config.update("jax_enable_x64", True)


def _compilation_cache_dir() -> str | None:
    """Where ptr puts JAX's persistent compilation cache (None: leave it alone)."""
    choice = os.environ.get("PTR_JAX_CACHE", "")
    if choice == "0" or os.environ.get("JAX_COMPILATION_CACHE_DIR") or jax.config.jax_compilation_cache_dir:
        return None
    if choice:
        return choice
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "ptr", "jax")


if (_cache_dir := _compilation_cache_dir()) is not None:
    jax.config.update("jax_compilation_cache_dir", _cache_dir)
    # ptr's models compile in 0.1-5 s each: cache them all, not only those over JAX's default 1 s.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.1)
