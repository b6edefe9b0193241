"""Study ``treasure-hunt``: IP vs RRT (RRIT), classical PF, IRD and cell decomposition (Tables 5.1-5.2).

Each replicate draws a random 60 m x 60 m workspace of the cell's densities (targets 15/27/40,
obstacles 10/17/24, the five cells of Table 5.1), target classes, an IR prior per target, the
information values (4.8, nats) and the GPR level each target would return, all from
:mod:`sensorplan.models.sensors` (:mod:`sensorplan.solvers.potential.treasure_hunt`); three robots
start at random free poses (IP and PF move them as a team with repulsion (4.15)) and each
method (IP, RRT, PF, IRD, CD = information cell decomposition; ``methods`` selects; IP, RRT and
PF always run) drives them for ``horizon`` s on the same scenario (paired comparison). Measured per
method: N_c (5.1), D (5.3) and eta (5.2), and the robots' paths (stored beside the row, at
most ``PATH_POINTS`` points each, for the paths figure). The horizon is a parameter: Table 5.2's
distances cannot be covered in 20 s (see docs/deviations.md,
Table 5.2).
"""
from __future__ import annotations


import numpy as np
import pandas as pd

from sensorplan.solvers.potential.treasure_hunt import METHODS, draw_scenario, run_method
from sensorplan.studies import claims, plots
from sensorplan.studies.study import Study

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


PATH_POINTS = 300


def scenario_of(point, seed):
    """The random workspace of one row (a function of the cell and the row's seed only)."""
    m, n = CELLS[str(point["density"])]
    return draw_scenario(np.random.default_rng(np.random.SeedSequence(seed).spawn(1 + len(METHODS))[0]), m, n)


def _thinned(states: np.ndarray) -> np.ndarray:
    """The (x, y) columns of a path at no more than ``PATH_POINTS`` evenly spaced samples (both ends kept)."""
    keep = np.unique(np.linspace(0, len(states) - 1, min(len(states), PATH_POINTS)).round().astype(int))
    return np.asarray(states, float)[keep, :2].astype(np.float32)


def run(point, seed):
    m, n = CELLS[str(point["density"])]
    horizon = float(point["horizon"])
    seeds = np.random.SeedSequence(seed).spawn(1 + len(METHODS))
    scenario = scenario_of(point, seed)
    out, arrays = {"n_targets": m, "n_obstacles": n}, {}
    for method, s in zip(METHODS, seeds[1:]):
        if method not in methods_of(point):
            continue
        paths = []
        for key, value in run_method(scenario, method, horizon, np.random.default_rng(s), paths=paths).items():
            out[f"{method}_{key}"] = value
        arrays.update({f"{method}_path{r}": _thinned(states) for r, states in enumerate(paths) if len(states)})
    out["arrays"] = arrays
    return out


def _ip_beats(other: str, metric: str, name: str) -> claims.Claim:
    return claims.exceeds(f"IP_{metric}", f"{other}_{metric}", f"IP's {name} exceeds {other}'s in every cell "
                          "(obstacle and target density, horizon)", "Table 5.2",
                          id=f"ip-beats-{other.lower()}-{metric.lower().replace('_', '')}",
                          by=("density", "horizon"), family_size=len(CELLS) * 2, min_n=5,
                          unit="" if metric == "N_c" else "1/m")


def plot_table(results: pd.DataFrame, figures_dir) -> list:
    """Means of eta, N_c and D per cell and method (Tables 5.1-5.2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    groups = results.groupby(["density", "horizon"])
    labels = [f"{d.replace('obs-', 'obstacles ').replace('/tgt-', ', targets ')}, {h:g} s" for d, h in groups.groups]
    present = [m for m in METHODS if f"{m}_eta" in results]
    width = 0.8 / len(present)
    for ax, metric, unit in zip(axes, ("eta", "N_c", "D"), ("eta (5.2)", "N_c (5.1)", "D (5.3), m")):
        for k, method in enumerate(present):
            stats = [claims.t_interval(g[f"{method}_{metric}"]) for _, g in groups]
            means = np.array([m for m, _ in stats])
            errors = np.array([[m - lo, hi - m] if np.isfinite(lo) else [0.0, 0.0] for m, (lo, hi) in stats]).T
            ax.bar(np.arange(len(means)) + width * (k - (len(present) - 1) / 2), means, width, yerr=errors,
                   capsize=2, label=method)
        ax.set_xticks(np.arange(len(labels)), labels, fontsize=7, rotation=35, ha="right")
        ax.set_title(f"{unit}: mean and 95% t interval", fontsize=9)
    axes[0].legend()
    path = plots.save_figure(fig, figures_dir, "treasure_hunt_table.png")
    return [path]


def plot_paths(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.4: the three robots' paths of each method that ran (IP and PF at least) on the first
    stored workspace of the first cell at the longest horizon, from the row's stored paths; the
    titles are the row's own metrics."""
    from pathlib import Path

    from sensorplan.studies.store import load_arrays

    plt = plots.pyplot()
    horizon = float(results["horizon"].max())
    row = results[(results["density"] == results["density"].iloc[0]) & (results["horizon"] == horizon)].iloc[0]
    scenario = scenario_of(row, int(row["seed"]))
    arrays = load_arrays(Path(figures_dir).parent, row["param_hash"])
    methods = [k for k in METHODS if f"{k}_path0" in arrays]
    fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 4.6), squeeze=False)
    for ax, method in zip(axes[0], methods):
        for o in scenario.workspace.obstacles:
            ax.fill(*o.exterior.xy, color="k")
        for t, v in zip(scenario.workspace.targets, scenario.workspace.values):
            ax.fill(*t.exterior.xy, color=plt.cm.Reds(0.3 + v / max(scenario.workspace.values.max(), 1e-9) * 0.7))
        for r in range(sum(name.startswith(f"{method}_path") for name in arrays)):
            states = arrays[f"{method}_path{r}"]
            ax.plot(states[:, 0], states[:, 1], lw=1.2, label=f"robot {r + 1}")
            ax.plot(*states[0, :2], "ko", ms=3, label="start" if r == 0 else None)
        ax.set_aspect("equal"); ax.set_xlim(0, scenario.workspace.width); ax.set_ylim(0, scenario.workspace.height)
        ax.set_xlabel("x (m)"); ax.set_ylabel("y (m)")
        ax.set_title(f"{method}: measured {int(row[f'{method}_measured'])}, N_c {row[f'{method}_N_c']:.3g}, "
                     f"D {row[f'{method}_D']:.0f} m", fontsize=9)
    from matplotlib.patches import Patch

    handles, names = axes[0][0].get_legend_handles_labels()
    handles += [Patch(color="k"), Patch(color=plt.cm.Reds(0.8))]
    names += ["obstacle", "target (darker: higher value)"]
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=8, bbox_to_anchor=(0.5, -0.04))
    fig.suptitle(f"{row['density']}, horizon {horizon:g} s, replicate {int(row['replicate'])}", fontsize=10)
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
    claims=(_ip_beats("RRT", "eta", "efficiency eta (5.2)"), _ip_beats("PF", "eta", "efficiency eta (5.2)"),
            _ip_beats("RRT", "N_c", "classification performance N_c (5.1)"),
            _ip_beats("PF", "N_c", "classification performance N_c (5.1)")),
    plots=(plot_table, plot_paths),
    version="6",
)
