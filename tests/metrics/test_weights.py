"""uniform_weights and random_weights."""

from math import comb

import numpy as np
import pytest

from mo_metrics import random_weights, uniform_weights


def assert_on_simplex(w, m, n):
    assert w.shape == (n, m)
    assert (w >= 0).all()
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 5, 11, 101])
def test_two_objectives_give_the_paper_grid(n):
    w = uniform_weights(2, n)
    i = np.arange(n)
    np.testing.assert_allclose(w[:, 0], i / (n - 1), rtol=0, atol=1e-15)
    np.testing.assert_allclose(w[:, 1], 1 - i / (n - 1), rtol=0, atol=1e-15)
    assert_on_simplex(w, 2, n)


@pytest.mark.parametrize(("m", "divisions"), [(3, 1), (3, 2), (3, 4), (4, 3), (5, 2)])
def test_lattice_sizes_give_the_full_simplex_lattice(m, divisions):
    n = comb(divisions + m - 1, m - 1)
    w = uniform_weights(m, n)
    assert_on_simplex(w, m, n)
    scaled = w * divisions
    np.testing.assert_allclose(scaled, np.round(scaled), atol=1e-12)  # entries are k / H
    assert len(np.unique(np.round(scaled), axis=0)) == n  # all lattice points, once each
    assert [tuple(r) for r in w] == sorted(tuple(r) for r in w)  # lexicographic order


@pytest.mark.parametrize(("m", "n"), [(3, 7), (3, 20), (4, 9), (6, 50)])
def test_other_sizes_are_spread_and_include_the_corners(m, n):
    w = uniform_weights(m, n)
    assert_on_simplex(w, m, n)
    assert len(np.unique(w, axis=0)) == n
    for corner in np.eye(m):
        assert (np.abs(w - corner).max(axis=1) < 1e-12).any()
    # Evenly spread: no two weights much closer than random ones would typically be.
    gaps = np.sqrt(((w[:, None] - w[None]) ** 2).sum(axis=2)) + np.eye(n) * 9
    random = random_weights(m, n, rng=0)
    random_gaps = np.sqrt(((random[:, None] - random[None]) ** 2).sum(axis=2)) + np.eye(n) * 9
    assert gaps.min() > random_gaps.min()


def test_uniform_weights_are_reproducible_and_fresh():
    a = uniform_weights(3, 12)
    b = uniform_weights(3, 12)
    np.testing.assert_array_equal(a, b)
    a[0, 0] = 5.0
    assert uniform_weights(3, 12)[0, 0] != 5.0


def test_degenerate_sizes():
    np.testing.assert_array_equal(uniform_weights(1, 3), [[1.0], [1.0], [1.0]])
    np.testing.assert_allclose(uniform_weights(4, 1), [[0.25, 0.25, 0.25, 0.25]])
    np.testing.assert_array_equal(uniform_weights(2, 2), [[0.0, 1.0], [1.0, 0.0]])


def test_random_weights_are_reproducible_from_a_seed():
    np.testing.assert_array_equal(random_weights(3, 5, rng=42), random_weights(3, 5, rng=42))
    assert not np.array_equal(random_weights(3, 5, rng=1), random_weights(3, 5, rng=2))


def test_random_weights_advance_a_generator():
    gen = np.random.default_rng(0)
    first, second = random_weights(2, 4, rng=gen), random_weights(2, 4, rng=gen)
    assert not np.array_equal(first, second)
    np.testing.assert_array_equal(first, random_weights(2, 4, rng=np.random.default_rng(0)))


@pytest.mark.parametrize("m", [1, 2, 3, 5])
def test_random_weights_are_uniform_on_the_simplex(m):
    w = random_weights(m, 20000, rng=3)
    assert_on_simplex(w, m, 20000)
    # Flat Dirichlet: every coordinate has mean 1/m and, for m >= 2, Beta(1, m-1) marginals
    # with P(w_i < 1/m) = 1 - (1 - 1/m)^(m-1).
    np.testing.assert_allclose(w.mean(axis=0), 1 / m, atol=0.01)
    if m >= 2:
        expected = 1 - (1 - 1 / m) ** (m - 1)
        np.testing.assert_allclose((w < 1 / m).mean(axis=0), expected, atol=0.015)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "3"])
def test_sizes_must_be_positive_integers(bad):
    with pytest.raises(ValueError, match="m: expected a positive integer"):
        uniform_weights(bad, 3)
    with pytest.raises(ValueError, match="n: expected a positive integer"):
        random_weights(2, bad, rng=0)


def test_rng_must_be_a_seed_or_generator():
    with pytest.raises(TypeError, match=r"rng: expected an int seed or a numpy\.random\.Generator"):
        random_weights(2, 3, rng=0.5)
    with pytest.raises(TypeError, match="rng"):
        random_weights(2, 3, rng=None)
    with pytest.raises(ValueError, match="non-negative seed"):
        random_weights(2, 3, rng=-1)
