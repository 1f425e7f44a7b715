"""The problem zoo: every zoo case, its certified optimum, and how it was certified.

The zoo is a test bed for PTR's defaults (project issue 13): problems written
the way a newcomer following docs/tutorial.md would write them (physical
units, natural variables, heading angles, bounds, a straight-line or constant
guess, no tuned ``ptr.Settings``), each with an optimum known independently of
PTR. ``tests/problems/test_zoo.py`` solves each from ``ptr.Settings()`` and
compares; ``python -m benchmarks.zoo`` tabulates the same.

Each :class:`ZooCase` names a registered family (one file in ``problems/``),
the factory's keyword arguments, and two numbers:

* ``optimum``: what a solve is compared with, the optimum of the problem *as
  posed*, on its own mesh. Where a closed form exists and the first-order-hold
  discretization cannot change the optimum measurably (below 1e-4 relative),
  it is the closed form; otherwise it is the discrete optimum, certified by a
  method that is not PTR (an LP or QP on the exact discretization, or CasADi +
  IPOPT on the same transcription from several starts);
* ``continuous``: the continuous-time optimum (closed form, shooting,
  boundary-value solution, lossless convexification or a fine mesh), so that
  the discretization error is on record too.

``certificate`` says which methods gave the numbers; the numbers recorded
here were produced by ``python -m benchmarks.zoo_certify`` (its output is the
evidence), and the tests re-derive the cheap ones and, under ``-m slow``, the
rest.

Relative error: ``|J - optimum| / error_scale``, with ``error_scale = |optimum|``
unless the case says otherwise (the Goddard rocket: its climb ``h(t_f) - 1``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import ptr
from problems import (
    brachistochrone_variants,
    bryson_denham_bounds,
    disk_detour,
    dubins,
    integrator_chain,
    linear_quadratic,
    powered_descent,
    zermelo,
)
from problems import goddard as _goddard  # noqa: F401  (each import registers its family)
from problems import hypersensitive as _hyper  # noqa: F401
from problems import linear_tangent as _tangent  # noqa: F401
from problems import orbit_raising as _orbit
from problems import parking as _parking  # noqa: F401

Violations = Callable[..., dict[str, float]]


@dataclass(frozen=True)
class ZooCase:
    """One zoo problem and its certified optimum (see the module docstring)."""

    name: str
    family: str
    kwargs: Mapping[str, Any]
    optimum: float
    continuous: float | None
    certificate: str
    error_scale: float | None = None
    violations: Violations | None = None
    notes: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    def problem(self) -> ptr.Problem:
        """The factory's problem."""
        return ptr.get(self.family)(**self.kwargs)

    def relative_error(self, cost: float) -> float:
        """``|cost - optimum| / error_scale`` (``|optimum|`` unless the case gives a scale)."""
        scale = self.error_scale if self.error_scale is not None else abs(self.optimum)
        return abs(cost - self.optimum) / scale


LP = ("bisection on T over LPs (the least input bound that reaches the end in T) on the exact "
      "(matrix-exponential) FOH discretization of this mesh")
LP_FINE = "the same LP bisection on a mesh of 400 intervals"
QP = "the convex QP of this mesh on the exact discretization (CVXPY + Clarabel)"
QP_FINE = "the same QP on 2000 intervals"
IPOPT = "CasADi + IPOPT on this very transcription (same N, same RK4), 4 starts"
IPOPT_FINE = "CasADi + IPOPT on the same problem with N = 200, 2 starts"
PER_INTERVAL_EXACT = (
    "with per-interval durations down to 0 the bang-bang optimum is representable (zero-length intervals hold the "
    "switches) and every discrete solution is a continuous one (RK4 is exact for a chain of integrators under a "
    "linear input), so the discrete optimum equals the continuous one"
)



