"""ptr: penalized-trust-region sequential convex programming for optimal control.

Importing ``ptr`` switches JAX to 64-bit floats (``jax_enable_x64``), once and
here only: trajectory optimization on kilometre scales needs double precision,
and every function ``ptr`` traces relies on it. Set the environment variable
``PTR_KEEP_JAX_PRECISION=1`` before importing to leave JAX's setting alone (the
solver then refuses to run in 32-bit mode rather than silently losing digits).

Importing ``ptr`` also turns on JAX's persistent compilation cache, so that a
new process reuses the XLA executables an earlier one compiled for the same
problem (the quadrotor of ``benchmarks/openscvx_peer.py``: JIT 4-5 s cold, under
2 s cached). The cache lives in ``$XDG_CACHE_HOME/ptr/jax`` (``~/.cache/ptr/jax``);
``PTR_JAX_CACHE=/some/dir`` puts it elsewhere, ``PTR_JAX_CACHE=0`` leaves it
off, and a cache configured for JAX itself (``JAX_COMPILATION_CACHE_DIR`` or
``jax.config``) is left as it is.
"""

from __future__ import annotations

# First: 64-bit floats and the compilation cache, before anything traces.
from ptr import jax_setup  # noqa: F401
from ptr.linearize import SharedKernel
from ptr.problem import (
    ConstraintKind,
    Guess,
    NonconvexConstraint,
    NonconvexCost,
    Problem,
    Scaling,
    TimeMode,
    Variables,
)
from ptr.registry import available, get, recommended_settings, register
from ptr.result import IterationRecord, Result
from ptr.settings import ConvexSolver, Settings, TrustMetric, TrustRegion
from ptr.solver import Solver, solve
from ptr.status import Status, SubproblemStatus

__all__ = [
    "ConstraintKind",
    "ConvexSolver",
    "Guess",
    "IterationRecord",
    "NonconvexConstraint",
    "NonconvexCost",
    "Problem",
    "Result",
    "Scaling",
    "Settings",
    "SharedKernel",
    "Solver",
    "Status",
    "SubproblemStatus",
    "TimeMode",
    "TrustMetric",
    "TrustRegion",
    "Variables",
    "available",
    "get",
    "recommended_settings",
    "register",
    "solve",
]
__version__ = "0.1.0"
