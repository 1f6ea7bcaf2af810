"""is_nondominated, pareto_front and pareto_rank: hand-made cases, duplicates, brute-force oracles."""

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mo_metrics import is_nondominated, pareto_front, pareto_rank


def brute_force(points, keep_duplicates):
    """O(n^2) reference (maximisation): dominated = another row >= everywhere and > somewhere."""
    n = len(points)
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        for j in range(n):
            dominates = (points[j] >= points[i]).all() and (points[j] > points[i]).any()
            earlier_copy = j < i and (points[j] == points[i]).all()
            if dominates or (earlier_copy and not keep_duplicates):
                keep[i] = False
    return keep


@st.composite
def clouds(draw, max_m=5, max_n=30):
    m = draw(st.integers(1, max_m))
    n = draw(st.integers(0, max_n))
    if draw(st.booleans()):
        elements = st.integers(0, 3).map(float)  # ties and duplicates
    else:
        elements = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
    return draw(hnp.arrays(np.float64, (n, m), elements=elements))


def test_two_objectives_by_hand():
    P = [[1, 2], [2, 1], [0, 0], [1, 2], [2, 0]]
    np.testing.assert_array_equal(is_nondominated(P), [True, True, False, False, False])
    np.testing.assert_array_equal(
        is_nondominated(P, keep_duplicates=True), [True, True, False, True, False]
    )
    np.testing.assert_array_equal(
        is_nondominated(P, maximise=False), [False, False, True, False, False]
    )


def test_one_objective_keeps_the_best():
    np.testing.assert_array_equal(is_nondominated([[1], [3], [3]]), [False, True, False])
    np.testing.assert_array_equal(
        is_nondominated([[1], [3], [3]], keep_duplicates=True), [False, True, True]
    )


def test_three_objectives_by_hand():
    P = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0], [1, 1, 0], [1, 1, 0]]
    np.testing.assert_array_equal(is_nondominated(P), [False, False, True, False, True, False])


def test_per_objective_directions():
    P = [[1, 3], [2, 2], [1, 1]]
    np.testing.assert_array_equal(is_nondominated(P, maximise=[True, False]), [False, True, True])
    np.testing.assert_array_equal(is_nondominated(P, maximise=[False, True]), [True, False, False])


def test_duplicates_keep_the_first_occurrence():
    P = [[0, 0], [2, 2], [1, 1], [2, 2], [2, 2]]
    assert np.flatnonzero(is_nondominated(P)).tolist() == [1]
    assert np.flatnonzero(is_nondominated(P, keep_duplicates=True)).tolist() == [1, 3, 4]


def test_pareto_front_keeps_original_order_and_copies():
    P = np.array([[3.0, 0.0], [0.0, 0.0], [0.0, 3.0], [1.0, 1.0]])
    front = pareto_front(P)
    np.testing.assert_array_equal(front, [[3, 0], [0, 3], [1, 1]])
    front[0, 0] = 99.0
    assert P[0, 0] == 3.0


def test_empty_inputs():
    assert is_nondominated([]).shape == (0,)
    assert is_nondominated(np.empty((0, 3))).shape == (0,)
    assert pareto_front(np.empty((0, 3))).shape == (0, 3)


@given(clouds(), st.booleans())
def test_matches_brute_force(points, keep_duplicates):
    got = is_nondominated(points, keep_duplicates=keep_duplicates)
    np.testing.assert_array_equal(got, brute_force(points, keep_duplicates))


@given(clouds())
def test_front_is_mutually_nondominated_and_idempotent(points):
    front = pareto_front(points)
    assert is_nondominated(front).all()
    np.testing.assert_array_equal(pareto_front(front), front)


@pytest.mark.parametrize("m", [3, 4, 6])
def test_large_clouds_match_brute_force(m):
    # Large enough to take the pruning and block-wise paths.
    rng = np.random.default_rng(m)
    points = rng.integers(0, 5, size=(600, m)).astype(float)
    for keep_duplicates in (False, True):
        got = is_nondominated(points, keep_duplicates=keep_duplicates)
        dominated = (
            (points[None, :, :] >= points[:, None, :]).all(axis=2)
            & (points[None, :, :] > points[:, None, :]).any(axis=2)
        ).any(axis=1)
        expected = ~dominated
        if not keep_duplicates:
            _, first = np.unique(points, axis=0, return_index=True)
            expected &= np.isin(np.arange(len(points)), first)
        np.testing.assert_array_equal(got, expected)


# --- pareto_rank (non-dominated sorting) -------------------------------------------------------


def brute_force_ranks(points):
    """Peel fronts by the definition (maximisation): front k = non-dominated rows of what is left."""
    dominates = (points[:, None, :] >= points[None, :, :]).all(axis=2) & (
        points[:, None, :] > points[None, :, :]
    ).any(axis=2)  # dominates[i, j]: row i dominates row j
    ranks = np.full(len(points), -1)
    left = np.ones(len(points), dtype=bool)
    front = 0
    while left.any():
        first = left & ~(dominates & left[:, None]).any(axis=0)
        ranks[first] = front
        left &= ~first
        front += 1
    return ranks


def test_pareto_rank_by_hand():
    P = [[1, 5], [2, 2], [3, 3], [1, 1], [0, 6], [2, 2], [3, 0]]
    assert pareto_rank(P).tolist() == [0, 1, 0, 2, 0, 1, 1]
    assert pareto_rank(P, maximise=False).tolist() == [1, 1, 2, 0, 0, 1, 0]
    assert pareto_rank(P, maximise=[True, False]).tolist() == [2, 1, 1, 1, 3, 1, 0]
    chain = [[0, 0, 0], [2, 2, 2], [1, 1, 1], [3, 3, 3], [1, 1, 1]]
    assert pareto_rank(chain).tolist() == [3, 1, 2, 0, 2]
    assert pareto_rank([[1], [3], [3], [2]]).tolist() == [2, 0, 0, 1]


def test_pareto_rank_edge_cases():
    assert pareto_rank([]).shape == (0,)
    assert pareto_rank(np.empty((0, 4))).dtype.kind == "i"
    assert pareto_rank([[5.0, -1.0]]).tolist() == [0]
    assert pareto_rank(np.ones((6, 3))).tolist() == [0] * 6  # copies never dominate each other
    # A tie in one objective is not dominance, a tie with a strict gain elsewhere is.
    assert pareto_rank([[1, 1, 0], [1, 1, 1], [1, 0, 1]]).tolist() == [1, 0, 1]


@given(clouds(max_m=6, max_n=40))
def test_pareto_rank_matches_brute_force(points):
    np.testing.assert_array_equal(pareto_rank(points), brute_force_ranks(points))


@given(clouds(max_m=5, max_n=30))
def test_pareto_ranks_are_fronts_peeled_by_is_nondominated(points):
    ranks = pareto_rank(points)
    if len(points):
        assert sorted(set(ranks.tolist())) == list(range(ranks.max() + 1))
    np.testing.assert_array_equal(ranks == 0, is_nondominated(points, keep_duplicates=True))


@pytest.mark.parametrize("m", [2, 3, 4])
def test_pareto_rank_of_large_clouds_matches_brute_force(m):
    rng = np.random.default_rng(40 + m)
    for points in (rng.random((500, m)), rng.integers(0, 6, size=(500, m)).astype(float)):
        np.testing.assert_array_equal(pareto_rank(points), brute_force_ranks(points))
