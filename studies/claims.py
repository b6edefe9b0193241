"""The claim protocol: every verdict of every study is decided here, and only here.

A :class:`Claim` is declared with its study, before any row exists:

- ``id`` -- a stable slug (``summary.json`` and the stored run key on it);
- ``text`` and ``source`` -- the statement and where the dissertation makes it ("Fig. 5.13", "ours");
- ``statistic`` -- what is estimated over the rows, in the claim's ``unit``;
- the direction and margin: ``above=m`` (the statistic exceeds ``m``), ``below=m`` (it stays
  under ``m``) or both (it lies between them, an equivalence claim);
- ``interval`` -- the interval method (:data:`INTERVALS`: Student t, Welch, seeded percentile
  bootstrap, Wilson, Clopper-Pearson, OLS slope);
- ``alpha`` (the interval is two-sided at level ``1 - alpha``) and ``min_n``, the fewest
  replicates that may decide it;
- ``by`` -- axes whose every cell is a claim of its own: the cells form a *family* whose
  verdict applies Holm's step-down correction, and ``family_size`` cells must be present for
  the family to be reproduced (a quick grid with one cell cannot reproduce "at every cell").

The verdict (:func:`verdict`) is three-valued: ``reproduced`` when the whole interval lies on the
claim's side of the margin, ``refuted`` when it lies wholly on the other side, and
``inconclusive`` otherwise -- and whenever n is below ``min_n`` or the estimate or interval is
not finite. Rows that failed to compute are counted in every claim (``failed_rows``); where the
failure is the method's (``failures="against"``: a share of successes) they count as the
unfavourable outcome. Each result reports its n and the *detectable effect*: the half-width of
its interval, the distance from the margin that its size could just decide.

A family's verdict: ``reproduced`` when Holm's procedure at ``alpha`` decides every cell (the
sorted one-sided p-values ``p_(j) <= alpha / (m - j)``), ``refuted`` when it refutes at least one
(the smallest refutation p-value ``<= alpha / m``), else ``inconclusive``. The one-sided p-value
of a decision is the smallest ``alpha`` at which the cell's interval decides it (found by
bisection on the interval method, so every method is handled alike).

The builders :func:`mean`, :func:`fraction` and :func:`exceeds` cover most claims; a study with
its own statistic declares ``Claim(..., measure=f)`` with ``f(ok_rows, failed_rows)`` returning an
:class:`Estimate` made by one of the estimate constructors below (never a verdict).

``metric`` arguments are a metric name, or ``(metric, {"axis": value, ...})`` for the metric on
the rows of one slice of the grid (e.g. ``("distance", {"method": "ekl"})``).
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from sensorplan.models.errors import InputError

LEVEL = 0.95
ALPHA = 0.05
BOOTSTRAP_RESAMPLES = 4000
VERDICTS = ("reproduced", "refuted", "inconclusive")
INTERVALS = {
    "t": "Student-t interval of the mean",
    "welch": "Welch interval of a difference of means",
    "bootstrap": "percentile bootstrap interval (seeded)",
    "wilson": "Wilson score interval of a share",
    "clopper-pearson": "Clopper-Pearson exact interval of a share",
    "ols-slope": "Student-t interval of an OLS slope",
}
_SLUG = re.compile(r"^[a-z0-9]+(?:[-.][a-z0-9]+)*$")


# ------------------------------------------------------------ point intervals (95%)


def t_interval(values, level: float = LEVEL) -> tuple[float, tuple[float, float]]:
    """Mean and Student-t CI of the finite values (NaN interval for n < 2)."""
    est = t_estimate(values)
    return est.value, est.interval(1 - level)


def wilson_interval(successes: int, n: int, level: float = LEVEL) -> tuple[float, tuple[float, float]]:
    """Share ``successes / n`` and its Wilson score CI."""
    est = wilson_estimate(successes, n)
    return est.value, est.interval(1 - level)


def bootstrap_interval(values, statistic=np.mean, seed: int = 0, other=None) -> tuple[float, tuple[float, float]]:
    """Percentile-bootstrap 95% CI of ``statistic(values)`` (or of ``statistic(values) - statistic(other)``)."""
    est = bootstrap_estimate(values, seed=seed, statistic=statistic, other=other)
    return est.value, est.interval(1 - LEVEL)


# ------------------------------------------------------------ estimates


@dataclass(frozen=True)
class Estimate:
    """A statistic over the rows with its interval at any level.

    ``interval(alpha)`` is the two-sided ``1 - alpha`` interval; NaN bounds when ``n`` is too
    small for one. ``details`` are reported beside the verdict.
    """

    value: float
    n: int
    interval: Callable[[float], tuple[float, float]] = field(repr=False)
    details: Mapping[str, object] = field(default_factory=dict)


def _nan_interval(alpha: float) -> tuple[float, float]:
    return math.nan, math.nan


def _finite(values) -> np.ndarray:
    x = np.asarray(values, dtype=float).ravel()
    return x[np.isfinite(x)]


def t_estimate(values) -> Estimate:
    """Mean of the finite values and its Student-t interval."""
    x = _finite(values)
    if x.size == 0:
        return Estimate(math.nan, 0, _nan_interval)
    m, se = float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan

    def interval(alpha):
        if x.size < 2:
            return math.nan, math.nan
        half = float(stats.t.ppf(1 - alpha / 2, x.size - 1) * se)
        return m - half, m + half

    return Estimate(m, int(x.size), interval)


def welch_estimate(a, b) -> Estimate:
    """Difference of means ``mean(a) - mean(b)`` of unpaired samples and its Welch interval."""
    x, y = _finite(a), _finite(b)
    n = int(min(x.size, y.size))
    if n == 0:
        return Estimate(math.nan, 0, _nan_interval)
    d = float(x.mean() - y.mean())
    if n < 2:
        return Estimate(d, n, _nan_interval)
    vx, vy = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se = math.sqrt(vx + vy)
    df = (vx + vy) ** 2 / (vx ** 2 / (x.size - 1) + vy ** 2 / (y.size - 1)) if se > 0 else 1.0

    def interval(alpha):
        half = float(stats.t.ppf(1 - alpha / 2, df) * se)
        return d - half, d + half

    return Estimate(d, n, interval, {"n_a": int(x.size), "n_b": int(y.size)})


def draws_estimate(value: float, draws, n: int) -> Estimate:
    """An estimate whose interval is the percentile interval of given bootstrap ``draws``.

    For statistics resampled by the study itself (e.g. a Markov chain's rows and the trials at
    once); non-finite draws are kept, so quantiles use the inverted CDF.
    """
    draws = np.sort(np.asarray(draws, float).ravel())

    def interval(alpha):
        if n < 2 or draws.size == 0 or not np.isfinite(value):
            return math.nan, math.nan
        lo, hi = np.quantile(draws, [alpha / 2, 1 - alpha / 2], method="inverted_cdf")
        return float(lo), float(hi)

    return Estimate(float(value), int(n), interval)


def bootstrap_estimate(values, seed: int, statistic=np.mean, other=None) -> Estimate:
    """``statistic(values)`` (minus ``statistic(other)``, unpaired) with its seeded percentile bootstrap."""
    x = _finite(values)
    y = None if other is None else _finite(other)
    n = int(x.size if y is None else min(x.size, y.size))
    if n == 0:
        return Estimate(math.nan, 0, _nan_interval)
    value = float(statistic(x) - (statistic(y) if y is not None else 0.0))
    if n < 2:
        return Estimate(value, n, _nan_interval)
    rng = np.random.default_rng(seed)
    draws = statistic(x[rng.integers(0, x.size, (BOOTSTRAP_RESAMPLES, x.size))], axis=1)
    if y is not None:
        draws = draws - statistic(y[rng.integers(0, y.size, (BOOTSTRAP_RESAMPLES, y.size))], axis=1)
    return draws_estimate(value, draws, n)


def wilson_estimate(successes: int, n: int) -> Estimate:
    """Share ``successes / n`` and its Wilson score interval."""
    if n == 0:
        return Estimate(math.nan, 0, _nan_interval)
    p = successes / n

    def interval(alpha):
        z = float(stats.norm.ppf(1 - alpha / 2))
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        lo, hi = max(0.0, centre - half), min(1.0, centre + half)
        # exact ends: no rounding residue such as 2.8e-17 for a share of 0
        return (0.0 if successes == 0 else lo), (1.0 if successes == n else hi)

    return Estimate(p, int(n), interval, {"successes": int(successes)})


def clopper_pearson_estimate(successes: int, n: int) -> Estimate:
    """Share ``successes / n`` and its Clopper-Pearson (exact binomial) interval."""
    if n == 0:
        return Estimate(math.nan, 0, _nan_interval)

    def interval(alpha):
        ci = stats.binomtest(int(successes), int(n)).proportion_ci(1 - alpha, method="exact")
        return float(ci.low), float(ci.high)

    return Estimate(successes / n, int(n), interval, {"successes": int(successes)})


def slope_estimate(x, y) -> Estimate:
    """OLS slope of ``y`` on ``x`` (finite pairs) and its Student-t interval (n - 2 degrees of freedom)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = int(x.size)
    if n < 2 or np.ptp(x) == 0:
        return Estimate(math.nan, n, _nan_interval)
    fit = stats.linregress(x, y)

    def interval(alpha):
        if n < 3:
            return math.nan, math.nan
        half = float(stats.t.ppf(1 - alpha / 2, n - 2) * fit.stderr)
        return fit.slope - half, fit.slope + half

    return Estimate(float(fit.slope), n, interval, {"intercept": float(fit.intercept)})


