"""mo-Walker2d-v2: walk fast, or spend little energy."""

from __future__ import annotations

from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from mo_mujoco_envs import models
from mo_mujoco_envs.base import Fields, MOMujocoEnv, RewardBounds, RewardTerms

__all__ = ["MOWalker2dEnv", "objectives"]

HEIGHT_RANGE = (0.8, 2.0)
ANGLE_RANGE = (-1.0, 1.0)
MAX_SPEED = 10.0  # |qvel| is clipped to this in the observation


def objectives(
    before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
    """Speed and energy rewards from ``qpos`` (..., 9) before and after a step, action (..., 6)."""
    x_velocity = (after.T[0] - before.T[0]) / dt
    ctrl = -np.vecdot(action, action)
    alive, energy_offset = 1.0, 4.0
    speed = x_velocity + alive
    energy = energy_offset + ctrl + alive
    info = {
        "reward_forward": x_velocity,
        "reward_alive": alive,
        "reward_energy_offset": energy_offset,
        "reward_ctrl": ctrl,
        "x_position": after.T[0],
        "x_velocity": x_velocity,
        "height": after.T[1],
    }
    return (speed, energy), info


class MOWalker2dEnv(MOMujocoEnv):
    r"""
    ## Description
    The Walker2d of gymnasium (a planar biped: torso, two thighs, legs and feet) as used by
    PGMORL (Xu et al., ICML 2020) and PG-Meta-MORL, with heavier, damped legs and two
    objectives: walking speed and energy efficiency.

    ## Action Space
    `Box(-1, 1, (6,), float32)`: torques on the right thigh, leg, foot and left thigh, leg,
    foot hinges (gear 100). Actions are clipped to the box.

    ## Observation Space
    `Box(-inf, inf, (17,), float64)`: `qpos[1:]` (8: torso height, torso angle, the six joint
    angles), then `qvel` (9, each clipped to $[-10, 10]$). The x position is left out and given
    in `info["x_position"]`.

    ## Rewards
    With $v = (x_{after} - x_{before}) / dt$ the torso's forward velocity
    ($dt = 4 \times 0.002 = 0.008$) and $a$ the clipped action:

    | Objective | Definition                  | Sum of the `info` terms      |
    |-----------|-----------------------------|------------------------------|
    | 0: speed  | $v + 1$                     | forward + alive              |
    | 1: energy | $4 - \lVert a \rVert^2 + 1$ | energy_offset + ctrl + alive |

    (`info` holds each term `t` as `info["reward_t"]`; the objective is their sum, computed in
    the order shown, so the terms add up exactly.) `reward_space` is `Box([-inf, -1], [inf, 5],
    (2,), float64)`. `info` also holds `x_position`, `x_velocity` ($v$) and `height`
    (`qpos[1]`).

    ## Starting State
    The model's rest state (`qpos = [0, 1.25, 0, ..., 0]`, `qvel` all 0), deterministic as in
    PGMORL, plus $\mathcal{U}[-s, s]$ noise on every `qpos` and `qvel` entry with
    `reset_noise_scale` $s$ (default 0).

    ## Episode End
    ### Termination
    Unless $0.8 < $ height $< 2$ and $-1 <$ torso angle (`qpos[2]`) $< 1$.
    ### Truncation
    After 500 steps (`max_episode_steps` of the registry).

    ## Arguments
    | Parameter           | Type      | Default | Description                           |
    |---------------------|-----------|---------|---------------------------------------|
    | `reset_noise_scale` | **float** | `0`     | Half-width of the uniform reset noise |

    and the rendering arguments of gymnasium's MuJoCo envs (`render_mode`, `width`,
    `height`, `camera_id`, `camera_name`).

    ## Version History
    * v2 (this package): PGMORL's `MO-Walker2d-v2` on the official `mujoco` bindings.
      Model: gymnasium's `walker2d.xml` with PGMORL's changes (joint damping 3, geom density
      1500, feet frames; see `mo_mujoco_envs.models`). Differences from the original: the
      reward is a vector (PGMORL returned 0 and put the objectives in `info["obj"]`);
      simulation results differ in the last digits from mujoco-py / MuJoCo 2.0.
    """

    model_spec = staticmethod(models.walker2d_spec)
    frame_skip = 4
    reward_terms: ClassVar[RewardTerms] = {
        "speed": ("reward_forward", "reward_alive"),
        "energy": ("reward_energy_offset", "reward_ctrl", "reward_alive"),
    }
    reward_bounds: ClassVar[RewardBounds] = {"speed": (-np.inf, np.inf), "energy": (-1.0, 5.0)}
    default_camera_config: ClassVar[dict[str, Any]] = {
        "trackbodyid": 2,
        "distance": 4.0,
        "lookat": np.array((0.0, 0.0, 1.15)),
        "elevation": -20.0,
    }
    objectives = staticmethod(objectives)

    @staticmethod
    def observe(fields: Fields) -> np.ndarray:
        qvel = np.minimum(np.maximum(fields["qvel"], -MAX_SPEED), MAX_SPEED)
        return np.concatenate((fields["qpos"][..., 1:], qvel), axis=-1)

    @staticmethod
    def terminated(fields: Fields) -> np.ndarray:
        height, angle = fields["qpos"].T[1], fields["qpos"].T[2]
        healthy = (
            (HEIGHT_RANGE[0] < height)
            & (height < HEIGHT_RANGE[1])
            & (ANGLE_RANGE[0] < angle)
            & (angle < ANGLE_RANGE[1])
        )
        return ~healthy

    @cached_property
    def _observed_qpos(self) -> np.ndarray:
        return self._qpos[1:]

    @cached_property
    def _speed_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # (-10, 10) as arrays, which ufuncs take faster than Python floats, and the buffer
        # of the clipped velocities
        return np.full(9, -MAX_SPEED), np.full(9, MAX_SPEED), np.empty(9)

    def _reference(self, snapshot: np.ndarray) -> float:
        return snapshot.item(0)  # x

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        # objectives, observe and terminated on Python floats; see mo_mujoco_envs.base
        qpos = self._qpos
        x_after, height, angle = qpos.item(0), qpos.item(1), qpos.item(2)
        x_velocity = (x_after - self._before) / self.dt
        self._before = x_after
        reward_ctrl = -sq
        info = {
            "reward_forward": x_velocity,
            "reward_alive": 1.0,
            "reward_energy_offset": 4.0,
            "reward_ctrl": reward_ctrl,
            "x_position": x_after,
            "x_velocity": x_velocity,
            "height": height,
        }
        reward = np.array([x_velocity + 1.0, 4.0 + reward_ctrl + 1.0])
        low, high, qvel = self._speed_bounds
        self._qvel.clip(low, high, out=qvel)  # np.clip is np.minimum(np.maximum(...))
        healthy = (
            HEIGHT_RANGE[0] < height < HEIGHT_RANGE[1] and ANGLE_RANGE[0] < angle < ANGLE_RANGE[1]
        )
        return np.concatenate((self._observed_qpos, qvel)), reward, not healthy, info
