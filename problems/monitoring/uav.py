"""UAV model and parameters (paper Sec. II): two double integrators and the
energy rate (5).

    x_a = (p_x, p_y, v_x, v_y),  u_a = (a_x, a_y)
    x_a' = A x_a + B u_a                                        (3)
    E'   = x_a^T Q_e x_a + u_a^T R_e u_a = c2 |v|^2 + c1 |a|^2   (5)
    |v| <= v_max, |a| <= a_max                                  (4)
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

CASE_STUDY = Path(__file__).parent / "scenarios" / "paper_case_study.toml"

A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), np.zeros((2, 2))]])
B = np.vstack([np.zeros((2, 2)), np.eye(2)])
C_P = np.hstack([np.eye(2), np.zeros((2, 2))])  # position p = C_P x
C_V = np.hstack([np.zeros((2, 2)), np.eye(2)])  # velocity v = C_V x


@dataclass(frozen=True, kw_only=True)
class UavParameters:
    """Flight envelope, energy model and rendezvous parameters of one UAV type.

    Attributes (SI units): v_max, a_max (4); c1, c2 (5); alpha, the decay rate
    of (11); epsilon, the rendezvous level of (17); gamma_max, the bound of every
    return budget; energy_max, E_max; monitor_reserve, kept for monitoring by
    the launch plan.
    """

    v_max: float
    a_max: float
    c1: float
    c2: float
    alpha: float
    epsilon: float
    gamma_max: float
    energy_max: float
    monitor_reserve: float = 0.0

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "c1", "c2", "alpha", "gamma_max", "energy_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"uav.{name} must be a finite float > 0, got {value!r}")
        if not 0 < self.epsilon < 1:
            raise ValueError(f"uav.epsilon must lie in (0, 1), got {self.epsilon!r}")
        if not self.monitor_reserve >= 0:
            raise ValueError(f"uav.monitor_reserve must be >= 0, got {self.monitor_reserve!r}")

    @property
    def Q_e(self) -> np.ndarray:
        """State weight of (5): ``diag(0, 0, c2, c2)``."""
        return np.diag([0.0, 0.0, self.c2, self.c2])

    @property
    def R_e(self) -> np.ndarray:
        """Input weight of (5): ``c1 I``."""
        return self.c1 * np.eye(2)

    @property
    def T_rec(self) -> float:
        """Recovery time bound (17): ``-ln(epsilon) / alpha``."""
        return -math.log(self.epsilon) / self.alpha

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> UavParameters:
        """From a scenario's ``[uav]`` table (``count`` is the fleet's, not the type's)."""
        return cls(
            v_max=table["v_max"], a_max=table["a_max"], c1=table["c1"], c2=table["c2"],
            alpha=table["alpha"], epsilon=table["epsilon"], gamma_max=table["gamma_max"],
            energy_max=table["energy_max"], monitor_reserve=table.get("monitor_reserve", 0.0),
        )


def case_study_uav() -> UavParameters:
    """The paper's case-study UAV (Sec. VI), from the shipped reference scenario."""
    with CASE_STUDY.open("rb") as fh:
        return UavParameters.from_table(tomllib.load(fh)["uav"])


def energy_rate(v: Any, a: Any, uav: UavParameters) -> Any:
    """``c2 |v|^2 + c1 |a|^2`` (5), for numpy or jax arrays ``[..., 2]``."""
    return uav.c2 * (v[..., 0] ** 2 + v[..., 1] ** 2) + uav.c1 * (a[..., 0] ** 2 + a[..., 1] ** 2)


def energy_augmented_dynamics(uav: UavParameters):
    """``(p, v, E)' = (v, a, c2 |v|^2 + c1 |a|^2)`` in jax.numpy: the UAV model (3)
    with the energy (5) as a fifth state, as the sortie problems (28), (29) use."""
    import jax.numpy as jnp

    def dynamics(x, u, p, c):
        v, a = x[2:4], u
        return jnp.concatenate([v, a, jnp.atleast_1d(uav.c2 * v @ v + uav.c1 * a @ a)])

    return dynamics


