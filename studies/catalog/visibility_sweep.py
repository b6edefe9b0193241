"""Study ``visibility-sweep``: Fig. 5.13 -- detection percentage beta against the FOV's opening angle and radius.

For every (alpha, gamma) of the grid and every replicate seed, one target
trajectory of section 5.3 (constant velocity, sigma = 0.5, dt = 0.2 s,
W = [-50, 50]^2, v_max = 3 m/s, w_max = 0.5 rad/s, the noise levels of 5.3)
is tracked by three controllers on the *same* target and noise realisation
(common random numbers): optimized visibility (Algorithm A.1, eta = 1,
epsilon = 1e-3), the potential tracker (5.5)-(5.7) and the information MPC
(``mpc_horizon`` steps; 0 skips it). beta = detections / steps (%). The claim
"optimized visibility detects more than the potential tracker" is tested per
grid cell on the paired differences (mean, t-based 95% CI; reproduced when the
CI lies above 0); the MPC's beta is reported beside.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from sensorplan.models.tracking import TrackingParameters
from sensorplan.solvers.visibility.simulation import simulate
from sensorplan.solvers.visibility.controllers import optimized_visibility_controller, potential_controller
from sensorplan.solvers.visibility.mpc import InformationMPC
from sensorplan.studies.claims import t_interval
from sensorplan.studies.study import Claim, ClaimResult, Study
from sensorplan.studies import plots

METHODS = ("opt", "pot", "mpc")
LABELS = {"opt": "optimized visibility (A.1)", "pot": "potential tracker (5.5)-(5.7)", "mpc": "information MPC"}


def run(point, seed):
    """beta of the three controllers on one target realisation, plus tracking errors."""
    params = TrackingParameters(alpha=float(point["alpha"]), gamma=float(point["gamma"]))
    steps = int(point["steps"])
    horizon = int(point.get("mpc_horizon", 0))
    controllers = {"opt": optimized_visibility_controller, "pot": potential_controller}
    if horizon > 0:
        controllers["mpc"] = InformationMPC(params, horizon=horizon)
    out = {}
    for name in METHODS:
        if name not in controllers:
            out[f"beta_{name}"] = float("nan")
            out[f"target_rmse_{name}"] = float("nan")
            continue
        result = simulate(controllers[name], params=params, steps=steps, seed=seed)
        error = np.linalg.norm(result.truth[1:, 3:5] - result.estimate[1:, 3:5], axis=1)
        out[f"beta_{name}"] = result.beta
        out[f"target_rmse_{name}"] = float(np.sqrt(np.mean(error**2)))
    out["mpc_failures"] = int(getattr(controllers.get("mpc"), "failures", 0))
    return out


def _cells(results: pd.DataFrame):
    return results.groupby(["alpha", "gamma"], sort=True)


def _opt_beats_potential(results: pd.DataFrame) -> list[ClaimResult]:
    claims = []
    for (alpha, gamma), cell in _cells(results):
        diff, ci = t_interval(cell["beta_opt"] - cell["beta_pot"])
        details = {"alpha": float(alpha), "gamma": float(gamma), "runs": int(len(cell))}
        for name in METHODS:
            details[f"beta_{name}"], details[f"beta_{name}_ci95"] = t_interval(cell[f"beta_{name}"])
        claims.append(ClaimResult(
            claim=f"optimized visibility detects more than the potential tracker (alpha={alpha:.4f}, gamma={gamma:g})",
            reproduced=bool(ci[0] > 0.0),
            statistic="mean paired difference beta_opt - beta_pot (percentage points), t 95% CI",
            value=diff, ci95=ci, details=details))
    return claims


def _mpc_vs_a1(results: pd.DataFrame) -> list[ClaimResult]:
    claims = []
    for (alpha, gamma), cell in _cells(results):
        diff, ci = t_interval(cell["beta_mpc"] - cell["beta_opt"])
        claims.append(ClaimResult(
            claim=f"information MPC detects at least as much as Algorithm A.1 (alpha={alpha:.4f}, gamma={gamma:g})",
            reproduced=bool(np.isfinite(ci[1]) and ci[1] >= 0.0),
            statistic="mean paired difference beta_mpc - beta_opt (percentage points), t 95% CI",
            value=diff, ci95=ci, details={"alpha": float(alpha), "gamma": float(gamma), "runs": int(len(cell))}))
    return claims


def _slice_plot(ax, results, axis, fixed_name, fixed_value):
    cell = results[np.isclose(results[fixed_name], fixed_value)]
    if cell.empty:
        fixed_value = results[fixed_name].iloc[0]
        cell = results[np.isclose(results[fixed_name], fixed_value)]
    for index, (name, marker) in enumerate(zip(METHODS, "osd")):
        g = cell.groupby(axis)[f"beta_{name}"]
        if not np.isfinite(g.mean()).any():
            continue
        x = g.mean().index.to_numpy(float) * (1.0 + 0.015 * (index - 1))  # dodge overlapping markers
        ax.errorbar(x, g.mean().to_numpy(), yerr=g.std(ddof=1).fillna(0).to_numpy(), marker=marker,
                    capsize=3, label=LABELS[name])
    ax.set_ylabel("detection percentage beta (%)")
    ax.set_title(f"{fixed_name} = {fixed_value:.3g}")
    ax.legend(fontsize=7)


def plot_sweep(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.13: beta (mean +- one standard deviation) vs alpha at gamma = 2.5 and vs gamma at alpha = pi/6."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    _slice_plot(axes[0], results, "alpha", "gamma", 2.5)
    axes[0].set_xlabel("opening angle alpha (rad)")
    _slice_plot(axes[1], results, "gamma", "alpha", math.pi / 6)
    axes[1].set_xlabel("radius gamma (m)")
    path = plots.save_figure(fig, figures_dir, "visibility_sweep.png")
    return [path]


STUDY = Study(
    name="visibility-sweep",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"alpha": [math.pi / 12, math.pi / 6, math.pi / 3, math.pi / 2], "gamma": [1.5, 2.5, 3.5, 5.0],
          "steps": [300], "mpc_horizon": [3]},
    quick_grid={"alpha": [math.pi / 6], "gamma": [2.5], "steps": [50], "mpc_horizon": [3]},
    run=run,
    replicates=10,
    quick_replicates=2,
    claims=(
        Claim("optimized visibility detects more than the potential tracker, at every alpha and gamma",
              "Fig. 5.13, Sec. 5.3", _opt_beats_potential),
        Claim("the receding-horizon information MPC detects at least as much as Algorithm A.1", "ours", _mpc_vs_a1),
    ),
    plots=(plot_sweep,),
)
