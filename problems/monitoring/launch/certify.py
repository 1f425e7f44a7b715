"""Certification of a launch flight: how far it is from each constraint of (29), and the tolerances
within which PTR's solution, or the backup flight, is used."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from problems.monitoring.launch.backup import GAUSS_TAU, GAUSS_W
from problems.monitoring.launch.track import hermite
from problems.monitoring.recovery import UavTrajectory
from problems.monitoring.uav import UavParameters


@dataclass(frozen=True)
class LaunchConditions:
    """One number per condition of (29) that a launch flight is certified on: either how far a flight is
    from meeting it (:func:`launch_violations`; <= 0: met) or the tolerance allowed on that
    (:data:`ACCEPT`, :data:`BACKUP_ACCEPT`).

    Attributes:
        start_position, start_velocity: off the UGV at ``t_l`` (29c), m and m/s.
        end_position, end_velocity: off rest on the target at ``t_b`` (29d), m and m/s.
        node_speed, speed: ``|v| / v_max - 1`` at the nodes, and densely (4).
        acceleration: ``|a| / a_max - 1`` (4) (first-order hold: the node values bound it).
        energy: ``E(t_b) / budget - 1``, the energy (5) integrated exactly.
        t_lo, t_hi: ``t_lo - t_l`` and ``t_b - t_hi``, s.
    """

    start_position: float
    start_velocity: float
    end_position: float
    end_velocity: float
    node_speed: float
    speed: float
    acceleration: float
    energy: float
    t_lo: float
    t_hi: float

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    def beyond(self, tolerances: LaunchConditions) -> dict[str, float]:
        """The conditions (name: value) not met within ``tolerances``; a NaN is never met."""
        allowed = tolerances.as_dict()
        return {k: v for k, v in self.as_dict().items() if not v <= allowed[k]}


#: Tolerances of :func:`launch_violations` for PTR's solution to be used:
#: start on the UGV (29c) within 1 cm and 1 mm/s, at rest on the target (29d)
#: within 1 mm and 0.1 mm/s, speed (everywhere), acceleration and energy
#: bounds within a relative 1e-6, times within 1 ms.
ACCEPT = LaunchConditions(
    start_position=1e-2, start_velocity=1e-3, end_position=1e-3, end_velocity=1e-4,
    node_speed=1e-6, speed=1e-6, acceleration=1e-6, energy=1e-6, t_lo=1e-3, t_hi=1e-3,
)

#: The backup's dense re-check (:func:`launch_violations`): every bound met
#: (everywhere, not only at the nodes), the boundary conditions to round-off.
BACKUP_ACCEPT = LaunchConditions(
    start_position=1e-6, start_velocity=1e-8, end_position=1e-6, end_velocity=1e-8,
    node_speed=0.0, speed=0.0, acceleration=0.0, energy=0.0, t_lo=0.0, t_hi=0.0,
)


def launch_violations(
    uav: UavParameters,
    traj: UavTrajectory,
    track: tuple[np.ndarray, np.ndarray, np.ndarray],
    p_m: np.ndarray,
    t_lo: float,
    t_hi: float,
    budget: float,
    per_interval: int = 64,
) -> LaunchConditions:
    """How far ``traj`` is from meeting each constraint of (29) (<= 0: met).

    From the node times, states and first-order-hold inputs alone: the start
    on the UGV's Hermite track (29c) and the rest on the target (29d) (norms,
    m and m/s), the speed at the nodes and on ``per_interval`` points of every
    interval, the acceleration (piecewise linear: its node values bound it),
    the energy (5) integrated exactly, all relative to their bounds
    (``|v| / v_max - 1``, ...), and ``t_lo - t_l``, ``t_b - t_hi`` (s)."""
    t, X, U = np.asarray(traj.t, float), np.asarray(traj.X, float), np.asarray(traj.U, float)
    pg, vg = hermite(*(np.asarray(a, float) for a in track), t[0], xp=np)
    h = np.diff(t)[:, None, None]
    tau = np.linspace(0.0, 1.0, per_interval + 1)[None, :, None]

    def velocity(tau: np.ndarray) -> np.ndarray:  # [N, len(tau), 2]
        return X[:-1, None, 2:] + h * (U[:-1, None] * tau + (U[1:, None] - U[:-1, None]) * tau**2 / 2)

    gauss = velocity(GAUSS_TAU[None, :, None])
    a2 = (np.sum(U[:-1] ** 2, 1) + np.sum(U[:-1] * U[1:], 1) + np.sum(U[1:] ** 2, 1)) / 3
    energy = float(np.sum(h[:, 0, 0] * (uav.c2 * np.einsum("g,kg->k", GAUSS_W, np.sum(gauss**2, -1)) + uav.c1 * a2)))
    return LaunchConditions(
        start_position=float(np.linalg.norm(X[0, :2] - pg)),
        start_velocity=float(np.linalg.norm(X[0, 2:] - vg)),
        end_position=float(np.linalg.norm(X[-1, :2] - np.asarray(p_m, float))),
        end_velocity=float(np.linalg.norm(X[-1, 2:])),
        node_speed=float(np.max(np.linalg.norm(X[:, 2:], axis=1))) / uav.v_max - 1.0,
        speed=float(np.max(np.linalg.norm(velocity(tau), axis=-1))) / uav.v_max - 1.0,
        acceleration=float(np.max(np.linalg.norm(U, axis=1))) / uav.a_max - 1.0,
        energy=energy / budget - 1.0,
        t_lo=t_lo - t[0],
        t_hi=t[-1] - t_hi,
    )
