"""Tests of the hyperbolic improvement model, its robust fit and the task buffer R."""

import json
import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from pgmm.prediction import (
    HyperbolicFit,
    ImprovementModel,
    TaskBuffer,
    fit_hyperbolic,
    hyperbolic,
)


def paper_form(w, a, b, c, d):
    """The paper's formula, literally (overflows for large a·(w − b))."""
    e = np.exp(a * (np.asarray(w, dtype=float) - b))
    return d * (e - 1.0) / (e + 1.0) + c


# --- hyperbolic -------------------------------------------------------------------------------


def test_hyperbolic_hand_values():
    # d·(e^{-1} − 1)/(e^{-1} + 1) + c with a = 2, b = 0.5, w = 0: −3·0.462117... + 1.
    values = hyperbolic([0.0, 0.5, 1.0], 2.0, 0.5, 1.0, 3.0)
    np.testing.assert_allclose(values, [-0.386351, 1.0, 2.386351], atol=1e-6)
    assert hyperbolic(0.3, 5.0, 0.3, -7.0, 100.0) == pytest.approx(-7.0)  # value c at w = b


def test_hyperbolic_equals_the_paper_formula():
    w = np.linspace(0.0, 1.0, 11)
    for a, b, c, d in [(0.1, 0.0, 0.0, 1.0), (4.0, 0.3, -2.0, 50.0), (20.0, 0.9, 7.0, 0.5)]:
        np.testing.assert_allclose(hyperbolic(w, a, b, c, d), paper_form(w, a, b, c, d))


def test_hyperbolic_is_stable_and_vectorised():
    with np.errstate(over="raise", invalid="raise"):
        values = hyperbolic(np.array([[0.0, 1.0], [0.5, 2.0]]), 1e4, 0.5, 1.0, 2.0)
    np.testing.assert_array_equal(values, [[-1.0, 3.0], [1.0, 3.0]])
    assert values.shape == (2, 2)
    # Antisymmetric about (b, c) and bounded by c ± d.
    w = np.linspace(-1, 2, 31)
    np.testing.assert_allclose(
        hyperbolic(0.4 + w, 3, 0.4, 5, 2) - 5, 5 - hyperbolic(0.4 - w, 3, 0.4, 5, 2)
    )
    assert (np.abs(hyperbolic(w, 30, 0.4, 5, 2) - 5) <= 2).all()


# --- fit_hyperbolic ---------------------------------------------------------------------------

# Identifiable ranges: the inflection point well inside [0, 1] and a steep enough curve that its
# shape (not just a straight line) is visible over the observed preferences.
RECOVERY_CASES = [
    (4.0, 0.5, 100.0, 300.0),
    (8.0, 0.35, -50.0, 40.0),
    (12.0, 0.6, 1000.0, 2000.0),
    (6.0, 0.45, 0.0, 5.0),
]


@pytest.mark.parametrize(("a", "b", "c", "d"), RECOVERY_CASES)
def test_fit_recovers_known_parameters_from_noisy_data(a, b, c, d):
    rng = np.random.default_rng(7)
    w = rng.uniform(0.0, 1.0, 150)
    y = hyperbolic(w, a, b, c, d) + rng.normal(0.0, 0.02 * d, w.size)
    fit = fit_hyperbolic(w, y)
    assert fit.kind == "hyperbolic"
    assert fit.success
    assert fit.n_points == 150
    assert fit.a == pytest.approx(a, rel=0.15)
    assert fit.b == pytest.approx(b, abs=0.02)
    assert fit.c == pytest.approx(c, abs=0.03 * d)
    assert fit.d == pytest.approx(d, rel=0.05)


def test_fit_is_exact_on_noiseless_data():
    w = np.linspace(0.0, 1.0, 9)
    fit = fit_hyperbolic(w, hyperbolic(w, 5.0, 0.4, 3.0, 10.0))
    np.testing.assert_allclose([fit.a, fit.b, fit.c, fit.d], [5.0, 0.4, 3.0, 10.0], rtol=1e-6)
    assert fit.cost == pytest.approx(0.0, abs=1e-12)
    assert isinstance(fit, HyperbolicFit)
    np.testing.assert_allclose(fit(w), hyperbolic(w, 5.0, 0.4, 3.0, 10.0), atol=1e-6)


