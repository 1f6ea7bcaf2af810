"""evaluate: objective vectors from complete episodes, honest step counts."""

import numpy as np
import pytest
import torch

from pgmm.evaluation import evaluate
from pgmm.nets import StackedPolicy
from tests.algo.toy_env import make_toy_vector_env


def test_episodes_of_different_lengths_are_counted_exactly(constant_policy):
    # policy 0 leaves the small arena after 2 to 4 steps; policy 1 stands still until the
    # 7-step time limit. 3 episodes per policy on 2 envs each: env 0 runs 2, env 1 runs 1.
    env = make_toy_vector_env(4, arena=0.25, max_episode_steps=7, seed=0)
    policy = constant_policy([[1.0, 0.0], [0.0, 0.0]])
    result = evaluate(env, policy, episodes_per_policy=3, seed=0)
    assert result.episode_returns.shape == (2, 3, 2)
    assert result.episode_lengths.shape == (2, 3)
    assert set(result.episode_lengths[0]) <= {2, 3, 4}
    np.testing.assert_array_equal(result.episode_lengths[1], [7, 7, 7])
    assert result.num_steps == result.episode_lengths.sum()
    np.testing.assert_allclose(result.episode_returns[1], 0.0)  # standing still: no progress
    assert np.all(result.episode_returns[0, :, 0] > 0)  # moving towards target 0 at (1, 0)
    np.testing.assert_allclose(result.objectives, result.episode_returns.mean(axis=1))


def test_returns_are_raw_undiscounted_sums(constant_policy):
    # from (x0, y0), 7 steps of +0.1 in x: return_i = d_i(start) − d_i(end)
    env = make_toy_vector_env(1, max_episode_steps=7, seed=4)
    start = env.reset(seed=4)[0][0, :2]
    end = start + np.array([0.7, 0.0])
    targets = env.targets
    expected = np.linalg.norm(start - targets, axis=1) - np.linalg.norm(end - targets, axis=1)
    result = evaluate(env, constant_policy([[1.0, 0.0]]), seed=4)
    np.testing.assert_allclose(result.objectives[0], expected, atol=1e-9)
    assert result.num_steps == 7


def test_evaluation_leaves_normalisers_alone_and_is_reproducible():
    policy = StackedPolicy(2, 3, 2, 2, generator=torch.Generator().manual_seed(0))
    policy.update_obs_normalizer(np.random.default_rng(0).normal(size=(2, 10, 3)))
    before = {name: buf.clone() for name, buf in policy.named_buffers()}
    env = make_toy_vector_env(4)
    a = evaluate(env, policy, episodes_per_policy=2, seed=7)
    b = evaluate(env, policy, episodes_per_policy=2, seed=7)
    for name, buf in policy.named_buffers():
        torch.testing.assert_close(buf, before[name])
    np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
    c = evaluate(
        env,
        policy,
        episodes_per_policy=2,
        seed=7,
        deterministic=False,
        rng=np.random.default_rng(0),
    )
    assert not np.array_equal(a.episode_returns, c.episode_returns)


def test_bad_arguments_are_named():
    env = make_toy_vector_env(3)
    with pytest.raises(ValueError, match="divisible"):
        evaluate(env, StackedPolicy(2, 3, 2, 2))
    with pytest.raises(ValueError, match="episodes_per_policy"):
        evaluate(env, StackedPolicy(1, 3, 2, 2), episodes_per_policy=0)


@pytest.mark.parametrize(
    ("env_id", "energy_per_step"),
    [("mo-Humanoid-v2", 6.0 - 4.0 * 17 * 4.0), ("mo-HalfCheetah-v2", 5.0 - 6.0)],
)
def test_evaluation_lets_the_env_decide_about_clipping(env_id, energy_per_step):
    # the Gaussian's mean 2.0 reaches Humanoid as it is (PGMORL), HalfCheetah clips it to 1
    import gymnasium
    from gymnasium.vector import AutoresetMode

    import mo_mujoco_envs  # noqa: F401

    env = gymnasium.make_vec(
        env_id,
        num_envs=1,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        max_episode_steps=20,
    )
    d, a = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    policy = StackedPolicy(1, d, a, 2, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        policy.actor_w2.zero_()
        policy.actor_b2.fill_(2.0)
    result = evaluate(env, policy, seed=0)
    np.testing.assert_array_equal(
        result.episode_returns[..., 1], energy_per_step * result.episode_lengths
    )
    env.close()


@pytest.mark.parametrize("env_id", ["mo-ToyPointMass-v0", "mo-Humanoid-v2"])
def test_evaluate_many_equals_one_evaluate_call_per_stack(env_id):
    # one vector env for all the stacks' episodes, each stack with the seeds its own call would
    # get (Humanoid's resets are noisy, so the seeds matter), the counters advanced alike
    from pgmm.config import PPOConfig, RunConfig
    from pgmm.workbench import Workbench

    run = RunConfig(env_id=env_id, total_steps=10_000, seed=3, eval_episodes=2)
    ppo = PPOConfig(steps_per_task=64, num_envs=2, num_minibatches=2, update_epochs=1)
    together, apart = Workbench(run, ppo), Workbench(run, ppo)
    stacks = [together.new_policy(k) for k in (3, 1, 2)]
    try:
        many = together.evaluate_many(stacks)
        one_by_one = [apart.evaluate(stack) for stack in stacks]
        for a, b in zip(many, one_by_one, strict=True):
            np.testing.assert_array_equal(a, b)
        assert together.counters.evaluations == apart.counters.evaluations == 3
        assert together.counters.eval_steps == apart.counters.eval_steps
    finally:
        together.close()
        apart.close()
