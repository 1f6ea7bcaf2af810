"""Tests of the task selection (Algorithm 4): candidates, hybrid metric, greedy vs brute force."""

import itertools
import math

import numpy as np
import pytest

import mo_metrics
from pgmm.prediction import ImprovementModel, TaskBuffer, hyperbolic
from pgmm.selection import candidate_preferences, hybrid_metric, select_tasks


def objective(archive, predicted, picks, *, ref, eta, scale):
    points = np.concatenate([archive, predicted[list(picks)]])
    return hybrid_metric(points, ref_point=ref, eta=eta, scale=scale)


def brute_force_select(archive, predicted, n, *, ref, eta, scale):
    """Best value of O over all n-subsets of the candidates, and one subset attaining it."""
    best = max(
        itertools.combinations(range(len(predicted)), n),
        key=lambda picks: objective(archive, predicted, picks, ref=ref, eta=eta, scale=scale),
    )
    return objective(archive, predicted, best, ref=ref, eta=eta, scale=scale), best


def naive_greedy(archive, predicted, n, *, ref, eta, scale):
    """Algorithm 4 recomputed from scratch: O of P ∪ picks for every candidate in every round,
    each candidate picked at most once."""
    picks = []
    for _ in range(n):
        values = np.array(
            [
                -np.inf
                if c in picks
                else objective(archive, predicted, [*picks, c], ref=ref, eta=eta, scale=scale)
                for c in range(len(predicted))
            ]
        )
        # First of the maxima, up to rounding (the fast version evaluates a smaller set).
        picks.append(int(np.flatnonzero(values >= values.max() - 1e-9 * abs(values.max()))[0]))
    return picks


def instance(seed, m, *, archive_size=6, num_candidates=8, units=None):
    """A concave front in the first orthant with gaps, and predictions around it."""
    rng = np.random.default_rng(seed)
    units = np.ones(m) if units is None else np.asarray(units, dtype=float)

    def on_front(k, low, high):
        directions = np.abs(rng.normal(size=(k, m)))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return directions * rng.uniform(low, high, (k, 1)) * units

    return on_front(archive_size, 0.8, 1.0), on_front(num_candidates, 0.85, 1.15)


def uniform_candidates(num, m, seed=0):
    return np.random.default_rng(seed).dirichlet(np.ones(m), num)


# --- candidate_preferences ----------------------------------------------------------------------


@pytest.mark.parametrize(("m", "M"), [(2, 1), (2, 7), (3, 10), (3, 15), (4, 5)])
def test_candidates_are_2M_simplex_points(m, M):
    candidates = candidate_preferences(m, M, rng=np.random.default_rng(0))
    assert candidates.shape == (2 * M, m)
    assert (candidates >= 0).all()
    np.testing.assert_allclose(candidates.sum(axis=1), 1.0)
    np.testing.assert_allclose(candidates[:M], mo_metrics.uniform_weights(m, M))


def test_candidates_random_half_follows_the_rng():
    a = candidate_preferences(3, 6, rng=1)
    b = candidate_preferences(3, 6, rng=np.random.default_rng(1))
    c = candidate_preferences(3, 6, rng=2)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a[:6], c[:6])
    assert not np.allclose(a[6:], c[6:])


@pytest.mark.parametrize(("m", "M", "match"), [(1, 3, "m"), (2, 0, "M"), (2, 2.5, "M")])
def test_candidates_reject_bad_sizes(m, M, match):
    with pytest.raises(ValueError, match=match):
        candidate_preferences(m, M, rng=0)


# --- hybrid_metric ----------------------------------------------------------------------------


