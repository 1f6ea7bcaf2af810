"""Hypervolume and exclusive contributions: hand-computed values and invariants."""

import itertools
import math

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mo_metrics import hypervolume, hypervolume_contributions, pareto_front


def grid_hypervolume(points, ref):
    """Independent oracle for integer points (maximised): count the unit cells they dominate."""
    points = np.asarray(points, dtype=int)
    ref = np.asarray(ref, dtype=int)
    if len(points) == 0:
        return 0
    top = points.max(axis=0)
    count = 0
    for cell in itertools.product(*(range(r, t) for r, t in zip(ref, top, strict=True))):
        upper = np.asarray(cell) + 1
        count += bool((points >= upper).all(axis=1).any())
    return count


@st.composite
def point_sets(draw, min_m=1, max_m=5, min_n=0, max_n=12, integer=None):
    """Point sets in [0, 4]^m (maximised, ref = -1 below them all): integer grids for ties and
    duplicates, or continuous values."""
    m = draw(st.integers(min_m, max_m))
    n = draw(st.integers(min_n, max_n))
    if integer is None:
        integer = draw(st.booleans())
    if integer:
        elements = st.integers(0, 4).map(float)
    else:
        elements = st.floats(0.0, 4.0, allow_nan=False, allow_infinity=False)
    return draw(hnp.arrays(np.float64, (n, m), elements=elements))


def ref_for(points):
    return np.full(points.shape[1], -1.0)


def close(a, b, scale=1.0):
    return math.isclose(a, b, rel_tol=1e-10, abs_tol=1e-10 * max(1.0, scale))


# --- hand-computed values --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("points", "ref", "maximise", "expected"),
    [
        # 1-D: the best point's distance to the reference point
        ([[3.0], [1.0], [2.0]], [0.0], True, 3.0),
        ([[3.0], [1.0], [2.0]], [5.0], False, 4.0),
        # 2-D: a staircase, a non-zero reference point, mixed directions
        ([[1, 3], [2, 2], [3, 1]], [0, 0], True, 6.0),
        ([[4, 1], [1, 4], [2, 2]], [0, 0], True, 8.0),
        ([[3, 2], [2, 3]], [1, 1], True, 3.0),
        ([[2, 1]], [0, 3], [True, False], 4.0),
        ([[1, 3], [2, 2]], [4, 4], False, 5.0),
        # 3-D: inclusion-exclusion, and a cube with three one-cell spikes
        ([[2, 1, 1], [1, 2, 1], [1, 1, 2]], [0, 0, 0], True, 4.0),
        ([[3, 1, 1], [1, 3, 1], [1, 1, 3], [2, 2, 2]], [0, 0, 0], True, 11.0),
        # 4-D and 5-D: a hypercube with one spike per objective
        (
            [[3, 1, 1, 1], [1, 3, 1, 1], [1, 1, 3, 1], [1, 1, 1, 3], [2, 2, 2, 2]],
            [0] * 4,
            True,
            20.0,
        ),
        (
            [[2] * 5] + [[3 if i == j else 1 for i in range(5)] for j in range(5)],
            [0] * 5,
            True,
            37.0,
        ),
    ],
)
def test_hand_computed(points, ref, maximise, expected):
    assert hypervolume(points, ref=ref, maximise=maximise) == pytest.approx(expected, rel=1e-12)


def test_points_not_strictly_dominating_ref_contribute_nothing():
    ref = [1.0, 1.0]
    assert hypervolume([[3.0, 1.0]], ref=ref) == 0.0  # equal in one objective
    assert hypervolume([[0.0, 5.0]], ref=ref) == 0.0  # worse in one objective
    assert hypervolume([[0.0, 5.0], [3.0, 2.0]], ref=ref) == pytest.approx(2.0)


def test_empty_set_has_zero_hypervolume():
    assert hypervolume([], ref=[0.0, 0.0]) == 0.0
    assert hypervolume(np.empty((0, 3)), ref=[0.0, 0.0, 0.0]) == 0.0
    assert hypervolume_contributions([], ref=[0.0]).shape == (0,)


def test_return_type_is_python_float():
    assert type(hypervolume([[1, 1]], ref=[0, 0])) is float


@pytest.mark.parametrize("m", [2, 3, 4, 5])
def test_duplicates_and_dominated_points_add_nothing(m):
    base = np.eye(m) + 1.0
    expected = hypervolume(base, ref=np.zeros(m))
    noisy = np.concatenate([base, base[:2], np.ones((3, m)), base[:1] - 0.5])
    assert hypervolume(noisy, ref=np.zeros(m)) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("m", [4, 5])