# ------------------------------------------------------------ verdicts


def classify(interval, above: float | None, below: float | None) -> str:
    """Where an interval lies against the claim's margin(s): one of :data:`VERDICTS`."""
    lo, hi = interval
    if math.isnan(lo) or math.isnan(hi):  # infinite ends are allowed (e.g. an unbounded ratio)
        return "inconclusive"
    inside = (above is None or lo > above) and (below is None or hi < below)
    outside = (above is not None and hi < above) or (below is not None and lo > below)
    return "reproduced" if inside else "refuted" if outside else "inconclusive"


def verdict(estimate: Estimate, above: float | None, below: float | None, alpha: float, min_n: int) -> str:
    """The verdict of one estimate: decided by its ``1 - alpha`` interval only."""
    if estimate.n < min_n or not np.isfinite(estimate.value):
        return "inconclusive"
    return classify(estimate.interval(alpha), above, below)


def p_value(estimate: Estimate, above, below, outcome: str, min_n: int) -> float:
    """Smallest ``alpha`` at which the estimate's interval decides ``outcome`` (1 if none), by bisection."""
    if estimate.n < min_n or not np.isfinite(estimate.value):
        return 1.0
    lo, hi = 1e-12, 0.999
    if classify(estimate.interval(hi), above, below) != outcome:
        return 1.0
    if classify(estimate.interval(lo), above, below) == outcome:
        return lo
    for _ in range(50):  # decisions are monotone in alpha: intervals shrink as alpha grows
        mid = math.sqrt(lo * hi)
        if classify(estimate.interval(mid), above, below) == outcome:
            hi = mid
        else:
            lo = mid
    return hi


