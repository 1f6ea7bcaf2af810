"""Objective vectors F(π) of K policies from evaluation episodes.

As PGMORL does, F(π) is the mean raw (undiscounted, unscaled) episode return vector of the
policy, acting deterministically (the Gaussian's mean) by default. Evaluation reads each
policy's observation moments but never updates them, and the env steps it spends are reported
in :attr:`EvaluationResult.num_steps`, apart from the learning budget.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gymnasium.vector import VectorEnv

    from pgmm.nets import StackedPolicy

__all__ = ["EvaluationResult", "evaluate"]


@dataclass(frozen=True)
class EvaluationResult:
    """Result of :func:`evaluate`.

    Attributes
    ----------
    objectives : ndarray [K, m]
        Mean raw undiscounted episode return of each policy.
    episode_returns : ndarray [K, n, m]
        Return of each of the n episodes per policy.
    episode_lengths : ndarray [K, n]
        Their lengths.
    num_steps : int
        Env steps of the counted episodes (steps of envs idling after their last counted
        episode are excluded).
    """

    objectives: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    num_steps: int


def evaluate(
    env: VectorEnv,
    policy: StackedPolicy,
    /,
    *,
    episodes_per_policy: int = 1,
    deterministic: bool = True,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
) -> EvaluationResult:
    """Run ``episodes_per_policy`` episodes of each of K policies and average their returns.

    Parameters
    ----------
    env : gymnasium.vector.VectorEnv
        ``K·E`` envs in SAME_STEP autoreset mode; env i belongs to policy ``i // E``. It is
        reset at the start. The episodes of a policy are spread over its E envs (env e runs
        ``n // E`` or ``n // E + 1`` episodes one after another), so ``E = n`` is the fastest
        layout; envs that have finished their episodes keep being stepped by the vector env
        until all are done, but those steps are not counted.
    policy : StackedPolicy
        The K policies; their normalisers are used as they are.
    episodes_per_policy : int, default 1
        n, the number of episodes per policy.
    deterministic : bool, default True
        Act with the Gaussian's mean; if False sample (with ``rng``).
    seed : int, optional
        Passed to ``env.reset``.
    rng : numpy.random.Generator, optional
        Randomness of stochastic actions.

    Returns
    -------
    EvaluationResult
    """
    k = policy.num_policies
    n_envs = int(env.num_envs)
    if n_envs % k:
        raise ValueError(
            f"env: expected a number of envs divisible by the {k} policies, got {n_envs}"
        )
    if not isinstance(episodes_per_policy, int | np.integer) or episodes_per_policy <= 0:
        raise ValueError(
            f"episodes_per_policy: expected a positive integer, got {episodes_per_policy!r}"
        )
    e, n = n_envs // k, int(episodes_per_policy)
    d, m = policy.obs_dim, policy.reward_dim
    low = np.asarray(env.single_action_space.low, dtype=np.float32)
    high = np.asarray(env.single_action_space.high, dtype=np.float32)

    # Episode slots: env e of a policy fills slots first_slot[e] .. first_slot[e] + quota[e] - 1.
    quota_e = n // e + (np.arange(e) < n % e)
    first_slot_e = np.concatenate([[0], np.cumsum(quota_e)[:-1]])
    quota, first_slot = np.tile(quota_e, k), np.tile(first_slot_e, k)
    finished = np.zeros(n_envs, dtype=np.int64)
    active = quota > 0
    episode_returns = np.zeros((k, n, m))
    episode_lengths = np.zeros((k, n), dtype=np.int64)
    running_return = np.zeros((n_envs, m))
    running_length = np.zeros(n_envs, dtype=np.int64)
    num_steps = 0

    obs, _ = env.reset(seed=seed)
    while active.any():
        obs_k = np.asarray(obs, dtype=np.float64).reshape(k, e, d)
        actions = policy.act(obs_k, deterministic=deterministic, rng=rng)[0]
        env_actions = np.clip(actions.reshape(n_envs, -1), low, high)
        obs, reward, terminated, truncated, _ = env.step(env_actions)
        reward = np.asarray(reward, dtype=np.float64).reshape(n_envs, m)
        num_steps += int(active.sum())
        running_return[active] += reward[active]
        running_length[active] += 1
        ended = np.flatnonzero(active & (np.asarray(terminated) | np.asarray(truncated)))
        for i in ended:
            slot = first_slot[i] + finished[i]
            episode_returns[i // e, slot] = running_return[i]
            episode_lengths[i // e, slot] = running_length[i]
            finished[i] += 1
            active[i] = finished[i] < quota[i]
        running_return[ended] = 0.0
        running_length[ended] = 0
    return EvaluationResult(
        objectives=episode_returns.mean(axis=1),
        episode_returns=episode_returns,
        episode_lengths=episode_lengths,
        num_steps=num_steps,
    )