def test_hybrid_metric_hand_values():
    front = [[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]]
    assert hybrid_metric(front, ref_point=[0, 0], eta=0.0) == pytest.approx(6.0)
    assert hybrid_metric(front, ref_point=[0, 0], eta=1.0) == pytest.approx(6.0 - 2.0)
    # Raw H = 1·2 + 1·1 + 1·0 from (0, 1); S unchanged by the shift.
    assert hybrid_metric(front, ref_point=[0, 1], eta=0.5) == pytest.approx(3.0 - 1.0)
    # Dimensionless: (x − r)/scale = (1/3, 1), (2/3, 2/3), (1, 1/3).
    assert hybrid_metric(front, ref_point=[0, 0], eta=1.0, scale=[3, 3]) == pytest.approx(
        6 / 9 - 2 / 9
    )
    assert hybrid_metric(np.empty((0, 2)), ref_point=[0, 0], eta=1.0) == 0.0
    assert hybrid_metric([[1.0, 2.0]], ref_point=[0, 0], eta=1.0) == pytest.approx(2.0)


def test_hybrid_metric_filters_dominated_and_duplicate_points():
    front = [[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]]
    noisy = [*front, [2.0, 2.0], [1.0, 1.0], [0.5, 2.5], [3.0, 1.0]]
    for eta in (0.0, 0.7):
        assert hybrid_metric(noisy, ref_point=[0, 0], eta=eta) == pytest.approx(
            hybrid_metric(front, ref_point=[0, 0], eta=eta)
        )


def test_hybrid_metric_scale_is_a_change_of_units():
    rng = np.random.default_rng(4)
    points, ref, scale = rng.uniform(1, 5, (7, 3)), np.array([0.5, -1.0, 0.0]), [10.0, 0.1, 3.0]
    expected = hybrid_metric((points - ref) / scale, ref_point=[0, 0, 0], eta=0.3)
    assert hybrid_metric(points, ref_point=ref, eta=0.3, scale=scale) == pytest.approx(expected)


def test_hybrid_metric_leaves_out_points_outside_the_reference_box():
    inside = [[1.0, 3.0], [3.0, 1.0]]
    outside = [*inside, [-1.0, 6.0]]  # non-dominated, but outside the reference box
    assert hybrid_metric(outside, ref_point=[0, 0], eta=1.0) == pytest.approx(
        hybrid_metric(inside, ref_point=[0, 0], eta=1.0)
    )
    # H = 1·3 + 2·1 and S = 2² + 2² (x and y gaps): the outside point counts in neither
    assert hybrid_metric(outside, ref_point=[0, 0], eta=1.0) == pytest.approx(5.0 - 8.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"points": [[1.0, 2.0, 3.0]]}, "points"),
        ({"points": [[1.0, np.nan]]}, "points"),
        ({"ref_point": [0.0]}, "points"),
        ({"eta": -1.0}, "eta"),
        ({"scale": [1.0, 0.0]}, "scale"),
    ],
)
def test_hybrid_metric_rejects_bad_input(kwargs, match):
    args = {"points": [[1.0, 2.0]], "ref_point": [0.0, 0.0], "eta": 0.5} | kwargs
    points = args.pop("points")
    with pytest.raises(ValueError, match=match):
        hybrid_metric(points, **args)


# --- select_tasks -----------------------------------------------------------------------------


@pytest.mark.parametrize("m", [2, 3])
@pytest.mark.parametrize("eta", [0.0, 0.5, 1.0])
def test_single_pick_equals_brute_force(m, eta):
    for seed in range(4):
        archive, predicted = instance(seed, m)
        candidates = uniform_candidates(len(predicted), m)
        result = select_tasks(archive, candidates, predicted, 1, eta=eta)
        best, (pick,) = brute_force_select(
            archive, predicted, 1, ref=np.zeros(m), eta=eta, scale=result.scale
        )
        assert result.scores[0] == pytest.approx(best, rel=1e-9)
        assert result.indices[0] == pick
        np.testing.assert_array_equal(result.preferences[0], candidates[pick])
        np.testing.assert_array_equal(result.predicted[0], predicted[pick])


