"""mo-Hopper-v2 (run or jump) and mo-Hopper-v3 (run, jump or save energy)."""

from __future__ import annotations

from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from mo_mujoco_envs import models
from mo_mujoco_envs.base import Fields, MOMujocoEnv, RewardBounds, RewardTerms

__all__ = ["MOHopperEnv", "MOHopperV3Env", "objectives_v2", "objectives_v3"]

INIT_HEIGHT = 1.25  # torso height at rest, qpos0[1]
MIN_HEIGHT = 0.4
MAX_ANGLE = np.deg2rad(90.0)
MAX_SPEED = 10.0  # |qvel| is clipped to this in the observation
_MAX_ANGLE = float(MAX_ANGLE)  # a Python float compares faster with Python floats


def objectives_v2(
    before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
    """Run and jump rewards from ``qpos`` (..., 6) before and after a step, action (..., 3)."""
    x_velocity = (after.T[0] - before.T[0]) / dt
    forward = 1.5 * x_velocity
    height = 12.0 * (after.T[1] - INIT_HEIGHT)
    ctrl = -2e-4 * np.vecdot(action, action)
    alive = 1.0
    run = forward + alive + ctrl
    jump = height + alive + ctrl
    info = {
        "reward_forward": forward,
        "reward_height": height,
        "reward_alive": alive,
        "reward_ctrl": ctrl,
        "x_position": after.T[0],
        "x_velocity": x_velocity,
        "height": after.T[1],
    }
    return (run, jump), info


def objectives_v3(
    before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
    """Run, jump and energy rewards from ``qpos`` before and after a step, action (..., 3)."""
    x_velocity = (after.T[0] - before.T[0]) / dt
    forward = 1.5 * x_velocity
    height = 12.0 * (after.T[1] - INIT_HEIGHT)
    ctrl = -np.vecdot(action, action)
    alive, energy_offset = 1.0, 4.0
    run = forward + alive
    jump = height + alive
    energy = energy_offset + ctrl + alive
    info = {
        "reward_forward": forward,
        "reward_height": height,
        "reward_alive": alive,
        "reward_energy_offset": energy_offset,
        "reward_ctrl": ctrl,
        "x_position": after.T[0],
        "x_velocity": x_velocity,
        "height": after.T[1],
    }
    return (run, jump, energy), info


def observe(fields: Fields) -> np.ndarray:
    qvel = np.minimum(np.maximum(fields["qvel"], -MAX_SPEED), MAX_SPEED)
    return np.concatenate((fields["qpos"][..., 1:], qvel), axis=-1)


def terminated(fields: Fields) -> np.ndarray:
    qpos = fields["qpos"]
    # "not healthy", so that NaN states terminate too
    healthy = (qpos.T[1] > MIN_HEIGHT) & (abs(qpos[..., 2:6]) < MAX_ANGLE).all(axis=-1)
    return ~healthy


class _Hopper(MOMujocoEnv):
    """What the two Hopper variants share: model, observation, termination."""

    model_spec = staticmethod(models.hopper_spec)
    frame_skip = 5
    default_camera_config: ClassVar[dict[str, Any]] = {
        "trackbodyid": 2,
        "distance": 3.0,
        "lookat": np.array((0.0, 0.0, 1.15)),
        "elevation": -20.0,
    }
    observe = staticmethod(observe)
    terminated = staticmethod(terminated)

    @cached_property
    def _speed_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # (-10, 10) as arrays, which ufuncs take faster than Python floats, and the buffer
        # of the clipped velocities
        return np.full(6, -MAX_SPEED), np.full(6, MAX_SPEED), np.empty(6)

    @cached_property
    def _observed_qpos(self) -> np.ndarray:
        return self._qpos[1:]

    def _reference(self, snapshot: np.ndarray) -> float:
        return snapshot.item(0)  # x

    def _scalar_state(self) -> tuple[float, float, np.ndarray, bool]:
        """x, z, ``observe`` and ``terminated`` of the state after the step, on Python floats;
        stores x as the next step's reference."""
        x, z, torso, thigh, leg, foot = self._qpos.tolist()
        self._before = x
        low, high, qvel = self._speed_bounds
        self._qvel.clip(low, high, out=qvel)  # np.clip is np.minimum(np.maximum(...))
        healthy = (
            z > MIN_HEIGHT
            and abs(torso) < _MAX_ANGLE
            and abs(thigh) < _MAX_ANGLE
            and abs(leg) < _MAX_ANGLE
            and abs(foot) < _MAX_ANGLE
        )
        return x, z, np.concatenate((self._observed_qpos, qvel)), not healthy


class MOHopperEnv(_Hopper):
    r"""
    ## Description
    The Hopper of gymnasium (a planar one-legged robot: torso, thigh, leg and foot) as used by
    PGMORL (Xu et al., ICML 2020) and PG-Meta-MORL, with stronger, damped joints and two
    objectives: running speed and jumping height.

    ## Action Space
    `Box([-2, -2, -4], [2, 2, 4], (3,), float32)`: torques on the thigh, leg and foot hinges
    (gears 200, 200, 300). Actions are clipped to the box.

    ## Observation Space
    `Box(-inf, inf, (11,), float64)`: `qpos[1:]` (5: torso height, torso angle, thigh, leg and
    foot angles), then `qvel` (6, each clipped to $[-10, 10]$). The x position is left out and
    given in `info["x_position"]`.

    ## Rewards
    With $v = (x_{after} - x_{before}) / dt$ the torso's forward velocity ($dt = 5 \times 0.002
    = 0.01$), $z$ the torso height after the step and $a$ the clipped action:

    | Objective | Definition                                              | Sum of `info` terms    |
    |-----------|---------------------------------------------------------|------------------------|
    | 0: run    | $1.5 v + 1 - 2 \cdot 10^{-4} \lVert a \rVert^2$         | forward + alive + ctrl |
    | 1: jump   | $12 (z - 1.25) + 1 - 2 \cdot 10^{-4} \lVert a \rVert^2$ | height + alive + ctrl  |

    (`info` holds each term `t` as `info["reward_t"]`; the objective is their sum, computed in
    the order shown, so the terms add up exactly.) `reward_space` is `Box(-inf, inf, (2,),
    float64)`. `info` also holds `x_position`, `x_velocity` ($v$) and `height` ($z$).

    ## Starting State
    The model's rest state (`qpos = [0, 1.25, 0, 0, 0, 0]`, `qvel` all 0), deterministic as in
    PGMORL, plus $\mathcal{U}[-s, s]$ noise on every `qpos` and `qvel` entry with
    `reset_noise_scale` $s$ (default 0).

    ## Episode End
    ### Termination
    When the hopper is unhealthy: its height `qpos[1]` is at most 0.4, or one of the torso,
    thigh, leg and foot angles `qpos[2:6]` reaches $\pm 90°$ (or the state is NaN).
    ### Truncation
    After 500 steps (`max_episode_steps` of the registry).

    ## Arguments
    | Parameter           | Type      | Default | Description                           |
    |---------------------|-----------|---------|---------------------------------------|
    | `reset_noise_scale` | **float** | `0`     | Half-width of the uniform reset noise |

    and the rendering arguments of gymnasium's MuJoCo envs (`render_mode`, `width`,
    `height`, `camera_id`, `camera_name`).

    ## Version History
    * v2 (this package): PGMORL's `MO-Hopper-v2` on the official `mujoco` bindings.
      Model: gymnasium's `hopper.xml` with PGMORL's changes (joint damping 40, no joint
      limits, ctrlrange +-2/+-2/+-4 with gears 200/200/300, foot frame, 80 x 80 floor; see
      `mo_mujoco_envs.models`). Differences from the original: the reward is a vector (PGMORL
      returned 0 and put the objectives in `info["obj"]`); simulation results differ in the
      last digits from mujoco-py / MuJoCo 2.0.
    """

    reward_terms: ClassVar[RewardTerms] = {
        "run": ("reward_forward", "reward_alive", "reward_ctrl"),
        "jump": ("reward_height", "reward_alive", "reward_ctrl"),
    }
    reward_bounds: ClassVar[RewardBounds] = {"run": (-np.inf, np.inf), "jump": (-np.inf, np.inf)}
    objectives = staticmethod(objectives_v2)

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        # objectives_v2 on Python floats; see mo_mujoco_envs.base
        x_before = self._before
        x_after, z_after, obs, terminated = self._scalar_state()
        x_velocity = (x_after - x_before) / self.dt
        forward = 1.5 * x_velocity
        height = 12.0 * (z_after - INIT_HEIGHT)
        reward_ctrl = -2e-4 * sq
        info = {
            "reward_forward": forward,
            "reward_height": height,
            "reward_alive": 1.0,
            "reward_ctrl": reward_ctrl,
            "x_position": x_after,
            "x_velocity": x_velocity,
            "height": z_after,
        }
        reward = np.array([forward + 1.0 + reward_ctrl, height + 1.0 + reward_ctrl])
        return obs, reward, terminated, info


class MOHopperV3Env(_Hopper):
    r"""
    ## Description
    The Hopper of gymnasium (a planar one-legged robot: torso, thigh, leg and foot) as used by
    PGMORL (Xu et al., ICML 2020) and PG-Meta-MORL, with stronger, damped joints and three
    objectives: running speed, jumping height and energy efficiency.

    ## Action Space
    `Box([-2, -2, -4], [2, 2, 4], (3,), float32)`: torques on the thigh, leg and foot hinges
    (gears 200, 200, 300). Actions are clipped to the box.

    ## Observation Space
    `Box(-inf, inf, (11,), float64)`: `qpos[1:]` (5: torso height, torso angle, thigh, leg and
    foot angles), then `qvel` (6, each clipped to $[-10, 10]$). The x position is left out and
    given in `info["x_position"]`.

    ## Rewards
    With $v = (x_{after} - x_{before}) / dt$ the torso's forward velocity ($dt = 5 \times 0.002
    = 0.01$), $z$ the torso height after the step and $a$ the clipped action:

    | Objective | Definition                  | Sum of the `info` terms      |
    |-----------|-----------------------------|------------------------------|
    | 0: run    | $1.5 v + 1$                 | forward + alive              |
    | 1: jump   | $12 (z - 1.25) + 1$         | height + alive               |
    | 2: energy | $4 - \lVert a \rVert^2 + 1$ | energy_offset + ctrl + alive |

    (`info` holds each term `t` as `info["reward_t"]`; the objective is their sum, computed in
    the order shown, so the terms add up exactly.) `reward_space` is `Box([-inf, -inf, -19],
    [inf, inf, 5], (3,), float64)`. `info` also holds `x_position`, `x_velocity` ($v$) and
    `height` ($z$).

    ## Starting State
    The model's rest state (`qpos = [0, 1.25, 0, 0, 0, 0]`, `qvel` all 0), deterministic as in
    PGMORL, plus $\mathcal{U}[-s, s]$ noise on every `qpos` and `qvel` entry with
    `reset_noise_scale` $s$ (default 0).

    ## Episode End
    ### Termination
    When the hopper is unhealthy: its height `qpos[1]` is at most 0.4, or one of the torso,
    thigh, leg and foot angles `qpos[2:6]` reaches $\pm 90°$ (or the state is NaN).
    ### Truncation
    After 500 steps (`max_episode_steps` of the registry).

    ## Arguments
    | Parameter           | Type      | Default | Description                           |
    |---------------------|-----------|---------|---------------------------------------|
    | `reset_noise_scale` | **float** | `0`     | Half-width of the uniform reset noise |

    and the rendering arguments of gymnasium's MuJoCo envs (`render_mode`, `width`,
    `height`, `camera_id`, `camera_name`).

    ## Version History
    * v3 (this package): PGMORL's `MO-Hopper-v3` on the official `mujoco` bindings.
      Model: gymnasium's `hopper.xml` with PGMORL's changes (joint damping 40, no joint
      limits, ctrlrange +-2/+-2/+-4 with gears 200/200/300, foot frame, 80 x 80 floor; see
      `mo_mujoco_envs.models`). Differences from the original: the reward is a vector
      (PGMORL's `step` returned a variable it never assigned, and put the objectives in
      `info["obj"]`); simulation results differ in the last digits from mujoco-py / MuJoCo
      2.0. The id is PGMORL's name for the 3-objective variant, not a newer version of
      `mo-Hopper-v2`: the registry marks it so, and gymnasium does not call v2 out of date.
    """

    reward_terms: ClassVar[RewardTerms] = {
        "run": ("reward_forward", "reward_alive"),
        "jump": ("reward_height", "reward_alive"),
        "energy": ("reward_energy_offset", "reward_ctrl", "reward_alive"),
    }
    # |a|^2 <= 2^2 + 2^2 + 4^2 = 24 for a clipped action
    reward_bounds: ClassVar[RewardBounds] = {
        "run": (-np.inf, np.inf),
        "jump": (-np.inf, np.inf),
        "energy": (-19.0, 5.0),
    }
    objectives = staticmethod(objectives_v3)

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        # objectives_v3 on Python floats; see mo_mujoco_envs.base
        x_before = self._before
        x_after, z_after, obs, terminated = self._scalar_state()
        x_velocity = (x_after - x_before) / self.dt
        forward = 1.5 * x_velocity
        height = 12.0 * (z_after - INIT_HEIGHT)
        reward_ctrl = -sq
        info = {
            "reward_forward": forward,
            "reward_height": height,
            "reward_alive": 1.0,
            "reward_energy_offset": 4.0,
            "reward_ctrl": reward_ctrl,
            "x_position": x_after,
            "x_velocity": x_velocity,
            "height": z_after,
        }
        reward = np.array([forward + 1.0, height + 1.0, 4.0 + reward_ctrl + 1.0])
        return obs, reward, terminated, info
