"""Study ``hybrid-adp``: hybrid ADP (Section 6.2, App. B) on the chapter-6 switched LQ example and a nonlinear switched sensor.

Swept: learning rate (``eta = epsilon``), critic width, the learner variant and
the horizon; replicates are seeds. The ``problem`` axis adds the nonlinear
switched sensor (:mod:`sensorplan.models.switched_nonlinear`, N = 20), solved
by the descent cycle (:mod:`sensorplan.solvers.switched.adp.descent`, preset
``"descent"``) and judged against bonmin (the best multiple-shooting solution
over modes); it runs only at the first value of the other axes. ``variant = "default"`` is the toolkit default
(the settings of 6.3 with the exact solution of (6.23) as critic target, Adam
steps, a relative critic loss and networks anchored at the regulator's origin);
``"dissertation"`` is Appendix B as printed (bootstrapped DHP critic target, plain
gradient steps, one trajectory per cycle); ``"backward-adam"`` is the earlier
variant (exact (6.23) target, Adam, critic rate 1e-2 and the swept rate for the
actor, M = 400, absolute loss, plain networks). Each run measures the cost (6.17)
of the policy per cycle against the exact switched-LQR optimum
(:func:`sensorplan.solvers.switched.exact.solve_exact`), the cycles needed to come
within 1 %, the final gap, divergence, and the switching instants.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pandas as pd

from sensorplan.models.switched import chapter6_example
from sensorplan.solvers.switched.adp.hybrid import PRESETS, ADPOptions, hybrid_adp
from sensorplan.studies import claims
from sensorplan.studies.study import Study

MAX_CYCLES = 10
VARIANTS = tuple(name for name in PRESETS if name != "descent")  # descent: the sensor rows
PROBLEMS = ("chapter6", "sensor")
SENSOR_CYCLES = 40


@lru_cache(maxsize=8)
def reference(horizon: int):
    """Exact optimum of the chapter-6 example with horizon N: (cost, 1-based modes, states (N+1, n))."""
    from sensorplan.solvers.switched.exact import solve_exact

    sol = solve_exact(chapter6_example(N=horizon))
    return float(sol.cost), tuple(int(m) for m in sol.modes), sol.x


def switching_instants(modes) -> list:
    modes = np.asarray(modes)
    return [int(k) for k in np.flatnonzero(modes[1:] != modes[:-1]) + 1]


def instant_error(modes, optimal_modes) -> float:
    """Largest distance (steps) between matched switching instants; inf if their numbers differ."""
    a, b = switching_instants(modes), switching_instants(optimal_modes)
    if len(a) != len(b):
        return float("inf")
    return float(max((abs(i - j) for i, j in zip(a, b)), default=0))


def options_for(point) -> ADPOptions:
    quick = int(point["horizon"]) < 100
    size = dict(T=40, M=20, critic_hidden=(10, 10), actor_hidden=(6, 6), mode_hidden=(6,),
                n_init_samples=60, init_iterations=150, classifier_iterations=100) if quick else {}
    rate = float(point["learning_rate"])
    width = int(point["critic_width"])
    variant = dict(PRESETS[point["variant"]])
    rates = {"epsilon": rate} if "eta" in variant else {"eta": rate, "epsilon": rate}
    # JIT pays at full size (same compiled code for every seed: same seed, same numbers)
    return ADPOptions(**{**variant, **size, **rates, "critic_hidden": (width, width), "jit": not quick,
                         "max_cycles": int(point.get("max_cycles", MAX_CYCLES)), "tol": 0.0})


def run(point, seed) -> dict:
    """One ADP run; pure in (point, seed)."""
    from sensorplan.studies.blas import single_threaded_blas

    single_threaded_blas()
    if point.get("problem", "chapter6") == "sensor":
        return run_sensor(point, seed)
    horizon = int(point["horizon"])
    optimum, optimal_modes, optimal_x = reference(horizon)
    result = hybrid_adp(chapter6_example(N=horizon), options_for(point), seed=int(seed), keep_trajectories=True)
    costs = np.array([h.cost for h in result.history])
    final_modes = result.history[-1].modes  # the last cycle's policy, as final_cost
    gaps = costs / optimum - 1
    within = np.flatnonzero(gaps <= 0.01)
    row = {
        "optimum": optimum,
        "final_cost": float(costs[-1]),
        "final_gap": float(gaps[-1]),
        "best_gap": float(np.nanmin(gaps)),
        "cycles_to_1pct": float(within[0]) if within.size else float("nan"),
        "diverged": bool(result.status == "diverged"),
        "switch_error": instant_error(final_modes, optimal_modes),
        "n_switches": len(switching_instants(final_modes)),
        "cycles": int(result.cycles),
    }
    for l in range(MAX_CYCLES + 1):
        row[f"gap_c{l}"] = float(gaps[l]) if l < len(gaps) else float("nan")
    if _at_section_6_3_settings(point):  # the states of every cycle, for Fig. 6.4
        row["arrays"] = {"x_per_cycle": np.stack([r.x for r in result.trajectories]),
                         "modes_per_cycle": np.stack([r.modes for r in result.trajectories]),
                         "optimal_x": optimal_x, "optimal_modes": np.asarray(optimal_modes)}
    return row


@lru_cache(maxsize=4)
def sensor_reference(horizon: int):
    """Bonmin's solution (cost, 1-based modes) of the sensor of :func:`_sensor_model`."""
    from sensorplan.solvers.switched.sensor_reference import minlp

    sol = minlp(_sensor_model(horizon))
    return float(sol.cost), tuple(int(m) for m in sol.modes)


