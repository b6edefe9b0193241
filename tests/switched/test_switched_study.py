"""The switched-lq study: run(point, seed) is pure and its claims evaluate on its rows."""
import numpy as np
import pandas as pd
import pytest

from sensorplan.models.switched import chapter6_example
from sensorplan.solvers.switched.exact import solve_exact
from sensorplan.studies import engine
from sensorplan.studies.catalog.switched_lq import STUDY
from sensorplan.studies.store import load_arrays


def test_run_is_deterministic_and_consistent():
    point = {"horizon": 5, "n_states": 2}
    a, b = STUDY.run(point, 4), STUDY.run(point, 4)
    assert {k: v for k, v in a.items() if not k.endswith("time_s")} == \
           {k: v for k, v in b.items() if not k.endswith("time_s")}
    assert a["relaxed_lower_bound"] <= a["exact_cost"] * (1 + 1e-9)
    assert a["sdre_gap"] >= -1e-12 and a["minlp_gap"] >= -1e-9
    assert a["exact_lower_bound"] == a["exact_upper_bound"]


def test_random_3d_rows_are_certified():
    row = STUDY.run({"horizon": 6, "n_states": 2, "problem": "random-3d"}, 1)
    assert row["exact_certificate"] <= 6e-10 and row["exact_lower_bound"] <= row["exact_upper_bound"]
    assert row["sdre_gap"] >= -1e-9 and row["minlp_status"] == "skipped"


def test_claims_and_plots(tmp_path):
    rows = [dict(STUDY.run({"horizon": h, "n_states": 2}, s), horizon=h, problem="random")
            for h in (5, 12) for s in range(2)]
    rows += [dict(STUDY.run({"horizon": 5, "n_states": 2, "problem": "random-3d"}, s), horizon=5,
                  problem="random-3d") for s in range(2)]
    results = pd.DataFrame(rows)
    for claim in STUDY.claims:
        (result,) = claim.evaluate(results)
        assert result.verdict == "inconclusive" and np.isfinite(result.value)  # 4 instances: below the minimum n
    paths = STUDY.plots[0](results, tmp_path)
    assert all(p.exists() and p.stat().st_size > 1000 for p in paths)


def test_chapter6_rows_are_stored_and_drawn_from_the_store(tmp_path):
    """The Section 6.3 example is a row like any other: its states come from the store, not a re-solve."""
    plan = engine.make_plan(STUDY, quick=True, set_items=["horizon=12", "problem=random,chapter6"], replicates=1)
    frame = engine.run_plan(plan, tmp_path, quiet=True).frame
    example = frame[frame["problem"] == "chapter6"].iloc[0]
    assert example["sdre_gap"] == pytest.approx(0.0, abs=1e-9)  # SDRE is exact on the example (Fig. 6.2)
    arrays = load_arrays(tmp_path, example["param_hash"])
    exact = solve_exact(chapter6_example(N=12))
    np.testing.assert_array_equal(arrays["exact_x"], exact.x)
    np.testing.assert_array_equal(arrays["exact_modes"], exact.modes)
    assert example["exact_cost"] == exact.cost
    assert [c.evaluate(frame)[0].n for c in STUDY.claims][0] == 1  # random rows only
    paths = STUDY.plots[0](frame, tmp_path / "figures")
    assert [p.name for p in paths] == ["switched_lq_states.png", "switched_lq_gaps.png"]
