"""mo-Swimmer-v2: swim fast, or spend little energy."""

from __future__ import annotations

from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from mo_mujoco_envs import models
from mo_mujoco_envs.base import Fields, MOMujocoEnv, RewardBounds, RewardTerms

__all__ = ["MOSwimmerEnv", "objectives"]


def objectives(
    before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
    """Forward and energy rewards from ``qpos`` (..., 5) before and after, action (..., 2)."""
    x_velocity = (after.T[0] - before.T[0]) / dt
    ctrl = -0.15 * np.vecdot(action, action)
    energy_offset = 0.3
    forward = x_velocity
    energy = energy_offset + ctrl
    info = {
        "reward_forward": x_velocity,
        "reward_energy_offset": energy_offset,
        "reward_ctrl": ctrl,
        "x_position": after.T[0],
        "y_position": after.T[1],
        "x_velocity": x_velocity,
    }
    return (forward, energy), info


class MOSwimmerEnv(MOMujocoEnv):
    r"""
    ## Description
    The Swimmer of gymnasium (three segments joined by two rotors, in a viscous fluid) as
    used by PGMORL (Xu et al., ICML 2020) and PG-Meta-MORL, with twice the motor gear and two
    objectives: forward speed and energy efficiency.

    ## Action Space
    `Box(-1, 1, (2,), float32)`: torques on the two rotors (gear 300). Actions are clipped to
    the box.

    ## Observation Space
    `Box(-inf, inf, (8,), float64)`: `qpos[2:]` (3: the front tip's angle and the two rotor
    angles), then `qvel` (5: x and y velocity of the front tip, the three angular velocities).
    The x and y positions are left out and given in `info`.

    ## Rewards
    With $v = (x_{after} - x_{before}) / dt$ the forward velocity of the front tip
    ($dt = 4 \times 0.01 = 0.04$) and $a$ the clipped action:

    | Objective  | Definition                     | Sum of the `info` terms |
    |------------|--------------------------------|-------------------------|
    | 0: forward | $v$                            | forward                 |
    | 1: energy  | $0.3 - 0.15 \lVert a \rVert^2$ | energy_offset + ctrl    |

    (`info` holds each term `t` as `info["reward_t"]`; the objective is their sum, computed in
    the order shown, so the terms add up exactly.) `reward_space` is `Box([-inf, 0], [inf, 0.3],
    (2,), float64)`. `info` also holds `x_position`, `y_position` and `x_velocity` ($v$).

    ## Starting State
    The model's rest state (`qpos` and `qvel` all 0), deterministic as in PGMORL, plus
    $\mathcal{U}[-s, s]$ noise on every `qpos` and `qvel` entry with `reset_noise_scale` $s$
    (default 0).

    ## Episode End
    ### Termination
    Never.
    ### Truncation
    After 500 steps (`max_episode_steps` of the registry).

    ## Arguments
    | Parameter           | Type      | Default | Description                           |
    |---------------------|-----------|---------|---------------------------------------|
    | `reset_noise_scale` | **float** | `0`     | Half-width of the uniform reset noise |

    and the rendering arguments of gymnasium's MuJoCo envs (`render_mode`, `width`,
    `height`, `camera_id`, `camera_name`).

    ## Version History
    * v2 (this package): PGMORL's `MO-Swimmer-v2` on the official `mujoco` bindings.
      Model: gymnasium's `swimmer.xml` with PGMORL's gear 300 (see `mo_mujoco_envs.models`;
      PGMORL's `collision="predefined"`, which MuJoCo >= 2.3.3 rejects, is reproduced by the
      stock non-colliding geoms). Differences from the original: the reward is a vector
      (PGMORL returned 0 and put the objectives in `info["obj"]`); simulation results differ
      in the last digits from mujoco-py / MuJoCo 2.0.
    """

    model_spec = staticmethod(models.swimmer_spec)
    frame_skip = 4
    reward_terms: ClassVar[RewardTerms] = {
        "forward": ("reward_forward",),
        "energy": ("reward_energy_offset", "reward_ctrl"),
    }
    reward_bounds: ClassVar[RewardBounds] = {"forward": (-np.inf, np.inf), "energy": (0.0, 0.3)}
    objectives = staticmethod(objectives)

    @staticmethod
    def observe(fields: Fields) -> np.ndarray:
        return np.concatenate((fields["qpos"][..., 2:], fields["qvel"]), axis=-1)

    @cached_property
    def _observed(self) -> tuple[np.ndarray, np.ndarray]:
        return self._qpos[2:], self._qvel

    def _reference(self, snapshot: np.ndarray) -> float:
        return snapshot.item(0)  # x

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        # objectives on Python floats; see mo_mujoco_envs.base
        qpos = self._qpos
        x_after = qpos.item(0)
        x_velocity = (x_after - self._before) / self.dt
        self._before = x_after
        reward_ctrl = -0.15 * sq
        info = {
            "reward_forward": x_velocity,
            "reward_energy_offset": 0.3,
            "reward_ctrl": reward_ctrl,
            "x_position": x_after,
            "y_position": qpos.item(1),
            "x_velocity": x_velocity,
        }
        reward = np.array([x_velocity, 0.3 + reward_ctrl])
        return np.concatenate(self._observed), reward, False, info
