"""Cross-checks against moocore (a test-only dependency) on random fronts and point clouds."""

import numpy as np
import pytest

import mo_metrics

moocore = pytest.importorskip("moocore")

RTOL = 1e-9


def sphere_front(rng, n, m):
    """Non-dominated (maximised) points on the positive unit sphere: a concave front."""
    points = np.abs(rng.standard_normal((n, m)))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def simplex_front(rng, n, m):
    """Non-dominated points on the unit simplex: a linear front."""
    return rng.dirichlet(np.ones(m), size=n)


# Sizes keep the tests quick (well past the dense-grid cut-off for m >= 4).
SIZES = {2: 500, 3: 300, 4: 200, 5: 120, 6: 50, 7: 25}


@pytest.mark.parametrize("m", sorted(SIZES))
@pytest.mark.parametrize("shape", [sphere_front, simplex_front])
def test_hypervolume_on_random_fronts(m, shape):
    rng = np.random.default_rng(100 + m)
    for _ in range(3):
        points = shape(rng, SIZES[m], m)
        ref = -rng.random(m) * 0.2
        ours = mo_metrics.hypervolume(points, ref=ref)
        theirs = moocore.hypervolume(points, ref=ref, maximise=True)
        assert ours == pytest.approx(theirs, rel=RTOL)


@pytest.mark.parametrize("m", sorted(SIZES))
def test_hypervolume_on_clouds_with_ties(m):
    # Integer-valued clouds: many dominated points, ties in every objective, exact duplicates,
    # and points outside the reference box.
    rng = np.random.default_rng(200 + m)
    for _ in range(3):
        points = rng.integers(0, 6, size=(2 * SIZES[m], m)).astype(float)
        ref = np.full(m, 1.0)
        ours = mo_metrics.hypervolume(points, ref=ref)
        theirs = moocore.hypervolume(points, ref=ref, maximise=True)
        assert ours == pytest.approx(theirs, rel=RTOL)


@pytest.mark.parametrize("m", [2, 3, 4])
def test_hypervolume_mixed_directions(m):
    rng = np.random.default_rng(300 + m)
    maximise = [bool(b) for b in rng.integers(0, 2, size=m)]
    signs = np.where(maximise, 1.0, -1.0)
    points = sphere_front(rng, SIZES[m], m) * signs
    ref = -0.1 * signs
    ours = mo_metrics.hypervolume(points, ref=ref, maximise=maximise)
    theirs = moocore.hypervolume(points, ref=ref, maximise=maximise)
    assert ours == pytest.approx(theirs, rel=RTOL)


@pytest.mark.parametrize(("m", "n"), [(2, 300), (3, 300), (4, 120), (5, 60), (6, 30)])
def test_contributions_on_random_fronts(m, n):
    # On a front (no dominated points) our definition and moocore's coincide.
    rng = np.random.default_rng(400 + m)
    points = sphere_front(rng, n, m)
    ref = np.zeros(m)
    ours = mo_metrics.hypervolume_contributions(points, ref=ref)
    theirs = moocore.hv_contributions(points, ref=ref, maximise=True)
    total = moocore.hypervolume(points, ref=ref, maximise=True)
    np.testing.assert_allclose(ours, theirs, rtol=RTOL, atol=RTOL * total)


@pytest.mark.parametrize(("m", "n"), [(2, 5000), (3, 3000), (4, 700), (5, 400)])
@pytest.mark.parametrize("keep_duplicates", [False, True])
def test_is_nondominated_on_clouds(m, n, keep_duplicates):
    rng = np.random.default_rng(500 + m)
    uniform = rng.random((n, m))
    grid = rng.integers(0, 8, size=(n, m)).astype(float)  # ties and exact duplicates
    for points in (uniform, grid):
        ours = mo_metrics.is_nondominated(points, keep_duplicates=keep_duplicates)
        theirs = moocore.is_nondominated(points, maximise=True, keep_weakly=keep_duplicates)
        np.testing.assert_array_equal(ours, theirs)


@pytest.mark.parametrize("m", [2, 3, 5])
def test_is_nondominated_on_fronts(m):
    rng = np.random.default_rng(600 + m)
    points = np.concatenate([sphere_front(rng, 400, m), 0.5 * sphere_front(rng, 400, m)])
    ours = mo_metrics.is_nondominated(points)
    np.testing.assert_array_equal(ours, moocore.is_nondominated(points, maximise=True))
    assert ours[:400].all()


def test_igd_matches():
    rng = np.random.default_rng(7)
    front, reference = rng.random((40, 3)), rng.random((90, 3))
    assert mo_metrics.igd(front, reference) == pytest.approx(
        moocore.igd(front, ref=reference), rel=RTOL
    )
