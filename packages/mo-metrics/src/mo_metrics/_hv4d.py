"""Exact 4-D hypervolume: the HV4D sweep, vectorised with prefix bitsets and dense grids.

Sorted by the fourth objective w, the hypervolume is the sum over points p of (ref_w - w_p)
times p's exclusive 3-D volume against the points before it (the sweep of HV4D, Guerreiro and
Fonseca 2017; ties in w may be swept in any order). That exclusive volume is p's box minus the
3-D hypervolume of the limit set {max(q, p)} of the earlier points q.

Level one asks, for every p at once, questions of one shape: which earlier points come before
p (or before some bound) in the orders of x, y and z. Each answer is an intersection of
prefixes of the four orders (w's order is the sweep's), so the n + 1 prefixes of every order
are stored as bitsets, one uint64 word per 64 points, with the bits laid out in the order of x,
y or z: ten tables (the prefixes of y and of z in their own bit order are never read) built by
one scatter and one cumulative OR. A question is then a gather of table rows and a bitwise AND
of n / 64 words per point, for all points in one call. Positions in each order are ordinal,
equal values in the order of the sweep, so for an earlier point "before p in the order of c"
is exactly "no worse than p in c".

- Improvable box: an earlier q no worse than p in two coordinates d and e cuts p's box at
  max(q_c, p_c) in the third; everything outside the box [p, t) so cut is covered. The cutters
  in c are the prefixes of d, e and w before p with bits in c's order, so the lowest cut is
  their lowest set bit: isolated by ``v & -v``, its index read off the exponent of its exact
  conversion to float. A p whose cut in x does not exceed p_x is weakly dominated and adds
  nothing; when more than a quarter of the points are, they are dropped and the sweep starts
  again.
- Limit set: the earlier points before t in x, y and z, bits in x's order, so every set comes
  out sorted by x when the bits are read out (only the non-zero bytes are unpacked: a long
  scan for the set bits costs more than the few calls that skip the empty bytes).
- Face pruning: a limit point whose source q' is no worse than p in c (a *face point*)
  dominates the limit point of every q with q'_a <= q_a and q'_b <= q_b in the other two
  coordinates, as max(., p) is monotone. Bitsets of "before p in c" (within p's set) and of
  "before q in a and in b" test every (p, q) pair at once in a few words per coordinate; the
  strict ordinal order keeps one of equal points. On fronts this halves the limit sets and
  leaves a handful of points in each.

Level two computes the 3-D hypervolume of every limit set at once on dense grids: a set of k
points has k x k cells over its own sorted x (columns) and y (lines) holding the largest
height t_z - z covering each cell, a running maximum along x of the heights of the points low
enough in y; a line's area sums its cells along x, a set's volume its lines along y. When the
sets have similar sizes, every set is padded to the size K of the largest in one (K, K, n)
array, slots first and sets last, so that each step is one call on contiguous rows. Otherwise
(a few large sets would make most of such a grid padding) only the real cells are stored,
column by column: with the sets in decreasing size, the lines of the sets with more than a
points are a prefix of all lines, so the running maximum is again one call per column, on
contiguous cells, and the sums go in the same order as on the padded grid (the results are the
same to the bit). Large inputs are done a block of whole sets at a time, so that the cells stay
in the cache. The cells live in per-thread buffers: fresh arrays of a few hundred kB in every
call would bypass the heap and be page-faulted anew each time, which costs more than the
arithmetic on them. Sets too large for grids go to the general limit-set machinery of
:mod:`mo_metrics._limit_sets`. With more than a few hundred points the tables are built a
chunk of words at a time (face points then prune only within their chunk).

Everything is a fixed number of numpy calls per chunk and per block of cells, plus one per
column of the grids.
"""

from __future__ import annotations

import sys
import threading
from functools import lru_cache
from itertools import pairwise

import numpy as np

from mo_metrics._limit_sets import _set_volumes

__all__ = ["hypervolume_4d"]

# Columns x words of one prefix table (10 of them, 8 bytes a word); more points are done a
# chunk of words at a time, keeping the tables and their gathered rows in a few hundred kB.
_TABLE_CELLS = 1 << 12
_CHUNK_WORDS = 15  # at most, so that the lowest cut's bit arithmetic stays negative
# The grids of all limit sets hold at most this many cells; larger sets go to _set_volumes.
_GRID_CELLS = 1 << 20
# Drop face-dominated limit points when the limit sets hold this many points per set on average.
_PRUNE_RATIO = 2
# One grid with every set padded to the largest costs fewer calls but a few ns per padded
# cell, the cells of the sets alone some 5 times more per cell: pad while the padded grid
# holds at most _PAD_RATIO times the cells plus _PAD_SLACK (measured from n = 25 to 300).
_PAD_RATIO = 5
_PAD_SLACK = 10_000

