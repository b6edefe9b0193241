"""Tutorial (c): a study file of your own, run by ``sensorplan study run examples/my_study.py``.

Minimum-time control of the Van der Pol oscillator (the model of
``tutorial_ocp.py``) to the origin, swept over the control bound ``u_max``;
each replicate draws its own initial state from its seed. Because the axis
``u_max`` is in ``seed_ignores``, every bound sees the same initial states, so
the claim compares paired solves.
"""
import casadi as ca
import numpy as np

from sensorplan.ocp.problem import OCP, FreeTime
from sensorplan.studies import claims, plots
from sensorplan.studies.study import Study


def van_der_pol(x, u):
    return ca.vertcat((1 - x[1] ** 2) * x[0] - x[1] + u, x[0])


def run(point, seed):
    x_start = np.random.default_rng(seed).uniform(-0.5, 0.5, 2)
    ocp = OCP(N=30, T=FreeTime(guess=5.0, lb=0.1, ub=60.0))
    x = ocp.state("x", 2)
    u = ocp.control("u", 1)
    ocp.set_ode(van_der_pol(x, u))
    ocp.minimize_time()
    ocp.subject_to_initial(x == x_start)
    ocp.subject_to_final(x == [0.0, 0.0])
    ocp.set_bounds(u, -point["u_max"], point["u_max"])
    sol = ocp.solve(strict=False)
    return {"T": float(sol.T) if sol.success else float("nan"), "converged": bool(sol.success),
            "iterations": int(sol.iterations), "arrays": {"x": sol.x, "u": sol.u}}


STUDY = Study(
    name="my-van-der-pol",
    description="Minimum time of the Van der Pol oscillator to the origin vs the control bound.",
    grid={"u_max": [1.0, 2.0, 4.0]},
    quick_grid={"u_max": [1.0, 4.0]},
    run=run,
    replicates=8,
    quick_replicates=4,
    seed_ignores=("u_max",),
    claims=(
        claims.exceeds(("T", {"u_max": 1.0}), ("T", {"u_max": 4.0}),
                       "a tighter control bound takes longer", "ours", id="tighter-bound-longer", unit="s"),
        claims.fraction("converged", "at least 80% of the solves converge", "ours", id="solves-converge",
                        at_least=0.8, min_n=10),
    ),
    plots=(plots.mean_ci("u_max", "T"),),
)
