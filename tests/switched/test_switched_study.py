"""The switched-lq study: run(point, seed) is pure and its claims evaluate on its rows."""
import numpy as np
import pandas as pd

from sensorplan.studies.catalog.switched_lq import STUDY


def test_run_is_deterministic_and_consistent():
    point = {"horizon": 5, "n_states": 2}
    a, b = STUDY.run(point, 4), STUDY.run(point, 4)
    assert {k: v for k, v in a.items() if not k.endswith("time_s")} == \
           {k: v for k, v in b.items() if not k.endswith("time_s")}
    assert a["relaxed_lower_bound"] <= a["exact_cost"] * (1 + 1e-9)
    assert a["sdre_gap"] >= -1e-12 and a["minlp_gap"] >= -1e-9
    assert a["exact_lower_bound"] == a["exact_upper_bound"]


def test_claims_and_plots(tmp_path):
    rows = [dict(STUDY.run({"horizon": h, "n_states": 2}, s), horizon=h) for h in (5, 12) for s in range(2)]
    results = pd.DataFrame(rows)
    for claim in STUDY.claims:
        (result,) = claim.evaluate(results)
        assert result.verdict == "inconclusive" and np.isfinite(result.value)  # 4 instances: below the minimum n
    paths = STUDY.plots[0](results, tmp_path)
    assert all(p.exists() and p.stat().st_size > 1000 for p in paths)
