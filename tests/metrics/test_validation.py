"""Bad input raises ValueError naming the argument and saying what was expected."""

import numpy as np
import pytest

from mo_metrics import (
    cardinality,
    epsilon_additive,
    epsilon_multiplicative,
    expected_utility,
    hypervolume,
    hypervolume_contributions,
    igd,
    igd_plus,
    is_nondominated,
    maximum_utility_loss,
    pareto_front,
    pareto_rank,
    sparsity,
)

GOOD = np.array([[1.0, 2.0], [2.0, 1.0]])
WEIGHTS = np.array([[0.5, 0.5]])

# Every function taking a point set, with the point set as its first argument.
POINT_FUNCTIONS = {
    "hypervolume": lambda p: hypervolume(p, ref=[0.0, 0.0]),
    "hypervolume_contributions": lambda p: hypervolume_contributions(p, ref=[0.0, 0.0]),
    "is_nondominated": lambda p: is_nondominated(p),
    "pareto_front": lambda p: pareto_front(p),
    "sparsity": lambda p: sparsity(p),
    "cardinality": lambda p: cardinality(p),
    "pareto_rank": lambda p: pareto_rank(p),
}
FRONT_FUNCTIONS = {
    "expected_utility": lambda f: expected_utility(f, WEIGHTS),
    "maximum_utility_loss": lambda f: maximum_utility_loss(f, GOOD, WEIGHTS),
    "igd": lambda f: igd(f, GOOD),
    "igd_plus": lambda f: igd_plus(f, GOOD),
    "epsilon_additive": lambda f: epsilon_additive(f, GOOD),
    "epsilon_multiplicative": lambda f: epsilon_multiplicative(f, GOOD),
}
# The reference-set indicators, with their reference front as the second argument.
REFERENCE_FUNCTIONS = {
    "igd": igd,
    "igd_plus": igd_plus,
    "epsilon_additive": epsilon_additive,
    "epsilon_multiplicative": epsilon_multiplicative,
    "maximum_utility_loss": lambda f, r: maximum_utility_loss(f, r, WEIGHTS),
}


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("name", sorted(POINT_FUNCTIONS))
def test_points_must_be_finite(name, bad):
    points = GOOD.copy()
    points[1, 0] = bad
    with pytest.raises(ValueError, match=r"points: expected finite values, got .* \(1, 0\)"):
        POINT_FUNCTIONS[name](points)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("name", sorted(FRONT_FUNCTIONS))
def test_fronts_must_be_finite(name, bad):
    front = GOOD.copy()
    front[0, 1] = bad
    with pytest.raises(ValueError, match="front: expected finite values"):
        FRONT_FUNCTIONS[name](front)


@pytest.mark.parametrize(
    ("points", "got"),
    [([1.0, 2.0], "1-D array of shape \\(2,\\)"), (np.ones((2, 2, 2)), "3-D array"), (3.0, "0-D")],
)
@pytest.mark.parametrize("name", sorted(POINT_FUNCTIONS))
def test_points_must_be_2d(name, points, got):
    with pytest.raises(ValueError, match=f"points: expected a 2-D array of shape .*, got a {got}"):
        POINT_FUNCTIONS[name](points)


@pytest.mark.parametrize("name", sorted(FRONT_FUNCTIONS))
def test_fronts_must_be_2d(name):
    with pytest.raises(ValueError, match="front: expected a 2-D array"):
        FRONT_FUNCTIONS[name]([1.0, 2.0])


@pytest.mark.parametrize("function", [hypervolume, hypervolume_contributions])
def test_ref_length_must_match_the_objectives(function):
    # The crash reported in morl-baselines: a reference point of the wrong length.
    with pytest.raises(
        ValueError,
        match=r"ref: expected length 2 \(one value per objective .* got length 3",
    ):
        function(GOOD, ref=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"ref: expected a 1-D array .* shape \(1, 2\)"):
        function(GOOD, ref=[[0.0, 0.0]])
    with pytest.raises(ValueError, match="ref: expected finite values"):
        function(GOOD, ref=[0.0, np.nan])
    with pytest.raises(ValueError, match="ref: expected length 3"):
        function(np.empty((0, 3)), ref=[0.0, 0.0])


def test_maximise_must_be_bools_of_the_right_length():
    with pytest.raises(
        ValueError, match=r"maximise: expected a bool or 2 bools \(one per objective\)"
    ):
        hypervolume(GOOD, ref=[0, 0], maximise=[True, False, True])
    with pytest.raises(ValueError, match="maximise: expected a bool or a sequence of bools"):
        is_nondominated(GOOD, maximise="yes")
    with pytest.raises(ValueError, match="maximise: expected a bool"):
        is_nondominated(GOOD, maximise=[1, 0])


