"""The claim protocol: intervals against scipy, three-valued verdicts, Holm families (property tests)."""
import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from sensorplan.models.errors import InputError
from sensorplan.studies import claims


def _frame(n=40, shift=0.3, seed=1):
    rng = np.random.default_rng(seed)
    rows = []
    for rep in range(n):
        noise = rng.normal()
        for method, offset in (("a", shift), ("b", 0.0)):
            rows.append({"method": method, "replicate": rep, "cost": 1.0 + offset + noise + 0.05 * rng.normal(),
                         "ok": rep % 10 != 0, "point_key": json.dumps({"method": method}), "status": "ok"})
    return pd.DataFrame(rows)


def _rows(values, **axes):
    return pd.DataFrame({"x": values, "replicate": range(len(values)), "status": "ok", **axes})


# ------------------------------------------------------------ intervals


def test_t_interval_matches_scipy():
    x = np.random.default_rng(0).normal(2.0, 1.5, 30)
    m, (lo, hi) = claims.t_interval(x)
    ref = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert m == pytest.approx(x.mean()) and (lo, hi) == pytest.approx(ref)


def test_welch_matches_scipy():
    rng = np.random.default_rng(3)
    a, b = rng.normal(1, 1, 20), rng.normal(0, 2, 35)
    est = claims.welch_estimate(a, b)
    ref = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert est.value == pytest.approx(a.mean() - b.mean())
    assert est.interval(0.05) == pytest.approx((ref.low, ref.high))


def test_clopper_pearson_and_slope_match_scipy():
    est = claims.clopper_pearson_estimate(7, 20)
    ci = stats.binomtest(7, 20).proportion_ci(0.95, method="exact")
    assert est.interval(0.05) == pytest.approx((ci.low, ci.high))
    rng = np.random.default_rng(4)
    x = np.linspace(0, 1, 25)
    y = 2 - 3 * x + 0.1 * rng.normal(size=x.size)
    fit = stats.linregress(x, y)
    lo, hi = claims.slope_estimate(x, y).interval(0.05)
    half = stats.t.ppf(0.975, x.size - 2) * fit.stderr
    assert (lo, hi) == pytest.approx((fit.slope - half, fit.slope + half))


def test_wilson_has_exact_ends():
    assert claims.wilson_interval(0, 12)[1][0] == 0.0  # not a rounding residue such as 2.8e-17
    assert claims.wilson_interval(12, 12)[1][1] == 1.0


def test_bootstrap_is_deterministic_and_close_to_t():
    x = np.random.default_rng(5).normal(0, 1, 200)
    first = claims.bootstrap_interval(x, seed=7)
    assert first == claims.bootstrap_interval(x, seed=7)
    _, (lo, hi) = claims.t_interval(x)
    assert first[1][0] == pytest.approx(lo, abs=0.05) and first[1][1] == pytest.approx(hi, abs=0.05)


def test_paired_comparison_detects_a_shift_the_unpaired_one_misses():
    frame = _frame(shift=0.3)
    paired = claims.exceeds(("cost", {"method": "a"}), ("cost", {"method": "b"}), "a costs more", "ours", id="p")
    unpaired = claims.exceeds(("cost", {"method": "a"}), ("cost", {"method": "b"}), "a costs more", "ours", id="u",
                              paired=False)
    (p,), (u,) = paired.evaluate(frame), unpaired.evaluate(frame)
    assert p.verdict == "reproduced" and p.value == pytest.approx(0.3, abs=0.05) and p.n == 40
    assert u.verdict == "inconclusive" and u.ci95[0] < 0 < u.ci95[1]  # the common noise hides it unpaired
    assert p.value == pytest.approx(u.value)


# ------------------------------------------------------------ verdicts (properties)

effects = st.floats(min_value=1.0, max_value=100.0)
noise = st.floats(min_value=0.0, max_value=0.1)
sizes = st.integers(min_value=5, max_value=60)


@settings(max_examples=40, deadline=None)
@given(effect=effects, sd=noise, n=sizes, seed=st.integers(0, 2**31), interval=st.sampled_from(["t", "bootstrap"]))
def test_a_clear_effect_is_reproduced_and_its_opposite_refuted(effect, sd, n, seed, interval):
    x = effect + sd * np.random.default_rng(seed).standard_normal(n)
    above = claims.mean("x", "x is positive", "ours", id="positive", above=0.0, interval=interval)
    below = claims.mean("x", "x is negative", "ours", id="negative", below=0.0, interval=interval)
    (yes,), (no,) = above.evaluate(_rows(x)), below.evaluate(_rows(x))
    assert yes.verdict == "reproduced" and yes.reproduced
    assert no.verdict == "refuted" and not no.reproduced
    assert yes.n == n and yes.failed_rows == 0 and yes.detectable_effect >= 0


@settings(max_examples=40, deadline=None)
@given(effect=effects, n=st.integers(1, 4), seed=st.integers(0, 2**31))
def test_below_the_minimum_n_is_inconclusive(effect, n, seed):
    x = effect + 0.01 * np.random.default_rng(seed).standard_normal(n)
    (result,) = claims.mean("x", "x is positive", "ours", id="positive", above=0.0, min_n=5).evaluate(_rows(x))
    assert result.verdict == "inconclusive" and "below the minimum" in result.details["why"]


@given(value=st.floats(-100, 100, allow_nan=False))
def test_one_replicate_is_inconclusive_even_with_min_n_one(value):
    (result,) = claims.mean("x", "x is positive", "ours", id="positive", above=0.0, min_n=1).evaluate(_rows([value]))
    assert result.verdict == "inconclusive" and math.isnan(result.ci95[0])