def _cases() -> tuple[ZooCase, ...]:
    cases: list[ZooCase] = []
    per = ptr.TimeMode.FREE_PER_INTERVAL
    # -- chains of integrators -------------------------------------------------------------------------------------
    for start, discrete in RECORDED["double_integrator"].items():
        cases.append(ZooCase(
            name=f"double_integrator_{start[0]:+g}_{start[1]:+g}", family="zoo_integrator_chain",
            kwargs={"start": start}, optimum=discrete, continuous=integrator_chain.optimal_time(start),
            certificate=f"optimum: {LP}; continuous: the switching-curve closed form (and {LP_FINE})"))
    cases.append(ZooCase(
        name="double_integrator_speed_limit", family="zoo_integrator_chain",
        kwargs={"start": (4.0, 0.0), "v_max": 1.0}, optimum=RECORDED["speed_limit"],
        continuous=integrator_chain.optimal_time((4.0, 0.0), v_max=1.0),
        certificate=f"optimum: {LP}; continuous: accelerate-cruise-brake closed form"))
    cases.append(ZooCase(
        name="triple_integrator_rest_uniform", family="zoo_integrator_chain",
        kwargs={"start": (1.0, 0.0, 0.0)}, optimum=RECORDED["triple_uniform"],
        continuous=integrator_chain.optimal_time((1.0, 0.0, 0.0)),
        certificate=f"optimum: {LP}; continuous: T* = (32 d)^(1/3)"))
    cases.append(ZooCase(
        name="triple_integrator_rest_per_interval", family="zoo_integrator_chain",
        kwargs={"start": (1.0, 0.0, 0.0), "time_mode": per},
        optimum=integrator_chain.optimal_time((1.0, 0.0, 0.0)),
        continuous=integrator_chain.optimal_time((1.0, 0.0, 0.0)),
        certificate=f"T* = (32 d)^(1/3); {PER_INTERVAL_EXACT}"))
    cases.append(ZooCase(
        name="triple_integrator_moving_per_interval", family="zoo_integrator_chain",
        kwargs={"start": (1.0, 1.0, 0.0), "time_mode": per}, optimum=RECORDED["triple_moving"],
        continuous=RECORDED["triple_moving"],
        certificate=f"bang-bang arc durations by root finding (two switches, Feldbaum), checked by {LP_FINE}; "
                    f"{PER_INTERVAL_EXACT}"))
    # -- brachistochrone ---------------------------------------------------------------------------------------------
    for label, end in (("shallow", (10.0, -1.0)), ("far", (30.0, -5.0)), ("free_end", (5.0, None))):
        cont = brachistochrone_variants.optimal_time(end)
        cases.append(ZooCase(
            name=f"brachistochrone_{label}", family="zoo_brachistochrone", kwargs={"end": end},
            optimum=RECORDED["brachistochrone"][label], continuous=cont,
            certificate=f"optimum: {IPOPT}; continuous: the cycloid closed form ({IPOPT_FINE} agrees to 1e-11)"))
    # -- Zermelo -----------------------------------------------------------------------------------------------------
    p0, p1 = (0.0, 0.0), (6.0, 2.0)
    w = (0.3, -0.4)
    t_const = zermelo.constant_current_time(p0, p1, w)
    for heading in ("angle", "vector"):
        cases.append(ZooCase(
            name=f"zermelo_constant_{heading}", family="zoo_zermelo",
            kwargs={"current": w, "heading": heading}, optimum=t_const, continuous=t_const,
            certificate="closed form (the optimal heading is constant, so the FOH discretization is exact)",
            violations=zermelo.violations))
    for heading in ("angle", "vector"):
        cases.append(ZooCase(
            name=f"zermelo_shear_{heading}", family="zoo_zermelo",
            kwargs={"shear": 0.25, "heading": heading}, optimum=RECORDED["zermelo_shear"][heading],
            continuous=RECORDED["zermelo_shear_continuous"],
            certificate=f"optimum: {IPOPT}; continuous: shooting on tan(theta) linear in t (solve_ivp + fsolve), "
                        "checked against Bryson & Ho's closed-form path",
            violations=zermelo.violations))
    # -- Bryson-Denham -----------------------------------------------------------------------------------------------
    for label, l in (("1_9", 1.0 / 9.0), ("1_7", 1.0 / 7.0), ("0p2", 0.2), ("0p3", 0.3)):
        cases.append(ZooCase(
            name=f"bryson_denham_l{label}", family="zoo_bryson_denham", kwargs={"l": l},
            optimum=RECORDED["bryson_denham"][label], continuous=bryson_denham_bounds.optimal_cost(l),
            certificate=f"optimum: {QP}; continuous: Bryson & Ho's closed form (and {QP_FINE})"))
    # -- vehicles ----------------------------------------------------------------------------------------------------
    cases.append(ZooCase(
        name="parallel_parking", family="zoo_parking", kwargs={}, optimum=RECORDED["parking"][0],
        continuous=RECORDED["parking"][1], certificate=f"optimum: {IPOPT}; continuous: {IPOPT_FINE}"))
    cases.append(ZooCase(
        name="powered_descent", family="zoo_powered_descent", kwargs={}, optimum=RECORDED["descent"][0],
        continuous=RECORDED["descent"][1],
        certificate=f"optimum: {IPOPT}; continuous: {IPOPT_FINE} (t_f = 38.6 s), cross-checked by lossless "
                    "convexification at that t_f (CVXPY + Clarabel, 200 steps: 182.485 kg, within 0.04 %)",
        violations=powered_descent.violations))
    cases.append(ZooCase(
        name="orbit_raising", family="zoo_orbit_raising", kwargs={}, optimum=RECORDED["orbit"][0],
        continuous=RECORDED["orbit"][1],
        certificate=f"optimum: {IPOPT}; continuous: {IPOPT_FINE}, and Bryson & Ho's r(t_f) = 1.525",
        violations=_orbit.violations))
    cases.append(ZooCase(
        name="disk_detour_infeasible_guess", family="zoo_disk_detour", kwargs={}, optimum=RECORDED["disk"],
        continuous=disk_detour.optimal_time((0.0, 0.0), (10.0, 0.0), (5.0, 0.3), 2.0),
        certificate=f"optimum: {IPOPT}; continuous: tangent-arc-tangent closed form",
        violations=disk_detour.violations))
    goal = (4.0, 3.0, math.pi)
    cases.append(ZooCase(
        name="dubins_car", family="zoo_dubins", kwargs={}, optimum=RECORDED["dubins"],
        continuous=dubins.optimal_time((0.0, 0.0, 0.0), goal),
        certificate=f"optimum: {IPOPT}; continuous: the shortest of the six Dubins words"))
    # -- linear-quadratic, hypersensitive, Goddard, ascent ---------------------------------------------------------
    for label, kw in LQ_CASES.items():
        lq_args = {k: v for k, v in kw.items() if k != "N"}
        cases.append(ZooCase(
            name=f"lq_{label}", family="zoo_linear_quadratic", kwargs=kw, optimum=RECORDED["lq"][label],
            continuous=linear_quadratic.optimal_cost(
                lq_args["A"], lq_args.get("B", ((0.0,), (1.0,))), lq_args["Q"], lq_args.get("R", ((1.0,),)),
                lq_args.get("x0", (1.0, 0.0)), lq_args.get("xf", (0.0, 0.0)), lq_args.get("T", 3.0)),
            certificate=f"optimum: {QP}; continuous: Gramian or Riccati closed form"))
    cases.append(ZooCase(
        name="hypersensitive", family="zoo_hypersensitive", kwargs={}, optimum=RECORDED["hypersensitive"][0],
        continuous=RECORDED["hypersensitive"][1],
        certificate=f"optimum: {IPOPT}; continuous: Pontryagin's boundary-value problem with solve_bvp"))
    cases.append(ZooCase(
        name="goddard", family="zoo_goddard", kwargs={}, optimum=RECORDED["goddard"][0],
        continuous=RECORDED["goddard"][1], error_scale=-RECORDED["goddard"][0] - 1.0,
        certificate=f"optimum: {IPOPT}; continuous: {IPOPT_FINE}, and COPS' h(t_f) = 1.01283",
        notes="relative error on the climb h(t_f) - 1"))
    cases.append(ZooCase(
        name="linear_tangent_ascent", family="zoo_linear_tangent", kwargs={}, optimum=RECORDED["tangent"][0],
        continuous=RECORDED["tangent"][1],
        certificate=f"optimum: {IPOPT}; continuous: shooting on the linear tangent law (solve_ivp + fsolve)"))
    return tuple(cases)