@pytest.mark.parametrize("empty", [[], np.empty((0, 2))])
def test_empty_sets_are_rejected_where_the_metric_is_undefined(empty):
    with pytest.raises(ValueError, match="front: expected at least one point"):
        expected_utility(empty, WEIGHTS)
    with pytest.raises(ValueError, match="front: expected at least one point"):
        igd(empty, GOOD)
    with pytest.raises(ValueError, match="reference_front: expected at least one point"):
        igd(GOOD, empty)
    with pytest.raises(ValueError, match="reference_front: expected at least one point"):
        maximum_utility_loss(GOOD, empty, WEIGHTS)
    with pytest.raises(ValueError, match="ref: expected at least one value"):
        hypervolume([], ref=[])


def test_reference_front_objectives_must_match():
    with pytest.raises(
        ValueError, match=r"reference_front: expected 2 objectives \(columns\), got shape \(1, 3\)"
    ):
        igd(GOOD, [[1.0, 2.0, 3.0]])


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ([[1.2, -0.2]], "weights: expected non-negative weights, got -0.2 in row 0, column 1"),
        (
            [[0.5, 0.5], [0.7, 0.7]],
            "weights: expected rows summing to 1 .* got a sum of 1.4 in row 1",
        ),
        (
            [[1.0, 0.0, 0.0]],
            r"weights: expected 2 columns \(one entry per objective\), got shape \(1, 3\)",
        ),
        (np.empty((0, 2)), "weights: expected at least one weight vector"),
        ([[np.nan, 1.0]], "weights: expected finite values"),
        (np.ones((1, 1, 2)) / 2, "weights: expected a 1-D weight vector or a 2-D array"),
    ],
)
def test_weights_must_be_on_the_simplex(weights, message):
    with pytest.raises(ValueError, match=message):
        expected_utility(GOOD, weights)
    with pytest.raises(ValueError, match=message):
        maximum_utility_loss(GOOD, GOOD, weights)


def test_non_numeric_input_is_a_value_error():
    with pytest.raises(ValueError, match="points: expected numbers"):
        hypervolume([["a", "b"]], ref=[0, 0])
    with pytest.raises(ValueError, match="points: expected a numeric array-like"):
        is_nondominated([[1.0, 2.0], [1.0]])
    with pytest.raises(ValueError, match="points: expected real values"):
        sparsity(np.array([[1 + 1j, 2.0]]))


def test_points_need_an_objective():
    with pytest.raises(ValueError, match="points: expected at least one objective"):
        is_nondominated(np.empty((3, 0)))


@pytest.mark.parametrize("name", sorted(REFERENCE_FUNCTIONS))
def test_reference_fronts_are_checked_like_fronts(name):
    function = REFERENCE_FUNCTIONS[name]
    with pytest.raises(ValueError, match="reference_front: expected at least one point"):
        function(GOOD, np.empty((0, 2)))
    with pytest.raises(ValueError, match=r"reference_front: expected 2 objectives"):
        function(GOOD, [[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match=r"reference_front: expected finite values"):
        function(GOOD, [[1.0, np.nan]])
    with pytest.raises(ValueError, match="reference_front: expected a 2-D array"):
        function(GOOD, [1.0, 2.0])


@pytest.mark.parametrize("name", ["igd_plus", "epsilon_additive", "epsilon_multiplicative"])
def test_reference_indicators_check_maximise(name):
    with pytest.raises(
        ValueError, match=r"maximise: expected a bool or \d+ bools \(one per objective\)"
    ):
        REFERENCE_FUNCTIONS[name](GOOD, GOOD, maximise=[True])
    with pytest.raises(ValueError, match="maximise: expected a bool or a sequence of bools"):
        REFERENCE_FUNCTIONS[name](GOOD, GOOD, maximise="max")


def test_pareto_rank_checks_maximise():
    with pytest.raises(
        ValueError, match=r"maximise: expected a bool or \d+ bools \(one per objective\)"
    ):
        pareto_rank(GOOD, maximise=[True, False, True])


def test_multiplicative_epsilon_needs_positive_values():
    with pytest.raises(
        ValueError, match=r"front: expected values > 0 .* got 0.0 at index \(1, 0\)"
    ):
        epsilon_multiplicative([[1.0, 2.0], [0.0, 1.0]], GOOD)
    with pytest.raises(ValueError, match=r"reference_front: expected values > 0 .* got -2.0 at"):
        epsilon_multiplicative(GOOD, [[1.0, -2.0]], maximise=False)