def test_large_sets_match_grid_oracle(m):
    rng = np.random.default_rng(m)
    points = rng.integers(0, 4, size=(60, m))
    assert hypervolume(points, ref=[-1] * m) == pytest.approx(grid_hypervolume(points, [-1] * m))


def test_contributions_hand_computed():
    # Each staircase corner owns a rectangle; (2, 2) only the unit square between the others.
    got = hypervolume_contributions([[4, 1], [1, 4], [2, 2]], ref=[0, 0])
    np.testing.assert_allclose(got, [2.0, 2.0, 1.0])
    # 1-D: only the best point owns anything: the gap down to the runner-up.
    np.testing.assert_allclose(hypervolume_contributions([[3], [1], [2]], ref=[0]), [1, 0, 0])
    # A point dominated only by p shrinks p's contribution: 4 - 1.
    np.testing.assert_allclose(hypervolume_contributions([[2, 2], [1, 1]], ref=[0, 0]), [3, 0])
    # Copies own nothing; a point outside the reference box owns nothing.
    got = hypervolume_contributions([[2, 2], [2, 2], [1, 3], [5, -1]], ref=[0, 0])
    np.testing.assert_allclose(got, [0.0, 0.0, 1.0, 0.0])
    # 3-D: each spike owns its tip cell; the cube loses the 4 cells the spikes also cover.
    got = hypervolume_contributions([[3, 1, 1], [1, 3, 1], [1, 1, 3], [2, 2, 2]], ref=[0, 0, 0])
    np.testing.assert_allclose(got, [1.0, 1.0, 1.0, 4.0])


# --- properties --------------------------------------------------------------------------------


@given(point_sets(min_m=1, max_m=4, max_n=8, integer=True))
def test_matches_grid_oracle(points):
    ref = ref_for(points)
    assert hypervolume(points, ref=ref) == pytest.approx(grid_hypervolume(points, ref), abs=1e-9)


@given(point_sets(min_n=1), st.data())
def test_adding_a_dominated_point_changes_nothing(points, data):
    ref = ref_for(points)
    i = data.draw(st.integers(0, len(points) - 1))
    shift = data.draw(hnp.arrays(np.float64, points.shape[1], elements=st.floats(0.0, 2.0)))
    worse = points[i] - shift
    before = hypervolume(points, ref=ref)
    after = hypervolume(np.vstack([points, worse]), ref=ref)
    assert close(after, before, before)


@given(point_sets(), st.randoms(use_true_random=False))
def test_permutation_invariance(points, random):
    ref = ref_for(points)
    order = list(range(len(points)))
    random.shuffle(order)
    assert close(hypervolume(points[order], ref=ref), hypervolume(points, ref=ref))


@given(point_sets(), st.data())
def test_monotone_when_adding_points(points, data):
    ref = ref_for(points)
    k = data.draw(st.integers(1, 3))
    extra = data.draw(hnp.arrays(np.float64, (k, points.shape[1]), elements=st.floats(-2.0, 5.0)))
    before = hypervolume(points, ref=ref)
    assert hypervolume(np.vstack([points, extra]), ref=ref) >= before - 1e-10 * max(1.0, before)


@given(point_sets(), st.floats(0.25, 4.0), st.data())
def test_scaling_one_objective_scales_hypervolume(points, factor, data):
    ref = ref_for(points)
    j = data.draw(st.integers(0, points.shape[1] - 1))
    scaled, scaled_ref = points.copy(), ref.copy()
    scaled[:, j] *= factor
    scaled_ref[j] *= factor
    expected = factor * hypervolume(points, ref=ref)
    assert close(hypervolume(scaled, ref=scaled_ref), expected, expected)


@given(point_sets())
def test_minimisation_mirrors_maximisation(points):
    ref = ref_for(points)
    assert close(
        hypervolume(-points, ref=-ref, maximise=False), hypervolume(points, ref=ref, maximise=True)
    )


@given(point_sets())
def test_front_has_the_same_hypervolume(points):
    ref = ref_for(points)
    assert close(hypervolume(pareto_front(points), ref=ref), hypervolume(points, ref=ref))


@given(point_sets(max_m=4, max_n=10))
def test_contributions_match_leave_one_out(points):
    ref = ref_for(points)
    total = hypervolume(points, ref=ref)
    got = hypervolume_contributions(points, ref=ref)
    assert got.shape == (len(points),)
    assert (got >= 0).all()
    assert got.sum() <= total + 1e-9 * max(1.0, total)
    for i in range(len(points)):
        without = hypervolume(np.delete(points, i, axis=0), ref=ref)
        assert math.isclose(got[i], total - without, rel_tol=1e-9, abs_tol=1e-9 * max(1.0, total))
