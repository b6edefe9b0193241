"""Claims, figures, ``summary.json`` and the HTML reports of studies."""
from __future__ import annotations

import html
import json
import math
import platform
import time
from importlib import metadata
from pathlib import Path
from typing import Sequence

import pandas as pd

from sensorplan.studies.engine import describe_error
from sensorplan.studies.store import atomic_write
from sensorplan.studies.study import ClaimResult, Study

PACKAGES = ("sensorplan", "numpy", "scipy", "casadi", "pandas", "pyarrow", "dask", "distributed",
            "matplotlib", "control", "cvxpy", "shapely", "networkx")

# The dissertation's studies (chapter 5, 4.4-4.6 and 6) the catalog is meant to hold.
DISSERTATION_STUDIES = {
    "treasure-hunt": "Problem 1 treasure hunt, Table 5.1 / Figs 5.1-5.4",
    "ip-narrow-passage": "information potential, narrow passage (Sec. 4.4)",
    "ip-stability": "information potential, stability and Markov-chain bound (4.30-4.43)",
    "ip-roadmap": "information roadmap escape (4.28-4.29)",
    "camera-ekl-map": "camera EKL map, Monte Carlo EKL (4.60-4.61), Figs 5.5-5.8",
    "camera-intruder": "camera intruder search, Table 5.2",
    "mc-variance": "Theorem 1: Monte Carlo EKL variance ~ 1/S",
    "visibility-example": "visibility/detection example, Algorithm A.1 (Sec. 4.6)",
    "visibility-sweep": "detection-probability sweep, Figs 5.9-5.13",
    "switched-lq": "switched LQ example (6.15-6.20)",
    "hybrid-adp": "hybrid ADP (6.3-6.14, App. B)",
}


