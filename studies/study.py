"""What a study declares: its grid, a pure function of one grid point, its
claims and its plots.

A study module in :mod:`sensorplan.studies.catalog` defines ``STUDY = Study(...)``.
The engine (:mod:`sensorplan.studies.engine`) expands the grid, derives one
seed per (study, point, replicate), calls ``run(point, seed)`` and stores the
flat dict of metrics it returns.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import pandas as pd

from sensorplan.studies.claims import Claim

# run(point, seed) -> {"metric": number | str | bool, ...}; optional arrays under
# the key "arrays" ({"name": ndarray}) are stored beside the row.
RunFunction = Callable[[Mapping[str, object], int], Mapping[str, object]]


# plot(results, figures_dir) -> list of written PNG paths
PlotFunction = Callable[[pd.DataFrame, "object"], list]


@dataclass(frozen=True)
class Study:
    """A parameter sweep.

    Attributes
    ----------
    name : str
        Identifier used on the command line (``sensorplan study run NAME``).
    description : str
        One paragraph: what is swept and what is measured.
    grid : mapping of str to sequence
        Full-size axes; the sweep is their Cartesian product.
    quick_grid : mapping of str to sequence
        The ``--quick`` axes (small enough for the default test run).
    run : callable
        Pure function ``run(point, seed) -> dict`` of one grid point.
    replicates, quick_replicates : int
        Replicates (independent seeds) per grid point.
    claims : sequence of :class:`sensorplan.studies.claims.Claim`
        Declared with the study; their verdicts come from the claim protocol only.
    plots : sequence of callables ``plot(results, figures_dir) -> [paths]``
    version : str
        Bump when ``run`` changes meaning; part of the store key.
    seed : int
        Base seed of the study (``--seed S`` adds S to it).
    seed_ignores : sequence of str
        Axes left out of the seed derivation: points that differ only in these
        axes get the same seeds (common random numbers, for paired comparisons
        such as method A vs method B on the same random scenarios).
    shared_by : sequence of str
        Axes whose rows share an expensive per-process cached computation
        (e.g. one Markov-chain estimate per scene): on Dask the engine keeps
        each group of rows on one worker where it can, so the computation is
        not repeated on every worker. Never changes results.
    exclude : sequence of mappings
        Partial points the study does not sweep: a grid point matching every
        item of one mapping is left out (e.g. ``{"problem": "random-3d",
        "horizon": 30}``), in the full and quick grids and under ``--set``.
        Seeds of the other points are unchanged.
    """

    name: str
    description: str
    grid: Mapping[str, Sequence]
    quick_grid: Mapping[str, Sequence]
    run: RunFunction
    replicates: int = 1
    quick_replicates: int = 1
    claims: Sequence[Claim] = ()
    plots: Sequence[PlotFunction] = ()
    version: str = "1"
    seed: int = 0
    seed_ignores: Sequence[str] = ()
    shared_by: Sequence[str] = ()
    exclude: Sequence[Mapping[str, object]] = ()
