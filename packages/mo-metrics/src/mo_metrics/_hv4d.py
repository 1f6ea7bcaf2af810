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
        level = _level_one(ranks, by_rank, 0, n)
        if isinstance(level, np.ndarray):  # many rows are dominated: drop them, start again
            return hypervolume_4d(X[~level], ref)
        t, owner, source = level
    else:
        parts = []
        step = max(1, _MATRIX_CELLS // (n + 1))
        for a in range(0, n, step):
            level = _level_one(ranks, by_rank, a, min(n, a + step), restart=False)
            assert not isinstance(level, np.ndarray)
            parts.append(level)
        t = np.concatenate([part[0] for part in parts], axis=1)
        owner = np.concatenate([part[1] for part in parts])
        source = np.concatenate([part[2] for part in parts])
    depth = ref[3] - X[:, 3]
    coordinate = np.arange(3)[:, None]
    # Empty boxes have t = p in some coordinate, hence no volume.
    boxes = (values[coordinate, t] - values[coordinate, ranks]).prod(axis=0)
    volume = float(depth @ boxes)
    if len(owner):
        volume -= _limit_set_volumes(ranks.astype(np.intp), t, owner, source, values, depth)
    return volume


def _ranked(X: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense ranks of every column (shape (3, n); equal values share one), the rows sorted by
    each column (3, n), and the value of each rank (3, n + 1), ``ref`` from the last distinct
    value on, so rank n always stands for ``ref``."""
    n, d = X.shape
    columns = np.ascontiguousarray(X.T)
    order = np.argsort(columns, axis=1, kind="stable")
    ordered = np.take_along_axis(columns, order, axis=1)
    dense = np.zeros((d, n), dtype=np.intp)
    np.cumsum(ordered[:, 1:] != ordered[:, :-1], axis=1, out=dense[:, 1:])
    rows = np.arange(d)[:, None]
    ranks = np.empty((d, n), dtype=np.int16 if n < np.iinfo(np.int16).max else np.int32)
    ranks[rows, order] = dense
    values = np.repeat(ref[:, None], n + 1, axis=1)
    values[rows, dense] = ordered
    return ranks, order, values


def _level_one(
    ranks: np.ndarray, by_rank: np.ndarray, a: int, b: int, *, restart: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | np.ndarray:
    """Level one for rows a..b-1 against the rows before b.

    Returns the upper corners t (ranks, shape (3, b - a)) of the improvable boxes [p, t) and
    the (owner, source) pairs of every limit set: the earlier rows strictly inside the owner's
    box, sorted by owner and then by the source's x rank. Rows weakly dominated by an earlier
    row get empty boxes; as sources they are kept (they only cost time), unless ``restart``
    and more than a quarter of the rows are dominated: then only the mask of the dominated
    rows is returned, as filtering them and starting again is cheaper.
    """
    n = ranks.shape[1]
    dtype = ranks.dtype
    # Columns of the matrix for the cut in c: rows before b sorted by c, then one always-true
    # column that stands for "no cut" (the box reaches ref in c).
    columns = by_rank if b == n else np.stack([order[order < b] for order in by_rank])
    sorted_columns = np.empty((4, 3, b + 1), dtype=dtype)
    sorted_columns[:3, :, :b] = ranks[:, columns]
    sorted_columns[3, :, :b] = columns
    sorted_columns[:, :, b] = -1
    lowest_rank = np.empty((3, b + 1), dtype=dtype)
    lowest_rank[:, :b] = sorted_columns[[0, 1, 2], [0, 1, 2], :b]
    lowest_rank[:, b] = n
    own = ranks[:, a:b]
    rows = np.arange(a, b, dtype=dtype)[:, None]
    t = np.empty((3, b - a), dtype=dtype)
    for c, d, e in ((0, 1, 2), (1, 0, 2), (2, 0, 1)):
        earlier = np.less(sorted_columns[3, c][None, :], rows)
        cutters = np.less_equal(sorted_columns[d, c][None, :], own[d][:, None])
        cutters &= np.less_equal(sorted_columns[e, c][None, :], own[e][:, None])
        cutters &= earlier
        np.maximum(lowest_rank[c][cutters.argmax(axis=1)], own[c], out=t[c])
        if c == 0:
            earlier_by_x = earlier[:, :b]
            if restart:  # an earlier row no worse in y, z and x weakly dominates p: t_x = p_x
                dominated = t[0] == own[0]
                if 4 * int(np.count_nonzero(dominated)) > b - a:
                    return dominated
    nonempty = (t > own).all(axis=0)
    upper = np.where(nonempty, t[0], 0)  # nothing is inside an empty box
    by_x = sorted_columns[:3, 0, :b]
    inside = np.less(by_x[0][None, :], upper[:, None])
    inside &= np.less(by_x[1][None, :], t[1][:, None])
    inside &= np.less(by_x[2][None, :], t[2][:, None])
    inside &= earlier_by_x
    flat = np.flatnonzero(inside)
    local = flat // b
    return t, local + a, columns[0][flat - local * b]


def _limit_set_volumes(
    ranks: np.ndarray,
    t: np.ndarray,
    owner: np.ndarray,
    source: np.ndarray,
    values: np.ndarray,
    depth: np.ndarray,
) -> float:
    """Sum over the rows of depth times the 3-D hypervolume of the row's limit set; ``ranks``
    (intp) and ``t`` have shape (3, n)."""
    n_sets = t.shape[1]
    n_ranks = values.shape[1]
    of_source = ranks[:, source]
    of_owner = ranks[:, owner]
    limit = np.maximum(of_source, of_owner)
    size = np.bincount(owner, minlength=n_sets)
    by_y = None
    if int(size @ size) > _PRUNE_RATIO * len(owner):
        face = np.less_equal(of_source, of_owner)
        kept, by_y = _not_face_dominated(owner, limit, face, n_ranks)
        owner = owner[kept]
        limit = limit[:, kept]
        renumbered = np.full(len(face[0]), -1)
        renumbered[kept] = np.arange(len(kept))
        by_y = renumbered[by_y]
        by_y = by_y[by_y >= 0]
        size = np.bincount(owner, minlength=n_sets)
    if int(size @ size) > _GRID_CELLS:
        hi = list(t.astype(np.intp))
        volumes = _set_volumes(list(limit), owner, hi, n_sets, list(values))
        return float(depth @ volumes)
    if by_y is None:
        by_y = _sorted_within(owner, limit[1], n_ranks)
    return _grid_volumes(limit, owner, size, by_y, t, values, depth)


def _sorted_within(sets: np.ndarray, key: np.ndarray, n_ranks: int) -> np.ndarray:
    """Stable order of the points by (set, key)."""
    # Unique keys make the (fast, unstable) default sort stable.
    unique = (sets.astype(np.int64) * n_ranks + key) * len(sets) + np.arange(len(sets))
    return np.argsort(unique)


def _not_face_dominated(
    sets: np.ndarray, limit: np.ndarray, face: np.ndarray, n_ranks: int
) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the limit points that no face point of the same set dominates, and the order
    of all points by (set, y); ``limit`` and ``face`` have shape (3, n_points).

    A face point f of coordinate c equals its owner p in c and is free in the other two, a and
    b; every limit point is no better than p in c, so f dominates those no better in a and b.
    Sorted by (set, a), a running minimum of b over the face points before each point finds
    them (face points equal in a but after it in the order are missed, which only costs
    time). Points come sorted by (set, x): the passes with a = x need no sort; the pass with
    a = y uses the order by (set, y), which keeps equal points in the same relative order, so
    of identical limit points the first always stays.
    """
    by_y = _sorted_within(sets, limit[1], n_ranks)
    # Lowering each set's values below those of the sets before it segments the minima.
    lowered = limit[1:] - sets * n_ranks
    never = np.iinfo(lowered.dtype).max
    dominated = np.empty(len(sets), dtype=bool)
    dominated[0] = False
    for c, b, order in ((2, 1, None), (1, 2, None), (0, 2, by_y)):
        worse = lowered[b - 1] if order is None else lowered[b - 1][order]
        best = np.where(face[c] if order is None else face[c][order], worse, never)
        np.minimum.accumulate(best, out=best)
        hit = np.less_equal(best[:-1], worse[1:])
        if c == 2:
            dominated[1:] = hit
        elif order is None:
            dominated[1:] |= hit
        else:
            dominated[order[1:][hit]] = True
    return np.flatnonzero(~dominated), by_y


def _grid_volumes(
    P: np.ndarray,
    sets: np.ndarray,
    size: np.ndarray,
    by_y: np.ndarray,
    hi: np.ndarray,
    values: np.ndarray,
    depth: np.ndarray,
) -> float:
    """Sum over the sets of depth times the 3-D hypervolume of the set, on dense grids.

    ``P`` holds the (intp) ranks of the points, shape (3, n_points), sorted by (set, x);
    ``sets`` the set of each point, ``size`` the size of each set (some may be empty),
    ``by_y`` the order of the points by (set, y), ``hi`` the upper corner of each set (ranks,
    shape (3, n_sets)), above all of its points, and ``depth`` the weight of each set.

    Set s of k points gets a k x k grid: column B (a y position) holds, at x position A, the z
    of the point at A if its y position is at most B, else the top; a running minimum along A
    then gives the lowest z dominating cell (A, B). The columns of all sets lie end to end, and
    lowering each column's values below those of the columns before it keeps one minimum from
    leaking into the next.
    """
    n_points = len(sets)
    n_ranks = values.shape[1]
    start = np.cumsum(size) - size
    first = start[sets]
    y_position = np.empty(n_points, dtype=np.intp)
    y_position[by_y] = np.arange(n_points)
    y_position -= first
    # Widths of the x and y positions: up to the next point of the set, the last one up to hi.
    top = hi[:, sets]
    last = np.empty(n_points, dtype=bool)
    last[-1] = True
    np.not_equal(sets[1:], sets[:-1], out=last[:-1])
    ordered = np.stack([P[0], P[1][by_y]])
    upper = np.empty_like(ordered)
    upper[:, :-1] = ordered[:, 1:]
    upper = np.where(last, top[:2], upper)
    rows = np.arange(2)[:, None]
    width = values[rows, upper] - values[rows, ordered]
    # Column g (one per point slot: set sets[g], y position g - first[g]) has size[sets[g]] cells.
    length = size[sets]
    column_start = np.cumsum(length) - length
    n_cells = int(column_start[-1] + length[-1])
    row = np.arange(n_cells) - np.repeat(column_start - first, length)  # global x position
    covers = np.less_equal(y_position[row], np.repeat(np.arange(n_points) - first, length))
    ceiling = np.repeat(top[2], length)
    lowered = np.repeat(np.arange(n_points) * n_ranks, length)
    lowest = np.where(covers, P[2][row], ceiling)
    lowest -= lowered
    np.minimum.accumulate(lowest, out=lowest)
    lowest += lowered
    z = values[2]
    heights = z[ceiling] - z[lowest]
    heights *= width[0][row]
    areas = np.add.reduceat(heights, column_start) * width[1]
    return float(areas @ depth[sets])
