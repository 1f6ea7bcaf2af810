"""RolloutCollector: layout, SAME_STEP episode ends, normalisers and reward scaling."""

import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode

from pgmm.config import PPOConfig
from pgmm.nets import StackedPolicy
from pgmm.normalization import merge_moments_
from pgmm.rollout import RolloutCollector
from tests.algo.reference import scale_rewards_
from tests.algo.toy_env import make_toy_vector_env


def test_shapes_dtypes_and_step_count():
    k, e, t = 2, 3, 7
    collector = RolloutCollector(
        make_toy_vector_env(k * e, reward_dim=3), k, config=PPOConfig(gamma=0.99), seed=0
    )
    policy = StackedPolicy(k, 3, 2, 3, generator=torch.Generator().manual_seed(0))
    r = collector.collect(policy, t)
    assert r.obs.shape == (k, t, e, 3)
    assert r.final_obs.shape == (k, t, e, 3)
    assert r.actions.shape == (k, t, e, 2)
    assert r.actions.dtype == np.float32
    assert r.log_prob.shape == (k, t, e)
    assert r.values.shape == (k, t, e, 3)
    assert r.rewards.shape == r.raw_rewards.shape == (k, t, e, 3)
    assert r.terminated.dtype == r.truncated.dtype == bool
    assert r.last_obs.shape == (k, e, 3)
    assert r.num_steps == k * t * e == 42
    assert (r.num_policies, r.rollout_length, r.envs_per_policy) == (k, t, e)


def test_env_i_belongs_to_policy_i_div_e_and_the_env_clips_actions(constant_policy):
    # policy 0 pushes +x (mean 3, clipped to 1 by the toy env), policy 1 pushes −x
    collector = RolloutCollector(
        make_toy_vector_env(4, seed=0), 2, config=PPOConfig(gamma=0.99), seed=0
    )
    r = collector.collect(constant_policy([[3.0, 0.0], [-1.0, 0.0]]), 5)
    np.testing.assert_allclose(r.actions[0, ..., 0], 3.0)  # stored unclipped
    dx = r.last_obs[..., 0] - r.obs[:, 0, :, 0]
    np.testing.assert_allclose(dx, [[0.5, 0.5], [-0.5, -0.5]], atol=1e-6)  # 5 steps of 0.1


def test_truncation_keeps_the_final_observation(constant_policy):
    collector = RolloutCollector(
        make_toy_vector_env(2, max_episode_steps=5, seed=0), 1, config=PPOConfig(gamma=0.99), seed=0
    )
    r = collector.collect(constant_policy([[0.0, 1.0]]), 12)
    truncated_steps = np.flatnonzero(r.truncated[0, :, 0])
    np.testing.assert_array_equal(truncated_steps, [4, 9])
    assert not r.terminated.any()
    for t in truncated_steps:
        assert r.final_obs[0, t, 0, 2] == 1.0  # time feature of the episode's last observation
        np.testing.assert_allclose(r.final_obs[0, t, 0, 1] - r.obs[0, t, 0, 1], 0.1, atol=1e-9)
        assert r.obs[0, t + 1, 0, 2] == 0.0  # the next step starts a new episode
    assert np.all(r.final_obs[0, [0, 1, 2, 3, 5]] == 0.0)


