"""ptr: penalized-trust-region sequential convex programming for optimal control.

Importing ``ptr`` switches JAX to 64-bit floats (``jax_enable_x64``), once and
here only: trajectory optimization on kilometre scales needs double precision,
and every function ``ptr`` traces relies on it. Set the environment variable
``PTR_KEEP_JAX_PRECISION=1`` before importing to leave JAX's setting alone (the
solver then refuses to run in 32-bit mode rather than silently losing digits).
"""

from __future__ import annotations

import os

import jax

if os.environ.get("PTR_KEEP_JAX_PRECISION", "") != "1":
    jax.config.update("jax_enable_x64", True)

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
from ptr.settings import ConvexSolver, Settings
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
    "Solver",
    "Status",
    "SubproblemStatus",
    "TimeMode",
    "Variables",
    "available",
    "get",
    "recommended_settings",
    "register",
    "solve",
]
__version__ = "0.1.0"
