"""Claims, figures, ``summary.json`` and the HTML reports of studies."""
from __future__ import annotations

import base64
import html
import json
import platform
import time
from importlib import metadata
from pathlib import Path
from typing import Sequence

import pandas as pd

from sensorplan.studies import results
from sensorplan.studies.boundary import finite_json
from sensorplan.studies.engine import describe_error
from sensorplan.studies.format import number, plain
from sensorplan.studies.store import atomic_write
from sensorplan.studies.study import Study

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


def evaluate_claims(study: Study, frame: pd.DataFrame) -> list[dict]:
    """Every claim of ``study`` over the stored rows (ok and failed), as ``summary.json`` entries.

    Every verdict comes from the claim protocol (:mod:`sensorplan.studies.claims`).
    """
    return [finite_json(result.to_dict()) for claim in study.claims for result in claim.evaluate(frame)]


def make_figures(study: Study, finished: pd.DataFrame, folder: Path, only=None) -> tuple[list[str], list[str]]:
    """Run the study's plot functions (those named in ``only``, if given) with the Agg backend;
    returns (PNG paths, errors)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths, errors = [], []
    for plot in study.plots:
        if only is not None and getattr(plot, "__name__", "") not in only:
            continue
        try:
            written = plot(finished, folder) or []
            paths.extend(str(Path(p)) for p in written)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"{getattr(plot, '__name__', 'plot')}: {describe_error(exc)}")
        finally:
            plt.close("all")
    return paths, errors


def summarize(study: Study, plan: dict, frame: pd.DataFrame, wall_time_s: float | None, out: Path,
              figures=True) -> dict:
    """Evaluate claims, draw figures and write ``out/summary.json``; returns the summary.

    ``figures``: True (every plot), False (none) or the names of the plot functions to run.
    """
    finished = frame[frame["status"] == "ok"].reset_index(drop=True) if len(frame) else frame
    failed = frame[frame["status"] == "failed"] if len(frame) else frame
    claims = evaluate_claims(study, frame)
    figures, figure_errors = make_figures(study, finished, out / "figures",
                                          None if figures is True else set(figures or ())) if figures else ([], [])
    summary = finite_json({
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

_STYLE = """body{font-family:system-ui,sans-serif;max-width:78em;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left;
vertical-align:top}th{background:#f3f3f3}td.num{text-align:right;white-space:nowrap}
.reproduced{color:#070;font-weight:bold}.refuted{color:#b00;font-weight:bold}.inconclusive{color:#666}
tr.cell td{font-size:90%;background:#fafafa}tr.cell td:first-child{padding-left:2em}
figure{display:inline-block;margin:.4em;max-width:48%;vertical-align:top}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:85%;color:#555}code{background:#f6f6f6;padding:0 .2em}.why{font-size:85%;color:#555}"""


def _fmt(value) -> str:
    if isinstance(value, (list, tuple)):
        return ", ".join(_fmt(v) for v in value)
    return html.escape(number(value))


def _claim_row(c: dict) -> str:
    lo, hi = c["ci95"]
    cell = bool(c.get("family"))
    label = c["id"].split("/", 1)[1] if cell else plain(c["claim"])
    estimate = "" if c["value"] is None and not cell else _fmt(c["value"])
    interval = "" if lo is None and hi is None else f"[{_fmt(lo)}, {_fmt(hi)}]"
    margin = c.get("margin")
    margin = f"[{_fmt(margin[0])}, {_fmt(margin[1])}]" if isinstance(margin, list) else _fmt(margin)
    declared = f"{c.get('direction', '')} {margin} {html.escape(c.get('unit') or '')}".strip()
    ident = "" if cell else f"<br><span class=why>{html.escape(c['id'])}</span>"
    return (f"<tr class={'cell' if cell else 'claim'}><td>{html.escape(label)}{ident}</td>"
            f"<td>{html.escape(str(c.get('source', '')))}</td><td>{html.escape(plain(c['statistic']))}</td>"
            f"<td class=num>{estimate}</td><td class=num>{interval}</td><td>{declared}; "
            f"{html.escape(str(c.get('interval', '')))}, alpha {_fmt(c.get('alpha'))}, min n {_fmt(c.get('min_n'))}</td>"
            f"<td class=num>{_fmt(c.get('n'))}</td><td class=num>{_fmt(c.get('failed_rows'))}</td>"
            f"<td class=num>{_fmt(c.get('detectable_effect'))}</td>"
            f"<td class={c['verdict']}>{c['verdict']}<br><span class=why>"
            f"{html.escape(str((c.get('details') or {}).get('why', '')))}</span></td></tr>")


def _embedded(path: Path) -> str:
    """A PNG as a data URI: the report is one self-contained file."""
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def study_section(summary: dict, base: Path, folder: Path, level: int = 2) -> str:
    """One study's HTML: grid, counts, wall time, claims with verdicts, figures (embedded)."""
    h = f"h{level}"
    grid = "".join(f"<tr><td><code>{html.escape(k)}</code></td><td class=num>{len(v)}</td><td>{_fmt(v)}</td></tr>"
                   for k, v in (summary.get("grid") or {}).items())
    claims = "".join(_claim_row(c) for c in summary.get("claims", []))
    top = [c for c in summary.get("claims", []) if not c.get("family")]
    decided = sum(c["verdict"] != "inconclusive" for c in top)
    figures = "".join(f'<figure><img src="{_embedded(folder / p)}" alt="{html.escape(p)}">'
                      f"<figcaption>{html.escape(Path(p).name)}</figcaption></figure>"
                      for p in summary.get("figures", []) if (folder / p).is_file())
    problems = "".join(f"<li>{html.escape(e)}</li>" for e in summary.get("figure_errors", []))
    failures = "".join(f"<li><code>{html.escape(f['point'])}</code> replicate {f['replicate']}: "
                       f"{html.escape(str(f['error']))}</li>" for f in summary.get("failures", []))
    return f"""<{h} id="{html.escape(summary['study'])}">{html.escape(summary['study'])}</{h}>
<p>{html.escape(plain(summary.get('description') or ''))}</p>
<p>{summary.get('points')} grid points &times; {summary.get('replicates')} replicates =
{summary.get('rows_planned')} rows; stored {summary.get('rows_stored')}, ok {summary.get('rows_ok')},
failed {summary.get('rows_failed')}; wall time {_fmt(summary.get('wall_time_s'))} s;
{'quick grid' if summary.get('quick') else 'full grid'}; base seed {summary.get('base_seed')};
version {html.escape(str(summary.get('version')))}. {decided} of {len(top)} claims decided at this size.
The rows are in results.csv and results.parquet beside this study's summary.json.</p>
<table><tr><th>axis</th><th>values</th><th>grid</th></tr>{grid}</table>
<table><tr><th>claim (id)</th><th>source</th><th>statistic</th><th>estimate</th><th>interval</th><th>declared</th>
<th>n</th><th>failed rows</th><th>detectable effect</th><th>verdict</th></tr>
{claims or '<tr><td colspan=10>this study declares no claims</td></tr>'}</table>
{f'<p class=refuted>Failed rows:</p><ul>{failures}</ul>' if failures else ''}
{f'<p class=refuted>Figures that failed:</p><ul>{problems}</ul>' if problems else ''}
<div>{figures}</div>
"""


def write_html(path: Path, title: str, body: str) -> Path:
    page = (f"<!doctype html><html><head><meta charset=utf-8><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body><h1>{html.escape(title)}</h1>\n{body}</body></html>\n")
    return atomic_write(path, lambda temporary: Path(temporary).write_text(page))


def versions_table(versions: dict) -> str:
    rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>" for k, v in versions.items())
    return f"<h2>Package versions</h2><table><tr><th>package</th><th>version</th></tr>{rows}</table>"


_EXPLAINED = """<p>Each claim is declared with its study (statistic, direction and margin, interval method,
alpha, minimum n) and judged by its interval only: <span class=reproduced>reproduced</span> when the whole interval
lies on the claim's side of the margin, <span class=refuted>refuted</span> when it lies wholly on the other side,
<span class=inconclusive>inconclusive</span> otherwise, or when n is below the minimum. Cells of a family (one per
grid cell) keep their own verdicts; the family's verdict applies Holm's correction. The detectable effect is the
half-width of the interval: the distance from the margin that this size could just decide.</p>"""


def _tally(claims) -> str:
    return ", ".join(f"{count} {verdict}" for verdict, count in results.tally(claims).items())


def reproduce_report(out: Path, summaries: Sequence[dict], errors: dict, wall_time_s: float, quick: bool,
                     executor: str, registered: Sequence[str]) -> Path:
    """The single, self-contained ``report.html`` of ``sensorplan reproduce``."""
    missing = {k: v for k, v in DISSERTATION_STUDIES.items() if k not in set(registered)}
    claims = [c for s in summaries for c in s.get("claims", [])]
    overview = "".join(
        f"<tr><td><a href='#{html.escape(s['study'])}'>{html.escape(s['study'])}</a></td><td class=num>{s['points']}</td>"
        f"<td class=num>{s['replicates']}</td><td class=num>{s['rows_ok']}</td><td class=num>{s['rows_failed']}</td>"
        f"<td class=num>{_fmt(s['wall_time_s'])}</td><td>{_tally(s['claims'])}</td>"
        f"</tr>" for s in summaries)
    crashed = "".join(f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>" for k, v in errors.items())
    absent = "".join(f"<li><code>{html.escape(k)}</code> &mdash; {html.escape(v)}</li>" for k, v in missing.items())
    body = f"""<p>Generated {time.strftime('%Y-%m-%d %H:%M:%S %Z')} by <code>sensorplan reproduce
{'--quick' if quick else ''}</code> ({html.escape(executor)}); total wall time {_fmt(wall_time_s)} s.
{len(summaries)} studies ran; claims: {_tally(claims)}.
{'At the quick size most claims have too few replicates to be decided: the stored full-size verdicts are in the '
 'README and docs/results.md of the repository.' if quick else ''}</p>
{_EXPLAINED}
{f'<h2>Not implemented yet</h2><ul>{absent}</ul>' if absent else ''}
{f'<h2 class=refuted>Studies that failed to run</h2><ul>{crashed}</ul>' if crashed else ''}
<h2>Overview</h2>
<table><tr><th>study</th><th>points</th><th>replicates</th><th>rows ok</th><th>rows failed</th><th>wall time (s)</th>
<th>claims</th></tr>{overview}</table>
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
