"""Exact hypervolume and exclusive hypervolume contributions, for any number of objectives.

Internally everything is minimised and only points strictly better than the reference point in
every objective are kept. The algorithm depends on the number of objectives m:

- m = 1, 2: a sort and a running minimum, O(n log n), fully vectorised.
- m = 3: a sweep over the third objective keeping the 2-D staircase of the first two in sorted
  lists (bisect), O(n log n); every point adds its exclusive area times its remaining depth.
- m >= 4, tiny sets (a full grid of at most 8000 cells): a dense grid over m-1 objectives, no
  Python loop over points.
- m = 4 otherwise: the sweep over the fourth objective of HV4D (each point's exclusive 3-D
  volume against the points before it), vectorised in two levels: bitsets of the prefixes of
  the four orders give every point's improvable box and face-pruned limit set (O(n^2 / 64)
  words), then the 3-D volume of every limit set on its own grid of cells, all sets at once
  (stored cell by cell, or padded into one array when that wastes little; see
  :mod:`mo_metrics._hv4d`).
- m >= 5 otherwise: exclusive volumes against limit sets (the WFG identity), computed for all
  points of a recursion level at once in flat numpy arrays, with two cheap reductions that keep
  the limit sets of fronts tiny (see :mod:`mo_metrics._limit_sets`). O(n^2) pairs at the top
  level; the deeper levels depend on the data, exponentially in m in the worst case.

Exclusive contributions in 3-D are one sweep over z that keeps, besides the staircase, the part
of each staircase point's box that other points cover (O(n log n) on fronts); for m >= 4 they
use the limit-set machinery: each point's box against the limit set of all other points, every
point at once.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right

import numpy as np
from numpy.typing import ArrayLike

from mo_metrics._hv4d import hypervolume_4d
from mo_metrics._limit_sets import limit_set_contributions, limit_set_hypervolume
from mo_metrics._validation import (
    FloatArray,
    IndexArray,
    as_maximise,
    as_points,
    as_ref,
    to_minimisation,
)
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
    O(n log n) for m <= 3. For m = 4: the HV4D sweep over the fourth objective, O(n^2) pairs
    as bitsets (n / 64 words per point), then small dense grids. For m >= 5: exclusive
    volumes against limit sets (the WFG identity), every point of a recursion level at once,
    O(n^2) pairs at the top level (see the module docstring).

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
) -> FloatArray:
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

    O(n log n) for m <= 2 (a vectorised formula over the sorted front). For m = 3 a sweep over
    the third objective accumulates each point's exclusive area slab by slab, O(n log n) on
    fronts. For m >= 4 each contribution is the point's box minus the hypervolume of its limit
    set ``max(q, p)`` over the other points, computed for all points at once (O(n^2) pairs,
    then tiny limit sets on typical fronts). None of them subtracts ``hypervolume(P) -
    hypervolume(P without p)``, so small contributions keep their precision.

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
    if X.shape[1] == 3:  # the sweep copes with dominated rows and copies itself
        contributions[inside] = _contributions_3d(Y, r)
        return contributions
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
) -> tuple[FloatArray, FloatArray]:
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
    if m == 4 and n ** (m - 1) > _DENSE_GRID_CELLS:
        return hypervolume_4d(X, ref)  # finds dominated rows itself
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


# Marks a staircase point whose projection has an identical copy among the swept points: the
# copy covers its whole exclusive area from then on.
_SHARED: list[float] = []


def _contributions_3d(X: FloatArray, ref: FloatArray) -> FloatArray:
    """Exclusive contribution of every row of a 3-D minimisation set (rows strictly below
    ``ref``; dominated rows and copies allowed, they get 0).

    A sweep upwards in z keeps the 2-D staircase of (x, y) as in :func:`_hv3d`. In the slab
    above the last swept z, a staircase point p exclusively owns the box between its
    neighbours, [x_p, x_right) x [y_p, y_left), minus whatever the other swept points cover in
    it; those are points whose projection only p dominates (a point dominated by two staircase
    points lies outside the box), kept per p as a "hidden" staircase: the steps p removed when
    it arrived, later arrivals that land in the box, both trimmed when a new neighbour shrinks
    it. Each arrival changes the exclusive areas of at most the new point, its two neighbours
    and the points it covers, so every area is a piecewise constant function of z whose pieces
    are summed as they end. O(n log n) on fronts, plus the hidden staircases' lengths.
    """
    n = len(X)
    order = np.argsort(X[:, 2], kind="stable")
    S = X[order]
    rx, ry, rz = ref.tolist()
    inf = float("inf")
    sx = [-inf, rx]
    sy = [ry, -inf]
    sid = [n, n]  # the sentinels share record n, marked shared so that it is never updated
    hx: list[list[float] | None] = [None] * (n + 1)
    hy: list[list[float] | None] = [None] * (n + 1)
    hx[n] = _SHARED
    area = [0.0] * (n + 1)  # current exclusive area of each staircase point
    since = [0.0] * (n + 1)  # the z from which it holds
    total = [0.0] * (n + 1)
    find = bisect_right
    insert_x, insert_y, insert_id = sx.insert, sy.insert, sid.insert  # the hot loop
    Hy: list[float] | None  # a hidden staircase's y values, None while it has none
    k = -1
    for x, y, z in zip(S[:, 0].tolist(), S[:, 1].tolist(), S[:, 2].tolist(), strict=True):
        k += 1
        pos = find(sx, x)
        top = sy[pos - 1]
        if top <= y:
            # Weakly dominated by staircase point j = pos - 1: p owns nothing, but it may cover
            # part of j's box.
            j = pos - 1
            if sy[j - 1] <= y:
                continue  # dominated by j - 1 as well: outside j's box
            i = sid[j]
            Hx = hx[i]
            if Hx is _SHARED:
                continue
            if sx[j] == x and top == y:  # a copy of j's projection
                total[i] += area[i] * (z - since[i])
                area[i] = 0.0
                hx[i] = _SHARED
                continue
            if Hx is None:
                Hx = hx[i] = [x]
                Hy = hy[i] = [y]
            else:
                Hy = hy[i]
                assert Hy is not None
                p = find(Hx, x)
                if p and Hy[p - 1] <= y:
                    continue  # covered by a point already hidden under j
                start = p - 1 if p and Hx[p - 1] == x else p
                end = p
                while end < len(Hx) and Hy[end] >= y:
                    end += 1
                Hx[start:end] = [x]
                Hy[start:end] = [y]
            total[i] += area[i] * (z - since[i])
            since[i] = z
            area[i] = _uncovered(sx[j], top, sx[pos], sy[j - 1], Hx, Hy)
            continue
        if sy[pos] < y and sx[pos - 1] != x:  # covers no step: the common case, kept short
            insert_x(pos, x)
            insert_y(pos, y)
            insert_id(pos, k)
            since[k] = z
            area[k] = (sx[pos + 1] - x) * (top - y)
            start = pos
        else:
            if sx[pos - 1] == x:  # same x, higher y: covered too
                start = pos - 1
                top = sy[pos - 2]
            else:
                start = pos
            end = pos
            while sy[end] >= y:
                end += 1
            Hx = sx[start:end]
            Hy = sy[start:end]
            if end - start == 1:  # one covered step, the usual case on fronts: inlined
                i = sid[start]
                total[i] += area[i] * (z - since[i])
                h = Hx[0]
                area[k] = (h - x) * (top - y) + (sx[end] - h) * (Hy[0] - y)
            else:
                for i in sid[start:end]:  # covered steps end, and hide under p
                    total[i] += area[i] * (z - since[i])
                area[k] = _uncovered(x, y, sx[end], top, Hx, Hy)
            sx[start:end] = [x]
            sy[start:end] = [y]
            sid[start:end] = [k]
            hx[k] = Hx
            hy[k] = Hy
            since[k] = z
        # The left neighbour's box now ends at x, the right one's at y.
        i = sid[start - 1]
        H = hx[i]
        if H is not _SHARED:
            total[i] += area[i] * (z - since[i])
            since[i] = z
            left = sx[start - 1]
            if H is not None:
                G = hy[i]
                assert G is not None
                cut = bisect_left(H, x)
                del H[cut:], G[cut:]
                if H:
                    area[i] = _uncovered(left, top, x, sy[start - 2], H, G)
                else:
                    H = hx[i] = None
            if H is None:
                area[i] = (x - left) * (sy[start - 2] - top)
        i = sid[start + 1]
        H = hx[i]
        if H is not _SHARED:
            total[i] += area[i] * (z - since[i])
            since[i] = z
            below = sy[start + 1]
            if H is not None:
                G = hy[i]
                assert G is not None
                cut = 0
                while cut < len(G) and G[cut] >= y:
                    cut += 1
                del H[:cut], G[:cut]
                if H:
                    area[i] = _uncovered(sx[start + 1], below, sx[start + 2], y, H, G)
                else:
                    H = hx[i] = None
            if H is None:
                area[i] = (sx[start + 2] - sx[start + 1]) * (y - below)
    for i in sid[1:-1]:
        total[i] += area[i] * (rz - since[i])
    contributions = np.empty(n)
    contributions[order] = total[:n]
    return contributions


def _uncovered(
    x0: float, y0: float, x1: float, y1: float, Hx: list[float], Hy: list[float]
) -> float:
    """Area of the box [x0, x1) x [y0, y1) below the staircase (Hx ascending, Hy descending) of
    points inside it, summed strip by strip (no subtraction of nearly equal areas)."""
    area = (Hx[0] - x0) * (y1 - y0)
    for t in range(len(Hx) - 1):
        area += (Hx[t + 1] - Hx[t]) * (Hy[t] - y0)
    return area + (x1 - Hx[-1]) * (Hy[-1] - y0)


def _front_contributions(
    front: FloatArray, second: FloatArray, ref: FloatArray, owners: IndexArray
) -> FloatArray:
    """Exclusive contributions of ``front[owners]``.

    ``front`` holds the distinct non-dominated points, ``second`` the distinct non-dominated
    points of the remaining (dominated) ones.
    """
    m = front.shape[1]
    if len(owners) == 0:
        return np.zeros(0)
    if m == 1:
        upper = second[:, 0].min() if len(second) else ref[0]
        exclusive: FloatArray = upper - front[owners, 0]
        return exclusive
    if m == 2:
        return _contributions_2d(front, second, ref)[owners]
    return limit_set_contributions(np.concatenate([front, second]), ref, owners)


def _contributions_2d(front: FloatArray, second: FloatArray, ref: FloatArray) -> FloatArray:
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