@pytest.mark.parametrize("m", [2, 3])
@pytest.mark.parametrize("eta", [0.0, 0.5, 1.0])
def test_greedy_equals_the_exact_greedy_recomputation(m, eta):
    for seed in range(3):
        archive, predicted = instance(10 + seed, m, units=[100.0, 1.0, 10.0][:m])
        candidates = uniform_candidates(len(predicted), m)
        result = select_tasks(archive, candidates, predicted, 4, eta=eta)
        picks = naive_greedy(archive, predicted, 4, ref=np.zeros(m), eta=eta, scale=result.scale)
        assert result.indices.tolist() == picks
        expected = [
            objective(
                archive, predicted, picks[: k + 1], ref=np.zeros(m), eta=eta, scale=result.scale
            )
            for k in range(4)
        ]
        np.testing.assert_allclose(result.scores, expected, rtol=1e-9)


@pytest.mark.parametrize("m", [2, 3])
def test_greedy_hypervolume_gain_is_within_the_submodular_bound(m):
    # With η = 0, O is the hypervolume, a monotone submodular set function: greedy attains at
    # least (1 − 1/e) of the best gain over the archive (Nemhauser et al., 1978).
    ref = np.zeros(m)
    for seed in range(5):
        archive, predicted = instance(20 + seed, m, archive_size=4, num_candidates=9)
        result = select_tasks(archive, uniform_candidates(9, m), predicted, 3, eta=0.0)
        base = hybrid_metric(archive, ref_point=ref, eta=0.0, scale=result.scale)
        best, _ = brute_force_select(archive, predicted, 3, ref=ref, eta=0.0, scale=result.scale)
        assert result.scores[-1] <= best + 1e-12
        assert result.scores[-1] - base >= (1 - 1 / math.e) * (best - base) - 1e-12
        assert np.all(np.diff(result.scores) >= 0)  # the hypervolume never decreases


@pytest.mark.parametrize("eta", [0.5, 1.0])
def test_greedy_never_beats_brute_force_with_sparsity(eta):
    # With η > 0, O is neither monotone nor submodular: no ratio holds, only the optimum bound.
    for seed in range(4):
        archive, predicted = instance(30 + seed, 2, archive_size=4, num_candidates=8)
        result = select_tasks(archive, uniform_candidates(8, 2), predicted, 3, eta=eta)
        best, _ = brute_force_select(
            archive, predicted, 3, ref=np.zeros(2), eta=eta, scale=result.scale
        )
        assert result.scores[-1] <= best + 1e-12


def test_greedy_is_not_optimal_in_general():
    # One big square first; two flat boxes together cover more than the square plus one.
    predicted = np.array([[2.0, 2.0], [3.0, 1.2], [1.2, 3.0]])
    candidates = np.array([[0.5, 0.5], [0.8, 0.2], [0.2, 0.8]])
    result = select_tasks(np.empty((0, 2)), candidates, predicted, 2, eta=0.0, scale=None)
    assert result.indices.tolist() == [0, 1]
    np.testing.assert_allclose(result.scores, [4.0, 4.0 + 1.0 * 1.2])
    best, picks = brute_force_select(
        np.empty((0, 2)), predicted, 2, ref=np.zeros(2), eta=0.0, scale=None
    )
    assert picks == (1, 2)
    assert best == pytest.approx(2 * 3.6 - 1.2**2)
    assert best > result.scores[-1]


def test_ties_go_to_the_first_candidate_and_no_candidate_is_picked_twice():
    archive = np.array([[10.0, 10.0]])
    dominated = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    candidates = np.array([[0.2, 0.8], [0.5, 0.5], [0.8, 0.2]])
    result = select_tasks(archive, candidates, dominated, 3, eta=0.5)
    assert result.indices.tolist() == [0, 1, 2]  # nothing improves: all tie
    np.testing.assert_allclose(result.scores, 1.0)  # 10·10 in units of the archive's best
    # Only candidate 1 improves; once picked, the first of the rest (all tie) comes next.
    one_good = np.array([[1.0, 1.0], [11.0, 11.0], [2.0, 2.0]])
    result = select_tasks(archive, candidates, one_good, 2, eta=0.0, scale=None)
    assert result.indices.tolist() == [1, 0]
    np.testing.assert_allclose(result.scores, [121.0, 121.0])