LQ_CASES: dict[str, dict[str, Any]] = {
    "oscillator_min_energy": {"A": ((0.0, 1.0), (-4.0, 0.0)), "Q": ((0.0, 0.0), (0.0, 0.0)), "x0": (1.0, 0.0),
                              "xf": (0.0, 0.0), "T": 3.0},
    "unstable_riccati": {"A": ((0.0, 1.0), (2.0, -1.0)), "Q": ((1.0, 0.0), (0.0, 1.0)), "x0": (1.0, 0.0),
                         "xf": None, "T": 4.0},
}

# The numbers below were printed by `python -m benchmarks.zoo_certify` (see its module docstring for the methods).
RECORDED: dict[str, Any] = {
    "double_integrator": {(2.0, -1.0): 2.1627808222547174, (-1.5, 0.5): 2.0501657520071603,
                          (0.5, 2.0): 5.1651019777636975, (-3.0, -1.0): 4.743811939260922},
    "speed_limit": 5.005218123551458,
    "triple_uniform": 3.178337521967478,
    "triple_moving": 4.828427124746189,
    "brachistochrone": {"shallow": 2.1036423407627423, "far": 3.465862999874622, "free_end": 1.2653930208647457},
    "zermelo_shear": {"angle": 7.287761912899277, "vector": 7.288522773067247},
    "zermelo_shear_continuous": 7.2877619072773525,
    "bryson_denham": {"1_9": 3.999881498141873, "1_7": 3.111101274433506, "0p2": 2.2399999999979374, "0p3": 2.0},
    "parking": (5.947823462361799, 5.929688917432689),
    "descent": (182.42941289126998, 182.41963556838505),
    "orbit": (-1.524522765980216, -1.5251459261654259),
    "disk": 10.590095209570784,
    "dubins": 7.26469779481143,
    "lq": {"oscillator_min_energy": 2.552966646320578, "unstable_riccati": 9.178428322033957},
    "hypersensitive": (3.408183217392593, 3.3619627683327264),
    "goddard": (-1.0128364757800332, -1.0128369063071225),
    "tangent": (366.9796992988608, 366.9796992984627),
}

CASES: tuple[ZooCase, ...] = _cases()


def by_name(name: str) -> ZooCase:
    """The case called ``name``; ``KeyError`` lists them."""
    for case in CASES:
        if case.name == name:
            return case
    raise KeyError(f"no zoo case {name!r}; cases: {', '.join(c.name for c in CASES)}")
