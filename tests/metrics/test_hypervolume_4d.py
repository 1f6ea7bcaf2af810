"""The 4-D hypervolume path (prefix bitsets, face pruning, padded grids or cells by column)
against moocore and a brute-force cell count, on the inputs that exercise each of its branches."""

import itertools
import threading

import numpy as np
import pytest

import mo_metrics
from mo_metrics import _hv4d

moocore = pytest.importorskip("moocore")

RTOL = 1e-9


def sphere_front(rng, n):
    points = np.abs(rng.standard_normal((n, 4)))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def cell_count(points, ref):
    """Brute force for integer points (maximised): the number of unit cells they dominate."""
    points = np.asarray(points, dtype=int)
    ref = np.asarray(ref, dtype=int)
    top = points.max(axis=0)
    corners = np.array(
        list(itertools.product(*(range(r, t) for r, t in zip(ref, top, strict=True))))
    )
    if len(corners) == 0:
        return 0
    covered = (points[None, :, :] >= corners[:, None, :] + 1).all(axis=2).any(axis=1)
    return int(covered.sum())


def check(points, ref, expected=None):
    ours = mo_metrics.hypervolume(points, ref=ref)
    theirs = moocore.hypervolume(points, ref=ref, maximise=True)
    assert ours == pytest.approx(theirs, rel=RTOL, abs=1e-12)
    if expected is not None:
        assert ours == expected
    return ours


@pytest.mark.parametrize("n", [21, 40, 80, 200, 400])
def test_sphere_fronts(n):
    # From just above the dense-grid cut-off (21**3 > 8000 cells) to sets whose limit sets are
    # large enough to be pruned.
    rng = np.random.default_rng(n)
    for _ in range(3):
        check(sphere_front(rng, n), -0.1 * rng.random(4))


@pytest.mark.parametrize("n", [30, 200])
def test_uniform_clouds(n):
    # Most points are dominated: the matrices are built again on the non-dominated rows.
    rng = np.random.default_rng(10 + n)
    for _ in range(3):
        check(rng.random((n, 4)), np.zeros(4))


def test_front_with_a_few_dominated_points():
    # Fewer than a quarter dominated: they stay as limit-set sources and must add nothing.
    rng = np.random.default_rng(3)
    front = sphere_front(rng, 150)
    dominated = front[:20] * rng.uniform(0.5, 0.99, size=(20, 1))
    expected = check(front, np.zeros(4))
    assert check(np.concatenate([front, dominated]), np.zeros(4)) == pytest.approx(
        expected, rel=1e-12
    )


def test_duplicates_add_nothing():
    rng = np.random.default_rng(4)
    front = sphere_front(rng, 120)
    expected = check(front, np.zeros(4))
    copies = np.concatenate([front, front[:60], front[:10]])
    shuffled = copies[rng.permutation(len(copies))]
    assert check(shuffled, np.zeros(4)) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("column", range(4))
def test_ties_in_one_objective(column):
    # Few distinct values in one objective: many equal ranks, ties in the swept objective when
    # column == 3 (a dominated row may then come before the row that dominates it).
    rng = np.random.default_rng(5 + column)
    points = sphere_front(rng, 200)
    points[:, column] = np.round(points[:, column] * 4) / 4
    check(points, np.zeros(4))


def test_integer_grids_match_the_cell_count():
    # Ties everywhere, duplicates and dominated points, checked against the cell count.
    rng = np.random.default_rng(6)
    for n in (25, 60, 150):
        points = rng.integers(0, 6, size=(n, 4)).astype(float)
        ref = np.zeros(4)
        check(points, ref, expected=float(cell_count(points, ref)))


def test_integer_fronts_match_the_cell_count():
    # A front on an integer simplex (x + y + z + w = 8): ties in every objective, nothing dominated.
    points = np.array(
        [p for p in itertools.product(range(9), repeat=4) if sum(p) == 8], dtype=float
    )
    assert len(points) == 165
    check(points, np.zeros(4), expected=float(cell_count(points, np.zeros(4))))
    # Shifted so that some points lie on the faces of the reference box: they add nothing.
    ref = np.array([1.0, 0.0, 2.0, 0.0])
    inside = points[(points > ref).all(axis=1)]
    ours = check(points, ref, expected=float(cell_count(inside, ref)))
    assert ours == mo_metrics.hypervolume(inside, ref=ref)


def test_points_on_the_reference_faces_add_nothing():
    rng = np.random.default_rng(7)
    front = sphere_front(rng, 100)
    on_faces = sphere_front(rng, 40)
    on_faces[np.arange(40), rng.integers(0, 4, size=40)] = 0.0  # equal to ref in one objective
    expected = check(front, np.zeros(4))
    assert check(np.concatenate([front, on_faces]), np.zeros(4)) == pytest.approx(
        expected, rel=1e-12
    )


def test_one_point_above_many_others():
    # The last point in the sweep has every earlier point strictly inside its box (no cut, no
    # face point): one big limit set, no pruning.
    rng = np.random.default_rng(8)
    rest = 0.5 * sphere_front(rng, 60)
    corner = np.array([[0.9, 0.9, 0.9, 0.01]])
    check(np.concatenate([rest, corner]), np.zeros(4))


def test_a_thousand_points():
    # 18 words of bits per point (not a power of two), a few dominated rows and duplicates.
    rng = np.random.default_rng(9)
    front = sphere_front(rng, 1100)
    points = np.concatenate([front, 0.9 * front[:50], front[:5]])
    check(points, np.zeros(4))


