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

from pgmm.envs import space_size, vector_reward_dim
from pgmm.nets import LOG_SQRT_2PI
from pgmm.normalization import NORM_EPS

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
        The Gaussian samples, unclipped, as the env received them (the env clips them to its
        action box if it does so: all but Humanoid).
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
        self.obs_dim = space_size(env.single_observation_space, "observation space")
        self.act_dim = space_size(env.single_action_space, "action space")
        self.reward_dim = vector_reward_dim(env)
        # each env's observation and discounted-return accumulator, side by side
        self._state = np.zeros((num_envs, self.obs_dim + self.reward_dim))
        self._obs = self._state[:, : self.obs_dim]
        self._discounted = self._state[:, self.obs_dim :]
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
        The action noise comes from ``rng``, by default the collector's :attr:`rng`. The env
        receives the Gaussian samples as they are: clipping them to the action box, or not
        (Humanoid, as PGMORL), is the env's decision.

        Each step computes the same numbers as :meth:`StackedPolicy.act` followed by
        :func:`pgmm.normalization.merge_moments_` of the observations and of the discounted
        returns, each reward divided by ``sqrt(var + 1e-8)`` of its objective's updated return
        moments and clipped to ±``reward_clip``; what does not feed back into the next action
        (the noise, log-probabilities, reward scaling) is done for the whole rollout at once,
        and the observation and return moments are merged in one pass.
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
        rng = self.rng if rng is None else rng
        update_obs = update_normalizers and policy.normalize_obs
        update_ret = update_normalizers and self.scale_rewards

        # time-major buffers: one contiguous slab per step
        obs_tm = np.empty((t_len, k, e, d))
        actions_tm = np.empty((t_len, k, e, a), dtype=np.float32)
        values_tm = np.empty((t_len, k, e, m), dtype=np.float32)
        final_values_tm = np.zeros((t_len, k, e, m), dtype=np.float32)
        raw_tm = np.empty((t_len, k, e, m))
        terminated_tm = np.empty((t_len, k, e), dtype=bool)
        truncated_tm = np.empty((t_len, k, e), dtype=bool)
        final_obs_tm = np.zeros((t_len, k, e, d))
        ret_std_tm = np.empty((t_len, k, m))
        episode_returns: list[list[np.ndarray]] = [[] for _ in range(k)]
        episode_lengths: list[list[int]] = [[] for _ in range(k)]
        episode_envs: list[list[int]] = [[] for _ in range(k)]

        # The action noise of every step at once: the same draws, in the same order, as one
        # draw of [K, E, a] per step.
        log_std = policy.log_std.detach().numpy()
        noise = rng.standard_normal((t_len, k, e, a), dtype=np.float32)
        scaled_noise = noise * np.exp(log_std)[:, None]

        # The observation and return moments side by side, [K, d + m] (a count per column), so
        # one merge serves both; they go back into the policy's buffers at the end.
        moments = _JointMoments(policy, k, e, d, m)
        state = self._state.reshape(k, e, d + m)  # a view: [..., :d] obs, [..., d:] returns
        obs_k, ret_k = state[..., :d], state[..., d:]
        x64 = np.empty((k, e, d))
        x32 = np.empty((k, e, d), dtype=np.float32)
        obs_clip = policy.obs_clip
        critic = policy.critic_numpy
        try:
            if update_obs:
                moments.merge(state, 0, d)
            for t in range(t_len):
                obs_tm[t] = obs_k
                if policy.normalize_obs:
                    np.subtract(obs_k, moments.mean[:, None, :d], out=x64)
                    np.divide(x64, moments.std[:, None, :d], out=x64)
                    if obs_clip is not None:
                        np.clip(x64, -obs_clip, obs_clip, out=x64)
                    np.copyto(x32, x64, casting="same_kind")
                else:
                    np.copyto(x32, obs_k, casting="same_kind")
                mean, values = policy.forward_numpy(x32)
                values_tm[t] = values
                act = np.add(mean, scaled_noise[t], out=actions_tm[t])
                next_obs, reward, term, trunc, info = self.env.step(act.reshape(n, a))
                reward = np.asarray(reward, dtype=np.float64).reshape(n, m)
                term = np.asarray(term, dtype=bool)
                trunc = np.asarray(trunc, dtype=bool)
                raw_tm[t] = reward.reshape(k, e, m)
                terminated_tm[t] = term.reshape(k, e)
                truncated_tm[t] = trunc.reshape(k, e)
                done = term | trunc
                self._episode_return += reward
                self._episode_length += 1
                any_done = done.any()
                if any_done:
                    idx = np.flatnonzero(done)
                    final_obs_tm[t, idx // e, idx % e] = _final_observations(info, idx, d)
                    truncation = (trunc & ~term).reshape(k, e)
                    if truncation.any():
                        # bootstrap a time limit from V(final obs), as the policy is now
                        x_final = moments.normalize(final_obs_tm[t], obs_clip, policy)
                        final_values_tm[t] = np.where(truncation[..., None], critic(x_final), 0.0)
                    for i in idx:
                        episode_returns[i // e].append(self._episode_return[i].copy())
                        episode_lengths[i // e].append(int(self._episode_length[i]))
                        episode_envs[i // e].append(int(i % e))
                    self._episode_return[idx] = 0.0
                    self._episode_length[idx] = 0
                if self.scale_rewards:
                    ret_k *= self.gamma
                    ret_k += reward.reshape(k, e, m)
                np.copyto(obs_k, np.asarray(next_obs, dtype=np.float64).reshape(k, e, d))
                last = t == t_len - 1
                lo = 0 if update_obs and not last else d
                hi = d + m if update_ret else d
                if lo < hi:
                    moments.merge(state, lo, hi)
                ret_std_tm[t] = moments.std[:, d:]
                if any_done and self.scale_rewards:
                    ret_k.reshape(n, m)[done] = 0.0
        finally:
            moments.store(policy)

        def batch_major(x: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(np.swapaxes(x, 0, 1))

        log_norm = log_std.sum(-1) + np.float32(a * LOG_SQRT_2PI)
        log_prob = np.float32(-0.5) * np.square(noise).sum(-1) - log_norm[None, :, None]
        if self.scale_rewards:
            scaled = raw_tm / ret_std_tm[:, :, None, :]
            if self.reward_clip is not None:
                np.clip(scaled, -self.reward_clip, self.reward_clip, out=scaled)
        else:
            scaled = raw_tm
        truncated_tm &= ~terminated_tm
        values = batch_major(values_tm)
        next_values = np.empty_like(values)
        next_values[:, :-1] = values[:, 1:]
        next_values[:, -1] = policy.values(obs_k)
        dones = batch_major(terminated_tm | truncated_tm)[..., None]
        np.copyto(next_values, batch_major(final_values_tm), where=dones)
        return Rollout(
            obs=batch_major(obs_tm),
            actions=batch_major(actions_tm),
            log_prob=batch_major(log_prob),
            values=values,
            next_values=next_values,
            rewards=batch_major(scaled.astype(np.float32)),
            raw_rewards=batch_major(raw_tm),
            terminated=batch_major(terminated_tm),
            truncated=batch_major(truncated_tm),
            final_obs=batch_major(final_obs_tm),
            last_obs=obs_k.copy(),
            episode_returns=[
                np.asarray(r, dtype=np.float64).reshape(-1, m) for r in episode_returns
            ],
            episode_lengths=[np.asarray(lengths, dtype=np.int64) for lengths in episode_lengths],
            episode_envs=[np.asarray(envs, dtype=np.int64) for envs in episode_envs],
            num_steps=k * t_len * e,
        )


class _JointMoments:
    """A policy stack's observation and return moments as one ``[K, d + m]`` set, with one
    count per column, merged by :meth:`merge` exactly as
    :func:`pgmm.normalization.merge_moments_` merges each (the same operations, element by
    element), without its allocations."""

    def __init__(self, policy: StackedPolicy, k: int, e: int, d: int, m: int) -> None:
        self.d, self.e = d, e
        self.mean = np.concatenate([policy.obs_mean.numpy(), policy.ret_mean.numpy()], axis=1)
        self.var = np.concatenate([policy.obs_var.numpy(), policy.ret_var.numpy()], axis=1)
        counts = (policy.obs_count.numpy(), policy.ret_count.numpy())
        self.count = np.concatenate(
            [np.repeat(c[:, None], w, 1) for c, w in zip(counts, (d, m), strict=True)], 1
        )
        self.std = np.sqrt(self.var + NORM_EPS)
        c = d + m
        self._batch_mean = np.empty((k, c))
        self._batch_var = np.empty((k, c))
        self._centred = np.empty((k, e, c))
        self._total = np.empty((k, c))
        self._delta = np.empty((k, c))
        self._weight = np.empty((k, c))
        self._ratio = np.empty((k, c))

    def merge(self, batch: np.ndarray, lo: int, hi: int) -> None:
        """Merge the samples ``batch[:, :, lo:hi]`` ([K, E, ·]) into columns lo..hi."""
        n = self.e
        cols = slice(lo, hi)
        batch = batch[..., cols]
        mean, var, count, std = (
            self.mean[:, cols],
            self.var[:, cols],
            self.count[:, cols],
            self.std[:, cols],
        )
        bm, bv = self._batch_mean[:, cols], self._batch_var[:, cols]
        centred = self._centred[..., cols]
        total, delta = self._total[:, cols], self._delta[:, cols]
        weight, ratio = self._weight[:, cols], self._ratio[:, cols]
        np.add.reduce(batch, axis=-2, out=bm)
        np.divide(bm, n, out=bm)  # batch.mean(axis=-2)
        np.subtract(batch, bm[:, None], out=centred)
        np.square(centred, out=centred)
        np.add.reduce(centred, axis=-2, out=bv)
        np.divide(bv, n, out=bv)
        np.add(count, n, out=total)
        np.subtract(bm, mean, out=delta)
        np.multiply(count, n, out=weight)
        np.divide(weight, total, out=weight)
        np.divide(n, total, out=ratio)
        np.multiply(delta, ratio, out=ratio)
        mean += ratio
        var *= count
        np.multiply(bv, n, out=bv)
        np.multiply(delta, delta, out=delta)
        np.multiply(delta, weight, out=delta)
        np.add(bv, delta, out=bv)
        var += bv
        var /= total
        np.copyto(count, total)
        np.add(var, NORM_EPS, out=std)
        np.sqrt(std, out=std)

    def normalize(
        self, obs: np.ndarray, obs_clip: float | None, policy: StackedPolicy
    ) -> np.ndarray:
        """``obs [K, B, d]`` normalised with the current moments, float32."""
        if not policy.normalize_obs:
            return obs.astype(np.float32)
        x = (obs - self.mean[:, None, : self.d]) / self.std[:, None, : self.d]
        if obs_clip is not None:
            np.clip(x, -obs_clip, obs_clip, out=x)
        return x.astype(np.float32)

    def store(self, policy: StackedPolicy) -> None:
        """Write the moments back into the policy's buffers."""
        d = self.d
        np.copyto(policy.obs_mean.numpy(), self.mean[:, :d])
        np.copyto(policy.obs_var.numpy(), self.var[:, :d])
        np.copyto(policy.obs_count.numpy(), self.count[:, 0])
        np.copyto(policy.ret_mean.numpy(), self.mean[:, d:])
        np.copyto(policy.ret_var.numpy(), self.var[:, d:])
        np.copyto(policy.ret_count.numpy(), self.count[:, d])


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
