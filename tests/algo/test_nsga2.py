"""Tests of NSGA-II over PPO policies: sorting, crowding, survival, mutation, end-to-end runs."""

import io

import numpy as np
import pytest
import torch

import mo_metrics
import mo_mujoco_envs  # noqa: F401  (registers the mo-* environments)
from pgmm.algorithms.nsga2 import (
    NSGA2,
    NSGA2Config,
    crowding_distance,
    mutate_preferences,
    nondominated_ranks,
    nsga2_survivors,
    project_to_simplex,
)
from pgmm.config import PPOConfig, RunConfig
from pgmm.workbench import Workbench

# --- non-dominated sorting --------------------------------------------------------------------


def test_ranks_by_hand_two_objectives():
    points = [[1, 5], [2, 2], [3, 3], [1, 1], [0, 6], [2, 2], [3, 1]]
    # front 0: [1,5] [3,3] [0,6]; front 1: [2,2] twice (copies share a front), [3,1];
    # front 2: [1,1]
    assert nondominated_ranks(points).tolist() == [0, 1, 0, 2, 0, 1, 1]


def test_ranks_by_hand_three_objectives():
    points = [[1, 1, 1], [2, 0, 0], [0, 0, 2], [0.5, 0.5, 0.5], [0, 0, 0], [1, 1, 0]]
    # [0.5]*3 and [1,1,0] are dominated by [1,1,1] only; [0,0,0] by everything else
    assert nondominated_ranks(points).tolist() == [0, 0, 0, 1, 2, 1]


def test_ranks_of_a_chain_and_of_one_point():
    assert nondominated_ranks([[0, 0], [2, 2], [1, 1], [3, 3]]).tolist() == [3, 1, 2, 0]
    assert nondominated_ranks([[5.0, -1.0]]).tolist() == [0]


# --- crowding distance ------------------------------------------------------------------------


def test_crowding_by_hand():
    # objective 0 sorted 0, 1, 4, 10 (range 10): [1,6] gets 4/10, [4,5] gets 9/10;
    # objective 1 sorted 0, 5, 6, 10 (range 10): [4,5] gets 6/10, [1,6] gets 5/10
    distance = crowding_distance([[0, 10], [1, 6], [4, 5], [10, 0]])
    np.testing.assert_allclose(distance, [np.inf, 0.9, 1.5, np.inf])


def test_crowding_boundaries_are_infinite_in_every_objective():
    # three objectives: each extreme of any objective is infinite
    points = [[0, 5, 1], [1, 4, 2], [2, 3, 3], [3, 2, 0], [4, 0, 4]]
    distance = crowding_distance(points)
    assert np.isinf(distance[[0, 4, 3]]).all()  # extremes of objectives 0/1, 1/2 and 2
    # [1,4,2]: (2-0)/4 + (5-3)/5 + (3-1)/4;  [2,3,3]: (3-1)/4 + (4-2)/5 + (4-2)/4
    np.testing.assert_allclose(distance[[1, 2]], [0.5 + 0.4 + 0.5, 0.5 + 0.4 + 0.5])


def test_crowding_of_small_fronts_and_flat_objectives():
    np.testing.assert_array_equal(crowding_distance([[1.0, 2.0]]), [np.inf])
    np.testing.assert_array_equal(crowding_distance([[1.0, 2.0], [2.0, 1.0]]), [np.inf] * 2)
    # objective 1 is flat: it adds nothing (its stable-sort extremes are rows 0 and 3 again)
    distance = crowding_distance([[0.0, 1.0], [1.0, 1.0], [3.0, 1.0], [4.0, 1.0]])
    np.testing.assert_allclose(distance, [np.inf, 3.0 / 4.0, 3.0 / 4.0, np.inf])


# --- survival ---------------------------------------------------------------------------------


