"""Profile one full-size grid point per study (cProfile) and estimate the full-size wall time.

    python benchmarks/profile_studies.py [--only NAME ...] [--top 12] [--pick NAME=INDEX ...]

For each study the script builds the full-size plan, runs one task (the
``--pick`` index, default the middle task) under cProfile with single-threaded
BLAS, and prints the functions with the largest own time (``tottime``) and the
largest cumulative time, each as a share of the point's wall time. The
full-size estimate is ``rows x measured seconds per row``: an estimate, since
the rows of a grid differ in cost.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time

from sensorplan.studies import engine
from sensorplan.studies.blas import single_threaded_blas


def time_task(study, task) -> dict:
    start = time.perf_counter()
    record = engine.execute(study.name, study.run, task.point, task.seed)
    return {"status": record["status"], "error": record.get("error"), "wall_s": time.perf_counter() - start,
            "own": [], "cumulative": []}


def profile_task(study, task, top: int) -> dict:
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    record = engine.execute(study.name, study.run, task.point, task.seed)
    profiler.disable()
    wall = time.perf_counter() - start
    stats = pstats.Stats(profiler)
    total = sum(v[2] for v in stats.stats.values()) or 1.0

    def rows(index: int):
        ranked = sorted(stats.stats.items(), key=lambda kv: kv[1][index], reverse=True)[:top]
        return [(f"{pstats.func_std_string(func)}", value[index], value[index] / wall) for func, value in ranked]

    return {"status": record["status"], "error": record.get("error"), "wall_s": wall, "profiled_total_s": total,
            "own": rows(2), "cumulative": rows(3)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+")
    parser.add_argument("--top", type=int, default=12)
    parser.add_argument("--pick", nargs="*", default=[], help="NAME=INDEX of the task to profile")
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--no-profile", action="store_true", help="wall time only (cProfile inflates Python-heavy code)")
    parser.add_argument("--rows", type=int, default=1, help="consecutive tasks from the picked one (rows 2.. show "
                        "the cost once per-process caches are warm)")
    args = parser.parse_args(argv)
    single_threaded_blas()
    picks = dict(item.split("=") for item in args.pick)
    results = {}
    for name, study in engine.catalog().items():
        if args.only and name not in args.only:
            continue
        plan = engine.make_plan(study)
        index = int(picks.get(name, len(plan.tasks) // 2))
        for offset in range(args.rows):
            task = plan.tasks[index + offset]
            result = time_task(study, task) if args.no_profile else profile_task(study, task, args.top)
            result.update(rows=len(plan.tasks), point=task.point,
                          estimate_serial_s=result["wall_s"] * len(plan.tasks))
            results[f"{name}#{index + offset}"] = result
            print(f"\n### {name}: task {index + offset} {task.point} -> {result['status']} {result['error'] or ''}")
            print(f"one row {result['wall_s']:.2f} s; {len(plan.tasks)} rows -> estimated serial "
                  f"{result['estimate_serial_s']:.0f} s, 2 workers ~{result['estimate_serial_s'] / 2:.0f} s",
                  flush=True)
            for title, key in (("own time", "own"), ("cumulative", "cumulative")):
                if result[key]:
                    print(f"  top by {title}:")
                for func, seconds, share in result[key]:
                    print(f"    {share:6.1%} {seconds:8.3f} s  {func}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(results, handle, indent=1, default=str)


if __name__ == "__main__":
    main()