def test_limit_sets_too_large_for_grids(monkeypatch):
    # Past the grid budget the limit sets go to the general limit-set machinery.
    monkeypatch.setattr(_hv4d, "_GRID_CELLS", 16)
    rng = np.random.default_rng(10)
    check(sphere_front(rng, 150), np.zeros(4))
    points = rng.integers(0, 6, size=(80, 4)).astype(float)
    check(points, np.zeros(4), expected=float(cell_count(points, np.zeros(4))))


@pytest.mark.parametrize("cells", [1, 400])
def test_chunks_of_words(monkeypatch, cells):
    # Tables too large for one piece are built a few words (here one or two) at a time: the
    # cuts are merged across chunks, the limit sets come in pieces, and face points prune only
    # the points of their own chunk.
    monkeypatch.setattr(_hv4d, "_TABLE_CELLS", cells)
    rng = np.random.default_rng(11)
    check(sphere_front(rng, 300), np.zeros(4))
    points = rng.integers(0, 6, size=(150, 4)).astype(float)
    check(points, np.zeros(4), expected=float(cell_count(points, np.zeros(4))))


def test_grids_beyond_the_kept_buffer(monkeypatch):
    # Grids and cells larger than the per-thread buffer get arrays of their own.
    monkeypatch.setattr(_hv4d, "_WORKSPACE_CELLS", 10)
    rng = np.random.default_rng(12)
    points = sphere_front(rng, 200)
    expected = check(points, np.zeros(4))
    for path in ("grid", "cells"):
        assert forced(monkeypatch, path, points, np.zeros(4)) == expected


def forced(monkeypatch, path, points, ref):
    """hypervolume with level two forced onto one path: the padded grid or the cells."""
    with monkeypatch.context() as patch:
        if path == "grid":
            patch.setattr(_hv4d, "_PAD_RATIO", 10**9)
        else:
            patch.setattr(_hv4d, "_PAD_RATIO", 0)
            patch.setattr(_hv4d, "_PAD_SLACK", -1)
        return mo_metrics.hypervolume(points, ref=ref)


def test_padded_grid_and_cells_agree_to_the_bit(monkeypatch):
    # The two ways of level two hold the same cells and sum them in the same order: the same
    # float, on fronts, on ties and duplicates, and with a few sets much larger than the rest.
    rng = np.random.default_rng(14)
    front = sphere_front(rng, 150)
    corners = 0.6 + 0.3 * rng.random((4, 4))
    corners[:, 3] = 0.01 * rng.random(4)  # last in the sweep, above many: large limit sets
    inputs = [
        (sphere_front(rng, 40), np.zeros(4)),
        (sphere_front(rng, 200), -0.1 * rng.random(4)),
        (rng.integers(0, 6, size=(150, 4)).astype(float), np.zeros(4)),
        (np.concatenate([front, front[:30]]), np.zeros(4)),
        (np.concatenate([0.5 * front, corners]), np.zeros(4)),
    ]
    for points, ref in inputs:
        grid = forced(monkeypatch, "grid", points, ref)
        cells = forced(monkeypatch, "cells", points, ref)
        assert grid == cells
        assert cells == check(points, ref)


def test_cells_in_blocks(monkeypatch):
    # Past _BLOCK_CELLS the cells go a block of whole sets at a time (here a few sets each,
    # and sets larger than a block alone): the same float as in one block.
    rng = np.random.default_rng(15)
    inputs = [
        (sphere_front(rng, 200), np.zeros(4)),
        (rng.integers(0, 6, size=(150, 4)).astype(float), np.zeros(4)),
    ]
    for points, ref in inputs:
        whole = forced(monkeypatch, "cells", points, ref)
        with monkeypatch.context() as patch:
            patch.setattr(_hv4d, "_BLOCK_CELLS", 20)
            assert forced(patch, "cells", points, ref) == whole
    check(*inputs[0])


def test_chunks_of_at_most_fifteen_words(monkeypatch):
    # However large the table budget, a chunk holds at most 15 words (the lowest-cut bit
    # arithmetic relies on it): 1100 points are 18 words, done as 15 and 3.
    monkeypatch.setattr(_hv4d, "_TABLE_CELLS", 1 << 30)
    rng = np.random.default_rng(16)
    check(sphere_front(rng, 1100), np.zeros(4))


def test_no_limit_sets():
    # Equal in y and z, the points only trade x against w: every box is cut down to nothing
    # that an earlier point could cover, and the volume is the 2-D one times the y-z square.
    x = np.linspace(1.0, 2.0, 40)
    points = np.column_stack([x, np.ones(40), np.ones(40), 3.0 - x])
    expected = float(np.sum(np.diff(np.append(0.0, x)) * (3.0 - x)))
    assert check(points, np.zeros(4)) == pytest.approx(expected, rel=1e-12)


def test_threads_share_nothing():
    # The grid buffer is per thread: concurrent calls give the results of sequential ones.
    rng = np.random.default_rng(13)
    inputs = [sphere_front(rng, n) for n in (60, 120, 200, 260)]
    expected = [mo_metrics.hypervolume(points, ref=np.zeros(4)) for points in inputs]
    results: dict[int, list[float]] = {}

    def work(i: int) -> None:
        results[i] = [mo_metrics.hypervolume(inputs[i], ref=np.zeros(4)) for _ in range(5)]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(inputs))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for i, value in enumerate(expected):
        assert results[i] == [value] * 5
