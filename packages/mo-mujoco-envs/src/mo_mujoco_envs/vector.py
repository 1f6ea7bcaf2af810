"""A batched vector env: N copies of one robot, stepped in C on a thread pool.

One ``MjModel``, N ``MjData`` (a persistent :class:`mujoco.batch.Batch`), stepped
``frame_skip`` substeps per control step by MuJoCo's own threads; observations, rewards and
terminations come from the robot's batched functions (``mo_mujoco_envs.base``) applied once to
``(N, ...)`` arrays bound to the batch's state. No per-env Python runs in a step, except to
draw the reset noise of the envs that reset.

Examples
--------
>>> import gymnasium
>>> import mo_mujoco_envs
>>> envs = gymnasium.make_vec("mo-Hopper-v3", num_envs=4)
>>> type(envs).__name__, envs.reward_space.shape  # one env's rewards, as MO-Gymnasium
('MOMujocoVectorEnv', (3,))
>>> obs, info = envs.reset(seed=0)
>>> obs, rewards, terminated, truncated, info = envs.step(envs.action_space.sample())
>>> obs.shape, rewards.shape, terminated.shape
((4, 11), (4, 3), (4,))
>>> envs.close()

The robot's options and whether the env clips actions, as PGMORL ran Humanoid:

>>> humanoids = gymnasium.make_vec("mo-Humanoid-v2", num_envs=2, contact_forces=False)
>>> humanoids.clip_actions, humanoids.env_options
(False, {'contact_forces': False})
>>> humanoids.close()
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable
from typing import Any, TypeGuard

import mujoco
import mujoco.batch
import numpy as np
from gymnasium.spaces import Box
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mo_mujoco_envs.ant import MOAntEnv
from mo_mujoco_envs.base import MOMujocoEnv, check_noise_scale, initial_state
from mo_mujoco_envs.half_cheetah import MOHalfCheetahEnv
from mo_mujoco_envs.hopper import MOHopperEnv, MOHopperV3Env
from mo_mujoco_envs.humanoid import MOHumanoidEnv
from mo_mujoco_envs.swimmer import MOSwimmerEnv
from mo_mujoco_envs.walker2d import MOWalker2dEnv

__all__ = ["MOMujocoVectorEnv"]


def _is_int(value: object) -> TypeGuard[int | np.integer[Any]]:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _positive_int(value: object, name: str) -> int:
    if not _is_int(value) or value < 1:
        raise ValueError(f"{name}: expected a positive integer, got {value!r}")
    return int(value)


class MOMujocoVectorEnv(VectorEnv):
    """``num_envs`` copies of the robot ``env_class``, batched; see the module docstring.

    Parameters
    ----------
    env_class : type of MOMujocoEnv
        The robot, e.g. :class:`mo_mujoco_envs.hopper.MOHopperV3Env`.
    num_envs : int
        Number of copies N.
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (default; gymnasium's semantics: the step after an episode ends resets
        that env and returns its first observation, zero reward, ``terminated = truncated =
        False``) or ``SAME_STEP`` (a finished env is reset within the step that ends its
        episode: its row of the returned observation starts the next episode, and
        ``info["final_obs"]`` (N, obs_dim) holds the last observation of the finished episodes
        in the rows where ``info["_final_obs"]`` is True). In both modes the ``info`` rows
        describe the transition whose reward is returned (zero reward terms in a reset row).
    num_threads : int, optional
        Threads stepping the batch, the caller's included; default ``min(2, os.cpu_count())``.
    max_episode_steps : int, optional
        Steps after which an episode is truncated; default the registry's (500, Humanoid 1000).
    reset_noise_scale : float, optional
        As for the single env.
    **options
        The robot's own keyword options, as for the single env (Humanoid: ``contact_forces``).

    Attributes
    ----------
    env_class : type of MOMujocoEnv
        The robot.
    clip_actions : bool
        ``env_class.clip_actions``: whether ``step`` clips the actions to the action box
        before they reach the simulation and the objectives (Humanoid: False, its energy
        objective penalises the actions as given). Training code reads it to let the
        environment decide whether actions are clipped.
    env_options : dict
        The robot options given, e.g. ``{"contact_forces": False}``.
    max_episode_steps, num_threads, reset_noise_scale, autoreset_mode
        As given, defaults resolved.

    Notes
    -----
    ``reset(seed=s)`` seeds env i with ``s + i`` (``seed`` may also be a list of N seeds), so
    env i follows exactly the trajectory of a single env reset with seed ``s + i`` given the
    same actions: both step MuJoCo identically and share the robot's functions. ``reset``
    ignores ``options``, as the single envs do.
    """

    def __init__(
        self,
        env_class: type[MOMujocoEnv],
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        max_episode_steps: int | None = None,
        reset_noise_scale: float | None = None,
        **options: Any,
    ) -> None:
        if not (isinstance(env_class, type) and issubclass(env_class, MOMujocoEnv)):
            raise ValueError(f"env_class: expected a subclass of MOMujocoEnv, got {env_class!r}")
        self.env_class = env_class
        self.clip_actions = env_class.clip_actions
        self.num_envs = _positive_int(num_envs, "num_envs")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(
                "autoreset_mode: expected AutoresetMode.NEXT_STEP or AutoresetMode.SAME_STEP "
                f"(or 'NextStep', 'SameStep'), got {autoreset_mode!r}"
            )
        self.autoreset_mode = mode
        if num_threads is None:
            num_threads = min(2, os.cpu_count() or 1)
        self.num_threads = _positive_int(num_threads, "num_threads")
        if max_episode_steps is None:
            max_episode_steps = env_class.default_max_episode_steps
        self.max_episode_steps = _positive_int(max_episode_steps, "max_episode_steps")
        if reset_noise_scale is None:
            reset_noise_scale = env_class.default_reset_noise_scale
        self.reset_noise_scale = check_noise_scale(reset_noise_scale)

        self.model = env_class.build_model()
        self.dt = float(self.model.opt.timestep * env_class.frame_skip)
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self._batch = mujoco.batch.Batch(
            self.model, self.num_envs, nthread=self.num_threads, persistent=True
        )
        self._fields = env_class.bind_fields(
            {name: self._batch.bind(name) for name in env_class.fields}, **options
        )
        self.env_options = dict(options)
        self._qpos = self._batch.bind("qpos")
        self._qvel = self._batch.bind("qvel")
        self._ctrl = self._batch.bind("ctrl")
        self._init_qpos = self.model.qpos0.copy()
        self._init_qvel = np.zeros(self.model.nv)
        self._stage = (
            mujoco.mjtStage.mjSTAGE_ACC
            if env_class.forward_after_step
            else mujoco.mjtStage.mjSTAGE_NONE
        )
        self._reward_term_names = sorted({t for ts in env_class.reward_terms.values() for t in ts})

        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._batch.forward()
        self._before = env_class.snapshot(self._fields)

        obs_dim = env_class.observe(self._fields).shape[-1]
        self.single_observation_space = Box(-np.inf, np.inf, shape=(obs_dim,), dtype=np.float64)
        low, high = self.model.actuator_ctrlrange.T
        self.single_action_space = Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self._action_low, self._action_high = low.copy(), high.copy()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        # MO-Gymnasium's vector envs and wrappers read `reward_space` as one env's (m,) space
        # (e.g. its vector MORecordEpisodeStatistics sizes its buffers from reward_space.shape[0]).
        self.single_reward_space = env_class.make_reward_space()
        self.reward_space = self.single_reward_space
        self.reward_dim = self.single_reward_space.shape[0]

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        seeds = self._env_seeds(seed)
        if _is_int(seed):
            super().reset(seed=int(seed))  # seeds the vector env's own np_random too
        for i, env_seed in enumerate(seeds):
            if env_seed is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(env_seed)
        self._reset_envs(np.arange(self.num_envs))
        self._autoreset[:] = False
        return self.env_class.observe(self._fields), {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        n, env_class = self.num_envs, self.env_class
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (n, *self._action_low.shape):
            raise ValueError(
                f"actions: expected shape {(n, *self._action_low.shape)}, got {actions.shape}"
            )
        if not np.isfinite(actions).all():
            rows = np.flatnonzero(~np.isfinite(actions).all(axis=1)).tolist()
            raise ValueError(f"actions: expected finite values, got non-finite rows {rows}")
        if env_class.clip_actions:
            actions = np.clip(actions, self._action_low, self._action_high)
        self._ctrl[...] = actions

        # NEXT_STEP: the envs whose episode ended last step reset now, instead of stepping.
        resetting = None
        if self.autoreset_mode is AutoresetMode.NEXT_STEP and self._autoreset.any():
            resetting = self._autoreset.copy()
            self._reset_envs(np.flatnonzero(resetting))
            self._batch.step(~resetting, nstep=env_class.frame_skip, stage=self._stage)
        else:
            self._batch.step(nstep=env_class.frame_skip, stage=self._stage)

        fields = self._fields
        after = env_class.snapshot(fields)
        # A reset env did not step: its `before` (set by the reset) equals `after`.
        objectives, raw_info = env_class.objectives(self._before, after, actions, self.dt)
        rewards = np.stack(objectives, axis=-1)
        # Fresh (N,) arrays: constant terms broadcast, views of `after` copied.
        info = {
            key: np.full(n, value) if np.ndim(value) == 0 else value.copy()
            for key, value in raw_info.items()
        }
        obs = env_class.observe(fields)
        terminated = env_class.terminated(fields)
        self._elapsed += 1
        if resetting is not None:
            rewards[resetting] = 0.0
            for name in self._reward_term_names:
                info[name][resetting] = 0.0
            terminated[resetting] = False
            self._elapsed[resetting] = 0
        truncated = self._elapsed >= self.max_episode_steps
        self._before = after
        done = terminated | truncated

        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            self._autoreset = done
        else:
            final_obs = np.zeros_like(obs)
            if done.any():
                final_obs[done] = obs[done]
                self._reset_envs(np.flatnonzero(done))
                obs[done] = env_class.observe(fields)[done]
            info["final_obs"] = final_obs
            info["_final_obs"] = done.copy()
        return obs, rewards, terminated, truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        self._batch = None

    def _env_seeds(self, seed: int | list[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if _is_int(seed):
            return [int(seed) + i for i in range(self.num_envs)]
        if not isinstance(seed, Iterable):
            raise TypeError(
                f"seed: expected an int or a list of {self.num_envs} seeds, got {seed!r}"
            )
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(
                f"seed: expected an int or a list of {self.num_envs} seeds, got {seed!r}"
            )
        return seeds

    def _reset_envs(self, ids: np.ndarray) -> None:
        """Reset the envs ``ids`` (sorted) to a start state drawn from their generators.

        Also takes the snapshot that the next step's objectives compare against, for all envs.
        """
        self._batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        if self.reset_noise_scale > 0.0:  # else the reset's rest state is the start state
            for i in ids:
                if self._rngs[i] is None:
                    self._rngs[i], _ = seeding.np_random()
                qpos, qvel = initial_state(
                    self._init_qpos, self._init_qvel, self.reset_noise_scale, self._rngs[i]
                )
                self._qpos[i] = qpos
                self._qvel[i] = qvel
        self._batch.forward(ids)
        self._elapsed[ids] = 0
        self._before = self.env_class.snapshot(self._fields)


# Registry entry points: strings naming these, rather than callables, keep EnvSpec.to_json working.
half_cheetah_v2 = functools.partial(MOMujocoVectorEnv, MOHalfCheetahEnv)
hopper_v2 = functools.partial(MOMujocoVectorEnv, MOHopperEnv)
hopper_v3 = functools.partial(MOMujocoVectorEnv, MOHopperV3Env)
swimmer_v2 = functools.partial(MOMujocoVectorEnv, MOSwimmerEnv)
walker2d_v2 = functools.partial(MOMujocoVectorEnv, MOWalker2dEnv)
ant_v2 = functools.partial(MOMujocoVectorEnv, MOAntEnv)
humanoid_v2 = functools.partial(MOMujocoVectorEnv, MOHumanoidEnv)
