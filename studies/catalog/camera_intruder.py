"""Study ``camera-intruder``: Figs 5.8-5.11 of Sec. 5.2.

Four FOV strategies (DP-GP EKL, MI, Heuristic, Random) under the MIP, IIP and
LIP priors.  Each run simulates one mission (:mod:`sensorplan.solvers.camera.mission`):
up to four targets at a time, two zoom levels, the DP-GP model re-learned every
five finished trajectories; it records the velocity RMS error (5.4) on
held-out trajectories after every update and the fraction of the first
field's targets that were observed.  The claim, per prior: DP-GP EKL reaches
the lowest final RMS error.
"""
from __future__ import annotations

import json

import numpy as np
import pandas as pd

from sensorplan.solvers.camera.mission import PRIORS, MissionSettings, run_mission
from sensorplan.solvers.camera.strategies import STRATEGIES
from sensorplan.solvers.camera.dpgp import GibbsSettings
from sensorplan.studies.blas import single_threaded_blas
from sensorplan.studies import claims
from sensorplan.studies.study import Study
from sensorplan.studies import plots


def settings_of(point) -> MissionSettings:
    gibbs = GibbsSettings(
        burn_in=int(point.get("gibbs_burn_in", 200)),
        samples=int(point.get("gibbs_samples", 40)),
        thinning=int(point.get("gibbs_thinning", 5)),
    )
    return MissionSettings(
        steps=int(point.get("steps", 120)),
        particles=int(point.get("particles", 50)),
        test_trajectories=int(point.get("test_trajectories", 100)),
        update_every=int(point.get("update_every", 5)),
        gibbs=gibbs,
    )


METRICS = ("final_rms", "initial_rms", "first_field_observed", "measurements", "updates", "rms_curve")


def run(point, seed):
    """All four strategies on the same mission world under ``point["prior"]``.

    The world (targets, prior trajectories, held-out set) depends on the seed
    only, so the strategies are compared paired.  Metrics are prefixed with
    the strategy: ``"dpgp-ekl_final_rms"``, ...; ``targets`` is shared.
    """
    single_threaded_blas()
    row, arrays = {}, {}
    for strategy in STRATEGIES:
        out = run_mission(strategy, str(point["prior"]), seed, settings_of(point))
        row.update({
            f"{strategy}_final_rms": out["final_rms"],
            f"{strategy}_initial_rms": float(out["rms"][0]),
            f"{strategy}_first_field_observed": out["first_field_observed"],
            f"{strategy}_measurements": out["measurements"],
            f"{strategy}_updates": out["updates"],
            # The curve also as JSON text, so plots work from the flat table alone.
            f"{strategy}_rms_curve": json.dumps([[int(t), float(e)] for t, e in zip(out["times"], out["rms"])]),
        })
        arrays[f"{strategy}_times"], arrays[f"{strategy}_rms"] = out["times"], out["rms"]
        row["targets"] = out["targets"]
    row["arrays"] = arrays
    return row


def long_table(results: pd.DataFrame) -> pd.DataFrame:
    """One row per (run, strategy) with columns ``run, prior, strategy`` and :data:`METRICS`."""
    parts = []
    for strategy in STRATEGIES:
        cols = {f"{strategy}_{m}": m for m in METRICS if f"{strategy}_{m}" in results}
        if not cols:
            continue
        part = results[["prior", *cols]].rename(columns=cols)
        part.insert(0, "run", np.arange(len(results)))
        part.insert(2, "strategy", strategy)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def _ekl_margin(ok, failed) -> claims.Estimate:
    """``max over other strategies s of mean(EKL - s)`` of the final RMS (paired on the same worlds),
    with a bootstrap over the runs: below 0 means DP-GP EKL is lower than every other strategy."""
    others = [s for s in STRATEGIES if s != "dpgp-ekl" and f"{s}_final_rms" in ok]
    if "dpgp-ekl_final_rms" not in ok or not others:
        return claims.Estimate(float("nan"), 0, claims.draws_estimate(float("nan"), [], 0).interval)
    diffs = np.column_stack([ok["dpgp-ekl_final_rms"].to_numpy(float) - ok[f"{s}_final_rms"].to_numpy(float)
                             for s in others])
    diffs = diffs[np.all(np.isfinite(diffs), axis=1)]
    rng = np.random.default_rng(claims.claim_seed("ekl-lowest-final-rms"))
    draws = diffs[rng.integers(0, len(diffs), (claims.BOOTSTRAP_RESAMPLES, len(diffs)))].mean(axis=1).max(axis=1) \
        if len(diffs) else []
    means = diffs.mean(axis=0) if len(diffs) else np.full(len(others), np.nan)
    est = claims.draws_estimate(float(np.max(means)), draws, len(diffs))
    return claims.Estimate(est.value, est.n, est.interval,
                           {"closest_other": others[int(np.argmax(means))] if len(diffs) else None,
                            "mean_ekl_minus": {s: float(m) for s, m in zip(others, means)},
                            "mean_final_rms": {s: float(np.nanmean(ok[f"{s}_final_rms"].to_numpy(float)))
                                               for s in ["dpgp-ekl", *others]}})