def holm(p_values: Sequence[float], alpha: float) -> list[bool]:
    """Holm's step-down procedure: which null hypotheses are rejected at family-wise level ``alpha``."""
    order = np.argsort(p_values, kind="stable")
    rejected = [False] * len(p_values)
    for rank, index in enumerate(order):
        if p_values[index] > alpha / (len(p_values) - rank):
            break
        rejected[index] = True
    return rejected


# ------------------------------------------------------------ results


@dataclass(frozen=True)
class ClaimResult:
    """One entry of ``summary.json``: a claim (or one cell of a family) and its verdict."""

    id: str
    claim: str
    verdict: str
    statistic: str
    value: float
    ci95: tuple[float, float]
    source: str = ""
    n: int = 0
    failed_rows: int = 0
    detectable_effect: float = math.nan
    family: str | None = None
    details: Mapping[str, object] = field(default_factory=dict)
    declaration: Mapping[str, object] = field(default_factory=dict)

    @property
    def reproduced(self) -> bool:
        return self.verdict == "reproduced"

    def to_dict(self) -> dict:
        return {"id": self.id, "claim": self.claim, "verdict": self.verdict, "reproduced": self.reproduced,
                "statistic": self.statistic, "value": self.value, "ci95": list(self.ci95), "source": self.source,
                "n": self.n, "failed_rows": self.failed_rows, "detectable_effect": self.detectable_effect,
                "family": self.family, **self.declaration, "details": dict(self.details)}


# ------------------------------------------------------------ the declaration

Measure = Callable[[pd.DataFrame, pd.DataFrame], Estimate]


