"""MO-Gymnasium's wrappers work on our envs unchanged (MO-Gymnasium is a test-only dependency)."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from mo_gymnasium.wrappers import LinearReward, MONormalizeReward, MORecordEpisodeStatistics

import mo_mujoco_envs  # noqa: F401  (registers the ids)



@pytest.mark.parametrize("env_id", ["mo-Hopper-v3", "mo-Ant-v2"])
def test_linear_reward(env_id):
    env = gymnasium.make(env_id)
    weight = np.linspace(1.0, 2.0, env.unwrapped.reward_dim)
    scalar = LinearReward(env, weight=weight)
    scalar.reset(seed=0)
    _, reward, _, _, info = scalar.step(scalar.action_space.sample())
    assert np.ndim(reward) == 0
    assert reward == pytest.approx(float(weight @ info["vector_reward"]), rel=1e-12)
    assert info["vector_reward"].shape == (env.unwrapped.reward_dim,)


def test_record_episode_statistics():
    env = MORecordEpisodeStatistics(gymnasium.make("mo-Hopper-v3", max_episode_steps=20), gamma=0.9)
    env.reset(seed=0)
    rewards, done, info = [], False, {}
    while not done:
        _, reward, terminated, truncated, info = env.step(np.zeros(3, dtype=np.float32))
        rewards.append(reward)
        done = terminated or truncated
    episode = info["episode"]
    assert episode["l"] == len(rewards) == 20
    np.testing.assert_allclose(episode["r"], np.sum(rewards, axis=0), rtol=1e-5)
    discounts = 0.9 ** np.arange(len(rewards))
    np.testing.assert_allclose(episode["dr"], discounts @ np.array(rewards), rtol=1e-5)


def test_normalize_one_objective():
    env = MONormalizeReward(gymnasium.make("mo-HalfCheetah-v2"), idx=1)
    env.reset(seed=0)
    _, reward, *_ = env.step(env.action_space.sample())
    assert reward.shape == (2,)
    assert np.isfinite(reward).all()


def test_vector_record_episode_statistics_on_the_batched_env():
    from mo_gymnasium.wrappers.vector import MORecordEpisodeStatistics as VectorStatistics

    envs = VectorStatistics(
        gymnasium.make_vec("mo-HalfCheetah-v2", num_envs=3, max_episode_steps=10), gamma=1.0
    )
    envs.reset(seed=0)
    total = np.zeros((3, 2))
    info = {}
    for _ in range(10):
        _, reward, _, _, info = envs.step(np.zeros((3, 6), dtype=np.float32))
        total += reward
    assert "episode" in info
    np.testing.assert_allclose(np.stack(info["episode"]["r"]), total, rtol=1e-5)
    envs.close()
