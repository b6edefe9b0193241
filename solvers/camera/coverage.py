"""Optimal coverage search: the max-weight axis-parallel rectangle (4.85)-(4.86).

Given weighted points ``x_jis(k+1^-)`` with weights ``omega_jis(k+1^-) h[x_jis]``
(4.86), find the lower-left corner of a closed ``lx`` by ``ly`` rectangle (the
camera FOV at one zoom level) that maximises the total weight of the points it
covers, i.e. ``J`` of (4.85) summed over the particles *inside* the FOV (the
print says "not in"; see docs/deviations.md, (4.85)).

Algorithm (the five steps of Sec. 4.5.3, after [5]): sort the candidate left
edges (the distinct x coordinates), sweep them, and keep, over the candidate
bottom edges (the distinct y coordinates), the total weight of the currently
active points in a segment tree with range-add and global-max.  Every point is
active for one contiguous run of left edges and adds its weight to one
contiguous run of bottom edges, so the sweep is ``O(n log n)``.

The segment tree is written by hand: no maintained library (numpy, scipy,
sortedcontainers, ...) offers a range-add / range-max tree.  The sweep is
compiled with numba (cached on disk): the same floating-point operations in
the same order as the pure-Python sweep it replaced, which the tests keep as
the reference, so the chosen corner is the same bit for bit.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

from sensorplan.models.errors import InputError
from sensorplan.models.validation import as_array

__all__ = [
    "max_weight_rectangle",
    "brute_force_rectangle",
    "rectangle_weight",
    "best_zoom_rectangle",
    "ZoomChoice",
]


@njit(cache=True)
def _sweep(n_left, m, starts, order_in, ends, order_out, first_bottom, end_bottom, w):
    """The sweep over left edges with a range-add / global-max tree over the ``m`` bottom edges.

    Iterative bottom-up tree: ``top[p]`` is the max over ``p``'s subtree of
    the adds applied at or below ``p``; ``pending[p]`` is the add applied to
    the whole subtree at ``p``.  Over left edges ``0 .. n_left - 1``, point
    ``order_in[i]`` enters at left edge ``starts[i]`` and ``order_out[i]``
    leaves at ``ends[i]`` (both sorted); each adds ``w`` to the bottom edges
    ``first_bottom .. end_bottom - 1``.
    Returns the first left edge reaching the best tree maximum and the first
    bottom edge holding it.  Hand-written (see module docstring) and
    compiled: the same float operations in the same order as the pure-Python
    tree it replaced, so the same ties are broken the same way.
    """
    size = 1
    while size < m:
        size *= 2
    top = np.zeros(2 * size)
    pending = np.zeros(size)
    for leaf in range(size + m, 2 * size):
        top[leaf] = -np.inf
    for p in range(size - 1, 0, -1):
        a, b = top[2 * p], top[2 * p + 1]
        top[p] = b if b > a else a
    best, best_a, best_b = -np.inf, 0, 0
    i_in = i_out = 0
    n = w.size
    for a in range(n_left):
        while i_out < n and ends[i_out] <= a:
            p = order_out[i_out]
            _range_add(top, pending, size, first_bottom[p], end_bottom[p], -w[p])
            i_out += 1
        while i_in < n and starts[i_in] <= a:
            p = order_in[i_in]
            _range_add(top, pending, size, first_bottom[p], end_bottom[p], w[p])
            i_in += 1
        if top[1] > best:
            p = 1
            while p < size:
                p = 2 * p if top[2 * p] >= top[2 * p + 1] else 2 * p + 1
            best, best_a, best_b = top[1], a, p - size
    return best_a, best_b


@njit(cache=True)
def _range_add(top, pending, size, lo, hi, value):
    """Add ``value`` to slots ``lo .. hi-1`` and restore the maxima on the two boundary paths."""
    lo += size
    hi += size
    left, right = lo >> 1, (hi - 1) >> 1
    while lo < hi:
        if lo & 1:
            top[lo] += value
            if lo < size:
                pending[lo] += value
            lo += 1
        if hi & 1:
            hi -= 1
            top[hi] += value
            if hi < size:
                pending[hi] += value
        lo >>= 1
        hi >>= 1
    while left != right:
        a, b = top[2 * left], top[2 * left + 1]
        top[left] = (a if a > b else b) + pending[left]
        a, b = top[2 * right], top[2 * right + 1]
        top[right] = (a if a > b else b) + pending[right]
        left >>= 1
        right >>= 1
    while left:
        a, b = top[2 * left], top[2 * left + 1]
        top[left] = (a if a > b else b) + pending[left]
        left >>= 1


def _check(points, weights, lx, ly):
    pts = as_array("points", points, shape=(None, 2))
    w = as_array("weights", weights, shape=(pts.shape[0],))
    if np.any(w < 0):
        raise InputError("weights", "must be non-negative (the weights (4.86) omega*h are >= 0)")
    for name, value in (("lx", lx), ("ly", ly)):
        if not np.isfinite(value) or value < 0:
            raise InputError(name, f"must be a finite non-negative length, got {value!r}")
    return pts, w, float(lx), float(ly)


def max_weight_rectangle(points, weights, lx: float, ly: float) -> tuple[float, float, float]:
    """Closed ``lx`` x ``ly`` axis-parallel rectangle of maximum covered weight (4.85)-(4.86).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Particle positions ``x_jis(k+1^-)`` [m].
    weights : array_like, shape (n,)
        Non-negative weights ``omega_jis(k+1^-) h_i[x_jis(k+1^-)]`` (4.86).
        Negative weights are rejected with :class:`InputError`: with them the
        optimum need not touch a point and the candidate set below is incomplete.
    lx, ly : float
        Rectangle (FOV) width and height [m], >= 0.

    Returns
    -------
    x, y : float
        Lower-left corner of an optimal rectangle ``[x, x+lx] x [y, y+ly]``.
        Points on the boundary count as covered.  Among ties the smallest
        ``x`` and then the smallest ``y`` among the corners at positive-weight
        points is returned; with no positive weight, (0, 0).
    weight : float
        Total weight covered, the maximum of ``J`` (4.85).

    Notes
    -----
    With non-negative weights some optimal rectangle has its left edge at a
    point's x and its bottom edge at a point's y (slide it right/up until it
    touches).  The sweep visits the distinct x's in order; point ``p`` is
    active while ``x_a <= p_x <= x_a + lx`` and adds its weight to the bottom
    edges ``y_b`` with ``y_b <= p_y <= y_b + ly``.  Both runs are found with
    the same floating-point comparisons as :func:`rectangle_weight`, so the
    result agrees with brute force bit for bit up to summation order.
    ``O(n log n)`` time, ``O(n)`` memory.
    """
    pts, w, lx, ly = _check(points, weights, lx, ly)
    # Zero-weight points cannot change the optimum's value: drop them (particles
    # ruled out by an empty measurement are many).
    pts, w = pts[w > 0], w[w > 0]
    if pts.shape[0] == 0:
        return 0.0, 0.0, 0.0
    xs = np.unique(pts[:, 0])
    ys = np.unique(pts[:, 1])
    px, py = pts[:, 0], pts[:, 1]
    first_left = np.searchsorted(xs + lx, px, side="left")
    end_left = np.searchsorted(xs, px, side="right")
    first_bottom = np.searchsorted(ys + ly, py, side="left")
    end_bottom = np.searchsorted(ys, py, side="right")
    order_in = np.argsort(first_left, kind="stable")
    order_out = np.argsort(end_left, kind="stable")
    best_a, best_b = _sweep(len(xs), len(ys), first_left[order_in], order_in, end_left[order_out], order_out,
                            first_bottom, end_bottom, w)
    x, y = float(xs[best_a]), float(ys[best_b])
    # Report the weight summed directly, free of the tree's add/subtract round-off.
    return x, y, rectangle_weight(pts, w, x, y, lx, ly)


def rectangle_weight(points, weights, x: float, y: float, lx: float, ly: float) -> float:
    """Total weight of the points in the closed rectangle ``[x, x+lx] x [y, y+ly]``."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    w = np.asarray(weights, dtype=float)
    inside = (pts[:, 0] >= x) & (pts[:, 0] <= x + lx) & (pts[:, 1] >= y) & (pts[:, 1] <= y + ly)
    return float(np.sum(w[inside]))


