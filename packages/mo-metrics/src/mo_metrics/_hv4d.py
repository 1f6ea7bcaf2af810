"""Exact 4-D hypervolume in two vectorised levels: all-pairs matrices, then small dense grids.

Sorted by the fourth objective w, the hypervolume is the sum over points p of (ref_w - w_p)
times p's exclusive 3-D volume against the points before it (the sweep of HV4D, Guerreiro and
Fonseca 2017; ties in w may be swept in any order). That exclusive volume is p's box minus the
3-D hypervolume of the limit set {max(q, p)} of the earlier points q.

Level one treats every (p, q) pair at once as n x n boolean matrices over the ranks of x, y
and z (row p, column q). An earlier q no worse than p in two coordinates cuts p's box at
max(q_c, p_c) in the third (the *improvable box* [p, t)); with the columns sorted by q_c, the
lowest cut is the first true entry of a row, one ``argmax``. A p whose x-cut does not exceed
p_x is weakly dominated and adds nothing. The earlier points strictly inside [p, t) give the
limit points that remain, read off one more matrix whose columns are sorted by x, so the limit
set of every p comes out sorted by x.

Two reductions keep the limit sets small. A *face point* equals p in one coordinate c (its
source is no worse there) and is free in the other two; it dominates every limit point no better
in those two, which a running minimum over the x-sorted (or y-sorted) limit points finds. On
fronts this halves the limit sets; what remains is a handful of points per set.

Level two computes the 3-D hypervolume of every limit set at once on dense grids: a set of k
points gets a k x k grid over its own sorted x and y holding the lowest z dominating each cell
(one running minimum along x per y position), all sets laid end to end in flat arrays. A fixed
number of numpy calls whatever the number of sets; sets too large for grids go to the general
limit-set machinery of :mod:`mo_metrics._limit_sets`.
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
    blocks = n * (n + 1) > _MATRIX_CELLS
    if blocks:  # dominated rows cannot be found before the first block: filter them first
        X = X[nondominated_mask(X)]
        n = len(X)
    X = X[np.argsort(X[:, 3], kind="stable")]
    ranks, by_rank, values = _ranked(X[:, :3], ref[:3])
    if not blocks:
        t, dominated = _improvable_boxes(ranks, by_rank, 0, n)
        if 4 * int(np.count_nonzero(dominated)) > n:  # smaller matrices repay a second pass
            return hypervolume_4d(X[~dominated], ref)
        owner, source = _limit_pairs(ranks, by_rank[0], t, dominated, 0, n)
    else:
        parts = []
        step = max(1, _MATRIX_CELLS // (n + 1))
        for a in range(0, n, step):
            b = min(n, a + step)
            t_ab, dominated = _improvable_boxes(ranks, by_rank, a, b)
            parts.append((t_ab, *_limit_pairs(ranks, by_rank[0], t_ab, dominated, a, b)))
        t = [np.concatenate([part[0][c] for part in parts]) for c in range(3)]
        owner = np.concatenate([part[1] for part in parts])
        source = np.concatenate([part[2] for part in parts])
    exclusive = _box_volumes(ranks, t, values)
    if len(owner):
        wide = [r.astype(np.intp) for r in ranks]
        exclusive -= _limit_set_volumes(wide, [c.astype(np.intp) for c in t], owner, source, values)
    return float((ref[3] - X[:, 3]) @ exclusive)


def _ranked(
    X: np.ndarray, ref: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """Per-column dense ranks (equal values share one), the rows sorted by each column, and the
    value of each rank, ``ref`` from the last distinct value on (rank n is always ``ref``)."""
    n, d = X.shape
    order = np.argsort(X, axis=0, kind="stable")
    ordered = np.take_along_axis(X, order, axis=0)
    dense = np.zeros((n, d), dtype=np.intp)
    np.cumsum(ordered[1:] != ordered[:-1], axis=0, out=dense[1:])
    columns = np.arange(d)[None, :]
    ranks = np.empty((d, n), dtype=np.int16 if n < np.iinfo(np.int16).max else np.int32)
    ranks[columns, order] = dense
    values = np.repeat(ref[:, None], n + 1, axis=1)
    values[columns, dense] = ordered
    return list(ranks), list(np.ascontiguousarray(order.T)), list(values)


def _improvable_boxes(
    ranks: list[np.ndarray], by_rank: list[np.ndarray], a: int, b: int
) -> tuple[list[np.ndarray], np.ndarray]:
    """Upper corners t (rank arrays) of the improvable boxes [p, t) of rows a..b-1, and which of
    them are weakly dominated by an earlier row (their boxes are empty)."""
    n = len(ranks[0])
    dtype = ranks[0].dtype
    rows = np.arange(a, b, dtype=dtype)[:, None]
    own = [r[a:b] for r in ranks]
    t = []
    dominated = None
    for c in range(3):
        d, e = [k for k in range(3) if k != c]
        columns = by_rank[c]
        if b < n:
            columns = columns[columns < b]
        # A last, always-true column stands for "no cut": the box reaches ref there.
        cutters = np.less_equal(_extended(ranks[d][columns], -1)[None, :], own[d][:, None])
        cutters &= np.less_equal(_extended(ranks[e][columns], -1)[None, :], own[e][:, None])
        cutters &= np.less(_extended(columns.astype(dtype), -1)[None, :], rows)
        lowest = _extended(ranks[c][columns], n)[cutters.argmax(axis=1)]
        if c == 0:  # an earlier row no worse in y, z and x weakly dominates p
            dominated = lowest <= own[0]
        t.append(np.maximum(lowest, own[c]))
    assert dominated is not None
    return t, dominated


def _extended(row: np.ndarray, last: int) -> np.ndarray:
    out = np.empty(len(row) + 1, dtype=row.dtype)
    out[:-1] = row
    out[-1] = last
    return out


def _limit_pairs(
    ranks: list[np.ndarray],
    by_x: np.ndarray,
    t: list[np.ndarray],
    dominated: np.ndarray,
    a: int,
    b: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(owner, source) row pairs: the earlier, non-dominated sources strictly inside the
    improvable box of each owner in a..b-1 (``dominated`` flags rows a..b-1), sorted by owner
    and then by the source's x rank."""
    n = len(ranks[0])
    own = [r[a:b] for r in ranks]
    nonempty = (t[0] > own[0]) & (t[1] > own[1]) & (t[2] > own[2])
    # Nothing is inside an empty box, nor does a dominated row enter a limit set.
    upper = np.where(nonempty, t[0], 0)
    dtype = ranks[0].dtype
    after = np.arange(n, dtype=dtype)  # (earlier blocks' flags are lost: they only cost time)
    after[a:b][dominated] = n
    columns = by_x if b == n else by_x[by_x < b]
    inside = np.less(ranks[0][columns][None, :], upper[:, None])
    inside &= np.less(ranks[1][columns][None, :], t[1][:, None])
    inside &= np.less(ranks[2][columns][None, :], t[2][:, None])
    inside &= np.less(after[columns][None, :], np.arange(a, b, dtype=dtype)[:, None])
    flat = np.flatnonzero(inside)
    local = flat // len(columns)
    source = columns[flat - local * len(columns)]
    return local + a, source


