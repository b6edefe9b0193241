"""Study ``treasure-hunt``: IP vs RRT (RRIT), classical PF, IRD and cell decomposition (Tables 5.1-5.2).

Each replicate draws a random 60 m x 60 m workspace of the cell's densities (targets 15/27/40,
obstacles 10/17/24, the five cells of Table 5.1), target classes, an IR prior per target, the
information values (4.8, nats) and the GPR level each target would return, all from
:mod:`sensorplan.models.sensors` (:mod:`sensorplan.solvers.potential.treasure_hunt`); three robots
start at random free poses (IP and PF move them as a team with repulsion (4.15)) and each
method (IP, RRT, PF, IRD, CD = information cell decomposition; ``methods`` selects; IP, RRT and
PF always run) drives them for ``horizon`` s on the same scenario (paired comparison). Measured per
method: N_c (5.1), D (5.3) and eta (5.2). The horizon is a parameter (Table 5.2's
distances cannot be covered in 20 s; see docs/deviations.md, Table 5.2).
"""
from __future__ import annotations


import numpy as np
import pandas as pd

from sensorplan.solvers.potential.treasure_hunt import METHODS, draw_scenario, run_method
from sensorplan.studies.claims import t_interval
from sensorplan.studies.study import Claim, ClaimResult, Study
from sensorplan.studies import plots

CELLS = {  # Table 5.1: (obstacle density, target density) -> (M targets, N obstacles)
    "obs-medium/tgt-low": (15, 17),
    "obs-medium/tgt-medium": (27, 17),
    "obs-medium/tgt-high": (40, 17),
    "obs-low/tgt-medium": (27, 10),
    "obs-high/tgt-medium": (27, 24),
}


def methods_of(point) -> list[str]:
    names = [m.strip() for m in str(point.get("methods", ",".join(METHODS))).split(",")]
    for required in ("IP", "RRT", "PF"):
        if required not in names:
            names.append(required)
    return [m for m in METHODS if m in names]


def run(point, seed):
    m, n = CELLS[str(point["density"])]
    horizon = float(point["horizon"])
    seeds = np.random.SeedSequence(seed).spawn(1 + len(METHODS))
    scenario = draw_scenario(np.random.default_rng(seeds[0]), m, n)
    out = {"n_targets": m, "n_obstacles": n}
    for method, s in zip(METHODS, seeds[1:]):
        if method not in methods_of(point):
            continue
        for key, value in run_method(scenario, method, horizon, np.random.default_rng(s)).items():
            out[f"{method}_{key}"] = value
    return out


def _versus(metric: str, results: pd.DataFrame) -> list[ClaimResult]:
    """Per cell and horizon: IP's mean ``metric`` and the paired differences IP - other with
    95% t intervals; reproduced when both intervals vs RRT and PF lie above 0. IRD and CD
    (when they ran) are reported in the details with the same statistics."""
    out = []
    others = [m for m in METHODS[1:] if f"{m}_{metric}" in results]
    for (density, horizon), g in results.groupby(["density", "horizon"]):
        ip_mean, ip_ci = t_interval(g[f"IP_{metric}"])
        diffs = {other: t_interval(g[f"IP_{metric}"].to_numpy(float) - g[f"{other}_{metric}"].to_numpy(float))
                 for other in others if g[f"{other}_{metric}"].notna().all()}
        out.append(ClaimResult(
            claim=f"{density}, horizon {horizon:g} s: IP's {metric} exceeds RRT's and PF's",
            reproduced=bool(all(diffs[o][1][0] > 0 for o in ("RRT", "PF"))),
            statistic=f"mean IP {metric}", value=ip_mean, ci95=ip_ci,
            details={"workspaces": len(g), **{f"mean_{o}": float(g[f"{o}_{metric}"].mean()) for o in diffs},
                     **{f"IP_minus_{o}": d for o, (d, _) in diffs.items()},
                     **{f"IP_minus_{o}_ci95": list(ci) for o, (_, ci) in diffs.items()}}))
    return out


def plot_table(results: pd.DataFrame, figures_dir) -> list:
    """Means of eta, N_c and D per cell and method (Tables 5.1-5.2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    groups = results.groupby(["density", "horizon"])
    labels = [f"{d}\n{h:g} s" for d, h in groups.groups]
    present = [m for m in METHODS if f"{m}_eta" in results]
    width = 0.8 / len(present)
    for ax, metric in zip(axes, ("eta", "N_c", "D")):
        for k, method in enumerate(present):
            means = groups[f"{method}_{metric}"].mean().to_numpy()
            ax.bar(np.arange(len(means)) + width * (k - (len(present) - 1) / 2), means, width, label=method)
        ax.set_xticks(np.arange(len(labels)), labels, fontsize=6, rotation=30)
        ax.set_title(metric)
    axes[0].legend()
    path = plots.save_figure(fig, figures_dir, "treasure_hunt_table.png")
    return [path]


def plot_paths(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.4: the three robots' paths of each method that ran (IP and PF at least) on one
    workspace of the first cell, at the longest horizon."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    horizon = float(results["horizon"].max())
    m, n = CELLS[str(results["density"].iloc[0])]
    scenario = draw_scenario(np.random.default_rng(0), m, n)
    methods = [k for k in METHODS if f"{k}_eta" in results] or ["IP", "PF"]
    fig, axes = plt.subplots(1, len(methods), figsize=(5.2 * len(methods), 5.5), squeeze=False)
    for ax, method in zip(axes[0], methods):
        paths = []
        metrics = run_method(scenario, method, horizon, np.random.default_rng(1), paths=paths)
        for o in scenario.workspace.obstacles:
            ax.fill(*o.exterior.xy, color="k")
        for t, v in zip(scenario.workspace.targets, scenario.workspace.values):
            ax.fill(*t.exterior.xy, color=plt.cm.Reds(0.3 + v / max(scenario.workspace.values.max(), 1e-9) * 0.7))
        for states in paths:
            ax.plot(states[:, 0], states[:, 1], lw=1.2)
            ax.plot(*states[0, :2], "ko", ms=3)
        ax.set_aspect("equal"); ax.set_xlim(0, scenario.workspace.width); ax.set_ylim(0, scenario.workspace.height)
        ax.set_title(f"{method}: measured {metrics['measured']}, N_c {metrics['N_c']}, D {metrics['D']:.0f} m",
                     fontsize=9)
    path = plots.save_figure(fig, figures_dir, "treasure_hunt_paths.png")
    return [path]


STUDY = Study(
    name="treasure-hunt",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"density": list(CELLS), "horizon": [20.0, 100.0], "methods": [",".join(METHODS)]},
    quick_grid={"density": ["obs-medium/tgt-medium"], "horizon": [20.0], "methods": ["IP,RRT,PF"]},
    run=run,
    replicates=20,
    quick_replicates=1,
    claims=(Claim("IP's eta exceeds RRT's and PF's", "Table 5.2", lambda r: _versus("eta", r)),
            Claim("IP's N_c exceeds RRT's and PF's", "Table 5.2", lambda r: _versus("N_c", r))),
    plots=(plot_table, plot_paths),
    version="5",
)