@dataclass(frozen=True)
class Claim:
    """A statement tested over a study's rows (see the module docstring for every field)."""

    id: str
    text: str
    source: str
    statistic: str
    interval: str
    measure: Measure = field(repr=False)
    above: float | None = None
    below: float | None = None
    unit: str = ""
    alpha: float = ALPHA
    min_n: int = 5
    by: tuple = ()
    family_size: int = 1
    where: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.id, str) or not _SLUG.match(self.id):
            raise InputError("claim", f"id must be a lower-case slug like 'ip-beats-rrt', got {self.id!r}")
        if self.interval not in INTERVALS:
            raise InputError("claim", f"{self.id}: interval must be one of {', '.join(INTERVALS)}, got "
                                      f"{self.interval!r}")
        if self.above is None and self.below is None:
            raise InputError("claim", f"{self.id}: give the margin: above= and/or below=")
        if not 0 < self.alpha < 1 or self.min_n < 1:
            raise InputError("claim", f"{self.id}: alpha must lie in (0, 1) and min_n be at least 1")
        object.__setattr__(self, "by", tuple(self.by))

    @property
    def direction(self) -> str:
        return "within" if self.above is not None and self.below is not None else \
            "above" if self.above is not None else "below"

    def declaration(self) -> dict:
        return {"direction": self.direction, "margin": [self.above, self.below] if self.direction == "within"
                else self.above if self.above is not None else self.below, "unit": self.unit,
                "interval": self.interval, "alpha": self.alpha, "min_n": self.min_n}

    def evaluate(self, frame: pd.DataFrame) -> list[ClaimResult]:
        """The claim's results over all stored rows (``status`` ok or failed): one per cell, and the family."""
        frame = frame if "status" in frame else frame.assign(status="ok")
        rows = _slice(frame, self.where)
        cells = [self._cell(cell, part) for cell, part in _cells(rows, self.by)]
        if not self.by:
            return cells
        return [self._family(cells), *cells]

    def _cell(self, cell: Mapping, rows: pd.DataFrame) -> ClaimResult:
        ok, failed = rows[rows["status"] == "ok"], rows[rows["status"] == "failed"]
        label = self.text if not cell else f"{self.text} [{', '.join(f'{k}={_show(v)}' for k, v in cell.items())}]"
        ident = self.id if not cell else f"{self.id}/" + ",".join(f"{k}={_slug(v)}" for k, v in cell.items())
        try:
            est = self.measure(ok, failed)
            error = None
        except Exception as exc:  # noqa: BLE001 - a claim that cannot be evaluated is inconclusive, and says why
            est, error = Estimate(math.nan, 0, _nan_interval), f"{type(exc).__name__}: {exc}"
        ci = est.interval(self.alpha)
        decided = verdict(est, self.above, self.below, self.alpha, self.min_n)
        details = dict(est.details)
        if cell:
            details["cell"] = dict(cell)
        if error:
            details["error"] = error
        details["why"] = _why(decided, est, ci, self)
        details["p_reproduced"] = p_value(est, self.above, self.below, "reproduced", self.min_n)
        details["p_refuted"] = p_value(est, self.above, self.below, "refuted", self.min_n)
        half = (ci[1] - ci[0]) / 2 if np.isfinite(ci[0]) and np.isfinite(ci[1]) else math.nan
        return ClaimResult(ident, label, decided, self.statistic, float(est.value), (float(ci[0]), float(ci[1])),
                           self.source, int(est.n), int(len(failed)), float(half),
                           self.id if cell else None, details, self.declaration())

    def _family(self, cells: list[ClaimResult]) -> ClaimResult:
        m = len(cells)
        rep = holm([c.details["p_reproduced"] for c in cells], self.alpha) if m else []
        ref = holm([c.details["p_refuted"] for c in cells], self.alpha) if m else []
        if m and any(ref):
            decided = "refuted"
        elif m >= self.family_size and all(rep):
            decided = "reproduced"
        else:
            decided = "inconclusive"
        why = (f"Holm at family-wise alpha {self.alpha:g} over {m} cells: {sum(rep)} reproduced, {sum(ref)} refuted"
               + (f"; {self.family_size} cells are needed to reproduce the family" if m < self.family_size else ""))
        effects = [c.detectable_effect for c in cells if np.isfinite(c.detectable_effect)]
        return ClaimResult(
            self.id, self.text, decided, f"Holm-corrected family of {m} cells: {self.statistic}",
            math.nan, (math.nan, math.nan), self.source, int(sum(c.n for c in cells)),
            int(sum(c.failed_rows for c in cells)), float(max(effects)) if effects else math.nan, None,
            {"why": why, "cells": m, "family_size": self.family_size,
             "cells_reproduced": [c.id for c, r in zip(cells, rep) if r],
             "cells_refuted": [c.id for c, r in zip(cells, ref) if r],
             "cells_reproduced_uncorrected": sum(c.verdict == "reproduced" for c in cells),
             "cells_refuted_uncorrected": sum(c.verdict == "refuted" for c in cells)},
            {**self.declaration(), "by": list(self.by)})


