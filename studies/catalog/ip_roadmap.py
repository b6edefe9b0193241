"""Study ``ip-roadmap``: escaping local minima with the information roadmap (Fig. 5.3) and the
Markov-chain bound (4.37)-(4.41).

Scene ``concave`` (Fig. 5.3): a U-shaped obstacle open to the left, T1 above it (V1 = 0.2),
T2 below (V2 = 0.1); the robot starts inside and is trapped. Each replicate builds the roadmap
(4.28)-(4.29) (``n_milestones`` milestones from exp(-U) on a 24 m square around the trap),
follows the escape path, resumes the IP controller and records the target measured. Both
scenes (``two-traps``: a shallow and a deep trap before one target) also run the sampling
chain of (4.37): draw one milestone from exp(-U) around the robot's rest state, run the IP
controller from it, repeat from where it settles, and count the draws up to and including the
first that leads to a C-target (the count ``c_i`` of (4.41), which includes the start). Each
replicate runs ``chains`` independent chains. The rows of ``[A B]`` (4.40) are estimated once per scene from ``chain_samples`` milestones around
each local minimum found (fixed seed), giving ``gamma``, ``1/(1 - gamma)`` and the exact ``c``.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pandas as pd
from scipy import stats

from sensorplan.solvers.potential.escape_chain import (

    ChainEstimate, LocalMinima, draws_until_target, estimate_chain, milestone_pdf)
from sensorplan.solvers.potential.controller import closed_loop_for, simulate
from sensorplan.solvers.potential.scenarios import concave_obstacle, two_traps
from sensorplan.solvers.potential.roadmap import escape_until_measured, is_trapped
from sensorplan.studies import claims
from sensorplan.studies.claims import LEVEL, t_interval
from sensorplan.studies.study import Study
from sensorplan.studies import plots

HALF_WIDTH = 12.0
SCENES = {"concave": concave_obstacle, "two-traps": two_traps}
CHAIN_SEED = 20140
RESAMPLES = 4000


@lru_cache(maxsize=2)
def trapped_state(scene: str = "concave"):
    """The workspace, closed loop and the trapped IP run of ``scene`` (deterministic)."""
    ws, start = SCENES[scene]()
    loop = closed_loop_for(ws)
    tr = simulate(loop, ws, start, t_final=20.0)
    return ws, loop, tr


@lru_cache(maxsize=4)
def chain_estimate(scene: str, chain_samples: int) -> ChainEstimate:
    """Rows of (4.40) around every local minimum of ``scene`` (seeded, the same for all replicates)."""
    ws, loop, tr = trapped_state(scene)
    rng = np.random.default_rng(np.random.SeedSequence([CHAIN_SEED, chain_samples, len(scene)]))
    return estimate_chain(loop, ws, tr.chi[-1], rng, chain_samples, HALF_WIDTH)


def run(point, seed):
    scene = str(point["scene"])
    ws, loop, tr = trapped_state(scene)
    roadmap_rng, chain_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    row = {"trapped": is_trapped(tr) and not tr.measured}
    if scene == "concave":  # Fig. 5.3: the roadmap escape itself
        target, iterations, results = escape_until_measured(loop, ws, tr.chi[-1], roadmap_rng,
                                                               n_milestones=int(point["n_milestones"]),
                                                               half_width=HALF_WIDTH)
        last = results[-1]
        row.update({
            "target": int(target), "reached_T1": target == 0, "reached_T2": target == 1,
            "roadmap_iterations": iterations, "roadmap_nodes": last.roadmap.graph.number_of_nodes(),
            "discarded_milestones": last.roadmap.discarded,
            "escape_path_length": float(np.sum(np.linalg.norm(np.diff(last.path_states[:, :2], axis=0), axis=1))),
        })
    est = chain_estimate(scene, int(point["chain_samples"]))
    minima = LocalMinima(list(est.minima))
    escapes = [draws_until_target(loop, ws, tr.chi[-1], chain_rng, HALF_WIDTH, minima=minima)
               for _ in range(int(point["chains"]))]
    chain = est.chain()
    row.update({
        "draws": float(np.mean([e.draws for e in escapes])), "draws_max": max(e.draws for e in escapes),
        "censored_chains": sum(e.target < 0 for e in escapes),
        "visits_other_minima": float(np.mean([sum(v != 0 for v in e.visited) for e in escapes])),
        "n_minima": len(est.minima), "gamma": chain["gamma"], "bound": float(chain["bound"]),
        "c_start": float(chain["c"][0]), "chain": est.to_json(),
    })
    return row


def bound_interval(est: ChainEstimate) -> dict:
    """``gamma`` and ``1/(1 - gamma)`` with 95% intervals: Wilson intervals of the row sums of
    ``B`` at the Bonferroni level ``1 - 0.05/n`` (a simultaneous 95% box), mapped through the
    monotone ``max`` and ``1/(1 - .)``."""
    n = len(est.counts)
    in_h = est.counts[:, est.n_targets:].sum(axis=1)
    cis = [stats.binomtest(int(k), int(N)).proportion_ci(1 - (1 - LEVEL) / n, method="wilson")
           for k, N in zip(in_h, est.samples)]
    g_lo, g_hi = max(c.low for c in cis), max(c.high for c in cis)
    chain = est.chain()
    inv = (lambda g: 1.0 / (1.0 - g) if g < 1 else np.inf)
    return {"gamma": chain["gamma"], "gamma_ci95": (g_lo, g_hi), "bound": float(chain["bound"]),
            "bound_ci95": (inv(g_lo), inv(g_hi)), "c": [float(v) for v in chain["c"]],
            "row_sums": [float(v) for v in est.B.sum(axis=1)], "samples_per_row": [int(v) for v in est.samples],
            "unsettled": [int(v) for v in est.unsettled], "minima": np.round(est.minima[:, :2], 2).tolist(),
            "B": np.round(est.B, 4).tolist()}


def chain_draws(draws, est: ChainEstimate, seed: int = 0) -> dict:
    """Bootstrap (``RESAMPLES``) of ``bound - mean(draws)`` and ``mean(draws) - c_0``: the draws
    resampled with replacement, every row of ``[A B]`` from its multinomial (the two are
    independent samples). Point values and the resampled values of both."""
    draws = np.asarray(draws, float)
    rng = np.random.default_rng(seed)
    means = draws[rng.integers(0, draws.size, (RESAMPLES, draws.size))].mean(axis=1)
    chain = est.resample(rng, RESAMPLES)
    c = est.chain()
    # resamples whose row never reached a target give an infinite bound: percentile intervals
    # of these draws use the inverted CDF (claims.draws_estimate)
    return {"slack": float(c["bound"] - draws.mean()), "slack_draws": chain["bound"] - means,
            "vs_c": float(draws.mean() - c["c"][0]), "vs_c_draws": means - chain["c0"]}


def _t1_minus_t2(ok, failed) -> claims.Estimate:
    rows = ok[ok["scene"] == "concave"] if "scene" in ok else ok.iloc[:0]
    diff = rows["reached_T1"].astype(float) - rows["reached_T2"].astype(float) if len(rows) else []
    est = claims.bootstrap_estimate(diff, seed=claims.claim_seed("roadmap-higher-value-target"))
    return claims.Estimate(est.value, est.n, est.interval,
                           {"P_T1": float(rows["reached_T1"].mean()) if len(rows) else None,
                            "P_T2": float(rows["reached_T2"].mean()) if len(rows) else None})


def _slack(ok, failed) -> claims.Estimate:
    (scene, rows, est), = _scenes(ok)
    d = chain_draws(rows["draws"], est)
    mean, ci = t_interval(rows["draws"])
    b = bound_interval(est)
    return claims.Estimate(*_draws(d["slack"], d["slack_draws"], len(rows)),
                           {"mean_draws": mean, "mean_draws_ci95": ci, "bound": b["bound"],
                            "bound_ci95": b["bound_ci95"], "gamma": b["gamma"], "c_0": b["c"][0],
                            "chains_per_trial": int(rows["chains"].iloc[0]),
                            "censored_chains": int(rows["censored_chains"].sum()),
                            "samples_per_row": b["samples_per_row"], "minima": b["minima"]})


def _vs_c(ok, failed) -> claims.Estimate:
    (scene, rows, est), = _scenes(ok)
    d = chain_draws(rows["draws"], est)
    return claims.Estimate(*_draws(d["vs_c"], d["vs_c_draws"], len(rows)),
                           {"c_0": float(est.chain()["c"][0]), "mean_draws": float(rows["draws"].mean())})


def _draws(value, draws, n):
    est = claims.draws_estimate(value, draws, n)
    return est.value, est.n, est.interval


def _scenes(results: pd.DataFrame):
    for scene, rows in results.groupby("scene", sort=False):
        yield scene, rows, ChainEstimate.from_json(rows["chain"].iloc[0])


def plot_roadmap(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.3: potential contours, milestones, roadmap edges and the escape path of the first stored
    trial of the Fig. 5.3 scene, recomputed from its seed (the same escape as the row)."""
    plt = plots.pyplot()
    ws, loop, tr = trapped_state("concave")
    row = results[results["scene"] == "concave"].iloc[0]
    rng = np.random.default_rng(np.random.SeedSequence(int(row["seed"])).spawn(2)[0])
    target, _, res = escape_until_measured(loop, ws, tr.chi[-1], rng, n_milestones=int(row["n_milestones"]),
                                           half_width=HALF_WIDTH)
    last = res[-1]
    grid = milestone_pdf(loop, ws, tr.chi[-1], HALF_WIDTH)
    fig, ax = plt.subplots(figsize=(6, 6))
    sc_ = ax.tricontourf(grid.centres[:, 0], grid.centres[:, 1], np.log1p(grid.potential), levels=20, cmap="viridis")
    fig.colorbar(sc_, ax=ax, label="log(1 + U)")
    for o in ws.obstacles:
        ax.fill(*o.exterior.xy, color="k")
    for t in ws.targets:
        ax.fill(*t.exterior.xy, color="r")
    for k, piece in enumerate(last.roadmap.edges.values()):
        ax.plot(piece.chi[:, 0], piece.chi[:, 1], c="w", lw=0.6, label="roadmap edges" if k == 0 else None)
    ax.plot(last.roadmap.milestones[:, 0], last.roadmap.milestones[:, 1], "wo", ms=4, mfc="none",
            label="milestones")
    for states, style, name in ((last.path_states, "m-", "escape path"), (last.final.chi, "c-", "IP after escape")):
        if len(states) > 1:  # a legend entry only for what is drawn
            ax.plot(states[:, 0], states[:, 1], style, lw=2, label=name)
    ax.plot(*tr.chi[:, :2].T, "y-", label="trapped IP run")
    ax.set_xlim(0, ws.width); ax.set_ylim(0, ws.height); ax.set_aspect("equal")
    ax.legend(loc="lower left", fontsize=7, framealpha=0.7)
    ax.set_xlabel("x (m)"); ax.set_ylabel("y (m)")
    ax.set_title(f"replicate {int(row['replicate'])}: measured {'T1' if target == 0 else 'T2' if target == 1 else 'none'} "
                 "(red: targets, black: obstacle)", fontsize=9)
    path = plots.save_figure(fig, figures_dir, "ip_roadmap.png")
    return [path]


