"""mo-Ant-v2: move along x, or along y."""

from __future__ import annotations

import math
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from mo_mujoco_envs import models
from mo_mujoco_envs.base import Fields, MOMujocoEnv, RewardBounds, RewardTerms

__all__ = ["MOAntEnv", "objectives"]


def objectives(
    before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
    """x- and y-speed rewards from ``qpos`` (..., 15) before and after a step, action (..., 8).

    ``qpos[..., :3]`` is the torso's position: its free joint comes first.
    """
    x_velocity = (after.T[0] - before.T[0]) / dt
    y_velocity = (after.T[1] - before.T[1]) / dt
    ctrl = -0.5 * np.vecdot(action, action)
    alive = 1.0
    x_speed = x_velocity + alive + ctrl
    y_speed = y_velocity + alive + ctrl
    info = {
        "reward_x": x_velocity,
        "reward_y": y_velocity,
        "reward_alive": alive,
        "reward_ctrl": ctrl,
        "x_position": after.T[0],
        "y_position": after.T[1],
        "x_velocity": x_velocity,
        "y_velocity": y_velocity,
        "height": after.T[2],
    }
    return (x_speed, y_speed), info


class MOAntEnv(MOMujocoEnv):
    r"""
    ## Description
    The Ant of gymnasium (a torso with four two-jointed legs, moving in 3D) as used by PGMORL
    (Xu et al., ICML 2020) and PG-Meta-MORL, with weaker motors and two objectives: the
    torso's speed along x and its speed along y.

    ## Action Space
    `Box(-1, 1, (8,), float32)`: torques on the hip and ankle of each leg, in the order
    right back, front left, front right, back (gear 100). Actions are clipped to the box.

    ## Observation Space
    `Box(-inf, inf, (27,), float64)`: `qpos[2:]` (13: torso height, torso orientation
    quaternion, the eight joint angles), then `qvel` (14: torso linear and angular velocity,
    the eight joint velocities). Contact forces are not included, as in PGMORL. The x and y
    positions are left out and given in `info`.

    ## Rewards
    With $v_x, v_y$ the torso's velocity ($(p_{after} - p_{before}) / dt$,
    $dt = 5 \times 0.01 = 0.05$) and $a$ the clipped action:

    | Objective  | Definition                         | Sum of the `info` terms |
    |------------|------------------------------------|-------------------------|
    | 0: x_speed | $v_x + 1 - 0.5 \lVert a \rVert^2$ | x + alive + ctrl        |
    | 1: y_speed | $v_y + 1 - 0.5 \lVert a \rVert^2$ | y + alive + ctrl        |

    (`info` holds each term `t` as `info["reward_t"]`; the objective is their sum, computed in
    the order shown, so the terms add up exactly.) `reward_space` is `Box(-inf, inf, (2,),
    float64)`. `info` also holds `x_position`, `y_position`, `x_velocity`, `y_velocity` and
    `height` (`qpos[2]`).

    ## Starting State
    The model's rest state (torso at height 0.75, upright, legs straight; `qvel` all 0),
    deterministic as in PGMORL, plus $\mathcal{U}[-s, s]$ noise on every `qpos` and `qvel`
    entry with `reset_noise_scale` $s$ (default 0).

    ## Episode End
    ### Termination
    When the state (`qpos`, `qvel`) is no longer finite.
    ### Truncation
    After 500 steps (`max_episode_steps` of the registry).

    ## Arguments
    | Parameter           | Type      | Default | Description                           |
    |---------------------|-----------|---------|---------------------------------------|
    | `reset_noise_scale` | **float** | `0`     | Half-width of the uniform reset noise |

    and the rendering arguments of gymnasium's MuJoCo envs (`render_mode`, `width`,
    `height`, `camera_id`, `camera_name`).

    ## Version History
    * v2 (this package): PGMORL's `MO-Ant-v2` on the official `mujoco` bindings.
      Model: gymnasium's `ant.xml` with PGMORL's gear 100 and 300 x 300 floor (see
      `mo_mujoco_envs.models`). Differences from the original: the reward is a vector (PGMORL
      returned a weighted sum and put the objectives in `info["obj"]`); the torso's position
      is read from `qpos` after the step, where PGMORL read `data.xpos`, which `mj_step`
      leaves one RK4 stage behind (the same displacement, shifted by a fraction of a step);
      simulation results differ in the last digits from mujoco-py / MuJoCo 2.0.
    """

    model_spec = staticmethod(models.ant_spec)
    frame_skip = 5
    reward_terms: ClassVar[RewardTerms] = {
        "x_speed": ("reward_x", "reward_alive", "reward_ctrl"),
        "y_speed": ("reward_y", "reward_alive", "reward_ctrl"),
    }
    reward_bounds: ClassVar[RewardBounds] = {
        "x_speed": (-np.inf, np.inf),
        "y_speed": (-np.inf, np.inf),
    }
    default_camera_config: ClassVar[dict[str, Any]] = {"distance": 4.0}
    objectives = staticmethod(objectives)

    @staticmethod
    def observe(fields: Fields) -> np.ndarray:
        return np.concatenate((fields["qpos"][..., 2:], fields["qvel"]), axis=-1)

    @staticmethod
    def terminated(fields: Fields) -> np.ndarray:
        finite = np.logical_and(
            np.isfinite(fields["qpos"]).all(axis=-1), np.isfinite(fields["qvel"]).all(axis=-1)
        )
        return ~finite

    @cached_property
    def _observed(self) -> tuple[np.ndarray, np.ndarray]:
        return self._qpos[2:], self._qvel

    def _reference(self, snapshot: np.ndarray) -> tuple[float, float]:
        return snapshot.item(0), snapshot.item(1)  # x, y

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        # objectives and terminated on Python floats; see mo_mujoco_envs.base
        qpos = self._qpos
        x_after, y_after = qpos.item(0), qpos.item(1)
        x_before, y_before = self._before
        x_velocity = (x_after - x_before) / self.dt
        y_velocity = (y_after - y_before) / self.dt
        self._before = x_after, y_after
        reward_ctrl = -0.5 * sq
        info = {
            "reward_x": x_velocity,
            "reward_y": y_velocity,
            "reward_alive": 1.0,
            "reward_ctrl": reward_ctrl,
            "x_position": x_after,
            "y_position": y_after,
            "x_velocity": x_velocity,
            "y_velocity": y_velocity,
            "height": qpos.item(2),
        }
        reward = np.array([x_velocity + 1.0 + reward_ctrl, y_velocity + 1.0 + reward_ctrl])
        obs = np.concatenate(self._observed)
        # The observation holds the whole state but x and y. A finite sum of squares proves
        # every entry finite; an infinite one may be an overflow of finite entries, so only
        # then look at each entry.
        terminated = not math.isfinite(float(obs.dot(obs)) + x_after + y_after) and not (
            np.isfinite(qpos).all() and np.isfinite(obs).all()
        )
        return obs, reward, terminated, info