_X, _Y, _Z, _W = range(4)
# The tables hold the prefixes of the order of k with bits in the order of b, for (b, k) =
# (x, x), (x, y), (x, z), (x, w), (y, x), (y, z), (y, w), (z, x), (z, y), (z, w): the ten
# that are read (table b * 4 + k of all twelve pairs, except (y, y) and (z, z)).
_TABLE_PAIRS = np.array([0, 1, 2, 3, 4, 6, 7, 8, 9, 11])
_TABLES = len(_TABLE_PAIRS)
# The cut in c: the prefixes of the two other coordinates and of w, bits in c's order.
_CUT_TABLES = np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]])[:, :, None]
_CUT_ORDERS = np.array([[_Y, _Z, _W], [_X, _Z, _W], [_X, _Y, _W]])
# Columns read in level one's second pass, bits in x's order, for every point p: the
# prefixes of x, y, z (up to the cut) and w (up to p) whose intersection is p's limit set;
# then the prefixes of x, y and z up to p (its face points in each coordinate) and again of
# x and y, so that rows 5:8 and 6:9 pair the two coordinates other than c for c = x, y, z
# (the points that a face point of c can dominate).
_SET_TABLES = np.array([0, 1, 2, 3, 0, 1, 2, 0, 1])[:, None]
_SET_ORDERS = np.array([_W, _X, _Y, _Z, _X, _Y])
_ROWS3 = np.arange(3)[:, None]
_ROWS4 = np.arange(4)[:, None]
_BITS = np.left_shift(np.uint64(1), np.arange(64, dtype=np.uint64))
_NO_BIT = np.int64((1 << 62) - 1)  # a negative number & _NO_BIT is far above every position
_INT16 = 1 << 15  # positions and set sizes below this fit in int16
_BIG_ENDIAN = sys.byteorder == "big"
# The cells of the limit sets are done in blocks of about this many (whole sets): a few MB of
# cells at once would spill out of the cache.
_BLOCK_CELLS = 1 << 14


class _Workspace(threading.local):
    """One buffer per thread and dtype for the grids and cells: fresh arrays of a few
    hundred kB in every call would be mapped and page-faulted anew each time (allocations
    that large bypass the heap), which costs more than the arithmetic on them."""

    def __init__(self) -> None:
        self.buffers: dict[type[np.generic], np.ndarray] = {}

    def get(self, size: int, dtype: type[np.generic]) -> np.ndarray:
        if size > _WORKSPACE_CELLS:
            return np.empty(size, dtype=dtype)
        buffer = self.buffers.get(dtype)
        if buffer is None or len(buffer) < size:
            buffer = self.buffers[dtype] = np.empty(size, dtype=dtype)
        return buffer[:size]


_WORKSPACE_CELLS = 1 << 20  # at most 8 MB kept per thread
_WORKSPACE = _Workspace()


