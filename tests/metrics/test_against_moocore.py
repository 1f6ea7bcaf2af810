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


@pytest.mark.parametrize(("m", "n"), [(2, 200), (3, 200), (4, 60)])
def test_contributions_on_raw_clouds(m, n):
    # With dominated points, copies and points on the reference box's faces, ours is moocore's
    # ignore_dominated=False (every point's own HV(P) - HV(P without p)).
    rng = np.random.default_rng(450 + m)
    front = sphere_front(rng, n // 2, m)
    faces = rng.random(front.shape) < 0.2
    clouds = [
        (rng.integers(0, 6, size=(n, m)).astype(float), np.ones(m)),
        (rng.permutation(np.concatenate([front, front[:10], 0.9 * front[: n // 3]])), np.zeros(m)),
        # on the reference point, and on the faces of its box (one coordinate equal to ref's)
        (np.concatenate([front, np.zeros((3, m)), np.where(faces, 0.0, front)]), np.zeros(m)),
    ]
    for points, ref in clouds:
        ours = mo_metrics.hypervolume_contributions(points, ref=ref)
        theirs = moocore.hv_contributions(points, ref=ref, maximise=True, ignore_dominated=False)
        total = moocore.hypervolume(points, ref=ref, maximise=True)
        np.testing.assert_allclose(ours, theirs, rtol=RTOL, atol=RTOL * total)


@pytest.mark.parametrize("n", [1000, 3000])
def test_3d_contributions_on_large_fronts(n):
    rng = np.random.default_rng(n)
    for points in (sphere_front(rng, n, 3), simplex_front(rng, n, 3)):
        ref = -0.1 * rng.random(3)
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


# --- pareto_rank, igd_plus, epsilon: moocore minimises by default and calls the reference set
# `ref`; ours maximise by default and call it `reference_front` (same argument order). -------


def moocore_ranks(points, maximise):
    # moocore 0.3.2 tests `if maximise:` for one objective, so a list [False] negates; pass the
    # minimisation problem instead.
    return moocore.pareto_rank(np.where(maximise, -points, points))


def rank_sets(rng, m):
    n = 400 if m <= 3 else 200
    front = sphere_front(rng, n // 4, m)
    return {
        "uniform": rng.random((n, m)),
        "grid with ties and copies": rng.integers(0, 5, size=(n, m)).astype(float),
        "nested fronts": rng.permutation(np.concatenate([front, 0.8 * front, 0.8 * front, front])),
        "all copies": np.ones((20, m)),
        "one tied objective": np.column_stack([np.zeros(n), rng.random((n, m - 1))])
        if m > 1
        else np.zeros((n, 1)),
    }


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5])
def test_pareto_rank_matches(m):
    rng = np.random.default_rng(700 + m)
    for name, points in rank_sets(rng, m).items():
        for maximise in (True, False, [bool(b) for b in rng.integers(0, 2, size=m)]):
            ours = mo_metrics.pareto_rank(points, maximise=maximise)
            expected = moocore_ranks(points, np.broadcast_to(maximise, (m,)))
            np.testing.assert_array_equal(ours, expected, err_msg=f"{name}, {maximise}")


def reference_pairs(rng, m):
    """(front, reference front) pairs, all values >= 0.05 (the multiplicative epsilon needs > 0)."""
    front = 0.05 + sphere_front(rng, 60, m)
    reference = 0.05 + sphere_front(rng, 90, m)
    grid = 1.0 + rng.integers(0, 4, size=(50, m)).astype(float)
    return {
        "random fronts": (front, reference),
        "random clouds": (0.05 + rng.random((70, m)), 0.05 + rng.random((40, m))),
        "ties and copies": (grid, 1.0 + rng.integers(0, 4, size=(30, m)).astype(float)),
        "front on the reference": (reference, reference),
        "reference inside the front": (np.concatenate([front, reference[:10]]), reference[:10]),
        "front inside the reference": (reference[:10], reference),
        "front above the reference": (1.5 * reference, reference),
        "one point each": (front[:1], reference[:1]),
    }


@pytest.mark.parametrize("m", [1, 2, 3, 5])
def test_igd_plus_and_epsilon_match(m):
    rng = np.random.default_rng(800 + m)
    pairs = [
        ("igd_plus", mo_metrics.igd_plus, moocore.igd_plus),
        ("epsilon_additive", mo_metrics.epsilon_additive, moocore.epsilon_additive),
        ("epsilon_multiplicative", mo_metrics.epsilon_multiplicative, moocore.epsilon_mult),
    ]
    for case, (front, reference) in reference_pairs(rng, m).items():
        for maximise in (True, False, [bool(b) for b in rng.integers(0, 2, size=m)]):
            for name, ours, theirs in pairs:
                got = ours(front, reference, maximise=maximise)
                expected = theirs(front, ref=reference, maximise=maximise)
                assert got == pytest.approx(expected, rel=1e-12, abs=1e-15), (name, case, maximise)


def test_subset_and_superset_values():
    # The conventions stated in the docstrings, checked on moocore's side too.
    rng = np.random.default_rng(9)
    reference = 0.05 + sphere_front(rng, 50, 3)
    for ours, theirs, neutral in [
        (mo_metrics.igd_plus, moocore.igd_plus, 0.0),
        (mo_metrics.epsilon_additive, moocore.epsilon_additive, 0.0),
        (mo_metrics.epsilon_multiplicative, moocore.epsilon_mult, 1.0),
    ]:
        assert ours(reference, reference) == neutral
        assert theirs(reference, ref=reference, maximise=True) == neutral
        assert ours(reference, reference[:5]) == neutral  # the reference is part of the front
