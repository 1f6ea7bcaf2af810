"""mo-HalfCheetah-v2: run fast, or spend little energy."""

from __future__ import annotations

from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from mo_mujoco_envs import models
from mo_mujoco_envs.base import Fields, MOMujocoEnv, RewardBounds, RewardTerms

__all__ = ["MOHalfCheetahEnv", "objectives"]

MAX_SPEED_REWARD = 4.0
MAX_TORSO_ANGLE = np.deg2rad(50.0)
_MAX_TORSO_ANGLE = float(MAX_TORSO_ANGLE)  # a Python float compares faster with Python floats


def objectives(
    before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
    """Run and energy rewards from ``qpos`` (..., 9) before and after a step, action (..., 6)."""
    x_velocity = (after.T[0] - before.T[0]) / dt
    forward = np.minimum(x_velocity, MAX_SPEED_REWARD)
    ctrl = -np.vecdot(action, action)
    alive, energy_offset = 1.0, 4.0
    run = forward + alive
    energy = energy_offset + ctrl + alive
    info = {
        "reward_forward": forward,
        "reward_alive": alive,
        "reward_energy_offset": energy_offset,
        "reward_ctrl": ctrl,
        "x_position": after.T[0],
        "x_velocity": x_velocity,
    }
    return (run, energy), info


class MOHalfCheetahEnv(MOMujocoEnv):
    r"""
    ## Description
    The HalfCheetah of gymnasium (a planar cat-like robot with a torso, two thighs, two shins
    and two feet) as used by PGMORL (Xu et al., ICML 2020) and PG-Meta-MORL: two objectives,
    running speed and energy efficiency. The episode ends when the cheetah flips over.

    ## Action Space
    `Box(-1, 1, (6,), float32)`: torques on the back thigh, shin, foot and front thigh, shin,
    foot hinges (gears 120, 90, 60, 120, 60, 30). Actions are clipped to the box.

    ## Observation Space
    `Box(-inf, inf, (17,), float64)`: `qpos[1:]` (8: torso z, torso angle, the six joint
    angles), then `qvel` (9: torso x, z and angular velocity, the six joint velocities).
    The x position is left out of the observation and given in `info["x_position"]`.

    ## Rewards
    With $v = (x_{after} - x_{before}) / dt$ the torso's forward velocity,
    $dt = 5 \times 0.01 = 0.05$ and $a$ the clipped action:

    | Objective | Definition                  | Sum of the `info` terms      |
    |-----------|-----------------------------|------------------------------|
    | 0: run    | $\min(4, v) + 1$            | forward + alive              |
    | 1: energy | $4 - \lVert a \rVert^2 + 1$ | energy_offset + ctrl + alive |

    (`info` holds each term `t` as `info["reward_t"]`; the objective is their sum, computed in
    the order shown, so the terms add up exactly.) `reward_space` is `Box([-inf, -1], [5, 5],
    (2,), float64)`. `info` also holds `x_position` and `x_velocity` ($v$).

    ## Starting State
    The model's rest state (`qpos` all 0, `qvel` all 0), deterministic as in PGMORL, plus
    $\mathcal{U}[-s, s]$ noise on every `qpos` and `qvel` entry with `reset_noise_scale` $s$
    (default 0).

    ## Episode End
    ### Termination
    When the torso angle (`qpos[2]`) leaves $(-50°, 50°)$, i.e. the cheetah flips over.
    ### Truncation
    After 500 steps (`max_episode_steps` of the registry).

    ## Arguments
    | Parameter           | Type      | Default | Description                           |
    |---------------------|-----------|---------|---------------------------------------|
    | `reset_noise_scale` | **float** | `0`     | Half-width of the uniform reset noise |

    and the rendering arguments of gymnasium's MuJoCo envs (`render_mode`, `width`,
    `height`, `camera_id`, `camera_name`).

    ## Version History
    * v2 (this package): PGMORL's `MO-HalfCheetah-v2` on the official `mujoco` bindings.
      Model: gymnasium's `half_cheetah.xml` with PGMORL's 80 x 80 floor (see
      `mo_mujoco_envs.models`). Differences from the original: the reward is a vector
      (PGMORL returned 0 and put the objectives in `info["obj"]`); simulation results differ
      in the last digits from mujoco-py / MuJoCo 2.0.
    """

    model_spec = staticmethod(models.half_cheetah_spec)
    frame_skip = 5
    reward_terms: ClassVar[RewardTerms] = {
        "run": ("reward_forward", "reward_alive"),
        "energy": ("reward_energy_offset", "reward_ctrl", "reward_alive"),
    }
    reward_bounds: ClassVar[RewardBounds] = {
        "run": (-np.inf, MAX_SPEED_REWARD + 1.0),
        "energy": (-1.0, 5.0),
    }
    default_camera_config: ClassVar[dict[str, Any]] = {"distance": 4.0}
    objectives = staticmethod(objectives)

    @staticmethod
    def observe(fields: Fields) -> np.ndarray:
        return np.concatenate((fields["qpos"][..., 1:], fields["qvel"]), axis=-1)

    @staticmethod
    def terminated(fields: Fields) -> np.ndarray:
        # Written as "not healthy" so that a NaN angle terminates too.
        return ~(abs(fields["qpos"].T[2]) < MAX_TORSO_ANGLE)

    @cached_property
    def _observed(self) -> tuple[np.ndarray, np.ndarray]:
        return self._qpos[1:], self._qvel

    def _reference(self, snapshot: np.ndarray) -> float:
        return snapshot.item(0)  # x

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        # The functions above on Python floats (see mo_mujoco_envs.base): Python float
        # arithmetic is numpy's IEEE double arithmetic; the conditional keeps a NaN velocity
        # as np.minimum does; sq is ctrl.dot(ctrl), numpy's dot kernel, as np.vecdot.
        qpos = self._qpos
        x_after = qpos.item(0)
        x_velocity = (x_after - self._before) / self.dt
        self._before = x_after
        forward = MAX_SPEED_REWARD if x_velocity > MAX_SPEED_REWARD else x_velocity
        reward_ctrl = -sq
        info = {
            "reward_forward": forward,
            "reward_alive": 1.0,
            "reward_energy_offset": 4.0,
            "reward_ctrl": reward_ctrl,
            "x_position": x_after,
            "x_velocity": x_velocity,
        }
        reward = np.array([forward + 1.0, 4.0 + reward_ctrl + 1.0])
        # Written as "not healthy" so that a NaN angle terminates too.
        terminated = not abs(qpos.item(2)) < _MAX_TORSO_ANGLE
        return np.concatenate(self._observed), reward, terminated, info
