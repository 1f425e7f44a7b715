"""Run one OpenSCvx 0.5.2 example problem and print its outcome as JSON.

Runs in OpenSCvx's own virtualenv (``bash scripts/openscvx-venv`` makes one in
``.venv-openscvx/``: ``pip install openscvx==0.5.2``, which pins its own JAX),
never in the project's: it imports neither ``ptr`` nor anything of this
repository. ``benchmarks/openscvx_peer.py`` starts it in a subprocess and reads
the JSON it prints on its last line.

    .venv-openscvx/bin/python benchmarks/openscvx_runner.py CASE [--repeats 3] [--cold]

Each problem is built with the API and the parameters of the example that the
0.5.2 source distribution ships (``examples/car/dubins_car.py``,
``examples/abstract/brachistochrone.py``, ``examples/drone/dr_double_integrator.py``,
``examples/drone/obstacle_avoidance.py``): the same nodes, bounds, guesses,
constraints (CTCS where the example uses them), algorithm weights, solver
arguments and float dtype; only printing is turned off (its print thread polls
a queue with 0.1 s sleeps, which would be timed otherwise). Nothing is tuned.

``--cold``: build, initialize and solve once (the caller times the whole
process). Otherwise: build, initialize, solve once (first solve), then
``--repeats`` times ``reset()`` + ``solve()`` (warm solves).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

T_IMPORT0 = time.perf_counter()
import numpy as np  # noqa: E402
import openscvx as ox  # noqa: E402
from openscvx import Problem  # noqa: E402

T_IMPORT = time.perf_counter() - T_IMPORT0


def dubins_car():
    """examples/car/dubins_car.py (first run: obstacle at (-2.01, 0), radius 1)."""
    n, total_time = 8, 1.2
    position = ox.State("position", shape=(2,))
    position.min = np.array([-5.0, -5.0])
    position.max = np.array([5.0, 5.0])
    position.initial = np.array([0, -2])
    position.final = np.array([0, 2])
    theta = ox.State("theta", shape=(1,))
    theta.min = np.array([-2 * np.pi])
    theta.max = np.array([2 * np.pi])
    theta.initial = np.array([0])
    theta.final = [ox.Free(0)]
    speed = ox.Control("speed", shape=(1,))
    speed.min, speed.max = np.array([0]), np.array([10])
    speed.guess = np.zeros((n, 1))
    angular_rate = ox.Control("angular_rate", shape=(1,))
    angular_rate.min, angular_rate.max = np.array([-5]), np.array([5])
    angular_rate.guess = np.zeros((n, 1))
    states, controls = [position, theta], [speed, angular_rate]
    obs_center = ox.Parameter("obs_center", shape=(2,), value=np.array([-2.01, 0.0]))
    obs_radius = ox.Parameter("obs_radius", shape=(), value=1.0)
    constraints = []
    for state in states:
        constraints.extend([ox.ctcs(state <= state.max), ox.ctcs(state.min <= state)])
    constraints.append(ox.ctcs(obs_radius <= ox.linalg.Norm(position - obs_center)))
    dynamics = {
        "position": ox.Concat(speed[0] * ox.Sin(theta[0]), speed[0] * ox.Cos(theta[0])),
        "theta": angular_rate[0],
    }
    t = ox.Time(initial=0.0, final=ox.Minimize(total_time), min=0.0, max=20,
                time_dilation_min=0.02 * total_time, uniform_time_grid=True)
    problem = Problem(dynamics=dynamics, states=states, controls=controls, time=t, constraints=constraints,
                      N=n, licq_max=1e-6, algorithm={"lam_prox": 1e-3, "lam_cost": 4e-2, "lam_vc": 1e0})
    return problem, ["position", "theta"], ["speed", "angular_rate"]


def brachistochrone():
    """examples/abstract/brachistochrone.py."""
    n, total_time, g = 2, 2.0, 9.81
    position = ox.State("position", shape=(2,))
    position.max = np.array([10.0, 10.0])
    position.min = np.array([0.0, 0.0])
    position.initial = np.array([0.0, 10.0])
    position.final = [10.0, 5.0]
    velocity = ox.State("velocity", shape=(1,))
    velocity.max = np.array([10.0])
    velocity.min = np.array([0.0])
    velocity.initial = np.array([0.0])
    velocity.final = [("free", 10.0)]
    theta = ox.Control("theta", shape=(1,))
    theta.max = np.array([100.5 * np.pi / 180])
    theta.min = np.array([0.0])
    theta.guess = np.linspace(5 * np.pi / 180, 100.5 * np.pi / 180, n).reshape(-1, 1)
    states, controls = [position, velocity], [theta]
    dynamics = {
        "position": ox.Concat(velocity[0] * ox.Sin(theta[0]), -velocity[0] * ox.Cos(theta[0])),
        "velocity": g * ox.Cos(theta[0]),
    }
    constraints = []
    for state in states:
        constraints.extend([ox.ctcs(state <= state.max), ox.ctcs(state.min <= state)])
    t = ox.Time(initial=0.0, final=("minimize", total_time), min=0.0, max=total_time, uniform_time_grid=True)
    problem = Problem(
        dynamics=dynamics, states=states, controls=controls, time=t, constraints=constraints, N=n,
        float_dtype="float64",
        algorithm={"autotuner": "ConstantProximalWeight", "lam_prox": 1e0, "lam_cost": 6e-1,
                   "ep_tr": 1e-5, "ep_vb": 1e-5, "ep_vc": 1e-9},
        solver={"solver_args": {"enforce_dpp": True, "abstol": 1e-8, "reltol": 1e-10}},
    )
    return problem, ["position", "velocity"], ["theta"]


#: Gate centers of examples/drone/dr_double_integrator.py (before its +2.5 m shift in x and z).
GATE_CENTERS = [
    [59.436, 0.000, 20.0000], [92.964, -23.750, 25.5240], [92.964, -29.274, 20.0000],
    [92.964, -23.750, 20.0000], [130.150, -23.750, 20.0000], [152.400, -73.152, 20.0000],
    [92.964, -75.080, 20.0000], [92.964, -68.556, 20.0000], [59.436, -81.358, 20.0000],
    [22.250, -42.672, 20.0000],
]


def drone_racing():
    """examples/drone/dr_double_integrator.py (double integrator through 10 gates)."""
    from openscvx.utils import rot

    n, total_time = 22, 24.0
    position = ox.State("position", shape=(3,))
    position.max = np.array([200.0, 100, 50])
    position.min = np.array([-200.0, -100, 15])
    position.initial = np.array([10.0, 0, 20])
    position.final = [10.0, 0, 20]
    velocity = ox.State("velocity", shape=(3,))
    velocity.max = np.array([100, 100, 100])
    velocity.min = np.array([-100, -100, -100])
    velocity.initial = np.array([0, 0, 0])
    velocity.final = [("free", 0), ("free", 0), ("free", 0)]
    force = ox.Control("force", shape=(3,))
    f_max = 4.179446268 * 9.81
    force.max = np.array([f_max, f_max, f_max])
    force.min = np.array([-f_max, -f_max, -f_max])
    force.guess = np.repeat(np.array([0.0, 0, 10])[np.newaxis, :], n, axis=0)
    m, g_const = 1.0, -9.18
    radii = np.array([2.5, 1e-4, 2.5])
    A_gate = rot @ np.diag(1 / radii) @ rot.T
    centers = [np.array(c, float) for c in GATE_CENTERS]
    A_gate_cen = []
    for center in centers:
        center[0] = center[0] + 2.5
        center[2] = center[2] + 2.5
        A_gate_cen.append(A_gate @ center)
    gate_nodes = np.arange(2, n, 2)
    states, controls = [position, velocity], [force]
    constraints = []
    for state in states:
        constraints.extend([ox.ctcs(state <= state.max), ox.ctcs(state.min <= state)])
    for node, cen in zip(gate_nodes, A_gate_cen, strict=True):
        constraints.append(
            (ox.linalg.Norm(A_gate @ position - cen, ord="inf") <= np.array([1.0])).convex().at([node])
        )
    dynamics = {"position": velocity, "velocity": (1 / m) * force + np.array([0, 0, g_const], dtype=np.float64)}
    position.guess = ox.init.linspace(
        keyframes=[position.initial, *centers, position.final], nodes=[0, *list(gate_nodes), n - 1]
    )
    t = ox.Time(initial=0.0, final=("minimize", total_time), min=0.0, max=total_time)
    problem = Problem(dynamics=dynamics, states=states, controls=controls, time=t, constraints=constraints, N=n,
                      algorithm={"ep_tr": 1e-3})
    return problem, ["position", "velocity"], ["force"]


def obstacle_avoidance():
    """examples/drone/obstacle_avoidance.py (6-DoF quadrotor, 3 ellipsoids)."""
    from openscvx.utils import generate_orthogonal_unit_vectors

    n, total_time = 6, 4.0
    position = ox.State("position", shape=(3,))
    position.max = np.array([200.0, 10, 20])
    position.min = np.array([-200.0, -100, 0])
    position.initial = np.array([10.0, 0, 2])
    position.final = [-10.0, 0, 2]
    velocity = ox.State("velocity", shape=(3,))
    velocity.max = np.array([100, 100, 100])
    velocity.min = np.array([-100, -100, -100])
    velocity.initial = np.array([0, 0, 0])
    velocity.final = [("free", 0), ("free", 0), ("free", 0)]
    attitude = ox.State("attitude", shape=(4,))
    attitude.max = np.array([1, 1, 1, 1])
    attitude.min = np.array([-1, -1, -1, -1])
    attitude.initial = [("free", 1.0), ("free", 0), ("free", 0), ("free", 0)]
    attitude.final = [("free", 1.0), ("free", 0), ("free", 0), ("free", 0)]
    angular_velocity = ox.State("angular_velocity", shape=(3,))
    angular_velocity.max = np.array([10, 10, 10])
    angular_velocity.min = np.array([-10, -10, -10])
    angular_velocity.initial = [("free", 0), ("free", 0), ("free", 0)]
    angular_velocity.final = [("free", 0), ("free", 0), ("free", 0)]
    thrust_force = ox.Control("thrust_force", shape=(3,))
    thrust_force.max = np.array([0, 0, 4.179446268 * 9.81])
    thrust_force.min = np.array([0, 0, 0])
    thrust_force.guess = np.repeat(np.array([[0.0, 0.0, thrust_force.max[2]]]), n, axis=0)
    torque = ox.Control("torque", shape=(3,))
    torque.max = np.array([18.665, 18.665, 0.55562])
    torque.min = np.array([-18.665, -18.665, -0.55562])
    torque.guess = np.zeros((n, 3))
    states = [position, velocity, attitude, angular_velocity]
    controls = [thrust_force, torque]
    m, g_const = 1.0, -9.18
    J_b = np.array([1.0, 1.0, 1.0])
    q_normalized = attitude / ox.linalg.Norm(attitude)
    dynamics = {
        "position": velocity,
        "velocity": (1.0 / m) * ox.spatial.QDCM(q_normalized) @ thrust_force
        + np.array([0, 0, g_const], dtype=np.float64),
        "attitude": 0.5 * ox.spatial.SSMP(angular_velocity) @ q_normalized,
        "angular_velocity": ox.linalg.Diag(1.0 / J_b)
        @ (torque - ox.spatial.SSM(angular_velocity) @ ox.linalg.Diag(J_b) @ angular_velocity),
    }
    centers_default = [np.array([-5.1, 0.1, 2]), np.array([0.1, 0.1, 2]), np.array([5.1, 0.1, 2])]
    centers = [ox.Parameter(f"obstacle_center_{i + 1}", shape=(3,), value=c) for i, c in enumerate(centers_default)]
    np.random.seed(0)
    A_obs = []
    for _ in centers_default:
        ax = generate_orthogonal_unit_vectors()
        generate_orthogonal_unit_vectors()  # the example draws a second set (for plotting)
        rad = np.random.rand(3) + 0.1 * np.ones(3)
        A_obs.append(ax @ np.diag(rad**2) @ ax.T)
    constraints = []
    for state in states:
        constraints.extend([ox.ctcs(state <= state.max), ox.ctcs(state.min <= state)])
    for center, A in zip(centers, A_obs, strict=True):
        diff = position - center
        constraints.append(ox.ctcs(1.0 <= diff.T @ A @ diff))
    t = ox.Time(initial=0.0, final=("minimize", total_time), min=0.0, max=total_time)
    problem = Problem(dynamics=dynamics, states=states, controls=controls, time=t, constraints=constraints, N=n)
    return problem, ["position", "velocity", "attitude", "angular_velocity"], ["thrust_force", "torque"]


CASES = {
    "dubins_car": dubins_car,
    "brachistochrone": brachistochrone,
    "drone_racing": drone_racing,
    "obstacle_avoidance": obstacle_avoidance,
}


def outcome(problem, result, state_names, control_names) -> dict:
    nodes = result.nodes
    X = np.concatenate([np.asarray(nodes[k], float).reshape(len(nodes[k]), -1) for k in state_names], axis=1)
    U = np.concatenate([np.asarray(nodes[k], float).reshape(len(nodes[k]), -1) for k in control_names], axis=1)
    dilation = np.asarray(nodes["_time_dilation"], float).reshape(-1)
    lowered = problem.lowered
    return {
        "converged": bool(result.converged),
        "iterations": int(problem.state.k) - 1,
        "t_final": float(np.ravel(result.t_final)[0]),
        "X": X.tolist(),
        "U": U.tolist(),
        "time_nodes": np.asarray(nodes["time"], float).reshape(-1).tolist(),
        "time_dilation": dilation.tolist(),
        "x_guess": np.asarray(lowered.x_unified.guess, float).tolist(),
        "u_guess": np.asarray(lowered.u_unified.guess, float).tolist(),
        "u_min": np.asarray(lowered.u_unified.min, float).tolist(),
        "u_max": np.asarray(lowered.u_unified.max, float).tolist(),
        "float_dtype": problem._float_dtype,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("case", choices=sorted(CASES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cold", action="store_true")
    args = parser.parse_args()
    t0 = time.perf_counter()
    problem, state_names, control_names = CASES[args.case]()
    problem.settings.dev.printing = False
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    problem.initialize()
    t_init = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = problem.solve()
    t_first = time.perf_counter() - t0
    out = {"case": args.case, "openscvx": ox.__version__ if hasattr(ox, "__version__") else "0.5.2",
           "import_s": T_IMPORT, "build_s": t_build, "initialize_s": t_init, "first_solve_s": t_first}
    warm = []
    if not args.cold:
        for _ in range(args.repeats):
            problem.reset()
            t0 = time.perf_counter()
            result = problem.solve()
            warm.append(time.perf_counter() - t0)
    out["warm_solve_s"] = warm
    out.update(outcome(problem, result, state_names, control_names))
    sys.stdout.write("\n" + json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
