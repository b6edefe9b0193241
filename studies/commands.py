"""``sensorplan study list|run|report`` and ``sensorplan reproduce``.

Every check of the user's input (study name, ``--set``, ``--config``,
``--seed``, ``--workers``, ``--scheduler``, ``--out``) happens before the
output folder is created; a bad input is one line on stderr and exit 2.
"""
from __future__ import annotations

import contextlib
import time
from pathlib import Path

from sensorplan.models.errors import CheckFailed, InputError, RowsFailed
from sensorplan.studies import boundary

# The engine (numpy, pandas, dask) is imported by the handlers, not here: every
# `sensorplan` command builds this parser, and most never run a study.


def add_parsers(commands, add_json) -> None:
    study = commands.add_parser("study", help="run, list and report parameter-sweep studies")
    sub = study.add_subparsers(dest="study_command", metavar="ACTION", required=True)

    listing = sub.add_parser("list", help="list the registered studies")
    add_json(listing)
    listing.set_defaults(handler=list_studies)

    run = sub.add_parser("run", help="run (or resume) one study's sweep",
                         description="Run a study: a catalog NAME or a path to your own study file (.py).")
    run.add_argument("name", metavar="NAME", help="registered study name, or path/to/study.py")
    run.add_argument("--set", dest="set_items", action="append", default=[], metavar="KEY=V1,V2,...",
                     help="replace a grid axis (or replicates=N); repeatable")
    run.add_argument("--config", metavar="FILE", help="TOML/YAML/JSON file: grid = {axis = [...]}, replicates, seed")
    run.add_argument("--replicates", type=boundary.replicates, metavar="N", help="replicates per grid point")
    run.add_argument("--out", metavar="DIR", help="output folder (default results/NAME)")
    run.add_argument("--no-resume", dest="resume", action="store_false",
                     help="discard the stored rows of this study and start again")
    run.add_argument("--retry-failed", action="store_true", help="recompute the rows stored as failed")
    _add_common(run)
    add_json(run)
    run.set_defaults(handler=run_study)

    show = sub.add_parser("report", help="re-evaluate claims, redraw figures and write report.html of a stored run")
    show.add_argument("name", metavar="NAME", help="registered study name, or path/to/study.py")
    show.add_argument("--out", metavar="DIR", required=True, help="the study's output folder")
    add_json(show)
    show.set_defaults(handler=report_study)

    stored = commands.add_parser("results", help="the README's results table and docs/results.md from the stored run",
                                 description="Render the stored run (docs/results/*/summary.json, written by "
                                             "`python docs/make_results.py`) as the README's results table and "
                                             "docs/results.md.")
    stored.add_argument("--store", metavar="DIR", default="docs/results", help="the stored run (default docs/results)")
    stored.add_argument("--readme", metavar="FILE", default="README.md", help="README to update (default README.md)")
    stored.add_argument("--page", metavar="FILE", default="docs/results.md",
                        help="results page to write (default docs/results.md)")
    action = stored.add_mutually_exclusive_group()
    action.add_argument("--write", action="store_true", help="rewrite the README table and the results page")
    action.add_argument("--check", action="store_true",
                        help="exit 1 when the README table differs from the stored run's")
    add_json(stored)
    stored.set_defaults(handler=stored_results)

    reproduce = commands.add_parser("reproduce", help="run every registered study and write one report")
    reproduce.add_argument("--out", metavar="DIR", default="results", help="output folder (default results)")
    reproduce.add_argument("--only", nargs="+", metavar="NAME", help="run only these registered studies")
    _add_common(reproduce)
    add_json(reproduce)
    reproduce.set_defaults(handler=reproduce_all)


def _add_common(parser) -> None:
    parser.add_argument("--quick", action="store_true", help="the small quick grid")
    parser.add_argument("--seed", type=boundary.seed, metavar="S", help="offset added to the study's base seed")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=boundary.workers, metavar="N",
                       help="start a local Dask cluster of N worker processes")
    where.add_argument("--scheduler", metavar="ADDRESS", help="submit to this Dask scheduler (tcp://host:port)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--strict", action="store_true", help="exit 1 when a claim is not reproduced")


# ------------------------------------------------------------ handlers