def test_next_values_bootstrap_truncations_and_not_terminations():
    env = make_toy_vector_env(4, max_episode_steps=5, arena=0.3, seed=2)
    collector = RolloutCollector(env, 2, config=PPOConfig(), seed=2)
    policy = StackedPolicy(2, 3, 2, 2, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        policy.actor_b2[0, 0, 0] = 2.0  # policy 0 leaves the arena, policy 1 meets time limits
    r = collector.collect(policy, 16, update_normalizers=False)  # a fixed critic
    assert r.terminated[0].any()
    assert r.truncated[1].any()
    shifted = np.concatenate([r.values[:, 1:], policy.values(r.last_obs)[:, None]], 1)
    running = ~r.dones
    np.testing.assert_allclose(r.next_values[running], shifted[running], rtol=1e-6)
    final = np.stack([policy.values(r.final_obs[:, t]) for t in range(16)], axis=1)
    np.testing.assert_allclose(r.next_values[r.truncated], final[r.truncated], rtol=1e-6)
    assert np.all(r.next_values[r.terminated] == 0.0)


def test_termination_and_episode_returns(constant_policy):
    # arena 0.25: pushing +0.1 per step from |x| ≤ 0.1 leaves it within 2 to 4 steps
    collector = RolloutCollector(
        make_toy_vector_env(1, arena=0.25, seed=0), 1, config=PPOConfig(gamma=0.99), seed=0
    )
    r = collector.collect(constant_policy([[1.0, 0.0]]), 12)
    ends = np.flatnonzero(r.terminated[0, :, 0])
    assert len(ends) >= 3
    assert not r.truncated.any()
    assert np.all(r.final_obs[0, ends, 0, 0] > 0.25)
    # each episode started inside the rollout: its return is the sum of its raw rewards
    starts = np.concatenate([[0], ends[:-1] + 1])
    expected = [r.raw_rewards[0, a : b + 1, 0].sum(0) for a, b in zip(starts, ends, strict=True)]
    np.testing.assert_allclose(r.episode_returns[0], expected)
    np.testing.assert_array_equal(r.episode_lengths[0], ends - starts + 1)
    assert set(r.episode_lengths[0]) <= {2, 3, 4}


def test_rewards_are_scaled_like_the_reference_scaler_and_moments_update():
    k, e, t = 2, 2, 9
    collector = RolloutCollector(
        make_toy_vector_env(k * e, max_episode_steps=4, seed=1),
        k,
        config=PPOConfig(gamma=0.9),
        seed=1,
    )
    policy = StackedPolicy(k, 3, 2, 2, generator=torch.Generator().manual_seed(1))
    r = collector.collect(policy, t)
    mean, var, count = np.zeros((k, 2)), np.ones((k, 2)), np.full(k, 1e-4)
    returns = np.zeros((k, e, 2))
    for step in range(t):
        done = r.terminated[:, step] | r.truncated[:, step]
        scaled = scale_rewards_(
            r.raw_rewards[:, step], returns, done, mean, var, count, gamma=0.9, clip=10.0
        )
        np.testing.assert_allclose(r.rewards[:, step], scaled, rtol=1e-6)
    np.testing.assert_allclose(policy.ret_var.numpy(), var)
    np.testing.assert_allclose(policy.ret_count.numpy(), count)
    # observation moments absorbed exactly the observations acted on
    np.testing.assert_allclose(policy.obs_count.numpy(), t * e + 1e-4)
    flat = r.obs.reshape(k, t * e, 3)
    np.testing.assert_allclose(policy.obs_mean.numpy(), flat.mean(1), rtol=1e-3, atol=1e-4)


def test_no_normaliser_updates_and_no_scaling():
    collector = RolloutCollector(
        make_toy_vector_env(2, seed=0), 1, config=PPOConfig(gamma=0.9, scale_rewards=False), seed=0
    )
    policy = StackedPolicy(1, 3, 2, 2)
    before = {name: buf.clone() for name, buf in policy.named_buffers()}
    r = collector.collect(policy, 6, update_normalizers=False)
    for name, buf in policy.named_buffers():
        torch.testing.assert_close(buf, before[name])
    np.testing.assert_allclose(r.rewards, r.raw_rewards, rtol=1e-6)


def test_episodes_carry_over_between_calls_and_stacks_can_change(constant_policy):
    collector = RolloutCollector(
        make_toy_vector_env(2, max_episode_steps=6, seed=0), 1, config=PPOConfig(gamma=0.9), seed=0
    )
    first = collector.collect(constant_policy([[0.0, 1.0]]), 4)
    second = collector.collect(constant_policy([[1.0, 0.0]]), 4)
    np.testing.assert_array_equal(second.obs[:, 0], first.last_obs)
    assert second.truncated[0, 1].all()  # step 6 of the episode
    assert list(second.episode_lengths[0]) == [6, 6]
    assert len(first.episode_returns[0]) == 0


def test_same_seeds_same_rollouts():
    def run():
        collector = RolloutCollector(
            make_toy_vector_env(4, seed=3), 2, config=PPOConfig(gamma=0.9), seed=3
        )
        policy = StackedPolicy(2, 3, 2, 2, generator=torch.Generator().manual_seed(3))
        return collector.collect(policy, 20)

    a, b = run(), run()
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.rewards, b.rewards)


