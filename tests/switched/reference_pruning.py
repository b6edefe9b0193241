"""Frozen slow reference of the sphere branch and bound (:func:`sensorplan.solvers.switched.pruning.sphere_cover`).

The numpy implementation before the per-box witness lists and the compiled row tests: at
every level the lowest witness at each box centre is found among *all* witnesses (a
matrix product), and every (candidate, box) row is judged with numpy gathers. Kept so that
the fast search can be checked against it (same verdicts); the box geometry and the
verdict codes are the package's.
"""
import itertools

import numpy as np

from sensorplan.solvers.switched.pruning import COVERED, NEEDED, ROUND_OFF, UNDECIDED, _face_boxes, _geometry


def _two_lowest(points: np.ndarray, witnesses: np.ndarray, second: bool, single: bool = False,
                budget: int = 2_000_000):
    """Per point the lowest witness and its value, and (``second``) the next lowest.

    ``points`` (B, n) -> ``index``, ``value`` of shape (B, 2) (a chunked matrix product).
    With ``single`` (and not ``second``) the lowest is found in single precision
    and its value recomputed in double: it may then be a witness within about
    1e-6 relative of the lowest, which costs the search some splits but proves
    nothing wrong (any witness serves a cover); only a NEEDED verdict may be
    spurious, so the caller must re-check those.
    """
    B, n = points.shape
    outer = (points[:, :, None] * points[:, None, :]).reshape(B, n * n)
    flat = witnesses.reshape(len(witnesses), n * n)
    index = np.zeros((B, 2), dtype=int)
    value = np.full((B, 2), np.inf)
    step = max(1, budget // len(witnesses))
    if single and not second:
        flat32, outer32 = flat.T.astype(np.float32), outer.astype(np.float32)
        for lo in range(0, B, step):
            index[lo:lo + step, 0] = np.argmin(outer32[lo:lo + step] @ flat32, axis=1)
        value[:, 0] = np.einsum("bk,bk->b", outer, flat[index[:, 0]])
        return index, value
    for lo in range(0, B, step):
        values = outer[lo:lo + step] @ flat.T
        rows = np.arange(len(values))
        best = np.argmin(values, axis=1)
        index[lo:lo + step, 0], value[lo:lo + step, 0] = best, values[rows, best]
        if values.shape[1] > 1:
            values[rows, best] = np.inf
            runner = np.argmin(values, axis=1)
            index[lo:lo + step, 1], value[lo:lo + step, 1] = runner, values[rows, runner]
    return index, value


def _upper_bound(E: np.ndarray, c: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``>= max_{|y - c| <= h} y'Ey`` (elementwise box), ``E`` (R, n, n), ``c``, ``h`` (R, n) -> (R,)."""
    Ec = np.einsum("rkl,rl->rk", E, c)
    return (np.einsum("rk,rk->r", Ec, c) + 2.0 * np.einsum("rk,rk->r", np.abs(Ec), h)
            + np.einsum("rk,rkl,rl->r", h, np.abs(E), h))


def _split(row_cand: np.ndarray, face: np.ndarray, cell: np.ndarray):
    """Each box into ``2^(n-1)`` children (halving every free coordinate)."""
    children = np.array(list(itertools.product((0, 1), repeat=cell.shape[1])))
    count = len(children)
    return (np.repeat(row_cand, count), np.repeat(face, count),
            2 * np.repeat(cell, count, axis=0) + np.tile(children, (len(cell), 1)))


def _unique_boxes(face: np.ndarray, cell: np.ndarray, per_side: int):
    """Distinct boxes among the rows (boxes are shared by candidates) and each row's box."""
    n_free = cell.shape[1]
    if float(per_side) ** n_free * (n_free + 1) < 2.0 ** 62:
        key = face.astype(np.int64)
        for j in range(n_free):
            key = key * per_side + cell[:, j]
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    else:
        _, first, inverse = np.unique(np.column_stack([face, cell]), axis=0, return_index=True,
                                      return_inverse=True)
    return face[first], cell[first], inverse.reshape(-1)



def sphere_cover(candidates: np.ndarray, witnesses: np.ndarray, slack: float, exclude=None,
                 grid: int | None = None, max_depth: int = 30, max_boxes: int = 20_000,
                 return_points: bool = False, single: bool = False, return_used: bool = False):
    """The full-list branch and bound; arguments and verdicts as the package's ``sphere_cover``."""
    status, points, used = _sphere_search(candidates, witnesses, slack, exclude, grid, max_depth, max_boxes, single)
    out = (status,) + ((points,) if return_points else ()) + ((used,) if return_used else ())
    return out if len(out) > 1 else status


def _sphere_search(candidates, witnesses, slack, exclude, grid, max_depth, max_boxes, single):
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
    face, cell = _face_boxes(n, grid)
    row_cand = np.repeat(np.arange(C), len(face))
    face, cell = np.tile(face, C), np.tile(cell, (C, 1))
    per_side = grid
    for _ in range(max_depth):
        box_face, box_cell, box = _unique_boxes(face, cell, per_side)
        c_box, h_box = _geometry(box_face, box_cell, per_side, n)
        second = bool(np.any(exclude >= 0))
        index, value = _two_lowest(c_box, witnesses, second, single)  # the lowest witness at each centre
        own = index[box, 0] == exclude[row_cand]
        local = np.where(own, index[box, 1], index[box, 0])
        env_centre = np.where(own, value[box, 1], value[box, 0])
        c, h = c_box[box], h_box[box]
        P = candidates[row_cand]
        own_centre = np.einsum("ri,rij,rj->r", c, P, c)
        needed_row = env_centre - own_centre > 0.5 * slack * lam[row_cand] * np.sum(c * c, axis=1)
        first_needed = (status[row_cand] == UNDECIDED) & needed_row
        points[row_cand[first_needed]] = c[first_needed]
        status[row_cand[needed_row]] = NEEDED
        threshold = slack * lam[row_cand] - guard[row_cand] * np.sum((np.abs(c) + h) ** 2, axis=1)
        covered_row = _upper_bound(witnesses[local] - P, c, h) <= threshold
        used_cand.append(row_cand[covered_row])
        used_wit.append(local[covered_row])
        open_row = ~covered_row & (status[row_cand] == UNDECIDED)
        status[np.setdiff1d(np.flatnonzero(status == UNDECIDED), row_cand[open_row])] = COVERED
        if not np.any(open_row):
            return status, points, _used(used_cand, used_wit)
        row_cand, face, cell = _split(row_cand[open_row], face[open_row], cell[open_row])
        per_side *= 2
        within = (np.bincount(row_cand, minlength=C) <= max_boxes)[row_cand]  # others stay UNDECIDED
        row_cand, face, cell = row_cand[within], face[within], cell[within]
        if len(row_cand) == 0:
            return status, points, _used(used_cand, used_wit)
    return status, points, _used(used_cand, used_wit)


def _used(cand: list, wit: list):
    """Distinct (candidate, witness) pairs of the covers, from per-level lists."""
    pairs = np.unique(np.column_stack([np.concatenate(cand), np.concatenate(wit)]), axis=0)
    return pairs[:, 0], pairs[:, 1]