def _run_curves(results: pd.DataFrame, strategy: str):
    """(times, rms) of every run of ``strategy``, from the stored arrays or the JSON text."""
    if f"{strategy}_times" in results and f"{strategy}_rms" in results:
        return list(zip(results[f"{strategy}_times"], results[f"{strategy}_rms"]))
    pairs = [np.array(json.loads(c)) for c in results[f"{strategy}_rms_curve"]]
    return [(p[:, 0], p[:, 1]) for p in pairs]


def _curves(results: pd.DataFrame, strategy: str, steps: int):
    """RMS error held between model updates, on the step grid 0..steps, per run."""
    grid = np.arange(steps + 1)
    curves = []
    for times, rms in _run_curves(results, strategy):
        idx = np.searchsorted(np.asarray(times), grid, side="right") - 1
        curves.append(np.asarray(rms)[idx])
    return grid, np.array(curves)


def plot_rms(results: pd.DataFrame, figures_dir) -> list:
    """Figs 5.8, 5.10: mean RMS error over time with its 95% t interval, per prior."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for prior in [p for p in PRIORS if p in set(results["prior"])]:
        df = results[results["prior"] == prior]
        steps = int(df["steps"].max()) if "steps" in df else 120
        fig, ax = plt.subplots(figsize=(6, 4))
        for strategy, marker in zip(STRATEGIES, "xo^s"):
            if f"{strategy}_rms_curve" not in df and f"{strategy}_rms" not in df:
                continue
            grid, c = _curves(df, strategy, steps)
            stats = [claims.t_interval(c[:, j]) for j in range(c.shape[1])]
            half = np.array([(hi - lo) / 2 if np.isfinite(lo) else 0.0 for _, (lo, hi) in stats])
            ax.errorbar(grid, c.mean(axis=0), yerr=half, marker=marker, markevery=max(1, steps // 8),
                        errorevery=max(1, steps // 8), capsize=2, label=strategy)
        ax.set_xlabel("time step k")
        ax.set_ylabel("velocity RMS error (5.4) [m/s]")
        ax.set_title(f"RMS error given {prior}: mean and 95% t interval over {len(df)} missions", fontsize=9)
        ax.legend()
        path = plots.save_figure(fig, figures_dir, f"camera_intruder_rms_{prior}.png")
        paths.append(path)
    return paths


def plot_first_field(results: pd.DataFrame, figures_dir) -> list:
    """Figs 5.9, 5.11: fraction of the first field's trajectories observed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = long_table(results).groupby(["prior", "strategy"])["first_field_observed"].mean().unstack()
    fig, ax = plt.subplots(figsize=(6, 4))
    table.reindex(columns=[s for s in STRATEGIES if s in table.columns]).plot.bar(ax=ax)
    ax.set_ylabel("fraction of f1 trajectories observed")
    path = plots.save_figure(fig, figures_dir, "camera_intruder_first_field.png")
    return [path]


STUDY = Study(
    name="camera-intruder",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"prior": list(PRIORS), "steps": [120]},
    quick_grid={
        "prior": list(PRIORS), "steps": [40], "particles": [20],
        "test_trajectories": [8], "update_every": [2],
        "gibbs_burn_in": [4], "gibbs_samples": [2], "gibbs_thinning": [1],
    },
    run=run,
    replicates=20,
    quick_replicates=1,
    claims=(claims.Claim("ekl-lowest-final-rms", "DP-GP EKL reaches a lower final RMS error (5.4) than every other "
                         "strategy, under every prior", "Figs 5.8, 5.10",
                         "max over the other strategies of the mean paired difference of final RMS, EKL minus other",
                         "bootstrap", _ekl_margin, below=0.0, unit="m/s", min_n=4, by=("prior",), family_size=3),),
    plots=(plot_rms, plot_first_field),
)