def list_studies(args) -> dict:
    from sensorplan.studies import engine, report

    studies, broken = engine.discover()
    rows = []
    for name, study in studies.items():
        try:
            full, quick = engine.make_plan(study), engine.make_plan(study, quick=True)
        except InputError as exc:
            broken[name] = f"invalid definition: {exc}"
            continue
        rows.append({"name": name, "description": study.description, "points": full.n_points,
                     "replicates": full.replicates, "quick_points": quick.n_points,
                     "quick_replicates": quick.replicates, "axes": list(full.grid)})
    missing = [k for k in report.DISSERTATION_STUDIES if k not in studies]
    lines = [f"{r['name']:22s} {r['points']:6d} points x {r['replicates']} (quick {r['quick_points']} x "
             f"{r['quick_replicates']})  {_first_words(r['description'])}" for r in rows]
    lines.extend(f"BROKEN module {name}: {error}" for name, error in broken.items())
    lines.append("not implemented yet: " + (", ".join(missing) if missing else "none"))
    return {"studies": rows, "broken": broken, "not_implemented": missing, "text": "\n".join(lines)}


def run_study(args) -> dict:
    from sensorplan.studies import engine, report

    from sensorplan.studies import cluster

    if args.scheduler:
        cluster.parse_address(args.scheduler)
    study = engine.load_study(args.name)
    plan = engine.make_plan(study, quick=args.quick, set_items=args.set_items, config=args.config,
                            seed=args.seed, replicates=args.replicates)
    out = Path(args.out) if args.out else Path("results") / study.name
    engine.check_out(out, study.name)
    client = engine.connect(args.workers, args.scheduler)
    try:
        outcome = engine.run_plan(plan, out, client=client, resume=args.resume,
                                  retry_failed=args.retry_failed, quiet=args.quiet)
    finally:
        engine.close(client)
    with _writing(outcome.out):
        summary, _ = report.write_study_report(study, plan.describe(), outcome.frame, outcome.wall_time_s,
                                               outcome.out)
    result = {**_brief(summary), "out": str(outcome.out), "computed": outcome.computed,
              "resumed": outcome.skipped, "text": _text(summary, outcome)}
    _finish(args, [summary], result)
    return result


def report_study(args) -> dict:
    from sensorplan.studies import engine, report
    from sensorplan.studies.store import FILENAME

    study = engine.load_study(args.name)
    from sensorplan.models.validation import path_name

    out = Path(path_name("--out", args.out))
    if not (out / FILENAME).is_file() and (out / study.name / FILENAME).is_file():
        out = out / study.name  # the folder of `sensorplan reproduce --out DIR`
    with _writing(out):
        plan, wall, frame = engine.reload_last_run(study, out)
        summary, path = report.write_study_report(study, plan, frame, wall, out)
    lines = [f"{study.name}: {summary['rows_stored']}/{summary['rows_planned']} rows stored "
             f"({summary['rows_failed']} failed)", *_claim_lines(summary["claims"]), f"wrote {path}"]
    return {**_brief(summary), "report": str(path), "text": "\n".join(lines)}


def reproduce_all(args) -> dict:
    from sensorplan.studies import engine, report
    from sensorplan.studies.progress import Reproduction

    start = time.perf_counter()
    from sensorplan.models.validation import path_name

    out = Path(path_name("--out", args.out))
    if out.exists() and not out.is_dir():
        raise InputError("--out", f"{out} exists and is not a folder")
    registered = engine.study_names()
    unknown = [n for n in args.only or () if n not in registered]
    if unknown:
        raise InputError("--only", f"unknown study {unknown[0]!r}; registered: {', '.join(registered)}")
    studies, broken = engine.discover(args.only)
    plans, errors = {}, {f"module {name}": error for name, error in broken.items()}
    for name, study in studies.items():
        try:
            plans[name] = engine.make_plan(study, quick=args.quick, seed=args.seed)
            engine.check_out(out / name, name)
        except InputError as exc:
            errors[name] = f"not run: {exc}"
    client = engine.connect(args.workers, args.scheduler)
    executor = ("serial" if client is None else
                f"Dask LocalCluster, {args.workers} workers" if args.workers else f"Dask scheduler {args.scheduler}")
    summaries = []
    overall = Reproduction({name: len(plan.tasks) for name, plan in plans.items()})
    try:
        _mkdir(out)
        jobs = [(plan, out / name) for name, plan in plans.items()]
        for outcome in engine.run_plans(jobs, client=client, quiet=args.quiet, overall=overall):
            study = outcome.plan.study
            try:
                summary, _ = report.write_study_report(study, outcome.plan.describe(), outcome.frame,
                                                       outcome.wall_time_s, outcome.out)
                summaries.append(summary)
            except Exception as exc:  # noqa: BLE001 - one broken report must not hide the others
                errors[study.name] = engine.describe_traceback(exc, frames=1).strip().replace('\n', ' | ')
    finally:
        engine.close(client)
    wall = time.perf_counter() - start
    path = report.reproduce_report(out, summaries, errors, wall, args.quick, executor, registered)
    claims = [c for s in summaries for c in s["claims"]]
    missing = [k for k in report.DISSERTATION_STUDIES if k not in registered]
    lines = [f"ran {len(summaries)} studies in {wall:.1f} s ({executor}); {_tally(claims)}"]
    for s in summaries:
        lines.append(f"{s['study']}: {s['rows_ok']} ok, {s['rows_failed']} failed")
        lines.extend(_claim_lines(s["claims"]))
    lines.extend(f"{k}: FAILED TO RUN: {v}" for k, v in errors.items())
    lines.append("not implemented yet (no results reported): " + (", ".join(missing) if missing else "none"))
    lines.append(f"wrote {path}")
    result = {"report": str(path), "wall_time_s": wall, "studies": [_brief(s) for s in summaries],
              "failed_to_run": errors, "not_implemented": missing, "text": "\n".join(lines)}
    _finish(args, summaries, result)
    return result