def _box_volumes(
    lo: list[np.ndarray], hi: list[np.ndarray], values: list[np.ndarray]
) -> np.ndarray:
    volume = values[0][hi[0]] - values[0][lo[0]]
    for c in range(1, len(lo)):
        volume *= values[c][hi[c]] - values[c][lo[c]]
    return volume


def _limit_set_volumes(
    ranks: list[np.ndarray],
    t: list[np.ndarray],
    owner: np.ndarray,
    source: np.ndarray,
    values: list[np.ndarray],
) -> np.ndarray:
    """3-D hypervolume of the limit set of every row (0 for rows without one); ``ranks`` are
    the intp ranks of x, y and z, ``t`` the upper corners of the boxes."""
    n_sets = len(t[0])
    n_ranks = len(values[0])
    of_source = [r[source] for r in ranks]
    of_owner = [r[owner] for r in ranks]
    limit = [np.maximum(q, p) for q, p in zip(of_source, of_owner, strict=True)]
    size = np.bincount(owner, minlength=n_sets)
    by_y = None
    if int(size @ size) > _PRUNE_RATIO * len(owner):
        face = [np.less_equal(q, p) for q, p in zip(of_source, of_owner, strict=True)]
        kept, by_y = _not_face_dominated(owner, limit, face, n_ranks)
        if kept is not None:
            owner = owner[kept]
            limit = [c[kept] for c in limit]
            renumbered = np.full(len(of_owner[0]), -1)
            renumbered[kept] = np.arange(len(kept))
            by_y = renumbered[by_y]
            by_y = by_y[by_y >= 0]
            size = np.bincount(owner, minlength=n_sets)
    if int(size @ size) > _GRID_CELLS:
        return _set_volumes(limit, owner, t, n_sets, values)
    if by_y is None:
        by_y = _sorted_within(owner, limit[1], n_ranks)
    return _grid_volumes(limit, owner, size, by_y, t, values)


