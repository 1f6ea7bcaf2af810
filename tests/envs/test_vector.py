"""The batched vector env: VectorEnv API, and step-for-step equality with N single envs."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import mo_mujoco_envs
from mo_mujoco_envs import MOHopperV3Env, MOMujocoVectorEnv

MODES = [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP]


def reference(env_id, n, seed, actions, mode, max_episode_steps, **kwargs):
    """N single envs from gymnasium.make, seeded seed + i, autoreset by hand as gymnasium does.

    Yields, per step, a list of (obs, reward, terminated, truncated, info, final_obs) per env,
    where info is None for a NEXT_STEP reset and final_obs is None unless SAME_STEP reset.
    """
    envs = [gymnasium.make(env_id, max_episode_steps=max_episode_steps, **kwargs) for _ in range(n)]
    first = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(envs)])
    steps, done = [], [False] * n
    for action in actions:
        row = []
        for i, env in enumerate(envs):
            if mode is AutoresetMode.NEXT_STEP and done[i]:
                obs, _ = env.reset()
                reward, terminated, truncated = np.zeros(env.unwrapped.reward_dim), False, False
                info, final = None, None
            else:
                obs, reward, terminated, truncated, info = env.step(action[i])
                final = None
                if mode is AutoresetMode.SAME_STEP and (terminated or truncated):
                    final, (obs, _) = obs, env.reset()
            done[i] = terminated or truncated
            row.append((obs, reward, terminated, truncated, info, final))
        steps.append(row)
    return first, steps


def assert_matches_single_envs(env_id, mode, n, steps, max_episode_steps, seed=11, **kwargs):
    envs = gymnasium.make_vec(
        env_id, num_envs=n, autoreset_mode=mode, max_episode_steps=max_episode_steps, **kwargs
    )
    space = envs.single_action_space
    rng = np.random.default_rng(seed)
    actions = rng.uniform(space.low, space.high, size=(steps, n, *space.shape))
    first, expected = reference(env_id, n, seed, actions, mode, max_episode_steps, **kwargs)
    obs, _ = envs.reset(seed=seed)
    np.testing.assert_array_equal(obs, first)
    ends = {"terminated": 0, "truncated": 0}
    for action, row in zip(actions, expected, strict=True):
        obs, reward, terminated, truncated, info = envs.step(action)
        np.testing.assert_array_equal(obs, np.stack([r[0] for r in row]))
        np.testing.assert_array_equal(reward, np.stack([r[1] for r in row]))
        np.testing.assert_array_equal(terminated, [r[2] for r in row])
        np.testing.assert_array_equal(truncated, [r[3] for r in row])
        for i, (*_, single_info, final) in enumerate(row):
            if single_info is not None:
                assert {k: info[k][i] for k in single_info} == single_info
            else:  # a NEXT_STEP reset: zero reward terms
                terms = {t for ts in envs.env_class.reward_terms.values() for t in ts}
                assert all(info[t][i] == 0 for t in terms)
            if mode is AutoresetMode.SAME_STEP:
                assert info["_final_obs"][i] == (final is not None)
                if final is not None:
                    np.testing.assert_array_equal(info["final_obs"][i], final)
        ends["terminated"] += int(terminated.sum())
        ends["truncated"] += int(truncated.sum())
    envs.close()
    return ends


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", mo_mujoco_envs.ENV_IDS)
def test_matches_single_envs_across_truncations(env_id, mode):
    n = 2 if env_id == "mo-Humanoid-v2" else 3
    ends = assert_matches_single_envs(env_id, mode, n, steps=30, max_episode_steps=12)
    assert ends["truncated"] >= n


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(("env_id", "steps"), [("mo-Humanoid-v2", 40), ("mo-Hopper-v3", 130)])
def test_matches_single_envs_across_terminations(env_id, steps, mode):
    ends = assert_matches_single_envs(env_id, mode, 2, steps=steps, max_episode_steps=None)
    assert ends["terminated"] >= 2
    assert ends["truncated"] == 0


@pytest.mark.parametrize("contact_forces", [True, False])
def test_humanoid_contact_forces_option_matches_single_envs(contact_forces):
    ends = assert_matches_single_envs(
        "mo-Humanoid-v2",
        AutoresetMode.NEXT_STEP,
        2,
        steps=40,
        max_episode_steps=None,
        contact_forces=contact_forces,
    )
    assert ends["terminated"] >= 2  # the humanoid fell: its feet and body touched the floor
    envs = gymnasium.make_vec("mo-Humanoid-v2", num_envs=2, contact_forces=contact_forces)
    assert envs.env_options == {"contact_forces": contact_forces}
    obs, _ = envs.reset(seed=0)
    for _ in range(10):
        obs, *_ = envs.step(np.zeros((2, 17)))
    assert bool((obs[:, -84:] != 0).any()) is contact_forces


def test_clip_actions_attribute_and_behaviour():
    for env_class, clips in ((MOHopperV3Env, True), (mo_mujoco_envs.MOHumanoidEnv, False)):
        envs = MOMujocoVectorEnv(env_class, 2)
        assert envs.clip_actions is clips is env_class.clip_actions
        envs.reset(seed=0)
        big = 10.0 * np.ones(envs.action_space.shape)
        *_, info = envs.step(big)
        a = big[0] if not clips else envs.single_action_space.high.astype(np.float64)
        scale = {MOHopperV3Env: -1.0, mo_mujoco_envs.MOHumanoidEnv: -4.0}[env_class]
        np.testing.assert_array_equal(info["reward_ctrl"], scale * a @ a)


def test_make_vec_returns_the_batched_env():
    for kwargs in ({}, {"vectorization_mode": "vector_entry_point"}):
        envs = gymnasium.make_vec("mo-HalfCheetah-v2", num_envs=4, **kwargs)
        assert type(envs) is MOMujocoVectorEnv
        assert isinstance(envs, gymnasium.vector.VectorEnv)
    assert envs.spec.id == "mo-HalfCheetah-v2"
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert envs.max_episode_steps == 500
    assert envs.num_threads == 2
    envs = gymnasium.make_vec(
        "mo-Humanoid-v2",
        num_envs=2,
        autoreset_mode="SameStep",
        num_threads=1,
        max_episode_steps=7,
        reset_noise_scale=0.0,
    )
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert (envs.num_threads, envs.max_episode_steps, envs.reset_noise_scale) == (1, 7, 0.0)


def test_spaces_and_attributes():
    envs = MOMujocoVectorEnv(MOHopperV3Env, 5)
    assert envs.num_envs == 5
    assert envs.reward_dim == 3
    assert envs.single_observation_space.shape == (11,)
    assert envs.observation_space.shape == (5, 11)
    assert envs.single_action_space == gymnasium.make("mo-Hopper-v3").action_space
    assert envs.action_space.shape == (5, 3)
    assert envs.single_reward_space == MOHopperV3Env.make_reward_space()
    assert envs.reward_space == envs.single_reward_space  # MO-Gymnasium's convention
    obs, info = envs.reset(seed=0)
    assert obs.dtype == np.float64
    assert envs.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert reward.dtype == np.float64
    assert reward.flags.c_contiguous
    assert reward.shape == (5, 3)
    assert all(envs.single_reward_space.contains(r) for r in reward)
    assert terminated.dtype == bool
    assert truncated.dtype == bool
    assert all(value.shape == (5,) for value in info.values())
    for i, names in enumerate(MOHopperV3Env.reward_terms.values()):
        total = info[names[0]]
        for name in names[1:]:
            total = total + info[name]
        np.testing.assert_array_equal(total, reward[:, i])


def test_same_step_final_obs_is_dense():
    envs = MOMujocoVectorEnv(
        MOHopperV3Env, 3, autoreset_mode=AutoresetMode.SAME_STEP, max_episode_steps=2
    )
    envs.reset(seed=0)
    *_, info = envs.step(np.zeros((3, 3)))
    assert info["final_obs"].shape == (3, 11)
    assert not info["_final_obs"].any()
    obs, _, _, truncated, info = envs.step(np.zeros((3, 3)))
    assert truncated.all()
    assert info["_final_obs"].all()
    assert info["final_obs"].dtype == np.float64
    first, _ = envs.reset(seed=0)
    np.testing.assert_array_equal(obs, first)  # the rows start the next episodes
    assert not np.array_equal(info["final_obs"], obs)


def test_seeding():
    envs = MOMujocoVectorEnv(mo_mujoco_envs.MOHumanoidEnv, 3)
    a, _ = envs.reset(seed=5)
    b, _ = envs.reset(seed=[5, 6, 7])
    np.testing.assert_array_equal(a, b)
    single, _ = gymnasium.make("mo-Humanoid-v2").reset(seed=6)
    np.testing.assert_array_equal(a[1], single)
    c, _ = envs.reset()  # continues each env's generator
    assert not np.array_equal(a, c)
    d, _ = envs.reset(seed=[5, None, 7])
    np.testing.assert_array_equal(d[[0, 2]], a[[0, 2]])
    with pytest.raises(
        ValueError, match=r"seed: expected an int or a list of 3 seeds, got \[1, 2\]"
    ):
        envs.reset(seed=[1, 2])


def test_thread_count_does_not_change_results():
    results = []
    for threads in (1, 2):
        envs = MOMujocoVectorEnv(MOHopperV3Env, 4, num_threads=threads, reset_noise_scale=0.05)
        envs.reset(seed=0)
        actions = np.random.default_rng(0).uniform(-2, 2, size=(20, 4, 3))
        results.append([envs.step(a)[0] for a in actions])
    np.testing.assert_array_equal(results[0], results[1])


def test_bad_arguments_raise():
    envs = MOMujocoVectorEnv(MOHopperV3Env, 2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions: expected shape \(2, 3\), got \(3,\)"):
        envs.step(np.zeros(3))
    with pytest.raises(
        ValueError, match=r"actions: expected finite values, got non-finite rows \[1\]"
    ):
        envs.step([[0, 0, 0], [0, np.nan, 0]])
    for kwargs, message in [
        ({"num_envs": 0}, "num_envs: expected a positive integer, got 0"),
        ({"num_threads": 0}, "num_threads: expected a positive integer, got 0"),
        ({"max_episode_steps": 1.5}, "max_episode_steps: expected a positive integer, got 1.5"),
        (
            {"autoreset_mode": AutoresetMode.DISABLED},
            "autoreset_mode: expected AutoresetMode.NEXT_STEP",
        ),
        ({"autoreset_mode": "sometimes"}, "autoreset_mode: expected AutoresetMode.NEXT_STEP"),
        ({"reset_noise_scale": -1.0}, "reset_noise_scale: expected a finite number >= 0, got -1.0"),
    ]:
        with pytest.raises(ValueError, match=message):
            MOMujocoVectorEnv(MOHopperV3Env, **{"num_envs": 2, **kwargs})
    with pytest.raises(ValueError, match="env_class: expected a subclass of MOMujocoEnv, got"):
        MOMujocoVectorEnv(gymnasium.Env, 2)
