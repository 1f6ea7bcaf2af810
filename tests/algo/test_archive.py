"""Tests of the Pareto archive P: non-dominance, duplicates, pruning, metrics, JSON."""

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pgmm.archive import ArchiveEntry, ParetoArchive


def entry(objectives, *, step=0, iteration=0, origin="adapted", state=None):
    objectives = np.asarray(objectives, dtype=float)
    m = objectives.shape[0]
    return ArchiveEntry(objectives, np.full(m, 1.0 / m), step, iteration, origin, state)


def brute_force_front(points):
    """Indices of the first occurrence of each non-dominated vector (quadratic, obviously right)."""
    points = np.asarray(points)
    kept = []
    for i, p in enumerate(points):
        dominated = any((q >= p).all() and (q > p).any() for j, q in enumerate(points) if j != i)
        duplicate = any((points[j] == p).all() for j in range(i))
        if not dominated and not duplicate:
            kept.append(i)
    return kept


def test_add_keeps_the_non_dominated_set_in_insertion_order():
    archive = ParetoArchive(2)
    assert archive.add([entry([1, 3]), entry([3, 1]), entry([0.5, 0.5])]) == [True, True, False]
    assert archive.add(entry([2, 2], iteration=1)) == [True]
    assert archive.add([entry([4, 4], iteration=2)]) == [True]  # dominates everything
    np.testing.assert_array_equal(archive.objectives, [[4, 4]])
    archive = ParetoArchive(2)
    archive.add([entry([1, 3]), entry([3, 1])])
    archive.add([entry([1, 4]), entry([0, 5])])  # (1, 4) replaces (1, 3) and goes last
    np.testing.assert_array_equal(archive.objectives, [[3, 1], [1, 4], [0, 5]])
    assert [e.id for e in archive.entries] == [1, 2, 3]
    assert len(archive) == 3
    assert [e.id for e in archive] == [1, 2, 3]
    assert archive.add([]) == []


def test_a_batch_competes_with_itself():
    archive = ParetoArchive(2)
    kept = archive.add([entry([1, 1]), entry([2, 2]), entry([2, 0]), entry([0, 3])])
    assert kept == [False, True, False, True]


def test_duplicates_keep_the_older_entry():
    archive = ParetoArchive(2)
    archive.add([entry([1, 2], step=10)])
    assert archive.add([entry([1, 2], step=20)]) == [False]
    assert archive.entries[0].step == 10
    assert archive.add([entry([3, 0], step=30), entry([3, 0], step=40)]) == [True, False]
    assert [e.step for e in archive.entries] == [10, 30]


def test_entries_keep_their_data_and_policy_state():
    state = {"weight": [1.0, 2.0]}
    offered = ArchiveEntry(
        [1.0, 2.0], [0.3, 0.7], step=99, iteration=4, origin="augment", policy_state=state
    )
    archive = ParetoArchive(2)
    archive.add([offered])
    kept = archive.entries[0]
    assert kept.policy_state is state
    assert (kept.step, kept.iteration, kept.origin, kept.id) == (99, 4, "augment", 0)
    np.testing.assert_array_equal(kept.preference, [0.3, 0.7])
    assert offered.id == -1  # the offered entry itself is not changed
    np.testing.assert_array_equal(archive.preferences, [[0.3, 0.7]])


def test_entries_copy_and_freeze_their_arrays():
    objectives = np.array([1.0, 2.0])
    e = ArchiveEntry(objectives, [0.5, 0.5], step=0, iteration=0)
    objectives[0] = 100.0
    assert e.objectives[0] == 1.0
    with pytest.raises(ValueError, match="read-only"):
        e.objectives[0] = 5.0
    archive = ParetoArchive(2)
    archive.add([e])
    archive.objectives[0, 0] = 7.0  # a copy
    assert archive.objectives[0, 0] == 1.0


points_2d = st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=1, max_size=12)


@given(batches=st.lists(points_2d, min_size=1, max_size=5), m3=st.booleans())
def test_archive_equals_the_front_of_everything_offered(batches, m3):
    # Small integer grids make ties, duplicates and dominance chains frequent.
    m = 3 if m3 else 2
    archive = ParetoArchive(m)
    offered = []
    for batch in batches:
        vectors = [(*p, (p[0] * 7 + p[1]) % 5)[:m] for p in batch]
        kept = archive.add([entry(v) for v in vectors])
        offered.extend(vectors)
        objectives = archive.objectives
        # After every add: exactly the front of all points offered so far (first copies).
        expected = np.asarray(offered, dtype=float)[brute_force_front(offered)]
        assert sorted(map(tuple, objectives)) == sorted(map(tuple, expected))
        # Flags: an offered entry is reported kept iff its id is in the archive.
        ids = {e.id for e in archive.entries}
        first_id = len(offered) - len(vectors)
        assert kept == [first_id + k in ids for k in range(len(vectors))]
        # Insertion order: ids increase.
        assert [e.id for e in archive.entries] == sorted(ids)


