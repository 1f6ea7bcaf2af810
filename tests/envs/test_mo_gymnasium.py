"""MO-Gymnasium's wrappers work on all seven envs unchanged (MO-Gymnasium is a test-only
dependency): its single-env wrappers on ``gymnasium.make``, its vector wrappers on
``MOSyncVectorEnv`` of our single envs and on our batched vector env."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from mo_gymnasium.wrappers import LinearReward, MONormalizeReward, MORecordEpisodeStatistics
from mo_gymnasium.wrappers.vector import MORecordEpisodeStatistics as VectorStatistics
from mo_gymnasium.wrappers.vector import MOSyncVectorEnv

import mo_mujoco_envs

ENV_IDS = list(mo_mujoco_envs.ENV_IDS)
EPISODE = 5  # a short time limit, so that every env ends episodes within the test


def actions_for(space, steps, seed=0):
    return np.random.default_rng(seed).uniform(space.low, space.high, (steps, *space.shape))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_linear_reward(env_id):
    env = gymnasium.make(env_id)
    weight = np.linspace(1.0, 2.0, env.unwrapped.reward_dim)
    scalar = LinearReward(env, weight=weight)
    scalar.reset(seed=0)
    for action in actions_for(env.action_space, 4):
        _, reward, _, _, info = scalar.step(action)
        assert np.ndim(reward) == 0
        assert info["vector_reward"].shape == (env.unwrapped.reward_dim,)
        assert reward == pytest.approx(float(weight @ info["vector_reward"]), rel=1e-12)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_record_episode_statistics(env_id):
    env = MORecordEpisodeStatistics(gymnasium.make(env_id, max_episode_steps=EPISODE), gamma=0.9)
    env.reset(seed=0)
    rewards, info = [], {}
    for action in actions_for(env.action_space, 2 * EPISODE):
        _, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        if terminated or truncated:
            episode = info["episode"]
            assert episode["l"] == len(rewards)
            np.testing.assert_allclose(episode["r"], np.sum(rewards, axis=0), rtol=1e-5)
            discounts = 0.9 ** np.arange(len(rewards))
            np.testing.assert_allclose(episode["dr"], discounts @ np.array(rewards), rtol=1e-5)
            env.reset()
            rewards = []
    assert env.episode_count >= 1


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_normalize_each_objective(env_id):
    # Normalising objective i rescales that entry alone, in the wrapper's own copy: our env
    # returns a fresh reward array every step, so the in-place write of the wrapper cannot
    # reach the env's state.
    m = gymnasium.make(env_id).unwrapped.reward_dim
    for idx in range(m):
        raw = gymnasium.make(env_id)
        normalized = MONormalizeReward(gymnasium.make(env_id), idx=idx)
        raw.reset(seed=0)
        normalized.reset(seed=0)
        for action in actions_for(raw.action_space, 4):
            _, expected, *_, info = raw.step(action)
            _, reward, *_ = normalized.step(action)
            assert reward.shape == (m,)
            assert np.isfinite(reward).all()
            others = np.arange(m) != idx
            np.testing.assert_array_equal(reward[others], expected[others])
            terms = raw.unwrapped.reward_terms[raw.unwrapped.reward_names()[idx]]
            assert sum(info[t] for t in terms) == pytest.approx(expected[idx], rel=1e-12)
        assert reward[idx] != expected[idx]  # the statistics have moved away from 1


def run_vector(envs, actions):
    """Steps ``envs`` (wrapped in MO-Gymnasium's vector statistics) and checks every finished
    episode's statistics against the rewards it returned; returns all rewards."""
    stats = VectorStatistics(envs, gamma=1.0)
    stats.reset(seed=0)
    n = envs.num_envs
    m = envs.reward_space.shape[0]  # one env's, in MO-Gymnasium's vector envs and ours
    totals, lengths, finished, history = np.zeros((n, m)), np.zeros(n, int), 0, []
    starting = np.zeros(n, dtype=bool)  # NEXT_STEP autoreset: this step only resets
    for action in actions:
        _, rewards, terminated, truncated, info = stats.step(action)
        history.append(rewards)
        totals[~starting] += rewards[~starting]
        lengths[~starting] += 1
        done = terminated | truncated
        if done.any():
            rows = np.flatnonzero(done)
            assert info["_episode"][rows].all()
            np.testing.assert_allclose(info["episode"]["r"][rows], totals[rows], rtol=1e-5)
            np.testing.assert_array_equal(info["episode"]["l"][rows], lengths[rows])
            totals[rows], lengths[rows], finished = 0.0, 0, finished + len(rows)
        starting = done
    assert finished >= n
    return np.array(history)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_wrappers_on_sync_and_batched_envs(env_id):
    n = 2
    sync = MOSyncVectorEnv(
        [lambda: gymnasium.make(env_id, max_episode_steps=EPISODE) for _ in range(n)]
    )
    batched = gymnasium.make_vec(env_id, num_envs=n, max_episode_steps=EPISODE)
    actions = actions_for(batched.action_space, 2 * EPISODE + 2)
    sync_rewards = run_vector(sync, actions)
    batched_rewards = run_vector(batched, actions)
    # MOSyncVectorEnv keeps rewards in float32; the batched env matches its single envs
    # bit for bit in float64, so the two agree exactly once rounded alike.
    assert sync_rewards.dtype == np.float32
    np.testing.assert_array_equal(sync_rewards, batched_rewards.astype(np.float32))
    sync.close()
    batched.close()
