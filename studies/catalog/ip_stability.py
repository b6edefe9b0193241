"""Study ``ip-stability``: closed-loop stability of the IP switched controller (Fig. 5.2).

One random convex target (V = 0.2) and no obstacles (assumptions (i)-(ii) of 4.4.4); the
robot starts at rest at a random pose ``start_distance`` m from the target. The switched
controller (4.22)-(4.27) runs for 40 s with or without the bounds of 5.1. Measured: whether
the robot enters the cylinder ``||xi - x|| <= epsilon`` (time ``t_eps``) and stays in the near
mode, the final heading error to ``beta``, whether the FOV meets the target, the largest
``Vdot`` of the Lyapunov functions (4.30)/(4.34) along the trajectory, and whether
``||xi - x||`` is non-increasing after ``t_eps``.
"""
from __future__ import annotations


import numpy as np
import pandas as pd

from sensorplan.models.angles import wrap_angle
from sensorplan.models.geometry import Robot, in_c_target
from sensorplan.models.potential import PotentialParameters
from sensorplan.models.unicycle import Bounds
from sensorplan.solvers.potential.controller import ClosedLoop, Gains, closed_loop, goals_from, simulate
from sensorplan.solvers.potential.scenarios import single_target, start_around
from sensorplan.studies.claims import wilson_interval
from sensorplan.studies.study import Claim, ClaimResult, Study
from sensorplan.studies import plots

T_FINAL = 40.0
FREE = PotentialParameters(walls=False)


def _loop(bounds: str) -> ClosedLoop:
    return closed_loop(1, params=FREE, bounds=Bounds() if bounds == "5.1" else Bounds.none(), n_slots=0)


def simulate_point(point, seed):
    rng = np.random.default_rng(seed)
    ws = single_target(rng)
    d = float(point["start_distance"])
    chi0 = start_around(rng, ws.targets[0].centroid.coords[0], d, d)
    xi, beta = goals_from(ws, Robot(), chi0[:2])
    loop = _loop(str(point["bounds"]))
    return ws, xi, beta, simulate(loop, ws, chi0, t_final=T_FINAL, measure=False), loop


def run(point, seed):
    ws, xi, beta, tr, loop = simulate_point(point, seed)
    near = np.flatnonzero(tr.mode > 0)
    reached = bool(near.size)
    k = int(near[0]) if reached else len(tr.t) - 1
    heading_error = float(abs(wrap_angle(beta[0] - tr.chi[-1, 2])))
    return {
        "reached": reached,
        "t_eps": float(tr.t[k]) if reached else float("nan"),
        "stays_near": bool(reached and np.all(tr.mode[k:] > 0)),
        "heading_error": heading_error,
        "final_speed": float(abs(tr.chi[-1, 3])),
        "measured": bool(in_c_target(tr.chi[-1, :3], ws.targets[0], Robot())),
        "max_vdot": float(np.max(tr.lyap_dot)),
        "rho_nonincreasing_after_t_eps": bool(reached and np.all(np.diff(tr.rho[k:]) <= 1e-9)),
        "rho_max_after_t_eps": float(np.max(tr.rho[k:])) if reached else float("nan"),
        "distance": tr.distance,
    }


def _success(results: pd.DataFrame) -> list[ClaimResult]:
    out = []
    for bounds, g in results.groupby("bounds"):
        ok = (g["reached"].astype(bool) & g["stays_near"].astype(bool) & (g["heading_error"] < 1e-2)
              & g["measured"].astype(bool))
        k, n = int(ok.sum()), len(g)
        out.append(ClaimResult(
            claim=f"bounds {bounds}: the switched controller reaches the cylinder, keeps it and turns to beta "
                  "(a measurement) from every start (Fig. 5.2)",
            reproduced=bool(k == n), statistic="fraction of runs", value=k / n, ci95=wilson_interval(k, n)[1],
            details={"runs": n, "median_t_eps_s": float(np.nanmedian(g["t_eps"]))}))
    return out


def _lyapunov(results: pd.DataFrame) -> list[ClaimResult]:
    out = []
    for bounds, g in results.groupby("bounds"):
        worst = float(g["max_vdot"].max())
        k = int((g["max_vdot"] <= 1e-9).sum())
        out.append(ClaimResult(
            claim=f"bounds {bounds}: Vdot <= 0 (1e-9 slack) along every trajectory under assumptions (i)-(ii) "
                  "(4.32), (4.35)" + (" [the proof assumes no bounds]" if bounds == "5.1" else ""),
            reproduced=bool(k == len(g)), statistic="max Vdot over all runs", value=worst,
            ci95=wilson_interval(k, len(g))[1], details={"fraction_of_runs_ok": k / len(g)}))
    return out


def _monotone(results: pd.DataFrame) -> ClaimResult:
    g = results[results["reached"].astype(bool)]
    k, n = int(g["rho_nonincreasing_after_t_eps"].astype(bool).sum()), len(g)
    return ClaimResult(
        claim="||xi - x|| keeps decreasing after t_eps (the sensor stays in the cylinder, Fig. 5.2)",
        reproduced=bool(n > 0 and k == n), statistic="fraction of runs", value=k / max(n, 1), ci95=wilson_interval(k, n)[1],
        details={"max_rho_after_t_eps_m": float(g["rho_max_after_t_eps"].max()) if n else float("nan"),
                 "epsilon_exit_m": Gains().epsilon_exit})


def plot_histories(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.2: theta, v, rho and the controls of one representative run with the bounds of 5.1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    point = {"bounds": "5.1", "start_distance": float(results["start_distance"].max())}
    ws, xi, beta, tr, loop = simulate_point(point, 0)
    fig, ax = plt.subplots(2, 2, figsize=(9, 6))
    t_eps = tr.t[np.argmax(tr.mode > 0)] if np.any(tr.mode > 0) else None
    ax[0, 0].plot(tr.t, tr.chi[:, 2]); ax[0, 0].axhline(beta[0], ls="--", c="k"); ax[0, 0].set_ylabel("theta (rad)")
    ax[0, 1].plot(tr.t, tr.chi[:, 3]); ax[0, 1].set_ylabel("v (m/s)")
    ax[1, 0].plot(tr.t, tr.rho); ax[1, 0].axhline(loop.gains.epsilon, ls="--", c="k"); ax[1, 0].set_ylabel("||xi - x|| (m)")
    ax[1, 1].plot(tr.t, tr.u[:, 0], label="a (m/s^2)"); ax[1, 1].plot(tr.t, tr.u[:, 1], label="w (rad/s)")
    ax[1, 1].legend()
    for a in ax.ravel():
        a.set_xlabel("t (s)")
        if t_eps is not None:
            a.axvline(t_eps, c="r", lw=0.8)
    fig.suptitle("IP switched controller (red: t_eps)")
    path = plots.save_figure(fig, figures_dir, "ip_stability.png")
    return [path]


STUDY = Study(
    name="ip-stability",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"bounds": ["5.1", "none"], "start_distance": [5.0, 10.0, 15.0]},
    quick_grid={"bounds": ["5.1", "none"], "start_distance": [8.0]},
    run=run,
    replicates=20,
    quick_replicates=2,
    claims=(Claim("switched controller reaches cylinder and heading", "Fig. 5.2", _success),
            Claim("Lyapunov derivative is non-positive", "(4.30)-(4.35)", _lyapunov),
            Claim("distance to xi decreases after t_eps", "Fig. 5.2", _monotone)),
    plots=(plot_histories,),
)
