"""Roll out K policies together through one vector env of K·E copies.

Env i belongs to policy ``i // E``. Each step is one batched forward of the whole
:class:`~pgmm.nets.StackedPolicy` and one step of the vector env, which must autoreset in
gymnasium's SAME_STEP mode: when an episode ends, ``step`` returns the first observation of the
next episode and puts the last one of the finished episode in ``info["final_obs"]`` (dense
``(N, obs_dim)`` float array or gymnasium's object array, valid where ``info["_final_obs"]``).
The rollout keeps those final observations so that GAE bootstraps a time-limit truncation
from V(final obs) instead of cutting it like a termination.

The collector holds what belongs to the envs rather than to a policy: their current
observations, the per-env discounted-return accumulators of the reward scaler and the raw
returns of the episodes in progress. The normalisers' moments belong to the policies
(buffers of the stack), so a policy copied elsewhere takes them along.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from pgmm.ppo import merge_moments_, scale_rewards_

if TYPE_CHECKING:
    from gymnasium.vector import VectorEnv

    from pgmm.config import PPOConfig
    from pgmm.nets import StackedPolicy

__all__ = ["Rollout", "RolloutCollector"]


@dataclass(frozen=True)
class Rollout:
    """What K policies did in T steps of their E envs each; arrays lead with ``[K, T, E]``.

    Attributes
    ----------
    obs : ndarray [K, T, E, obs_dim] float64
        Raw observations at which the actions were taken.
    actions : ndarray [K, T, E, act_dim] float32
        Unclipped Gaussian samples (the env received them clipped to the action bounds).
    log_prob : ndarray [K, T, E] float32
        Their log-probabilities under the behaviour policy as it was when acting.
    values : ndarray [K, T, E, m] float32
        The behaviour critic's V(s_t) when acting (scaled-reward units).
    next_values : ndarray [K, T, E, m] float32
        V(s_{t+1}) of the same episode, as GAE needs it: V of the next observation, of the
        episode's final observation at a time-limit truncation, 0 at a termination; from the
        behaviour critic (the last step's from the critic after the rollout).
    rewards : ndarray [K, T, E, m] float32
        Rewards used for learning: scaled by the return std and clipped if reward scaling is
        on, else the raw rewards.
    raw_rewards : ndarray [K, T, E, m] float64
        The env's reward vectors.
    terminated, truncated : ndarray [K, T, E] bool
        How the episode ended at step t, if it did.
    final_obs : ndarray [K, T, E, obs_dim] float64
        Last observation of the episode that ended at step t (zeros where none ended).
    last_obs : ndarray [K, E, obs_dim] float64
        Observations after the last step (to bootstrap the unfinished episodes).
    episode_returns : list of ndarray [n_k, m]
        Raw undiscounted returns of the episodes that ended during the rollout, per policy,
        in the order they ended (an episode counts in full, including steps from earlier
        rollouts if the collector was not reset in between).
    episode_lengths : list of ndarray [n_k]
        Their lengths.
    episode_envs : list of ndarray [n_k]
        Which of the policy's E env copies each of them ran in.
    num_steps : int
        Env steps spent collecting it, K·T·E.
    """

    obs: np.ndarray
    actions: np.ndarray
    log_prob: np.ndarray
    values: np.ndarray
    next_values: np.ndarray
    rewards: np.ndarray
    raw_rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_obs: np.ndarray
    last_obs: np.ndarray
    episode_returns: list[np.ndarray]
    episode_lengths: list[np.ndarray]
    episode_envs: list[np.ndarray]
    num_steps: int

    @property
    def num_policies(self) -> int:
        """K."""
        return self.log_prob.shape[0]

    @property
    def rollout_length(self) -> int:
        """T, steps per env."""
        return self.log_prob.shape[1]

    @property
    def envs_per_policy(self) -> int:
        """E."""
        return self.log_prob.shape[2]

    @property
    def dones(self) -> np.ndarray:
        """``terminated | truncated`` [K, T, E]: the episode ended at step t."""
        return self.terminated | self.truncated

    def select(self, indices: list[int]) -> Rollout:
        """The data of the policies at ``indices`` (repeats allowed), as a new rollout.

        ``num_steps`` is kept: selecting or repeating data spends no env steps.
        """
        idx = np.asarray(indices, dtype=np.int64)
        values: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                values[f.name] = value[idx]
            elif isinstance(value, list):
                values[f.name] = [value[i].copy() for i in idx]
            else:
                values[f.name] = value
        return Rollout(**values)

    def first_episode_returns(self) -> np.ndarray | None:
        """[K, m] mean return of the first episode of each env copy, or None if some policy
        finished no episode.

        Only the first episode of each copy counts: among several per copy, the ones that end
        within the rollout are biased towards short episodes; the first one of a copy reset at
        the start of the rollout is not.
        """
        means = []
        for returns, envs in zip(self.episode_returns, self.episode_envs, strict=True):
            if len(envs) == 0:
                return None
            _, first = np.unique(envs, return_index=True)
            means.append(returns[first].mean(axis=0))
        return np.stack(means)

    def replicate(self, num: int) -> Rollout:
        """``num`` copies of each policy's data; copy j of policy k at index ``k * num + j``.

        Matches :meth:`pgmm.nets.StackedPolicy.replicate`, e.g. to adapt n copies of the
        meta-policy from the meta-policy's own data.
        """
        return self.select([k for k in range(self.num_policies) for _ in range(num)])


class RolloutCollector:
    """Collect :class:`Rollout` s of K policies from a vector env of K·E copies.

    Parameters
    ----------
    env : gymnasium.vector.VectorEnv
        ``num_envs = K·E`` copies in SAME_STEP autoreset mode with vector rewards
        ``(num_envs, m)`` (``env.reward_dim`` or ``env.single_reward_space`` gives m). The
        collector steps it and :meth:`close` closes it.
    num_policies : int
        K. Env i belongs to policy ``i // E``.
    config : PPOConfig
        Uses ``gamma``, ``scale_rewards`` and ``reward_clip`` (the reward scaler's settings).
    seed : int, optional
        Seed of the first :meth:`reset`.
    """

    def __init__(
        self,
        env: VectorEnv,
        num_policies: int,
        *,
        config: PPOConfig,
        seed: int | None = None,
    ) -> None:
        num_envs = int(env.num_envs)
        if not isinstance(num_policies, int | np.integer) or num_policies <= 0:
            raise ValueError(f"num_policies: expected a positive integer, got {num_policies!r}")
        if num_envs % num_policies:
            raise ValueError(
                f"env: expected a number of envs divisible by num_policies={num_policies}, "
                f"got {num_envs}"
            )
        _check_autoreset_mode(env)
        self.env = env
        self.num_policies = int(num_policies)
        self.envs_per_policy = num_envs // self.num_policies
        self.gamma = float(config.gamma)
        self.scale_rewards = bool(config.scale_rewards)
        self.reward_clip = config.reward_clip
        self.obs_dim = int(np.prod(env.single_observation_space.shape))
        self.act_dim = int(np.prod(env.single_action_space.shape))
        reward_dim = getattr(env, "reward_dim", None)
        if reward_dim is None:
            reward_dim = env.single_reward_space.shape[0]
        self.reward_dim = int(reward_dim)
        self._low = np.asarray(env.single_action_space.low, dtype=np.float32)
        self._high = np.asarray(env.single_action_space.high, dtype=np.float32)
        self._obs = np.zeros((num_envs, self.obs_dim))
        self._discounted = np.zeros((num_envs, self.reward_dim))
        self._episode_return = np.zeros((num_envs, self.reward_dim))
        self._episode_length = np.zeros(num_envs, dtype=np.int64)
        self.reset(seed=seed)

    def reset(self, *, seed: int | None = None) -> None:
        """Start fresh episodes: reset the env (env i with ``seed + i``), zero the return
        accumulators and reseed the action noise (:attr:`rng`) from ``seed``.

        Resetting before every rollout, with a seed derived from a counter, makes a run
        reproducible without checkpointing simulator state.
        """
        obs, _ = self.env.reset(seed=seed)
        np.copyto(self._obs, np.asarray(obs, dtype=np.float64).reshape(self._obs.shape))
        self._discounted[...] = 0.0
        self._episode_return[...] = 0.0
        self._episode_length[...] = 0
        # a stream distinct from the envs' (which gymnasium seeds from seed + i)
        self.rng = np.random.default_rng(None if seed is None else [seed, 0x5EED])

    def close(self) -> None:
        """Close the env."""
        self.env.close()

    def collect(
        self,
        policy: StackedPolicy,
        num_steps_per_env: int,
        *,
        update_normalizers: bool = True,
        rng: np.random.Generator | None = None,
    ) -> Rollout:
        """Run ``policy`` for ``num_steps_per_env`` steps of every env.

        With ``update_normalizers`` each policy's observation moments absorb every observation
        it acts on, and its return moments every step's discounted returns, before use (as
        gym's normalising wrappers do); otherwise the moments are only read. Episodes carry
        over between calls; ``policy`` may be a different stack of the same K at each call.
        The action noise comes from ``rng``, by default the collector's :attr:`rng`.
        """
        k, e, n = self.num_policies, self.envs_per_policy, self.env.num_envs
        if policy.num_policies != k:
            raise ValueError(f"policy: expected a stack of {k} policies, got {policy.num_policies}")
        sizes = (policy.obs_dim, policy.act_dim, policy.reward_dim)
        if sizes != (self.obs_dim, self.act_dim, self.reward_dim):
            raise ValueError(
                f"policy: expected (obs_dim, act_dim, reward_dim) = "
                f"{(self.obs_dim, self.act_dim, self.reward_dim)} of the env, got {sizes}"
            )
        if not isinstance(num_steps_per_env, int | np.integer) or num_steps_per_env <= 0:
            raise ValueError(
                f"num_steps_per_env: expected a positive integer, got {num_steps_per_env!r}"
            )
        t_len, d, a, m = int(num_steps_per_env), self.obs_dim, self.act_dim, self.reward_dim
        obs_buf = np.empty((k, t_len, e, d))
        actions = np.empty((k, t_len, e, a), dtype=np.float32)
        log_prob = np.empty((k, t_len, e), dtype=np.float32)
        values = np.empty((k, t_len, e, m), dtype=np.float32)
        final_values = np.zeros((k, t_len, e, m), dtype=np.float32)
        rewards = np.empty((k, t_len, e, m), dtype=np.float32)
        raw_rewards = np.empty((k, t_len, e, m))
        terminated = np.empty((k, t_len, e), dtype=bool)
        truncated = np.empty((k, t_len, e), dtype=bool)
        final_obs = np.zeros((k, t_len, e, d))
        episode_returns: list[list[np.ndarray]] = [[] for _ in range(k)]
        episode_lengths: list[list[int]] = [[] for _ in range(k)]
        episode_envs: list[list[int]] = [[] for _ in range(k)]
        update_obs = update_normalizers and policy.normalize_obs
        ret_moments = (policy.ret_mean.numpy(), policy.ret_var.numpy(), policy.ret_count.numpy())
        obs_moments = (policy.obs_mean.numpy(), policy.obs_var.numpy(), policy.obs_count.numpy())
        discounted = self._discounted.reshape(k, e, m)  # a view, updated in place
        rng = self.rng if rng is None else rng
        obs = self._obs
        obs_k = obs.reshape(k, e, d)  # a view: follows the in-place updates of obs

        for t in range(t_len):
            obs_buf[:, t] = obs_k
            if update_obs:
                merge_moments_(*obs_moments, obs_k)
            act, logp, value = policy.act(obs_k, rng=rng)
            actions[:, t] = act
            log_prob[:, t] = logp
            values[:, t] = value
            env_actions = np.clip(act.reshape(n, a), self._low, self._high)
            next_obs, reward, term, trunc, info = self.env.step(env_actions)
            reward = np.asarray(reward, dtype=np.float64).reshape(n, m)
            term = np.asarray(term, dtype=bool)
            trunc = np.asarray(trunc, dtype=bool) & ~term
            done = term | trunc
            raw_rewards[:, t] = reward.reshape(k, e, m)
            terminated[:, t] = term.reshape(k, e)
            truncated[:, t] = trunc.reshape(k, e)

            self._episode_return += reward
            self._episode_length += 1
            if self.scale_rewards:
                rewards[:, t] = scale_rewards_(
                    reward.reshape(k, e, m),
                    discounted,
                    done.reshape(k, e),
                    *ret_moments,
                    gamma=self.gamma,
                    clip=self.reward_clip,
                    update=update_normalizers,
                )
            else:
                rewards[:, t] = reward.reshape(k, e, m)
            if done.any():
                idx = np.flatnonzero(done)
                final_obs[idx // e, t, idx % e] = _final_observations(info, idx, d)
                if trunc.any():  # bootstrap a time limit from V(final obs), as the policy is now
                    v_final = policy.values_numpy(final_obs[:, t])
                    final_values[:, t] = np.where(truncated[:, t, :, None], v_final, 0.0)
                for i in idx:
                    episode_returns[i // e].append(self._episode_return[i].copy())
                    episode_lengths[i // e].append(int(self._episode_length[i]))
                    episode_envs[i // e].append(int(i % e))
                self._episode_return[idx] = 0.0
                self._episode_length[idx] = 0
            np.copyto(obs, np.asarray(next_obs, dtype=np.float64).reshape(n, d))

        next_values = np.empty_like(values)
        next_values[:, :-1] = values[:, 1:]
        next_values[:, -1] = policy.values_numpy(obs_k)
        dones = (terminated | truncated)[..., None]
        np.copyto(next_values, final_values, where=dones)
        return Rollout(
            obs=obs_buf,
            actions=actions,
            log_prob=log_prob,
            values=values,
            next_values=next_values,
            rewards=rewards,
            raw_rewards=raw_rewards,
            terminated=terminated,
            truncated=truncated,
            final_obs=final_obs,
            last_obs=obs.reshape(k, e, d).copy(),
            episode_returns=[
                np.asarray(r, dtype=np.float64).reshape(-1, m) for r in episode_returns
            ],
            episode_lengths=[np.asarray(lengths, dtype=np.int64) for lengths in episode_lengths],
            episode_envs=[np.asarray(envs, dtype=np.int64) for envs in episode_envs],
            num_steps=k * t_len * e,
        )


def _check_autoreset_mode(env: Any) -> None:
    mode = getattr(env, "metadata", {}).get("autoreset_mode")
    if mode is None:
        return
    name = getattr(mode, "name", str(mode))
    if name not in ("SAME_STEP", "SameStep"):
        raise ValueError(f"env: expected autoreset_mode SAME_STEP, got {name}")


def _final_observations(info: dict[str, Any], idx: np.ndarray, obs_dim: int) -> np.ndarray:
    # SAME_STEP autoreset: the last observation of each finished episode is in info.
    if "final_obs" not in info:
        raise RuntimeError(
            "env: an episode ended but info has no 'final_obs'; "
            "create the vector env with autoreset_mode=AutoresetMode.SAME_STEP"
        )
    final = info["final_obs"]
    if final.dtype == object:  # gymnasium's SyncVectorEnv: one array (or None) per env
        return np.stack([np.asarray(final[i], dtype=np.float64).reshape(obs_dim) for i in idx])
    return np.asarray(final[idx], dtype=np.float64).reshape(len(idx), obs_dim)
