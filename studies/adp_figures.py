"""Figures of hybrid ADP like Figs. 6.3 and 6.4 of the dissertation."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sensorplan.studies import plots


def plot_cost_per_cycle(costs_per_seed: dict, optimum: float, path, title: str = "") -> Path:
    """Fig. 6.3: cost (6.17) of the ADP policy per cycle (one line per seed) and the exact optimum (dashed)."""
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for seed, costs in sorted(costs_per_seed.items()):
        ax.plot(np.arange(len(costs)), costs, marker="o", ms=3, lw=1, label=f"seed {seed}")
    ax.axhline(optimum, color="k", ls="--", label="exact optimum")
    ax.set_xlabel("cycle l")
    ax.set_ylabel("cost J (6.17)")
    ax.set_title(title or "Hybrid ADP cost per cycle (cf. Fig. 6.3)")
    ax.legend(fontsize=7, ncol=2)
    return plots.save_figure(fig, Path(path).parent, Path(path).name)


def plot_state_trajectories(x_per_cycle, modes_per_cycle, optimal_x: np.ndarray, optimal_modes, path,
                            cycles=(0, 1, 2, 3, 5)) -> Path:
    """Fig. 6.4: state trajectories x1-x2 of the ADP policy at some cycles against the optimal one.

    ``x_per_cycle[l]`` (N+1, 2) and ``modes_per_cycle[l]`` (N,) are the states and 1-based modes
    of cycle ``l``; mode 1 is drawn red, mode 2 blue.
    """
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(6, 5))
    colours = {1: "tab:red", 2: "tab:blue"}

    def draw(x, modes, style, alpha, label):
        for k, m in enumerate(modes):
            ax.plot(x[k:k + 2, 0], x[k:k + 2, 1], style, color=colours.get(int(m), "gray"), alpha=alpha, lw=1.2)
        ax.plot([], [], style, color="gray", label=label)

    draw(np.asarray(optimal_x), optimal_modes, "--", 1.0, "exact optimum")
    for l in cycles:
        if l < len(x_per_cycle):
            draw(np.asarray(x_per_cycle[l]), modes_per_cycle[l], "-", 0.35 + 0.6 * l / max(cycles), f"ADP cycle {l}")
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title("State trajectories per cycle (cf. Fig. 6.4)\nred: mode 1, blue: mode 2", fontsize=10)
    ax.legend(fontsize=7)
    return plots.save_figure(fig, Path(path).parent, Path(path).name)