@given(n=st.integers(0, 30))
def test_nan_is_inconclusive(n):
    (result,) = claims.mean("x", "x is positive", "ours", id="positive", above=0.0).evaluate(_rows([math.nan] * n))
    assert result.verdict == "inconclusive"
    est = claims.Estimate(math.nan, 50, lambda alpha: (1.0, 2.0))
    assert claims.verdict(est, 0.0, None, 0.05, 5) == "inconclusive"


@settings(max_examples=30, deadline=None)
@given(k=st.integers(0, 60), extra=st.integers(1, 20))
def test_failed_rows_count_against_a_share(k, extra):
    flags = [True] * k + [False] * (60 - k)
    rows = pd.concat([_rows(flags), pd.DataFrame({"replicate": range(extra), "status": "failed"})])
    claim = claims.fraction("x", "x holds in most rows", "ours", id="most", at_least=0.5)
    (result,) = claim.evaluate(rows)
    assert result.n == 60 + extra and result.failed_rows == extra and result.value == pytest.approx(k / (60 + extra))
    (excluded,) = claims.fraction("x", "x holds", "ours", id="most", at_least=0.5, failures="exclude").evaluate(rows)
    assert excluded.n == 60 and excluded.failed_rows == extra


def test_a_straddling_interval_is_inconclusive():
    x = np.random.default_rng(0).normal(0.0, 1.0, 40)
    (result,) = claims.mean("x", "x is positive", "ours", id="positive", above=0.0).evaluate(_rows(x))
    assert result.ci95[0] < 0 < result.ci95[1] and result.verdict == "inconclusive"


def test_equivalence_claim():
    x = np.random.default_rng(0).normal(-1.0, 0.01, 30)
    within = claims.mean("x", "x is -1 +- 0.1", "ours", id="eq", above=-1.1, below=-0.9)
    assert within.evaluate(_rows(x))[0].verdict == "reproduced"
    assert within.evaluate(_rows(x + 1))[0].verdict == "refuted"


# ------------------------------------------------------------ families (Holm)


def test_holm_matches_the_step_down_definition():
    assert claims.holm([0.01, 0.04, 0.03], 0.05) == [True, False, False]  # 0.01 <= 0.05/3; 0.03 > 0.05/2
    assert claims.holm([0.01, 0.02, 0.04], 0.05) == [True, True, True]  # 0.01, 0.02 <= 0.025, 0.04 <= 0.05


def _family_rows(shifts, n=12, seed=0):
    rng = np.random.default_rng(seed)
    parts = [pd.DataFrame({"cell": c, "x": s + rng.standard_normal(n), "replicate": range(n), "status": "ok"})
             for c, s in enumerate(shifts)]
    return pd.concat(parts, ignore_index=True)


def _p_of(rows):
    (cell,) = claims.mean("x", "x > 0", "ours", id="c", above=0.0).evaluate(rows)
    return cell.details["p_reproduced"]


def test_the_family_applies_holm():
    # find three cells that each reproduce at 5% but whose p-values exceed 0.05 / 3
    rows = None
    for seed in range(400):
        candidate = _family_rows([0.75, 0.75, 0.75], seed=seed)
        ps = [_p_of(candidate[candidate["cell"] == c]) for c in range(3)]
        if max(ps) < 0.05 and min(ps) > 0.05 / 3:
            rows = candidate
            break
    assert rows is not None
    claim = claims.mean("x", "x > 0 in every cell", "ours", id="fam", above=0.0, by=("cell",), family_size=3)
    family, *cells = claim.evaluate(rows)
    assert [c.verdict for c in cells] == ["reproduced"] * 3  # each cell keeps its own verdict
    assert family.verdict == "inconclusive" and family.family is None and all(c.family == "fam" for c in cells)
    assert family.details["cells_reproduced_uncorrected"] == 3 and family.details["cells_reproduced"] == []


def test_a_family_needs_its_declared_cells_and_one_refuted_cell_refutes_it():
    clear = _family_rows([5.0, 5.0])
    claim = claims.mean("x", "x > 0 in every cell", "ours", id="fam", above=0.0, by=("cell",), family_size=3)
    assert claim.evaluate(clear)[0].verdict == "inconclusive"  # 2 of the 3 declared cells
    assert claim.evaluate(_family_rows([5.0, 5.0, 5.0]))[0].verdict == "reproduced"
    assert claim.evaluate(_family_rows([5.0, -5.0]))[0].verdict == "refuted"
    assert [c.id for c in claim.evaluate(clear)[1:]] == ["fam/cell=0", "fam/cell=1"]


# ------------------------------------------------------------ declarations


def test_a_claim_is_declared_completely():
    with pytest.raises(InputError, match="slug"):
        claims.mean("x", "t", "ours", id="Not A Slug", above=0.0)
    with pytest.raises(InputError, match="margin"):
        claims.Claim("x-claim", "t", "ours", "mean", "t", lambda ok, failed: None)
    with pytest.raises(InputError, match="interval"):
        claims.mean("x", "t", "ours", id="x-claim", above=0.0, interval="wilson")


def test_summary_entry_keeps_reproduced_as_the_verdict():
    (result,) = claims.mean("x", "x > 0", "ours", id="x-positive", above=0.0).evaluate(_rows(np.ones(10) + 0.1 *
                                                                                            np.arange(10)))
    entry = result.to_dict()
    assert entry["id"] == "x-positive" and entry["verdict"] == "reproduced" and entry["reproduced"] is True
    assert {"n", "failed_rows", "detectable_effect", "direction", "margin", "interval", "alpha", "min_n"} <= set(entry)