def _sensor_model(horizon: int):
    from sensorplan.models.switched_nonlinear import SwitchedSensor

    return SwitchedSensor() if horizon >= 100 else SwitchedSensor(N=8, dt=0.5)


def _at_section_6_3_settings(point) -> bool:
    """The default variant at the learning rate (5e-2) and critic width (30) of Section 6.3."""
    return (point["variant"] == "default" and np.isclose(float(point["learning_rate"]), 5e-2)
            and int(point["critic_width"]) == 30)


def run_sensor(point, seed) -> dict:
    """Hybrid ADP (preset ``"descent"``, actors started at ``u = (0.5, 0)``) on the nonlinear switched
    sensor: N = 20 for the full grid (horizon 100), N = 8 with small networks for the quick grid."""
    from sensorplan.solvers.switched.adp.hybrid import preset

    if not _at_section_6_3_settings(point):  # the sensor runs once per grid
        return {"skipped": True}
    horizon = int(point["horizon"])
    quick = horizon < 100
    optimum, optimal_modes = sensor_reference(horizon)
    size = dict(critic_hidden=(10, 10), actor_hidden=(8, 8), mode_hidden=(6,), n_init_samples=60,
                init_iterations=150, classifier_iterations=100) if quick else {}
    cycles = int(point.get("max_cycles", MAX_CYCLES)) if quick else SENSOR_CYCLES
    options = preset("descent", **size, init="constant", init_control=(0.5, 0.0), max_cycles=cycles, tol=0.0,
                     jit=not quick)
    result = hybrid_adp(_sensor_model(horizon), options, seed=int(seed))
    costs = np.array([h.cost for h in result.history])
    final_modes = result.history[-1].modes  # the last cycle's policy, as final_cost
    gaps = costs / optimum - 1
    return {
        "skipped": False,
        "optimum": optimum,
        "final_cost": float(costs[-1]),
        "final_gap": float(gaps[-1]),
        "best_gap": float(np.min(gaps)),
        "monotone": bool(np.all(np.diff(costs) <= 0)),
        "switch_error": instant_error(final_modes, optimal_modes),
        "modes": "".join(str(int(m)) for m in final_modes),
        "cycles": int(result.cycles),
        "diverged": bool(result.status == "diverged"),
        "arrays": {"cost_per_cycle": costs},
    }


def _numbers(values) -> list:
    """JSON-safe list: non-finite entries (never reached, unmatched switch counts) become None."""
    return [float(v) if np.isfinite(v) else None for v in values]


def _lq_rows(results: pd.DataFrame) -> pd.DataFrame:
    return results[results["problem"] == "chapter6"] if "problem" in results else results


def _default_rows(results: pd.DataFrame, variant: str = "default") -> pd.DataFrame:
    """Runs of ``variant`` at the rates (5e-2) and critic width (30) of Section 6.3 (any, if none)."""
    results = _lq_rows(results)
    rows = results[results["variant"] == variant]
    at_defaults = rows[np.isclose(rows["learning_rate"], 5e-2) & (rows["critic_width"] == 30)]
    return at_defaults if len(at_defaults) else rows


def _at_defaults(variant: str, condition):
    """``condition`` per chapter-6 row of ``variant`` at the rates and critic width of 6.3 (NaN elsewhere)."""
    def flags(rows: pd.DataFrame):
        chosen = (_lq_mask(rows) & (rows["variant"] == variant) & np.isclose(rows["learning_rate"], 5e-2)
                  & (rows["critic_width"] == 30))
        if not chosen.any():  # e.g. a run of the nonlinear sensor only
            return pd.Series(np.nan, index=rows.index)
        return condition(rows).astype(float).where(chosen)
    return flags


def _lq_mask(rows: pd.DataFrame):
    return rows["problem"] == "chapter6" if "problem" in rows else pd.Series(True, index=rows.index)


def _within(cycles: int):
    return lambda rows: (rows["cycles_to_1pct"] <= cycles).fillna(False)


def _ten_cycles_and_instants(rows: pd.DataFrame):
    return (rows["cycles_to_1pct"] <= 10).fillna(False) & (rows["switch_error"] <= 2)


LARGEST_RATE = 5.0  # of the full grid: above the bound of Remark 3 for the chapter-6 example