def test_auto_scale_makes_the_selection_unit_free():
    archive, predicted = instance(40, 2, archive_size=5, num_candidates=10)
    candidates = uniform_candidates(10, 2)
    units = np.array([1000.0, 0.01])
    plain = select_tasks(archive, candidates, predicted, 4, eta=1.0)
    rescaled = select_tasks(archive * units, candidates, predicted * units, 4, eta=1.0)
    assert plain.indices.tolist() == rescaled.indices.tolist()
    np.testing.assert_allclose(plain.scores, rescaled.scores)
    np.testing.assert_allclose(rescaled.scale, plain.scale * units)
    expected = np.concatenate([archive, predicted]).max(axis=0)
    np.testing.assert_allclose(plain.scale, expected)
    explicit = select_tasks(archive, candidates, predicted, 4, eta=1.0, scale=expected)
    assert explicit.indices.tolist() == plain.indices.tolist()
    raw = select_tasks(archive, candidates, predicted, 4, eta=1.0, scale=None)
    np.testing.assert_array_equal(raw.scale, [1.0, 1.0])


def test_selection_with_a_fitted_improvement_model():
    rng = np.random.default_rng(8)
    buffer = TaskBuffer(2)
    prefs = rng.dirichlet(np.ones(2), 40)
    gains = np.stack(
        [hyperbolic(prefs[:, 0], 6, 0.5, 30, 40), hyperbolic(prefs[:, 1], 6, 0.5, 30, 40)], axis=1
    )
    buffer.extend(prefs, [100.0, 100.0], 100.0 + gains + rng.normal(0, 1, gains.shape), iteration=0)
    model = ImprovementModel().fit(buffer)
    base = np.array([120.0, 120.0])
    archive = np.array([[190.0, 80.0], [80.0, 190.0]])
    candidates = candidate_preferences(2, 10, rng=0)
    predicted = model.predict(base, candidates)
    result = select_tasks(archive, candidates, predicted, 3, ref_point=[0, 0], eta=0.5)
    np.testing.assert_allclose(result.predicted, model.predict(base, result.preferences))
    assert len(set(result.indices.tolist())) == 3
    # The middle of the front is the gap: the first pick is a balanced preference.
    assert abs(result.preferences[0, 0] - 0.5) < 0.2


def test_select_tasks_edge_cases_and_errors():
    predicted = np.array([[1.0, 2.0], [2.0, 1.0]])
    candidates = np.array([[0.3, 0.7], [0.7, 0.3]])
    empty = select_tasks([], candidates, predicted, 0, eta=0.5)
    assert empty.preferences.shape == (0, 2)
    assert empty.scores.shape == (0,)
    result = select_tasks(np.empty((0, 2)), candidates, predicted, 2, eta=0.5)
    assert sorted(result.indices.tolist()) == [0, 1]
    with pytest.raises(ValueError, match="n: expected at most 2"):
        select_tasks([], candidates, predicted, 3, eta=0.5)
    with pytest.raises(ValueError, match=r"predicted: expected shape \(2, 2\), got \(1, 2\)"):
        select_tasks([], candidates, predicted[:1], 1, eta=0.5)
    with pytest.raises(ValueError, match="predicted: expected finite values"):
        select_tasks([], candidates, predicted * np.nan, 1, eta=0.5)
    with pytest.raises(ValueError, match="candidates"):
        select_tasks([], [[0.5, 0.6], [0.5, 0.5]], predicted, 1, eta=0.5)
    with pytest.raises(ValueError, match="archive"):
        select_tasks([[1.0, 2.0, 3.0]], candidates, predicted, 1, eta=0.5)
    with pytest.raises(ValueError, match="eta"):
        select_tasks([], candidates, predicted, 1, eta=-0.1)
    with pytest.raises(ValueError, match="ref_point"):
        select_tasks([], candidates, predicted, 1, ref_point=[0.0], eta=0.5)
