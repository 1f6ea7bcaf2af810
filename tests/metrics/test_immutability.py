"""No function writes to its inputs: read-only arrays are accepted and left unchanged."""

import numpy as np
import pytest

import mo_metrics as mm


def frozen(array):
    array = np.array(array, dtype=float)
    array.flags.writeable = False
    return array


RNG = np.random.default_rng(0)
FRONTS = {m: RNG.random((40, m)) for m in (1, 2, 3, 4, 5)}

CALLS = {
    "hypervolume": lambda p: mm.hypervolume(p, ref=np.zeros(p.shape[1])),
    "hypervolume minimised": lambda p: mm.hypervolume(p, ref=np.ones(p.shape[1]), maximise=False),
    "hypervolume_contributions": lambda p: mm.hypervolume_contributions(
        p, ref=np.zeros(p.shape[1])
    ),
    "is_nondominated": lambda p: mm.is_nondominated(p, keep_duplicates=True),
    "pareto_front": lambda p: mm.pareto_front(p),
    "sparsity": lambda p: mm.sparsity(p),
    "cardinality": lambda p: mm.cardinality(p),
    "igd": lambda p: mm.igd(p, p[::-1]),
    "igd_plus": lambda p: mm.igd_plus(p, p[::-1] + 0.5),
    "epsilon_additive": lambda p: mm.epsilon_additive(p, p[::-1] + 0.5, maximise=False),
    "epsilon_multiplicative": lambda p: mm.epsilon_multiplicative(p + 1.0, p[::-1] + 0.5),
    "pareto_rank": lambda p: mm.pareto_rank(p, maximise=[False] * p.shape[1]),
}


@pytest.mark.parametrize("m", sorted(FRONTS))
@pytest.mark.parametrize("name", sorted(CALLS))
def test_read_only_arrays_are_left_alone(name, m):
    points = frozen(np.concatenate([FRONTS[m], FRONTS[m][:3]]))  # with duplicates
    before = points.copy()
    CALLS[name](points)  # a write would raise "assignment destination is read-only"
    np.testing.assert_array_equal(points, before)


def test_reference_points_weights_and_lists_are_left_alone():
    points = [[1.0, 2.0], [2.0, 1.0], [0.5, 0.5]]
    ref = frozen([0.0, 0.0])
    weights = frozen([[0.5, 0.5], [1.0, 0.0]])
    maximise = np.array([True, True])
    maximise.flags.writeable = False
    mm.hypervolume(points, ref=ref, maximise=maximise)
    mm.hypervolume_contributions(points, ref=ref)
    mm.expected_utility(points, weights)
    mm.maximum_utility_loss(points, frozen(points), weights)
    assert points == [[1.0, 2.0], [2.0, 1.0], [0.5, 0.5]]
    np.testing.assert_array_equal(ref, [0.0, 0.0])
    np.testing.assert_array_equal(weights, [[0.5, 0.5], [1.0, 0.0]])


def test_outputs_do_not_alias_inputs():
    points = np.array([[1.0, 2.0], [2.0, 1.0]])
    for out in (mm.pareto_front(points), mm.pareto_front(points, maximise=False)):
        assert not np.shares_memory(out, points)
