"""The internal algorithms behind one public function agree with each other on the same input.

The public functions pick an algorithm by size and number of objectives and filter dominated
rows first, so these tests call each one directly, on raw sets with ties, exact copies and
dominated rows, to cover paths that the public tests reach only on some inputs.
"""

import importlib
from itertools import pairwise

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

hv = importlib.import_module("mo_metrics.hypervolume")
ls = importlib.import_module("mo_metrics._limit_sets")
dom = importlib.import_module("mo_metrics.dominance")


def slicing_oracle(points, ref):
    """Hypervolume of a minimisation set by plain slicing: one slab per distinct last value."""
    points = points[(points < ref).all(axis=1)]
    if len(points) == 0:
        return 0.0
    if points.shape[1] == 1:
        return float(ref[0] - points[:, 0].min())
    levels = np.unique(points[:, -1])
    bounds = np.append(levels, ref[-1])
    return sum(
        (upper - level) * slicing_oracle(points[points[:, -1] <= level, :-1], ref[:-1])
        for level, upper in pairwise(bounds)
    )


def minimised_sets(m, n, seed):
    rng = np.random.default_rng(seed)
    sphere = np.abs(rng.standard_normal((n, m)))
    sphere = -sphere / np.linalg.norm(sphere, axis=1, keepdims=True)
    grid = rng.integers(-4, 0, size=(n, m)).astype(float)  # ties, copies, dominated rows
    copies = np.concatenate([sphere[: n // 2], sphere[: n // 4], 0.5 * sphere[: n // 4]])
    return [(sphere, np.zeros(m)), (grid, np.full(m, 0.5)), (rng.permutation(copies), np.zeros(m))]


def leave_one_out(points, ref):
    total = slicing_oracle(points, ref)
    return np.array(
        [total - slicing_oracle(np.delete(points, i, axis=0), ref) for i in range(len(points))]
    )


@pytest.mark.parametrize(
    ("m", "n"), [(2, 30), (3, 12), (3, 40), (4, 15), (4, 25), (5, 9), (5, 14), (6, 8)]
)
def test_hypervolume_algorithms_agree(m, n):
    for points, ref in minimised_sets(m, n, seed=m * 100 + n):
        expected = slicing_oracle(points, ref)
        results = {"limit sets": ls.limit_set_hypervolume(points, ref)}
        if n ** (m - 1) <= 60_000:
            results["dense"] = hv._hv_dense(points, ref)
        if m == 3:
            results["3-D sweep"] = hv._hv3d(points, ref)
        if m == 2:
            results["2-D"] = hv._hv2d(points, ref)
        for name, value in results.items():
            assert value == pytest.approx(expected, rel=1e-12), name


@given(
    st.integers(2, 5).flatmap(
        lambda m: hnp.arrays(
            np.float64,
            st.tuples(st.integers(1, 9), st.just(m)),
            elements=st.sampled_from([-4.0, -3.0, -2.5, -2.0, -1.0, -0.5]),
        )
    )
)
def test_limit_sets_match_slicing_on_small_tied_sets(points):
    ref = np.zeros(points.shape[1])
    expected = slicing_oracle(points, ref)
    assert ls.limit_set_hypervolume(points, ref) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    with pytest.MonkeyPatch.context() as patch:  # small sets rarely reach the pruning on their own
        patch.setattr(ls, "_PRUNE_RATIO", 0.0)
        pruned = ls.limit_set_hypervolume(points, ref)
    assert pruned == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(("m", "n"), [(3, 10), (4, 12), (5, 8)])
def test_limit_set_contributions_are_leave_one_out(m, n):
    # Every row, dominated or copied ones included: removing a copy or a dominated row changes
    # nothing, so their contributions are 0.
    for points, ref in minimised_sets(m, n, seed=m + n):
        got = ls.limit_set_contributions(points, ref, np.arange(len(points)))
        expected = leave_one_out(points, ref)
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 7, 30, 60])
def test_3d_contribution_sweep_is_leave_one_out(n):
    # Raw sets: the sweep itself must handle dominated rows, copies (of a whole point or only of
    # its projection) and ties in every coordinate.
    for points, ref in minimised_sets(3, n, seed=n):
        inside = points[(points < ref).all(axis=1)]
        got = hv._contributions_3d(inside, ref)
        np.testing.assert_allclose(got, leave_one_out(inside, ref), rtol=1e-10, atol=1e-12)


@given(
    hnp.arrays(
        np.float64,
        st.tuples(st.integers(1, 14), st.just(3)),
        elements=st.sampled_from([-4.0, -3.0, -2.0, -1.5, -1.0]),
    )
)
def test_3d_contribution_sweep_on_small_tied_sets(points):
    ref = np.zeros(3)
    expected = ls.limit_set_contributions(points, ref, np.arange(len(points)))
    np.testing.assert_allclose(hv._contributions_3d(points, ref), expected, atol=1e-12)


def test_3d_contribution_sweep_hides_and_trims():
    # p = (0, 0, 0) alone owns [0, 2)^2 for z in [0, 1): 4. From z = 1, q = (1, 1, 1) hides in
    # p's box and covers [1, 2)^2: 3 per unit of z. From z = 2, the new neighbour r = (1.5, -1, 2)
    # cuts p's box to x < 1.5, where q still covers [1, 1.5) x [1, 2): 3 - 0.5 for two units.
    # r owns [1.5, 2) x [-1, 0) for those two units; q (dominated by p) owns nothing.
    points = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [1.5, -1.0, 2.0]])
    ref = np.array([2.0, 2.0, 4.0])
    expected = [4.0 + 3.0 + 2.5 * 2, 0.0, 0.5 * 2]
    np.testing.assert_allclose(hv._contributions_3d(points, ref), expected)
    np.testing.assert_allclose(leave_one_out(points, ref), expected)


