"""Each objective and termination recomputed from the simulator state, with PGMORL's formulas.

The formulas below are written from PGMORL's environments/*.py, independently of the
package's objective functions, and read the state straight from ``env.unwrapped.data``.
"""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest

import mo_mujoco_envs
from mo_mujoco_envs import MOMujocoEnv


def clipped(env, action):
    return np.clip(action, env.action_space.low, env.action_space.high).astype(np.float64)


def half_cheetah(before, after, a, dt):
    v = (after.qpos[0] - before.qpos[0]) / dt
    return [min(4.0, v) + 1.0, 4.0 - np.square(a).sum() + 1.0]


def hopper_v2(before, after, a, dt):
    others = 1.0 - 2e-4 * np.square(a).sum()
    run = 1.5 * (after.qpos[0] - before.qpos[0]) / dt + others
    return [run, 12.0 * (after.qpos[1] - 1.25) + others]


def hopper_v3(before, after, a, dt):
    run = 1.5 * (after.qpos[0] - before.qpos[0]) / dt + 1.0
    return [run, 12.0 * (after.qpos[1] - 1.25) + 1.0, 4.0 - np.square(a).sum() + 1.0]


def swimmer(before, after, a, dt):
    return [(after.qpos[0] - before.qpos[0]) / dt, 0.3 - 0.15 * np.square(a).sum()]


def walker2d(before, after, a, dt):
    return [(after.qpos[0] - before.qpos[0]) / dt + 1.0, 4.0 - np.square(a).sum() + 1.0]


def ant(before, after, a, dt):
    other = 1.0 - 0.5 * np.square(a).sum()
    vx = (after.torso[0] - before.torso[0]) / dt
    vy = (after.torso[1] - before.torso[1]) / dt
    return [vx + other, vy + other]


def humanoid(before, after, a, dt):
    run = 1.25 * (after.com[0] - before.com[0]) / dt + 3.0
    return [run, 3.0 - 4.0 * np.square(a).sum() + 3.0]


class State:
    """qpos, the torso position and the centre of mass, from a fresh forward pass."""

    def __init__(self, model, data):
        fresh = mujoco.MjData(model)
        fresh.qpos[:], fresh.qvel[:] = data.qpos, data.qvel
        mujoco.mj_kinematics(model, fresh)
        self.qpos = data.qpos.copy()
        self.torso = fresh.body("torso").xpos.copy() if model.nbody > 1 else None
        mass = model.body_mass[:, None]
        self.com = (mass * fresh.xipos).sum(axis=0) / mass.sum()


CASES = {
    "mo-HalfCheetah-v2": half_cheetah,
    "mo-Hopper-v2": hopper_v2,
    "mo-Hopper-v3": hopper_v3,
    "mo-Swimmer-v2": swimmer,
    "mo-Walker2d-v2": walker2d,
    "mo-Ant-v2": ant,
    "mo-Humanoid-v2": humanoid,
}


@pytest.mark.parametrize("env_id", list(CASES))
def test_objectives_from_the_simulator_state(env_id):
    env = gymnasium.make(env_id)
    model, data = env.unwrapped.model, env.unwrapped.data
    dt = model.opt.timestep * {"mo-Swimmer-v2": 4, "mo-Walker2d-v2": 4}.get(env_id, 5)
    assert env.unwrapped.dt == dt
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(12):
        # actions beyond the bounds, to exercise the clipping
        action = rng.uniform(1.5 * env.action_space.low, 1.5 * env.action_space.high)
        before = State(model, data)
        _, reward, terminated, _, info = env.step(action)
        a = action if env_id == "mo-Humanoid-v2" else clipped(env, action)
        expected = CASES[env_id](before, State(model, data), a, dt)
        np.testing.assert_allclose(reward, expected, rtol=1e-12, atol=1e-12)
        after = State(model, data)
        x = after.com[0] if env_id == "mo-Humanoid-v2" else after.qpos[0]
        np.testing.assert_allclose(info["x_position"], x, rtol=1e-12)
        if terminated:
            env.reset()


def test_humanoid_observation_layout_and_freshness():
    env = gymnasium.make("mo-Humanoid-v2")
    model, data = env.unwrapped.model, env.unwrapped.data
    env.reset(seed=0)
    qpos = data.qpos.copy()
    qpos[2] = 1.1  # low enough for the feet to press into the floor
    env.unwrapped.set_state(qpos, data.qvel)
    obs, *_ = env.step(np.zeros(17))
    # the whole integration state: the PGS solver's result depends on its warm start
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    fresh = mujoco.MjData(model)
    mujoco.mj_setState(model, fresh, state, spec)
    mujoco.mj_forward(model, fresh)
    mujoco.mj_rnePostConstraint(model, fresh)
    expected = np.concatenate(
        [
            fresh.qpos[2:],
            fresh.qvel,
            fresh.cinert.ravel(),
            fresh.cvel.ravel(),
            fresh.qfrc_actuator,
            fresh.cfrc_ext.ravel(),
        ]
    )
    assert obs.shape == (376,)
    np.testing.assert_allclose(obs, expected, rtol=1e-9, atol=1e-9)
    assert np.abs(obs[-84:]).sum() > 0  # the contact forces are there


