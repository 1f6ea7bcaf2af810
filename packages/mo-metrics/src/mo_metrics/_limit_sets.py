"""Exact hypervolume from exclusive volumes against limit sets, vectorised one level at a time.

The identity behind WFG: sorted by the last objective, the hypervolume of a set is the sum over
its points p of the exclusive (m-1)-D volume of p's head against the heads of the points before
it, times p's remaining depth. That exclusive volume is p's box minus the hypervolume of the
*limit set* {max(q, p)} of the earlier points q: the same problem one objective down. Instead of
recursing point by point (a few numpy calls per point and per limit set), every level is done
for all of its sets at once: each (point, earlier point) pair of every set is one row of flat
arrays, so a level costs a fixed number of numpy calls however many sets it holds.

Two cheap reductions keep the limit sets of fronts down to a handful of points:

- *Improvable box*: a limit point equal to p except in coordinate c (an earlier q no worse than p
  in every other coordinate) covers all of p's box from its value in c on, so the exclusive
  region lies in [p, t) with t_c the lowest such value, and only limit points strictly inside
  [p, t) matter. A point weakly dominated by an earlier one gets an empty box.
- *Two-free pruning*: a limit point equal to p except in two coordinates dominates every limit
  point that is no better in those two; a per-set staircase test (a sort and a running minimum)
  drops what it dominates before the next level multiplies pairs.

Coordinates are replaced by their ranks (equal values share a rank, the reference point gets
the largest), so everything runs on small integers: sorting within sets is one sort of integer
keys, per-set running minima subtract a per-set offset, and volumes are read from the value
tables only when a level sums them up.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from mo_metrics._validation import FloatArray, IndexArray

__all__ = ["limit_set_contributions", "limit_set_hypervolume"]

# Pairs handled per batch: bounds the temporary arrays (a few dozen bytes per pair).
_PAIR_BLOCK = 1 << 18
# Prune two-free-dominated limit points when the next level's pairs would outnumber the work of
# the staircase tests (one pass per coordinate pair over the candidates) by this factor.
_PRUNE_RATIO = 1.0
# Ranks fit in int16 (halving the traffic of every pair array) below this many rows.
_INT16_ROWS = np.iinfo(np.int16).max


def limit_set_hypervolume(X: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume of a minimisation set (m >= 2) whose rows are all strictly below ``ref``."""
    n, m = X.shape
    ranks, values = _ranked(X, ref)
    top = [np.full(1, n, dtype=ranks[0].dtype) for _ in range(m)]
    return float(_set_volumes(ranks, np.zeros(n, dtype=np.intp), top, 1, values)[0])