def plot_bound(results: pd.DataFrame, figures_dir) -> list:
    """Per scene: measured mean draws (t CI), exact ``c_0`` of the estimated chain and the bound
    ``1/(1 - gamma)`` (Wilson-Bonferroni CI) of (4.41)."""
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, (scene, rows, est) in enumerate(_scenes(results)):
        mean, (lo, hi) = t_interval(rows["draws"])
        b = bound_interval(est)
        ax.errorbar(k - 0.15, mean, yerr=[[mean - lo], [hi - mean]], fmt="o", c="C0", capsize=4,
                    label="measured mean draws" if k == 0 else None)
        ax.plot(k, b["c"][0], "s", c="C2", label="c_0 of the estimated chain (4.40)" if k == 0 else None)
        blo, bhi = b["bound_ci95"]
        ax.errorbar(k + 0.15, b["bound"], yerr=[[b["bound"] - blo], [bhi - b["bound"]]], fmt="v", c="C3",
                    capsize=4, label="1/(1 - gamma) (4.41)" if k == 0 else None)
    ax.set_xticks(range(results["scene"].nunique()), list(results["scene"].unique()))
    ax.set_ylabel("milestone draws until a C-target")
    ax.legend(loc="upper left")
    return [plots.save_figure(fig, figures_dir, "ip_roadmap_bound.png")]


