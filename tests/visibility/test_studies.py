"""visibility-example and visibility-sweep at their quick size, run directly (pure run(point, seed))."""
import itertools

import pandas as pd

from sensorplan.studies.catalog import visibility_example, visibility_sweep


def run_grid(study, seeds):
    rows = []
    keys = list(study.quick_grid)
    for values in itertools.product(*(study.quick_grid[k] for k in keys)):
        point = dict(zip(keys, values))
        for seed in seeds:
            rows.append({**point, "seed": seed, **study.run(point, seed)})
    return pd.DataFrame(rows)


def test_sweep_quick_grid_claims_and_figure(tmp_path):
    study = visibility_sweep.STUDY
    assert study.replicates >= 10 and len(study.grid["alpha"]) >= 3 and len(study.grid["gamma"]) >= 3
    results = run_grid(study, seeds=range(study.quick_replicates))
    assert results[["beta_opt", "beta_pot", "beta_mpc"]].apply(lambda c: c.between(0, 100)).all().all()
    # same seed -> same numbers
    again = study.run(dict(results.iloc[0][list(study.quick_grid)]), int(results.iloc[0]["seed"]))
    assert again["beta_opt"] == results.iloc[0]["beta_opt"] and again["beta_mpc"] == results.iloc[0]["beta_mpc"]
    for claim in study.claims:
        family, cell = claim.evaluate(results)
        assert cell.ci95[0] <= cell.value <= cell.ci95[1] and cell.verdict == "inconclusive"  # n below minimum
        assert cell.details["cell"]["gamma"] == 2.5 and family.verdict == "inconclusive"
    paths = study.plots[0](results, tmp_path)
    assert all(p.exists() and p.stat().st_size > 1000 for p in paths)


def test_claim_verdict_follows_the_paired_ci():
    base = {"alpha": 0.5, "gamma": 2.5, "beta_mpc": 50.0}
    better = pd.DataFrame([{**base, "beta_opt": 60 + d, "beta_pot": 40 + d % 2} for d in range(6)])
    worse = pd.DataFrame([{**base, "beta_opt": 40 + d, "beta_pot": 45 + d % 2} for d in range(6)])
    claim = visibility_sweep.STUDY.claims[0]
    assert claim.evaluate(better)[1].verdict == "reproduced"
    assert claim.evaluate(worse)[1].verdict == "refuted"
    assert claim.evaluate(better)[0].verdict == "inconclusive"  # one of the 16 cells of Fig. 5.13


def test_example_quick_run_and_figures(tmp_path):
    study = visibility_example.STUDY
    results = run_grid(study, seeds=[0])
    row = results.iloc[0]
    assert 0 <= row["beta_opt"] <= 100 and row["robot_rmse_opt"] >= 0
    verdicts = study.claims[0].evaluate(results)
    assert verdicts[0].value == row["beta_opt"] - row["beta_pot"]
    paths = study.plots[0](results, tmp_path)
    assert {p.name for p in paths} == {"visibility_example.png", "visibility_ekf_errors.png"}
