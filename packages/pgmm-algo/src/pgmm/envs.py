"""Which environments ``pgmm`` can train on, checked before any work starts."""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import VectorEnv

import mo_mujoco_envs  # noqa: F401  (registers the mo-* ids)


def trainable_env_ids() -> list[str]:
    """Registered ids with a batched vector entry point (the ones ``pgmm`` trains on)."""
    return sorted(
        env_id
        for env_id, spec in gymnasium.registry.items()
        if spec.vector_entry_point is not None and env_id.startswith("mo-")
    )


def check_env_id(env_id: str, *, argument: str = "env_id") -> None:
    """Raise ``ValueError`` naming ``argument`` if pgmm cannot train on ``env_id``; suggest ids."""
    known = trainable_env_ids()
    spec = gymnasium.registry.get(env_id)
    if spec is not None and spec.vector_entry_point is not None:
        return
    close = difflib.get_close_matches(env_id, known, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    if spec is not None:
        raise ValueError(
            f"{argument}: {env_id!r} has no batched vector entry point, which pgmm needs{hint} "
            "(`pgmm envs` lists the ones it can train on)"
        )
    raise ValueError(f"{argument}: unknown environment {env_id!r}{hint} (`pgmm envs` lists them)")


def vector_reward_dim(env: VectorEnv) -> int:
    """Objectives of a multi-objective vector env: its ``reward_dim`` (as mo_mujoco_envs' and
    MO-Gymnasium's envs have), else the length of its ``single_reward_space``."""
    reward_dim = getattr(env, "reward_dim", None)
    if reward_dim is None:
        space = getattr(env, "single_reward_space", None)
        if space is None:
            raise ValueError(
                "env: expected a multi-objective vector env (with reward_dim or "
                f"single_reward_space), got {type(env).__name__}"
            )
        reward_dim = space.shape[0]
    return int(reward_dim)


def space_size(space: gymnasium.Space[Any], name: str) -> int:
    """Number of values in one element of ``space`` (the product of its shape)."""
    if space.shape is None:
        raise ValueError(f"{name}: expected a space with a shape, got {space!r}")
    return int(np.prod(space.shape))


@dataclass(frozen=True)
class EnvDims:
    """Sizes of one copy of an environment."""

    obs_dim: int
    act_dim: int
    reward_dim: int
    max_episode_steps: int | None
    objective_names: tuple[str, ...]


def env_dims(env_id: str) -> EnvDims:
    """Observation, action and reward sizes of ``env_id``, read off a one-copy vector env."""
    check_env_id(env_id)
    env = gymnasium.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point")
    try:
        m = vector_reward_dim(env)
        robot = getattr(env, "env_class", None)  # our MuJoCo envs name their objectives
        reward_names = getattr(robot, "reward_names", None)
        names = tuple(reward_names()) if reward_names is not None else ()
        return EnvDims(
            obs_dim=space_size(env.single_observation_space, "observation space"),
            act_dim=space_size(env.single_action_space, "action space"),
            reward_dim=m,
            max_episode_steps=gymnasium.registry[env_id].max_episode_steps,
            objective_names=names if len(names) == m else tuple(f"F{i + 1}" for i in range(m)),
        )
    finally:
        env.close()


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def physics_threads(threads: int | None, copies: int) -> int:
    """Threads to step ``copies`` env copies with: ``threads`` (or every available CPU when it
    is ``None``), never more than the copies, since a thread steps whole copies.

    Examples
    --------
    >>> physics_threads(8, 3)
    3
    >>> physics_threads(2, 24)
    2
    """
    wanted = available_cpus() if threads is None else threads
    return max(1, min(wanted, copies))
