"""Pareto dominance: which points are non-dominated, the Pareto front itself, and Pareto ranks.

Internally everything is minimised. A point ``q`` dominates ``p`` when it is at least as good
in every objective and strictly better in at least one; identical points do not dominate each
other. The helpers return the "first occurrence" mask: a row is kept when no *other* row is at
least as good everywhere, except that among identical non-dominated rows the lowest-indexed one
is kept.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right

import numpy as np
from numpy.typing import ArrayLike

from mo_metrics._validation import (
    BoolArray,
    FloatArray,
    IndexArray,
    as_maximise,
    as_points,
    to_minimisation,
)

__all__ = ["is_nondominated", "pareto_front", "pareto_rank"]

# Below this many rows, pruning by a few strong points costs more than it saves.
_PRUNE_MIN_ROWS = 64
# Rows compared at once in the general-m filter (bounds the temporary boolean arrays).
_BLOCK_ROWS = 256


def is_nondominated(
    points: ArrayLike, /, *, maximise: bool | ArrayLike = True, keep_duplicates: bool = False
) -> BoolArray:
    """Mark the points that no other point dominates.

    A point dominates another when it is at least as good in every objective and strictly
    better in at least one. Identical points do not dominate each other.

    Parameters
    ----------
    points : array_like, shape (n_points, n_objectives)
        One row per point. An empty input gives an empty result.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised (the MORL convention); either one bool for all
        objectives or one per objective.
    keep_duplicates : bool, default False
        What to do with exact copies of a non-dominated point. ``False`` marks only the first
        occurrence (lowest row index) ``True``; ``True`` marks every copy ``True``.

    Returns
    -------
    numpy.ndarray of bool, shape (n_points,)
        ``True`` for the rows that are non-dominated.

    Raises
    ------
    ValueError
        If ``points`` is not 2-D, holds NaN or inf, or ``maximise`` has the wrong length.

    See Also
    --------
    pareto_front : the non-dominated rows themselves.

    Notes
    -----
    O(n log n) for two and three objectives (a sort plus a running minimum, respectively a
    sweep over a sorted staircase); for more objectives a sort followed by block-wise
    comparisons against the front found so far, O(n * |front| * m).

    Examples
    --------
    >>> import numpy as np
    >>> from mo_metrics import is_nondominated
    >>> P = np.array([[1.0, 3.0], [2.0, 2.0], [1.0, 1.0], [2.0, 2.0]])
    >>> is_nondominated(P)
    array([ True,  True, False, False])
    >>> is_nondominated(P, keep_duplicates=True)
    array([ True,  True, False,  True])
    >>> is_nondominated(P, maximise=False)
    array([False, False,  True, False])
    """
    X = as_points(points)
    n, m = X.shape
    if n == 0:
        return np.zeros(0, dtype=bool)
    minimised = to_minimisation(X, as_maximise(maximise, m))
    return nondominated_mask(minimised, keep_duplicates=bool(keep_duplicates))


def pareto_front(
    points: ArrayLike, /, *, maximise: bool | ArrayLike = True, keep_duplicates: bool = False
) -> FloatArray:
    """Return the non-dominated rows of ``points``, in their original order.

    Parameters
    ----------
    points : array_like, shape (n_points, n_objectives)
        One row per point.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised; one bool for all or one per objective.
    keep_duplicates : bool, default False
        ``False`` keeps only the first copy of identical non-dominated rows, ``True`` keeps all
        copies (see :func:`is_nondominated`).

    Returns
    -------
    numpy.ndarray of float, shape (n_front, n_objectives)
        A new array; the input is not modified. An empty 1-D input gives shape (0, 0).

    Raises
    ------
    ValueError
        If ``points`` is not 2-D, holds NaN or inf, or ``maximise`` has the wrong length.

    See Also
    --------
    is_nondominated : the boolean mask behind this function.

    Examples
    --------
    >>> from mo_metrics import pareto_front
    >>> pareto_front([[1, 3], [2, 2], [1, 1], [3, 0]])
    array([[1., 3.],
           [2., 2.],
           [3., 0.]])
    >>> pareto_front([[1, 3], [2, 2], [1, 1]], maximise=[True, False])
    array([[2., 2.],
           [1., 1.]])
    """
    X = as_points(points)
    mask = is_nondominated(X, maximise=maximise, keep_duplicates=keep_duplicates)
    return X[mask]


def pareto_rank(points: ArrayLike, /, *, maximise: bool | ArrayLike = True) -> IndexArray:
    """Non-dominated sorting: the index of the front each point belongs to (NSGA-II's rank).

    Front 0 is the set of non-dominated points; front k is the set of points that are
    non-dominated once fronts 0..k-1 are removed. Equivalently, a point's rank is one more
    than the highest rank of the points dominating it (0 if none does).

    Parameters
    ----------
    points : array_like, shape (n_points, n_objectives)
        One row per point. An empty input gives an empty result.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised (the MORL convention; moocore minimises by default);
        one bool for all objectives or one per objective.

    Returns
    -------
    numpy.ndarray of int, shape (n_points,)
        The rank of each row, from 0 up to the number of fronts minus 1; every rank in between
        occurs. Identical points do not dominate each other, so all copies of a point share
        its rank. The same ranks as ``moocore.pareto_rank`` (with ``maximise`` passed on).

    Raises
    ------
    ValueError
        If ``points`` is not 2-D, holds NaN or inf, or ``maximise`` has the wrong length.

    See Also
    --------
    is_nondominated : the mask of front 0 alone.

    Notes
    -----
    One objective: ranks of the distinct values. Two objectives: one pass in lexicographic
    order that places each point on the first front whose last point does not dominate it
    (a binary search), O(n log n). Three: the same pass with a 2-D staircase per front,
    O(n log^2 n). More: fronts peeled one at a time with :func:`is_nondominated`.

    Examples
    --------
    >>> from mo_metrics import pareto_rank
    >>> pareto_rank([[1, 5], [2, 2], [3, 3], [1, 1], [0, 6], [2, 2]])
    array([0, 1, 0, 2, 0, 1])
    >>> pareto_rank([[1, 5], [2, 2], [3, 3], [1, 1]], maximise=False)
    array([1, 1, 2, 0])
    >>> pareto_rank([[0, 0, 1], [0, 1, 0], [0, 0, 0]])
    array([0, 0, 1])
    """
    X = as_points(points)
    n, m = X.shape
    if n == 0:
        return np.zeros(0, dtype=np.intp)
    return pareto_ranks_min(to_minimisation(X, as_maximise(maximise, m)))


def pareto_ranks_min(X: FloatArray) -> IndexArray:
    """Pareto ranks (0 = non-dominated) of the rows of a minimisation problem."""
    n, m = X.shape
    if m == 1:
        return np.unique(X[:, 0], return_inverse=True)[1].reshape(n).astype(np.intp)
    if m == 2:
        return _ranks_2d(X)
    if m == 3:
        return _ranks_3d(X)
    ranks = np.empty(n, dtype=np.intp)
    remaining = np.arange(n)
    front = 0
    while len(remaining):
        first = nondominated_mask(X[remaining], keep_duplicates=True)
        ranks[remaining[first]] = front
        remaining = remaining[~first]
        front += 1
    return ranks


def _ranks_2d(X: FloatArray) -> IndexArray:
    # In lexicographic order every earlier point has no larger x, so the point of a front that
    # dominates the most is its last one (lowest y), and it dominates a later point p exactly
    # when it comes before p in (y, x) order (equal means a copy). Replacing points by their
    # (y, x) positions, fronts peel like patience sorting: each point goes on the first front
    # whose last key is not below its own, and the last keys stay sorted.
    n = len(X)
    order = lexsort_rows(X)
    S = X[order]
    by_y = np.lexsort((S[:, 0], S[:, 1]))
    T = S[by_y]
    new = np.ones(n, dtype=bool)
    np.any(T[1:] != T[:-1], axis=1, out=new[1:])
    key = np.empty(n, dtype=np.intp)
    key[by_y] = np.cumsum(new)
    last: list[int] = []
    found = []
    for k in key.tolist():
        rank = bisect_left(last, k)
        if rank == len(last):
            last.append(k)
        else:
            last[rank] = k
        found.append(rank)
    ranks = np.empty(n, dtype=np.intp)
    ranks[order] = found
    return ranks


def _ranks_3d(X: FloatArray) -> IndexArray:
    # In lexicographic order a point's dominators all come first, and each front keeps the 2-D
    # staircase (y ascending, z strictly descending) of its points so far, with the x of the
    # point behind each step: an earlier point dominates p unless it is a copy of p, and within
    # one front only copies share a (y, z) projection. Being dominated by front k implies being
    # dominated by front k - 1, so the first front that does not dominate p is found by binary
    # search.
    n = len(X)
    order = lexsort_rows(X)
    S = X[order]
    stairs: list[tuple[list[float], list[float], list[float]]] = []
    found = []
    for x, y, z in zip(S[:, 0].tolist(), S[:, 1].tolist(), S[:, 2].tolist(), strict=True):
        lo, hi = 0, len(stairs)
        while lo < hi:
            mid = (lo + hi) // 2
            sy, sz, sx = stairs[mid]
            pos = bisect_right(sy, y) - 1
            if pos >= 0 and sz[pos] <= z and not (sz[pos] == z and sy[pos] == y and sx[pos] == x):
                lo = mid + 1  # front mid dominates p
            else:
                hi = mid
        found.append(lo)
        if lo == len(stairs):
            stairs.append(([y], [z], [x]))
            continue
        sy, sz, sx = stairs[lo]
        pos = bisect_left(sy, y)
        if pos < len(sy) and sy[pos] == y and sz[pos] == z:
            continue  # a copy of a point already on this front
        end = pos
        while end < len(sy) and sz[end] >= z:  # steps p covers
            end += 1
        sy[pos:end] = [y]
        sz[pos:end] = [z]
        sx[pos:end] = [x]
    ranks = np.empty(n, dtype=np.intp)
    ranks[order] = found
    return ranks


def nondominated_mask(X: FloatArray, *, keep_duplicates: bool = False) -> BoolArray:
    """Non-dominated rows of a minimisation problem (see the module docstring for duplicates)."""
    n, m = X.shape
    if n <= 1:
        return np.ones(n, dtype=bool)
    if m == 1:
        column = X[:, 0]
        best: BoolArray = column == column.min()
        if keep_duplicates:
            return best
        mask = np.zeros(n, dtype=bool)
        mask[np.argmax(best)] = True
        return mask

    # Pruning pays off before the sequential 3-D sweep, and beyond one block for m >= 4.
    prune = n >= (_PRUNE_MIN_ROWS if m == 3 else 2 * _BLOCK_ROWS)
    candidates = prune_dominated(X) if m >= 3 and prune else None
    rows = X if candidates is None else X[candidates]
    order = lexsort_rows(rows)
    S = rows[order]
    if m == 2:
        keep = _first_nondominated_sorted_2d(S)
    elif m == 3:
        keep = _first_nondominated_sorted_3d(S)
    else:
        keep = _first_nondominated_sorted(S)
    if keep_duplicates:
        keep = _spread_to_copies(S, keep)

    kept = order[keep]
    if candidates is not None:
        kept = candidates[kept]
    mask = np.zeros(n, dtype=bool)
    mask[kept] = True
    return mask


def lexsort_rows(X: FloatArray) -> IndexArray:
    """Stable lexicographic order of the rows (first column most significant)."""
    return np.lexsort(X.T[::-1])


def duplicated_rows(X: FloatArray) -> tuple[BoolArray, BoolArray]:
    """Mark the rows with an identical copy elsewhere, and the copies after the first one."""
    n = len(X)
    has_copy = np.zeros(n, dtype=bool)
    later_copy = np.zeros(n, dtype=bool)
    if n < 2:
        return has_copy, later_copy
    order = lexsort_rows(X)  # stable: copies are adjacent, in row order
    S = X[order]
    same = (S[1:] == S[:-1]).all(axis=1)
    if same.any():
        has_copy[order[1:][same]] = True
        has_copy[order[:-1][same]] = True
        later_copy[order[1:][same]] = True
    return has_copy, later_copy


def prune_dominated(X: FloatArray) -> IndexArray:
    """Indices of the rows not strictly dominated by a handful of strong rows.

    On typical data a few well-chosen points dominate most of the others, so this cheap
    vectorised pass leaves the exact (sequential) filter with far fewer rows. Copies of a
    pruning point are never removed here, so duplicates are still resolved by the exact filter.
    """
    n, m = X.shape
    span = X.max(axis=0) - X.min(axis=0)
    span[span == 0] = 1.0
    # Minimisers of a few positive weightings of the range-scaled objectives: one central, one
    # tilted towards each objective (each minimiser is non-dominated).
    weightings = np.ones((m + 1, m))
    weightings[1:] += 2.0 * np.eye(m)
    pruners = dict.fromkeys((X @ (weightings / span).T).argmin(axis=0).tolist())
    columns = np.ascontiguousarray(X.T)
    dominated = np.zeros(n, dtype=bool)
    for p in pruners:
        q = X[p]
        no_better = columns[0] >= q[0]
        for j in range(1, m):
            no_better &= columns[j] >= q[j]
        suspects = np.flatnonzero(no_better)
        dominated[suspects[(X[suspects] > q).any(axis=1)]] = True
    return np.flatnonzero(~dominated)


def _first_nondominated_sorted_2d(S: FloatArray) -> BoolArray:
    # Rows are in lexicographic order, so every earlier row is no worse in the first objective;
    # a row survives only if it beats all earlier rows in the second.
    y = S[:, 1]
    keep = np.empty(len(S), dtype=bool)
    keep[0] = True
    np.less(y[1:], np.minimum.accumulate(y)[:-1], out=keep[1:])
    return keep


def _first_nondominated_sorted_3d(S: FloatArray) -> BoolArray:
    # Sweep in lexicographic order keeping the 2-D staircase (objectives 2 and 3) of the rows
    # kept so far: y ascending, z strictly descending, with sentinels at both ends.
    inf = float("inf")
    sy = [-inf, inf]
    sz = [inf, -inf]
    kept = []
    for i, (y, z) in enumerate(zip(S[:, 1].tolist(), S[:, 2].tolist(), strict=True)):
        pos = bisect_right(sy, y)
        if sz[pos - 1] <= z:
            continue  # an earlier row is no worse in all three objectives
        kept.append(i)
        end = pos
        while sz[end] >= z:
            end += 1
        if sy[pos - 1] == y:
            pos -= 1
        if end == pos:
            sy.insert(pos, y)
            sz.insert(pos, z)
        else:
            sy[pos] = y
            sz[pos] = z
            del sy[pos + 1 : end], sz[pos + 1 : end]
    keep = np.zeros(len(S), dtype=bool)
    keep[kept] = True
    return keep


def _first_nondominated_sorted(S: FloatArray) -> BoolArray:
    # In lexicographic order any row that is no worse than another comes before it, so a row
    # survives iff no kept earlier row is <= it everywhere. Comparing against the kept rows only
    # is enough: a discarded row is itself >= some kept row.
    n, m = S.shape
    keep = np.zeros(n, dtype=bool)
    front = np.empty((0, m))
    for start in range(0, n, _BLOCK_ROWS):
        block = S[start : start + _BLOCK_ROWS]
        out = np.zeros(len(block), dtype=bool)
        for lo in range(0, len(front), _BLOCK_ROWS):
            out |= no_worse_than(front[lo : lo + _BLOCK_ROWS], block).any(axis=0)
        out |= np.triu(no_worse_than(block, block), 1).any(axis=0)
        keep[start : start + len(block)] = ~out
        front = np.concatenate([front, block[~out]])
    return keep


def no_worse_than(A: FloatArray, B: FloatArray) -> BoolArray:
    """``out[i, j]`` is True when row ``A[i]`` is <= row ``B[j]`` in every objective."""
    # Objectives on the leading axis: the reduction then runs over whole 2-D slices, far faster
    # than reducing a (len(A), len(B), m) array over its short last axis.
    a = np.ascontiguousarray(A.T)
    b = a if B is A else np.ascontiguousarray(B.T)
    out: BoolArray = np.logical_and.reduce(a[:, :, None] <= b[:, None, :], axis=0)
    return out


def _spread_to_copies(S: FloatArray, keep: BoolArray) -> BoolArray:
    # In lexicographic (stable) order copies are adjacent and the first copy leads its run.
    same = (S[1:] == S[:-1]).all(axis=1)
    if not same.any():
        return keep
    starts: BoolArray = np.concatenate([[True], ~same])
    run: IndexArray = np.cumsum(starts) - 1
    return keep[np.flatnonzero(starts)][run]