def _largest_rate_fails(rows: pd.DataFrame):
    """At ``LARGEST_RATE`` with Appendix B as printed (NaN elsewhere): diverged or ended worse."""
    top = _lq_mask(rows) & (rows["variant"] == "dissertation") & np.isclose(rows["learning_rate"], LARGEST_RATE)
    if not top.any():
        return pd.Series(np.nan, index=rows.index)
    return (rows["diverged"].astype(bool) | (rows["final_gap"] > rows["gap_c0"])).astype(float).where(top)


def _sensor_within_two_percent(rows: pd.DataFrame):
    """Per nonlinear-sensor run (NaN elsewhere): within 2% of bonmin with a cost that never increases."""
    if "problem" not in rows or "skipped" not in rows:
        return pd.Series(np.nan, index=rows.index)
    sensor = (rows["problem"] == "sensor") & ~rows["skipped"].fillna(True).astype(bool)
    ok = (rows["final_gap"] <= 0.02) & rows["monotone"].fillna(False).astype(bool)
    return ok.astype(float).where(sensor)


def plot_costs(results: pd.DataFrame, figures_dir) -> list:
    from pathlib import Path

    from sensorplan.studies.adp_figures import plot_cost_per_cycle

    rows = _default_rows(results)
    if not len(rows):
        return []
    gap_cols = [f"gap_c{l}" for l in range(MAX_CYCLES + 1)]
    optimum = float(rows["optimum"].iloc[0])
    costs = {i: optimum * (1 + row[gap_cols].to_numpy(float)) for i, (_, row) in enumerate(rows.iterrows())}
    return [plot_cost_per_cycle(costs, optimum, Path(figures_dir) / "adp_cost_per_cycle.png")]


def plot_trajectories(results: pd.DataFrame, figures_dir) -> list:
    """Fig. 6.4 from the stored states of the first run at the settings of Section 6.3."""
    from pathlib import Path

    from sensorplan.studies.adp_figures import plot_state_trajectories
    from sensorplan.studies.store import load_arrays

    rows = _lq_rows(results)
    rows = rows[[_at_section_6_3_settings(r) for _, r in rows.iterrows()]] if len(rows) else rows
    if not len(rows) or "param_hash" not in rows:
        return []
    arrays = load_arrays(Path(figures_dir).parent, rows["param_hash"].iloc[0])
    return [plot_state_trajectories(arrays["x_per_cycle"], arrays["modes_per_cycle"], arrays["optimal_x"],
                                    arrays["optimal_modes"], Path(figures_dir) / "adp_state_trajectories.png")]


STUDY = Study(
    name="hybrid-adp",
    description=__doc__.split("\n\n")[1].replace("\n", " "),
    grid={"horizon": [100], "variant": list(VARIANTS), "learning_rate": [5e-3, 5e-2, 0.5, 5.0],
          "critic_width": [10, 30], "problem": list(PROBLEMS)},
    quick_grid={"horizon": [20], "variant": ["default", "dissertation"], "learning_rate": [5e-2, 50.0],
                "critic_width": [30], "max_cycles": [3], "problem": list(PROBLEMS)},
    run=run,
    replicates=10,
    quick_replicates=1,
    claims=(
        claims.fraction(_at_defaults("default", _within(5)), "hybrid ADP with the toolkit defaults (the settings of "
                        "6.3, exact (6.23) critic target, Adam, relative critic loss, anchored networks) comes within "
                        "1% of the exact optimum within 5 cycles, for most seeds", "Fig. 6.3",
                        id="adp-defaults-converge-5-cycles", at_least=0.5, min_n=4,
                        statistic="share of seeds within 1% of the optimum by cycle 5"),
        claims.fraction(_at_defaults("dissertation", _within(5)), "hybrid ADP as printed (Appendix B, settings of "
                        "6.3) comes within 1% of the exact optimum within 5 cycles, for most seeds", "Fig. 6.3",
                        id="adp-printed-converges-5-cycles", at_least=0.5, min_n=4,
                        statistic="share of seeds within 1% of the optimum by cycle 5"),
        claims.fraction(_at_defaults("default", _ten_cycles_and_instants), "default hybrid ADP comes within 1% of "
                        "the optimum within 10 cycles with switching instants within 2 steps, for most seeds", "ours",
                        id="adp-defaults-10-cycles-and-instants", at_least=0.5, min_n=4,
                        statistic="share of seeds within 1% by cycle 10 with switching instants within 2 steps"),
        claims.fraction(_largest_rate_fails, "above 2/((L1 L2 + L3) L4) convergence is lost: at the largest learning "
                        "rate most runs of Appendix B diverge or end worse than the initial policy", "Remark 3",
                        id="adp-large-rate-loses-convergence", at_least=0.5, min_n=4,
                        statistic="share of runs at the largest rate that diverge or end worse"),
        claims.fraction(_sensor_within_two_percent, "hybrid ADP (descent cycle) ends within 2% of bonmin's cost on "
                        "the nonlinear switched sensor, with a cost that never increases, for most seeds", "ours",
                        id="adp-sensor-within-2-percent", at_least=0.5, min_n=4,
                        statistic="share of seeds within 2% of bonmin with a monotone cost"),
    ),
    plots=(plot_costs, plot_trajectories),
    version="2",
)