def brute_force_rectangle(points, weights, lx: float, ly: float) -> tuple[float, float, float]:
    """Reference ``O(n^3)`` search: every (point x, point y) corner, every point summed.

    Same semantics and tie rule as :func:`max_weight_rectangle`; for tests and
    benchmarks only.
    """
    pts, w, lx, ly = _check(points, weights, lx, ly)
    if pts.shape[0] == 0:
        return 0.0, 0.0, 0.0
    xs, ys = np.unique(pts[:, 0]), np.unique(pts[:, 1])
    px, py = pts[:, 0], pts[:, 1]
    in_y = (py[None, :] >= ys[:, None]) & (py[None, :] <= ys[:, None] + ly)  # (bottoms, points)
    best, best_xy = -np.inf, (0.0, 0.0)
    for x in xs:
        in_x = (px >= x) & (px <= x + lx)
        totals = (in_y & in_x[None, :]) @ w
        b = int(np.argmax(totals))
        if totals[b] > best:
            best, best_xy = totals[b], (float(x), float(ys[b]))
    return best_xy[0], best_xy[1], rectangle_weight(pts, w, *best_xy, lx, ly)


@dataclass(frozen=True)
class ZoomChoice:
    """Best FOV over the zoom levels: ``level`` (0-based), lower-left ``x, y``, ``weight``."""

    level: int
    x: float
    y: float
    weight: float


def best_zoom_rectangle(points, weights_per_level: Sequence, sizes: Sequence[tuple[float, float]]) -> ZoomChoice:
    """Repeat the rectangle search for every zoom level and keep the best (Sec. 4.5.3).

    Parameters
    ----------
    points : array_like, shape (n, 2)
    weights_per_level : sequence of array_like, each shape (n,)
        The weights (4.86) at each zoom level (``h_i`` depends on ``Sigma_v(l)``).
    sizes : sequence of (lx, ly)
        FOV size [m] of each zoom level.

    Returns
    -------
    ZoomChoice
        The first level among ties.
    """
    if len(weights_per_level) != len(sizes) or len(sizes) == 0:
        raise InputError("sizes", "need one FOV size per weight vector, at least one level")
    best = None
    for level, (weights, (lx, ly)) in enumerate(zip(weights_per_level, sizes)):
        x, y, value = max_weight_rectangle(points, weights, lx, ly)
        if best is None or value > best.weight:
            best = ZoomChoice(level, x, y, value)
    return best