def limit_set_contributions(X: FloatArray, ref: FloatArray, queries: IndexArray) -> FloatArray:
    """Volume dominated by ``X[k]`` and by no other row, for each k in ``queries``.

    Rows of ``X`` (minimisation, m >= 2) are all strictly below ``ref``; a row identical to a
    queried one makes its contribution 0.
    """
    n, m = X.shape
    ranks, values = _ranked(X, ref)
    others = n - 1
    volumes = np.empty(len(queries))
    step = max(1, _PAIR_BLOCK // max(others, 1))
    for a in range(0, len(queries), step):
        own = queries[a : a + step]
        k = len(own)
        # The pairs of query i are all rows but own[i].
        partner = np.arange(k * others) % max(others, 1)
        partner += partner >= np.repeat(own, others)
        Q = [c[own] for c in ranks]
        top = [np.full(k, n, dtype=ranks[0].dtype)] * m
        pos = np.full(k, others)
        volumes[a : a + k] = _exclusive(Q, top, pos, pos.cumsum() - pos, ranks, partner, values)
    return np.maximum(volumes, 0.0)


def _ranked(X: np.ndarray, ref: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per-objective ranks of the rows and the value of every rank (rank n is ``ref``)."""
    n, m = X.shape
    dtype = np.int16 if n < _INT16_ROWS else np.int32
    ranks, values = [], []
    for j in range(m):
        column = X[:, j]
        ordered = np.sort(column)
        ranks.append(np.searchsorted(ordered, column).astype(dtype))
        values.append(np.append(ordered, ref[j]))
    return ranks, values


def _box_volumes(
    lo: list[np.ndarray], hi: list[np.ndarray], values: list[FloatArray]
) -> FloatArray:
    volume: FloatArray = values[0][hi[0]] - values[0][lo[0]]
    for c in range(1, len(lo)):
        volume *= values[c][hi[c]] - values[c][lo[c]]
    return volume


def _set_volumes(
    P: list[np.ndarray],
    sets: np.ndarray,
    hi: list[np.ndarray],
    n_sets: int,
    values: list[np.ndarray],
) -> np.ndarray:
    """Hypervolume of every set: ``P`` holds one rank array per coordinate, ``sets`` the set of
    each point (non-decreasing), ``hi`` one upper corner per set, above all of its points."""
    d = len(P)
    if d == 2:
        return _set_areas(P, sets, hi, n_sets, values)
    n_ranks = len(values[0])
    if n_sets == 1:
        order = np.argsort(P[-1], kind="stable")
    else:
        order = np.argsort(sets * n_ranks + P[-1], kind="stable")
    P = [c[order] for c in P]
    sets = sets[order]
    sizes = np.bincount(sets, minlength=n_sets)
    starts = np.cumsum(sizes) - sizes
    earlier = np.arange(len(sets)) - starts[sets]  # pairs of each point: the ones before it
    last = values[d - 1]
    depth = last[hi[-1][sets]] - last[P[-1]]
    head = P[:-1]
    hi_head = [h[sets] for h in hi[:-1]]
    exclusive = np.empty(len(sets))
    for a, b in _blocks(earlier):
        pos = earlier[a:b]
        first = np.cumsum(pos) - pos
        partner = np.arange(int(first[-1] + pos[-1])) - np.repeat(first - starts[sets[a:b]], pos)
        exclusive[a:b] = _exclusive(
            [c[a:b] for c in head], [h[a:b] for h in hi_head], pos, first, head, partner, values
        )
    return np.bincount(sets, weights=exclusive * depth, minlength=n_sets)


def _blocks(pos: np.ndarray) -> list[tuple[int, int]]:
    """Consecutive query ranges holding about ``_PAIR_BLOCK`` pairs each."""
    total = int(pos.sum())
    if total <= _PAIR_BLOCK:
        return [(0, len(pos))]
    cuts = np.searchsorted(np.cumsum(pos), np.arange(_PAIR_BLOCK, total, _PAIR_BLOCK))
    edges = np.unique(np.concatenate([[0], cuts, [len(pos)]])).tolist()
    return list(pairwise(edges))


def _exclusive(
    Q: list[np.ndarray],
    hi: list[np.ndarray],
    pos: np.ndarray,
    first: np.ndarray,
    source: list[np.ndarray],
    partner: np.ndarray,
    values: list[np.ndarray],
) -> np.ndarray:
    """Volume of each box [Q_k, hi_k) not dominated by the points ``source[partner]`` of its
    pairs ``first[k] : first[k] + pos[k]``."""
    e = len(Q)
    n = len(pos)
    if len(partner) == 0:
        return _box_volumes(Q, hi, values)
    pts = [c[partner] for c in source]
    rep = [np.repeat(c, pos) for c in Q]
    no_worse = [np.less_equal(pts[c], rep[c]).view(np.uint8) for c in range(e)]
    count = no_worse[0] + no_worse[1]
    for c in range(2, e):
        count += no_worse[c]

    has_pairs = pos > 0
    starts = first[has_pairs]
    never = np.iinfo(Q[0].dtype).max
    t = []
    for c in range(e):
        # Limit points equal to the query except in c cut its box at their value in c.
        cuts = np.where(count - no_worse[c] == e - 1, np.maximum(pts[c], rep[c]), never)
        lowest = np.full(n, never, dtype=Q[0].dtype)
        lowest[has_pairs] = np.minimum.reduceat(cuts, starts)
        t.append(np.minimum(hi[c], lowest))
    nonempty = t[0] > Q[0]
    for c in range(1, e):
        nonempty &= t[c] > Q[c]
    volume = _box_volumes(Q, t, values)
    volume[~nonempty] = 0.0
    t0 = t[0].copy()
    t0[~nonempty] = 0  # no pair of an empty box is inside it
    inside = pts[0] < np.repeat(t0, pos)
    for c in range(1, e):
        inside &= pts[c] < np.repeat(t[c], pos)
    rows = np.flatnonzero(inside)
    if len(rows) == 0:
        return volume

    owner = np.repeat(np.arange(n), pos)[rows]
    limit = [np.maximum(pts[c][rows], rep[c][rows]) for c in range(e)]
    if e >= 3:
        sizes = np.diff(np.flatnonzero(np.diff(owner, prepend=-1, append=n)))
        pairs_next = int((sizes * (sizes - 1)).sum()) // 2
        if pairs_next > _PRUNE_RATIO * (e * (e - 1) // 2) * len(rows):
            free = [no_worse[c][rows] == 0 for c in range(e)]
            keep = _not_two_free_dominated(owner, limit, free, count[rows] == e - 2, values)
            if keep is not None:
                owner = owner[keep]
                limit = [c[keep] for c in limit]
    starts_of_sets = np.empty(len(owner), dtype=bool)
    starts_of_sets[0] = True
    np.not_equal(owner[1:], owner[:-1], out=starts_of_sets[1:])
    owners = owner[starts_of_sets]
    sets = np.cumsum(starts_of_sets) - 1
    volume[owners] -= _set_volumes(limit, sets, [c[owners] for c in t], len(owners), values)
    return volume


def _not_two_free_dominated(
    owner: np.ndarray,
    limit: list[np.ndarray],
    free: list[np.ndarray],
    two_free: np.ndarray,
    values: list[np.ndarray],
) -> np.ndarray | None:
    """Mask of the limit points not dominated by a two-free one of the same owner, or None.

    A limit point f that differs from its owner's query only in coordinates a and b dominates
    every limit point of that owner no better in a and strictly worse in b. Sorted by (owner,
    a), a running minimum over such f of their value in b finds them all; ties in a sorted the
    other way only skip a removal, which is always safe.
    """
    if not two_free.any():
        return None
    n_ranks = len(values[0])
    offset = owner.astype(np.int64) * n_ranks
    dominated = np.zeros(len(owner), dtype=bool)
    e = len(limit)
    for a in range(e - 1):
        stair = two_free & free[a]
        partners = [b for b in range(a + 1, e) if (stair & free[b]).any()]
        if not partners:
            continue
        order = np.argsort(offset + limit[a], kind="stable")
        base = offset[order]
        stair = stair[order]
        hit = np.zeros(len(owner), dtype=bool)
        for b in partners:
            worse = limit[b][order]
            best = np.where(stair & free[b][order], worse, n_ranks) - base
            hit |= np.minimum.accumulate(best) + base < worse
        dominated[order[hit]] = True
    return ~dominated


def _set_areas(
    P: list[np.ndarray],
    sets: np.ndarray,
    hi: list[np.ndarray],
    n_sets: int,
    values: list[np.ndarray],
) -> np.ndarray:
    # Sorted by (set, x), the running minimum of y within a set is its staircase; subtracting
    # set * n_ranks keeps one set's minimum from leaking into the next (later sets sit lower).
    n_ranks = len(values[0])
    x, y = P
    order = np.argsort(sets * n_ranks + x, kind="stable")
    x = x[order]
    sets = sets[order]
    offset = sets * n_ranks
    height = np.minimum.accumulate(y[order] - offset) + offset
    right = np.empty_like(x)
    right[:-1] = x[1:]
    last = np.empty(len(x), dtype=bool)
    last[-1] = True
    np.not_equal(sets[1:], sets[:-1], out=last[:-1])
    right[last] = hi[0][sets[last]]
    area = (values[0][right] - values[0][x]) * (values[1][hi[1][sets]] - values[1][height])
    return np.bincount(sets, weights=area, minlength=n_sets)
