"""The package README's tour runs as written and shows the right values."""

from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[2] / "packages" / "mo-metrics" / "README.md"


def test_tour_runs_and_matches_its_comments():
    text = README.read_text()
    tour = text.split("```python\n", 1)[1].split("```", 1)[0]
    assert len([line for line in tour.splitlines() if line.strip()]) == 10
    namespace: dict = {}
    exec(compile(tour, str(README), "exec"), namespace)
    mm = namespace["mm"]
    returns, front = namespace["returns"], namespace["front"]
    np.testing.assert_array_equal(front, [[1, 3], [2, 2], [3, 1]])
    assert mm.hypervolume(front, ref=[0.0, 0.0]) == 6.0
    np.testing.assert_allclose(mm.hypervolume_contributions(returns, ref=[0, 0]), [1, 1, 1, 0])
    assert mm.sparsity(front) == 2.0
    assert mm.expected_utility(front, namespace["weights"]) == pytest.approx(2.6)
    np.testing.assert_array_equal(
        mm.is_nondominated(returns, maximise=[True, False]), [False, False, True, True]
    )
