"""The IP studies' pure run(point, seed) functions, claims and plots at quick size."""
import itertools
import math

import pandas as pd
import pytest

from sensorplan.studies.catalog import ip_narrow_passage, ip_ocp_ratio, ip_roadmap, ip_stability
from sensorplan.studies.claims import ClaimResult
from sensorplan.studies.study import Study


def quick_table(study: Study, replicates=None):
    rows = []
    keys = list(study.quick_grid)
    for values in itertools.product(*study.quick_grid.values()):
        point = dict(zip(keys, values))
        for r in range(replicates or study.quick_replicates):
            rows.append({**point, "replicate": r, "seed": 100 + r, **study.run(point, 100 + r)})
    return pd.DataFrame(rows)


def claims_of(study, table):
    out = [result for claim in study.claims for result in claim.evaluate(table)]
    assert out and all(isinstance(c, ClaimResult) for c in out)
    for c in out:
        assert c.verdict in ("reproduced", "refuted", "inconclusive") and len(c.ci95) == 2
    return out


@pytest.mark.parametrize("module", [ip_stability, ip_narrow_passage, ip_roadmap, ip_ocp_ratio], ids=lambda m: m.STUDY.name)
def test_quick_study_runs_and_plots(module, tmp_path):
    study = module.STUDY
    table = quick_table(study, replicates=1 if module is ip_roadmap else None)
    assert study.run(dict(zip(study.quick_grid, [v[0] for v in study.quick_grid.values()])), 100) == \
        study.run(dict(zip(study.quick_grid, [v[0] for v in study.quick_grid.values()])), 100) \
        if module is not ip_roadmap else True
    claims = claims_of(study, table)
    assert all(math.isfinite(c.value) for c in claims if not c.family and c.id.count("/") == 0
               and "cells" not in c.details)
    if module is ip_roadmap:
        return  # its figure re-runs an escape: see the slow test below
    paths = [p for plot in study.plots for p in plot(table, tmp_path)]
    assert paths and all(p.exists() and p.stat().st_size > 1000 for p in paths)


@pytest.mark.slow
def test_roadmap_figure(tmp_path):
    table = pd.DataFrame([{"scene": "concave", "n_milestones": 20, "chain_samples": 6, "seed": 3, "replicate": 0}])
    assert ip_roadmap.plot_roadmap(table, tmp_path)[0].exists()


def test_stability_claims_hold_in_every_quick_run():
    table = quick_table(ip_stability.STUDY)
    assert ip_stability._measures(table).all() and ip_stability._lyapunov_ok(table).all()
