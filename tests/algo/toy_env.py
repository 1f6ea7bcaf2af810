"""A tiny, fast, pure-numpy multi-objective vector env for the PPO core's tests.

A point mass on a plane starts near the origin; each objective i rewards progress towards its
own target g_i on the unit circle (at angles 2πi/(m+1), so the targets pull apart): the reward
is the decrease of the distance to g_i, so an episode's return is d_i(start) − d_i(end), at most
about 1. Observation ``(x, y, t / max_episode_steps)``; action a ∈ [−1, 1]² moves the point by
``0.1·a``. Leaving the square |x|, |y| ≤ ``arena`` terminates the episode; reaching
``max_episode_steps`` truncates it. Autoreset in gymnasium's SAME_STEP mode, with a dense
``info["final_obs"]``; env i of a ``reset(seed=s)`` is seeded with ``s + i``.

Reuse elsewhere with ``from tests.algo.toy_env import make_toy_vector_env`` (run pytest from
the repository root).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

STEP_SIZE = 0.1


class ToyPointMassVectorEnv(VectorEnv):
    """``num_envs`` point masses, each with ``reward_dim`` targets (see the module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int,
        *,
        reward_dim: int = 2,
        max_episode_steps: int = 50,
        arena: float = 2.0,
        seed: int | None = None,
    ) -> None:
        if num_envs <= 0:
            raise ValueError(f"num_envs: expected a positive integer, got {num_envs}")
        if reward_dim < 2:
            raise ValueError(f"reward_dim: expected at least 2 objectives, got {reward_dim}")
        self.num_envs = num_envs
        self.reward_dim = reward_dim
        self.max_episode_steps = max_episode_steps
        self.arena = arena
        angles = 2.0 * np.pi * np.arange(reward_dim) / (reward_dim + 1)
        self.targets = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # [m, 2]
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (3,), np.float64)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.single_reward_space = spaces.Box(-np.inf, np.inf, (reward_dim,), np.float64)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.reward_space = batch_space(self.single_reward_space, num_envs)
        self._rngs = self._make_rngs(seed)
        self._pos = np.zeros((num_envs, 2))
        self._time = np.zeros(num_envs, dtype=np.int64)

    def _make_rngs(self, seed: int | list[int] | None) -> list[np.random.Generator]:
        if seed is None:
            return [np.random.default_rng() for _ in range(self.num_envs)]
        if isinstance(seed, list):  # one seed per env, as gymnasium's vector envs take
            if len(seed) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seed)}")
            return [np.random.default_rng(s) for s in seed]
        return [np.random.default_rng(seed + i) for i in range(self.num_envs)]

    def _reset_envs(self, idx: np.ndarray) -> None:
        for i in idx:
            self._pos[i] = self._rngs[i].uniform(-0.1, 0.1, size=2)
        self._time[idx] = 0

    def _obs(self) -> np.ndarray:
        return np.column_stack([self._pos, self._time / self.max_episode_steps])

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._rngs = self._make_rngs(seed)
        self._reset_envs(np.arange(self.num_envs))
        return self._obs(), {}

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions: expected shape ({self.num_envs}, 2), got {actions.shape}")
        before = self._distances()
        self._pos = self._pos + STEP_SIZE * np.clip(actions, -1.0, 1.0)
        self._time += 1
        rewards = before - self._distances()
        terminated = np.abs(self._pos).max(axis=1) > self.arena
        truncated = (self._time >= self.max_episode_steps) & ~terminated
        obs = self._obs()
        info: dict[str, Any] = {}
        done = terminated | truncated
        if done.any():
            info["final_obs"] = np.where(done[:, None], obs, 0.0)
            info["_final_obs"] = done
            idx = np.flatnonzero(done)
            self._reset_envs(idx)
            obs[idx] = self._obs()[idx]
        return obs, rewards, terminated, truncated, info

    def _distances(self) -> np.ndarray:
        return np.linalg.norm(self._pos[:, None, :] - self.targets[None], axis=2)


def make_toy_vector_env(
    num_envs: int,
    *,
    reward_dim: int = 2,
    seed: int | None = None,
    max_episode_steps: int = 50,
    arena: float = 2.0,
) -> ToyPointMassVectorEnv:
    """A :class:`ToyPointMassVectorEnv`; ``seed`` seeds env i with ``seed + i``."""
    return ToyPointMassVectorEnv(
        num_envs,
        reward_dim=reward_dim,
        max_episode_steps=max_episode_steps,
        arena=arena,
        seed=seed,
    )
