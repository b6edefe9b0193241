"""The stored run (``docs/results``): assembled from two seeds, rendered as the README table and ``docs/results.md``.

``docs/make_results.py`` runs every study at its stored size at two seeds and calls
:func:`assemble` and :func:`write`; ``sensorplan results [--write | --check]`` regenerates (or checks)
the README table and ``docs/results.md`` from the stored summaries alone.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping, Sequence

from sensorplan.studies.format import number, plain

BEGIN = "<!-- results table: generated from docs/results by `sensorplan results --write`; do not edit -->"
END = "<!-- end of results table -->"

# The plot functions of each study whose figures the results page shows (stored beside its summary.json).
SHOWN_FIGURES = {
    "camera-ekl-map": ("plot_map",),
    "camera-intruder": ("plot_rms",),
    "hybrid-adp": ("plot_costs",),
    "ip-narrow-passage": ("plot_paths",),
    "ip-roadmap": ("plot_bound",),
    "ip-stability": ("plot_histories",),
    "mc-variance": ("plot_variance",),
    "switched-lq": ("_plots",),
    "treasure-hunt": ("plot_table", "plot_paths"),
    "visibility-sweep": ("plot_sweep",),
}


def assemble(runs: Mapping[int, Mapping[str, dict]], seeds: Sequence[int]) -> dict:
    """Per study: the first seed's summary, with every claim's verdict at each seed and the seed-fragile ids."""
    stored = {}
    first = seeds[0]
    for name, summary in runs[first].items():
        verdicts = {seed: {c["id"]: c["verdict"] for c in runs[seed][name]["claims"]} for seed in seeds}
        claims = []
        for claim in summary["claims"]:
            by_seed = {str(runs[seed][name]["base_seed"]): verdicts[seed].get(claim["id"], "inconclusive")
                       for seed in seeds}
            claims.append({**claim, "verdicts_by_seed": by_seed, "seed_fragile": len(set(by_seed.values())) > 1})
        stored[name] = {**summary, "claims": claims,
                        "seed_fragile": [c["id"] for c in claims if c["seed_fragile"]],
                        "seeds": {str(runs[seed][name]["base_seed"]): {
                            "wall_time_s": runs[seed][name]["wall_time_s"], "rows_ok": runs[seed][name]["rows_ok"],
                            "rows_failed": runs[seed][name]["rows_failed"],
                            "decided": decided(runs[seed][name]["claims"])} for seed in seeds}}
    return stored


VERDICTS = ("reproduced", "refuted", "inconclusive")


def tally(claims: Sequence[dict]) -> dict:
    """How many of the top-level claims (families' cells left out) have each verdict."""
    top = [c for c in claims if not c.get("family")]
    return {verdict: sum(c["verdict"] == verdict for c in top) for verdict in VERDICTS}


def decided(claims: Sequence[dict]) -> int:
    """How many of the (top-level) claims a run decided (reproduced or refuted)."""
    counts = tally(claims)
    return counts["reproduced"] + counts["refuted"]


def load(store: Path) -> dict:
    """The stored summaries (by study) and ``run.json`` of a stored run."""
    store = Path(store)
    summaries = {p.parent.name: json.loads(p.read_text()) for p in sorted(store.glob("*/summary.json"))}
    meta = json.loads((store / "run.json").read_text()) if (store / "run.json").is_file() else {}
    return {"summaries": summaries, "run": meta}


def stored_verdicts(store: Path) -> dict:
    """``{study: {claim id: set of verdicts at the stored seeds}}``."""
    return {name: {c["id"]: set(c.get("verdicts_by_seed", {"": c["verdict"]}).values()) for c in s["claims"]}
            for name, s in load(store)["summaries"].items()}


def _verdict(claim: dict) -> str:
    seeds = claim.get("verdicts_by_seed") or {}
    if claim.get("seed_fragile"):
        return "seed-fragile: " + ", ".join(f"{v} (seed {s})" for s, v in seeds.items())
    word = claim["verdict"]
    return f"**{word}**" if word == "refuted" else word


def _estimate(claim: dict) -> str:
    details = claim.get("details") or {}
    if "cells" in details and claim.get("value") is None:
        return (f"{details['cells']} cells (Holm): {len(details.get('cells_reproduced', []))} reproduced, "
                f"{len(details.get('cells_refuted', []))} refuted")
    lo, hi = claim["ci95"]
    unit = f" {claim['unit']}" if claim.get("unit") and claim["unit"] not in ("share",) else ""
    return f"{number(claim['value'])}{unit} [{number(lo)}, {number(hi)}], n = {claim['n']}"


def _size(summary: dict) -> str:
    return "full" if summary.get("size") == "full" else "reduced"


def readme_table(store: Path) -> str:
    """The README's results table (top-level claims of every stored study)."""
    data = load(store)
    run = data["run"]
    lines = [BEGIN, "",
             f"Stored run of {run.get('date', '?')}, seeds {', '.join(map(str, run.get('seeds', [])))} "
             f"(`{run.get('command', '?')}`; sizes, wall times and every cell in `docs/results.md`). "
             "Verdicts come from each claim's declared interval: reproduced / refuted / inconclusive.", "",
             "| study (size) | source | claim | verdict | estimate [95% CI] |", "|---|---|---|---|---|"]
    for name, summary in data["summaries"].items():
        for claim in summary["claims"]:
            if claim.get("family"):
                continue
            lines.append(f"| {name} ({_size(summary)}) | {_cell(claim['source'])} | {_cell(plain(claim['claim']))} | "
                         f"{_verdict(claim)} | {_estimate(claim)} |")
    lines += ["", END]
    return "\n".join(lines)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def results_page(store: Path) -> str:
    """``docs/results.md``: how the stored run was made, its sizes and wall times, every claim and cell."""
    data = load(store)
    run = data["run"]
    versions = run.get("versions", {})
    out = ["# Stored results", "",
           "Generated from `docs/results/*/summary.json` by `sensorplan results --write`; do not edit.", "",
           f"- command: `{run.get('command', '?')}` (from the repository root)",
           f"- date: {run.get('date', '?')}; seeds (offsets added to each study's base seed): "
           f"{', '.join(map(str, run.get('seeds', [])))}",
           f"- compute time (sum of the rows' times): {number(run.get('wall_time_s'))} s for the slower seed, "
           f"{number(run.get('cpu_time_s'))} s for both; the seeds ran side by side, one process each, on a 2-core "
           "machine shared with other jobs",
           "- versions: " + ", ".join(f"{k} {v}" for k, v in versions.items() if k != "platform"),
           f"- platform: {versions.get('platform', '?')}", "",
           "A claim is decided by its declared interval only (`sensorplan.studies.claims`): reproduced when the "
           "whole interval lies on the claim's side of its margin, refuted when it lies wholly on the other "
           "side, inconclusive otherwise or when n is below the claim's minimum. A family of cells "
           "(per grid cell) is judged with Holm's correction. A claim whose verdict differs between the two "
           "seeds is **seed-fragile**. *Detectable effect* is the half-width of the interval: the distance "
           "from the margin that the stored size could just decide.", ""]
    fragile = [f"{name}: {cid}" for name, s in data["summaries"].items() for cid in s.get("seed_fragile", [])]
    out += ["## Seed-fragile claims", "", *(f"- {f}" for f in fragile)] if fragile else \
        ["## Seed-fragile claims", "", "None."]
    out += ["", "## Sizes and wall times", "",
            "| study | size | rows ok / failed per seed | compute time per seed (s) | claims decided per seed |",
            "|---|---|---|---|---|"]
    for name, s in data["summaries"].items():
        seeds = s.get("seeds", {})
        size = "full" if s.get("size") == "full" else f"reduced (`{s.get('size_file')}`), to be refreshed at full size"
        if any(v["rows_ok"] + v["rows_failed"] < s["rows_planned"] for v in seeds.values()):
            size += "; the run was stopped before every row was computed"
        ok = ", ".join(f"{v['rows_ok']} / {v['rows_failed']}" for v in seeds.values())
        out.append(f"| {name} | {size} | {ok} of {s['rows_planned']} | "
                   f"{', '.join(number(v['wall_time_s']) for v in seeds.values())} | "
                   f"{', '.join(str(v['decided']) for v in seeds.values())} of "
                   f"{sum(1 for c in s['claims'] if not c.get('family'))} |")
    for name, s in data["summaries"].items():
        out += ["", f"## {name}", "", plain(s.get("description", "")), "",
                "Grid: " + "; ".join(f"{k} = {', '.join(number(v) for v in vs)}" for k, vs in s["grid"].items())
                + f"; {s['replicates']} replicates ({s['rows_planned']} rows per seed).", "",
                "| claim | source | verdict | estimate [95% CI] | margin | interval | detectable effect | failed rows |",
                "|---|---|---|---|---|---|---|---|"]
        for c in s["claims"]:
            label = plain(c["claim"]) if not c.get("family") else "&nbsp;&nbsp;cell: " + c["id"].split("/", 1)[1]
            out.append(f"| {_cell(label)} | {_cell(c['source'])} | {_verdict(c)} | {_estimate(c)} | "
                       f"{c['direction']} {_margin(c['margin'])} | {c['interval']} | "
                       f"{number(c.get('detectable_effect'))} | {c.get('failed_rows', 0)} |")
        for figure in s.get("figures", []):
            out += ["", f"![{name}](results/{name}/{figure})"]
    return "\n".join(out) + "\n"


def _margin(margin) -> str:
    return f"[{number(margin[0])}, {number(margin[1])}]" if isinstance(margin, list) else number(margin)


def replace_table(readme: str, table: str) -> str:
    """``readme`` with its generated results table replaced (appended under a heading when absent)."""
    if BEGIN in readme and END in readme:
        head, rest = readme.split(BEGIN, 1)
        return head + table + rest.split(END, 1)[1]
    return readme.rstrip("\n") + "\n\n## What reproduces\n\n" + table + "\n"


def current_table(readme: str) -> str | None:
    if BEGIN not in readme or END not in readme:
        return None
    return BEGIN + readme.split(BEGIN, 1)[1].split(END, 1)[0] + END


def write(readme: Path, page: Path, store: Path) -> None:
    """Rewrite the README's results table and ``docs/results.md`` from the stored summaries."""
    readme.write_text(replace_table(readme.read_text(), readme_table(store)))
    page.write_text(results_page(store))
