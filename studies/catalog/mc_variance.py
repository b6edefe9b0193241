"""Study ``mc-variance``: Theorem 1 of Sec. 4.5 -- the Monte Carlo DP-GP expected
KL (4.60)-(4.61) has variance proportional to 1/S.

Fixed scenario (independent of the seed): two GP velocity fields learned from
one trajectory each of f1 and f3 (``models/velocity_fields.py``), a 5 x 5 grid
of points of interest, one target whose posterior cloud at k is 4000
particles around (8, 9) with association probabilities (0.6, 0.4), and a
5 x 5 m FOV at zoom level 1.  Per grid point (S particles per field) the run
draws the transient particles (4.47)-(4.51) ``repeats`` times, evaluates the
estimator (4.61) and returns its sample variance; the claim fits
``log var = a + b log S`` over every row and tests ``b = -1 +- 0.1``.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pandas as pd

from sensorplan.models.expected_kl import precompute
from sensorplan.models.gp import fit_gp
from sensorplan.models.velocity_fields import ZOOM_LEVELS, simulate_trajectory
from sensorplan.solvers.camera.particle_filter import ParticleSet, mc_expected_kl, sample_transient, transition
from sensorplan.studies.blas import single_threaded_blas
from sensorplan.studies import claims
from sensorplan.studies.study import Study
from sensorplan.studies import plots

FOV = (6.0, 7.0, ZOOM_LEVELS[0].lx, ZOOM_LEVELS[0].ly)
DT = 1.0


@lru_cache(maxsize=1)
def scenario():
    """GPs, their h_i precomputations and the posterior particle cloud (deterministic)."""
    rng = np.random.default_rng(20140101)
    zoom = ZOOM_LEVELS[0]
    gps = []
    for field, start in ((0, (0.0, 6.0)), (2, (15.0, 10.0))):
        traj = simulate_trajectory(field, rng, DT, start=start)
        z = traj.velocities + zoom.sigma_v * rng.standard_normal(traj.velocities.shape)
        gps.append(fit_gp(traj.positions, z, zoom.sigma_v**2, length_scale=4.0))
    interest = np.array([[x, y] for x in range(2, 20, 4) for y in range(2, 20, 4)], float)
    pres = [precompute(gp, interest) for gp in gps]
    cloud = np.array([8.0, 9.0]) + 1.5 * rng.standard_normal((2, 4000, 2))
    w = np.array([0.6, 0.4])
    posterior = ParticleSet(cloud, np.repeat(w[:, None] / 4000, 4000, axis=1))
    return pres, posterior, transition(posterior, gps, DT)


def run(point, seed):
    """Sample variance of (4.61) over ``repeats`` independent transient particle sets of size S."""
    single_threaded_blas()
    s, repeats = int(point["particles"]), int(point["repeats"])
    pres, posterior, (eta, sd) = scenario()
    rng = np.random.default_rng(seed)
    noise = ZOOM_LEVELS[0].sigma_v**2
    estimates = np.array([
        mc_expected_kl([sample_transient(posterior, eta, sd, rng, particles=s)], pres, FOV, noise)
        for _ in range(repeats)
    ])
    return {"variance": float(np.var(estimates, ddof=1)), "mean": float(np.mean(estimates))}


def _slope(df: pd.DataFrame) -> float:
    g = df.groupby("particles")["variance"].mean()
    return float(np.polyfit(np.log(g.index.to_numpy(float)), np.log(g.to_numpy()), 1)[0])


def _loglog_slope(ok, failed) -> claims.Estimate:
    """OLS slope of log(sample variance) on log S over every row (Student-t interval)."""
    if ok.empty:
        return claims.slope_estimate([], [])
    est = claims.slope_estimate(np.log(ok["particles"].to_numpy(float)), np.log(ok["variance"].to_numpy(float)))
    return claims.Estimate(est.value, est.n, est.interval,
                           {"S": sorted(int(v) for v in ok["particles"].unique()), "rows": int(len(ok))})


def plot_variance(results: pd.DataFrame, figures_dir) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = results.groupby("particles")["variance"]
    s = g.mean().index.to_numpy(float)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.loglog(s, g.mean().to_numpy(), "o-", label="sample variance of (4.61)")
    ax.loglog(s, g.mean().to_numpy()[0] * s[0] / s, "k--", label="1/S")
    ax.set_xlabel("particles per field S")
    ax.set_ylabel("variance")
    ax.set_title(f"Theorem 1: slope {_slope(results):.3f}")
    ax.legend()
    path = plots.save_figure(fig, figures_dir, "mc_variance.png")
    return [path]


STUDY = Study(
    name="mc-variance",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"particles": [10, 20, 50, 100, 200, 500, 1000], "repeats": [400]},
    quick_grid={"particles": [10, 40, 160], "repeats": [100]},
    run=run,
    replicates=5,
    quick_replicates=4,
    claims=(claims.Claim("mc-variance-one-over-s", "the Monte Carlo EKL estimator's variance is proportional to 1/S: "
                         "the log-log slope of its variance against S lies within -1 +- 0.1", "Theorem 1, Sec. 4.5.2",
                         "OLS slope of log variance on log S", "ols-slope", _loglog_slope, above=-1.1, below=-0.9,
                         unit="slope", min_n=10),),
    plots=(plot_variance,),
)
