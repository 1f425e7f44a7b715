"""Minimum-time Dubins car (zoo): constant speed, bounded turn rate, from one pose to another.

    x' = V cos(theta),  y' = V sin(theta),  theta' = omega,  |omega| <= omega_max,
    minimize t_f.

Written as a newcomer would: the heading as a state, the turn rate as the
input, the straight line with the heading interpolated and the turn rate
that interpolation needs as the guess, the straight-line time, and one
duration per interval (``FREE_PER_INTERVAL``: docs/tutorial.md says it pays
off for bang-bang inputs, and the turn rate is bang-off-bang here).

Certified optimum (:func:`optimal_time`): Dubins (1957): the shortest path
of bounded curvature ``1/rho`` (``rho = V / omega_max``) is one of the six
words LSL, RSR, LSR, RSL, RLR, LRL (arcs of radius ``rho``, straight
segments). Here every word's three segment lengths are solved from the end
pose (multi-start root finding on the exact arc geometry), and the shortest
valid word gives ``T* = L / V``. With per-interval durations that may shrink
to zero, the discrete problem can place nodes at both switches and represent
the optimal bang-off-bang turn rate up to the ramps on the two intervals
that hold a switch; ``benchmarks/zoo_certify.py`` gives the IPOPT optimum of
this transcription too.
"""

from __future__ import annotations

import itertools
import math

import jax.numpy as jnp
import numpy as np
from scipy.optimize import fsolve

import ptr

WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")


def _follow(pose: np.ndarray, word: str, lengths, rho: float) -> np.ndarray:
    """The pose after driving the segments of ``word`` with the given arc lengths."""
    x, y, th = pose
    for letter, length in zip(word, lengths, strict=True):
        if letter == "S":
            x, y = x + length * math.cos(th), y + length * math.sin(th)
            continue
        turn = 1.0 if letter == "L" else -1.0
        dth = turn * length / rho
        x += rho * turn * (math.sin(th + dth) - math.sin(th))
        y += rho * turn * (-math.cos(th + dth) + math.cos(th))
        th += dth
    return np.array([x, y, th])


def dubins_length(start, goal, rho: float) -> tuple[float, str, np.ndarray]:
    """The shortest Dubins path: its length, word and segment lengths."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    scale = max(rho, float(np.linalg.norm(goal[:2] - start[:2])))
    best = (math.inf, "", np.zeros(3))
    for word in WORDS:

        def residual(z, word=word):
            end = _follow(start, word, np.abs(z), rho)
            dth = (end[2] - goal[2] + math.pi) % (2 * math.pi) - math.pi
            return [(end[0] - goal[0]) / scale, (end[1] - goal[1]) / scale, dth]

        for z0 in itertools.product(*[np.linspace(0.1, 2 * math.pi * rho, 5)] * 3):
            z, _, ier, _ = fsolve(residual, z0, full_output=True, xtol=1e-13)
            if ier != 1 or np.max(np.abs(residual(z))) > 1e-10:
                continue
            z = np.abs(z)
            arcs = [i for i, c in enumerate(word) if c != "S"]
            if any(z[i] > 2 * math.pi * rho for i in arcs):
                continue
            if z.sum() < best[0] - 1e-12:
                best = (float(z.sum()), word, z)
    return best


def optimal_time(start, goal, speed: float = 1.0, omega_max: float = 1.0) -> float:
    """``T* = L / V`` of the shortest Dubins path."""
    return dubins_length(start, goal, speed / omega_max)[0] / speed


def make_dynamics(speed: float):
    """The car's dynamics at a constant ``speed``."""

    def dynamics(x, u, p, c):
        """Constant-speed unicycle."""
        return jnp.array([speed * jnp.cos(x[2]), speed * jnp.sin(x[2]), u[0]])

    return dynamics


@ptr.register("zoo_dubins")
def make(
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    goal: tuple[float, float, float] = (4.0, 3.0, math.pi),
    speed: float = 1.0,
    omega_max: float = 1.0,
    N: int = 40,
) -> ptr.Problem:
    """From ``start`` to ``goal`` (``(x, y, theta)``) at ``speed`` on ``N`` intervals."""
    s0, g0 = np.asarray(start, float), np.asarray(goal, float)
    t_straight = float(np.linalg.norm(g0[:2] - s0[:2])) / speed

    def guess(c):
        tau = np.linspace(0.0, 1.0, N + 1)[:, None]
        U = np.full((N + 1, 1), (g0[2] - s0[2]) / t_straight)
        return ptr.Guess(X=s0 + (g0 - s0) * tau, U=U, s=np.full(N, t_straight / N), p=np.zeros(0))

    return ptr.Problem(
        name="zoo_dubins",
        nx=3,
        nu=1,
        N=N,
        dynamics=make_dynamics(speed),
        guess=guess,
        time_mode=ptr.TimeMode.FREE_PER_INTERVAL,
        s_bounds=(0.0, 5.0 * t_straight / N),
        u_bounds=(np.array([-omega_max]), np.array([omega_max])),
        initial_state=s0,
        final_state=g0,
        convex_cost=lambda v: v.tf,
    )
