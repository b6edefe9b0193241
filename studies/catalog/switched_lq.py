"""Study ``switched-lq``: how far the dissertation's SDRE (6.19)-(6.20), bonmin and the
convex relaxation are from the exact switched-LQR optimum.

Over the horizon ``N`` and random 2-D switched LQ instances (2-3 modes,
:func:`sensorplan.models.switched.random_switched_lq`, one instance per
replicate seed; ``problem = "random"``), random 3-D instances (``problem =
"random-3d"``, same generator with ``n = 3``; the exact solver certifies them to
``(upper - lower) / upper <= N * 1e-10`` by the sphere branch and bound of
:mod:`sensorplan.solvers.switched.pruning`; no bonmin) and the hybrid power system of Section 6.3
at the same horizons (``problem = "chapter6"``, deterministic: its replicates repeat
the row, its states and modes are stored for the Fig. 6.2 panel, and it skips bonmin)
each point solves the problem exactly
(:func:`sensorplan.solvers.switched.exact.solve_exact`, certified bounds), by SDRE
forward-backward sweeps, by the convex MIQP in bonmin (at most ``MINLP_NODE_LIMIT``
branch-and-bound nodes, a limit that binds at the same node on every machine, so rows do
not depend on the machine's speed; ``minlp_time_limit_s`` is only a safety net; only up to
``MINLP_MAX_N``) and by its convex
relaxation, and records relative gaps ``(cost - exact) / exact`` and solve
times. 3-D instances stop at N = 20 (``exclude``): there the exact solver
certifies every instance measured in seconds (at most ~20 s), while at N = 30 some
value functions have tens of thousands of pieces and take many minutes
(benchmarks/README.md); 4-D is left to benchmarks/bench_switched_lqr.py.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from sensorplan.models.switched import chapter6_example, random_switched_lq
from sensorplan.studies import claims
from sensorplan.studies.store import load_arrays
from sensorplan.studies.study import Study

MISS_TOL = 1e-6  # relative gap counted as "missed the optimum"
MINLP_MAX_N = 10
#: The hardest instance of the stored runs needs ~6 000 nodes (~60 CPU s); a 60-s time limit made it flip
#: between SUCCESS and LIMIT_EXCEEDED from one run to the next.
MINLP_NODE_LIMIT = 10_000


def instance(point, seed):
    """The switched LQ problem of a row: a random instance of the seed, or the Section 6.3 example."""
    N = int(point["horizon"])
    kind = point.get("problem", "random")
    if kind == "chapter6":
        return chapter6_example(N=N)
    n_states = 3 if kind == "random-3d" else int(point["n_states"])
    return random_switched_lq(np.random.SeedSequence(seed), n_states=n_states, N=N)


def run(point, seed):
    """One instance at horizon ``point["horizon"]``: costs, gaps and times of every method."""
    from sensorplan.models.errors import SolverError
    from sensorplan.solvers.switched.shooting import solve_minlp, solve_relaxed
    from sensorplan.solvers.switched.sdre import solve_sdre
    from sensorplan.solvers.switched.exact import solve_exact

    N = int(point["horizon"])
    example = point.get("problem", "random") == "chapter6"
    problem = instance(point, seed)
    exact = solve_exact(problem)
    sdre = solve_sdre(problem)
    relaxed = solve_relaxed(problem, upper_bound=sdre.cost)
    row = {
        "n_modes": problem.n_modes,
        "exact_cost": exact.cost, "exact_lower_bound": exact.lower_bound,
        "exact_upper_bound": exact.upper_bound, "exact_time_s": exact.solve_time_s,
        "exact_certificate": exact.certificate, "max_set_size": exact.max_set_size,
        "sdre_cost": sdre.cost, "sdre_gap": (sdre.cost - exact.cost) / exact.cost,
        "sdre_status": sdre.status, "sdre_time_s": sdre.solve_time_s,
        "sdre_same_modes": bool(np.array_equal(sdre.modes, exact.modes)),
        "relaxed_lower_bound": relaxed.lower_bound,
        "relaxed_gap": (relaxed.lower_bound - exact.cost) / exact.cost, "relaxed_time_s": relaxed.solve_time_s,
        "minlp_cost": float("nan"), "minlp_gap": float("nan"), "minlp_time_s": float("nan"),
        "minlp_status": "skipped",
    }
    if N <= MINLP_MAX_N and point.get("problem", "random") == "random":  # bonmin: 30 s on the example at N = 10
        try:
            minlp = solve_minlp(problem, time_limit_s=float(point.get("minlp_time_limit_s", 600.0)),
                                upper_bound=sdre.cost, node_limit=MINLP_NODE_LIMIT)
            row.update(minlp_cost=minlp.cost, minlp_gap=(minlp.cost - exact.cost) / exact.cost,
                       minlp_time_s=minlp.solve_time_s, minlp_status=minlp.status)
        except SolverError as exc:
            row["minlp_status"] = exc.status
    if example:
        row["arrays"] = {"exact_x": exact.x, "exact_modes": exact.modes, "sdre_x": sdre.x, "sdre_modes": sdre.modes}
    return row


def _random_rows(results: pd.DataFrame) -> pd.DataFrame:
    """The rows of random instances (the claims are about them)."""
    return results[results["problem"] == "random"] if "problem" in results else results


def _on_random(condition):
    """``condition`` per row of a random instance (NaN on the Section 6.3 example's rows)."""
    def flags(rows: pd.DataFrame):
        values = condition(rows).astype(float)
        return values.where(rows["problem"] == "random") if "problem" in rows else values
    flags.__doc__ = condition.__doc__
    return flags


def _sdre_missed(rows: pd.DataFrame):
    return rows["sdre_gap"].astype(float) > MISS_TOL


def _minlp_at_optimum(rows: pd.DataFrame):
    """At the optimum, per attempted MINLP run (NaN where it was skipped: N > MINLP_MAX_N)."""
    hit = (rows["minlp_status"].astype(str) == "SUCCESS") & (rows["minlp_gap"].astype(float).abs() <= MISS_TOL)
    return hit.astype(float).where(rows["minlp_status"].astype(str) != "skipped")


def _relaxation_below(rows: pd.DataFrame):
    return rows["relaxed_gap"].astype(float) <= 1e-9


def _plots(results: pd.DataFrame, figures_dir) -> list:
    """Gaps of the random instances against N, and the stored chapter-6 row of the longest horizon (Fig. 6.2)."""
    from sensorplan.studies.figures_switched import plot_gaps, plot_switched_states

    figures_dir = Path(figures_dir)
    paths = []
    example = results[results["problem"] == "chapter6"] if "problem" in results else results.iloc[:0]
    if len(example):
        row = example.loc[example["horizon"].astype(int).idxmax()]
        arrays = load_arrays(figures_dir.parent, row["param_hash"])
        title = (f"Exact switched-LQR optimum, N = {int(row['horizon'])}: J* = {row['exact_cost']:.4f} "
                 f"(cf. Fig. 6.2, N = 100)\nSDRE (grey) J = {row['sdre_cost']:.4f}")
        paths.append(plot_switched_states(arrays["exact_x"], arrays["exact_modes"],
                                          figures_dir / "switched_lq_states.png", title,
                                          reference=(arrays["sdre_x"], arrays["sdre_modes"])))
    random_rows = _random_rows(results)
    if len(random_rows):
        paths.append(plot_gaps(random_rows, figures_dir / "switched_lq_gaps.png"))
    return paths


STUDY = Study(
    name="switched-lq",
    description=("Random 2-D switched LQ instances (2-3 modes) and the Section 6.3 example over the horizon N: "
                 "relative cost gap of the "
                 "dissertation's SDRE (6.19)-(6.20), bonmin on the convex MIQP and its relaxation to the exact "
                 "switched-Riccati optimum, and the solve time of each."),
    grid={"problem": ["random", "random-3d", "chapter6"], "horizon": [5, 10, 20, 30],  # 2-D N = 40: sets of thousands
          "n_states": [2]},
    quick_grid={"problem": ["random", "chapter6"], "horizon": [20], "n_states": [2]},  # no MINLP: seconds
    exclude=({"problem": "random-3d", "horizon": 30},),
    run=run,
    replicates=20,
    quick_replicates=20,
    claims=(
        claims.fraction(_on_random(_sdre_missed), "the SDRE (6.19)-(6.20) attains the switched LQ optimum: it misses it "
                        f"(relative gap > {MISS_TOL:g}) on at most 5% of random instances", "Section 6.3, Fig. 6.2",
                        id="sdre-attains-optimum", at_most=0.05, min_n=20,
                        statistic="share of instances where the SDRE misses the exact optimum"),
        claims.fraction(_on_random(_minlp_at_optimum), "bonmin on the convex MIQP reaches the exact optimum (at least 90% of "
                        f"the instances with N <= {MINLP_MAX_N}; reaching the node limit counts against it)", "ours",
                        id="minlp-attains-optimum", at_least=0.9, min_n=20,
                        statistic="share of MINLP runs at the exact optimum"),
        claims.fraction(_on_random(_relaxation_below), "the convex relaxation is a lower bound of the exact optimum (at least "
                        "90% of instances)", "ours", id="relaxation-lower-bound", at_least=0.9, min_n=20,
                        statistic="share of instances with relaxed bound <= exact optimum"),
        claims.fraction(_sdre_missed, "the SDRE (6.19)-(6.20) attains the switched LQ optimum on random 3-D "
                        f"instances too: it misses the certified optimum (relative gap > {MISS_TOL:g}) on at most 5%",
                        "Section 6.3", id="sdre-attains-optimum-3d", at_most=0.05, where={"problem": "random-3d"},
                        min_n=20, statistic="share of 3-D instances where the SDRE misses the certified optimum"),
        claims.mean(("sdre_gap", {"problem": "random-3d"}), "the SDRE's mean relative gap to the certified "
                    f"optimum on random 3-D instances is below {MISS_TOL:g}", "Section 6.3", id="sdre-gap-3d",
                    below=MISS_TOL, interval="bootstrap", min_n=20),
    ),
    plots=(_plots,),
    seed_ignores=("problem",),  # a random instance depends on (horizon, n_states, replicate) only
)