def test_rollout_select_and_replicate():
    collector = RolloutCollector(
        make_toy_vector_env(4, seed=0), 2, config=PPOConfig(gamma=0.9), seed=0
    )
    r = collector.collect(StackedPolicy(2, 3, 2, 2), 11)
    rep = r.replicate(3)
    assert rep.num_policies == 6
    assert rep.num_steps == r.num_steps
    np.testing.assert_array_equal(rep.obs[4], r.obs[1])
    assert len(rep.episode_returns) == 6
    np.testing.assert_array_equal(r.select([1]).actions[0], r.actions[1])


class _ObjectFinalObs:
    """The toy env with ``info["final_obs"]`` as gymnasium's ``SyncVectorEnv`` gives it: an
    object array holding None where no episode ended; ``drop=True`` leaves it out."""

    def __init__(self, env, *, drop: bool = False):
        self._env, self._drop = env, drop

    def __getattr__(self, name):
        return getattr(self._env, name)

    def step(self, actions):
        obs, rewards, terminated, truncated, info = self._env.step(actions)
        if "final_obs" in info:
            dense = info.pop("final_obs")
            if not self._drop:
                info["final_obs"] = np.full(len(dense), None, dtype=object)
                for i in np.flatnonzero(info["_final_obs"]):
                    info["final_obs"][i] = dense[i].copy()
        return obs, rewards, terminated, truncated, info


def test_gymnasium_object_array_final_obs():
    def collect(env):
        policy = StackedPolicy(2, 3, 2, 2, generator=torch.Generator().manual_seed(0))
        return RolloutCollector(env, 2, config=PPOConfig(), seed=0).collect(policy, 30)

    def toy():
        return make_toy_vector_env(4, seed=0, max_episode_steps=7)

    dense, objects = collect(toy()), collect(_ObjectFinalObs(toy()))
    assert dense.truncated.any()  # episodes ended inside the rollout
    np.testing.assert_array_equal(objects.final_obs, dense.final_obs)
    np.testing.assert_array_equal(objects.next_values, dense.next_values)
    with pytest.raises(RuntimeError, match="SAME_STEP"):
        collect(_ObjectFinalObs(toy(), drop=True))


def test_bad_arguments_are_named():
    env = make_toy_vector_env(4)
    with pytest.raises(ValueError, match="divisible"):
        RolloutCollector(env, 3, config=PPOConfig(gamma=0.9))
    collector = RolloutCollector(env, 2, config=PPOConfig(gamma=0.9))
    with pytest.raises(ValueError, match="policy"):
        collector.collect(StackedPolicy(1, 3, 2, 2), 5)
    with pytest.raises(ValueError, match="policy"):
        collector.collect(StackedPolicy(2, 4, 2, 2), 5)
    with pytest.raises(ValueError, match="num_steps_per_env"):
        collector.collect(StackedPolicy(2, 3, 2, 2), 0)
    env.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}
    with pytest.raises(ValueError, match="SAME_STEP"):
        RolloutCollector(env, 2, config=PPOConfig(gamma=0.9))


