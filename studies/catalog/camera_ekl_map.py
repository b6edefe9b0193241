"""Study ``camera-ekl-map``: Fig. 5.7 of Sec. 5.2.

The DP-GP model learned from the MIP training trajectories (15 of f1, 3-4 of
each other field); the DP-GP expected KL of a measurement at every position of
a grid over the workspace, ``sum_i pi_i h_i(x)`` ((3.24), (4.54), zoom level 1,
``pi`` the CRP field probabilities including a new field).  The claim (ours,
read off Fig. 5.7 and the text): the expected KL is lower along the
well-known first field's training trajectories than along the other fields'.
"""
from __future__ import annotations


import numpy as np
import pandas as pd

from sensorplan.models.expected_kl import expected_kl, precompute
from sensorplan.models.velocity_fields import WORKSPACE, ZOOM_LEVELS
from sensorplan.solvers.camera.mission import INTEREST_POINTS, prior_tracks
from sensorplan.solvers.camera.dpgp import GibbsSettings, fit_dpgp
from sensorplan.studies.blas import single_threaded_blas
from sensorplan.studies import claims
from sensorplan.studies.study import Study
from sensorplan.studies import plots


def ekl_map(prior: str, seed: int, resolution: int, gibbs: GibbsSettings):
    """Grid axes, the EKL map (resolution x resolution) and the training tracks with their true fields."""
    world, learn = (np.random.default_rng(q) for q in np.random.SeedSequence(seed).spawn(2))
    tracks, fields = prior_tracks(prior, world, return_fields=True)
    model = fit_dpgp(tracks, learn, gibbs)
    pi = model.field_prior()
    pres = [precompute(gp, INTEREST_POINTS) for gp in model.fields_with_base()]
    x0, x1, y0, y1 = WORKSPACE
    gx, gy = np.linspace(x0, x1, resolution), np.linspace(y0, y1, resolution)
    xx, yy = np.meshgrid(gx, gy, indexing="ij")
    pts = np.column_stack([xx.ravel(), yy.ravel()])
    noise = ZOOM_LEVELS[0].sigma_v**2

    def ekl(p):
        return sum(w * expected_kl(pre, p, noise) for w, pre in zip(pi, pres))

    return gx, gy, ekl(pts).reshape(resolution, resolution), tracks, fields, ekl


def run(point, seed):
    single_threaded_blas()
    gibbs = GibbsSettings(burn_in=int(point["gibbs_burn_in"]), samples=int(point["gibbs_samples"]),
                          thinning=int(point["gibbs_thinning"]))
    gx, gy, grid, tracks, fields, ekl = ekl_map(str(point["prior"]), seed, int(point["resolution"]), gibbs)
    on_first = np.concatenate([t.positions for t, f in zip(tracks, fields) if f == 0])
    on_other = np.concatenate([t.positions for t, f in zip(tracks, fields) if f != 0])
    return {
        "ekl_on_first_field": float(np.mean(ekl(on_first))),
        "ekl_on_other_fields": float(np.mean(ekl(on_other))),
        "ekl_max": float(grid.max()),
        "ekl_min": float(grid.min()),
        "arrays": {"ekl_map": grid},
    }


def plot_map(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.7: the stored EKL map of the first row, with that row's training trajectories."""
    from pathlib import Path

    from sensorplan.studies.store import load_arrays

    plt = plots.pyplot()
    row = results.iloc[0]
    grid = load_arrays(Path(figures_dir).parent, row["param_hash"])["ekl_map"]
    x0, x1, y0, y1 = WORKSPACE
    gx, gy = np.linspace(x0, x1, grid.shape[0]), np.linspace(y0, y1, grid.shape[1])
    world = np.random.default_rng(np.random.SeedSequence(int(row["seed"])).spawn(2)[0])
    tracks, fields = prior_tracks(str(row["prior"]), world, return_fields=True)  # the row's own training set
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    im = ax.pcolormesh(gx, gy, grid.T, shading="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label="DP-GP expected KL [nats]")
    labelled = set()
    for t, f in zip(tracks, fields):
        name = "f1 training trajectories" if f == 0 else "other fields' trajectories"
        ax.plot(t.positions[:, 0], t.positions[:, 1], "r-" if f == 0 else "w-", lw=0.8,
                label=None if name in labelled else name)
        labelled.add(name)
    ax.plot(INTEREST_POINTS[:, 0], INTEREST_POINTS[:, 1], "y.", ms=8, label="points of interest")
    ax.legend(fontsize=7, loc="upper right", framealpha=0.6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"EKL map at zoom level 1 ({row['prior']} prior, replicate {int(row['replicate'])})", fontsize=9)
    path = plots.save_figure(fig, figures_dir, "camera_ekl_map.png")
    return [path]


def plot_fields(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 5.5: the four velocity fields on a regular grid with example trajectories."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sensorplan.models.velocity_fields import N_FIELDS, simulate_trajectory, velocity

    rng = np.random.default_rng(0)
    g = np.linspace(1.0, 19.0, 10)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    fig, axes = plt.subplots(1, N_FIELDS, figsize=(4 * N_FIELDS, 4))
    for i, ax in enumerate(axes):
        v = velocity(i, np.stack([xx, yy], axis=-1))
        ax.quiver(xx, yy, v[..., 0], v[..., 1], color="0.5")
        for _ in range(3):
            t = simulate_trajectory(i, rng)
            ax.plot(t.positions[:, 0], t.positions[:, 1], "b-")
            ax.plot(*t.positions[0], "r.", ms=10)
        ax.set_title(f"f{i + 1}")
        ax.set_aspect("equal")
        ax.set_xlim(0, 20)
        ax.set_ylim(0, 20)
    path = plots.save_figure(fig, figures_dir, "camera_velocity_fields.png")
    return [path]


STUDY = Study(
    name="camera-ekl-map",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"prior": ["MIP"], "resolution": [81], "gibbs_burn_in": [200], "gibbs_samples": [40], "gibbs_thinning": [5]},
    quick_grid={"prior": ["MIP"], "resolution": [21], "gibbs_burn_in": [5], "gibbs_samples": [2], "gibbs_thinning": [1]},
    run=run,
    replicates=10,
    quick_replicates=2,
    claims=(claims.exceeds("ekl_on_other_fields", "ekl_on_first_field", "the DP-GP expected KL is lower along the "
                           "first (well-known) field's training trajectories than along the other fields'",
                           "Fig. 5.7", id="ekl-lowest-on-known-field", interval="bootstrap", unit="nats",
                           min_n=5),),
    plots=(plot_map, plot_fields),
)
