"""Exact hypervolume and exclusive hypervolume contributions, for any number of objectives.

Internally everything is minimised and only points strictly better than the reference point in
every objective are kept. The algorithm depends on the number of objectives m:

- m = 1, 2: a sort and a running minimum, O(n log n), fully vectorised.
- m = 3: a sweep over the third objective keeping the 2-D staircase of the first two in sorted
  lists (bisect), O(n log n); every point adds its exclusive area times its remaining depth.
- m >= 4, tiny sets (a full grid of at most 8000 cells): a dense grid over m-1 objectives, no
  Python loop over points.
- m >= 4 otherwise: exclusive volumes against limit sets (the WFG identity), computed for all
  points of a recursion level at once in flat numpy arrays, with two cheap reductions that keep
  the limit sets of fronts tiny (see :mod:`mo_metrics._limit_sets`). O(n^2) pairs at the top
  level; the deeper levels depend on the data, exponentially in m in the worst case.

Exclusive contributions for m >= 3 use the same machinery: each point's box against the limit
set of all other points, every point at once.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np
from numpy.typing import ArrayLike

from mo_metrics._limit_sets import limit_set_contributions, limit_set_hypervolume
from mo_metrics._validation import as_maximise, as_points, as_ref, to_minimisation
from mo_metrics.dominance import duplicated_rows, nondominated_mask, prune_dominated

__all__ = ["hypervolume", "hypervolume_contributions"]

# Sets whose full grid over m-1 objectives has at most this many cells use the dense method.
_DENSE_GRID_CELLS = 8000


def hypervolume(
    points: ArrayLike, /, ref: ArrayLike, *, maximise: bool | ArrayLike = True
) -> float:
    """Exact hypervolume of a point set with respect to a reference point.

    The hypervolume (Definition 1 of the PG-Meta-MORL paper) is the measure of the region
    dominated by at least one point and dominating the reference point.

    Parameters
    ----------
    points : array_like, shape (n_points, n_objectives)
        One row per point; any number of objectives m >= 1. Dominated points, duplicates and
        points that do not strictly dominate ``ref`` are allowed and simply add nothing. An
        empty set has hypervolume 0.
    ref : array_like, shape (n_objectives,)
        The reference point; it should be worse than the points in every objective.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised (the MORL convention); one bool for all objectives or
        one per objective.

    Returns
    -------
    float
        The hypervolume, >= 0.

    Raises
    ------
    ValueError
        If ``points`` is not 2-D, ``ref`` does not have one value per objective, either holds
        NaN or inf, or ``maximise`` has the wrong length.

    See Also
    --------
    hypervolume_contributions : the exclusive contribution of each point.

    Notes
    -----
    O(n log n) for m <= 3. For m >= 4: exclusive volumes against limit sets (the WFG identity),
    every point of a recursion level at once, O(n^2) pairs at the top level (see the module
    docstring).

    Examples
    --------
    >>> from mo_metrics import hypervolume
    >>> hypervolume([[1, 3], [2, 2], [3, 1]], ref=[0, 0])
    6.0
    >>> hypervolume([[1, 1, 1]], ref=[0, 0, 0])
    1.0
    >>> hypervolume([[1, 3], [2, 2]], ref=[4, 4], maximise=False)
    5.0
    >>> hypervolume([[-1, 5]], ref=[0, 0])  # does not dominate ref: contributes nothing
    0.0
    """
    X, r = _checked(points, ref, maximise)
    if not np.less(X, r).all():  # whole-array test first: usually every point is inside
        X = X[np.less(X, r).all(axis=1)]
    return float(hypervolume_min(X, r))


def hypervolume_contributions(
    points: ArrayLike, /, ref: ArrayLike, *, maximise: bool | ArrayLike = True
) -> np.ndarray:
    """Exclusive hypervolume contribution of every point.

    The contribution of ``p`` is ``hypervolume(P) - hypervolume(P without p)``: the volume
    dominated by ``p`` and by no other point.

    Parameters
    ----------
    points : array_like, shape (n_points, n_objectives)
        One row per point.
    ref : array_like, shape (n_objectives,)
        The reference point.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised; one bool for all or one per objective.

    Returns
    -------
    numpy.ndarray of float, shape (n_points,)
        Contribution of each row. It is exactly 0 for dominated points, for points that do not
        strictly dominate ``ref`` and for every copy of a duplicated point (removing one copy
        changes nothing).

    Raises
    ------
    ValueError
        As for :func:`hypervolume`.

    See Also
    --------
    hypervolume : the total.

    Notes
    -----
    Dominated points count: one dominated only by ``p`` lowers ``p``'s contribution, as the
    definition requires (moocore's ``hv_contributions`` ignores dominated points by default;
    on a front both agree).

    O(n log n) for m <= 2 (a vectorised formula over the sorted front). For m >= 3 each
    contribution is the point's box minus the hypervolume of its limit set ``max(q, p)`` over
    the other points, computed for all points at once (O(n^2) pairs, then tiny limit sets on
    typical fronts), free of the cancellation in ``hypervolume(P) - hypervolume(P without p)``.

    Examples
    --------
    >>> from mo_metrics import hypervolume_contributions
    >>> hypervolume_contributions([[1, 3], [2, 2], [3, 1], [1, 1]], ref=[0, 0])
    array([1., 1., 1., 0.])
    >>> hypervolume_contributions([[2, 2], [2, 2], [1, 3]], ref=[0, 0])
    array([0., 0., 1.])
    """
    X, r = _checked(points, ref, maximise)
    contributions = np.zeros(len(X))
    inside = np.flatnonzero(np.less(X, r).all(axis=1))
    if len(inside) == 0:
        return contributions
    Y = X[inside]
    every = nondominated_mask(Y, keep_duplicates=True)
    every_rows = np.flatnonzero(every)
    has_copy, later_copy = duplicated_rows(Y[every_rows])
    # Only non-dominated rows without an identical copy own any volume exclusively.
    copied = np.zeros(len(Y), dtype=bool)
    copied[every_rows] = has_copy
    first = every.copy()
    first[every_rows[later_copy]] = False
    front = Y[first]  # one copy of each non-dominated point
    # A dominated point can only shrink the contribution of the single front point above it,
    # and then only if nothing else dominates it: the non-dominated rows of the rest suffice.
    rest = Y[~every]
    second = rest[nondominated_mask(rest)]
    owners = np.flatnonzero(~copied[first])
    values = _front_contributions(front, second, r, owners)
    contributions[inside[np.flatnonzero(first)[owners]]] = values
    return contributions


def _checked(
    points: ArrayLike, ref: ArrayLike, maximise: bool | ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    X = as_points(points)
    if X.shape == (0, 0):  # `[]`: the reference point tells the number of objectives
        r = as_ref(ref, 0)
        X = np.empty((0, r.size))
    else:
        r = as_ref(ref, X.shape[1])
    flip = as_maximise(maximise, r.size)
    return to_minimisation(X, flip), to_minimisation(r, flip)


def hypervolume_min(X: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume of a minimisation point set whose rows are all strictly below ``ref``."""
    n, m = X.shape
    if n == 0:
        return 0.0
    if n == 1:
        return float(np.prod(ref - X[0]))
    if m == 1:
        return float(ref[0] - X[:, 0].min())
    if m == 2:
        return _hv2d(X, ref)
    if m == 3:
        return _hv3d(X, ref)
    if n ** (m - 1) > _DENSE_GRID_CELLS:
        # Dominated rows are harmless but cost pairs. A cheap pass by a few strong rows removes
        # nothing from a front, and then the exact filter is skipped; otherwise it pays off.
        keep = prune_dominated(X)
        if len(keep) < n:
            X = X[keep]
            X = X[nondominated_mask(X)]
            n = len(X)
    if n ** (m - 1) <= _DENSE_GRID_CELLS:
        return _hv_dense(X, ref)
    return limit_set_hypervolume(X, ref)


