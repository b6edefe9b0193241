"""Plot builders for studies: each returns ``plot(results, figures_dir) -> [paths]``."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from sensorplan.studies.claims import t_interval
from sensorplan.studies.store import atomic_write


def pyplot():
    """matplotlib's pyplot on the non-interactive Agg backend (figures are files, never windows)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, folder, filename: str, dpi: int = 120) -> Path:
    """Write ``fig`` as ``folder/filename`` (PNG, tight bounding box, atomically), close it, return the path."""
    path = Path(folder) / filename
    try:
        atomic_write(path, lambda temporary: fig.savefig(temporary, format=path.suffix.lstrip(".") or "png",
                                                         dpi=dpi, bbox_inches="tight"))
    finally:
        pyplot().close(fig)
    return path


def _label_axes(ax, xlabel: str, ylabel: str, title: str | None) -> None:
    """Axis labels, optional title, a legend when anything is labelled, a light grid."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="small")
    ax.grid(alpha=0.3)


def mean_ci(x: str, metric: str, *, hue: str | None = None, filename: str | None = None,
            xlabel: str | None = None, ylabel: str | None = None, title: str | None = None,
            logx: bool = False, logy: bool = False):
    """Mean of ``metric`` against axis ``x`` with Student-t 95% error bars, one line per ``hue`` value."""

    def plot(results, folder: Path) -> list:
        fig, ax = pyplot().subplots(figsize=(5.5, 3.8), constrained_layout=True)
        groups = [(None, results)] if hue is None else list(results.groupby(hue, sort=True))
        for value, rows in groups:
            xs, means, errs = [], [], []
            for xv, cell in rows.groupby(x, sort=True):
                m, (lo, hi) = t_interval(cell[metric].to_numpy(dtype=float, na_value=np.nan))
                xs.append(xv)
                means.append(m)
                errs.append(0.0 if not np.isfinite(lo) else (hi - lo) / 2)
            ax.errorbar(xs, means, yerr=errs, marker="o", capsize=3,
                        label=None if hue is None else f"{hue} = {value}")
        if logx:
            ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
        _label_axes(ax, xlabel or x, ylabel or metric, title)
        return [save_figure(fig, folder, filename or f"{metric}_vs_{x}.png")]

    plot.__name__ = f"mean_ci_{metric}_vs_{x}"
    return plot


def scatter(x: str, y: str, *, hue: str | None = None, filename: str | None = None,
            xlabel: str | None = None, ylabel: str | None = None, title: str | None = None,
            diagonal: bool = False):
    """Scatter of metric/axis ``y`` against ``x`` (``diagonal`` adds the line y = x)."""

    def plot(results, folder: Path) -> list:
        fig, ax = pyplot().subplots(figsize=(5.5, 3.8), constrained_layout=True)
        groups: Sequence = [(None, results)] if hue is None else list(results.groupby(hue, sort=True))
        for value, rows in groups:
            ax.scatter(rows[x], rows[y], s=14, label=None if hue is None else f"{hue} = {value}")
        if diagonal and len(results):
            lo = float(np.nanmin([results[x].min(), results[y].min()]))
            hi = float(np.nanmax([results[x].max(), results[y].max()]))
            ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="y = x")
        _label_axes(ax, xlabel or x, ylabel or y, title)
        return [save_figure(fig, folder, filename or f"{y}_vs_{x}.png")]

    plot.__name__ = f"scatter_{y}_vs_{x}"
    return plot
