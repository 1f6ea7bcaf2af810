"""sparsity, expected_utility, maximum_utility_loss, igd, igd_plus, the epsilon indicators,
cardinality: hand-computed values and brute-force oracles."""

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mo_metrics import (
    cardinality,
    epsilon_additive,
    epsilon_multiplicative,
    expected_utility,
    igd,
    igd_plus,
    maximum_utility_loss,
    sparsity,
    uniform_weights,
)

# --- sparsity (Definition 2) -------------------------------------------------------------------


def test_sparsity_is_mean_squared_neighbour_distance_on_a_2d_front():
    # Fig. 2(b) of the paper: four points, S = (d0^2 + d1^2 + d2^2) / 3.
    front = np.array([[0.0, 4.0], [1.0, 3.0], [2.0, 2.0], [4.0, 0.0]])
    d2 = np.sum(np.diff(front, axis=0) ** 2, axis=1)  # 2, 2, 8
    assert sparsity(front) == pytest.approx(d2.sum() / 3) == pytest.approx(4.0)


def test_sparsity_sorts_each_objective_separately():
    # Definition 2 sorts every objective on its own: objective 0 gaps 1, 1; objective 1 gaps
    # 1, 1 (not the row order's 2, -1): (1 + 1 + 1 + 1) / 2.
    assert sparsity([[0, 0], [1, 2], [2, 1]]) == pytest.approx(2.0)
    # Three objectives: gaps (1, 2), (3, 1), (0, 0) -> (1 + 4 + 9 + 1 + 0 + 0) / 2.
    assert sparsity([[0, 0, 5], [1, 3, 5], [3, 4, 5]]) == pytest.approx(7.5)


@pytest.mark.parametrize("points", [[], np.empty((0, 2)), [[1.0, 2.0]]])
def test_sparsity_of_fewer_than_two_points_is_zero(points):
    assert sparsity(points) == 0.0


@given(
    hnp.arrays(
        np.float64,
        st.tuples(st.integers(2, 12), st.integers(1, 4)),
        elements=st.floats(-10, 10, allow_nan=False),
    ),
    st.randoms(use_true_random=False),
)
def test_sparsity_ignores_row_order(points, random):
    order = list(range(len(points)))
    random.shuffle(order)
    assert sparsity(points[order]) == pytest.approx(sparsity(points), rel=1e-12, abs=1e-12)


# --- utility-based metrics ---------------------------------------------------------------------