def _steps(values: np.ndarray, bound: float) -> np.ndarray:
    """Widths between consecutive sorted values, the last one up to ``bound``."""
    widths = np.empty_like(values)
    np.subtract(values[1:], values[:-1], out=widths[:-1])
    widths[-1] = bound - values[-1]
    return widths


def _hv2d(X: np.ndarray, ref: np.ndarray) -> float:
    # Sorted by the first objective, the running minimum of the second is the staircase height;
    # ties in the first objective need no care because their strips have zero width.
    x = X[:, 0]
    order = np.argsort(x)
    height = ref[1] - np.minimum.accumulate(X[:, 1][order])
    return float(_steps(x[order], ref[0]) @ height)


def _hv3d(X: np.ndarray, ref: np.ndarray) -> float:
    # Sweep upwards in the third objective; the staircase of the first two objectives is kept in
    # two lists (x ascending, y strictly descending) between sentinels. A new point's exclusive
    # area is bounded by its left neighbour's height and the steps it covers, and it stays
    # covered for the remaining depth ref_z - z. Ties in z may be swept in any order.
    S = X[np.argsort(X[:, 2])]
    rx, ry, rz = ref.tolist()
    inf = float("inf")
    sx = [-inf, rx]
    sy = [ry, -inf]
    insert_x, insert_y = sx.insert, sy.insert  # bound once: this loop is the hot path
    find = bisect_right
    volume = 0.0
    for x, y, z in zip(S[:, 0].tolist(), S[:, 1].tolist(), S[:, 2].tolist(), strict=True):
        pos = find(sx, x)
        top = sy[pos - 1]
        if top <= y:
            continue  # dominated by a point already swept
        step = sy[pos]
        if step < y:  # covers no step: the common case, kept short
            volume += (sx[pos] - x) * (top - y) * (rz - z)
            if sx[pos - 1] == x:
                sy[pos - 1] = y
            else:
                insert_x(pos, x)
                insert_y(pos, y)
            continue
        right = sx[pos]
        area = (right - x) * (top - y)
        end = pos + 1
        below = sy[end]
        while below >= y:  # further covered steps
            after = sx[end]
            area += (after - right) * (step - y)
            right = after
            step = below
            end += 1
            below = sy[end]
        area += (sx[end] - right) * (step - y)
        volume += area * (rz - z)
        if sx[pos - 1] == x:  # same x, higher y: covered too
            pos -= 1
        sx[pos] = x
        sy[pos] = y
        if end > pos + 1:
            del sx[pos + 1 : end], sy[pos + 1 : end]
    return volume