def stored_results(args) -> dict:
    from sensorplan.studies import results

    store, readme, page = Path(args.store), Path(args.readme), Path(args.page)
    if not (store / "run.json").is_file():
        raise InputError("--store", f"{store} holds no stored run (no run.json); run `python docs/make_results.py`")
    table = results.readme_table(store)
    if args.write:
        if not readme.is_file():
            raise InputError("--readme", f"no such file: {readme}")
        results.write(readme, page, store)
    out = {"table": table, "text": table}
    if args.check:
        current = results.current_table(readme.read_text()) if readme.is_file() else None
        out["matches"] = current == table
        if not out["matches"]:
            out["text"] = f"{readme}: the results table differs from the stored run; run `sensorplan results --write`"
            raise CheckFailed(out)
    return out


# ------------------------------------------------------------ helpers


@contextlib.contextmanager
def _writing(out: Path):
    """Tables, figures and reports: a folder that cannot be written is one line naming ``--out``."""
    try:
        yield
    except OSError as exc:
        where = exc.filename or out
        raise InputError("--out", f"cannot write {where}: {exc.strerror or exc}; the rows in "
                                  "results.sqlite are intact: rerun `sensorplan study report` when it is fixed") from None


def _mkdir(path: Path) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError("--out", f"cannot create {path}: {exc.strerror or exc}") from None


def _first_words(text: str, width: int = 72) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[:width - 3].rsplit(" ", 1)[0] + "..."


def _brief(summary: dict) -> dict:
    keys = ("study", "points", "replicates", "rows_planned", "rows_stored", "rows_ok", "rows_failed",
            "wall_time_s", "claims", "figures")
    return {k: summary.get(k) for k in keys}


def _claim_lines(claims) -> list[str]:
    """One line per claim (cells indented under their family), verdicts from the claim protocol."""
    from sensorplan.studies.format import number
    from sensorplan.studies.results import decided

    top = sum(1 for c in claims if not c.get("family"))
    lines = [f"  {decided(claims)} of {top} claims decided at this size"]
    for c in claims:
        indent = "      " if c.get("family") else "  "
        lo, hi = c["ci95"]
        estimate = (f"{c['statistic']} = {number(c['value'])}, {100 * (1 - c['alpha']):g}% CI "
                    f"[{number(lo)}, {number(hi)}], n = {c['n']}" if c["value"] is not None
                    else c["details"].get("why", ""))
        lines.append(f"{indent}[{c['verdict']}] {c['id']} ({c['source']}): {estimate}")
    return lines


def _tally(claims) -> str:
    from sensorplan.studies import results

    counts = results.tally(claims)
    return f"{sum(counts.values())} claims: " + ", ".join(f"{k} {v}" for k, v in counts.items())


def _text(summary: dict, outcome) -> str:
    head = (f"{summary['study']}: {summary['points']} points x {summary['replicates']} replicates = "
            f"{summary['rows_planned']} rows; computed {outcome.computed}, resumed {outcome.skipped}, "
            f"failed {summary['rows_failed']}; {outcome.wall_time_s:.1f} s")
    tail = f"wrote {outcome.out}/results.sqlite, results.csv, results.parquet, summary.json, report.html"
    figures = f"figures: {len(summary['figures'])} in {outcome.out}/figures"
    errors = [f"figure failed: {e}" for e in summary.get("figure_errors", [])]
    return "\n".join([head, *_claim_lines(summary["claims"]), *errors, figures, tail])


def _finish(args, summaries, result) -> None:
    """Exit status 4 when rows failed (each named), else 1 under ``--strict`` when a claim is not reproduced."""
    failures = [f"{s['study']} {f['point']} replicate {f['replicate']}: {f['error']}"
                for s in summaries for f in s.get("failures", [])]
    if failures:
        raise RowsFailed(result, failures)
    claims = [c for s in summaries for c in s["claims"] if not c.get("family")]
    if getattr(args, "strict", False) and not all(c["reproduced"] for c in claims):
        raise CheckFailed(result)
