"""The meta RL phase shared by PG-Meta-MORL (Algorithm 2) and Meta-MORL (Algorithm 1).

:func:`adapt_to_tasks` is lines 5-9 of Algorithm 2 (lines 3-7 of Algorithm 1): sample D with the
meta-policy, adapt n copies of θ on D, one preference each (Eq. 1), and sample D_i with each
adapted copy. :func:`meta_update` is line 13 (Eq. 2): a PPO update of θ itself on all D_i at
once, off-policy through the importance ratio π_θ/π_θi, each sample's advantage (the adapted
critics' per-objective GAE) scalarised by its own task's ω_i, as Eq. 2 sums L_ωi over the tasks.
It is first-order in the MAML sense that no gradient flows through the adaptation; it is not
FOMAML (which would apply the gradient taken at θ_i to θ) nor Reptile. Advantages are
normalised per minibatch over the mixed tasks (PPO's usual normalisation), so tasks whose
advantages spread more in raw units weigh more. The n copies live in one stacked network, so
each step is one batched rollout or one batched update.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pgmm.nets import StackedPolicy
from pgmm.ppo import PPOBatch, make_batch, make_optimizer
from pgmm.rollout import Rollout
from pgmm.workbench import Workbench


@dataclass
class AdaptedTasks:
    """The n adapted policies of one iteration and the data they sampled."""

    policy: StackedPolicy
    """K = n adapted copies of θ, copy i adapted to ``preferences[i]``."""
    preferences: np.ndarray
    """[n, m] the tasks' preferences."""
    rollout: Rollout
    """D_i, sampled by the adapted copies."""
    batch: PPOBatch
    """D_i as PPO samples of the adapted copies (advantages scalarised by each ω_i)."""
    meta_rollout: Rollout
    """D, sampled by the meta-policy before the adaptation."""


def adapt_to_tasks(
    bench: Workbench, meta: StackedPolicy, preferences: np.ndarray, *, adaptation_updates: int
) -> AdaptedTasks:
    """Sample D with θ, adapt n copies of θ on D (Eq. 1), then sample D_i with each copy."""
    n = len(preferences)
    rollout_d = bench.collect(meta, where="meta-policy rollout D")
    adapted = meta.replicate(n)
    optimizer = make_optimizer(adapted, bench.ppo)
    # n copies of θ's samples, one preference each (GAE and log-probabilities once, for θ)
    batch_d = make_batch(rollout_d, meta, preferences, config=bench.ppo, copies=[0] * n)
    for _ in range(adaptation_updates):
        bench.update(adapted, optimizer, batch_d, where="adaptation (Eq. 1)")
    rollout_i = bench.collect(adapted, where="adapted-policy rollouts D_i")
    batch_i = make_batch(rollout_i, adapted, preferences, config=bench.ppo)
    prefs = np.asarray(preferences, dtype=np.float64)
    return AdaptedTasks(adapted, prefs, rollout_i, batch_i, rollout_d)


def meta_update(
    bench: Workbench,
    meta: StackedPolicy,
    optimizer: torch.optim.Optimizer,
    tasks: AdaptedTasks,
    *,
    updates: int,
) -> None:
    """First-order meta-update of θ on the adapted policies' data (Eq. 2)."""
    batch = tasks.batch.merge_policies()
    if meta.normalize_obs:
        # θ learns from the states its adapted copies visited: let its normaliser see them too.
        meta.update_obs_normalizer(batch.obs)
    for _ in range(updates):
        bench.update(meta, optimizer, batch, where="meta-update (Eq. 2)")
