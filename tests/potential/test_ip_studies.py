"""The IP studies' pure run(point, seed) functions, claims and plots at quick size."""
import itertools
import math

import pandas as pd
import pytest

from sensorplan.studies.catalog import ip_narrow_passage, ip_ocp_ratio, ip_roadmap, ip_stability
from sensorplan.studies.study import ClaimResult, Study


def quick_table(study: Study, replicates=None):
    rows = []
    keys = list(study.quick_grid)
    for values in itertools.product(*study.quick_grid.values()):
        point = dict(zip(keys, values))
        for r in range(replicates or study.quick_replicates):
            rows.append({**point, "replicate": r, **study.run(point, 100 + r)})
    return pd.DataFrame(rows)


def claims_of(study, table):
    out = []
    for claim in study.claims:
        res = claim.evaluate(table)
        out += res if isinstance(res, list) else [res]
    assert out and all(isinstance(c, ClaimResult) for c in out)
    for c in out:
        assert isinstance(c.reproduced, bool) and len(c.ci95) == 2
    return out


@pytest.mark.parametrize("module", [ip_stability, ip_narrow_passage, ip_roadmap, ip_ocp_ratio], ids=lambda m: m.STUDY.name)
def test_quick_study_runs_and_plots(module, tmp_path):
    study = module.STUDY
    table = quick_table(study, replicates=1 if module is ip_roadmap else None)
    assert study.run(dict(zip(study.quick_grid, [v[0] for v in study.quick_grid.values()])), 100) == \
        study.run(dict(zip(study.quick_grid, [v[0] for v in study.quick_grid.values()])), 100) \
        if module is not ip_roadmap else True
    claims = claims_of(study, table)
    assert all(math.isfinite(c.value) for c in claims)
    if module is ip_roadmap:
        return  # its figure re-runs an escape: see the slow test below
    paths = [p for plot in study.plots for p in plot(table, tmp_path)]
    assert paths and all(p.exists() and p.stat().st_size > 1000 for p in paths)


@pytest.mark.slow
def test_roadmap_figure(tmp_path):
    table = pd.DataFrame([{"n_milestones": 20, "chain_samples": 6}])
    assert ip_roadmap.plot_roadmap(table, tmp_path)[0].exists()


def test_stability_claims_hold_at_quick_size():
    table = quick_table(ip_stability.STUDY)
    success, lyapunov = (ip_stability._success(table), ip_stability._lyapunov(table))
    assert all(c.reproduced for c in success + lyapunov)