def test_fit_is_equivariant_to_the_units_of_the_improvement():
    rng = np.random.default_rng(3)
    w = rng.uniform(0, 1, 60)
    y = hyperbolic(w, 6.0, 0.5, 1.0, 2.0) + rng.normal(0, 0.05, 60)
    small, large = fit_hyperbolic(w, y), fit_hyperbolic(w, 1000.0 * y + 5000.0)
    assert large.a == pytest.approx(small.a, rel=1e-4)
    assert large.b == pytest.approx(small.b, abs=1e-5)
    assert large.c == pytest.approx(1000.0 * small.c + 5000.0, rel=1e-4)
    assert large.d == pytest.approx(1000.0 * small.d, rel=1e-4)
    assert large.cost == pytest.approx(1e6 * small.cost, rel=1e-3)


def test_robust_loss_resists_outliers():
    rng = np.random.default_rng(11)
    truth = (6.0, 0.5, 100.0, 200.0)
    w = rng.uniform(0, 1, 100)
    y = hyperbolic(w, *truth) + rng.normal(0, 5.0, w.size)
    bad = rng.choice(w.size, 10, replace=False)
    y[bad] -= rng.uniform(500.0, 2000.0, bad.size)  # failed adaptations
    grid = np.linspace(0, 1, 51)
    robust = np.abs(fit_hyperbolic(w, y)(grid) - hyperbolic(grid, *truth)).max()
    # ordinary least squares, even started at the truth, follows the outliers
    ols = least_squares(lambda p: hyperbolic(w, *p) - y, truth).x
    plain = np.abs(hyperbolic(grid, *ols) - hyperbolic(grid, *truth)).max()
    assert robust < 0.15 * truth[3]  # within 15 % of the amplitude everywhere
    assert plain > 4 * robust


def test_fit_is_monotone_non_decreasing():
    rng = np.random.default_rng(0)
    w = rng.uniform(0, 1, 50)
    decreasing = 10.0 - 8.0 * w + rng.normal(0, 0.1, 50)
    fit = fit_hyperbolic(w, decreasing)
    assert fit.d >= 0.0  # the model never predicts less improvement for more weight
    assert np.all(np.diff(fit(np.linspace(0, 1, 20))) >= 0)


def test_sample_weight_zero_ignores_points():
    w = np.linspace(0, 1, 12)
    y = hyperbolic(w, 5.0, 0.5, 0.0, 1.0)
    corrupted = y.copy()
    corrupted[::2] += 50.0
    weight = np.tile([0.0, 1.0], 6)
    fit = fit_hyperbolic(w, corrupted, sample_weight=weight)
    reference = fit_hyperbolic(w[1::2], y[1::2])
    assert fit.kind == "hyperbolic"
    np.testing.assert_allclose(fit(w), reference(w), atol=1e-3)


def test_one_distinct_preference_falls_back_to_a_constant():
    fit = fit_hyperbolic([0.3] * 5, [1.0, 2.0, 3.0, 4.0, 100.0])
    assert fit.kind == "constant"
    assert fit.d == 0.0
    assert fit.success
    np.testing.assert_allclose(fit([0.0, 0.3, 1.0]), fit.c)
    assert 2.0 < fit.c < 4.0  # a robust mean: the outlier 100 barely moves it
    single = fit_hyperbolic([0.5], [7.0])
    assert single.kind == "constant"
    assert single.c == pytest.approx(7.0)
    assert single.n_points == 1


@pytest.mark.parametrize("ws", [[0.2, 0.8], [0.1, 0.5, 0.9]])
def test_two_or_three_preferences_fit_a_fixed_shape(ws):
    w = np.repeat(ws, 3)
    y = 10.0 + 20.0 * w
    fit = fit_hyperbolic(w, y)
    assert fit.kind == "fixed_shape"
    assert fit.b == pytest.approx(0.5 * (min(ws) + max(ws)))
    grid = np.linspace(0, 1, 21)
    assert np.all(np.diff(fit(grid)) > 0)  # increasing, as the data
    # Passes through or close to the data, bounded outside it.
    np.testing.assert_allclose(fit(np.array(ws)), 10.0 + 20.0 * np.array(ws), atol=1.5)
    assert np.ptp(fit(np.array([-5.0, 5.0]))) < 2 * np.ptp(y)


