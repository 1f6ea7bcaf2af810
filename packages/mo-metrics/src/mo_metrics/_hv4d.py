"""Exact 4-D hypervolume in two vectorised levels: all-pairs matrices, then tiny dense grids.

Sorted by the fourth objective w, the hypervolume is the sum over points p of (ref_w - w_p)
times p's exclusive 3-D volume against the points before it (the sweep of HV4D, Guerreiro and
Fonseca 2017; ties in w may be swept in any order). That exclusive volume is p's box minus the
3-D hypervolume of the limit set {max(q, p)} of the earlier q.

Level one treats every (p, q) pair at once as n x n matrices over the ranks of x, y and z (row p,
column q): which earlier rows weakly dominate p (p then adds nothing and is dropped as a
limit-set source), the *improvable box* of p (an earlier q no worse than p in two coordinates
cuts p's box at max(q_c, p_c) in the third, so the exclusive region lies in [p, t)) and the
earlier points strictly inside [p, t), whose limit points are all that remains. On fronts these
limit sets hold a handful of points.

Level two computes the 3-D hypervolume of every limit set at once on dense grids: a set of k
points gets a k x k grid over its own sorted x and y holding the lowest z dominating each cell
(a scatter, then a running minimum along each axis, segmented by offsetting each row's values),
all sets laid end to end in flat arrays. A fixed number of numpy calls, whatever the number of
sets; sets too large for grids go to the general limit-set machinery.
"""

from __future__ import annotations

import numpy as np

from mo_metrics._limit_sets import _set_volumes
from mo_metrics.dominance import nondominated_mask

__all__ = ["hypervolume_4d"]

# Largest n x n matrix level one builds in one piece; larger sets are done in blocks of rows.
_MATRIX_CELLS = 1 << 20
# Level two uses dense grids while the grids of all limit sets hold at most this many cells.
_GRID_CELLS = 1 << 20
# Drop face-dominated limit points when the grids would hold this many cells per limit point.
_PRUNE_RATIO = 4


