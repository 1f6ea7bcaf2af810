"""Tests of PGMORL: performance buffers, candidates, neighbourhood data, and end-to-end runs."""

import io
import math

import numpy as np
import pytest
import torch

import mo_metrics
import mo_mujoco_envs  # noqa: F401  (registers the mo-* environments)
from pgmm.algorithms.pgmorl import (
    PGMORL,
    OptimizationGraph,
    PGMORLConfig,
    buffer_directions,
    candidate_weights,
    neighbourhood_weights,
    performance_buffer_ids,
    performance_buffers,
)
from pgmm.config import PPOConfig, RunConfig
from pgmm.prediction import hyperbolic
from pgmm.workbench import Workbench

# --- performance buffers --------------------------------------------------------------------


def test_buffer_ids_two_objectives_are_angular_sectors_from_the_second_axis():
    # 4 sectors of 22.5°; angles from the F2 axis: 18.4°, 38.7°, 71.6°
    points = [[1.0, 3.0], [2.0, 2.5], [3.0, 1.0], [1.0, 0.0], [-1.0, 5.0], [1.0, 1e-8]]
    ids = performance_buffer_ids(points, num_buffers=4)
    assert ids.tolist() == [0, 1, 3, -1, -1, -1]  # on an axis / negative / below 1e-7: none


def test_buffer_ids_are_measured_from_the_reference_point():
    ids = performance_buffer_ids([[2.0, 4.0], [0.5, 9.0]], num_buffers=4, ref_point=[1.0, 1.0])
    assert ids.tolist() == [0, -1]  # F − r = [1, 3]; [−0.5, 8] is outside the box


def test_buffer_ids_three_objectives_take_the_nearest_lattice_direction():
    directions = buffer_directions(3, 3)  # lattice of step 1/2: 6 directions
    s = 1.0 / math.sqrt(2.0)
    expected = [[0, 0, 1], [0, s, s], [0, 1, 0], [s, 0, s], [s, s, 0], [1, 0, 0]]
    np.testing.assert_allclose(directions, expected)
    points = [[1.0, 1.0, 10.0], [5.0, 5.0, 0.5], [4.0, 1.0, 1.0], [1.0, -1.0, 1.0]]
    assert performance_buffer_ids(points, num_buffers=3).tolist() == [0, 4, 5, -1]


def test_buffers_keep_the_farthest_per_buffer_and_the_older_on_ties():
    points = [[1.0, 3.0], [3.0, 1.0], [2.0, 6.0], [1.0, 3.0], [6.0, 2.0], [-1.0, 5.0]]
    assert performance_buffers(points, num_buffers=4, buffer_size=1).tolist() == [2, 4]
    # sector 0 holds rows 2 (farthest), then the two equal [1, 3]: row 0 before row 3
    assert performance_buffers(points, num_buffers=4, buffer_size=2).tolist() == [2, 0, 4, 1]
    assert performance_buffers(points, num_buffers=4, buffer_size=3).tolist() == [2, 0, 3, 4, 1]


def test_buffers_reject_bad_arguments():
    with pytest.raises(ValueError, match="buffer_size"):
        performance_buffers([[1.0, 1.0]], num_buffers=4, buffer_size=0)
    with pytest.raises(ValueError, match="objectives"):
        performance_buffer_ids([1.0, 1.0], num_buffers=4)


# --- candidate preferences ------------------------------------------------------------------


def test_candidates_two_objectives_are_angles_within_45_degrees_inside_the_quadrant():
    # centre at 0°: of −45°..45° in steps of 15°, the non-negative ones; w0 = 1 / (1 + tan θ)
    weights = candidate_weights([1.0, 0.0], num=7)
    first = [1.0, 1.0 / (1.0 + math.tan(math.pi / 12)), 1.0 / (1.0 + math.tan(math.pi / 6)), 0.5]
    np.testing.assert_allclose(weights[:, 0], first)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    # centre at atan(4) = 75.96°: 30.96°, 45.96°, 60.96°, 75.96° stay, 90.96°.. leave
    weights = candidate_weights([0.2, 0.8], num=7)
    angle = math.atan(4.0) - math.pi / 4
    assert len(weights) == 4
    assert weights[0, 0] == pytest.approx(1.0 / (1.0 + math.tan(angle)))
    np.testing.assert_allclose(weights[-1], [0.2, 0.8])


