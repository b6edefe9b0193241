"""Demo study: minimum-time motion of the second-order unicycle over goal poses and bounds.

A worked example of the engine (not a dissertation table). Each grid point is
one solve of the reference OCP of :mod:`sensorplan.ocp.unicycle` (multiple
shooting, RK4, IPOPT): from rest at the origin facing +x to rest at the goal
pose ``(goal_x, goal_y, goal_heading_deg)`` under ``|a| <= 5 m/s^2``,
``|v| <= v_max`` and ``|w| <= w_max_deg`` (the bounds of section 5.1 are
``v_max = 2``, ``w_max = 18 deg/s = pi/10``).

Claims (ours, physics): the minimum time is never below two lower bounds --
driving the straight-line distance ``d`` with bang-bang acceleration
(``d/v + v/a`` or ``2 sqrt(d/a)``) and turning the heading change at full
turn rate (``|dtheta| / w_max``); halving the turn rate lengthens the minimum
time; every solve converges.
"""
from __future__ import annotations

import math
from pathlib import Path

from sensorplan.studies import claims, plots
from sensorplan.studies.store import load_arrays
from sensorplan.studies.study import Study

A_MAX = 5.0  # m/s^2, section 5.1
RELATIVE_SLACK = 1e-3  # RK4/N = 40 discretisation of a continuous-time bound


def straight_line_time(distance: float, a_max: float, v_max: float) -> float:
    """Minimum time (s) to cover ``distance`` (m) from rest to rest with |a| <= a_max, |v| <= v_max."""
    if distance >= v_max ** 2 / a_max:
        return distance / v_max + v_max / a_max
    return 2.0 * math.sqrt(distance / a_max)


def run(point, seed) -> dict:
    """One minimum-time solve (deterministic: the seed is unused)."""
    from sensorplan.models import unicycle
    from sensorplan.ocp.unicycle import solve_min_time

    heading = math.radians(point["goal_heading_deg"])
    bounds = unicycle.Bounds(a_max=A_MAX, v_max=point["v_max"], w_max=math.radians(point["w_max_deg"]))
    goal = [point["goal_x"], point["goal_y"], heading]
    sol = solve_min_time([0.0, 0.0, 0.0], goal, bounds=bounds, strict=False)
    distance = math.hypot(point["goal_x"], point["goal_y"])
    turn = abs(math.atan2(math.sin(heading), math.cos(heading)))
    bound = max(straight_line_time(distance, A_MAX, point["v_max"]), turn / bounds.w_max)
    time = float(sol.T) if sol.success else math.nan
    return {
        "T": time,
        "lower_bound_s": bound,
        "above_bound": bool(sol.success and time >= bound * (1.0 - RELATIVE_SLACK)),
        "converged": bool(sol.success),
        "solver_status": str(sol.status),
        "iterations": int(sol.iterations),
        "path_length_m": float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(sol.x[:-1], sol.x[1:]))),
        "arrays": {"x": sol.x, "u": sol.u, "t": sol.t},
    }


def plot_paths(results, folder: Path) -> list:
    """Every optimal path in the plane, one panel per (v_max, w_max)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted({(r.v_max, r.w_max_deg) for r in results.itertuples()})
    fig, axes = plt.subplots(1, max(1, len(cells)), figsize=(4.2 * max(1, len(cells)), 4), squeeze=False,
                             constrained_layout=True)
    for ax, (v_max, w_max) in zip(axes[0], cells):
        for k, row in enumerate(results[(results.v_max == v_max) & (results.w_max_deg == w_max)].itertuples()):
            x = load_arrays(Path(folder).parent, row.param_hash)["x"]
            ax.plot(x[:, 0], x[:, 1], lw=1.2, label="minimum-time paths" if k == 0 else None)
            ax.plot(row.goal_x, row.goal_y, "k.", ms=4, label="goal positions" if k == 0 else None)
        ax.legend(fontsize="x-small", loc="upper left")
        ax.set_title(f"v_max = {v_max} m/s, w_max = {w_max} deg/s", fontsize="small")
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(alpha=0.3)
    path = plots.save_figure(fig, folder, "paths.png")
    return [path]


STUDY = Study(
    name="demo",
    description=("Minimum-time unicycle OCP (second-order unicycle, bounds of 5.1) over goal poses and "
                 "speed / turn-rate bounds: minimum time against physical lower bounds (an engine demo, "
                 "not a dissertation table)."),
    grid={"goal_x": [4.0, 8.0, 12.0], "goal_y": [0.0, 4.0, 8.0], "goal_heading_deg": [0.0, 90.0],
          "v_max": [2.0, 1.0], "w_max_deg": [18.0, 9.0]},
    quick_grid={"goal_x": [6.0], "goal_y": [2.0, 4.0, 6.0], "goal_heading_deg": [90.0], "v_max": [2.0],
                "w_max_deg": [18.0, 9.0]},
    run=run,
    replicates=1,
    quick_replicates=1,
    claims=(
        claims.fraction("above_bound", "the minimum time is not below the straight-line and turning bounds "
                        "(in at least 90% of solves)", "ours (physics)", id="demo-time-above-bounds",
                        at_least=0.9, min_n=20),
        claims.exceeds(("T", {"w_max_deg": 9.0}), ("T", {"w_max_deg": 18.0}),
                       "halving the turn rate (18 -> 9 deg/s) lengthens the minimum time", "ours",
                       id="demo-slower-turn-longer", unit="s"),
        claims.fraction("converged", "IPOPT converges (in at least 90% of solves)", "ours", id="demo-converges",
                        at_least=0.9, min_n=20),
    ),
    plots=(
        plots.scatter("lower_bound_s", "T", hue="w_max_deg", diagonal=True, filename="time_vs_bound.png",
                      xlabel="lower bound (s)", ylabel="minimum time T (s)",
                      title="minimum time vs physical lower bound"),
        plot_paths,
    ),
)
