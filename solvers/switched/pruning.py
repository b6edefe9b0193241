"""Pruning a set of quadratic forms without changing ``min_a x' P_a x`` (up to a stated slack).

The exact switched-LQR value function is ``V(x) = min_{P in H} x'Px`` over the
Riccati images (6.19) of every mode sequence (:mod:`sensorplan.solvers.switched.exact`);
a matrix ``P_a`` is *redundant* when the others already lie below it in every
direction. The tests here are
hand-written (no library decides this covering problem):

* ``"dominance"`` -- ``P_a`` dropped when a single other ``P_b <= P_a`` (Loewner);
  exact but weak (sets grow nearly as ``M^N`` in 3-D).
* 2-D arc cover (exact, slack 0): ``{x : x'(P_b - P_a)x <= 0}`` is a double arc
  of directions; ``P_a`` is redundant iff the arcs of the others cover the
  circle. All candidate/witness pairs are swept at once (sort starts, running
  maximum of ends).
* ``"sphere"`` (any ``n >= 2``, the default for ``n >= 3``): a spatial branch and
  bound over the directions. By homogeneity it suffices to check the ``n`` faces
  ``{y : y_i = 1, |y_j| <= 1}`` of the cube (one per antipodal pair), split
  into boxes. On a box with centre ``c`` and half-widths ``h`` (``h_i = 0``),
  ``E = P_b - P_a`` satisfies the rigorous bound

      max_box y'Ey <= c'Ec + 2 sum_k h_k |(Ec)_k| + sum_kl h_k h_l |E_kl|,

  so the box is *covered* when that bound is ``<= s lambda_min(P_a)`` (``|y| >= 1``
  on a face) minus a round-off guard, for one ``P_b``; ``P_a`` is *needed* when at
  a centre it beats every other by more than ``(s/2) lambda_min(P_a) |c|^2``;
  other boxes are split in two along every free coordinate. Every point either
  has a witness below ``P_a`` (covered by a small enough box, margin
  ``s lambda_min``) or is near a point where ``P_a`` wins by ``s/2``: the search
  terminates, and is necessary and sufficient up to the slack ``s``. The lowest
  witness at a box centre is searched only among the box's *witness list*: the
  parent box's list without the witnesses a rigorous bound proves to lie above
  the parent's lowest witness (and, when candidates are among the witnesses,
  above the next lowest too) on the whole box; such a witness is the lowest
  nowhere in the box, so the list always holds the lowest witness at every
  point of the box (the lists shrink from all witnesses to one or two). A removed
  ``P_a`` satisfies ``min_{kept} x'P x <= x'P_a x + s lambda_min(P_a)|x|^2 <=
  (1 + s) x'P_a x``; removals are re-certified against the final kept set, so
  slack does not chain. The lower-bound proof is in docs/switched.md.
* ``"lmi"`` -- the older sufficient certificate: a convex combination of kept
  matrices ``<= (1 + eps) P_a`` (pairs by generalised eigenvalues, larger sets
  by an LMI in cvxpy), with a necessity screen by sampling.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numba import njit

ROUND_OFF = 64 * np.finfo(float).eps  # relative guard on a computed quadratic-form bound


@dataclass
class PruneStats:
    """What one pruning call did.

    Attributes
    ----------
    keep : ndarray of int
        Indices of the kept matrices.
    slack : float
        Certified relative slack: ``min_{kept} x'Px <= (1 + slack) min_{all} x'Px``.
    undecided : int
        Matrices kept only because the search hit its depth or box budget.
    points : ndarray, shape (len(keep), n), optional
        Per kept matrix a direction where it is (nearly) the minimum, ``nan``
        where none is known (``"sphere"`` and the 2-D arc cover; hints for the next step).
    """

    keep: np.ndarray
    slack: float = 0.0
    undecided: int = 0
    points: np.ndarray | None = None


# ----------------------------------------------------------------------------- helpers

def forms(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``F[a, s] = X[s]' P[a] X[s]`` for ``P`` (K, n, n) and ``X`` (S, n) (one matrix product)."""
    n = X.shape[1]
    return P.reshape(len(P), n * n) @ (X[:, :, None] * X[:, None, :]).reshape(len(X), n * n).T


def necessary_at_samples(P: np.ndarray, X: np.ndarray, margin: np.ndarray | float = 0.0,
                         relative: float = 0.0, return_points: bool = False, lists: bool = False):
    """:func:`sampled_necessary` over the directions ``X`` (S, n) (:func:`_sample_winners`).

    With ``return_points`` also, per matrix, a sample where it wins (``nan`` rows elsewhere);
    ``lists``: by box witness lists (:func:`_two_lowest_by_boxes`, n >= 3).
    """
    where = np.full(len(P), -1)
    winner, sample = _sample_winners(P, X, margin, relative, lists=lists)
    where[winner] = sample
    necessary = where >= 0
    if not return_points:
        return necessary
    points = np.full(P.shape[:2], np.nan)
    points[necessary] = X[where[necessary]]
    return necessary, points


