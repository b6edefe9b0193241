"""Study ``ip-narrow-passage``: two IP-controlled robots in a narrow passage (Fig. 5.1).

Two rectangular obstacles leave a passage of width ``gap`` m (robots are 1 m discs; the
barrier (4.14) acts within d0 = 2 m of the walls). Target T1 is left and T2 right of the
passage; robot 1 starts right and is assigned T1, robot 2 starts left and is assigned T2,
so they meet inside the passage. Starts are perturbed by up to 0.5 m per replicate. The
robots see each other as moving obstacles (4.15); ``rule`` is ``printed`` (the symmetric
barrier (4.15)) or ``yield`` (right of way: robot 2 keeps an extra clearance of
``YIELD_CLEARANCE`` m from robot 1 in (4.15), so it gives way). Measured within ``T_FINAL`` s:
both targets measured, the smallest robot-robot and robot-obstacle clearances, and the time
until both are measured.

Why the printed barrier stalls at 5 m: a robot on the centre line of a passage of width
``g`` is ``g/2 - r`` from each wall, inside the wall barrier (4.14) whenever
``g < 2 (r + d0) = 5 m``, and two robots side by side are inside each other's barrier (4.15)
unless their centres are ``2 r + d0 = 3 m`` apart, so passing side by side with no barrier
needs ``g >= 2 (r + d0) + 2 r + d0 = 8 m``. At 5 m the symmetric head-on meeting is a slowly
unstable equilibrium of the two-robot potential: one robot is eventually pushed back out of
the passage, and both turn around at ``|w| < pi/10`` rad/s (10 s per half turn).
"""
from __future__ import annotations


import numpy as np
import pandas as pd
from shapely import Point

from sensorplan.models.errors import InputError
from sensorplan.models.geometry import Robot
from sensorplan.solvers.potential.controller import closed_loop_for, simulate_team
from sensorplan.solvers.potential.scenarios import narrow_passage
from sensorplan.studies import claims
from sensorplan.studies.study import Study
from sensorplan.studies import plots

T_FINAL = 120.0
#: extra clearance (m) the yielding robot keeps from the one with the right of way: one robot radius
YIELD_CLEARANCE = 0.5
RULES = ("printed", "yield")


def simulate_point(point, seed):
    rng = np.random.default_rng(seed)
    ws, starts = narrow_passage(float(point["gap"]))
    starts = starts + np.c_[rng.uniform(-0.5, 0.5, (2, 2)), np.zeros((2, 2))]
    loop = closed_loop_for(ws, n_robots=2)
    rule = str(point.get("rule", "yield"))
    if rule not in RULES:
        raise InputError("rule", f"unknown rule {rule!r}; use one of {RULES}")
    clearance = YIELD_CLEARANCE if rule == "yield" else 0.0
    return ws, simulate_team(loop, ws, starts, t_final=T_FINAL, assigned=[[0], [1]],
                                yield_clearance=clearance)


def run(point, seed):
    ws, (a, b) = simulate_point(point, seed)
    n = min(len(a.t), len(b.t))
    r = Robot().radius
    robot_gap = float(np.min(np.linalg.norm(a.chi[:n, :2] - b.chi[:n, :2], axis=1)) - 2 * r)
    clearance = float(min(o.distance(Point(c[:2])) for tr in (a, b) for c in tr.chi for o in ws.obstacles) - r)
    both = 0 in a.measured and 1 in b.measured
    return {"both_measured": bool(both), "robot_clearance": robot_gap, "obstacle_clearance": clearance,
            "collision": bool(robot_gap <= 0 or clearance <= 0),
            "time_to_measure": float(max(a.measured.get(0, np.nan), b.measured.get(1, np.nan))),
            "distance": a.distance + b.distance}


def _passed(rows: pd.DataFrame):
    return rows["both_measured"].astype(bool) & ~rows["collision"].astype(bool)


def _passes(rule: str, text: str) -> claims.Claim:
    return claims.fraction(_passed, f"{text}: both robots measure their assigned target within {T_FINAL:g} s "
                           "without collision in at least 80% of runs, at every gap", "Fig. 5.1",
                           id=f"narrow-passage-{rule}", where={"rule": rule}, at_least=0.8, by=("gap",),
                           family_size=4, min_n=15, statistic="share of runs where both pass without collision")


def plot_paths(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.1: the first stored run at the narrowest gap (right-of-way rule if it ran), recomputed
    from that row's point and seed (the same numbers as the row)."""
    plt = plots.pyplot()
    gap = float(sorted(results["gap"].unique())[0])
    rows = results[results["gap"] == gap]
    rows = rows[rows["rule"] == "yield"] if "rule" in rows and (rows["rule"] == "yield").any() else rows
    row = rows.iloc[0]
    ws, trs = simulate_point(row, int(row["seed"]))
    fig, ax = plt.subplots(figsize=(8, 4))
    for o in ws.obstacles:
        ax.fill(*o.exterior.xy, color="k")
    for t in ws.targets:
        ax.fill(*t.exterior.xy, color="r")
    for k, (tr, c) in enumerate(zip(trs, ("b", "g"))):
        ax.plot(tr.chi[:, 0], tr.chi[:, 1], c=c, label=f"robot {k + 1} (assigned T{k + 1})")
        ax.plot(*tr.chi[0, :2], c + "o")
    ax.set_aspect("equal"); ax.set_xlim(0, ws.width); ax.set_ylim(0, ws.height)
    ax.set_xlabel("x (m)"); ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"passage {gap:g} m, rule {row['rule']}, replicate {int(row['replicate'])}: both measured "
                 f"{bool(row['both_measured'])}, closest approach {row['robot_clearance']:.2f} m (black: walls, "
                 "red: targets)", fontsize=8)
    path = plots.save_figure(fig, figures_dir, "ip_narrow_passage.png")
    return [path]


STUDY = Study(
    name="ip-narrow-passage",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"gap": [4.0, 5.0, 6.0, 8.0], "rule": list(RULES)},
    quick_grid={"gap": [6.0], "rule": list(RULES)},
    run=run,
    replicates=20,
    quick_replicates=16,
    claims=(_passes("yield", "with the right-of-way rule"), _passes("printed", "with the printed symmetric barrier")),
    plots=(plot_paths,),
)
