"""Strategies, missions and the camera studies (quick sizes)."""
import numpy as np
import pandas as pd
import pytest

from sensorplan.models.errors import InputError
from sensorplan.models.velocity_fields import ZOOM_LEVELS, WORKSPACE
from sensorplan.solvers.camera.mission import MissionSettings, run_mission
from sensorplan.solvers.camera.strategies import FovChoice, plan_heuristic, plan_mi, plan_random
from sensorplan.solvers.camera.dpgp import GibbsSettings
from sensorplan.solvers.camera.particle_filter import ParticleSet, in_rectangle
from sensorplan.studies.catalog import camera_ekl_map, camera_intruder

FALLBACK = FovChoice((0.0, 0.0, 5.0, 5.0), 0)


def _cloud(centre, sd, rng, s=200):
    return ParticleSet(np.asarray(centre) + sd * rng.standard_normal((1, s, 2)), np.full((1, s), 1 / s))


def test_mi_prefers_the_uncertain_target_and_heuristic_the_unseen_one():
    rng = np.random.default_rng(0)
    sets = [_cloud([3.0, 3.0], 0.3, rng), _cloud([15.0, 15.0], 2.0, rng)]
    mi = plan_mi(sets, ZOOM_LEVELS, FALLBACK)
    centre = np.array(mi.rect[:2]) + np.array(mi.rect[2:]) / 2
    assert np.linalg.norm(centre - [15, 15]) < 3
    h = plan_heuristic(sets, [False, True], FovChoice((12.0, 12.0, 5.0, 5.0), 0), ZOOM_LEVELS)
    assert in_rectangle(np.array([3.0, 3.0]), h.rect)
    r = plan_random(rng, ZOOM_LEVELS)
    cx, cy = r.rect[0] + r.rect[2] / 2, r.rect[1] + r.rect[3] / 2
    assert WORKSPACE[0] <= cx <= WORKSPACE[1] and WORKSPACE[2] <= cy <= WORKSPACE[3]


SMALL = MissionSettings(steps=40, particles=20, test_trajectories=6, update_every=2,
                        gibbs=GibbsSettings(burn_in=3, samples=2, thinning=1))


def test_mission_is_seeded_and_learns():
    a = run_mission("dpgp-ekl", "LIP", 11, SMALL)
    b = run_mission("dpgp-ekl", "LIP", 11, SMALL)
    np.testing.assert_array_equal(a["rms"], b["rms"])
    assert a["updates"] >= 1 and a["measurements"] > 0 and len(a["rms"]) == a["updates"] + 1
    with pytest.raises(InputError, match="strategy"):
        run_mission("nope", "MIP", 0, SMALL)
    with pytest.raises(InputError, match="prior"):
        run_mission("random", "XIP", 0, SMALL)


def test_intruder_quick_rows_and_claims():
    point = {k: v[0] for k, v in camera_intruder.STUDY.quick_grid.items()} | {"prior": "LIP", "steps": 30}
    rows = []
    for seed in (0, 1):
        out = camera_intruder.run(point, seed)
        arrays = out.pop("arrays")
        assert set(arrays) == {f"{s}_{k}" for s in camera_intruder.STRATEGIES for k in ("times", "rms")}
        rows.append({**point, **out})
    df = pd.DataFrame(rows)
    # Same world for every strategy: identical held-out error before any update.
    for s in camera_intruder.STRATEGIES:
        np.testing.assert_allclose(df[f"{s}_initial_rms"], df["dpgp-ekl_initial_rms"])
    family, claim = camera_intruder.STUDY.claims[0].evaluate(df)
    means = {s: df[f"{s}_final_rms"].mean() for s in camera_intruder.STRATEGIES}
    closest = max((s for s in means if s != "dpgp-ekl"), key=lambda s: means["dpgp-ekl"] - means[s])
    assert abs(claim.value - (means["dpgp-ekl"] - means[closest])) < 1e-12  # EKL minus its closest rival
    assert claim.details["closest_other"] == closest and claim.n == 2
    assert claim.verdict == "inconclusive" and family.verdict == "inconclusive"  # 2 missions < min n
    long = camera_intruder.long_table(df)
    assert len(long) == 2 * len(camera_intruder.STRATEGIES)


def test_ekl_map_quick(tmp_path):
    point = {k: v[0] for k, v in camera_ekl_map.STUDY.quick_grid.items()}
    out = camera_ekl_map.run(point, 0)
    grid = out.pop("arrays")["ekl_map"]
    assert grid.shape == (21, 21) and np.all(grid >= 0)
    df = pd.DataFrame([{**point, **out}, {**point, **camera_ekl_map.run(point, 1)}]).drop(columns="arrays")
    (result,) = camera_ekl_map.STUDY.claims[0].evaluate(df)
    assert result.value == pytest.approx((df["ekl_on_other_fields"] - df["ekl_on_first_field"]).mean())
    assert result.verdict == "inconclusive"  # 2 runs < min n
    assert camera_ekl_map.plot_fields(df, tmp_path)[0].exists()


def test_intruder_plots_from_flat_table(tmp_path):
    point = {k: v[0] for k, v in camera_intruder.STUDY.quick_grid.items()} | {"prior": "MIP", "steps": 10}
    out = camera_intruder.run(point, 2)
    out.pop("arrays")
    df = pd.DataFrame([{**point, **out}])
    paths = [p for plot in camera_intruder.STUDY.plots for p in plot(df, tmp_path)]
    assert len(paths) == 2 and all(p.exists() for p in paths)