def test_constant_improvement_is_fitted_flat():
    fit = fit_hyperbolic(np.linspace(0, 1, 10), np.full(10, 3.5))
    np.testing.assert_allclose(fit(np.linspace(0, 1, 5)), 3.5, atol=1e-9)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (([0.1, 0.2], [1.0]), {}, "delta"),
        (([], []), {}, "w"),
        (([0.1, np.nan], [1.0, 2.0]), {}, "w"),
        (([[0.1]], [1.0]), {}, "w"),
        (([0.1, 0.2], [1.0, 2.0]), {"sample_weight": [1.0, -1.0]}, "sample_weight"),
    ],
)
def test_fit_rejects_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        fit_hyperbolic(*args, **kwargs)


# --- TaskBuffer -------------------------------------------------------------------------------


def filled_buffer():
    buffer = TaskBuffer(2)
    buffer.append([0.25, 0.75], [1.0, 2.0], [2.0, 5.0], iteration=0)
    buffer.extend([[0.5, 0.5], [1.0, 0.0]], [1.0, 2.0], [[1.5, 2.5], [4.0, 1.0]], iteration=1)
    buffer.extend([[0.1, 0.9]], [[0.0, 0.0]], [[1 / 3, 2 / 3]], iteration=[2])
    return buffer


def test_buffer_stores_tuples_in_order():
    buffer = filled_buffer()
    assert len(buffer) == 4
    np.testing.assert_array_equal(buffer.iterations, [0, 1, 1, 2])
    np.testing.assert_array_equal(buffer.preferences[1], [0.5, 0.5])
    np.testing.assert_array_equal(buffer.base_objectives[2], [1.0, 2.0])
    np.testing.assert_allclose(buffer.improvements, [[1, 3], [0.5, 0.5], [3, -1], [1 / 3, 2 / 3]])
    with pytest.raises(ValueError, match="read-only"):
        buffer.preferences[0, 0] = 3.0


def test_buffer_grows_past_its_capacity_without_losing_data():
    buffer = TaskBuffer(3)
    rng = np.random.default_rng(0)
    prefs = rng.dirichlet(np.ones(3), 300)
    for k in range(300):
        buffer.append(prefs[k], [0, 0, 0], prefs[k] * k, iteration=k // 10)
    np.testing.assert_array_equal(buffer.preferences, prefs)
    np.testing.assert_array_equal(buffer.adapted_objectives[-1], prefs[-1] * 299)
    assert buffer.iterations[-1] == 29


def test_buffer_json_round_trip_is_exact():
    buffer = filled_buffer()
    restored = TaskBuffer.from_json_dict(json.loads(json.dumps(buffer.to_json_dict())))
    for name in ("preferences", "base_objectives", "adapted_objectives", "iterations"):
        np.testing.assert_array_equal(getattr(restored, name), getattr(buffer, name))
    assert TaskBuffer.from_json_dict(TaskBuffer(3).to_json_dict()).reward_dim == 3
    with pytest.raises(ValueError, match="data"):
        TaskBuffer.from_json_dict({"format": "something else"})


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (([0.5, 0.5, 0.0], [1, 2], [1, 2], 0), "preferences"),
        (([0.7, 0.7], [1, 2], [1, 2], 0), "preferences"),
        (([1.5, -0.5], [1, 2], [1, 2], 0), "preferences"),
        (([0.5, 0.5], [1, 2, 3], [1, 2], 0), "base_objectives"),
        (([0.5, 0.5], [1, 2], [1, np.inf], 0), "adapted_objectives"),
        (([0.5, 0.5], [1, 2], [1, 2], -1), "iteration"),
        (([0.5, 0.5], [1, 2], [1, 2], 1.5), "iteration"),
    ],
)
def test_buffer_rejects_bad_tuples(args, match):
    buffer = TaskBuffer(2)
    with pytest.raises(ValueError, match=match):
        buffer.append(*args)
    assert len(buffer) == 0
    with pytest.raises(ValueError, match="reward_dim"):
        TaskBuffer(1)


# --- ImprovementModel -------------------------------------------------------------------------

TRUE_PARAMS = [(6.0, 0.5, 40.0, 50.0), (8.0, 0.4, 10.0, 20.0), (4.0, 0.5, 0.0, 30.0)]


def synthetic_buffer(m, iterations, per_iteration, *, rng, noise=0.5, offset=0.0):
    buffer = TaskBuffer(m)
    for it in range(iterations):
        prefs = rng.dirichlet(np.ones(m), per_iteration)
        base = rng.uniform(100, 200, m)
        gains = np.stack([hyperbolic(prefs[:, i], *TRUE_PARAMS[i]) for i in range(m)], axis=1)
        adapted = base + gains + offset * it + rng.normal(0, noise, (per_iteration, m))
        buffer.extend(prefs, base, adapted, iteration=it)
    return buffer


