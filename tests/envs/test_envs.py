"""The seven single environments: registration, spaces, API conventions, errors, rendering."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mo_mujoco_envs

# id: (obs dim, action dim, objectives, max episode steps), as in the paper's Section V.A
TABLE = {
    "mo-HalfCheetah-v2": (17, 6, 2, 500),
    "mo-Hopper-v2": (11, 3, 2, 500),
    "mo-Hopper-v3": (11, 3, 3, 500),
    "mo-Swimmer-v2": (8, 2, 2, 500),
    "mo-Walker2d-v2": (17, 6, 2, 500),
    "mo-Ant-v2": (27, 8, 2, 500),
    "mo-Humanoid-v2": (376, 17, 2, 1000),
}
ENV_IDS = list(TABLE)


class Scalarised(gymnasium.Wrapper):
    """The mean of the objectives as a float reward, as MO-Gymnasium scalarises for check_env."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, float(np.mean(reward)), terminated, truncated, info


def rollout(env, steps, seed=0):
    """Random-action transitions (reward, info), resetting when an episode ends."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    out = []
    for _ in range(steps):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out.append((reward, info))
        if terminated or truncated:
            env.reset()
    return out


def steps_for(env_id):
    return 30 if env_id == "mo-Humanoid-v2" else 150


def test_ids_are_registered_with_their_time_limits():
    assert tuple(ENV_IDS) == mo_mujoco_envs.ENV_IDS
    for env_id, (*_, max_steps) in TABLE.items():
        spec = gymnasium.spec(env_id)
        assert spec.max_episode_steps == max_steps
        assert spec.vector_entry_point.startswith("mo_mujoco_envs.vector:")
        spec.to_json()  # entry points are strings, so the spec serialises


def test_make_without_import_and_no_warning_for_hopper_v2():
    code = (
        "import warnings\n"
        "import gymnasium\n"
        "filters = list(warnings.filters)\n"
        "env = gymnasium.make('mo_mujoco_envs:mo-Hopper-v2')\n"
        "assert warnings.filters == filters, 'the import changed the warning filters'\n"
        "env3 = gymnasium.make('mo-Hopper-v3')\n"
        "envs = gymnasium.make_vec('mo-Hopper-v2', num_envs=2)\n"
        "print(env.unwrapped.reward_dim, env3.unwrapped.reward_dim, envs.reward_dim)\n"
        "print(gymnasium.spec('mo-Hopper-v3').id, gymnasium.spec('mo-Hopper-v2').version)\n"
    )
    result = subprocess.run(
        [sys.executable, "-W", "error", "-c", code],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
        cwd=os.path.dirname(__file__),
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["2", "3", "2", "mo-Hopper-v3", "2"]
    assert result.stderr == ""


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_dimensions_and_spaces(env_id):
    obs_dim, act_dim, m, _ = TABLE[env_id]
    env = gymnasium.make(env_id)
    assert env.observation_space.shape == (obs_dim,)
    assert env.observation_space.dtype == np.float64
    assert env.action_space.shape == (act_dim,)
    assert env.unwrapped.reward_dim == m
    assert env.unwrapped.reward_space.shape == (m,)
    assert len(env.unwrapped.reward_names()) == m
    obs, info = env.reset(seed=0)
    assert obs.shape == (obs_dim,)
    assert obs.dtype == np.float64
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs.shape == (obs_dim,)
    assert env.observation_space.contains(obs)
    assert reward.shape == (m,)
    assert reward.dtype == np.float64
    assert type(terminated) is bool
    assert type(truncated) is bool
    assert {"x_position", "x_velocity"} <= set(info)


def test_action_bounds():
    hopper = gymnasium.make("mo-Hopper-v3")
    np.testing.assert_array_equal(hopper.action_space.low, [-2, -2, -4])
    np.testing.assert_array_equal(hopper.action_space.high, [2, 2, 4])
    humanoid = gymnasium.make("mo-Humanoid-v2")
    np.testing.assert_allclose(humanoid.action_space.high, 0.4)
    assert gymnasium.make("mo-HalfCheetah-v2").action_space.high.tolist() == [1.0] * 6


# check_env's warnings that are the benchmark's nature rather than defects
INHERENT = (
    "A Box observation space minimum value is -infinity",  # positions are unbounded
    "A Box observation space maximum value is infinity",
    "For Box action spaces, we recommend using a symmetric and normalized space",  # Hopper's ±2/±4
)
VECTOR_REWARD = "The reward returned by `step()` must be a float"


def check_env_warnings(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    return {str(w.message) for w in caught}


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env(env_id):
    env_class = type(gymnasium.make(env_id).unwrapped)
    # The raw env passes, warning that its reward is a vector.
    messages = check_env_warnings(env_class())
    assert any(VECTOR_REWARD in m for m in messages)
    assert all(any(p in m for p in (*INHERENT, VECTOR_REWARD)) for m in messages), messages
    # A scalarisation passes with no warning but the inherent ones (and the one saying that
    # check_env was given a wrapper).
    messages = check_env_warnings(Scalarised(env_class()))
    wrapper_note = "is different from the unwrapped version"
    assert all(any(p in m for p in (*INHERENT, wrapper_note)) for m in messages), messages


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rewards_stay_in_the_reward_space(env_id):
    env = gymnasium.make(env_id)
    space = env.unwrapped.reward_space
    for reward, _ in rollout(env, steps_for(env_id)):
        assert space.contains(reward), reward


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_terms_in_info_add_up_exactly(env_id):
    env = gymnasium.make(env_id)
    terms = env.unwrapped.reward_terms
    assert list(terms) == list(env.unwrapped.reward_names())
    for reward, info in rollout(env, steps_for(env_id) // 3):
        for i, names in enumerate(terms.values()):
            total = info[names[0]]
            for name in names[1:]:
                total = total + info[name]
            assert total == reward[i], (names, total, reward[i])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_seeded_reset_is_deterministic(env_id):
    env = gymnasium.make(env_id)
    obs_a, _ = env.reset(seed=7)
    step_a = env.step(np.full(env.action_space.shape, 0.1, dtype=np.float32))
    obs_b, _ = env.reset(seed=7)
    step_b = env.step(np.full(env.action_space.shape, 0.1, dtype=np.float32))
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(step_a[0], step_b[0])
    np.testing.assert_array_equal(step_a[1], step_b[1])
    obs_c, _ = env.reset(seed=8)
    if env_id == "mo-Humanoid-v2":  # the only noisy reset (±0.01), as in PGMORL
        assert not np.array_equal(obs_a, obs_c)
    else:
        np.testing.assert_array_equal(obs_a, obs_c)


def test_reset_noise_scale_argument():
    quiet = gymnasium.make("mo-Humanoid-v2", reset_noise_scale=0.0).unwrapped
    quiet.reset(seed=0)
    np.testing.assert_array_equal(quiet.data.qpos, quiet.model.qpos0)
    noisy = gymnasium.make("mo-Hopper-v3", reset_noise_scale=0.1).unwrapped
    noisy.reset(seed=0)
    deviation = np.abs(noisy.data.qpos - noisy.model.qpos0)
    assert 0 < deviation.max() <= 0.1
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(
            ValueError, match="reset_noise_scale: expected a finite number >= 0, got"
        ):
            gymnasium.make("mo-Hopper-v3", reset_noise_scale=bad)


@pytest.mark.parametrize("env_id", ["mo-Hopper-v3", "mo-Humanoid-v2"])
def test_pickle_round_trip(env_id):
    env = gymnasium.make(env_id, reset_noise_scale=0.02).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert type(clone) is type(env)
    assert clone.reset_noise_scale == 0.02
    assert clone.observation_space == env.observation_space
    assert clone.reward_space == env.reward_space
    action = np.full(env.action_space.shape, 0.2, dtype=np.float32)
    for e in (env, clone):
        e.reset(seed=3)
    a, b = env.step(action), clone.step(action)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_bad_actions_raise_and_leave_the_state_alone():
    env = gymnasium.make("mo-HalfCheetah-v2")
    env.reset(seed=0)
    data = env.unwrapped.data
    qpos = data.qpos.copy()
    with pytest.raises(ValueError, match=r"action: expected shape \(6,\), got \(5,\)"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="action: expected no NaN, got"):
        env.step([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="action: expected finite values, got"):
        gymnasium.make("mo-Humanoid-v2").unwrapped.step(np.full(17, np.inf))
    np.testing.assert_array_equal(data.qpos, qpos)
    np.testing.assert_array_equal(data.ctrl, 0.0)
    # out-of-bounds actions, infinite ones included, are clipped, as in PGMORL
    env.step([1e300, np.inf, -np.inf, 2, -2, 0.5])
    np.testing.assert_array_equal(data.ctrl, [1, 1, -1, 1, -1, 0.5])


def test_humanoid_actions_are_not_clipped_but_penalised_as_given():
    env = gymnasium.make("mo-Humanoid-v2").unwrapped
    env.reset(seed=0)
    _, reward, *_, info = env.step(np.ones(17))
    assert info["reward_ctrl"] == -4.0 * 17
    assert reward[1] == 3.0 - 4.0 * 17 + 3.0


def test_clip_actions_is_public_on_every_env():
    for env_id in ENV_IDS:
        env = gymnasium.make(env_id).unwrapped
        assert env.clip_actions is type(env).clip_actions is (env_id != "mo-Humanoid-v2")
        envs = gymnasium.make_vec(env_id, num_envs=1)
        assert envs.clip_actions is env.clip_actions
        envs.close()


def test_humanoid_contact_forces_option():
    # PGMORL's MuJoCo 2.0 left cfrc_ext (the last 84 entries) at zero; contact_forces=False
    # gives those zeros and changes nothing else: same dynamics, same other entries.
    real = gymnasium.make("mo-Humanoid-v2")
    zeroed = gymnasium.make("mo-Humanoid-v2", contact_forces=False)
    assert real.unwrapped.contact_forces is True
    assert zeroed.unwrapped.contact_forces is False
    assert zeroed.observation_space == real.observation_space
    assert zeroed.observation_space.shape == (376,)
    obs_real, _ = real.reset(seed=0)
    obs_zeroed, _ = zeroed.reset(seed=0)
    rng = np.random.default_rng(0)
    contacts = 0
    for _ in range(25):
        for obs_r, obs_z in ((obs_real, obs_zeroed),):
            assert obs_z.shape == (376,)
            assert (obs_z[-84:] == 0.0).all()
            assert obs_z[:-84].tobytes() == obs_r[:-84].tobytes()
            contacts += bool(np.abs(obs_r[-84:]).sum() > 0)
        action = rng.uniform(-0.4, 0.4, size=17)
        obs_real, reward_real, *_ = real.step(action)
        obs_zeroed, reward_zeroed, *_ = zeroed.step(action)
        assert reward_zeroed.tobytes() == reward_real.tobytes()
    assert contacts > 0  # the feet touch the floor: the real observation has contact forces
    assert real.unwrapped.data.qpos.tobytes() == zeroed.unwrapped.data.qpos.tobytes()
    clone = pickle.loads(pickle.dumps(zeroed.unwrapped))
    assert clone.contact_forces is False


def test_contact_forces_argument_errors():
    with pytest.raises(ValueError, match="contact_forces: expected a bool, got 'no'"):
        gymnasium.make("mo-Humanoid-v2", contact_forces="no")
    with pytest.raises(ValueError, match="contact_forces: expected a bool, got 0"):
        gymnasium.make_vec("mo-Humanoid-v2", num_envs=2, contact_forces=0)
    for make in (gymnasium.make, lambda env_id, **kw: gymnasium.make_vec(env_id, 2, **kw)):
        with pytest.raises(TypeError, match="unexpected keyword argument 'contact_forces'"):
            make("mo-Hopper-v3", contact_forces=False)


def test_time_limit_truncates():
    env = gymnasium.make("mo-HalfCheetah-v2")
    env.reset(seed=0)
    for t in range(1, 501):
        _, _, terminated, truncated, _ = env.step(np.zeros(6, dtype=np.float32))
        assert not terminated
        assert truncated == (t == 500)


def test_invalid_render_mode():
    with pytest.raises(
        ValueError, match=r"render_mode: expected one of \[.*\] or None, got 'video'"
    ):
        mo_mujoco_envs.MOHopperEnv(render_mode="video")


def test_rgb_array_rendering_headless(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    env = gymnasium.make("mo-Hopper-v3", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as error:  # no EGL / OSMesa on this machine
        pytest.skip(f"headless OpenGL ({os.environ['MUJOCO_GL']}) unavailable: {error}")
    env.step(env.action_space.sample())
    moved = env.render()
    env.close()
    assert frame.shape == (48, 64, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 0
    assert not np.array_equal(frame, moved)


@pytest.mark.parametrize("env_id", mo_mujoco_envs.ENV_IDS)
def test_rendering_follows_the_robot_with_its_track_camera(env_id):
    env = gymnasium.make(env_id, render_mode="rgb_array", width=32, height=24)
    model = env.unwrapped.model
    track = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track")
    assert track >= 0
    assert env.unwrapped.mujoco_renderer.camera_id == track
    env.close()
    fixed = gymnasium.make(env_id, render_mode="rgb_array", camera_id=-1)  # explicit wins
    assert fixed.unwrapped.mujoco_renderer.camera_id == -1
    fixed.close()


def test_stale_xpos_is_why_ant_reads_qpos():
    # mj_step leaves derived positions from its last RK4 stage; qpos is the state after the step
    env = gymnasium.make("mo-Ant-v2").unwrapped
    env.reset(seed=0)
    env.step(env.action_space.sample())
    fresh = mujoco.MjData(env.model)
    fresh.qpos[:], fresh.qvel[:] = env.data.qpos, env.data.qvel
    mujoco.mj_kinematics(env.model, fresh)
    np.testing.assert_array_equal(fresh.body("torso").xpos, env.data.qpos[:3])
    assert not np.array_equal(env.data.body("torso").xpos, env.data.qpos[:3])