def hypervolume_4d(X: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume of a 4-D minimisation set whose rows are all strictly below ``ref``."""
    X = X.take(X[:, 3].argsort(), axis=0)  # ties in w may be swept in any order
    n = len(X)
    P = X[:, :3].T
    # Orders of x, y and z in which equal values keep the order of the sweep. The fast
    # unstable sort gives it whenever there are no ties.
    order = np.empty((4, n), dtype=np.intp)
    order[:3] = P.argsort(axis=1)
    order[3] = np.arange(n)
    sorted_values = np.empty((3, n + 1))  # position n stands for ref
    sorted_values[:, :n] = X.take(order[:3] * 4 + _ROWS3)
    sorted_values[:, n] = ref[:3]
    if (sorted_values[:, 1:n] == sorted_values[:, : n - 1]).any():
        order[:3] = P.argsort(axis=1, kind="stable")
    position = np.empty_like(order)  # ordinal position of every point in every order
    # (Scatters are indexed assignments throughout: ndarray.put takes twice as long.)
    position.reshape(-1)[order + _ROWS4 * n] = order[3]

    words = (n + 63) >> 6
    step = max(1, min(_CHUNK_WORDS, _TABLE_CELLS // (n + 1)))
    chunks = [(w, min(words, w + step)) for w in range(0, words, step)]
    tables = _prefix_tables(position, order, *chunks[0])
    cut = _lowest_cuts(tables, position, chunks[0][0])
    for w0, w1 in chunks[1:]:  # later chunks hold later positions: they only fill in gaps
        later = _lowest_cuts(_prefix_tables(position, order, w0, w1), position, w0)
        np.minimum(cut, later, out=cut)
    t = sorted_values.take(cut + _ROWS3 * (n + 1))  # upper corners of the improvable boxes
    if 4 * np.count_nonzero(t[0] <= P[0]) > n:  # many dominated rows: drop them, start again
        return hypervolume_4d(X[t[0] > P[0]], ref)
    extent = t - P
    nonempty = np.logical_and.reduce(extent > 0, axis=0)
    np.maximum(extent, 0.0, out=extent)
    boxes = np.multiply.reduce(extent, axis=0)
    cut[0] *= nonempty  # an empty box holds no limit set

    pieces = []
    for i, (w0, w1) in enumerate(chunks):
        if i:
            tables = _prefix_tables(position, order, w0, w1)
        pieces.append(_limit_sets(tables, position, order, cut, w0, len(chunks) > 1))
    if len(chunks) == 1:
        owner, source = pieces[0]
    else:  # chunk by chunk the sets come in pieces: sort by owner, keeping the order by x
        owner = np.concatenate([piece[0] for piece in pieces])
        by_owner = owner.argsort(kind="stable")
        owner = owner.take(by_owner)
        source = np.concatenate([piece[1] for piece in pieces]).take(by_owner)
    depth = ref[3] - X[:, 3]
    if len(owner) == 0:
        return float(depth @ boxes)
    size = np.bincount(owner, minlength=n)
    cells = int(size @ size)
    if cells > _GRID_CELLS:
        covered = _covered_by_limit_sets(P, sorted_values, owner, source, cut)
    else:
        K = int(size.max())
        if n * K * K <= _PAD_RATIO * cells + _PAD_SLACK:  # little padding: one grid
            covered = _padded_covered(t, cut, sorted_values, position, owner, source, size, K)
        else:
            covered = _cells_covered(t, cut, sorted_values, position, owner, source, size, K, cells)
    return float(depth @ (boxes - covered))


@lru_cache(maxsize=16)
def _layout(n: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Index constants for tables of shape (10, n + 1, width): the flat index of word 0 of
    column r + 1 of every table (shape (10, n), for the scatter), the first column of the
    tables of the cuts and of the limit sets, and the first bit of every word (less the
    exponent bias, in the shape of the cuts' words: a broadcast along the short last axis
    would cost more than the addition)."""
    scatter = np.arange(0, _TABLES * (n + 1) * width, (n + 1) * width)[:, None]
    scatter = scatter + np.arange(width, (n + 1) * width, width)
    first_bit = np.broadcast_to(64 * np.arange(width) - 1023, (3, n, width)).copy()
    constants = (scatter, _CUT_TABLES * (n + 1), _SET_TABLES * (n + 1), first_bit)
    for constant in constants:
        constant.flags.writeable = False
    return constants


def _prefix_tables(position: np.ndarray, order: np.ndarray, w0: int, w1: int) -> np.ndarray:
    """Bitsets of every prefix of every order, words w0..w1-1: shape (10, n + 1, w1 - w0).

    The table of (b, k) (see _TABLE_PAIRS), column r, holds the first r points in the order
    of k (k = 3 is w, the sweep), bit i standing for the point at position i in the order of b."""
    n = position.shape[1]
    width = w1 - w0
    scatter = _layout(n, width)[0]
    # (table, r): the b-position of the r-th point in k's order.
    bit = position[:3].take(order, axis=1).reshape(12, n).take(_TABLE_PAIRS, axis=0)
    if width * 64 >= n:
        index = scatter + (bit >> 6)
        values = _BITS.take(bit & 63)
    else:  # a chunk: only the bits that fall in its words
        word = (bit >> 6) - w0
        inside = (word >= 0) & (word < width)
        index = (scatter + word)[inside]
        values = _BITS.take(bit[inside] & 63)
    tables = np.zeros((_TABLES, n + 1, width), dtype=np.uint64)
    tables.reshape(-1)[index] = values
    np.bitwise_or.accumulate(tables, axis=1, out=tables)
    return tables


def _lowest_cuts(tables: np.ndarray, position: np.ndarray, w0: int) -> np.ndarray:
    """Position, in the order of c, of the lowest cutter of every point in every coordinate c
    (shape (3, n)), or n if none falls in these words."""
    _, columns, width = tables.shape
    n = columns - 1
    _, cut_tables, _, first_bit = _layout(n, width)
    rows = tables.reshape(-1, width).take(cut_tables + position[_CUT_ORDERS], axis=0)
    cutters = np.bitwise_and.reduce(rows, axis=1)  # (c, n, words)
    lowest = -cutters
    lowest &= cutters  # the lowest set bit of every word, as a power of two
    # Its index b is the exponent of its (exact) conversion to float: the exponent field is
    # 1023 + b, and 0 for a word without bits. first_bit holds the first bit of each word of
    # the chunk less 1023; chunks have fewer than 16 words, so a word without bits stays
    # negative, which the mask sends far above every position.
    bit = lowest.astype(np.float64).view(np.int64) >> 52
    bit += first_bit
    bit &= _NO_BIT
    cut: np.ndarray = bit[:, :, 0]
    for w in range(1, width):
        np.minimum(cut, bit[:, :, w], out=cut)
    if w0:
        cut += 64 * w0
    np.minimum(cut, n, out=cut)
    return cut


def _limit_sets(
    tables: np.ndarray,
    position: np.ndarray,
    order: np.ndarray,
    cut: np.ndarray,
    w0: int,
    prune: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The (owner, source) pairs of the limit sets whose sources fall in these words, sorted
    by owner and then by the source's x; face-dominated ones are dropped when ``prune`` or
    when the sets are large."""
    _, columns, width = tables.shape
    n = columns - 1
    set_tables = _layout(n, width)[2]
    lengths = np.concatenate([cut, position[_SET_ORDERS]])
    lengths += set_tables
    rows = tables.reshape(-1, width).take(lengths, axis=0)  # (9, n, words)
    members = np.bitwise_and.reduce(rows[:4], axis=0)
    owner, x = _set_bits(members)
    if w0:
        x += 64 * w0
    source = order[0].take(x)
    if len(owner) == 0:
        return owner, source
    if prune or len(owner) > _PRUNE_RATIO * n:
        # Pair (p, q) is dominated when a face point of p in some coordinate c comes before q
        # in the two other coordinates; one coordinate at a time keeps the arrays small.
        faces = rows[4:7] & members
        dominates = rows[5:8] & rows[6:9]
        hit = faces[0].take(owner, axis=0)
        hit &= dominates[0].take(source, axis=0)
        for c in (1, 2):
            more = faces[c].take(owner, axis=0)
            more &= dominates[c].take(source, axis=0)
            hit |= more
        kept = _zero_rows(hit).nonzero()[0]
        owner = owner.take(kept)
        source = source.take(kept)
    return owner, source


def _zero_rows(words: np.ndarray) -> np.ndarray:
    """Whether each row of a (rows, width) uint64 array is all zero."""
    nonzero = words != 0
    width = nonzero.shape[1]
    zero: np.ndarray
    if width in (1, 2, 4, 8):  # a row's flags are one unsigned integer of width bytes
        zero = nonzero.view(f"u{width}")[:, 0] == 0
    else:
        zero = ~np.logical_or.reduce(nonzero, axis=1)
    return zero


def _set_bits(bits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and bit index of every set bit of a (rows, words) uint64 array, row-major."""
    width = bits.shape[1]
    as_bytes = bits.reshape(-1)
    if _BIG_ENDIAN:  # the bytes of each word, lowest bits first
        as_bytes = as_bytes.astype("<u8")
    as_bytes = as_bytes.view(np.uint8)
    full = np.not_equal(as_bytes, 0).nonzero()[0]  # only the non-zero bytes are unpacked
    unpacked = np.unpackbits(as_bytes.take(full), bitorder="little")
    hit = unpacked.view(bool).nonzero()[0]
    index = full.take(hit >> 3)
    index <<= 3
    hit &= 7
    index += hit  # the bit's index in the whole array
    if width == 1:
        return index >> 6, index & 63
    if width & (width - 1) == 0:  # a power of two: shifts instead of divisions
        row = index >> (width.bit_length() + 5)
        index &= 64 * width - 1
        return row, index
    row, index = np.divmod(index, 64 * width)
    return row, index


def _padded_covered(
    t: np.ndarray,
    cut: np.ndarray,
    sorted_values: np.ndarray,
    position: np.ndarray,
    owner: np.ndarray,
    source: np.ndarray,
    size: np.ndarray,
    K: int,
) -> np.ndarray:
    """The covered volumes of :func:`_cells_covered` on one grid, every set padded to K points.

    Slot a of set s holds its a-th point by x; unused slots (and one more after the last) hold
    the box's upper corner t, which covers nothing. Slots come first in every array, sets
    last, so each step is one call on contiguous rows: the heights of column a, line b of
    every set, then their running maximum along a, one call per column.
    """
    n = len(size)
    start = size.cumsum()
    start -= size
    index = np.arange(len(owner)) - start.take(owner)  # the pair's slot in its set
    index *= n
    index += owner
    limit = np.maximum(position[:3].take(source, axis=1), position[:3].take(owner, axis=1))
    grid = np.empty((2, K + 1, n))
    grid[0] = t[0]
    grid[1] = t[2]
    grid[0].reshape(-1)[index] = sorted_values[0].take(limit[0])
    grid[1].reshape(-1)[index] = sorted_values[2].take(limit[2])
    x, z = grid
    rows = np.empty((K + 1, n), dtype=np.int16 if n < _INT16 else np.intp)
    rows[...] = cut[1]
    rows.reshape(-1)[index] = limit[1]
    y_lines = rows.copy()
    y_lines.sort(axis=0)
    heights = _WORKSPACE.get(K * K * n, np.float64).reshape(K, K, n)
    np.multiply(rows[:K, None] <= y_lines[None, :K], (t[2] - z[:K])[:, None], out=heights)
    for previous, current in pairwise(heights):
        np.maximum(current, previous, out=current)
    areas = np.einsum("abs,as->bs", heights, x[1:] - x[:-1])
    y_lines = sorted_values[1].take(y_lines)
    areas *= y_lines[1:] - y_lines[:-1]
    covered: np.ndarray = np.add.reduce(areas, axis=0)
    return covered


def _cells_covered(
    t: np.ndarray,
    cut: np.ndarray,
    sorted_values: np.ndarray,
    position: np.ndarray,
    owner: np.ndarray,
    source: np.ndarray,
    size: np.ndarray,
    K: int,
    cells: int,
) -> np.ndarray:
    """Volume of every box [p, t) covered by its limit set, cell by cell.

    The pairs (owner, source) come sorted by owner and then by the source's x; K is the size
    of the largest set and ``cells`` the sum of the squared sizes. A set of k points has k x k
    cells: column a is the x-interval from its a-th point to the next (or to t_x), line b the
    y-interval from its b-th lowest y to the next (or to t_y). The height covered over cell
    (a, b) is the running maximum along a of the heights t_z - z of the points whose y is at
    most line b's. Line areas (see :func:`_line_areas`) times their y-intervals, summed per
    set in order of y, are the covered volumes, as on the padded grid of
    :func:`_padded_covered`.
    """
    n = len(size)
    pairs = len(owner)
    # Sets in decreasing size (stable: a set's pairs stay together, in x's order); as int16
    # the stable sort is a radix sort.
    fewer = np.negative(size.astype(np.int16 if K < _INT16 else np.intp))  # per set
    sets = fewer.argsort(kind="stable")  # in the order their pairs will have
    fewer_pairs = fewer.take(owner)
    by_size = fewer_pairs.argsort(kind="stable")
    owner = owner.take(by_size)
    source = source.take(by_size)
    fewer = fewer_pairs.take(by_size)
    last_owner = sets[: np.count_nonzero(size)]  # the non-empty sets, in that order
    k = size.take(last_owner)
    last = k.cumsum()
    lines = np.empty((3, pairs), dtype=np.intp)  # per line: its set's first pair, y, index
    start = lines[0]
    start[:] = (last - k).repeat(k)
    last -= 1  # the last pair of every set
    # Positions of the limit points in the orders of x, y and z.
    limit = np.maximum(position[:3].take(source, axis=1), position[:3].take(owner, axis=1))
    values = np.empty((2, pairs))  # per pair: height t_z - z, width to the next x
    np.subtract(t[2].take(owner), sorted_values[2].take(limit[2]), out=values[0])
    x = sorted_values[0].take(limit[0])
    x_next = np.empty(pairs)
    x_next[:-1] = x[1:]
    x_next[last] = t[0].take(last_owner)
    np.subtract(x_next, x, out=values[1])
    # Lines: the y positions of every set in increasing order (the set's start in the keys).
    line = lines[1]
    base = start * (n + 1)
    np.add(base, limit[1], out=line)
    line.sort()
    line -= base
    line_next = np.empty_like(line)
    line_next[:-1] = line[1:]
    line_next[last] = cut[1].take(last_owner)
    y_values = sorted_values[1]
    dy = y_values.take(line_next) - y_values.take(line)
    if cells <= _BLOCK_CELLS:
        lines[2] = np.arange(pairs)
        areas = _line_areas(lines, values, limit[1], fewer, cells)
    else:  # the largest sets first, whole sets in blocks that stay in the cache
        set_cells = k.astype(np.intp)
        set_cells *= set_cells
        set_cells = set_cells.cumsum()
        # A block ends with the set that reaches the next multiple of _BLOCK_CELLS cells.
        ends = set_cells.searchsorted(np.arange(_BLOCK_CELLS, cells, _BLOCK_CELLS)) + 1
        ends = [*np.unique(ends[ends < len(k)]).tolist(), len(k)]
        set_cells = [0, *set_cells.take(np.array(ends) - 1).tolist()]
        line_ends = [0, *(last.take(np.array(ends) - 1) + 1).tolist()]
        areas = np.empty(pairs)
        for i in range(len(ends)):
            l0, l1 = line_ends[i], line_ends[i + 1]
            lines[2, l0:l1] = np.arange(l1 - l0)
            block = _line_areas(
                lines[:, l0:l1], values, limit[1], fewer[l0:l1], set_cells[i + 1] - set_cells[i]
            )
            areas[l0:l1] = block
    areas *= dy
    covered: np.ndarray = np.bincount(owner, weights=areas, minlength=n)
    return covered


def _line_areas(
    lines: np.ndarray, values: np.ndarray, y: np.ndarray, fewer: np.ndarray, cells: int
) -> np.ndarray:
    """Covered area of every line (the sum over its cells of height times width, in order
    of a) of whole sets given in decreasing size: ``lines`` holds per line its set's first
    pair, its y and its index among these lines; ``values`` the height and width of every
    pair, ``y`` its y; ``fewer`` minus the size of every line's set.

    The cells are stored column by column, column a holding the lines of the sets with more
    than a points: with the sets in decreasing size those are a prefix of the lines, so the
    running maximum along a is one call per column on contiguous cells.
    """
    K = -int(fewer[0])
    # Lines with more than a points, for a = 0, 1, ...
    width = fewer.searchsorted(np.arange(0, -K, -1, dtype=fewer.dtype))
    widths = width.tolist()
    bounds = [0, *width.cumsum().tolist()]
    # Every cell's line: its set's first pair, its y and its index; then the cell's pair (the
    # a-th by x of the line's set) with its height, width and y.
    index = _WORKSPACE.get(4 * cells, np.intp).reshape(4, cells)
    per_cell = np.concatenate([lines[:, :w] for w in widths], axis=1, out=index[:3])
    slot = per_cell[0]
    slot += np.arange(K).repeat(width)
    cell = values.take(
        slot, axis=1, out=_WORKSPACE.get(2 * cells, np.float64).reshape(2, -1), mode="clip"
    )
    cell_y = y.take(slot, out=index[3], mode="clip")
    covers = np.less_equal(cell_y, per_cell[1], out=_WORKSPACE.get(cells, np.bool_))
    heights = np.multiply(cell[0], covers, out=cell[0])  # of the points within the line's y
    for a in range(1, K):
        current = heights[bounds[a] : bounds[a] + widths[a]]
        np.maximum(current, heights[bounds[a - 1] : bounds[a - 1] + widths[a]], out=current)
    heights *= cell[1]
    areas: np.ndarray = np.bincount(per_cell[2], weights=heights, minlength=lines.shape[1])
    return areas


def _covered_by_limit_sets(
    P: np.ndarray,
    sorted_values: np.ndarray,
    owner: np.ndarray,
    source: np.ndarray,
    cut: np.ndarray,
) -> np.ndarray:
    """The covered volumes of :func:`_cells_covered` for sets too large for grids, by the
    general limit-set machinery on shared ranks (equal values share the lowest position)."""
    n = P.shape[1]
    values = list(sorted_values)
    rank = [np.searchsorted(v[:n], v, side="left") for v in values]  # rank of each position
    point_rank = [np.searchsorted(v[:n], p, side="left") for v, p in zip(values, P, strict=True)]
    limit = [np.maximum(r[source], r[owner]) for r in point_rank]
    hi = [r[c] for r, c in zip(rank, cut, strict=True)]
    return _set_volumes(limit, owner, hi, n, values)