def _sample_winners(P: np.ndarray, X: np.ndarray, margin: np.ndarray | float, relative: float,
                    block: int = 1024, lists: bool = False):
    """The matrices beating all others at a direction of ``X`` (S, n) by more than
    ``margin[a] + relative x'P_a x``, and those directions' indices, in blocks of matrix products
    (``lists``: each direction against its box's witness list, :func:`_two_lowest_by_boxes`)."""
    if lists and len(P) > 1 and len(X):
        best, lowest, second = _two_lowest_by_boxes(P, X)
        strict = np.flatnonzero(second - lowest > np.broadcast_to(margin, (len(P),))[best] + relative * lowest)
        return best[strict], strict
    n = X.shape[1]
    flat = P.reshape(len(P), n * n).T
    winners, samples = [], []
    for lo in range(0, len(X), block):
        x = X[lo:lo + block]
        winner, sample = _strict_winners((x[:, :, None] * x[:, None, :]).reshape(len(x), n * n) @ flat,
                                         margin, relative)
        winners.append(winner)
        samples.append(lo + sample)
    return np.concatenate(winners or [np.zeros(0, dtype=int)]), np.concatenate(samples or [np.zeros(0, dtype=int)])


def _two_lowest_by_boxes(P: np.ndarray, X: np.ndarray, grid: int = 8, depth: int = 5):
    """Per direction ``X[s]`` the lowest matrix of ``P`` (K, n, n), its value ``x'Px`` and the next
    lowest value, each direction evaluated only against the witness list of its box.

    A direction lies (up to sign) in one box of the cube faces with ``grid 2^depth`` boxes per
    side; the lists of the boxes holding directions are built top-down by
    :func:`_lowest_on_lists` (dropping only matrices above the two lowest on the whole box),
    so the two lowest values at any direction of a box are attained on its list. The values
    are summed in another order than the matrix products of :func:`_sample_winners`.
    """
    S, n = X.shape
    face = np.argmax(np.abs(X), axis=1)
    free = np.array([[d for d in range(n) if d != f] for f in range(n)])
    y = X[np.arange(S)[:, None], free[face]] / X[np.arange(S), face][:, None]
    cell = np.clip(np.floor((y + 1.0) * 0.5 * grid * 2 ** depth).astype(np.int64), 0, grid * 2 ** depth - 1)
    guard = 4.0 * ROUND_OFF * n * np.max(np.abs(P))
    ptr, idx = np.array([0, len(P)]), np.arange(len(P))
    keys = parent = None
    for level in range(depth + 1):
        side = grid * 2 ** level
        box_key = _box_key(face, cell >> (depth - level), side)
        level_keys, first, point_box = np.unique(box_key, return_index=True, return_inverse=True)
        box_face, box_cell = face[first], cell[first] >> (depth - level)
        parent = (np.zeros(len(first), dtype=np.int64) if keys is None
                  else np.searchsorted(keys, _box_key(box_face, box_cell >> 1, side // 2)))
        c_box, h_box = _geometry(box_face, box_cell, side, n)
        _, _, ptr, idx = _lowest_on_lists(c_box, h_box, P, parent, ptr, idx, True, guard)
        keys = level_keys
    return _two_lowest_on_lists(np.ascontiguousarray(X, dtype=float), point_box.reshape(-1), P, ptr, idx)


def _box_key(face: np.ndarray, cell: np.ndarray, side: int) -> np.ndarray:
    """One integer per box (face, cell) of a level with ``side`` boxes per side."""
    key = face.astype(np.int64)
    for j in range(cell.shape[1]):
        key = key * side + cell[:, j]
    return key


@njit(cache=True)
def _two_lowest_on_lists(X, point_box, P, ptr, idx):
    """Per direction the lowest ``x'P_a x`` over its box's list, its index, and the next lowest value."""
    S, n = X.shape
    best = np.zeros(S, dtype=np.int64)
    lowest = np.full(S, np.inf)
    second = np.full(S, np.inf)
    for s in range(S):
        b = point_box[s]
        low, sec, arg = np.inf, np.inf, -1
        for t in range(ptr[b], ptr[b + 1]):
            a = idx[t]
            val = 0.0
            for k in range(n):
                acc = 0.0
                for l in range(n):
                    acc += P[a, k, l] * X[s, l]
                val += X[s, k] * acc
            if val < low:
                arg, low, sec = a, val, low
            elif val < sec:
                sec = val
        best[s], lowest[s], second[s] = arg, low, sec
    return best, lowest, second


def _strict_winners(G: np.ndarray, margin: np.ndarray | float, relative: float):
    """Matrices beating all others at a sample of ``G`` (samples, matrices), and those samples."""
    K = G.shape[1]
    if K == 1:
        return np.zeros(1, dtype=int), np.zeros(1, dtype=int)
    rows = np.arange(len(G))
    best = np.argmin(G, axis=1)
    lowest = G[rows, best].copy()
    G[rows, best] = np.inf
    second = G.min(axis=1)
    G[rows, best] = lowest
    strict = np.flatnonzero(second - lowest > np.broadcast_to(margin, (K,))[best] + relative * lowest)
    return best[strict], strict


def sampled_necessary(G: np.ndarray, margin: np.ndarray | float = 0.0, relative: float = 0.0) -> np.ndarray:
    """True where matrix ``a`` beats all others at a sample by more than ``margin[a] + relative G[s, a]``.

    ``G[s, a] = x_s' P_a x_s`` (unit ``x_s``; samples along rows, so the
    reductions run over contiguous memory); such a matrix cannot be removed by
    any certificate with that slack, so it is kept without a test.
    """
    necessary = np.zeros(G.shape[1], dtype=bool)
    necessary[_strict_winners(G, margin, relative)[0]] = True
    return necessary


def sphere_directions(n: int, count: int, seed: int = 12345) -> np.ndarray:
    """Unit vectors: the axes and ``count`` seeded random directions."""
    x = np.random.default_rng(seed).standard_normal((count, n))
    return np.vstack([np.eye(n), x / np.linalg.norm(x, axis=1, keepdims=True)])


def dominance(P: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Indices kept after removing matrices ``P_a >= P_b`` (b != a, exact up to round-off)."""
    alive = np.ones(len(P), dtype=bool)
    scale = np.max(np.abs(P), axis=(1, 2))
    for a in np.argsort(-np.trace(P, axis1=1, axis2=2)):
        others = np.flatnonzero(alive)
        others = others[others != a]
        if len(others) and np.any(np.linalg.eigvalsh(P[a] - P[others])[:, 0] >= -tol * scale[a]):
            alive[a] = False
    return np.flatnonzero(alive)


# ----------------------------------------------------------------------------- 2-D arc cover

def _arcs(D: np.ndarray):
    """Arcs ``{theta : x(theta)' D x(theta) <= 0}``, ``theta = 2 t``, ``x = (cos t, sin t)``.

    ``D`` (..., 2, 2). Returns ``start`` (in [0, 2 pi)), ``end`` (``end >= start``),
    and the masks ``full`` (the whole circle) and ``empty``;
    ``x'Dx = alpha + r cos(theta - phi)``.
    """
    a, b, c = D[..., 0, 0], D[..., 0, 1], D[..., 1, 1]
    alpha, half = 0.5 * (a + c), 0.5 * (a - c)
    r = np.hypot(half, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(r > 1e-300, -alpha / r, np.where(alpha <= 0.0, np.inf, -np.inf))
    full = ratio >= 1.0
    empty = ratio <= -1.0
    width = np.arccos(np.clip(ratio, -1.0, 1.0))
    start = np.mod(np.arctan2(b, half) + width, 2.0 * np.pi)
    end = start + (2.0 * np.pi - 2.0 * width)
    return start, end, full, empty


def arcs_cover(D: np.ndarray) -> np.ndarray:
    """Per row ``r``: whether ``min_j x' D[r, j] x <= 0`` on the whole circle; ``D`` (R, J, 2, 2).

    One sort-and-sweep for all rows: empty arcs are parked after ``2 pi``;
    an arc that wraps past ``2 pi`` also covers ``[0, end - 2 pi]``.
    """
    two_pi = 2.0 * np.pi
    start, end, full, empty = _arcs(D)
    start = np.where(empty, 3.0 * two_pi, start)
    end = np.where(empty, -1.0, end)
    order = np.argsort(start, axis=1)
    start = np.take_along_axis(start, order, axis=1)
    end = np.take_along_axis(end, order, axis=1)
    reach0 = np.maximum(0.0, np.max(end, axis=1, keepdims=True) - two_pi)
    reach = np.maximum.accumulate(np.concatenate([reach0, end], axis=1), axis=1)
    gap_free = np.all((start <= reach[:, :-1]) | (start > two_pi), axis=1)
    return np.any(full, axis=1) | (gap_free & (reach[:, -1] >= two_pi))


def _cover_chunks(P: np.ndarray, candidates: np.ndarray, witnesses: np.ndarray, exclude_self: bool = False,
                  budget: int = 2_000_000):
    """``arcs_cover`` of every candidate against the same witness set, in memory-bounded chunks.

    With ``exclude_self`` a candidate's own entry among the witnesses gets an empty arc.
    """
    covered = np.zeros(len(candidates), dtype=bool)
    if len(witnesses) == 0 or len(candidates) == 0:
        return covered
    step = max(1, budget // len(witnesses))
    W = P[witnesses]
    for lo in range(0, len(candidates), step):
        block = candidates[lo:lo + step]
        D = W[None] - P[block][:, None]
        if exclude_self:
            rows, cols = np.nonzero(block[:, None] == witnesses[None, :])
            D[rows, cols] = np.eye(P.shape[1])
        covered[lo:lo + step] = arcs_cover(D)
    return covered


def _local_witnesses(P: np.ndarray, candidates: np.ndarray, witnesses: np.ndarray, X: np.ndarray,
                     window: float = 0.01, far: int = 48, block: int = 1024):
    """Per candidate, the witnesses lowest at the samples where it is within ``window`` of their
    envelope, and at ``far`` evenly spread samples: the pieces a cover most likely needs.

    Returns a list of (candidate positions, witness index array (rows, width)) groups.
    """
    n = X.shape[1]
    flat_w = P[witnesses].reshape(len(witnesses), n * n).T
    flat_c = P[candidates].reshape(len(candidates), n * n).T
    spread = np.zeros(len(X), dtype=bool)
    spread[np.linspace(0, len(X) - 1, far).astype(int)] = True
    mark = np.zeros((len(candidates), len(witnesses)), dtype=bool)
    for lo in range(0, len(X), block):
        x = X[lo:lo + block]
        outer = (x[:, :, None] * x[:, None, :]).reshape(len(x), n * n)
        values = outer @ flat_w
        lowest = np.argmin(values, axis=1)
        envelope = values[np.arange(len(x)), lowest]
        near = (outer @ flat_c) <= (1.0 + window) * envelope[:, None]
        near |= spread[lo:lo + block, None]
        sample, cand = np.nonzero(near)
        mark[cand, lowest[sample]] = True
    cand, wit = np.nonzero(mark)  # sorted by candidate
    counts = np.bincount(cand, minlength=len(candidates))
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    table = np.repeat(wit[start][:, None], int(counts.max()), axis=1)  # padded with a repeat
    table[cand, np.arange(len(cand)) - start[cand]] = wit
    return witnesses[table]


def prune_2d(P: np.ndarray, hints: np.ndarray | None = None) -> PruneStats:
    """Exact pruning in 2-D by arc covering; slack 0.

    Matrices that are the strict minimum at a sampled direction or at one of
    the ``hints`` (K, 2) (``nan`` rows: none) are necessary and kept (their
    directions are returned as ``points``); all others are first tested at once against the necessary ones
    lowest near them (:func:`_local_witnesses`), then against all necessary ones
    (covering by a subset of the kept set proves redundancy), and the rest at
    once against every matrix still alive (each without itself); those
    removals are re-certified against the final kept set (two copies of one
    matrix would cover each other) and restored if that fails.
    """
    t = np.linspace(0.0, np.pi, int(min(max(256, 2 * len(P)), 8192)), endpoint=False)
    X = np.stack([np.cos(t), np.sin(t)], axis=1)
    necessary, points = necessary_at_samples(P, X, return_points=True)
    if hints is not None:
        _mark_winners(P, hints, np.zeros(len(P)), necessary, points)
    alive = np.ones(len(P), dtype=bool)
    candidates = np.flatnonzero(~necessary)
    witnesses = np.flatnonzero(necessary)
    if len(candidates) and len(witnesses):
        local = _local_witnesses(P, candidates, witnesses, X)
        covered = np.zeros(len(candidates), dtype=bool)
        step = max(1, 2_000_000 // local.shape[1])
        for lo in range(0, len(candidates), step):
            covered[lo:lo + step] = arcs_cover(P[local[lo:lo + step]] - P[candidates[lo:lo + step], None])
        alive[candidates[covered]] = False
        candidates = candidates[~covered]
    covered = _cover_chunks(P, candidates, witnesses)
    alive[candidates[covered]] = False
    rest = candidates[~covered]
    if len(rest):  # at once against everything alive, each without itself; then re-certified
        removed = rest[_cover_chunks(P, rest, np.flatnonzero(alive), exclude_self=True)]
        alive[removed] = False
        if len(removed):
            alive[removed[~_cover_chunks(P, removed, np.flatnonzero(alive))]] = True
    keep = np.flatnonzero(alive)
    return PruneStats(keep, 0.0, points=points[keep])


# ----------------------------------------------------------------------------- sphere branch and bound

COVERED, NEEDED, UNDECIDED = 1, -1, 0


def _face_boxes(n: int, grid: int):
    """Level-0 boxes: ``grid^(n-1)`` per face ``y_face = 1``; integer corner index per free coordinate."""
    cells = np.stack(np.meshgrid(*[np.arange(grid)] * (n - 1), indexing="ij"), -1).reshape(-1, n - 1)
    face = np.repeat(np.arange(n), len(cells))
    return face, np.tile(cells, (n, 1))


def _geometry(face: np.ndarray, cell: np.ndarray, per_side: int, n: int):
    """Centres ``c`` and half-widths ``h`` (B, n) of boxes on the faces, ``per_side`` boxes per side."""
    free = np.array([[d for d in range(n) if d != f] for f in range(n)])
    rows = np.arange(len(face))[:, None]
    c = np.zeros((len(face), n))
    h = np.zeros((len(face), n))
    c[rows, free[face]] = -1.0 + (2.0 * cell + 1.0) / per_side
    h[rows, free[face]] = 1.0 / per_side
    c[np.arange(len(face)), face] = 1.0
    return c, h


@njit(cache=True)
def _lowest_on_lists(c, h, witnesses, parent, ptr, idx, second, guard):
    """The lowest witness at each box centre (and the next lowest) over the box's witness list, and the lists shortened for the box's children.

    ``c``, ``h`` (B, n): box centres and half-widths; box ``b`` inherits the list ``idx[ptr[p]:ptr[p + 1]]`` of
    its parent ``p = parent[b]`` (at the first level one list of every witness). A witness
    ``j`` is dropped from the box's list when a rigorous bound shows ``y'P_j y > y'P_k y`` on
    the whole box for the lowest witness ``k`` at the centre (and, with ``second``, also for
    the next lowest): with ``y = c + d`` and ``P_j`` positive semidefinite,

        y'(P_j - P_k)y >= c'(P_j - P_k)c - 2 sum_l h_l |((P_j - P_k)c)_l| - h'|P_k|h,

    and the bound must exceed ``guard sum (|c| + h)^2`` (round-off). Such a ``j`` is never the
    lowest (nor, with ``second``, the lowest but one) anywhere in the box, so the lowest
    witness at any point of the box, or of a box inside it, is on the list: ``index`` (B, 2)
    and ``value`` (B, 2) are those of the full witness set (up to ties). Returns ``index``,
    ``value`` and the boxes' shortened lists ``ptr``, ``idx``. Compiled with numba (cached
    on disk): a loop per box over its list.
    """
    B, n = c.shape
    index = np.zeros((B, 2), dtype=np.int64)
    value = np.full((B, 2), np.inf)
    out_ptr = np.zeros(B + 1, dtype=np.int64)
    total = 0
    longest = 0
    for b in range(B):
        length = ptr[parent[b] + 1] - ptr[parent[b]]
        total += length
        longest = max(longest, length)
    out_idx = np.empty(total, dtype=np.int64)
    v = np.empty(longest)
    Pc = np.empty((longest, n))
    quad = np.zeros(2)
    for b in range(B):
        lo, hi = ptr[parent[b]], ptr[parent[b] + 1]
        best, run = -1, -1
        best_v, run_v = np.inf, np.inf
        for t in range(hi - lo):
            j = idx[lo + t]
            s = 0.0
            for k in range(n):
                acc = 0.0
                for l in range(n):
                    acc += witnesses[j, k, l] * c[b, l]
                Pc[t, k] = acc
                s += acc * c[b, k]
            v[t] = s
            if s < best_v:
                run, run_v = best, best_v
                best, best_v = t, s
            elif s < run_v:
                run, run_v = t, s
        beaters = 2 if second and run >= 0 else 1
        for slot in range(beaters):
            k_t = best if slot == 0 else run
            q = 0.0
            for k in range(n):
                for l in range(n):
                    q += h[b, k] * abs(witnesses[idx[lo + k_t], k, l]) * h[b, l]
            quad[slot] = q
        margin = 0.0
        for k in range(n):
            margin += (abs(c[b, k]) + h[b, k]) ** 2
        margin *= guard
        count = out_ptr[b]
        for t in range(hi - lo):
            keep = False
            for slot in range(beaters):
                k_t = best if slot == 0 else run
                low = v[t] - v[k_t] - quad[slot]
                for k in range(n):
                    low -= 2.0 * h[b, k] * abs(Pc[t, k] - Pc[k_t, k])
                if not low > margin:
                    keep = True
            if keep:
                out_idx[count] = idx[lo + t]
                count += 1
        out_ptr[b + 1] = count
        index[b, 0], value[b, 0] = idx[lo + best], best_v
        if run >= 0:
            index[b, 1], value[b, 1] = idx[lo + run], run_v
    return index, value, out_ptr, out_idx[:out_ptr[B]]


def sphere_cover(candidates: np.ndarray, witnesses: np.ndarray, slack: float, exclude=None,
                 grid: int | None = None, max_depth: int = 30, max_boxes: int = 20_000,
                 return_points: bool = False, return_used: bool = False):
    """Branch and bound: is each candidate covered by the witnesses up to ``slack``?

    Parameters
    ----------
    candidates : ndarray, shape (C, n, n)
    witnesses : ndarray, shape (J, n, n)
    slack : float
        Relative slack ``s > 0`` (see the module docstring).
    exclude : ndarray of int, shape (C,), optional
        Index of the candidate itself among the witnesses (-1: not there).
    grid : int, optional
        Level-0 boxes per side of each face.
    max_depth, max_boxes : int
        Split levels, and open boxes per candidate, before giving up (UNDECIDED).
    return_points : bool
        Also return, per NEEDED candidate, the direction (C, n) where it beats the witnesses.
    return_used : bool
        Also return the witnesses each candidate's cover used: pairs
        (candidate index, witness index), two int arrays (a pair may repeat).

    Returns
    -------
    status : ndarray of int, shape (C,)
        ``COVERED`` (``min_j x'W_j x <= x'P x + s lambda_min(P) |x|^2`` for all
        ``x``), ``NEEDED`` (some ``x`` where ``x'Px`` beats every witness by more
        than ``(s/2) lambda_min(P)|x|^2``) or ``UNDECIDED``.
    """
    status, points, used = _sphere_search(candidates, witnesses, slack, exclude, grid, max_depth, max_boxes,
                                          return_used)
    out = (status,) + ((points,) if return_points else ()) + ((used,) if return_used else ())
    return out if len(out) > 1 else status


def _sphere_search(candidates, witnesses, slack, exclude, grid, max_depth, max_boxes, collect_used):
    """:func:`sphere_cover`: the status and the directions where candidates were found NEEDED."""
    C, n = len(candidates), candidates.shape[1]
    points = np.full((C, n), np.nan)
    exclude = np.full(C, -1) if exclude is None else np.asarray(exclude)
    status = np.full(C, UNDECIDED)
    used_cand, used_wit = [np.zeros(0, dtype=int)], [np.zeros(0, dtype=int)]
    if len(witnesses) - (exclude >= 0).astype(int).min(initial=0) <= 0:
        status[:] = NEEDED
        return status, points, (used_cand[0], used_wit[0])
    grid = grid or {2: 16, 3: 8, 4: 4}.get(n, 2)
    lam = np.linalg.eigvalsh(candidates)[:, 0] * (1.0 - 1e-9)
    guard = ROUND_OFF * n * (np.max(np.abs(candidates), axis=(1, 2)) + np.max(np.abs(witnesses)))
    box_face, box_cell = _face_boxes(n, grid)
    row_cand = np.repeat(np.arange(C), len(box_face))
    row_box = np.tile(np.arange(len(box_face)), C)
    children = np.array(list(itertools.product((0, 1), repeat=n - 1)))
    per_side = grid
    second = bool(np.any(exclude >= 0))
    list_guard = 4.0 * ROUND_OFF * n * np.max(np.abs(witnesses))
    ptr, idx = np.array([0, len(witnesses)]), np.arange(len(witnesses))
    parent = np.zeros(len(box_face), dtype=int)
    for _ in range(max_depth):
        c_box, h_box = _geometry(box_face, box_cell, per_side, n)
        # the lowest witness at each centre, from the box's list (the parent's, shortened)
        index, value, ptr, idx = _lowest_on_lists(c_box, h_box, witnesses, parent, ptr, idx, second, list_guard)
        local, needed_row, covered_row = _judge_rows(c_box, h_box, row_box, row_cand, candidates, witnesses, index,
                                                     value, exclude, lam, guard, slack)
        first_needed = (status[row_cand] == UNDECIDED) & needed_row
        points[row_cand[first_needed]] = c_box[row_box[first_needed]]
        status[row_cand[needed_row]] = NEEDED
        if collect_used:
            used_cand.append(row_cand[covered_row])
            used_wit.append(local[covered_row])
        open_row = ~covered_row & (status[row_cand] == UNDECIDED)
        still_open = np.bincount(row_cand[open_row], minlength=C) > 0
        status[(status == UNDECIDED) & ~still_open] = COVERED
        if not np.any(open_row):
            break
        # split every open box in 2^(n-1) children (halving every free coordinate)
        row_cand = np.repeat(row_cand[open_row], len(children))
        key = (len(children) * row_box[open_row])[:, None] + np.arange(len(children))
        within = (np.bincount(row_cand, minlength=C) <= max_boxes)[row_cand]  # others stay UNDECIDED
        row_cand, key = row_cand[within], key.reshape(-1)[within]
        if len(row_cand) == 0:
            break
        present = np.zeros(len(box_face) * len(children), dtype=bool)
        present[key] = True
        boxes = np.flatnonzero(present)
        row_box = (np.cumsum(present) - 1)[key]
        parent, child = np.divmod(boxes, len(children))
        box_face, box_cell = box_face[parent], 2 * box_cell[parent] + children[child]
        per_side *= 2
    return status, points, _used(used_cand, used_wit)


@njit(cache=True)
def _judge_rows(c_box, h_box, row_box, row_cand, candidates, witnesses, index, value, exclude, lam, guard, slack):
    """Per row (candidate ``a``, box ``b``): the lowest witness ``w`` at the centre other than
    ``a`` itself, whether ``a`` beats it there by more than ``(s/2) lambda_min |c|^2`` (NEEDED),
    and whether the bound (*) of the module docstring for ``E = P_w - P_a`` on the box is at most
    ``s lambda_min - guard sum (|c| + h)^2`` (covered). Compiled with numba (cached on disk).
    """
    R = len(row_box)
    n = c_box.shape[1]
    local = np.empty(R, dtype=np.int64)
    needed = np.zeros(R, dtype=np.bool_)
    covered = np.zeros(R, dtype=np.bool_)
    Ec = np.empty(n)
    for r in range(R):
        b, a = row_box[r], row_cand[r]
        slot = 1 if index[b, 0] == exclude[a] else 0
        w = index[b, slot]
        local[r] = w
        own, norm2, spread = 0.0, 0.0, 0.0
        for k in range(n):
            acc = 0.0
            for l in range(n):
                acc += candidates[a, k, l] * c_box[b, l]
            own += c_box[b, k] * acc
            norm2 += c_box[b, k] ** 2
            spread += (abs(c_box[b, k]) + h_box[b, k]) ** 2
        needed[r] = value[b, slot] - own > 0.5 * slack * lam[a] * norm2
        bound = 0.0
        for k in range(n):
            acc = 0.0
            for l in range(n):
                e = witnesses[w, k, l] - candidates[a, k, l]
                acc += e * c_box[b, l]
                bound += h_box[b, k] * abs(e) * h_box[b, l]
            Ec[k] = acc
        for k in range(n):
            bound += Ec[k] * c_box[b, k] + 2.0 * abs(Ec[k]) * h_box[b, k]
        covered[r] = bound <= slack * lam[a] - guard[a] * spread
    return local, needed, covered


def _used(cand: list, wit: list):
    """(candidate, witness) pairs of the covers (with repeats), from per-level lists."""
    return np.concatenate(cand), np.concatenate(wit)


def _mark_winners(P: np.ndarray, x: np.ndarray, margin: np.ndarray, necessary: np.ndarray,
                  points: np.ndarray, lists: bool = False) -> None:
    """At each direction ``x[r]`` (rows with ``nan`` skipped), the matrix beating all others by more
    than ``margin |x|^2`` is necessary: mark it and record the direction (in place)."""
    x = x[np.all(np.isfinite(x), axis=1)]
    x = x / np.linalg.norm(x, axis=1, keepdims=True)
    winner = np.full(len(x), -1)
    won, sample = _sample_winners(P, x, margin, 0.0, lists=lists)
    winner[sample] = won
    found = winner >= 0
    fresh = found & ~necessary[np.maximum(winner, 0)]
    necessary[winner[found]] = True
    points[winner[fresh]] = x[fresh]


def prune_sphere(P: np.ndarray, slack: float, samples: int | None = None,
                 hints: np.ndarray | None = None) -> PruneStats:
    """Certified pruning for any ``n >= 2`` by :func:`sphere_cover` (module docstring).

    1. Sampled directions, and the ``hints`` (K, n) (directions where each
       matrix is expected to win; ``nan`` rows: none): a matrix beating all
       others at one of them by more than the slack margin is necessary (kept,
       and a witness for the others).
    2. All other matrices are tested at once against those witnesses; covered
       ones are removed (covered by a subset of the kept set); at a direction
       where one beats them, the matrix beating every other there is necessary.
    3. The rest at once against every matrix still alive (each without itself).
    4. Removals of step 3 whose cover used a matrix removed in step 3 are
       re-certified against the final kept set; any that fails is restored, so
       every removed matrix is covered by the kept set.

    The returned ``points`` are directions where the kept matrices win (hints
    for the images of the next Riccati step).
    """
    n = P.shape[1]
    margin = 0.5 * slack * np.linalg.eigvalsh(P)[:, 0]
    X = sphere_directions(n, samples or {2: 1024, 3: 8192}.get(n, 16384))
    necessary, points = necessary_at_samples(P, X, margin, return_points=True, lists=True)
    if hints is not None:
        _mark_winners(P, hints, margin, necessary, points, lists=True)
    alive = np.ones(len(P), dtype=bool)
    candidates = np.flatnonzero(~necessary)
    if len(candidates) == 0:
        return PruneStats(np.arange(len(P)), points=points)
    status, found = sphere_cover(P[candidates], P[necessary], slack, return_points=True)
    alive[candidates[status == COVERED]] = False
    _mark_winners(P, found[status == NEEDED], margin, necessary, points, lists=True)
    rest = candidates[(status != COVERED) & ~necessary[candidates]]
    undecided = 0
    if len(rest):
        pool = np.flatnonzero(alive)
        status, found, (cand, wit) = sphere_cover(P[rest], P[pool], slack, exclude=np.searchsorted(pool, rest),
                                                  return_points=True, return_used=True)
        undecided = int(np.sum(status == UNDECIDED))
        points[rest] = found
        alive[rest[status == COVERED]] = False
        # a cover that used only matrices still alive holds against the final kept set
        relies = np.zeros(len(rest), dtype=bool)
        relies[cand[~alive[pool[wit]]]] = True
        removed = rest[(status == COVERED) & relies]
        if len(removed):
            recheck = sphere_cover(P[removed], P[alive], slack)
            alive[removed[recheck != COVERED]] = True
    keep = np.flatnonzero(alive)
    return PruneStats(keep, slack if len(keep) < len(P) else 0.0, undecided, points[keep])


# ----------------------------------------------------------------------------- LMI / pair certificate

def _pair_ratios(A_w: np.ndarray, pairs: np.ndarray, grid: int = 41) -> float:
    """``min`` over pairs and a grid of ``mu`` of ``lambda_max(mu A_i + (1 - mu) A_j)`` (certified)."""
    mus = np.linspace(0.0, 1.0, grid)[None, :, None, None]
    S = mus * A_w[pairs[:, 0]][:, None] + (1.0 - mus) * A_w[pairs[:, 1]][:, None]
    return float(np.min(np.linalg.eigvalsh(S)[..., -1]))


def _lmi_ratio(witnesses: np.ndarray, L_inv: np.ndarray) -> float:
    """``min t`` s.t. ``sum_j mu_j P_j <= t P``, ``mu`` in the simplex (cvxpy), certified a posteriori."""
    import cvxpy as cp

    A = [L_inv @ W @ L_inv.T for W in witnesses]
    A = [0.5 * (a + a.T) for a in A]
    n = A[0].shape[0]
    mu = cp.Variable(len(A), nonneg=True)
    t = cp.Variable()
    lhs = sum(mu[j] * A[j] for j in range(len(A)))
    problem = cp.Problem(cp.Minimize(t), [cp.sum(mu) == 1, t * np.eye(n) - lhs >> 0])
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.SolverError:
        return np.inf
    if mu.value is None:
        return np.inf
    weights = np.clip(mu.value, 0.0, None)
    weights /= weights.sum()
    return float(np.linalg.eigvalsh(sum(w * a for w, a in zip(weights, A)))[-1])


def _certified_ratio(P: np.ndarray, others: np.ndarray, ratio: np.ndarray, max_witnesses: int = 6) -> float:
    """A certified upper bound on ``max_{|x|=1} min_j x'P_j x / x'Px`` (inf when none is found)."""
    eig = np.linalg.eigvalsh(P)
    if eig[0] <= 1e-12 * max(eig[-1], 1e-300):
        return np.inf
    L_inv = np.linalg.inv(np.linalg.cholesky(P))
    counts = np.bincount(np.argmin(ratio, axis=0), minlength=len(others))
    witnesses = np.argsort(-counts)[:max_witnesses]
    witnesses = witnesses[counts[witnesses] > 0]
    A_w = L_inv @ others[witnesses] @ L_inv.T
    best = float(np.min(np.linalg.eigvalsh(A_w)[:, -1]))
    if len(witnesses) >= 2 and best > 1.0:
        pairs = np.array(list(itertools.combinations(range(len(witnesses)), 2)))
        best = min(best, _pair_ratios(A_w, pairs))
    if len(witnesses) > 2 and best > 1.0:
        best = min(best, _lmi_ratio(others[witnesses], L_inv))
    return best


def prune_lmi(P: np.ndarray, eps: float) -> PruneStats:
    """Sufficient convex-combination certificate with total step slack ``<= eps`` (module docstring).

    Drops with a certified ratio <= 1 are exact; the others compound, so their
    ratios multiply into the step's slack.
    """
    n = P.shape[1]
    X = sphere_directions(n, 64 * n * n)
    F = forms(P, X)
    necessary = sampled_necessary(F.T.copy(), relative=eps)
    alive = np.ones(len(P), dtype=bool)
    factor = 1.0
    for a in np.argsort(-np.trace(P, axis1=1, axis2=2)):
        if necessary[a]:
            continue
        others = np.flatnonzero(alive)
        others = others[others != a]
        if len(others) == 0:
            continue
        ratio = _certified_ratio(P[a], P[others], F[others] / F[a])
        if ratio <= 1.0:
            alive[a] = False
        elif factor * ratio <= 1.0 + eps:
            alive[a] = False
            factor *= ratio
    return PruneStats(np.flatnonzero(alive), factor - 1.0)


# ----------------------------------------------------------------------------- entry point

PRUNING = ("exact", "sphere", "dominance", "lmi")


def prune(P: np.ndarray, slack: float = 1e-10, method: str = "exact", hints: np.ndarray | None = None) -> PruneStats:
    """Remove matrices that do not lower ``min_a x' P[a] x`` by more than ``slack``.

    Parameters
    ----------
    P : ndarray, shape (K, n, n)
        Symmetric positive definite matrices.
    slack : float
        Relative slack ``s`` of one call (``"sphere"``, and ``"exact"`` for n >= 3;
        ``"lmi"``: the step's budget). The returned ``slack`` is what was used.
    method : {"exact", "sphere", "dominance", "lmi"}
        ``"exact"``: argmin in 1-D, arc cover in 2-D (slack 0), ``"sphere"`` for n >= 3.
    hints : ndarray, shape (K, n), optional
        Directions where each matrix is expected to be the minimum (``nan``: unknown);
        used by ``"sphere"`` and the 2-D arc cover to find necessary matrices without a test.
    """
    n = P.shape[1]
    if len(P) <= 1:
        return PruneStats(np.arange(len(P)))
    if method == "dominance":
        return PruneStats(dominance(P))
    if method == "lmi":
        return prune_lmi(P, slack)
    if n == 1:
        return PruneStats(np.array([int(np.argmin(P[:, 0, 0]))]))
    if n == 2 and method == "exact":
        return prune_2d(P, hints)
    return prune_sphere(P, slack, hints=hints)
