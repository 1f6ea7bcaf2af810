"""End to end: every algorithm through the trainer on the toy env; run folders; resume; NaN."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import mo_metrics
from pgmm.algorithms.nsga2 import NSGA2Config
from pgmm.algorithms.pgmorl import PGMORLConfig
from pgmm.config import (
    MetaMORLConfig,
    MOEADConfig,
    PGMetaMORLConfig,
    PPOConfig,
    RAConfig,
    RunConfig,
)
from pgmm.ppo import make_batch
from pgmm.runs import RunFolder
from pgmm.settings import Settings
from pgmm.trainer import train
from pgmm.workbench import TrainingDivergedError, Workbench

TINY_PPO = PPOConfig(steps_per_task=64, num_envs=2, update_epochs=2, num_minibatches=2)

ALGORITHMS = {
    "pg-meta-morl": PGMetaMORLConfig(num_tasks=3, augment_preferences=2, candidates=8),
    "ra": RAConfig(num_tasks=3),
    "moead": MOEADConfig(num_tasks=3, neighbourhood=2, share_interval=1),
    "meta-morl": MetaMORLConfig(num_tasks=3, finetune_tasks=3, finetune_fraction=0.4),
    "pgmorl": PGMORLConfig(num_tasks=3, warmup_steps=128, update_steps=128),
    "nsga2": NSGA2Config(population_size=3, refine_steps=128),
}


def settings(algo: str, *, total_steps: int = 1536, seed: int = 0, env: str = "mo-ToyPointMass-v0"):
    return Settings(
        algo=algo,
        run=RunConfig(env_id=env, total_steps=total_steps, seed=seed),
        ppo=TINY_PPO,
        algorithm=ALGORITHMS[algo],
    )


def assert_valid_archive(archive):
    points = archive.objectives
    assert len(points) >= 1
    assert mo_metrics.is_nondominated(points).all()


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_algorithm_runs_within_the_exact_budget(algo):
    result = train(settings(algo), None, progress="none")
    assert_valid_archive(result.archive)
    assert 0 < result.learning_steps <= 1536
    # every learning step is accounted for by the iterations' rollouts
    assert result.metrics[-1]["learning_steps"] == result.learning_steps
    assert result.learning_steps % TINY_PPO.steps_per_task == 0
    assert result.eval_steps > 0
    steps = [row["learning_steps"] for row in result.metrics]
    assert steps == sorted(steps)
    if algo in ("pg-meta-morl", "meta-morl"):
        assert result.meta_policy_state is not None
    else:
        assert result.meta_policy_state is None


def test_pg_meta_morl_iteration_cost_is_d_plus_n_rollouts():
    result = train(settings("pg-meta-morl", total_steps=4 * 256 + 100), None, progress="none")
    # (1 + n) * steps_per_task = 4 * 64 = 256 per iteration; 4 iterations fit in the budget
    assert result.learning_steps == 4 * 256
    assert [row["learning_steps"] for row in result.metrics] == [256, 512, 768, 1024]


def test_budget_smaller_than_one_iteration_is_refused():
    with pytest.raises(ValueError, match=r"^total_steps: 100 is less than one iteration"):
        train(settings("ra", total_steps=100), None, progress="none")


def test_three_objectives():
    result = train(settings("pg-meta-morl", env="mo-ToyPointMass3-v0"), None, progress="none")
    assert result.archive.objectives.shape[1] == 3
    assert_valid_archive(result.archive)


def _archive_key(archive):
    return [
        (e.objectives.tolist(), e.preference.tolist(), e.step, e.origin) for e in archive.entries
    ]


@pytest.mark.parametrize("algo", ["pg-meta-morl", "moead"])
def test_same_seed_same_archive_and_another_seed_differs(algo):
    a = train(settings(algo), None, progress="none")
    b = train(settings(algo), None, progress="none")
    c = train(settings(algo, seed=1), None, progress="none")
    assert _archive_key(a.archive) == _archive_key(b.archive)
    assert _archive_key(a.archive) != _archive_key(c.archive)


def test_run_folder_contents(tmp_path):
    out = tmp_path / "run"
    result = train(settings("pg-meta-morl"), out, progress="none")
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["algo"] == "pg-meta-morl"
    assert config["config"]["run"]["env_id"] == "mo-ToyPointMass-v0"
    assert "torch" in config["versions"]
    rows = RunFolder(out).load_metrics()
    assert len(rows) == len(result.metrics)
    assert {"hypervolume", "sparsity", "archive_size", "eval_steps"} <= set(rows[0])
    archive = json.loads((out / "archive.json").read_text())
    assert len(archive["entries"]) == len(result.archive)
    policies = torch.load(out / "policies.pt", weights_only=True)
    assert len(policies["archive"]) == len(result.archive)
    assert set(policies["meta"]) >= {"actor_w0", "log_std", "obs_mean"}
    checkpoint = torch.load(out / "checkpoint.pt", weights_only=True)
    assert checkpoint["iteration"] == result.metrics[-1]["iteration"]


@pytest.mark.parametrize("algo", ["pg-meta-morl", "meta-morl", "moead", "pgmorl", "nsga2"])
def test_resume_ends_like_an_uninterrupted_run(tmp_path, algo):
    whole = train(settings(algo), tmp_path / "whole", progress="none")
    train(settings(algo), tmp_path / "cut", progress="none", max_iterations=2)
    # simulate a kill during iteration 3: a stray temporary file must not matter
    (tmp_path / "cut" / ".checkpoint.pt.123.tmp").write_bytes(b"partial")
    resumed = train(settings(algo), tmp_path / "cut", resume=True, progress="none")
    assert _archive_key(resumed.archive) == _archive_key(whole.archive)
    assert resumed.learning_steps == whole.learning_steps
    assert len(resumed.metrics) == len(whole.metrics)


def test_existing_run_folder_is_not_overwritten(tmp_path):
    train(settings("ra"), tmp_path / "run", progress="none")
    with pytest.raises(ValueError, match="already holds a run"):
        train(settings("ra"), tmp_path / "run", progress="none")


def test_nan_rewards_stop_the_run_and_keep_the_last_checkpoint(tmp_path):
    out = tmp_path / "run"
    bad = settings("ra", env="mo-ToyNaN-v0", total_steps=4 * 192)
    with pytest.raises(TrainingDivergedError, match=r"(rollout|evaluation).* non-finite"):
        train(bad, out, progress="none")
    checkpoint = RunFolder(out).load_checkpoint()
    assert checkpoint["iteration"] >= 1  # the iterations before the NaN were saved intact
    archive = json.loads((out / "archive.json").read_text())
    assert all(np.isfinite(e["objectives"]).all() for e in archive["entries"])


def test_log_progress_prints_one_line_per_iteration(capsys):
    import sys

    train(settings("ra"), None, progress="log", stream=sys.stdout)
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("iteration")]
    assert len(lines) == 1536 // (3 * 64)
    assert "HV" in lines[0]
    assert "archive" in lines[0]


def test_moead_neighbourhoods_and_adoptions_by_hand():
    from pgmm.algorithms.moead import adoptions, neighbourhoods

    weights = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    hoods = neighbourhoods(weights, 2)
    assert hoods.tolist() == [[0, 1], [1, 0], [2, 1]]
    objectives = np.array([[1.0, 0.0], [3.0, 3.0], [0.0, 2.0]])
    # weighted sums: sub-problem 0 prefers policy 1 (3 > 1); 1 keeps itself; 2 prefers 1 (3 > 2)
    chosen = adoptions(objectives, weights, hoods, kind="weighted-sum", ideal=objectives.max(0))
    assert chosen.tolist() == [1, 1, 1]


def test_moead_adoption_copies_weights_and_adam_state():
    from pgmm.algorithms.moead import MOEAD
    from pgmm.ppo import optimizer_policy_state
    from pgmm.workbench import Workbench

    bench = Workbench(RunConfig(env_id="mo-ToyPointMass-v0", total_steps=10_000), TINY_PPO)
    algo = MOEAD(bench, MOEADConfig(num_tasks=3, neighbourhood=2, share_interval=100))
    algo.iterate()
    algo._adopt(np.array([1, 1, 2]))
    state0, state1 = algo.policy.policy_state(0), algo.policy.policy_state(1)
    assert all(torch.equal(state0[k], state1[k]) for k in state0)
    adam0 = optimizer_policy_state(algo.optimizer, 0)
    adam1 = optimizer_policy_state(algo.optimizer, 1)
    assert torch.equal(adam0["exp_avg"], adam1["exp_avg"])
    assert algo.adopted == 1
    bench.close()


@pytest.mark.parametrize("algo", sorted(ALGORITHMS))
def test_the_loop_stops_only_when_the_next_iteration_would_not_fit(algo):
    from pgmm.trainer import build

    total = 1536 + 100
    result = train(settings(algo, total_steps=total), None, progress="none")
    bench, algorithm = build(settings(algo, total_steps=total))
    assert result.learning_steps <= total
    assert total - result.learning_steps < algorithm.iteration_cost() + 64 * 3
    bench.close()


def test_objective_estimate_from_rollouts():
    base = settings("pg-meta-morl")
    rollout_settings = Settings(
        algo=base.algo,
        run=RunConfig(env_id=base.run.env_id, total_steps=1536, objective_estimate="rollout"),
        ppo=PPOConfig(steps_per_task=128, num_envs=2, update_epochs=1, num_minibatches=2),
        algorithm=base.algorithm,
    )
    measured = train(rollout_settings, None, progress="none")
    evaluated = train(
        Settings(
            base.algo,
            RunConfig(env_id=base.run.env_id, total_steps=1536),
            rollout_settings.ppo,
            base.algorithm,
        ),
        None,
        progress="none",
    )
    assert_valid_archive(measured.archive)
    # the meta-policy and the adapted policies are measured from their own rollouts
    assert measured.eval_steps < evaluated.eval_steps
    with pytest.raises(ValueError, match="'rollout' is supported by pg-meta-morl only"):
        train(
            Settings("ra", rollout_settings.run, TINY_PPO, RAConfig(num_tasks=3)),
            None,
            progress="none",
        )


def test_augment_estimate_evaluate_measures_every_augmented_policy():
    cfg = PGMetaMORLConfig(
        num_tasks=3, augment_preferences=2, candidates=8, augment_estimate="evaluate"
    )
    s = Settings(
        "pg-meta-morl", RunConfig(env_id="mo-ToyPointMass-v0", total_steps=1024), TINY_PPO, cfg
    )
    screened = train(settings("pg-meta-morl", total_steps=1024), None, progress="none")
    everything = train(s, None, progress="none")
    assert_valid_archive(everything.archive)
    assert everything.eval_steps > screened.eval_steps


def test_meta_morl_refuses_a_budget_without_room_for_its_meta_phase():
    s = Settings(
        "meta-morl",
        RunConfig(env_id="mo-ToyPointMass-v0", total_steps=300),
        TINY_PPO,
        MetaMORLConfig(num_tasks=3, finetune_tasks=3, finetune_fraction=0.5),
    )
    with pytest.raises(ValueError, match=r"^total_steps: the meta phase of meta-morl"):
        train(s, None, progress="none")


def test_first_episode_returns_use_one_episode_per_env_copy():
    from pgmm.rollout import RolloutCollector
    from pgmm.workbench import Workbench

    ppo = PPOConfig(steps_per_task=240, num_envs=2, num_minibatches=2)  # 120 steps per copy
    bench = Workbench(RunConfig(env_id="mo-ToyPointMass-v0", total_steps=10_000), ppo)
    policy = bench.new_policy(2)
    rollout = bench.collect(policy, where="test")
    assert isinstance(bench._collectors[2], RolloutCollector)
    first = rollout.first_episode_returns()
    assert first is not None
    assert any(len(envs) > 2 for envs in rollout.episode_envs)  # more episodes than copies
    for k in range(2):
        envs = rollout.episode_envs[k]
        returns = rollout.episode_returns[k]
        expected = np.mean([returns[np.flatnonzero(envs == e)[0]] for e in np.unique(envs)], axis=0)
        np.testing.assert_allclose(first[k], expected)
    bench.close()


def test_surrogate_improvement_is_zero_for_an_unchanged_policy():
    from pgmm.algorithms.pg_meta_morl import PGMetaMORL
    from pgmm.workbench import Workbench

    bench = Workbench(RunConfig(env_id="mo-ToyPointMass-v0", total_steps=10_000), TINY_PPO)
    algo = PGMetaMORL(bench, ALGORITHMS["pg-meta-morl"])
    parent = bench.new_policy(2)
    rollout = bench.collect(parent, where="test")
    parents = np.array([0, 0, 1])
    copies = parent.select(parents.tolist())
    prefs = np.full((3, 2), 0.5)
    batch = make_batch(rollout.select(parents.tolist()), copies, prefs, config=bench.ppo)
    advantages = bench.objective_advantages(rollout, parent)[parents]
    delta = algo._surrogate_improvement(copies, batch, advantages, rollout, parents)
    assert delta.shape == (3, 2)
    np.testing.assert_allclose(delta, 0.0, atol=1e-4)
    bench.close()


def test_adapted_copy_i_learns_for_preference_i():
    """adapt_to_tasks keeps policy i, its data and preference i aligned: with opposite
    preferences, each copy improves its own objective more than the other copy does."""
    from pgmm.algorithms.meta_rl import adapt_to_tasks
    from pgmm.workbench import Workbench

    ppo = PPOConfig(steps_per_task=400, num_envs=4, num_minibatches=4, learning_rate=3e-3)
    bench = Workbench(RunConfig(env_id="mo-ToyPointMass-v0", total_steps=100_000, seed=3), ppo)
    meta = bench.new_policy(1)
    preferences = np.array([[1.0, 0.0], [0.0, 1.0]])
    tasks = adapt_to_tasks(bench, meta, preferences, adaptation_updates=4)
    before = bench.evaluate(meta)[0]
    after = bench.evaluate(tasks.policy)
    gain = after - before
    assert gain[0, 0] > gain[1, 0]
    assert gain[1, 1] > gain[0, 1]
    assert tasks.batch.num_policies == 2
    np.testing.assert_array_equal(tasks.preferences, preferences)
    bench.close()


def test_a_refused_budget_leaves_no_run_folder_behind(tmp_path):
    with pytest.raises(ValueError, match="less than one iteration"):
        train(settings("ra", total_steps=100), tmp_path / "run", progress="none")
    assert not (tmp_path / "run").exists()
    train(settings("ra"), tmp_path / "run", progress="none")  # the same folder works afterwards


def test_random_task_selection_draws_the_tasks_as_meta_morl_and_fits_no_model(monkeypatch):
    import pgmm.algorithms.pg_meta_morl as module

    def no_selection(*args, **kwargs):
        raise AssertionError("Algorithm 4 ran")

    monkeypatch.setattr(module, "select_tasks", no_selection)
    cfg = PGMetaMORLConfig(num_tasks=3, augment_preferences=0, task_selection="random")
    run = RunConfig(env_id="mo-ToyPointMass-v0", total_steps=10_000)
    bench, twin = Workbench(run, TINY_PPO), Workbench(run, TINY_PPO)
    learner = module.PGMetaMORL(bench, cfg)
    np.testing.assert_array_equal(learner.preferences, mo_metrics.uniform_weights(2, 3))
    for _ in range(3):
        learner.iterate()
        # uniform on the simplex from the run's stream, the draws Meta-MORL makes
        expected = mo_metrics.random_weights(2, 3, rng=twin.rng)
        np.testing.assert_array_equal(learner.preferences, expected)
    assert len(learner.archive) >= 1
    bench.close()
    twin.close()