def _sorted_within(sets: np.ndarray, key: np.ndarray, n_ranks: int) -> np.ndarray:
    """Stable order of the points by (set, key)."""
    # Unique keys make the (fast, unstable) default sort stable.
    unique = (sets.astype(np.int64) * n_ranks + key) * len(sets) + np.arange(len(sets))
    return np.argsort(unique)


def _not_face_dominated(
    sets: np.ndarray, limit: list[np.ndarray], face: list[np.ndarray], n_ranks: int
) -> tuple[np.ndarray | None, np.ndarray]:
    """Indices of the limit points that no face point of the same set dominates (None if there
    is no face point), and the order of all points by (set, y).

    A face point f of coordinate c equals its owner p in c and is free in the other two, a and
    b; every limit point is no better than p in c, so f dominates those no better in a and b.
    Sorted by (set, a), a running minimum of b over the face points before each point finds
    them (face points equal in a but after it in the order are missed, which only costs
    time). Points come sorted by (set, x): the passes with a = x need no sort; the pass with
    a = y uses the order by (set, y), which keeps equal points in the same relative order, so
    of identical limit points the first always stays.
    """
    by_y = _sorted_within(sets, limit[1], n_ranks)
    if not (face[0].any() or face[1].any() or face[2].any()):
        return None, by_y
    offset = sets.astype(np.int64) * n_ranks
    # Lowering each set's values below those of the sets before it segments the minima.
    lowered = [c - offset for c in limit]
    dominated = np.zeros(len(sets), dtype=bool)
    never = np.iinfo(np.int64).max
    for c, b, order in ((2, 1, None), (1, 2, None), (0, 2, by_y)):
        if not face[c].any():
            continue
        worse = lowered[b] if order is None else lowered[b][order]
        is_face = face[c] if order is None else face[c][order]
        best = np.where(is_face, worse, never)
        np.minimum.accumulate(best, out=best)
        hit = np.less_equal(best[:-1], worse[1:])
        if order is None:
            dominated[1:] |= hit
        else:
            dominated[order[1:][hit]] = True
    return np.flatnonzero(~dominated), by_y


def _grid_volumes(
    P: list[np.ndarray],
    sets: np.ndarray,
    size: np.ndarray,
    by_y: np.ndarray,
    hi: list[np.ndarray],
    values: list[np.ndarray],
) -> np.ndarray:
    """3-D hypervolume of every set on dense grids.

    ``P`` holds the (intp) rank arrays of x, y and z, sorted by (set, x); ``sets`` the set of
    each point, ``size`` the size of each set (some may be empty), ``by_y`` the order of the points by (set,
    y) and ``hi`` the upper corner of each set, above all of its points.

    Set s of k points gets a k x k grid: column B (a y position) holds, at x position A, the z
    of the point at A if its y position is at most B, else the top; a running minimum along A
    then gives the lowest z dominating cell (A, B). The columns of all sets lie end to end, and
    lowering each column's values below those of the columns before it keeps one minimum from
    leaking into the next.
    """
    n_points = len(sets)
    n_ranks = len(values[0])
    start = np.cumsum(size) - size
    first = start[sets]
    y_position = np.empty(n_points, dtype=np.intp)
    y_position[by_y] = np.arange(n_points)
    y_position -= first
    nonempty = np.flatnonzero(size)
    last = start[nonempty] + size[nonempty] - 1
    width = []
    for c, order in ((0, None), (1, by_y)):
        ordered = P[c] if order is None else P[c][order]
        upper = np.empty_like(ordered)
        upper[:-1] = ordered[1:]
        upper[last] = hi[c][nonempty]
        width.append(values[c][upper] - values[c][ordered])
    # Column g (one per point slot: set sets[g], y position g - first[g]) has size[sets[g]] cells.
    length = size[sets]
    column_start = np.cumsum(length) - length
    n_cells = int(column_start[-1] + length[-1])
    row = np.arange(n_cells) - np.repeat(column_start - first, length)  # global x position
    covers = np.less_equal(y_position[row], np.repeat(np.arange(n_points) - first, length))
    top = np.repeat(hi[2][sets], length)
    lowered = np.repeat(np.arange(n_points) * n_ranks, length)
    lowest = np.where(covers, P[2][row], top)
    lowest -= lowered
    np.minimum.accumulate(lowest, out=lowest)
    lowest += lowered
    z = values[2]
    heights = z[top] - z[lowest]
    heights *= width[0][row]
    areas = np.add.reduceat(heights, column_start) * width[1]
    return np.bincount(sets, weights=areas, minlength=len(size))