def test_hypervolume_and_sparsity():
    archive = ParetoArchive(2)
    assert archive.hypervolume() == 0.0
    assert archive.sparsity() == 0.0
    archive.add([entry([1, 3]), entry([3, 1]), entry([2, 2])])
    assert archive.hypervolume() == pytest.approx(6.0)
    assert archive.sparsity() == pytest.approx(2.0)  # (1 + 1 + 1 + 1) / 2
    shifted = ParetoArchive(2, ref_point=[-1.0, -1.0])
    shifted.add([entry([1, 3]), entry([3, 1]), entry([2, 2])])
    assert shifted.hypervolume() == pytest.approx(2 * 4 + 1 * 3 + 1 * 2)
    np.testing.assert_array_equal(shifted.ref_point, [-1.0, -1.0])


def test_positive_only_leaves_out_vectors_with_a_negative_entry():
    archive = ParetoArchive(2, ref_point=[-10.0, -10.0])
    archive.add([entry([-2.0, 5.0]), entry([1.0, 3.0]), entry([3.0, 1.0])])
    assert len(archive) == 3  # never dropped from the archive
    # Boxes from (-10, -10); with positive_only only those of the two positive points.
    assert archive.hypervolume(positive_only=True) == pytest.approx(11 * 13 + 2 * 11)
    assert archive.hypervolume() == pytest.approx(8 * 15 + 3 * 13 + 2 * 11)
    assert archive.sparsity(positive_only=True) == pytest.approx(8.0)  # (4 + 4) / 1
    assert archive.sparsity() == pytest.approx((9 + 4 + 4 + 4) / 2)
    origin = ParetoArchive(2)
    origin.add([entry([-2.0, 5.0]), entry([1.0, 3.0])])
    assert origin.hypervolume() == origin.hypervolume(positive_only=True) == pytest.approx(3.0)


def test_json_round_trip():
    archive = ParetoArchive(3, ref_point=[0.0, -1.0, 0.5])
    rng = np.random.default_rng(0)
    points = rng.uniform(0, 1, (30, 3))
    archive.add(
        [
            entry(p, step=k, iteration=k // 5, origin="meta", state={"k": k})
            for k, p in enumerate(points)
        ]
    )
    data = json.loads(json.dumps(archive.to_json_dict()))
    restored = ParetoArchive.from_json_dict(data)
    np.testing.assert_array_equal(restored.objectives, archive.objectives)  # exact floats
    np.testing.assert_array_equal(restored.preferences, archive.preferences)
    np.testing.assert_array_equal(restored.ref_point, archive.ref_point)
    for a, b in zip(archive.entries, restored.entries, strict=True):
        assert (a.id, a.step, a.iteration, a.origin) == (b.id, b.step, b.iteration, b.origin)
        assert b.policy_state is None
    states = [e.policy_state for e in archive.entries]
    with_states = ParetoArchive.from_json_dict(data, policy_states=states)
    assert [e.policy_state for e in with_states.entries] == states
    # Ids continue where they stopped.
    with_states.add([entry([5.0, 5.0, 5.0])])
    assert with_states.entries[-1].id == 30
    with pytest.raises(ValueError, match="policy_states"):
        ParetoArchive.from_json_dict(data, policy_states=states[:-1])


def test_from_json_dict_rejects_corrupt_data():
    archive = ParetoArchive(2)
    archive.add([entry([1, 2]), entry([2, 1])])
    data = archive.to_json_dict()
    with pytest.raises(ValueError, match="data"):
        ParetoArchive.from_json_dict({"format": "other"})
    bad = json.loads(json.dumps(data))
    bad["entries"][1]["objectives"] = [0.5, 0.5]  # now dominated
    with pytest.raises(ValueError, match="non-dominated"):
        ParetoArchive.from_json_dict(bad)
    bad = json.loads(json.dumps(data))
    del bad["entries"][0]["step"]
    with pytest.raises(ValueError, match="data"):
        ParetoArchive.from_json_dict(bad)
    assert len(ParetoArchive.from_json_dict(ParetoArchive(2).to_json_dict())) == 0
    # archives written before the size option went say "max_size": null; a bound is refused
    assert len(ParetoArchive.from_json_dict({**data, "max_size": None})) == 2
    with pytest.raises(ValueError, match="max_size"):
        ParetoArchive.from_json_dict({**data, "max_size": 3})


def test_bad_input_names_the_argument():
    archive = ParetoArchive(2)
    with pytest.raises(ValueError, match=r"entries\[1\]\.objectives"):
        archive.add([entry([1, 2]), entry([1, 2, 3])])
    assert len(archive) == 0  # nothing added
    with pytest.raises(ValueError, match=r"entries\[0\]"):
        archive.add([(1.0, 2.0)])
    with pytest.raises(ValueError, match="preference"):
        ArchiveEntry([1.0, 2.0], [1.0], step=0, iteration=0)
    with pytest.raises(ValueError, match="objectives"):
        ArchiveEntry([1.0, np.nan], [0.5, 0.5], step=0, iteration=0)
    with pytest.raises(ValueError, match="step"):
        ArchiveEntry([1.0, 2.0], [0.5, 0.5], step=-1, iteration=0)
    with pytest.raises(ValueError, match="ref_point"):
        ParetoArchive(2, ref_point=[0.0])
    with pytest.raises(ValueError, match="reward_dim"):
        ParetoArchive(1)
