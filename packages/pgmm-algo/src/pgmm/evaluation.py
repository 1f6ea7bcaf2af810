"""Objective vectors F(π) of K policies from evaluation episodes.

As PGMORL does, F(π) is the mean raw (undiscounted, unscaled) episode return vector of the
policy, acting deterministically (the Gaussian's mean) by default. Evaluation reads each
policy's observation moments but never updates them, and the env steps it spends are reported
in :attr:`EvaluationResult.num_steps`, apart from the learning budget.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pgmm.normalization import NORM_EPS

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
    seed: int | Sequence[int] | None = None,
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
        until all are done, but those steps are not counted. The env receives the actions as
        they are and clips them to its action box if it does so (all but Humanoid).
    policy : StackedPolicy
        The K policies; their normalisers are used as they are. To evaluate several stacks in
        one pass, evaluate :meth:`StackedPolicy.concatenate` of them.
    episodes_per_policy : int, default 1
        n, the number of episodes per policy.
    deterministic : bool, default True
        Act with the Gaussian's mean; if False sample (with ``rng``).
    seed : int or sequence of int, optional
        Passed to ``env.reset`` (one seed per env for a sequence).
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

    # Episode slots: env e of a policy fills slots first_slot[e] .. first_slot[e] + quota[e] - 1.
    quota_e = n // e + (np.arange(e) < n % e)
    first_slot_e = np.concatenate([[0], np.cumsum(quota_e)[:-1]])
    quota, first_slot = np.tile(quota_e, k), np.tile(first_slot_e, k)
    finished = np.zeros(n_envs, dtype=np.int64)
    active = quota > 0
    num_active = int(active.sum())
    episode_returns = np.zeros((k, n, m))
    episode_lengths = np.zeros((k, n), dtype=np.int64)
    # Envs past their quota keep accumulating here; their sums are never read.
    running_return = np.zeros((n_envs, m))
    running_length = np.zeros(n_envs, dtype=np.int64)
    act = _DeterministicActor(policy, e) if deterministic else None

    # gymnasium types VectorEnv.reset's seed as int | None; its vector envs (and ours) also
    # take a list of per-env seeds.
    obs, _ = env.reset(seed=seed if seed is None or isinstance(seed, int) else list(seed))  # type: ignore[arg-type]
    while num_active:
        obs_k = np.asarray(obs, dtype=np.float64).reshape(k, e, d)
        actions = act(obs_k) if act is not None else policy.act(obs_k, rng=rng)[0]
        obs, reward, terminated, truncated, _ = env.step(actions.reshape(n_envs, -1))
        running_return += np.asarray(reward, dtype=np.float64).reshape(n_envs, m)
        running_length += 1
        done = np.asarray(terminated) | np.asarray(truncated)
        if not done.any():
            continue
        ended = np.flatnonzero(active & done)
        for i in ended:
            slot = first_slot[i] + finished[i]
            episode_returns[i // e, slot] = running_return[i]
            episode_lengths[i // e, slot] = running_length[i]
            finished[i] += 1
            if finished[i] == quota[i]:
                active[i] = False
                num_active -= 1
        idx = np.flatnonzero(done)
        running_return[idx] = 0.0
        running_length[idx] = 0
    return EvaluationResult(
        objectives=episode_returns.mean(axis=1),
        episode_returns=episode_returns,
        episode_lengths=episode_lengths,
        num_steps=int(episode_lengths.sum()),
    )


class _DeterministicActor:
    """The Gaussian's mean for raw observations ``[K, E, obs_dim]``: the numbers of
    ``policy.act(obs, deterministic=True)[0]``, with the normaliser's scale computed once
    (evaluation never updates the moments) and preallocated buffers."""

    def __init__(self, policy: StackedPolicy, e: int) -> None:
        self.policy = policy
        k, d = policy.num_policies, policy.obs_dim
        self.mean = policy.obs_mean.numpy()[:, None]
        self.std = np.sqrt(policy.obs_var.numpy() + NORM_EPS)[:, None]
        self.clip = policy.obs_clip
        self.x64 = np.empty((k, e, d))
        self.x32 = np.empty((k, e, d), dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x64, x32 = self.x64, self.x32
        if self.policy.normalize_obs:
            np.subtract(obs, self.mean, out=x64)
            np.divide(x64, self.std, out=x64)
            if self.clip is not None:
                np.clip(x64, -self.clip, self.clip, out=x64)
            np.copyto(x32, x64, casting="same_kind")
        else:
            np.copyto(x32, obs, casting="same_kind")
        return self.policy.forward_numpy(x32)[0]