def hypervolume_4d(X: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume of a 4-D minimisation set whose rows are all strictly below ``ref``."""
    n = len(X)
    if n * n > _MATRIX_CELLS:  # blocks cannot mask dominated columns up front: filter first
        X = X[nondominated_mask(X)]
        n = len(X)
    X = X[np.argsort(X[:, 3], kind="stable")]
    ranks, values = _ranked(X[:, :3], ref[:3])
    depth = ref[3] - X[:, 3]
    if n * n <= _MATRIX_CELLS:
        rows = np.arange(n)
        earlier = rows[None, :] < rows[:, None]
        no_worse = [np.less_equal(r[None, :], r[:, None]) for r in ranks]
        dominated = (no_worse[0] & no_worse[1] & no_worse[2] & earlier).any(axis=1)
        if dominated.any():
            if 4 * int(dominated.sum()) > n:  # smaller matrices pay for the second pass
                keep = ~dominated
                return hypervolume_4d(X[keep], ref)
            earlier &= ~dominated[None, :]
        t, owner, source = _level_one(ranks, 0, n, no_worse, earlier)
    else:
        parts = []
        step = max(1, _MATRIX_CELLS // n)
        for a in range(0, n, step):
            b = min(n, a + step)
            rows = np.arange(a, b)
            earlier = np.arange(b)[None, :] < rows[:, None]
            no_worse = [np.less_equal(r[None, :b], r[a:b, None]) for r in ranks]
            parts.append(_level_one(ranks, a, b, no_worse, earlier))
        t = [np.concatenate([p[0][c] for p in parts]) for c in range(3)]
        owner = np.concatenate([p[1] for p in parts])
        source = np.concatenate([p[2] for p in parts])
    nonempty = (t[0] > ranks[0]) & (t[1] > ranks[1]) & (t[2] > ranks[2])
    exclusive = _box_volumes(ranks, t, values)
    exclusive[~nonempty] = 0.0
    if len(owner):
        limit = [np.maximum(r[source], r[owner]) for r in ranks]
        size = np.bincount(owner, minlength=n)
        if int(size @ size) > _PRUNE_RATIO * len(owner):
            face = [np.less_equal(r[source], r[owner]) for r in ranks]
            keep = _not_face_dominated(owner, limit, face, n + 1)
            if keep is not None:
                owner = owner[keep]
                limit = [c[keep] for c in limit]
        starts = np.empty(len(owner), dtype=bool)
        starts[0] = True
        np.not_equal(owner[1:], owner[:-1], out=starts[1:])
        owners = owner[starts]
        sets = np.cumsum(starts) - 1
        hi = [c[owners] for c in t]
        exclusive[owners] -= _limit_set_volumes(limit, sets, hi, values)
    return float(depth @ exclusive)


def _ranked(X: np.ndarray, ref: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per-column ranks (equal values share one, ``ref`` is rank n) and the value of each rank."""
    n = len(X)
    dtype = np.int16 if n < np.iinfo(np.int16).max else np.int32
    ranks, values = [], []
    for c in range(X.shape[1]):
        column = X[:, c]
        ordered = np.sort(column)
        ranks.append(np.searchsorted(ordered, column).astype(dtype))
        values.append(np.append(ordered, ref[c]))
    return ranks, values


def _level_one(
    ranks: list[np.ndarray],
    a: int,
    b: int,
    no_worse: list[np.ndarray],
    earlier: np.ndarray,
) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Improvable boxes [p, t) of rows a..b-1 and their limit-set pairs (owner row, source row).

    ``no_worse[c][i, j]`` says whether row j is no worse than row a + i in coordinate c;
    ``earlier[i, j]`` whether row j may enter row a + i's limit set (it is swept before it and
    not dominated). Pairs come sorted by owner.
    """
    n = len(ranks[0])  # the rank of ref
    width = earlier.shape[1]
    own = [r[a:b] for r in ranks]
    t = []
    for c in range(3):
        d, e = [k for k in range(3) if k != c]
        cutters = no_worse[d] & no_worse[e]
        cutters &= earlier
        # min over cutters of max(q_c, p_c) is max(min q_c, p_c); no cutter leaves the rank of ref.
        lowest = np.where(cutters, ranks[c][None, :width], n).min(axis=1)
        t.append(np.maximum(lowest, own[c]))
    nonempty = (t[0] > own[0]) & (t[1] > own[1]) & (t[2] > own[2])
    first = np.where(nonempty, t[0], 0)  # nothing lies inside an empty box
    inside = np.less(ranks[0][None, :width], first[:, None])
    inside &= np.less(ranks[1][None, :width], t[1][:, None])
    inside &= np.less(ranks[2][None, :width], t[2][:, None])
    inside &= earlier
    owner, source = np.nonzero(inside)
    return t, owner + a, source


def _not_face_dominated(
    owner: np.ndarray, limit: list[np.ndarray], face: list[np.ndarray], n_ranks: int
) -> np.ndarray | None:
    """Mask of the limit points that no *face point* of the same owner dominates, or None.

    A face point f of coordinate c equals its owner p in c (its source is no worse than p there)
    and, lying inside the improvable box, is free in the other two, a and b. Every limit point is
    no better than p in c, so f dominates those no better in a and b. Sorted by (owner, a, b), a
    running minimum of b over the face points before each limit point finds them all; equal
    limit points are sorted by index in every pass, so the first copy always stays.
    """
    if not (face[0].any() or face[1].any() or face[2].any()):
        return None
    n = len(owner)
    offset = owner.astype(np.int64) * n_ranks
    # Lowering each owner's values below those of the owners before it segments the minima.
    lowered = [c - offset for c in limit]
    dominated = np.zeros(n, dtype=bool)
    never = np.iinfo(np.int64).max
    for c in range(3):
        if not face[c].any():
            continue
        a, b = [k for k in range(3) if k != c]
        order = np.argsort((offset + limit[a]) * n_ranks + limit[b], kind="stable")
        worse = lowered[b][order]
        best = np.where(face[c][order], worse, never)
        np.minimum.accumulate(best, out=best)
        hit = np.less_equal(best[:-1], worse[1:])
        dominated[order[1:][hit]] = True
    return ~dominated


def _box_volumes(
    lo: list[np.ndarray], hi: list[np.ndarray], values: list[np.ndarray]
) -> np.ndarray:
    volume = values[0][hi[0]] - values[0][lo[0]]
    for c in range(1, len(lo)):
        volume *= values[c][hi[c]] - values[c][lo[c]]
    return volume


def _limit_set_volumes(
    P: list[np.ndarray], sets: np.ndarray, hi: list[np.ndarray], values: list[np.ndarray]
) -> np.ndarray:
    """3-D hypervolume of every set: ``P`` holds the rank arrays of x, y and z, ``sets`` the set
    of each point (non-decreasing, 0..S-1), ``hi`` the upper corner of each set, above all of
    its points (rank arrays).

    Set s of k points gets a k x k grid: column B (a y position) holds, at x position A, the z
    of the point at A if its y position is at most B, else the top; a running minimum along A
    then gives the lowest z dominating cell (A, B). Columns of all sets lie end to end, and
    lowering each column's values below those of the columns before it keeps one minimum from
    leaking into the next.
    """
    n_sets = len(hi[0])
    size = np.bincount(sets, minlength=n_sets)
    n_cells = int(size @ size)
    if n_cells > _GRID_CELLS:
        return _set_volumes(P, sets, hi, n_sets, values)
    n_points = len(sets)
    n_ranks = len(values[0])
    start = np.cumsum(size) - size
    first = start[sets]
    # Sorted by (set, x) and (set, y): positions within the set and the width of each position.
    by_x = np.argsort(sets.astype(np.int64) * n_ranks + P[0], kind="stable")
    by_y = np.argsort(sets.astype(np.int64) * n_ranks + P[1], kind="stable")
    y_position = np.empty(n_points, dtype=np.intp)
    y_position[by_y] = np.arange(n_points)
    y_position -= first
    width = []
    for c, order in ((0, by_x), (1, by_y)):
        ordered = P[c][order]
        upper = np.empty_like(ordered)
        upper[:-1] = ordered[1:]
        upper[start + size - 1] = hi[c]
        width.append(values[c][upper] - values[c][ordered])
    row_y = y_position[by_x]  # y position of the point at each x position
    row_z = P[2][by_x]
    # Column g (one per point slot: set sets[g], y position g - first[g]) has size[sets[g]] cells.
    length = size[sets]
    column_start = np.cumsum(length) - length
    row = np.arange(n_cells) - np.repeat(column_start - first, length)  # global x position
    covers = np.less_equal(row_y[row], np.repeat(np.arange(n_points) - first, length))
    top = np.repeat(hi[2][sets], length)
    dtype = np.int32 if n_points * n_ranks < np.iinfo(np.int32).max else np.int64
    lowered = np.repeat(np.arange(n_points, dtype=dtype) * n_ranks, length)
    lowest = np.where(covers, row_z[row], top).astype(dtype)
    lowest -= lowered
    np.minimum.accumulate(lowest, out=lowest)
    lowest += lowered
    z = values[2]
    heights = z[top] - z[lowest]
    heights *= width[0][row]
    areas = np.add.reduceat(heights, column_start) * width[1]
    return np.bincount(sets, weights=areas, minlength=n_sets)