def _why(decided: str, est: Estimate, ci, claim: Claim) -> str:
    if est.n < claim.min_n:
        return f"n = {est.n} is below the minimum {claim.min_n}"
    if not (np.isfinite(est.value) and np.isfinite(ci[0]) and np.isfinite(ci[1])) and decided == "inconclusive":
        return "no finite estimate or interval"
    side = (f"within [{claim.above:g}, {claim.below:g}]" if claim.direction == "within" else
            f"above {claim.above:g}" if claim.direction == "above" else f"below {claim.below:g}")
    level = f"{100 * (1 - claim.alpha):g}% interval"
    return {"reproduced": f"the whole {level} lies {side}",
            "refuted": f"the whole {level} lies outside {side}",
            "inconclusive": f"the {level} straddles the margin ({side})"}[decided]


# ------------------------------------------------------------ builders


def mean(metric, text: str, source: str, *, id: str, above: float | None = None, below: float | None = None,
         interval: str = "t", by: Sequence[str] = (), min_n: int = 5, unit: str = "", alpha: float = ALPHA,
         family_size: int = 1) -> Claim:
    """Claim: the mean of ``metric`` (over the finite values) is above ``above`` and/or below ``below``."""
    name, where = _target(metric)
    if interval not in ("t", "bootstrap"):
        raise InputError("claim", f"{id}: a mean takes interval 't' or 'bootstrap', got {interval!r}")

    def measure(ok, failed):
        values = _column(_slice(ok, where), name)
        return t_estimate(values) if interval == "t" else bootstrap_estimate(values, seed=claim_seed(id))

    return Claim(id, text, source, f"mean of {_label(metric)}", interval, measure, above, below, unit, alpha,
                 min_n, tuple(by), family_size)


def fraction(metric, text: str, source: str, *, id: str, at_least: float | None = None,
             at_most: float | None = None, where: Mapping | None = None, interval: str = "wilson",
             failures: str = "against", by: Sequence[str] = (), min_n: int = 10, alpha: float = ALPHA,
             family_size: int = 1, statistic: str | None = None) -> Claim:
    """Claim: the share of rows where ``metric`` holds is at least / at most a bound.

    ``metric`` is a boolean metric's name (or ``(name, {axis: value})``), or a function of the
    finished rows returning one boolean (or NaN: not applicable) per row (then name it with
    ``statistic``); ``where``
    restricts the claim to a slice of the grid. ``failures="against"`` counts every failed row of
    the slice as the unfavourable outcome (false for ``at_least``, true for ``at_most``): the
    failure is the method's.
    """
    name, sliced = (metric, {}) if callable(metric) else _target(metric)
    where = {**sliced, **(where or {})}
    if interval not in ("wilson", "clopper-pearson"):
        raise InputError("claim", f"{id}: a share takes interval 'wilson' or 'clopper-pearson', got {interval!r}")
    if failures not in ("against", "exclude"):
        raise InputError("claim", f"{id}: failures must be 'against' or 'exclude', got {failures!r}")

    def measure(ok, failed):
        rows = _slice(ok, where)
        if callable(name):  # NaN entries: rows the condition does not apply to
            flags = pd.Series(name(rows), dtype=float).dropna().astype(bool).to_numpy() if len(rows) else \
                np.array([], bool)
        else:
            flags = rows[name].dropna().astype(bool).to_numpy() if name in rows else np.array([], bool)
        k, n = int(flags.sum()), int(flags.size)
        if failures == "against":
            extra = len(_slice(failed, where))
            n += extra
            k += extra if at_least is None else 0
        return share_estimate(k, n, interval)

    label = statistic or f"share of rows with {_label(metric) if not callable(metric) else 'the condition'}"
    return Claim(id, text, source, label, interval, measure, at_least, at_most, "share", alpha, min_n, tuple(by),
                 family_size)


def share_estimate(successes: int, n: int, interval: str) -> Estimate:
    """A share with the Wilson or Clopper-Pearson interval."""
    return wilson_estimate(successes, n) if interval == "wilson" else clopper_pearson_estimate(successes, n)


