"""Slow reference of the rectangle search (4.85)-(4.86): the sweep and its segment tree in pure Python.

The first implementation of :func:`sensorplan.solvers.camera.coverage.max_weight_rectangle`,
kept to check the compiled sweep against (the same floating-point operations
in the same order, so the same corner and weight bit for bit) and to time it.
"""
from array import array

import numpy as np

from sensorplan.solvers.camera.coverage import _check, rectangle_weight


class _MaxAddTree:
    """Range add, global max (with its position) over ``m`` slots, all zero at start.

    Iterative bottom-up tree: ``top[p]`` is the max over ``p``'s subtree of
    the adds applied at or below ``p``; ``pending[p]`` is the add applied to
    the whole subtree at ``p``. The range add itself is written inline in the
    sweep's hot loop. Hand-written (see module docstring).
    """

    def __init__(self, m: int):
        size = 1
        while size < m:
            size *= 2
        self.size = size
        self.top = array("d", bytes(16 * size))
        self.pending = array("d", bytes(8 * size))
        for leaf in range(size + m, 2 * size):
            self.top[leaf] = -np.inf
        for p in range(size - 1, 0, -1):
            self.top[p] = max(self.top[2 * p], self.top[2 * p + 1])

    def argmax(self) -> int:
        """The first slot holding the maximum."""
        top, p = self.top, 1
        while p < self.size:
            p = 2 * p if top[2 * p] >= top[2 * p + 1] else 2 * p + 1
        return p - self.size


def max_weight_rectangle_python(points, weights, lx: float, ly: float) -> tuple[float, float, float]:
    """The pure-Python sweep: same arguments, result and tie rule as ``max_weight_rectangle``."""
    pts, w, lx, ly = _check(points, weights, lx, ly)
    pts, w = pts[w > 0], w[w > 0]
    if pts.shape[0] == 0:
        return 0.0, 0.0, 0.0
    xs = np.unique(pts[:, 0])
    ys = np.unique(pts[:, 1])
    px, py = pts[:, 0], pts[:, 1]
    first_left = np.searchsorted(xs + lx, px, side="left")
    end_left = np.searchsorted(xs, px, side="right")
    first_bottom = np.searchsorted(ys + ly, py, side="left").tolist()
    end_bottom = np.searchsorted(ys, py, side="right").tolist()

    order_in = np.argsort(first_left, kind="stable")
    order_out = np.argsort(end_left, kind="stable")
    starts = first_left[order_in].tolist()
    ends = end_left[order_out].tolist()
    order_in = order_in.tolist()
    order_out = order_out.tolist()
    wl = w.tolist()

    tree = _MaxAddTree(len(ys))
    top, pending, size = tree.top, tree.pending, tree.size

    def add(lo, hi, value):  # the tree's range add of slots lo..hi-1, inlined in the sweep's hot loop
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

    best, best_a, best_b = -np.inf, 0, 0
    i_in = i_out = 0
    n = len(wl)
    for a in range(len(xs)):
        while i_out < n and ends[i_out] <= a:
            p = order_out[i_out]
            add(first_bottom[p], end_bottom[p], -wl[p])
            i_out += 1
        while i_in < n and starts[i_in] <= a:
            p = order_in[i_in]
            add(first_bottom[p], end_bottom[p], wl[p])
            i_in += 1
        if top[1] > best:
            best, best_a, best_b = top[1], a, tree.argmax()
    x, y = float(xs[best_a]), float(ys[best_b])
    # Report the weight summed directly, free of the tree's add/subtract round-off.
    return x, y, rectangle_weight(pts, w, x, y, lx, ly)