def _reference_collect(collector, policy, t_len, rng):
    """The collector's loop written step by step with StackedPolicy.act, merge_moments_ and the
    reference's scale_rewards_ (the oracle of its batched bookkeeping)."""
    k, e, env = collector.num_policies, collector.envs_per_policy, collector.env
    n, d, m = env.num_envs, collector.obs_dim, collector.reward_dim
    obs = collector._obs.copy()
    discounted = np.zeros((k, e, m))
    out = {name: [] for name in ("obs", "actions", "log_prob", "values", "rewards", "final")}
    for _ in range(t_len):
        out["obs"].append(obs.reshape(k, e, d).copy())
        merge_moments_(
            policy.obs_mean.numpy(),
            policy.obs_var.numpy(),
            policy.obs_count.numpy(),
            obs.reshape(k, e, d),
        )
        act, logp, value = policy.act(obs.reshape(k, e, d), rng=rng)
        next_obs, reward, term, trunc, info = env.step(act.reshape(n, -1))
        done = (term | trunc).reshape(k, e)
        scaled = scale_rewards_(
            reward.reshape(k, e, m),
            discounted,
            done,
            policy.ret_mean.numpy(),
            policy.ret_var.numpy(),
            policy.ret_count.numpy(),
            gamma=collector.gamma,
            clip=collector.reward_clip,
        )
        final = np.zeros((k, e, m), np.float32)
        if (trunc & ~term).any():
            final_obs = np.where(done.reshape(n, 1), info["final_obs"], 0.0).reshape(k, e, d)
            v = policy.values(final_obs)
            final = np.where((trunc & ~term).reshape(k, e, 1), v, 0.0)
        values_ = (None, act, logp, value, scaled.astype(np.float32), final)
        for name, value_ in zip(out, values_, strict=True):
            if value_ is not None:
                out[name].append(value_)
        obs = next_obs
    return {name: np.stack(v, axis=1) for name, v in out.items()}


def test_collect_equals_the_step_by_step_reference_bit_for_bit():
    # terminations (small arena), truncations (short episodes) and out-of-box actions
    k, e, t_len = 3, 2, 40
    config = PPOConfig(gamma=0.9, reward_clip=0.5)
    policies = [
        StackedPolicy(k, 3, 2, 2, init_log_std=0.7, generator=torch.Generator().manual_seed(2))
        for _ in "ab"
    ]
    envs = [make_toy_vector_env(k * e, arena=0.25, max_episode_steps=12, seed=1) for _ in "ab"]
    collector = RolloutCollector(envs[0], k, config=config, seed=3)
    r = collector.collect(policies[0], t_len)
    reference = RolloutCollector(envs[1], k, config=config, seed=3)  # resets the env alike
    expected = _reference_collect(reference, policies[1], t_len, np.random.default_rng([3, 0x5EED]))
    assert r.terminated.any()
    assert r.truncated.any()
    assert (np.abs(r.actions) > 1).any()
    for name, value in (
        ("obs", r.obs),
        ("actions", r.actions),
        ("log_prob", r.log_prob),
        ("values", r.values),
        ("rewards", r.rewards),
    ):
        np.testing.assert_array_equal(value, expected[name], err_msg=name)
    np.testing.assert_array_equal(
        np.where(r.truncated[..., None], r.next_values, 0.0), expected["final"]
    )
    for name in ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count"):
        np.testing.assert_array_equal(
            getattr(policies[0], name).numpy(), getattr(policies[1], name).numpy(), err_msg=name
        )


def _box_policy(env, value):
    """A deterministic-enough policy whose every action component is ``value``."""
    d, a = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    policy = StackedPolicy(1, d, a, 2, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        policy.actor_w2.zero_()
        policy.actor_b2.fill_(value)
        policy.log_std.fill_(-20.0)
    return policy


@pytest.mark.parametrize(
    ("env_id", "expected_energy"),
    [
        # Humanoid (PGMORL): 3 + 3 − 4·Σa² with the raw action 2.0 on 17 dimensions
        ("mo-Humanoid-v2", 6.0 - 4.0 * 17 * 4.0),
        # HalfCheetah clips to the box first: 4 + 1 − Σ1² over 6 dimensions
        ("mo-HalfCheetah-v2", 5.0 - 6.0),
    ],
)
def test_the_env_decides_whether_actions_are_clipped(env_id, expected_energy):
    import gymnasium

    import mo_mujoco_envs  # noqa: F401

    env = gymnasium.make_vec(
        env_id,
        num_envs=1,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    collector = RolloutCollector(env, 1, config=PPOConfig(), seed=0)
    r = collector.collect(_box_policy(env, 2.0), 3)
    np.testing.assert_array_equal(r.actions, 2.0)  # stored as sampled
    np.testing.assert_array_equal(r.raw_rewards[..., 1], expected_energy)
    collector.close()
