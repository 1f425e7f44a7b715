"""Parallel parking (zoo): a car on the kinematic bicycle model moves sideways into a
slot beside it, from rest to rest, in minimum time.

State ``(x, y, theta, v)`` (rear-axle position [m], heading [rad], speed
[m/s]), input ``(a, delta)`` (acceleration [m/s^2], steering angle [rad]):

    x' = v cos(theta),  y' = v sin(theta),  theta' = v tan(delta) / L,  v' = a,
    |a| <= a_max,  |delta| <= delta_max,  |v| <= v_max,  minimize t_f.

The car starts at rest at the origin heading along the kerb (``theta = 0``)
and must stop ``slot = (dx, dy)`` away, again parallel to the kerb: with the
defaults 1 m back and 2 m to the right, the classic parallel-parking move that
a car cannot make straight sideways. The kerb side is bounded,
``y >= dy - 0.2`` (the car may swing at most 20 cm past its final line).

Written as a newcomer would: the straight line from start to end as the
guess (heading 0, speed 0, zero inputs, a time from the distance at a third
of ``v_max`` plus the time to reach it), bounds as boxes, a uniform mesh.

Certified optimum: no closed form. ``benchmarks/zoo_certify.py`` solves this
same transcription (same ``N``, same RK4) with CasADi + IPOPT from several
starts, and the same problem on a mesh 5 times finer for the continuous
optimum; ``problems/zoo.py`` records both (the zoo compares with the former:
on ``N = 40`` it is 0.3 % above the fine mesh's, the price of switching the
bang-bang acceleration on a uniform mesh). One of IPOPT's four starts ends in a
local optimum 9.5 % slower: the problem has several.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

import ptr

WHEELBASE = 2.7  # m


def dynamics(x, u, p, c):
    """Kinematic bicycle about the rear axle."""
    _, _, theta, v = x
    a, delta = u
    return jnp.array([v * jnp.cos(theta), v * jnp.sin(theta), v * jnp.tan(delta) / WHEELBASE, a])


@ptr.register("zoo_parking")
def make(
    slot: tuple[float, float] = (-1.0, -2.0),
    a_max: float = 2.0,
    delta_max: float = 0.6,
    v_max: float = 2.0,
    N: int = 40,
) -> ptr.Problem:
    """Park ``slot = (dx, dy)`` [m] away, parallel to the kerb, on ``N`` intervals."""
    end = np.array([slot[0], slot[1], 0.0, 0.0])
    distance = math.hypot(*slot)
    t_guess = distance / (v_max / 3) + v_max / a_max

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)[:, None]
        return ptr.Guess(X=end * tau, U=np.zeros((N + 1, 2)), s=np.full(N, t_guess / N), p=np.zeros(0))

    return ptr.Problem(
        name="zoo_parking",
        nx=4,
        nu=2,
        N=N,
        dynamics=dynamics,
        guess=guess,
        time_mode=ptr.TimeMode.FREE_SHARED,
        s_bounds=(0.1 * t_guess / N, 10.0 * t_guess / N),
        x_bounds=(np.array([-np.inf, slot[1] - 0.2, -np.inf, -v_max]), np.array([np.inf, np.inf, np.inf, v_max])),
        u_bounds=(np.array([-a_max, -delta_max]), np.array([a_max, delta_max])),
        initial_state=np.zeros(4),
        final_state=end,
        convex_cost=lambda v: v.tf,
    )
