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
from sensorplan.solvers.potential.controller import ClosedLoop, closed_loop, goals_from, simulate
from sensorplan.solvers.potential.scenarios import single_target, start_around
from sensorplan.studies import claims
from sensorplan.studies.study import Study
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


def _measures(rows: pd.DataFrame):
    return (rows["reached"].astype(bool) & rows["stays_near"].astype(bool) & (rows["heading_error"] < 1e-2)
            & rows["measured"].astype(bool))


def _lyapunov_ok(rows: pd.DataFrame):
    return rows["max_vdot"].astype(float) <= 1e-9


def _monotone_after(rows: pd.DataFrame):
    """Per run that reached the cylinder (NaN otherwise): ``||xi - x||`` non-increasing after t_eps."""
    return rows["rho_nonincreasing_after_t_eps"].astype(float).where(rows["reached"].astype(bool))


def plot_histories(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.2: theta, v, rho and the controls of the first stored run with the bounds of 5.1 at the
    largest start distance, recomputed from that row's point and seed (the same numbers as the row)."""
    plt = plots.pyplot()
    rows = results[results["bounds"] == "5.1"] if (results["bounds"] == "5.1").any() else results
    row = rows[rows["start_distance"] == rows["start_distance"].max()].iloc[0]
    ws, xi, beta, tr, loop = simulate_point(row, int(row["seed"]))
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
    fig.suptitle(f"IP switched controller, bounds {row['bounds']}, start {row['start_distance']:g} m, replicate "
                 f"{int(row['replicate'])} (red: t_eps = {row['t_eps']:.3g} s)")
    path = plots.save_figure(fig, figures_dir, "ip_stability.png")
    return [path]


STUDY = Study(
    name="ip-stability",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"bounds": ["5.1", "none"], "start_distance": [5.0, 10.0, 15.0]},
    quick_grid={"bounds": ["5.1", "none"], "start_distance": [8.0]},
    run=run,
    replicates=20,
    quick_replicates=60,  # 120 cheap rows: enough to decide the 90% claims and their family
    claims=(
        claims.fraction(_measures, "the switched controller reaches the cylinder, keeps it and turns to beta (a "
                        "measurement) from at least 90% of starts, with and without the bounds of 5.1", "Fig. 5.2",
                        id="ip-reaches-and-measures", at_least=0.9, by=("bounds",), family_size=2, min_n=20,
                        statistic="share of runs that end with a measurement"),
        claims.fraction(_lyapunov_ok, "Vdot <= 0 (1e-9 slack) along at least 90% of trajectories under "
                        "assumptions (i)-(ii), with and without the bounds (the proof assumes none)", "(4.32), (4.35)",
                        id="lyapunov-nonpositive", at_least=0.9, by=("bounds",), family_size=2, min_n=20,
                        statistic="share of runs with max Vdot <= 1e-9"),
        claims.fraction(_monotone_after, "||xi - x|| keeps decreasing after t_eps in at least 90% of the runs that "
                        "reach the cylinder", "Fig. 5.2", id="distance-decreases-after-t-eps", at_least=0.9,
                        min_n=20, statistic="share of runs with ||xi - x|| non-increasing after t_eps"),
    ),
    plots=(plot_histories,),
)