def test_survivors_by_front_then_crowding_then_index():
    F = [[0, 10], [1, 6], [4, 5], [10, 0], [3, 3], [1, 1], [3, 3]]
    assert nsga2_survivors(F, 2).tolist() == [0, 3]
    assert nsga2_survivors(F, 3).tolist() == [0, 3, 2]  # crowding 1.5 beats 0.9
    # front 1 is the two copies of [3,3]: both infinite, the earlier first
    assert nsga2_survivors(F, 6).tolist() == [0, 3, 2, 1, 4, 6]
    assert nsga2_survivors(F, 7).tolist() == [0, 3, 2, 1, 4, 6, 5]
    assert nsga2_survivors(F, 0).tolist() == []


def test_survivors_reject_bad_n():
    with pytest.raises(ValueError, match="n"):
        nsga2_survivors([[1.0, 2.0]], 2)
    with pytest.raises(ValueError, match="objectives"):
        nsga2_survivors([1.0, 2.0], 1)


# --- mutation ---------------------------------------------------------------------------------


def test_projection_by_hand():
    points = [[0.3, 0.7], [1.2, 0.0], [0.6, 0.6], [0.5, 0.2], [-0.5, 0.1]]
    # [−0.5, 0.1] moves by 0.7 along [1, 1] and lands inside the segment
    expected = [[0.3, 0.7], [1.0, 0.0], [0.5, 0.5], [0.65, 0.35], [0.2, 0.8]]
    np.testing.assert_allclose(project_to_simplex(points), expected, atol=1e-12)
    # τ = 0.1 for [1, 0.2, −0.5]: the last entry leaves the support
    np.testing.assert_allclose(
        project_to_simplex([[1.0, 0.2, -0.5], [0.5, 0.5, 0.5]]),
        [[0.9, 0.1, 0.0], [1 / 3, 1 / 3, 1 / 3]],
        atol=1e-12,
    )


def test_projection_is_the_nearest_simplex_point():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3))
    projected = project_to_simplex(points)
    np.testing.assert_allclose(projected.sum(axis=1), 1.0)
    assert (projected >= 0).all()
    np.testing.assert_allclose(project_to_simplex(projected), projected, atol=1e-12)
    # no point of a fine simplex grid is closer
    grid = mo_metrics.uniform_weights(3, 231)  # lattice of step 1/20
    best = np.linalg.norm(points[:, None] - grid[None], axis=-1).min(axis=1)
    assert (np.linalg.norm(points - projected, axis=1) <= best + 1e-12).all()


def test_mutation_stays_on_the_simplex_and_is_seeded():
    w = mo_metrics.uniform_weights(3, 10)
    a = mutate_preferences(w, scale=0.1, rng=np.random.default_rng(1))
    b = mutate_preferences(w, scale=0.1, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a.sum(axis=1), 1.0)
    assert (a >= 0).all()
    assert not np.allclose(a, w)
    interior = [[0.3, 0.3, 0.4]]
    np.testing.assert_allclose(
        mutate_preferences(interior, scale=0.0, rng=np.random.default_rng(2)), interior
    )
    with pytest.raises(ValueError, match="scale"):
        mutate_preferences(w, scale=-1.0, rng=np.random.default_rng(0))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"population_size": 0}, "population_size"),
        ({"refine_steps": 0}, "refine_steps"),
        ({"mutation_scale": -0.1}, "mutation_scale"),
    ],
)
def test_config_rejects_bad_values(kwargs, name):
    with pytest.raises(ValueError, match=name):
        NSGA2Config(**kwargs)


# --- end to end -------------------------------------------------------------------------------

PPO = PPOConfig(steps_per_task=64, num_envs=2, num_minibatches=2, update_epochs=1)
CONFIG = NSGA2Config(population_size=4, refine_steps=128)  # generations of 2 iterations
RUN = RunConfig(env_id="mo-HalfCheetah-v2", total_steps=9 * 4 * 64 + 200, seed=5)


