"""Regenerate the stored run in ``docs/results`` (the numbers behind the README's results table).

    python docs/make_results.py [--work DIR] [--jobs 2]

Runs every registered study at its stored size -- the full size, or the reduced size of
``docs/results/<study>/size.toml`` where the full size does not fit yet -- at two independent
seeds (``--seed 0`` and ``--seed 1`` of ``sensorplan study run``), each seed in its own process.
The rows go to ``--work`` (default ``results/stored-run``; a rerun resumes them), then each
study's claims are judged at both seeds and written to ``docs/results/<study>/summary.json``
(the first seed's summary, every claim's verdict at both seeds and the seed-fragile claims),
``docs/results/run.json`` (command, date, versions, wall times), the figures the results page
shows, ``docs/results.md`` and the README's results table (``sensorplan results --write``).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STORE = ROOT / "docs" / "results"
SEEDS = (0, 1)
COMMAND = "python docs/make_results.py --jobs 2"


def size_file(name: str) -> Path | None:
    path = STORE / name / "size.toml"
    return path if path.is_file() else None


def plans(seed: int) -> dict:
    """Every registered study's plan at its stored size and seed offset ``seed``."""
    from sensorplan.studies import engine

    return {name: engine.make_plan(study, config=str(size_file(name)) if size_file(name) else None, seed=seed)
            for name, study in engine.catalog().items()}


def run_seed(seed: int, work: str, only=None) -> None:
    """Compute (or resume) the rows of every study (or those in ``only``) at seed offset ``seed``."""
    from sensorplan.studies import engine

    for name, plan in plans(seed).items():
        if only and name not in only:
            continue
        outcome = engine.run_plan(plan, Path(work) / f"seed-{seed}" / name, quiet=True)
        print(f"seed {seed}: {name} {len(plan.tasks) - outcome.failed} ok of {len(plan.tasks)} rows, "
              f"{outcome.wall_time_s:.0f} s", flush=True)


def summarize_seed(seed: int, work: str) -> dict:
    """Judge every study's claims over its stored rows at seed offset ``seed`` (figures at the first seed
    only); summaries by study."""
    from sensorplan.studies import engine, report, results

    summaries = {}
    for name, plan in plans(seed).items():
        out = Path(work) / f"seed-{seed}" / name
        out.mkdir(parents=True, exist_ok=True)
        frame, _ = engine.stored_rows(plan, out)
        # the compute time of the stored rows (a resumed or interrupted run's own wall time is not)
        wall = float(frame["elapsed_s"].fillna(0).sum()) if len(frame) else 0.0
        shown = results.SHOWN_FIGURES.get(name, ()) if seed == SEEDS[0] else ()
        summary = report.summarize(plan.study, plan.describe(), frame, wall, out, figures=shown)
        config = size_file(name)
        summaries[name] = {**summary, "size": "reduced" if config else "full",
                           "size_file": str(config.relative_to(ROOT)) if config else None, "out": str(out)}
    return summaries


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", default="results/stored-run", help="folder of the rows (resumed on a rerun)")
    parser.add_argument("--jobs", type=int, default=2, help="processes (one seed each)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="compute the rows of these studies only")
    parser.add_argument("--no-run", dest="run", action="store_false",
                        help="compute nothing: judge and write what the work folder holds")
    args = parser.parse_args(argv)
    start = time.time()
    if args.run:
        with ProcessPoolExecutor(max_workers=max(1, min(args.jobs, len(SEEDS)))) as pool:
            list(pool.map(run_seed, SEEDS, [args.work] * len(SEEDS), [args.only] * len(SEEDS)))
        if args.only:
            return 0
    runs = {seed: summarize_seed(seed, args.work) for seed in SEEDS}

    from sensorplan.studies import report, results
    from sensorplan.studies.boundary import finite_json

    stored = results.assemble(runs, SEEDS)
    per_seed = [sum(s["wall_time_s"] or 0.0 for s in runs[seed].values()) for seed in SEEDS]
    meta = {"command": COMMAND, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "seeds": list(SEEDS),
            "wall_time_s": max(per_seed), "cpu_time_s": sum(per_seed), "versions": report.package_versions(),
            "studies": {name: {"size": s["size"], "size_file": s["size_file"],
                               "wall_time_s": {str(seed): runs[seed][name]["wall_time_s"] for seed in SEEDS}}
                        for name, s in stored.items()}}
    for name, summary in stored.items():
        folder = STORE / name
        folder.mkdir(parents=True, exist_ok=True)
        figures = []
        for figure in summary["figures"]:
            (folder / "figures").mkdir(exist_ok=True)
            shutil.copy(Path(summary["out"]) / figure, folder / figure)
            figures.append(figure)
        summary = {k: v for k, v in summary.items() if k not in ("out", "failures")} | {
            "figures": figures, "failures": summary.get("failures", [])[:10]}
        (folder / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    (STORE / "run.json").write_text(json.dumps(finite_json(meta), indent=2) + "\n")
    results.write(ROOT / "README.md", ROOT / "docs" / "results.md", STORE)
    print(f"stored run written to {STORE.relative_to(ROOT)} in {time.time() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
