"""The stored run in docs/results: the README table and docs/results.md are generated from it, and a quick
run at a seed other than the stored ones never contradicts it."""
from pathlib import Path

import pytest

from sensorplan.studies import engine, report, results

ROOT = Path(__file__).resolve().parents[2]
STORE = ROOT / "docs" / "results"
# cheap at their quick size and able to decide claims there (the others are inconclusive at quick size)
DECISIVE_QUICK = ("ip-ocp-ratio", "ip-stability", "mc-variance", "switched-lq")


def test_every_study_is_stored():
    stored = results.load(STORE)["summaries"]
    assert set(stored) == set(engine.catalog())
    for name, summary in stored.items():
        assert summary["claims"] and len(summary["seeds"]) == 2, name
        for claim in summary["claims"]:
            assert claim["reproduced"] == (claim["verdict"] == "reproduced")
            assert claim["seed_fragile"] == (len(set(claim["verdicts_by_seed"].values())) > 1)


def test_readme_table_is_the_generated_one():
    readme = (ROOT / "README.md").read_text()
    assert results.current_table(readme) == results.readme_table(STORE), \
        "README's results table is stale: run `sensorplan results --write`"


def test_results_page_is_the_generated_one():
    assert (ROOT / "docs" / "results.md").read_text() == results.results_page(STORE)


def quick_verdicts(names, seed, out):
    found = {}
    for name in names:
        study = engine.catalog()[name]
        plan = engine.make_plan(study, quick=True, seed=seed)
        outcome = engine.run_plan(plan, out / name, quiet=True)
        found[name] = {c["id"]: c["verdict"] for c in report.evaluate_claims(study, outcome.frame)}
    return found


def _contradictions(found):
    stored = results.stored_verdicts(STORE)
    return [(name, cid, verdict, stored[name].get(cid)) for name, verdicts in found.items()
            for cid, verdict in verdicts.items()
            if verdict != "inconclusive" and verdict not in stored[name].get(cid, set())]


def test_quick_run_at_another_seed_agrees_with_the_stored_run_or_is_inconclusive(tmp_path):
    found = quick_verdicts(DECISIVE_QUICK, 7, tmp_path)
    assert not _contradictions(found)
    assert sum(v != "inconclusive" for verdicts in found.values() for v in verdicts.values()) >= 3


@pytest.mark.slow
@pytest.mark.parametrize("seed", [7, 12345])
def test_every_quick_study_agrees_with_the_stored_run_or_is_inconclusive(tmp_path, seed):
    assert not _contradictions(quick_verdicts(sorted(engine.catalog()), seed, tmp_path))