def _fields(qpos, qvel=None):
    qpos = np.asarray(qpos, dtype=np.float64)
    qvel = np.zeros_like(qpos) if qvel is None else np.asarray(qvel, dtype=np.float64)
    return {"qpos": qpos, "qvel": qvel}


def test_terminations_match_pgmorl():
    hopper = mo_mujoco_envs.MOHopperV3Env.terminated
    ok = [0, 1.25, 0, 0, 0, 0]
    rows = [ok, [0, 0.39, 0, 0, 0, 0], [0, 1.25, 1.6, 0, 0, 0], [0, 1.25, 0, 0, 0, -1.6]]
    rows.append([0, 1.25, np.nan, 0, 0, 0])
    np.testing.assert_array_equal(hopper(_fields(rows)), [False, True, True, True, True])
    assert hopper(_fields(ok)) == False  # noqa: E712  (the unbatched call gives a numpy bool)

    walker = mo_mujoco_envs.MOWalker2dEnv.terminated
    rows = [[0, h, angle] + [0] * 6 for h, angle in [(1.2, 0), (0.8, 0), (2.0, 0), (1.2, 1.0)]]
    np.testing.assert_array_equal(walker(_fields(rows)), [False, True, True, True])

    cheetah = mo_mujoco_envs.MOHalfCheetahEnv.terminated
    rows = [[0, 0, angle] + [0] * 6 for angle in (0.0, 0.87, -0.88, np.nan)]
    np.testing.assert_array_equal(cheetah(_fields(rows)), [False, False, True, True])

    humanoid = mo_mujoco_envs.MOHumanoidEnv.terminated
    rows = [[0, 0, h] + [0] * 21 for h in (1.4, 1.0, 2.0, 0.99, 2.01)]
    np.testing.assert_array_equal(humanoid(_fields(rows)), [False, False, False, True, True])

    ant = mo_mujoco_envs.MOAntEnv.terminated
    qpos = np.zeros((3, 15))
    qvel = np.zeros((3, 14))
    qpos[1, 4], qvel[2, 0] = np.nan, np.inf
    np.testing.assert_array_equal(ant(_fields(qpos, qvel)), [False, True, True])

    swimmer = mo_mujoco_envs.MOSwimmerEnv.terminated
    np.testing.assert_array_equal(swimmer(_fields(np.full((2, 5), np.nan))), [False, False])


def test_set_state_moves_the_reference_of_the_next_step():
    env = gymnasium.make("mo-Hopper-v3").unwrapped
    env.reset(seed=0)
    qpos, qvel = env.init_qpos.copy(), env.init_qvel.copy()
    qpos[0] = 3.0
    env.set_state(qpos, qvel)
    *_, info = env.step(np.zeros(3))
    assert abs(info["x_velocity"]) < 1.0  # measured from x = 3, not from the reset's x = 0
    with pytest.raises(ValueError, match=r"qpos: expected shape \(6,\), got \(5,\)"):
        env.set_state(qpos[:5], qvel)
    with pytest.raises(ValueError, match=r"qvel: expected shape \(6,\), got \(7,\)"):
        env.set_state(qpos, np.zeros(7))


# Values at which a termination test or an observation clip changes its answer, per robot.
EDGES = {
    "mo-HalfCheetah-v2": [0.87, -0.88, float(np.deg2rad(50.0)), -float(np.deg2rad(50.0))],
    "mo-Hopper-v2": [0.4, 1.25, np.pi / 2, -np.pi / 2, 10.0, -10.0, 10.5],
    "mo-Hopper-v3": [0.4, 1.25, np.pi / 2, -np.pi / 2, 10.0, -10.0, 10.5],
    "mo-Swimmer-v2": [],
    "mo-Walker2d-v2": [0.8, 2.0, 1.0, -1.0, 10.0, -10.0],
    "mo-Ant-v2": [1e308, -1e308],  # finite, but their sums overflow
    "mo-Humanoid-v2": [1.0, 2.0, 1.4],
}
EXTREMES = [0.0, -0.0, 1e300, np.nan, np.inf, -np.inf]


