"""mo-Humanoid-v2: run fast, or spend little energy."""

from __future__ import annotations

from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from mo_mujoco_envs import models
from mo_mujoco_envs.base import Fields, MOMujocoEnv, RewardBounds, RewardTerms, check_bool

__all__ = ["MOHumanoidEnv", "objectives"]

HEIGHT_RANGE = (1.0, 2.0)


def objectives(
    before: np.ndarray, after: np.ndarray, action: np.ndarray, dt: float
) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
    """Run and energy rewards from snapshots (..., 27) before and after a step, action (..., 17).

    A snapshot is ``qpos`` (24) followed by the centre of mass (3): see ``MOHumanoidEnv.snapshot``.
    """
    x_velocity = (after.T[-3] - before.T[-3]) / dt
    forward = 1.25 * x_velocity
    ctrl = -4.0 * np.vecdot(action, action)
    alive, energy_offset = 3.0, 3.0
    run = forward + alive
    energy = energy_offset + ctrl + alive
    info = {
        "reward_forward": forward,
        "reward_alive": alive,
        "reward_energy_offset": energy_offset,
        "reward_ctrl": ctrl,
        "x_position": after.T[-3],
        "x_velocity": x_velocity,
        "height": after.T[2],
    }
    return (run, energy), info


class MOHumanoidEnv(MOMujocoEnv):
    r"""
    ## Description
    The Humanoid of gymnasium (a 3D bipedal robot with a torso, abdomen, two legs and two
    arms) as used by PGMORL (Xu et al., ICML 2020) and PG-Meta-MORL, with two objectives:
    running speed and energy efficiency.

    ## Action Space
    `Box(-0.4, 0.4, (17,), float32)`: torques on the abdomen, hip, knee, shoulder and elbow
    hinges. As in PGMORL the action is not clipped: MuJoCo clamps the applied control to the
    box, and the energy objective penalises the action as given.

    ## Observation Space
    `Box(-inf, inf, (376,), float64)`, the layout of gym's Humanoid-v2: `qpos[2:]` (22),
    `qvel` (23), `cinert` (14 x 10), `cvel` (14 x 6), `qfrc_actuator` (23) and `cfrc_ext`
    (14 x 6), the body-indexed fields including the world body. All of them describe the state
    after the step (`mj_forward` runs after stepping). With `contact_forces=False` the last
    84 entries (`cfrc_ext`) are 0, as they were under PGMORL's MuJoCo 2.0.

    ## Rewards
    With $v = (c_{after} - c_{before}) / dt$ the forward velocity of the centre of mass $c$
    ($dt = 5 \times 0.003 = 0.015$) and $a$ the action:

    | Objective | Definition                    | Sum of the `info` terms      |
    |-----------|-------------------------------|------------------------------|
    | 0: run    | $1.25 v + 3$                  | forward + alive              |
    | 1: energy | $3 - 4 \lVert a \rVert^2 + 3$ | energy_offset + ctrl + alive |

    (`info` holds each term `t` as `info["reward_t"]`; the objective is their sum, computed in
    the order shown, so the terms add up exactly.) `reward_space` is `Box(-inf, [inf, 6], (2,),
    float64)`. `info` also holds `x_position` (of the centre of mass), `x_velocity` ($v$) and
    `height` (of the torso, `qpos[2]`).

    ## Starting State
    The model's rest state (torso at height 1.4, upright; `qvel` all 0) plus
    $\mathcal{U}[-s, s]$ noise on every `qpos` and `qvel` entry, with `reset_noise_scale`
    $s = 0.01$ as in PGMORL.

    ## Episode End
    ### Termination
    Unless $1 \le$ torso height (`qpos[2]`) $\le 2$.
    ### Truncation
    After 1000 steps (`max_episode_steps` of the registry).

    ## Arguments
    | Parameter           | Type      | Default | Description                                 |
    |---------------------|-----------|---------|---------------------------------------------|
    | `reset_noise_scale` | **float** | `0.01`  | Half-width of the uniform reset noise       |
    | `contact_forces`    | **bool**  | `True`  | The observation carries the real `cfrc_ext` |
    |                     |           |         | contact forces; `False` gives PGMORL's 0s   |

    `contact_forces=False` reproduces the observation PGMORL trained on: under MuJoCo 2.0,
    which mujoco-py wrapped, `mj_step` no longer computed `cfrc_ext`, so those 84 entries were
    all zero (gym issues 1541 and 1711); MuJoCo >= 2.2 computes them when a sensor needs them,
    and this model carries one. The dynamics are the same either way, and the observation
    keeps its 376 entries. Both `gymnasium.make` and `gymnasium.make_vec` take the option.

    and the rendering arguments of gymnasium's MuJoCo envs (`render_mode`, `width`,
    `height`, `camera_id`, `camera_name`).

    ## Version History
    * v2 (this package): PGMORL's `MO-Humanoid-v2` on the official `mujoco` bindings.
      Model: gymnasium's `humanoid.xml` with PGMORL's 100 x 100 floor (see
      `mo_mujoco_envs.models`). Differences from the original: the reward is a vector (PGMORL
      returned 0 and put the objectives in `info["obj"]`); the observation and the centre of
      mass describe the state after the step, where mujoco-py left them from the last RK4
      stage of `mj_step`; `cfrc_ext` holds the contact forces, which were all zero under
      MuJoCo 2.0 (gym issues 1541, 1711; `contact_forces=False` restores the zeros); a NaN
      state terminates; simulation results differ in the last digits from mujoco-py /
      MuJoCo 2.0.
    """

    model_spec = staticmethod(models.humanoid_spec)
    frame_skip = 5
    reward_terms: ClassVar[RewardTerms] = {
        "run": ("reward_forward", "reward_alive"),
        "energy": ("reward_energy_offset", "reward_ctrl", "reward_alive"),
    }
    reward_bounds: ClassVar[RewardBounds] = {"run": (-np.inf, np.inf), "energy": (-np.inf, 6.0)}
    clip_actions = False
    fields = ("qpos", "qvel", "cinert", "cvel", "qfrc_actuator", "cfrc_ext", "subtree_com")
    forward_after_step = True
    default_reset_noise_scale = 0.01
    default_max_episode_steps = 1000
    default_camera_config: ClassVar[dict[str, Any]] = {
        "trackbodyid": 1,
        "distance": 4.0,
        "lookat": np.array((0.0, 0.0, 2.0)),
        "elevation": -20.0,
    }
    objectives = staticmethod(objectives)

    def __init__(self, *, contact_forces: bool = True, **kwargs: Any) -> None:
        super().__init__(contact_forces=contact_forces, **kwargs)
        self.contact_forces = bool(contact_forces)

    @classmethod
    def bind_fields(
        cls, fields: dict[str, np.ndarray], *, contact_forces: bool = True, **options: Any
    ) -> dict[str, np.ndarray]:
        fields = super().bind_fields(fields, **options)  # rejects any other option
        if check_bool(contact_forces, "contact_forces"):
            return fields
        # a constant the observation reads in place of MjData's contact forces
        return {**fields, "cfrc_ext": np.zeros(fields["cfrc_ext"].shape)}

    @staticmethod
    def observe(fields: Fields) -> np.ndarray:
        batch = fields["qpos"].shape[:-1]
        parts = [fields["qpos"][..., 2:], fields["qvel"]]
        parts += [fields[name].reshape(*batch, -1) for name in ("cinert", "cvel")]
        parts += [fields["qfrc_actuator"], fields["cfrc_ext"].reshape(*batch, -1)]
        return np.concatenate(parts, axis=-1)

    @staticmethod
    def snapshot(fields: Fields) -> np.ndarray:
        # subtree_com of the world body is the mass-weighted mean of all bodies' xipos: the
        # centre of mass PGMORL computed by hand.
        return np.concatenate((fields["qpos"], fields["subtree_com"][..., 0, :]), axis=-1)

    @staticmethod
    def terminated(fields: Fields) -> np.ndarray:
        height = fields["qpos"].T[2]
        return ~((HEIGHT_RANGE[0] <= height) & (height <= HEIGHT_RANGE[1]))

    @cached_property
    def _views(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, np.ndarray]]:
        # the observed parts, flattened, and the parts of a snapshot, as views of the bound
        # fields (of MjData, but for a zero cfrc_ext)
        fields = self._fields
        names = ("qpos", "qvel", "cinert", "cvel", "qfrc_actuator", "cfrc_ext")
        observed = tuple(fields[name].reshape(-1) for name in names)
        observed = (observed[0][2:], *observed[1:])
        # a copy instead of a view would freeze the observation at its first value
        assert all(map(np.shares_memory, observed, (fields[name] for name in names)))
        return observed, (fields["qpos"], fields["subtree_com"][0])

    def _reference(self, snapshot: np.ndarray) -> float:
        return snapshot.item(-3)  # the x of the centre of mass

    def _outcome(
        self, ctrl: np.ndarray, sq: float
    ) -> tuple[np.ndarray, np.ndarray, bool, dict[str, Any]]:
        # objectives and terminated on Python floats; see mo_mujoco_envs.base
        observed, (qpos, com) = self._views
        com_x, height = com.item(0), qpos.item(2)
        x_velocity = (com_x - self._before) / self.dt
        self._before = com_x
        forward = 1.25 * x_velocity
        reward_ctrl = -4.0 * sq
        info = {
            "reward_forward": forward,
            "reward_alive": 3.0,
            "reward_energy_offset": 3.0,
            "reward_ctrl": reward_ctrl,
            "x_position": com_x,
            "x_velocity": x_velocity,
            "height": height,
        }
        reward = np.array([forward + 3.0, 3.0 + reward_ctrl + 3.0])
        terminated = not (HEIGHT_RANGE[0] <= height <= HEIGHT_RANGE[1])
        return np.concatenate(observed), reward, terminated, info
