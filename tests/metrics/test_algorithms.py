"""The internal algorithms behind one public function agree with each other on the same input.

The public functions pick an algorithm by size and number of objectives, so these tests call
each one directly to cover paths that the public tests only reach on very large inputs.
"""

import importlib

import numpy as np
import pytest

hv = importlib.import_module("mo_metrics.hypervolume")
dom = importlib.import_module("mo_metrics.dominance")


def minimised_sets(m, n, seed):
    rng = np.random.default_rng(seed)
    sphere = np.abs(rng.standard_normal((n, m)))
    sphere = -sphere / np.linalg.norm(sphere, axis=1, keepdims=True)
    grid = rng.integers(-4, 0, size=(n, m)).astype(float)  # ties, copies, dominated rows
    return [(sphere, np.zeros(m)), (grid, np.full(m, 0.5))]


@pytest.mark.parametrize(("m", "n"), [(3, 12), (4, 15), (4, 40), (5, 9), (5, 25), (6, 12)])
def test_hypervolume_algorithms_agree(m, n):
    for points, ref in minimised_sets(m, n, seed=m * 100 + n):
        results = {
            "slices": hv._hv_slices(points, ref),
            "grid sweep": hv._hv_grid_sweep(points, ref),
        }
        if n ** (m - 1) <= 60_000:
            results["dense"] = hv._hv_dense(points, ref)
        if m == 3:
            results["3-D sweep"] = hv._hv3d(points, ref)
        expected = results["slices"]
        for name, value in results.items():
            assert value == pytest.approx(expected, rel=1e-12), name


@pytest.mark.parametrize("m", [2, 3])
def test_low_dimensional_paths_agree_with_slicing(m):
    for points, ref in minimised_sets(m, 30, seed=m):
        fast = hv._hv2d(points, ref) if m == 2 else hv._hv3d(points, ref)
        assert fast == pytest.approx(hv._hv_slices(points, ref), rel=1e-12)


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