def random_state(env, rng, edges):
    """Random contents for every field the robot reads (near the rest pose, mostly healthy), a
    random reference snapshot and random controls, with edge and extreme values mixed in."""
    data, model = env.unwrapped.data, env.unwrapped.model

    def spiced(array):
        mask = rng.random(array.shape) < 0.1
        pool = edges if edges and rng.random() < 0.7 else EXTREMES
        array[mask] = rng.choice(pool, size=int(mask.sum()))
        return array

    centre = {"qpos": model.qpos0, "qvel": 0.0}
    scale = {"qpos": 0.3, "qvel": 8.0}  # qvel around the observation's +-10 clip
    for name in type(env.unwrapped).fields:
        field = getattr(data, name)
        noise = rng.normal(scale=scale.get(name, 2.0), size=field.shape)
        field[...] = spiced(centre.get(name, 0.0) + noise)
    snapshot = env.unwrapped.snapshot(env.unwrapped._fields)
    before = spiced(snapshot + rng.normal(scale=0.1, size=snapshot.shape))
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    ctrl = rng.uniform(low, high)
    at_bound = rng.random(ctrl.shape) < 0.2
    ctrl[at_bound] = np.where(rng.random(ctrl.shape) < 0.5, low, high)[at_bound]
    if not type(env.unwrapped).clip_actions:  # unclipped actions reach the objectives
        ctrl *= rng.choice([1.0, 3.0, 1e160], size=ctrl.shape)
    data.ctrl[:] = ctrl
    return before


def bits(value):
    return np.asarray(value, dtype=np.float64).tobytes()


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [(env_id, {}) for env_id in CASES] + [("mo-Humanoid-v2", {"contact_forces": False})],
)
def test_scalar_outcome_is_bit_identical_to_the_batched_functions(env_id, kwargs):
    # The single env computes its step's outcome on Python floats (each robot's _outcome);
    # the vector env calls the batched functions on (N, ...) arrays. Compare the two on
    # random and extreme states, bit for bit: each scalar outcome against its row of one
    # batched call over all the states, and against the unbatched call of the base class.
    env = gymnasium.make(env_id, **kwargs)
    robot, unwrapped = type(env.unwrapped), env.unwrapped
    data, dt = unwrapped.data, unwrapped.dt
    rng = np.random.default_rng(0)
    scalar, generic, inputs = [], [], []
    with np.errstate(all="ignore"):  # the extremes overflow, in both paths alike
        for _ in range(500):
            before = random_state(env, rng, EDGES[env_id])
            ctrl = data.ctrl.copy()
            sq = ctrl.dot(ctrl).item()  # as step computes it
            fields = {name: getattr(data, name).copy() for name in robot.fields}
            inputs.append((fields, before, ctrl))
            for cls, results in ((robot, scalar), (MOMujocoEnv, generic)):
                unwrapped._before = cls._reference(unwrapped, before.copy())
                results.append(cls._outcome(unwrapped, data.ctrl, sq))
                # the next step's reference: that of the snapshot of the state after the step
                after = cls._reference(unwrapped, robot.snapshot(unwrapped._fields))
                assert bits(unwrapped._before) == bits(after)

        fields = robot.bind_fields(
            {name: np.stack([f[name] for f, _, _ in inputs]) for name in robot.fields}, **kwargs
        )
        before = np.stack([b for _, b, _ in inputs])
        ctrl = np.stack([c for _, _, c in inputs])
        objectives, info = robot.objectives(before, robot.snapshot(fields), ctrl, dt)
        batched_obs, batched_terminated = robot.observe(fields), robot.terminated(fields)
        rewards = np.stack(objectives, axis=-1)

    for t, ((obs, reward, terminated, step_info), reference) in enumerate(
        zip(scalar, generic, strict=True)
    ):
        assert obs.tobytes() == reference[0].tobytes() == batched_obs[t].tobytes()
        assert not np.shares_memory(obs, data.qpos)
        assert not np.shares_memory(obs, data.qvel)
        assert reward.dtype == reference[1].dtype == np.float64
        assert reward.tobytes() == reference[1].tobytes() == rewards[t].tobytes()
        assert type(terminated) is bool
        assert terminated is reference[2] is bool(batched_terminated[t])
        assert list(step_info) == list(reference[3]) == list(info)
        for key, value in step_info.items():
            row = info[key] if np.ndim(info[key]) == 0 else info[key][t]
            assert bits(value) == bits(reference[3][key]) == bits(row), key
    # the extremes were drawn: both answers of the termination test occur
    if env_id != "mo-Swimmer-v2":
        assert 0 < sum(terminated for _, _, terminated, _ in scalar) < len(scalar)


def test_a_robot_without_its_observation_or_objectives_cannot_be_made():
    class Incomplete(MOMujocoEnv):
        pass

    with pytest.raises(TypeError, match="abstract methods objectives, observe"):
        Incomplete()