def test_candidates_leave_out_preferences_already_tried():
    weights = candidate_weights([0.5, 0.5], num=7, tried=[[0.5, 0.5], [1.0, 0.0]])
    assert len(weights) == 5  # 0°..90° in steps of 15°, minus 45° and 0°
    assert not any(np.allclose(w, [0.5, 0.5]) or np.allclose(w, [1.0, 0.0]) for w in weights)


def test_candidates_three_objectives_centre_first_then_near_lattice_points():
    centre = np.array([0.25, 0.25, 0.5])
    weights = candidate_weights(centre, num=7, divisions=8, rng=np.random.default_rng(0))
    assert len(weights) == 7
    np.testing.assert_allclose(weights[0], centre)
    np.testing.assert_allclose(weights * 8, np.round(weights * 8))  # on the 1/8 lattice
    unit = weights / np.linalg.norm(weights, axis=1, keepdims=True)
    angles = np.arccos(np.clip(unit @ (centre / np.linalg.norm(centre)), -1, 1))
    assert (angles < math.pi / 4).all()
    assert len(np.unique(weights, axis=0)) == 7
    again = candidate_weights(centre, num=7, divisions=8, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(weights, again)

    tried = candidate_weights(centre, num=3, tried=[centre], rng=np.random.default_rng(1))
    assert len(tried) == 3
    assert not np.isclose(tried, centre).all(axis=1).any()
    with pytest.raises(ValueError, match="rng"):
        candidate_weights(centre, num=7)


def test_candidates_reject_a_centre_off_the_simplex():
    with pytest.raises(ValueError, match="centre"):
        candidate_weights([0.5, 0.7], num=7)
    with pytest.raises(ValueError, match="num"):
        candidate_weights([0.5, 0.5], num=1)


# --- neighbourhood and prediction ------------------------------------------------------------


def test_neighbourhood_weights_by_hand():
    points = [[10.0, 20.0], [10.5, 21.0], [12.0, 20.0], [9.5, 18.5]]
    mask, weights = neighbourhood_weights(points, [10.0, 20.0], threshold=0.1, sigma=0.03)
    assert mask.tolist() == [True, True, False, True]  # |ΔF| < 0.1·|F_c| = [1, 2]
    # relative offsets [0.05, 0.05] and [−0.05, −0.075]
    expected = [
        1.0,
        math.exp(-0.5 * (math.hypot(0.05, 0.05) / 0.03) ** 2),
        math.exp(-0.5 * (0.2 / 0.03) ** 2),
        math.exp(-0.5 * (math.hypot(0.05, 0.075) / 0.03) ** 2),
    ]
    np.testing.assert_allclose(weights, expected)


def test_neighbourhood_floors_a_zero_objective():
    mask, weights = neighbourhood_weights(
        [[0.0, 10.5], [1e-3, 10.0]], [0.0, 10.0], threshold=0.1, sigma=0.03
    )
    assert mask.tolist() == [True, False]
    assert weights[0] == pytest.approx(math.exp(-0.5 * (0.05 / 0.03) ** 2))


def small_graph():
    graph = OptimizationGraph(2)
    graph.add([[0.5, 0.5], [0.5, 0.5]], [[10.0, 10.0], [100.0, 1.0]], [-1, -1])  # roots 0, 1
    graph.add([[1.0, 0.0], [0.0, 1.0]], [[14.0, 10.5], [10.25, 13.0]], [0, 0])  # 2, 3
    graph.add([[0.7, 0.3]], [[110.0, 1.0]], [1])  # 4
    return graph


def test_graph_samples_grow_the_neighbourhood_until_the_whole_history():
    graph = small_graph()
    prefs, gains, weights = graph.samples_around(0, threshold=0.1, sigma=0.03)
    # only node 0's own two steps are near until the threshold reaches 12.8 (seven doublings),
    # where node 1 (ΔF = [90, −9], i.e. [9, −0.9] relative) joins with σ = 0.03·2^7 = 3.84
    np.testing.assert_array_equal(prefs, [[1.0, 0.0], [0.0, 1.0], [0.7, 0.3]])
    np.testing.assert_allclose(gains, [[4.0, 0.5], [0.25, 3.0], [10.0, 0.0]])
    far = math.exp(-0.5 * (math.hypot(9.0, 0.9) / 3.84) ** 2)
    np.testing.assert_allclose(weights, [1.0, 1.0, far])


def test_graph_samples_stop_at_four_distinct_preferences():
    graph = small_graph()
    graph.add([[0.3, 0.7], [0.8, 0.2]], [[10.5, 10.6], [11.0, 10.1]], [0, 0])
    prefs, _, weights = graph.samples_around(0, threshold=0.1, sigma=0.03)
    assert len(prefs) == 4  # the far root's step is not needed
    np.testing.assert_array_equal(weights, 1.0)
    np.testing.assert_array_equal(graph.tried(0), [[1.0, 0.0], [0.0, 1.0], [0.3, 0.7], [0.8, 0.2]])


def true_gains(prefs):
    """Improvements that follow one hyperbolic per objective, as the model assumes."""
    return np.stack(
        [
            hyperbolic(prefs[:, 0], 8.0, 0.5, 20.0, 30.0),
            hyperbolic(prefs[:, 1], 6.0, 0.4, 5.0, 10.0),
        ],
        axis=1,
    )


def test_graph_prediction_recovers_a_hyperbolic_improvement():
    graph = OptimizationGraph(2)
    start = np.array([100.0, 50.0])
    (root,) = graph.add([[0.5, 0.5]], [start], [-1])
    w = np.linspace(0.0, 1.0, 11)
    prefs = np.stack([w, 1.0 - w], axis=1)
    graph.add(prefs, start + true_gains(prefs), [root] * len(w))
    test = np.array([[0.35, 0.65], [0.9, 0.1]])
    predicted = graph.predict(root, test, threshold=0.1, sigma=0.03)
    np.testing.assert_allclose(predicted, start + true_gains(test), atol=0.05)


def test_graph_state_round_trip_and_bad_parents():
    graph = small_graph()
    copy = OptimizationGraph(2)
    copy.load_state_dict(graph.state_dict())
    np.testing.assert_array_equal(copy.objectives, graph.objectives)
    np.testing.assert_array_equal(copy.parents, graph.parents)
    with pytest.raises(ValueError, match="parents"):
        graph.add([[0.5, 0.5]], [[1.0, 1.0]], [99])
    with pytest.raises(ValueError, match="training step"):
        OptimizationGraph(2).samples_around(0, threshold=0.1, sigma=0.03)


# --- config ---------------------------------------------------------------------------------


def test_config_resolves_pgmorl_defaults_per_objective_count():
    two, three = PGMORLConfig().resolved(2), PGMORLConfig().resolved(3)
    assert (two.num_tasks, two.num_buffers, two.eta) == (6, 100, 1.0)
    assert (three.num_tasks, three.num_buffers, three.eta) == (15, 20, 1e6)
    assert PGMORLConfig(num_tasks=4, eta=0.5).resolved(3).num_tasks == 4


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"num_tasks": 0}, "num_tasks"),
        ({"warmup_steps": 0}, "warmup_steps"),
        ({"num_buffers": 1}, "num_buffers"),
        ({"weight_candidates": 1}, "weight_candidates"),
        ({"eta": -1.0}, "eta"),
        ({"metric_units": "log"}, "metric_units"),
        ({"neighbourhood_sigma": 0.0}, "neighbourhood_sigma"),
    ],
)
def test_config_rejects_bad_values(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PGMORLConfig(**kwargs)


# --- end to end -----------------------------------------------------------------------------

PPO = PPOConfig(steps_per_task=64, num_envs=2, num_minibatches=2, update_epochs=1)
# warm-up 3 iterations (offspring recorded after 2 and 3), then generations of 2 iterations
CONFIG = PGMORLConfig(num_tasks=4, warmup_steps=192, update_steps=128)
RUN = RunConfig(env_id="mo-HalfCheetah-v2", total_steps=10 * 4 * 64 + 100, seed=3)


def drive(run, config, *, state=None, stop_after=None, on_iteration=None):
    """Run PGMORL as the trainer does; returns (algo, bench, cost sum, saved state or None)."""
    bench = Workbench(run, PPO)
    algo = PGMORL(bench, config)
    if state is not None:
        algo.load_state_dict(state["algorithm"])
        bench.load_state_dict(state["workbench"])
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
            algo.iterate()
            if on_iteration is not None:
                on_iteration(algo)
    finally:
        bench.close()
    return algo, bench, costs, None


@pytest.fixture(scope="module")
def uninterrupted():
    return drive(RUN, CONFIG)


@pytest.mark.slow
def test_runs_within_budget_with_a_non_dominated_archive(uninterrupted):
    algo, bench, costs, _ = uninterrupted
    assert algo.iteration == 10
    assert bench.counters.learning_steps == costs == 10 * 4 * 64 <= RUN.total_steps
    assert bench.counters.eval_steps > 0
    objectives = algo.archive.objectives
    assert len(objectives) >= 1
    assert mo_metrics.is_nondominated(objectives, keep_duplicates=True).all()
    # warm-up (3 iterations) and three generations of 2, the fourth one half done
    assert (algo.generation, algo.stage_iteration) == (4, 1)
    assert len(algo.graph) == 4 + 4 * 2 + 4 * 3  # roots, two warm-up records, three generations
    assert 1 <= len(algo.population) <= 100 * 2


@pytest.mark.slow
def test_selected_pairs_start_from_population_members():
    seen = {}

    def check(algo):
        if algo.iteration == 3:  # the warm-up just ended: tasks selected, nothing trained yet
            seen["done"] = True
            policies = [m.policy for m in algo.population]
            for k in range(algo.num_tasks):
                row = algo.policy.policy_state(k)
                assert any(all(torch.equal(row[key], p[key]) for key in row) for p in policies)
            nodes = {m.node for m in algo.population}
            assert set(algo.row_nodes) <= nodes
            np.testing.assert_allclose(algo.preferences.sum(axis=1), 1.0)

    drive(
        RunConfig(env_id=RUN.env_id, total_steps=3 * 4 * 64, seed=RUN.seed),
        CONFIG,
        on_iteration=check,
    )
    assert seen


@pytest.mark.slow
def test_same_seed_same_archive(uninterrupted):
    algo, *_ = uninterrupted
    again, *_ = drive(RUN, CONFIG)
    np.testing.assert_array_equal(again.archive.objectives, algo.archive.objectives)
    np.testing.assert_array_equal(again.archive.preferences, algo.archive.preferences)


@pytest.mark.slow
def test_resume_from_a_checkpoint_matches_the_uninterrupted_run(uninterrupted):
    algo, bench, _, _ = uninterrupted
    _, _, first_costs, state = drive(RUN, CONFIG, stop_after=4)  # in the middle of generation 1
    assert state is not None
    resumed, resumed_bench, more_costs, _ = drive(RUN, CONFIG, state=state)
    assert first_costs + more_costs == resumed_bench.counters.learning_steps
    assert resumed_bench.counters.learning_steps == bench.counters.learning_steps
    assert resumed_bench.counters.eval_steps == bench.counters.eval_steps
    np.testing.assert_array_equal(resumed.archive.objectives, algo.archive.objectives)
    np.testing.assert_array_equal(resumed.preferences, algo.preferences)
    assert len(resumed.graph) == len(algo.graph)


@pytest.mark.slow
def test_three_objectives_end_to_end():
    run = RunConfig(env_id="mo-Hopper-v3", total_steps=4 * 4 * 64, seed=1)
    algo, bench, costs, _ = drive(run, PGMORLConfig(num_tasks=4, warmup_steps=64, update_steps=64))
    assert bench.reward_dim == 3
    assert bench.counters.learning_steps == costs == run.total_steps
    assert algo.generation == 4
    assert mo_metrics.is_nondominated(algo.archive.objectives, keep_duplicates=True).all()
    np.testing.assert_allclose(algo.preferences.sum(axis=1), 1.0)