@pytest.mark.parametrize("m", [2, 3])
def test_model_predicts_base_plus_improvement(m):
    rng = np.random.default_rng(5)
    buffer = synthetic_buffer(m, iterations=2, per_iteration=80, rng=rng)
    model = ImprovementModel(m, window=None).fit(buffer)
    prefs = rng.dirichlet(np.ones(m), 25)
    base = np.array([1000.0, -50.0, 3.0][:m])
    predicted = model.predict(base, prefs)
    truth = base + np.stack([hyperbolic(prefs[:, i], *TRUE_PARAMS[i]) for i in range(m)], 1)
    assert predicted.shape == (25, m)
    np.testing.assert_allclose(predicted, truth, atol=2.0)
    np.testing.assert_allclose(model.predict_improvement(prefs), predicted - base)
    assert [fit.kind for fit in model.fits] == ["hyperbolic"] * m


def window_iterations(model, buffer):
    """The iterations whose tuples the model's fit uses."""
    return np.unique(buffer.iterations[model.window_mask(buffer)]).tolist()


def test_model_window_uses_recent_iterations():
    rng = np.random.default_rng(1)
    # The improvement grows by 100 per iteration: only the recent data describe the policy now.
    buffer = synthetic_buffer(2, iterations=6, per_iteration=20, rng=rng, offset=100.0)
    recent = ImprovementModel(2, window=1).fit(buffer)
    everything = ImprovementModel(2, window=None).fit(buffer)
    assert window_iterations(recent, buffer) == [5]
    assert window_iterations(everything, buffer) == list(range(6))
    assert window_iterations(ImprovementModel(2), buffer) == [3, 4, 5]  # default window 3
    prefs = np.array([[0.5, 0.5]])
    latest = 500.0 + np.array([hyperbolic(0.5, *TRUE_PARAMS[0]), hyperbolic(0.5, *TRUE_PARAMS[1])])
    assert np.abs(recent.predict_improvement(prefs) - latest).max() < 5.0
    assert np.abs(everything.predict_improvement(prefs) - latest).max() > 100.0


def test_model_window_reaches_back_for_enough_preferences():
    buffer = TaskBuffer(2)
    for it, w in enumerate([0.1, 0.3, 0.5, 0.7, 0.9]):
        buffer.append([w, 1 - w], [0, 0], [10 * w, 10 * (1 - w)], iteration=it)
    # one preference per iteration: the window of 2 reaches back to four distinct preferences
    assert window_iterations(ImprovementModel(2, window=2), buffer) == [1, 2, 3, 4]
    # four distinct ones in the last iteration: no need to reach back
    buffer.extend([[0.2, 0.8], [0.4, 0.6], [0.6, 0.4]], [0, 0], [[1, 1]] * 3, iteration=4)
    assert window_iterations(ImprovementModel(2, window=1), buffer) == [4]


def test_model_degenerate_buffer_still_predicts():
    buffer = TaskBuffer(2)
    buffer.append([0.5, 0.5], [1.0, 1.0], [3.0, 2.0], iteration=0)
    model = ImprovementModel(2).fit(buffer)
    assert [fit.kind for fit in model.fits] == ["constant", "constant"]
    np.testing.assert_allclose(model.predict([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]]), [[2, 1]] * 2)


def test_model_rejects_misuse():
    model = ImprovementModel(2)
    with pytest.raises(RuntimeError, match="fit"):
        model.predict([0, 0], [[0.5, 0.5]])
    with pytest.raises(ValueError, match="empty"):
        model.fit(TaskBuffer(2))
    with pytest.raises(ValueError, match="reward_dim"):
        model.fit(TaskBuffer(3))
    with pytest.raises(ValueError, match="window"):
        ImprovementModel(2, window=0)
    buffer = TaskBuffer(2)
    buffer.append([0.5, 0.5], [1.0, 1.0], [3.0, 2.0], iteration=0)
    model.fit(buffer)
    with pytest.raises(ValueError, match="base_objectives"):
        model.predict([0, 0, 0], [[0.5, 0.5]])
    with pytest.raises(ValueError, match="preferences"):
        model.predict([0, 0], [[0.5, 0.6]])
    assert math.isfinite(model.fits[0].cost)