def package_versions() -> dict:
    versions = {"python": platform.python_version(), "platform": platform.platform()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def _clean(value):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python, tuples -> lists."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def evaluate_claims(study: Study, finished: pd.DataFrame) -> list[dict]:
    """Every claim of ``study`` over the finished rows, as ``summary.json`` entries."""
    entries = []
    for claim in study.claims:
        try:
            results = claim.evaluate(finished)
            results = results if isinstance(results, list) else [results]
        except Exception as exc:  # noqa: BLE001 - an unevaluable claim is reported, not hidden
            results = [ClaimResult(claim.text, False, "evaluation failed", math.nan, (math.nan, math.nan),
                                   {"error": describe_error(exc)})]
        for r in results:
            entries.append(_clean({"claim": r.claim, "reproduced": bool(r.reproduced), "statistic": r.statistic,
                                   "value": r.value, "ci95": list(r.ci95), "source": claim.source,
                                   "details": dict(r.details)}))
    return entries


def make_figures(study: Study, finished: pd.DataFrame, folder: Path) -> tuple[list[str], list[str]]:
    """Run the study's plot functions with the Agg backend; returns (PNG paths, errors)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths, errors = [], []
    for plot in study.plots:
        try:
            written = plot(finished, folder) or []
            paths.extend(str(Path(p)) for p in written)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"{getattr(plot, '__name__', 'plot')}: {describe_error(exc)}")
        finally:
            plt.close("all")
    return paths, errors


def summarize(study: Study, plan: dict, frame: pd.DataFrame, wall_time_s: float | None, out: Path) -> dict:
    """Evaluate claims, draw figures and write ``out/summary.json``; returns the summary."""
    finished = frame[frame["status"] == "ok"].reset_index(drop=True) if len(frame) else frame
    failed = frame[frame["status"] == "failed"] if len(frame) else frame
    claims = evaluate_claims(study, finished)
    figures, figure_errors = make_figures(study, finished, out / "figures")
    summary = _clean({
        "study": study.name, "description": study.description, "version": study.version,
        "quick": plan.get("quick"), "grid": plan.get("grid"), "points": plan.get("points"),
        "replicates": plan.get("replicates"), "base_seed": plan.get("base_seed"),
        "rows_planned": plan.get("rows"), "rows_stored": int(len(frame)), "rows_ok": int(len(finished)),
        "rows_failed": int(len(failed)),
        "failures": [{"point": r.point_key, "replicate": int(r.replicate), "error": r.error}
                     for r in failed.itertuples()][:50],
        "wall_time_s": wall_time_s, "claims": claims,
        "figures": [str(Path(p).relative_to(out)) if Path(p).is_relative_to(out) else str(p) for p in figures],
        "figure_errors": figure_errors,
    })
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    atomic_write(out / "summary.json", lambda path: Path(path).write_text(text))
    return summary


# ------------------------------------------------------------ HTML

_STYLE = """body{font-family:system-ui,sans-serif;max-width:70em;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left}
th{background:#f3f3f3}.ok{color:#070;font-weight:bold}.no{color:#b00;font-weight:bold}
img{max-width:48%;margin:.3em;border:1px solid #ddd}code{background:#f6f6f6;padding:0 .2em}"""


def _fmt(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def study_section(summary: dict, base: Path, folder: Path, level: int = 2) -> str:
    """One study's HTML: grid, counts, wall time, claims with verdicts, figures, tables."""
    h = f"h{level}"
    rel = Path(".") if folder == base else folder.relative_to(base)
    grid = "".join(f"<tr><td><code>{html.escape(k)}</code></td><td>{len(v)}</td><td>{_fmt(v)}</td></tr>"
                   for k, v in (summary.get("grid") or {}).items())
    claims = "".join(
        f"<tr><td>{html.escape(c['claim'])}</td><td>{html.escape(str(c.get('source', '')))}</td>"
        f"<td>{html.escape(c['statistic'])}</td><td>{_fmt(c['value'])}</td>"
        f"<td>[{_fmt(c['ci95'][0])}, {_fmt(c['ci95'][1])}]</td>"
        f"<td class={'ok' if c['reproduced'] else 'no'}>{'reproduced' if c['reproduced'] else 'NOT reproduced'}"
        f"</td></tr>" for c in summary.get("claims", []))
    figures = "".join(f'<a href="{rel / p}"><img src="{rel / p}" alt="{html.escape(p)}"></a>'
                      for p in summary.get("figures", []))
    problems = "".join(f"<li>{html.escape(e)}</li>" for e in summary.get("figure_errors", []))
    failures = "".join(f"<li><code>{html.escape(f['point'])}</code> replicate {f['replicate']}: "
                       f"{html.escape(str(f['error']))}</li>" for f in summary.get("failures", []))
    return f"""<{h} id="{html.escape(summary['study'])}">{html.escape(summary['study'])}</{h}>
<p>{html.escape(summary.get('description') or '')}</p>
<p>{summary.get('points')} grid points &times; {summary.get('replicates')} replicates =
{summary.get('rows_planned')} rows; stored {summary.get('rows_stored')}, ok {summary.get('rows_ok')},
failed {summary.get('rows_failed')}; wall time {_fmt(summary.get('wall_time_s'))} s;
{'quick grid' if summary.get('quick') else 'full grid'}; base seed {summary.get('base_seed')};
version {html.escape(str(summary.get('version')))}.
Tables: <a href="{rel / 'results.csv'}">results.csv</a>, <a href="{rel / 'results.parquet'}">results.parquet</a>,
<a href="{rel / 'summary.json'}">summary.json</a>.</p>
<table><tr><th>axis</th><th>values</th><th>grid</th></tr>{grid}</table>
<table><tr><th>claim</th><th>source</th><th>statistic</th><th>value</th><th>95% CI</th><th>verdict</th></tr>
{claims or '<tr><td colspan=6>this study declares no claims</td></tr>'}</table>
{f'<p>Failed rows:</p><ul>{failures}</ul>' if failures else ''}
{f'<p class=no>Figures that failed:</p><ul>{problems}</ul>' if problems else ''}
<div>{figures}</div>
"""


def write_html(path: Path, title: str, body: str) -> Path:
    page = (f"<!doctype html><html><head><meta charset=utf-8><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body><h1>{html.escape(title)}</h1>\n{body}</body></html>\n")
    return atomic_write(path, lambda temporary: Path(temporary).write_text(page))


def versions_table(versions: dict) -> str:
    rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in versions.items())
    return f"<h2>Package versions</h2><table><tr><th>package</th><th>version</th></tr>{rows}</table>"


def reproduce_report(out: Path, summaries: Sequence[dict], errors: dict, wall_time_s: float, quick: bool,
                     executor: str, registered: Sequence[str]) -> Path:
    """The single ``report.html`` of ``sensorplan reproduce``."""
    missing = {k: v for k, v in DISSERTATION_STUDIES.items() if k not in set(registered)}
    claims = [c for s in summaries for c in s.get("claims", [])]
    held = sum(c["reproduced"] for c in claims)
    overview = "".join(
        f"<tr><td><a href='#{html.escape(s['study'])}'>{html.escape(s['study'])}</a></td><td>{s['points']}</td>"
        f"<td>{s['replicates']}</td><td>{s['rows_ok']}</td><td>{s['rows_failed']}</td>"
        f"<td>{_fmt(s['wall_time_s'])}</td><td>{sum(c['reproduced'] for c in s['claims'])}/{len(s['claims'])}</td>"
        f"</tr>" for s in summaries)
    crashed = "".join(f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>" for k, v in errors.items())
    absent = "".join(f"<li><code>{html.escape(k)}</code> &mdash; {html.escape(v)}</li>" for k, v in missing.items())
    body = f"""<p>Generated {time.strftime('%Y-%m-%d %H:%M:%S %Z')} by <code>sensorplan reproduce
{'--quick' if quick else ''}</code> ({html.escape(executor)}); total wall time {wall_time_s:.1f} s.
{len(summaries)} studies ran; {held} of {len(claims)} claims reproduced.</p>
<h2>Not implemented yet</h2>
{f'<p>These dissertation studies are not in the catalog yet, so nothing of them is reported here:</p><ul>{absent}</ul>'
 if absent else '<p>Every dissertation study is implemented.</p>'}
{f'<h2 class=no>Studies that failed to run</h2><ul>{crashed}</ul>' if crashed else ''}
<h2>Overview</h2>
<table><tr><th>study</th><th>points</th><th>replicates</th><th>rows ok</th><th>rows failed</th><th>wall time (s)</th>
<th>claims reproduced</th></tr>{overview}</table>
{''.join(study_section(s, out, out / s['study']) for s in summaries)}
{versions_table(package_versions())}
"""
    return write_html(out / "report.html", "sensorplan: reproduction report", body)


def study_report(out: Path, summary: dict) -> Path:
    """``report.html`` of one study inside its own output folder."""
    body = study_section(summary, out, out) + versions_table(package_versions())
    return write_html(out / "report.html", f"sensorplan study {summary['study']}", body)


def write_study_report(study: Study, plan: dict, frame: pd.DataFrame, wall_time_s: float | None,
                       out: Path) -> tuple[dict, Path]:
    """:func:`summarize` the study's table and write its ``report.html``; returns (summary, path)."""
    summary = summarize(study, plan, frame, wall_time_s, out)
    return summary, study_report(Path(out), summary)
