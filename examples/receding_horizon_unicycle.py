"""Receding-horizon control of the second-order unicycle (2.4), warm-started from the previous horizon.

At every sampling instant the OCP over the next ``T = 6 s`` (``N = 30``
intervals) is solved from the measured state: reach the goal position,
quadratic cost on the position error and the inputs, the bounds of section 5.1.
The first control is applied for one interval (the plant is the OCP's own RK4),
and the next OCP starts from the previous solution shifted by one interval
(``solve(..., warm=previous)``: primal values and multipliers). For comparison
every OCP is also solved cold (from rest at the current state).

Run: ``python examples/receding_horizon_unicycle.py [--steps 25]``; prints the
iterations per step and their totals, warm against cold.
"""
from __future__ import annotations

import argparse

import numpy as np

from sensorplan.models import unicycle
from sensorplan.ocp import OCP

HORIZON_S, INTERVALS = 6.0, 30
GOAL = np.array([6.0, 3.0])


def tracking_ocp(bounds: unicycle.Bounds = unicycle.Bounds()) -> OCP:
    """The horizon OCP; its parameter ``x0`` is the measured state (4,)."""
    ocp = OCP(N=INTERVALS, T=HORIZON_S)
    x = ocp.state("x", unicycle.NX)
    u = ocp.control("u", unicycle.NU)
    x0 = ocp.parameter("x0", unicycle.NX)
    ocp.set_ode(unicycle.ode_rhs(x, u), integrator="rk4", substeps=2)
    error = x[:2] - GOAL
    ocp.add_stage_cost(error.T @ error + 0.1 * u[0] ** 2 + 1.0 * u[1] ** 2)
    ocp.add_terminal_cost(10 * error.T @ error + x[3] ** 2)
    ocp.subject_to_initial(x == x0)
    ocp.set_bounds(u, [-bounds.a_max, -bounds.w_max], [bounds.a_max, bounds.w_max])
    ocp.set_bounds(x[3], -bounds.v_max, bounds.v_max)
    return ocp


def run(steps: int = 25, solver: str = "ipopt") -> dict:
    """Close the loop for ``steps`` samples; iterations of the warm and the cold solve at each."""
    ocp = tracking_ocp()
    state = np.array([0.0, 0.0, 0.0, 0.0])
    previous = None
    warm_iterations, cold_iterations, states = [], [], [state]
    for _ in range(steps):
        params = {"x0": state}
        cold = ocp.solve(params=params, solver=solver)
        sol = cold if previous is None else ocp.solve(params=params, solver=solver, warm=previous)
        if previous is not None:
            warm_iterations.append(sol.iterations)
            cold_iterations.append(cold.iterations)
            assert abs(sol.cost - cold.cost) <= 1e-6 * max(1.0, abs(cold.cost)), "warm and cold optima differ"
        state = ocp.integrate(state, sol.u[0], ocp.node_parameters(sol.p, 0), 0.0, HORIZON_S / INTERVALS,
                              HORIZON_S)
        states.append(state)
        previous = sol
    return {"warm": warm_iterations, "cold": cold_iterations, "states": np.array(states)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=25)
    args = parser.parse_args(argv)
    result = run(args.steps)
    for k, (warm, cold) in enumerate(zip(result["warm"], result["cold"]), start=1):
        print(f"step {k:3d}: warm {warm:3d}  cold {cold:3d} iterations")
    total_warm, total_cold = sum(result["warm"]), sum(result["cold"])
    print(f"total: warm {total_warm}, cold {total_cold}, cold/warm = {total_cold / total_warm:.2f}; "
          f"final distance to the goal {np.linalg.norm(result['states'][-1, :2] - GOAL):.3f} m")


if __name__ == "__main__":
    main()
