"""Zermelo's navigation problem (zoo): a boat at speed ``V`` relative to the water
steers to a goal as fast as it can through a current.

    p' = V e + w(p),   p(0) = p0,  p(t_f) = p1,  minimize t_f

with the heading written two ways:

* ``heading="angle"``: the input is the heading angle ``theta``,
  ``e = (cos theta, sin theta)``, bounded to ``[-pi, pi]`` (the natural way);
* ``heading="vector"``: the input is the velocity direction ``u``,
  ``e = u``, with the convex bound ``|u| <= 1`` (docs/tutorial.md's way).

and the current ``w`` either constant, ``w = (w_x, w_y)``, or a linear shear,
``w = (-shear * y, 0)`` (Bryson & Ho, Applied Optimal Control, sec. 2.7).

Certified optima (:func:`optimal_time`):

* constant current: the straight line at the constant heading that cancels
  the cross-current, ``T* = [-d.w + sqrt((d.w)^2 + (V^2 - |w|^2) |d|^2)] / (V^2 - |w|^2)``;
  the optimal input is constant, so the FOH discretization is exact;
* linear shear: Pontryagin gives ``tan(theta)`` linear in time with slope
  ``shear`` (``lambda_x`` constant, ``lambda_y' = shear lambda_x``), so
  ``theta' = shear cos(theta)^2``. The two unknowns ``(theta(0), T)`` are
  found by shooting with SciPy (``benchmarks/zoo_certify.py``) and recorded
  in ``problems/zoo.py``; its closed-form path (Bryson & Ho's ``y`` and ``x``
  as functions of ``theta``) checks the shooting.

Discretization (IPOPT on this transcription, ``N = 40``): with the angle the
discrete optimum is ``T*`` to 1e-9. With the vector, the first-order hold
between two unit vectors is a chord, shorter than 1, so the boat is a little
slower between the nodes wherever the heading turns: in the shear current the
discrete optimum is 1.0e-4 above ``T*``, and the zoo compares with it.

Guess: the straight line at the still-water speed, heading at the goal.
"""

from __future__ import annotations

import math

import cvxpy as cp
import jax.numpy as jnp
import numpy as np

import ptr

V = 1.0


def constant_current_time(p0, p1, current, speed: float = V) -> float:
    """Closed-form minimum time from p0 to p1 in a constant current (``|current| < speed``)."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    w = np.asarray(current, float)
    a = speed**2 - w @ w
    return float((-(d @ w) + math.sqrt((d @ w) ** 2 + a * (d @ d))) / a)


def shear_path(theta0: float, theta: np.ndarray, shear: float, p0, speed: float = V) -> np.ndarray:
    """The optimal path in the shear current ``w = (-shear y, 0)`` as a function of the heading
    ``theta`` in ``(-pi/2, pi/2)`` (Bryson & Ho sec. 2.7), integrated in closed form along
    ``theta' = shear cos^2 theta``: ``y = y0 + V / shear (sec theta - sec theta0)`` and ``x`` from
    ``dx/dtheta = (V cos theta - shear y) / (shear cos^2 theta)``; the time is
    ``(tan theta - tan theta0) / shear``."""
    theta = np.asarray(theta, float)
    x0, y0 = (float(a) for a in p0)

    def sec(a):
        return 1.0 / np.cos(a)

    def lst(a):  # ln(sec + tan)
        return np.log(sec(a) + np.tan(a))

    # dy/dtheta = V sin / (shear cos^2)  =>  y = y0 + V/shear (sec theta - sec theta0)
    y = y0 + speed / shear * (sec(theta) - sec(theta0))
    # dx/dtheta = (V cos - shear y) / (shear cos^2)
    #   = V/shear sec - (y0 - V/shear sec theta0) sec^2 - V/shear sec^3
    c0 = y0 - speed / shear * sec(theta0)

    def xint(a):  # integral of dx/dtheta
        sec3 = 0.5 * (sec(a) * np.tan(a) + lst(a))
        return speed / shear * lst(a) - c0 * np.tan(a) - speed / shear * sec3

    x = x0 + xint(theta) - xint(theta0)
    return np.stack([x, y], axis=-1)


def current(p, c):
    """The water's velocity at ``p``: ``c["current"]`` plus ``(-c["shear"] y, 0)``."""
    return c["current"] + jnp.array([-c["shear"] * p[1], 0.0])


def angle_dynamics(x, u, p, c):
    """``p' = V (cos theta, sin theta) + w(p)``."""
    return V * jnp.array([jnp.cos(u[0]), jnp.sin(u[0])]) + current(x, c)


def vector_dynamics(x, u, p, c):
    """``p' = V u + w(p)``, ``|u| <= 1``."""
    return V * u + current(x, c)


@ptr.register("zoo_zermelo")
def make(
    p0: tuple[float, float] = (0.0, 0.0),
    p1: tuple[float, float] = (6.0, 2.0),
    current: tuple[float, float] = (0.0, 0.0),
    shear: float = 0.0,
    heading: str = "angle",
    N: int = 40,
) -> ptr.Problem:
    """Minimum time from ``p0`` to ``p1`` through the current ``current + (-shear y, 0)``,
    steering by a heading ``"angle"`` or a ``"vector"``, on ``N`` intervals."""
    if heading not in ("angle", "vector"):
        raise ValueError(f"heading must be 'angle' or 'vector', got {heading!r}")
    p0a, p1a = np.asarray(p0, float), np.asarray(p1, float)
    distance = float(np.linalg.norm(p1a - p0a))
    t_still = distance / V
    aim = math.atan2(p1a[1] - p0a[1], p1a[0] - p0a[0])

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)[:, None]
        X = p0a + (p1a - p0a) * tau
        if heading == "angle":
            U = np.full((N + 1, 1), aim)
        else:
            U = np.tile([math.cos(aim), math.sin(aim)], (N + 1, 1))
        return ptr.Guess(X=X, U=U, s=np.full(N, t_still / N), p=np.zeros(0))

    common = dict(
        name="zoo_zermelo",
        nx=2,
        N=N,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.1 * t_still / N, 10.0 * t_still / N),
        initial_state=p0a,
        final_state=p1a,
        convex_cost=lambda v: v.tf,
        constants={"current": np.asarray(current, float), "shear": np.asarray(float(shear))},
    )
    if heading == "angle":
        return ptr.Problem(nu=1, dynamics=angle_dynamics, u_bounds=(np.array([-math.pi]), np.array([math.pi])),
                           **common)
    return ptr.Problem(nu=2, dynamics=vector_dynamics, u_bounds=(-np.ones(2), np.ones(2)),
                       convex_constraints=lambda v: [cp.norm(v.U, 2, axis=1) <= 1], **common)


def violations(result: ptr.Result, heading: str = "angle", **_: object) -> dict[str, float]:
    """``|u| <= 1`` for the vector heading (the angle's box is a bound, checked generically)."""
    if heading == "vector":
        return {"speed": float(np.max(np.linalg.norm(result.U, axis=1)) - 1.0)}
    return {}
