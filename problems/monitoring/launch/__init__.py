"""UAV launch (29): from the moving UGV to the target, arriving as early as it can.

- :mod:`~problems.monitoring.launch.problem`: problem (29) for PTR and its planner
  (:class:`LaunchPlanner`, :class:`LaunchPlan`);
- :mod:`~problems.monitoring.launch.backup`: the closed-form least-energy flights on the
  solver's mesh and their search over ``(t_l, T)``: PTR's guess and the certified backup;
- :mod:`~problems.monitoring.launch.certify`: how far a flight is from each condition of (29)
  and the tolerances within which a flight is used;
- :mod:`~problems.monitoring.launch.track`: the UGV's track (29c), a cubic Hermite interpolant.
"""

from problems.monitoring.launch.backup import BACKUP_MARGIN, as_guess, launch_flight, launch_guess
from problems.monitoring.launch.certify import ACCEPT, BACKUP_ACCEPT, LaunchConditions, launch_violations
from problems.monitoring.launch.problem import (
    LAUNCH_SETTINGS,
    LaunchPlan,
    LaunchPlanner,
    launch_problem,
)
from problems.monitoring.launch.track import hermite

__all__ = [
    "ACCEPT", "BACKUP_ACCEPT", "BACKUP_MARGIN", "LAUNCH_SETTINGS", "LaunchConditions", "LaunchPlan",
    "LaunchPlanner", "as_guess", "hermite", "launch_flight", "launch_guess", "launch_problem",
    "launch_violations",
]