def test_expected_utility_by_hand():
    front = [[1.0, 0.0], [0.0, 1.0], [0.6, 0.6]]
    weights = [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
    # best utilities: 1.0, 0.6, 1.0
    assert expected_utility(front, weights) == pytest.approx(2.6 / 3)
    assert expected_utility(front, [0.5, 0.5]) == pytest.approx(0.6)  # one weight vector


def test_expected_utility_is_monotone_in_the_front():
    weights = uniform_weights(3, 10)
    small = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    assert expected_utility([*small, [0.0, 0.0, 1.0]], weights) > expected_utility(small, weights)


def test_maximum_utility_loss_by_hand():
    front = [[1.0, 0.0], [0.0, 1.0]]
    reference = [[1.0, 0.0], [0.0, 1.0], [0.8, 0.8]]
    weights = [[1.0, 0.0], [0.5, 0.5], [0.25, 0.75]]
    # losses: 0, 0.8 - 0.5, 0.8 - 0.75
    assert maximum_utility_loss(front, reference, weights) == pytest.approx(0.3)
    assert maximum_utility_loss(reference, reference, weights) == 0.0
    # A front better than the reference everywhere has a negative loss.
    assert maximum_utility_loss([[2.0, 2.0]], reference, weights) == pytest.approx(-1.0)


# --- igd and cardinality -----------------------------------------------------------------------


def test_igd_by_hand():
    assert igd([[0.0, 0.0]], [[3.0, 4.0], [0.0, 0.0]]) == pytest.approx(2.5)
    reference = [[0.0, 1.0], [1.0, 0.0]]
    assert igd(reference, reference) == 0.0
    # Each reference point takes its own nearest front point.
    assert igd([[0.0, 2.0], [1.0, 0.5]], reference) == pytest.approx(0.75)


def test_igd_handles_many_points_in_blocks():
    rng = np.random.default_rng(0)
    front, reference = rng.random((1500, 2)), rng.random((900, 2))
    brute = np.sqrt(((reference[:, None] - front[None]) ** 2).sum(axis=2)).min(axis=1).mean()
    assert igd(front, reference) == pytest.approx(brute, rel=1e-12)


def test_cardinality_counts_distinct_nondominated_points():
    assert cardinality([[1, 2], [2, 1], [2, 1], [0, 0]]) == 2
    assert cardinality([[1, 2], [2, 1], [0, 0]], maximise=False) == 1
    assert cardinality(np.empty((0, 2))) == 0
    assert type(cardinality([[1.0]])) is int


# --- igd_plus and the epsilon indicators ----------------------------------------------------------


def test_igd_plus_by_hand():
    reference = [[0.0, 4.0], [4.0, 0.0]]
    # Maximised: [1, 3] falls short of [0, 4] by 1 in the second objective only, and of [4, 0]
    # by 3 in the first only.
    assert igd_plus([[1.0, 3.0]], reference) == pytest.approx((1.0 + 3.0) / 2)
    # Minimised, the same front is worse by 1 in the first objective of [0, 4] and by 3 in the
    # second of [4, 0].
    assert igd_plus([[1.0, 3.0]], reference, maximise=False) == pytest.approx(2.0)
    # Being better counts for nothing; IGD would count it.
    assert igd_plus([[5.0, 5.0]], reference) == 0.0
    assert igd([[5.0, 5.0]], reference) > 0
    # Per-objective directions: first maximised, second minimised; [4, 0] is met exactly.
    assert igd_plus([[4.0, 0.0]], reference, maximise=[True, False]) == 0.0
    assert igd_plus([[4.0, 1.0]], [[4.0, 0.0]], maximise=[True, False]) == 1.0


def test_igd_plus_is_weakly_pareto_compliant_where_igd_is_not():
    # Example 4 of Ishibuchi et al. (2015), minimised: A dominates B's region, IGD prefers B.
    reference = [[10, 0], [6, 1], [2, 2], [1, 6], [0, 10]]
    A = [[4, 2], [3, 3], [2, 4]]
    B = [[8, 2], [4, 4], [2, 8]]
    assert igd_plus(A, reference, maximise=False) < igd_plus(B, reference, maximise=False)
    assert igd(A, reference) > igd(B, reference)


def test_epsilon_additive_by_hand():
    front = [[1.0, 3.0], [3.0, 1.0]]
    assert epsilon_additive(front, front) == 0.0
    assert epsilon_additive(front, [[2.0, 2.0]]) == 1.0
    assert epsilon_additive(front, [[2.0, 2.0]], maximise=False) == 1.0
    assert epsilon_additive([[2.0, 2.0]], [[1.0, 1.0], [1.5, 0.0]]) == -0.5
    assert epsilon_additive([[2.0, 2.0]], [[3.0, 1.5]], maximise=[True, False]) == 1.0
    # Not symmetric: the reference set is the one to be covered.
    assert epsilon_additive([[0.0, 0.0]], [[1.0, 1.0]]) == 1.0
    assert epsilon_additive([[1.0, 1.0]], [[0.0, 0.0]]) == -1.0


def test_epsilon_multiplicative_by_hand():
    front = [[1.0, 4.0], [4.0, 1.0]]
    assert epsilon_multiplicative(front, front) == 1.0
    assert epsilon_multiplicative(front, [[2.0, 2.0]]) == 2.0
    assert epsilon_multiplicative(front, [[2.0, 2.0]], maximise=False) == 2.0
    assert epsilon_multiplicative([[4.0, 4.0]], [[2.0, 1.0]]) == 0.5
    # First maximised (needs 3 / 1), second minimised (needs 4 / 2): the larger factor.
    assert epsilon_multiplicative([[1.0, 4.0]], [[3.0, 2.0]], maximise=[True, False]) == 3.0


def brute_force_reference_indicators(front, reference, maximise):
    """All three by their formulas, one reference point and one front point at a time."""
    sign = np.where(maximise, 1.0, -1.0)
    distances, additive, multiplicative = [], [], []
    for r in reference:
        short = [np.maximum(sign * (r - a), 0.0) for a in front]
        distances.append(min(float(np.sqrt(s @ s)) for s in short))
        additive.append(min(float(np.max(sign * (r - a))) for a in front))
        ratios = [np.where(maximise, r / a, a / r) for a in front]
        multiplicative.append(min(float(np.max(q)) for q in ratios))
    return np.mean(distances), max(additive), max(multiplicative)


@given(
    st.integers(1, 4).flatmap(
        lambda m: st.tuples(
            hnp.arrays(
                np.float64,
                st.tuples(st.integers(1, 8), st.just(m)),
                elements=st.sampled_from([0.5, 1.0, 2.0, 3.0]),
            ),
            hnp.arrays(
                np.float64, st.tuples(st.integers(1, 8), st.just(m)), elements=st.floats(0.1, 4.0)
            ),
            hnp.arrays(np.bool_, st.just(m)),
        )
    )
)
def test_reference_indicators_match_brute_force(sets):
    front, reference, maximise = sets
    expected = brute_force_reference_indicators(front, reference, maximise)
    got = (
        igd_plus(front, reference, maximise=maximise),
        epsilon_additive(front, reference, maximise=maximise),
        epsilon_multiplicative(front, reference, maximise=maximise),
    )
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_reference_indicators_handle_many_points_in_blocks():
    rng = np.random.default_rng(1)
    front, reference = rng.random((1500, 3)) + 0.1, rng.random((900, 3)) + 0.1
    expected = brute_force_reference_indicators(front[:300], reference[:200], np.ones(3, bool))
    got = (
        igd_plus(front[:300], reference[:200]),
        epsilon_additive(front[:300], reference[:200]),
        epsilon_multiplicative(front[:300], reference[:200]),
    )
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # 900 reference rows against 1500 front points span several blocks: same as one matrix.
    short = np.maximum(reference[:, None, :] - front[None], 0.0)
    assert igd_plus(front, reference) == pytest.approx(
        np.sqrt((short**2).sum(axis=2)).min(axis=1).mean(), rel=1e-12
    )
    assert epsilon_additive(front, reference) == pytest.approx(
        (reference[:, None, :] - front[None]).max(axis=2).min(axis=1).max(), rel=1e-12
    )
    assert epsilon_multiplicative(front, reference) == pytest.approx(
        (reference[:, None, :] / front[None]).max(axis=2).min(axis=1).max(), rel=1e-12
    )