@pytest.mark.parametrize("m", [4, 5])
def test_blocks_pruning_and_wide_ranks_change_nothing(m, monkeypatch):
    points, ref = minimised_sets(m, 40, seed=m)[0]
    queries = np.arange(0, 40, 3)
    expected = (
        ls.limit_set_hypervolume(points, ref),
        ls.limit_set_contributions(points, ref, queries),
    )
    variants = [
        ("_PAIR_BLOCK", 7),  # many tiny batches of pairs
        ("_PRUNE_RATIO", 0.0),  # always prune
        ("_PRUNE_RATIO", float("inf")),  # never prune
        ("_INT16_ROWS", 0),  # int32 ranks
    ]
    for name, value in variants:
        with monkeypatch.context() as patch:
            patch.setattr(ls, name, value)
            total = ls.limit_set_hypervolume(points, ref)
            contributions = ls.limit_set_contributions(points, ref, queries)
        assert total == pytest.approx(expected[0], rel=1e-12), name
        np.testing.assert_allclose(contributions, expected[1], rtol=1e-12, atol=1e-15)


def test_pruning_removes_limit_points_on_fronts(monkeypatch):
    # Guards the test above against passing vacuously: the pruning must actually fire.
    removed = []
    prune = ls._not_two_free_dominated

    def counting(*args):
        keep = prune(*args)
        removed.append(0 if keep is None else int((~keep).sum()))
        return keep

    points, ref = minimised_sets(5, 60, seed=1)[0]
    default = ls._PRUNE_RATIO
    monkeypatch.setattr(ls, "_PRUNE_RATIO", float("inf"))
    unpruned = ls.limit_set_hypervolume(points, ref)
    monkeypatch.setattr(ls, "_PRUNE_RATIO", default)
    monkeypatch.setattr(ls, "_not_two_free_dominated", counting)
    assert ls.limit_set_hypervolume(points, ref) == pytest.approx(unpruned, rel=1e-12)
    assert sum(removed) > 0


def test_limit_sets_against_moocore_on_raw_clouds():
    # Unfiltered input: the algorithm itself must cope with dominated rows, copies and ties.
    moocore = pytest.importorskip("moocore")
    rng = np.random.default_rng(11)
    for m, n in [(4, 150), (5, 80), (6, 40)]:
        front = np.abs(rng.standard_normal((n, m)))
        front /= np.linalg.norm(front, axis=1, keepdims=True)
        clouds = [
            rng.integers(0, 7, size=(n, m)).astype(float),
            rng.permutation(np.concatenate([front, front[: n // 3], 0.9 * front[: n // 3]])),
        ]
        for points in clouds:
            ref = np.full(m, -0.5)
            expected = moocore.hypervolume(points, ref=ref, maximise=True)
            got = ls.limit_set_hypervolume(-points, -ref)
            assert got == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("m", [2, 3])
def test_nondominated_sweeps_agree_with_blockwise_filter(m):
    rng = np.random.default_rng(m)
    points = rng.integers(0, 6, size=(700, m)).astype(float)
    S = points[dom.lexsort_rows(points)]
    special = dom._first_nondominated_sorted_2d if m == 2 else dom._first_nondominated_sorted_3d
    np.testing.assert_array_equal(special(S), dom._first_nondominated_sorted(S))


def test_pruning_keeps_every_nondominated_row_and_copy():
    rng = np.random.default_rng(0)
    points = rng.integers(0, 5, size=(500, 4)).astype(float)
    kept = set(dom.prune_dominated(points).tolist())
    every = np.flatnonzero(dom.nondominated_mask(points, keep_duplicates=True))
    assert set(every.tolist()) <= kept