def exceeds(a, b, text: str, source: str, *, id: str, margin: float = 0.0, paired: bool = True,
            interval: str | None = None, pair_on: Sequence[str] | None = None, by: Sequence[str] = (),
            min_n: int = 5, unit: str = "", alpha: float = ALPHA, family_size: int = 1) -> Claim:
    """Claim: A exceeds B by more than ``margin`` (mean of the differences, or difference of means).

    Paired (default): per row for two plain metrics, otherwise rows of the two slices matched on
    ``pair_on`` (default: every axis not fixed by the slices, plus the replicate); interval
    ``"t"`` or ``"bootstrap"``. Unpaired: ``"welch"`` or ``"bootstrap"``.
    """
    interval = interval or ("t" if paired else "welch")
    allowed = ("t", "bootstrap") if paired else ("welch", "bootstrap")
    if interval not in allowed:
        raise InputError("claim", f"{id}: {'paired' if paired else 'unpaired'} differences take interval "
                                  f"{' or '.join(allowed)}, got {interval!r}")
    (name_a, where_a), (name_b, where_b) = _target(a), _target(b)

    def measure(ok, failed):
        if paired:
            diff = _paired(ok, name_a, where_a, name_b, where_b, pair_on)
            return t_estimate(diff) if interval == "t" else bootstrap_estimate(diff, seed=claim_seed(id))
        xa, xb = _column(_slice(ok, where_a), name_a), _column(_slice(ok, where_b), name_b)
        return welch_estimate(xa, xb) if interval == "welch" else bootstrap_estimate(xa, seed=claim_seed(id), other=xb)

    kind = "paired" if paired else "unpaired"
    return Claim(id, text, source, f"mean of {_label(a)} - {_label(b)} ({kind})", interval, measure, margin, None,
                 unit, alpha, min_n, tuple(by), family_size)


def _paired(frame, name_a, where_a, name_b, where_b, pair_on) -> np.ndarray:
    if name_a not in frame or name_b not in frame:
        return np.array([])
    if not where_a and not where_b:
        return frame[name_a].to_numpy(float, na_value=np.nan) - frame[name_b].to_numpy(float, na_value=np.nan)
    rows_a, rows_b = _slice(frame, where_a), _slice(frame, where_b)
    keys = list(pair_on) if pair_on is not None else _pairing_keys(frame, where_a, where_b)
    merged = rows_a[[*keys, name_a]].merge(rows_b[[*keys, name_b]], on=keys, suffixes=("_a", "_b"))
    ca = f"{name_a}_a" if name_a == name_b else name_a
    cb = f"{name_b}_b" if name_a == name_b else name_b
    return merged[ca].to_numpy(float, na_value=np.nan) - merged[cb].to_numpy(float, na_value=np.nan)


# ------------------------------------------------------------ internals


def _cells(frame: pd.DataFrame, by: tuple):
    if not by:
        yield {}, frame
        return
    if any(k not in frame for k in by) or frame.empty:
        return
    for values, rows in frame.groupby(list(by), sort=True):
        values = values if isinstance(values, tuple) else (values,)
        yield {k: (v.item() if isinstance(v, np.generic) else v) for k, v in zip(by, values)}, rows


def _show(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _slug(value) -> str:
    return re.sub(r"[^a-z0-9.]+", "-", _show(value).lower()).strip("-")


def _target(metric):
    if isinstance(metric, str):
        return metric, {}
    if isinstance(metric, tuple) and len(metric) == 2 and isinstance(metric[1], Mapping):
        return metric[0], dict(metric[1])
    raise InputError("claim", f"a metric is a name or (name, {{axis: value}}), got {metric!r}")


def _label(metric) -> str:
    name, where = _target(metric)
    return name if not where else f"{name}[{', '.join(f'{k}={v}' for k, v in where.items())}]"


def _slice(frame: pd.DataFrame, where: Mapping) -> pd.DataFrame:
    mask = np.ones(len(frame), bool)
    for key, value in where.items():
        if key not in frame:
            return frame.iloc[0:0]
        mask &= (frame[key] == value).to_numpy()
    return frame[mask]


def _column(frame: pd.DataFrame, name: str) -> np.ndarray:
    return frame[name].to_numpy(dtype=float, na_value=np.nan) if name in frame else np.array([])


def _pairing_keys(frame: pd.DataFrame, where_a: Mapping, where_b: Mapping) -> list:
    axes = list(json.loads(frame["point_key"].iloc[0])) if "point_key" in frame and len(frame) else []
    fixed = set(where_a) | set(where_b)
    return [k for k in axes if k not in fixed] + ["replicate"]


def claim_seed(claim_id: str) -> int:
    """The bootstrap seed of a claim (a function of its id: the same rows give the same interval)."""
    return int.from_bytes(hashlib.sha256(claim_id.encode()).digest()[:8], "little")