STUDY = Study(
    name="ip-roadmap",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    version="3",
    grid={"scene": list(SCENES), "n_milestones": [20], "chain_samples": [1000], "chains": [4]},
    quick_grid={"scene": list(SCENES), "n_milestones": [20], "chain_samples": [6], "chains": [1]},
    run=run,
    replicates=100,
    quick_replicates=2,
    claims=(
        claims.Claim("roadmap-higher-value-target", "after escaping, the robot measures the higher-value target T1 "
                     "(V = 0.2) more often than T2 (V = 0.1)", "Fig. 5.3, (4.42)-(4.43)",
                     "P(T1) - P(T2) over the trials of the Fig. 5.3 scene", "bootstrap", _t1_minus_t2, above=0.0,
                     unit="probability", min_n=20),
        claims.Claim("escape-draws-below-bound", "the mean number of milestone draws until a C-target (including "
                     "the successful one, c_i of (4.41)) is below the bound 1/(1 - gamma), in both scenes", "(4.41)",
                     "1/(1 - gamma) - mean draws (chain rows and trials resampled)", "bootstrap", _slack, above=0.0,
                     unit="draws", min_n=20, by=("scene",), family_size=2),
        claims.Claim("escape-draws-match-chain", "the mean number of draws equals c_0 = sum_k C_(0,k), "
                     "C = (I - B)^-1, of the estimated chain (4.40) within 0.1 draws, in both scenes",
                     "(4.40)-(4.41)", "mean draws - c_0 (chain rows and trials resampled)", "bootstrap", _vs_c,
                     above=-0.1, below=0.1, unit="draws", min_n=20, by=("scene",), family_size=2),
    ),
    plots=(plot_roadmap, plot_bound),
    shared_by=("scene", "chain_samples"),  # one chain estimate (4.40) per scene and process
)
