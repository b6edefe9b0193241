"""Every claim of every registered study is a declared protocol claim; no verdict is built by hand."""
import inspect

import pandas as pd
import pytest

from sensorplan.studies import claims, engine

STUDIES = engine.catalog()


def test_every_study_is_registered():
    assert len(STUDIES) >= 13


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_claims_are_protocol_claims_with_unique_ids(name):
    study = STUDIES[name]
    assert study.claims, f"{name} declares no claims"
    ids = [c.id for c in study.claims]
    assert len(set(ids)) == len(ids)
    for claim in study.claims:
        assert type(claim) is claims.Claim  # the only class whose evaluate() returns verdicts
        assert claim.interval in claims.INTERVALS and claim.min_n >= 2 and 0 < claim.alpha < 1


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_no_verdict_is_built_outside_the_protocol(name):
    source = inspect.getsource(inspect.getmodule(STUDIES[name].run))
    for forbidden in ("ClaimResult", "reproduced=", "verdict=", '"verdict"', "_inside("):
        assert forbidden not in source, f"{name} builds a verdict by hand ({forbidden})"


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_no_rows_is_inconclusive_and_never_an_error(name):
    empty = pd.DataFrame({"status": pd.Series([], dtype=str), "replicate": pd.Series([], dtype=int)})
    for claim in STUDIES[name].claims:
        for result in claim.evaluate(empty):
            assert result.verdict == "inconclusive" and "error" not in result.details, result