def drive(run, config, *, state=None, stop_after=None, on_iteration=None):
    """Run NSGA-II as the trainer does; returns (algo, bench, cost sum, saved state or None).

    ``on_iteration(algo, parents_before, last_evaluation)`` is called after every iteration.
    """
    bench = Workbench(run, PPO)
    algo = NSGA2(bench, config)
    if state is not None:
        algo.load_state_dict(state["algorithm"])
        bench.load_state_dict(state["workbench"])
    evaluate, last = bench.evaluate, {}

    def recording(policy):
        last["objectives"] = evaluate(policy)
        return last["objectives"]

    bench.evaluate = recording
    costs = 0
    try:
        while bench.counters.learning_steps + algo.iteration_cost() <= run.total_steps:
            if stop_after is not None and algo.iteration == stop_after:
                buffer = io.BytesIO()
                torch.save(
                    {"algorithm": algo.state_dict(), "workbench": bench.state_dict()}, buffer
                )
                buffer.seek(0)
                return algo, bench, costs, torch.load(buffer, weights_only=True)
            costs += algo.iteration_cost()
            before = [p.objectives for p in algo.parents]
            algo.iterate()
            if on_iteration is not None:
                on_iteration(algo, before, last["objectives"])
    finally:
        bench.close()
    return algo, bench, costs, None


def check_generation(algo, before, offspring, seen):
    """At a generation boundary: parents are the survivors, offspring rows copies of them."""
    if algo.stage_iteration != 0:
        return
    seen.append(algo.generation)
    pool = np.concatenate([np.stack(before), offspring])
    survivors = pool[nsga2_survivors(pool, algo.config.population_size)]
    np.testing.assert_array_equal(np.stack([p.objectives for p in algo.parents]), survivors)
    for k, parent in enumerate(algo.parents):
        row = algo.policy.policy_state(k)
        assert all(torch.equal(row[key], parent.policy[key]) for key in row)
    np.testing.assert_allclose(algo.preferences.sum(axis=1), 1.0)


@pytest.fixture(scope="module")
def uninterrupted():
    seen = []
    result = drive(RUN, CONFIG, on_iteration=lambda *args: check_generation(*args, seen))
    return (*result, seen)


@pytest.mark.slow
def test_runs_within_budget_with_a_non_dominated_archive(uninterrupted):
    algo, bench, costs, _, seen = uninterrupted
    assert algo.iteration == 9
    assert bench.counters.learning_steps == costs == 9 * 4 * 64 <= RUN.total_steps
    assert (algo.generation, algo.stage_iteration) == (4, 1)
    assert seen == [1, 2, 3, 4]
    objectives = algo.archive.objectives
    assert len(objectives) >= 1
    assert mo_metrics.is_nondominated(objectives, keep_duplicates=True).all()


@pytest.mark.slow
def test_same_seed_same_archive(uninterrupted):
    algo, *_ = uninterrupted
    again, *_ = drive(RUN, CONFIG)
    np.testing.assert_array_equal(again.archive.objectives, algo.archive.objectives)
    np.testing.assert_array_equal(again.preferences, algo.preferences)


@pytest.mark.slow
def test_resume_from_a_checkpoint_matches_the_uninterrupted_run(uninterrupted):
    algo, bench, *_ = uninterrupted
    _, _, first_costs, state = drive(RUN, CONFIG, stop_after=3)  # mid generation 2
    assert state is not None
    resumed, resumed_bench, more_costs, _ = drive(RUN, CONFIG, state=state)
    assert first_costs + more_costs == resumed_bench.counters.learning_steps
    assert resumed_bench.counters.learning_steps == bench.counters.learning_steps
    np.testing.assert_array_equal(resumed.archive.objectives, algo.archive.objectives)
    np.testing.assert_array_equal(
        np.stack([p.objectives for p in resumed.parents]),
        np.stack([p.objectives for p in algo.parents]),
    )
