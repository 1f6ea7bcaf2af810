"""The test oracle of the PPO core: the same maths as the library, written the plain way.

The library computes the PPO gradient by hand in numpy (:func:`pgmm.ppo.ppo_update`) and keeps
the rollout's normalisers with batched, allocation-free bookkeeping
(:class:`pgmm.rollout.RolloutCollector`). Here are the textbook forms the tests hold those to:
the PPO loss through torch autograd, and the per-objective reward scaler one step at a time.
``benchmarks/ppo_update.py`` times the autograd form as well.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import torch

from pgmm.config import PPOConfig
from pgmm.nets import StackedPolicy
from pgmm.normalization import NORM_EPS, merge_moments_
from pgmm.ppo import PPOBatch

_ADV_EPS = 1e-8  # as pgmm.ppo.normalise


# ------------------------------------------------------------------------ the PPO loss
class PolicyLoss(NamedTuple):
    """Per-policy results of :func:`clipped_policy_loss`, each reduced over the last axis."""

    loss: torch.Tensor
    clip_fraction: torch.Tensor
    approx_kl: torch.Tensor


def clipped_policy_loss(
    log_prob: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantages: torch.Tensor,
    *,
    clip_coef: float,
) -> PolicyLoss:
    """PPO's clipped surrogate, negated for minimisation, per policy.

    ``loss = mean(max(−δ·A, −clip(δ, 1 − ε, 1 + ε)·A))`` with δ = exp(log_prob − old_log_prob),
    averaged over the last axis; also the fraction of samples with |δ − 1| > ε and the estimate
    mean((δ − 1) − log δ) of KL(old‖new), both without gradients.
    """
    log_ratio = log_prob - old_log_prob
    ratio = log_ratio.exp()
    surrogate = torch.maximum(
        -advantages * ratio, -advantages * ratio.clamp(1.0 - clip_coef, 1.0 + clip_coef)
    )
    with torch.no_grad():
        clip_fraction = ((ratio - 1.0).abs() > clip_coef).to(ratio.dtype).mean(-1)
        approx_kl = ((ratio - 1.0) - log_ratio).mean(-1)
    return PolicyLoss(surrogate.mean(-1), clip_fraction, approx_kl)


def value_loss(values: torch.Tensor, returns: torch.Tensor) -> torch.Tensor:
    """``0.5 · mean((V − V̂)²)`` over samples and objectives (the last two axes), per policy."""
    return 0.5 * (values - returns).square().mean((-2, -1))


def normalise(x: torch.Tensor) -> torch.Tensor:
    """``(x − mean) / (std + 1e-8)`` over the last axis, std with Bessel's correction."""
    std, mean = torch.std_mean(x, dim=-1, keepdim=True)
    return (x - mean) / (std + _ADV_EPS)


def ppo_loss(
    policy: StackedPolicy,
    obs: torch.Tensor,
    actions: torch.Tensor,
    old_log_prob: torch.Tensor,
    advantages: torch.Tensor,
    returns: torch.Tensor,
    *,
    config: PPOConfig,
) -> torch.Tensor:
    """The loss each policy minimises on a minibatch, ``[K]``, differentiable (autograd).

    ``clipped_policy_loss + value_coef · value_loss − entropy_coef · entropy`` on raw
    observations ``obs [K, B, obs_dim]``, with the advantages normalised per policy if
    ``config.normalize_advantages``: what :func:`pgmm.ppo.ppo_update` descends.
    """
    log_prob, entropy, values = policy.evaluate_actions(obs, actions)
    if config.normalize_advantages:
        advantages = normalise(advantages)
    pg = clipped_policy_loss(log_prob, old_log_prob, advantages, clip_coef=config.clip_coef)
    loss = pg.loss + config.value_coef * value_loss(values, returns)
    return loss - config.entropy_coef * entropy.mean(-1)


def assign_gradients(policy: StackedPolicy, grads: Sequence[torch.Tensor]) -> torch.Tensor:
    """Write autograd's gradients of ``policy.parameters()`` into ``policy.flat_gradients``,
    the ``[K, P]`` buffer whose rows the optimiser of :func:`pgmm.ppo.make_optimizer` steps on
    (reattached, in case an optimiser's ``zero_grad()`` detached it); returns the buffer."""
    flat = policy.flat_gradients
    torch.cat([g.reshape(policy.num_policies, -1) for g in grads], dim=1, out=flat)
    for row, grad in zip(policy.policy_parameters, flat, strict=True):
        row.grad = grad
    return flat


def select_policies(batch: PPOBatch, indices: Sequence[int]) -> PPOBatch:
    """The samples of the policies at ``indices`` (repeats allowed), as a new batch."""
    idx = torch.as_tensor(indices, dtype=torch.int64)
    fields = (batch.obs, batch.actions, batch.log_prob, batch.advantages, batch.returns)
    return PPOBatch(*(field[idx] for field in fields))


# -------------------------------------------------------------------- the reward scaler
def scale_rewards_(
    rewards: np.ndarray,
    returns: np.ndarray,
    dones: np.ndarray,
    mean: np.ndarray,
    var: np.ndarray,
    count: np.ndarray,
    *,
    gamma: float,
    clip: float | None,
) -> np.ndarray:
    """One step of the per-objective reward scaler, updating its state in place.

    The discounted-return accumulators ``returns [..., E, m]`` of E envs per group become
    ``returns·γ + rewards``; they are merged into their group's return moments
    (``mean``/``var [..., m]``, ``count [...]``); the rewards are divided by
    ``sqrt(var + 1e-8)`` of the updated moments and clipped to ±``clip``; the accumulators of
    finished episodes (``dones [..., E]``) are reset to 0. Returns the scaled rewards: baselines'
    ``VecNormalize`` return scaling, per objective, as PGMORL uses it.
    """
    returns *= gamma
    returns += rewards
    merge_moments_(mean, var, count, returns)
    scaled = rewards / np.sqrt(var + NORM_EPS)[..., None, :]
    if clip is not None:
        np.clip(scaled, -clip, clip, out=scaled)
    returns[dones] = 0.0
    return scaled