def _hv_dense(X: np.ndarray, ref: np.ndarray) -> float:
    # For small sets: a full grid over the first m-1 objectives whose cells hold the lowest last
    # objective of the points dominating them (a scatter, then a running minimum along every
    # axis). The volume is a weighted sum over the cells, with no Python loop over points.
    head = X[:, :-1]
    n, d = head.shape
    coords = np.sort(head, axis=0)
    cells = tuple(np.searchsorted(coords[:, j], head[:, j]) for j in range(d))
    grid = np.full((n,) * d, ref[-1])
    np.minimum.at(grid, cells, X[:, -1])
    for axis in range(d):
        np.minimum.accumulate(grid, axis=axis, out=grid)
    heights = ref[-1] - grid
    for j in range(d - 1, -1, -1):
        heights = heights @ _steps(coords[:, j], ref[j])
    return float(heights)


def _front_contributions(
    front: np.ndarray, second: np.ndarray, ref: np.ndarray, owners: np.ndarray
) -> np.ndarray:
    """Exclusive contributions of ``front[owners]``.

    ``front`` holds the distinct non-dominated points, ``second`` the distinct non-dominated
    points of the remaining (dominated) ones.
    """
    m = front.shape[1]
    if len(owners) == 0:
        return np.zeros(0)
    if m == 1:
        upper = second[:, 0].min() if len(second) else ref[0]
        return upper - front[owners, 0]
    if m == 2:
        return _contributions_2d(front, second, ref)[owners]
    return limit_set_contributions(np.concatenate([front, second]), ref, owners)


def _contributions_2d(front: np.ndarray, second: np.ndarray, ref: np.ndarray) -> np.ndarray:
    # Sorted by x, front point i exclusively owns the rectangle [x_i, x_{i+1}) x [y_i, y_{i-1})
    # minus whatever the second-front points inside that rectangle still cover.
    order = np.argsort(front[:, 0])
    x = front[order, 0]
    y = front[order, 1]
    x_next = np.append(x[1:], ref[0])
    y_prev = np.insert(y[:-1], 0, ref[1])
    values = (x_next - x) * (y_prev - y)
    if len(second):
        s = second[np.argsort(second[:, 0])]
        owner = np.searchsorted(x, s[:, 0], side="right") - 1
        inside = (owner >= 0) & (s[:, 1] < y_prev[np.maximum(owner, 0)])
        s = s[inside]
        owner = owner[inside]
        if len(s):
            top = y_prev[owner]
            right = np.append(s[1:, 0], 0.0)
            last = np.append(owner[1:] != owner[:-1], True)
            right[last] = x_next[owner[last]]
            covered = np.bincount(
                owner, weights=(right - s[:, 0]) * (top - s[:, 1]), minlength=len(x)
            )
            values -= covered
    out = np.empty(len(x))
    out[order] = np.maximum(values, 0.0)
    return out
