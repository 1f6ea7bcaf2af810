"""Multi-objective PPO: per-objective GAE, preference-scalarised advantages, clipped loss.

The pieces of Section IV.B of the paper, as small functions:

- a vectorised value function V(s) ∈ R^m, trained with the MSE to per-objective GAE(λ) returns;
- the per-objective advantages scalarised by the task's preference ω, A_ω = ωᵀA, then
  normalised; the clipped PPO surrogate on A_ω;
- the running normalisers live in :mod:`pgmm.normalization` (observation moments and, per
  objective, the moments of the discounted return whose standard deviation scales that
  objective's reward, as PGMORL).

:func:`ppo_update` runs the whole update of K policies at once on a
:class:`~pgmm.nets.StackedPolicy`: one batched forward and backward per minibatch, with each
policy shuffling its own samples, its own gradient-norm clipping and its own Adam state
(one Adam parameter per policy, :func:`make_optimizer`), so the result is that of K
independent PPO learners. Its gradient is written out by hand in numpy, because for networks
this small autograd's per-operation overhead would dominate; the tests hold it to the same
objective written with autograd (``tests/algo/reference.py``).

Choices where the paper is silent (the defaults follow PGMORL's reference code):

- Rewards are scaled per objective for learning, but the per-objective advantages are
  multiplied back by the return scale before the weighted sum, so ω weighs the objectives in
  their raw units, as in PGMORL (:func:`make_batch`).
- The value loss is ``0.5 · mean((V − V̂)²)`` over samples and objectives (PGMORL), i.e. the
  paper's E‖V − V̂‖² divided by 2m; it is weighted by ``value_coef``.
- A time-limit truncation bootstraps from V of the episode's final observation; a termination
  does not.
- Scalarised advantages are normalised per policy and per minibatch, as ``PPOConfig`` says
  (CleanRL's choice; PGMORL's code normalises over the whole rollout).
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch

from pgmm.nets import LOG_SQRT_2PI
from pgmm.normalization import NORM_EPS

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from pgmm.config import PPOConfig
    from pgmm.nets import StackedPolicy
    from pgmm.rollout import Rollout

__all__ = [
    "PPOBatch",
    "PartUpdater",
    "clip_grad_norm_per_policy_",
    "gae",
    "linear_lr",
    "load_optimizer_policy_state",
    "make_batch",
    "make_optimizer",
    "normalise",
    "optimizer_policy_state",
    "ppo_update",
    "scalarise",
    "update_steps",
]

_ADV_EPS = 1e-8  # added to the advantage std, as CleanRL


# ------------------------------------------------------------------------- advantages
def gae(
    rewards: ArrayLike,
    values: ArrayLike,
    next_values: ArrayLike,
    terminated: ArrayLike,
    dones: ArrayLike,
    /,
    *,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-objective generalised advantage estimation, GAE(γ, λ), time-major.

    With δ_t = r_t + γ·(1 − terminated_t)·V(s_{t+1}) − V(s_t), the advantage is
    A_t = δ_t + γλ·(1 − done_t)·A_{t+1} (A_T = 0), and the value target is A_t + V(s_t).
    ``next_values[t]`` must be V of the observation that followed step t in the same episode:
    for a truncated step, V of the episode's final observation, not of the reset one. A
    termination cuts bootstrapping; any episode end (``dones``) cuts the λ-trace.

    Parameters
    ----------
    rewards, values, next_values : array_like [T, ..., m]
        Rewards, V(s_t) and V(s_{t+1}) per objective.
    terminated, dones : array_like [T, ...]
        Episode ended in a terminal state at step t; episode ended at step t for any reason.
    gamma, gae_lambda : float
        Discount factor and trace parameter, both in [0, 1].

    Returns
    -------
    advantages, returns : ndarray [T, ..., m]
        Float64 advantages and value targets.

    Examples
    --------
    >>> adv, ret = gae([[[1.0]], [[1.0]]], [[[0.0]], [[0.0]]], [[[0.0]], [[0.0]]],
    ...                [[False], [False]], [[False], [False]], gamma=0.5, gae_lambda=1.0)
    >>> adv[:, 0, 0]
    array([1.5, 1. ])
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma: expected a value in [0, 1], got {gamma}")
    if not 0.0 <= gae_lambda <= 1.0:
        raise ValueError(f"gae_lambda: expected a value in [0, 1], got {gae_lambda}")
    rewards = np.asarray(rewards, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    next_values = np.asarray(next_values, dtype=np.float64)
    terminated = np.asarray(terminated, dtype=bool)
    dones = np.asarray(dones, dtype=bool)
    if rewards.ndim < 2:
        raise ValueError(f"rewards: expected shape [T, ..., m], got {list(rewards.shape)}")
    for name, array in (("values", values), ("next_values", next_values)):
        if array.shape != rewards.shape:
            raise ValueError(
                f"{name}: expected the shape of rewards {list(rewards.shape)}, "
                f"got {list(array.shape)}"
            )
    for name, array in (("terminated", terminated), ("dones", dones)):
        if array.shape != rewards.shape[:-1]:
            raise ValueError(
                f"{name}: expected shape {list(rewards.shape[:-1])}, got {list(array.shape)}"
            )
    deltas = rewards + gamma * (~terminated)[..., None] * next_values - values
    decay = gamma * gae_lambda * (~dones)[..., None]
    advantages = np.empty_like(deltas)
    last = np.zeros_like(deltas[0])
    for t in range(len(deltas) - 1, -1, -1):
        last = deltas[t] + decay[t] * last
        advantages[t] = last
    return advantages, advantages + values


def scalarise(advantages: ArrayLike, preferences: ArrayLike, /) -> np.ndarray:
    """Weighted-sum scalarisation ωᵀA over the last axis (shapes broadcast).

    Examples
    --------
    >>> scalarise(np.array([[1.0, 2.0], [3.0, -1.0]]), np.array([0.25, 0.75]))
    array([1.75, 0.  ])
    """
    return (np.asarray(advantages) * np.asarray(preferences)).sum(-1)


def normalise(x: ArrayLike, /, *, eps: float = _ADV_EPS) -> np.ndarray:
    """Standardise over the last axis: ``(x − mean) / (std + eps)``, std with Bessel's correction.

    The last axis needs at least 2 entries; float arrays keep their dtype.

    Examples
    --------
    >>> normalise(np.array([1.0, 2.0, 3.0]), eps=0.0)
    array([-1.,  0.,  1.])
    """
    x = np.asarray(x)
    if not np.issubdtype(x.dtype, np.floating):
        x = x.astype(np.float64)
    centred = x - x.mean(axis=-1, keepdims=True)
    std = np.sqrt(np.square(centred).sum(axis=-1, keepdims=True) / (x.shape[-1] - 1))
    return centred / (std + eps)


# ------------------------------------------------------------------------------ optimiser
def clip_grad_norm_per_policy_(grads: torch.Tensor, max_norm: float, /) -> torch.Tensor:
    """Clip, in place, each row of ``grads [K, P]`` to L2 norm ``max_norm``; returns the norms.

    The same rule as :func:`torch.nn.utils.clip_grad_norm_` applied to each policy alone.

    Examples
    --------
    >>> g = torch.tensor([[3.0, 4.0], [0.3, 0.4]])
    >>> clip_grad_norm_per_policy_(g, 1.0)
    tensor([5.0000, 0.5000])
    >>> g
    tensor([[0.6000, 0.8000],
            [0.3000, 0.4000]])
    """
    norms = torch.linalg.vector_norm(grads, dim=1)
    grads.mul_((max_norm / (norms + 1e-6)).clamp_(max=1.0)[:, None])
    return norms


def make_optimizer(policy: StackedPolicy, config: PPOConfig) -> torch.optim.Adam:
    """Adam over a stack's :attr:`~pgmm.nets.StackedPolicy.policy_parameters`.

    One parameter per policy, so the step counts and moments are per policy: one fused Adam
    step over the stack is K independent Adams. The step size is set by :func:`ppo_update`
    (``config.learning_rate`` until then); eps is ``config.adam_eps``. Per-policy state can be
    copied between optimisers with :func:`optimizer_policy_state` and
    :func:`load_optimizer_policy_state`; ``state_dict()`` holds only tensors.
    """
    return torch.optim.Adam(
        policy.policy_parameters, lr=config.learning_rate, eps=config.adam_eps, fused=True
    )


def optimizer_policy_state(optimizer: torch.optim.Optimizer, k: int) -> dict[str, torch.Tensor]:
    """A copy of policy ``k``'s Adam state (empty before the first step)."""
    param = optimizer.param_groups[0]["params"][k]
    return {name: value.clone() for name, value in optimizer.state.get(param, {}).items()}


def load_optimizer_policy_state(
    optimizer: torch.optim.Optimizer, k: int, state: dict[str, torch.Tensor]
) -> None:
    """Give policy ``k`` of ``optimizer`` a state from :func:`optimizer_policy_state`."""
    param = optimizer.param_groups[0]["params"][k]
    if not state:
        optimizer.state.pop(param, None)
        return
    for name in ("exp_avg", "exp_avg_sq"):
        if state[name].shape != param.shape:
            shape = list(state[name].shape)
            raise ValueError(f"state[{name!r}]: expected shape {list(param.shape)}, got {shape}")
    optimizer.state[param] = {name: value.clone() for name, value in state.items()}


def linear_lr(config: PPOConfig, steps_done: int, total_steps: int) -> float:
    """Step size after ``steps_done`` of ``total_steps`` env steps: linear decay to 0 if enabled.

    Examples
    --------
    >>> from pgmm.config import PPOConfig
    >>> linear_lr(PPOConfig(), 250, 1000)
    0.000225
    """
    if not total_steps > 0:
        raise ValueError(f"total_steps: expected a positive value, got {total_steps!r}")
    if not config.lr_decay:
        return config.learning_rate
    return config.learning_rate * max(0.0, 1.0 - steps_done / total_steps)


# ---------------------------------------------------------------------------------- batch
@dataclass(frozen=True)
class PPOBatch:
    """Training samples of K policies, leading axes ``[K, S]`` (torch tensors).

    Attributes
    ----------
    obs : Tensor [K, S, obs_dim]
        Raw observations (the policy normalises them with its current moments).
    actions : Tensor [K, S, act_dim]
        Unclipped actions that were taken.
    log_prob : Tensor [K, S]
        Their log-probabilities under the behaviour policy (the "old" policy of the ratio).
    advantages : Tensor [K, S]
        Scalarised advantages, one per sample (so one batch may mix several preferences).
    returns : Tensor [K, S, m]
        Value targets, in scaled-reward units.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    log_prob: torch.Tensor
    advantages: torch.Tensor
    returns: torch.Tensor

    def __post_init__(self) -> None:
        lead = tuple(self.log_prob.shape)
        if len(lead) != 2:
            raise ValueError(f"log_prob: expected shape [K, S], got {list(lead)}")
        for f in fields(self):
            value = getattr(self, f.name)
            ndim = 2 if f.name in ("log_prob", "advantages") else 3
            if value.ndim != ndim or tuple(value.shape[:2]) != lead:
                raise ValueError(
                    f"{f.name}: expected leading shape [K, S] = {list(lead)} and {ndim} axes, "
                    f"got {list(value.shape)}"
                )

    @property
    def num_policies(self) -> int:
        """K."""
        return self.log_prob.shape[0]

    @property
    def num_samples(self) -> int:
        """S, samples per policy."""
        return self.log_prob.shape[1]

    def merge_policies(self) -> PPOBatch:
        """All K policies' samples as one policy's batch ``[1, K·S]`` (e.g. a meta-update)."""
        return PPOBatch(
            *(
                getattr(self, f.name).reshape(1, -1, *getattr(self, f.name).shape[2:])
                for f in fields(self)
            )
        )


def make_batch(
    rollout: Rollout,
    policy: StackedPolicy,
    preferences: ArrayLike,
    /,
    *,
    config: PPOConfig,
    recompute_log_prob: bool = True,
    copies: ArrayLike | None = None,
) -> PPOBatch:
    """Per-objective GAE and preference-scalarised advantages for a rollout of K policies.

    The values are the behaviour critic's, recorded in the rollout (the usual PPO choice). With
    ``config.scale_rewards`` each objective's advantage is multiplied by its return scale
    ``sqrt(ret_var + 1e-8)`` before scalarising, so that ω weighs raw objective units (PGMORL).

    Parameters
    ----------
    rollout : Rollout
        Data with leading axes ``[K, T, E]`` (see :class:`pgmm.rollout.Rollout`).
    policy : StackedPolicy
        The K policies to be updated (with ``copies``: the K policies that sampled the rollout).
    preferences : array_like [K, m]
        Preference ω of each policy (with ``copies``: [len(copies), m], one per copy).
    config : PPOConfig
        Uses ``gamma``, ``gae_lambda`` and ``scale_rewards``.
    recompute_log_prob : bool, default True
        Take the "old" log-probabilities from ``policy`` now (its observation moments updated
        by the rollout) instead of those recorded while acting. This keeps the ratio at 1
        before the first step, i.e. treats the normaliser's drift during the rollout as part of
        the environment, like normalising wrappers do. It requires ``policy`` to be (a copy
        of) the policy that collected the rollout; pass False for data of another policy.
    copies : array_like of int, optional
        The batch of copies of ``policy``'s rows instead, row j for a copy of policy
        ``copies[j]`` (as :meth:`~pgmm.nets.StackedPolicy.select` makes them, unchanged since)
        on that policy's samples, with its own preference: the very batch of
        ``make_batch(rollout.select(copies), policy.select(copies), preferences)``, with the
        GAE and the log-probabilities computed once per policy rather than once per copy.

    Returns
    -------
    PPOBatch
        ``S = T·E`` samples per policy (per copy), in (t, e) order.
    """
    k, t_len, e = rollout.log_prob.shape
    if policy.num_policies != k:
        raise ValueError(
            f"policy: expected {k} policies to match the rollout, got {policy.num_policies}"
        )
    m = policy.reward_dim
    rows = _copy_rows(copies, k)
    n = k if rows is None else len(rows)
    prefs = np.asarray(preferences, dtype=np.float64)
    if prefs.shape != (n, m):
        raise ValueError(f"preferences: expected shape [{n}, {m}], got {list(prefs.shape)}")
    if not np.all(np.isfinite(prefs)):
        raise ValueError("preferences: expected finite values")
    s = t_len * e
    obs = torch.from_numpy(rollout.obs).reshape(k, s, -1)
    actions = torch.from_numpy(rollout.actions).reshape(k, s, -1)
    log_prob = torch.from_numpy(rollout.log_prob).reshape(k, s)
    if recompute_log_prob:
        with torch.no_grad():
            log_prob = policy.evaluate_actions(obs, actions)[0]
    adv, returns = gae(
        np.moveaxis(rollout.rewards, 1, 0),
        np.moveaxis(rollout.values, 1, 0),
        np.moveaxis(rollout.next_values, 1, 0),
        np.moveaxis(rollout.terminated, 1, 0),
        np.moveaxis(rollout.dones, 1, 0),
        gamma=config.gamma,
        gae_lambda=config.gae_lambda,
    )
    adv, returns = np.moveaxis(adv, 0, 1), np.moveaxis(returns, 0, 1)
    ret_var = policy.ret_var.numpy()
    if rows is not None:  # every policy-wise result above, row by row, for its copies
        index = torch.from_numpy(rows)
        obs, actions, log_prob = obs[index], actions[index], log_prob[index]
        adv, returns, ret_var = adv[rows], returns[rows], ret_var[rows]
    weights = prefs
    if config.scale_rewards:
        weights = prefs * np.sqrt(ret_var + NORM_EPS)
    scalar_adv = scalarise(adv, weights[:, None, None, :])
    return PPOBatch(
        obs=obs,
        actions=actions,
        log_prob=log_prob.to(torch.float32),
        advantages=torch.from_numpy(scalar_adv.reshape(n, s).astype(np.float32)),
        returns=torch.from_numpy(returns.reshape(n, s, m).astype(np.float32)),
    )


def _copy_rows(copies: ArrayLike | None, k: int) -> np.ndarray | None:
    if copies is None:
        return None
    rows = np.asarray(copies)
    if rows.ndim != 1 or not len(rows) or not np.issubdtype(rows.dtype, np.integer):
        raise ValueError(f"copies: expected a non-empty list of policy indices, got {copies!r}")
    if rows.min() < 0 or rows.max() >= k:
        raise ValueError(f"copies: expected indices in [0, {k}), got {rows.tolist()}")
    return rows.astype(np.int64)


# --------------------------------------------------------------------------------- update
class PartUpdater(Protocol):
    """Runs part of a stack's :func:`update_steps` elsewhere meanwhile
    (:class:`pgmm.update_worker.UpdateWorker`)."""

    def update_steps(
        self,
        policy: StackedPolicy,
        optimizer: torch.optim.Optimizer,
        data: list[np.ndarray],
        orders: list[np.ndarray],
        config: PPOConfig,
        learning_rate: float,
        size: int,
    ) -> dict[str, np.ndarray] | None:
        """:func:`update_steps`, part of the rows here and part there; None, with nothing
        done, if it cannot take this update now."""
        ...


_STATS = ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction")


def ppo_update(
    policy: StackedPolicy,
    optimizer: torch.optim.Optimizer,
    batch: PPOBatch,
    /,
    *,
    config: PPOConfig,
    learning_rate: float,
    generator: torch.Generator | None = None,
    worker: PartUpdater | None = None,
) -> dict[str, np.ndarray]:
    """One PPO update of all K policies: ``update_epochs`` × ``num_minibatches`` steps.

    Each epoch every policy shuffles its own S samples (with ``generator``) and splits them
    into ``num_minibatches`` minibatches of ``S // num_minibatches`` (a remainder sits out that
    epoch). A step descends each policy's loss on its minibatch::

        mean(max(−δ·A, −clip(δ, 1 − ε, 1 + ε)·A)) + value_coef · 0.5 · mean((V − V̂)²)
        − entropy_coef · entropy,    δ = π(a|s) / π_old(a|s),

    with A normalised per policy and minibatch if ``normalize_advantages``: one batched
    forward and backward for all K (:meth:`~pgmm.nets.StackedPolicy.train_forward`, with the
    loss gradient written out by hand), per-policy gradient-norm clipping to
    ``max_grad_norm``, then one Adam step at ``learning_rate``. Observations are normalised
    once, with the moments the policies have now (the update does not change them). numpy's
    BLAS runs on one thread during the update (as torch does by default here): these matrices
    are too small to gain from more, and on a shared machine idle BLAS threads spin. With a
    ``worker`` (:class:`pgmm.update_worker.UpdateWorker`) that is ready and idle, about half of
    the K policies are updated in its process meanwhile, with the same results.

    Returns
    -------
    dict of str to ndarray [K]
        Means over all steps of ``policy_loss``, ``value_loss``, ``entropy``, ``approx_kl``
        and ``clip_fraction``, per policy.
    """
    k, s = batch.num_policies, batch.num_samples
    if policy.num_policies != k:
        raise ValueError(f"batch: expected {policy.num_policies} policies, got {k}")
    if optimizer.param_groups[0]["params"][0] is not policy.policy_parameters[0]:
        raise ValueError("optimizer: expected an optimiser made by make_optimizer for this stack")
    size = s // config.num_minibatches
    need = 2 if config.normalize_advantages else 1
    if size < need:
        raise ValueError(
            f"batch: expected at least {need * config.num_minibatches} samples per policy "
            f"({need} per minibatch), got {s}"
        )
    with single_threaded_blas():
        return _ppo_update(policy, optimizer, batch, config, learning_rate, generator, size, worker)


def _ppo_update(
    policy: StackedPolicy,
    optimizer: torch.optim.Optimizer,
    batch: PPOBatch,
    config: PPOConfig,
    learning_rate: float,
    generator: torch.Generator | None,
    size: int,
    worker: PartUpdater | None,
) -> dict[str, np.ndarray]:
    k, s = batch.num_policies, batch.num_samples
    with torch.no_grad():
        x_all = policy.normalize_observations(batch.obs).numpy()
    data = [x_all] + [
        np.asarray(t.detach().numpy(), dtype=np.float32)
        for t in (batch.actions, batch.log_prob, batch.advantages, batch.returns)
    ]
    # every epoch's shuffles drawn up front, in the order the epochs would draw them
    orders = [
        torch.rand(k, s, generator=generator).argsort(dim=1).numpy()
        for _ in range(config.update_epochs)
    ]
    if worker is not None:
        stats = worker.update_steps(policy, optimizer, data, orders, config, learning_rate, size)
        if stats is not None:
            return stats
    return update_steps(policy, optimizer, data, orders, config, learning_rate, size)


def update_steps(
    policy: StackedPolicy,
    optimizer: torch.optim.Optimizer,
    data: list[np.ndarray],
    orders: list[np.ndarray],
    config: PPOConfig,
    learning_rate: float,
    size: int,
) -> dict[str, np.ndarray]:
    """The steps of :func:`ppo_update` once its inputs are numpy: ``data`` = normalised
    observations, actions, old log-probabilities, advantages and returns, each ``[K, S, ...]``
    float32, ``orders`` = each epoch's shuffle ``[K, S]``. Row k of every input and output
    belongs to policy k alone, so a stack's rows can be updated in parts
    (:mod:`pgmm.update_worker`)."""
    k = policy.num_policies
    used = size * config.num_minibatches
    for group in optimizer.param_groups:
        group["lr"] = learning_rate
    log_std = policy.log_std.detach().numpy()  # a live view: follows the Adam steps
    rows = np.arange(k)[:, None]
    steps = config.update_epochs * config.num_minibatches
    ws = _LossWorkspace(steps, k, size, policy.act_dim, policy.reward_dim)
    adam_step = _AdamStep(optimizer)
    step = 0
    for order in orders:
        x_e, act_e, old_e, adv_e, ret_e = (d[rows, order] for d in data)
        # Minibatch advantage normalisation for the whole epoch at once: the same per-row
        # operations as minibatch by minibatch.
        adv_e = adv_e[:, :used].reshape(k, config.num_minibatches, size)
        if config.normalize_advantages:
            adv_e = normalise(adv_e)
        neg_adv_e = np.negative(adv_e)
        for j, start in enumerate(range(0, used, size)):
            mb = slice(start, start + size)
            mean, values, cache = policy.train_forward(x_e[:, mb])
            grad_mean, grad_log_std, grad_values = _loss_gradients(
                mean,
                log_std,
                values,
                act_e[:, mb],
                old_e[:, mb],
                neg_adv_e[:, j],
                ret_e[:, mb],
                config,
                ws,
                step,
            )
            grads = policy.train_backward(cache, grad_mean, grad_log_std, grad_values)
            clip_grad_norm_per_policy_(grads, config.max_grad_norm)
            adam_step()
            step += 1
    return ws.statistics(policy.act_dim, config.clip_coef)


class _LossWorkspace:
    """Buffers of :func:`_loss_gradients` for minibatches of B samples of K policies, with the
    per-step quantities the update's statistics are computed from at the end."""

    def __init__(self, steps: int, k: int, b: int, act_dim: int, reward_dim: int) -> None:
        f32 = np.float32
        self.z = np.empty((k, b, act_dim), f32)
        self.z2 = np.empty((k, b, act_dim), f32)
        self.grad_mean = np.empty((k, b, act_dim), f32)
        self.grad_values = np.empty((k, b, reward_dim), f32)
        self.log_norm = np.empty((steps, k), f32)
        self.log_ratio = np.empty((steps, k, b), f32)
        self.ratio = np.empty((steps, k, b), f32)
        self.unclipped = np.empty((steps, k, b), f32)
        self.clipped = np.empty((steps, k, b), f32)
        self.error = np.empty((steps, k, b, reward_dim), f32)

    def statistics(self, act_dim: int, clip_coef: float) -> dict[str, np.ndarray]:
        """The means over all steps of the step statistics, per policy."""
        ratio = self.ratio
        per_step = np.stack(
            [
                np.maximum(self.unclipped, self.clipped).mean(-1),
                0.5 * (self.error * self.error).mean((2, 3)),
                self.log_norm + act_dim * 0.5,  # entropy of the Gaussian
                ((ratio - 1.0) - self.log_ratio).mean(-1),
                (np.abs(ratio - 1.0) > clip_coef).mean(-1),
            ],
            axis=1,
        )  # [steps, 5, K]
        # summed step after step, as a running total would be
        means = np.cumsum(per_step, axis=0)[-1] / len(per_step)
        return {name: means[i] for i, name in enumerate(_STATS)}


def _loss_gradients(
    mean: np.ndarray,
    log_std: np.ndarray,
    values: np.ndarray,
    actions: np.ndarray,
    old_log_prob: np.ndarray,
    neg_advantages: np.ndarray,
    returns: np.ndarray,
    config: PPOConfig,
    ws: _LossWorkspace,
    step: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Gradients of the PPO loss (summed over policies) w.r.t. the action means [K, B, a], the
    # log-stds [K, a] and the values [K, B, m]; keeps the step's statistics' inputs in ws.
    b, a = actions.shape[1], actions.shape[2]
    inv_std = np.exp(-log_std)[:, None, :]
    z = np.subtract(actions, mean, out=ws.z)
    z *= inv_std  # log π = −½‖z‖² − Σ log σ − a·log √(2π)
    z2 = np.multiply(z, z, out=ws.z2)
    log_norm = np.add(log_std.sum(-1), a * LOG_SQRT_2PI, out=ws.log_norm[step])
    log_ratio = np.sum(z2, axis=-1, out=ws.log_ratio[step])
    log_ratio *= -0.5
    log_ratio -= log_norm[:, None]
    log_ratio -= old_log_prob
    ratio = np.exp(log_ratio, out=ws.ratio[step])
    unclipped = np.multiply(neg_advantages, ratio, out=ws.unclipped[step])
    clipped = np.clip(ratio, 1.0 - config.clip_coef, 1.0 + config.clip_coef, out=ws.clipped[step])
    clipped *= neg_advantages
    # d/d log π of mean(max(unclipped, clipped)): the unclipped term's −A·δ where it is the max
    grad_log_prob = np.where(unclipped >= clipped, unclipped, 0.0)
    grad_log_prob /= b
    grad_log_prob = grad_log_prob[..., None]
    grad_mean = np.multiply(grad_log_prob, inv_std, out=ws.grad_mean)
    grad_mean *= z  # ∂ log π / ∂μ = z / σ
    z2 -= 1.0
    z2 *= grad_log_prob
    grad_log_std = z2.sum(1) - config.entropy_coef
    error = np.subtract(values, returns, out=ws.error[step])
    grad_values = np.multiply(error, config.value_coef / error[0].size, out=ws.grad_values)
    return grad_mean, grad_log_std, grad_values


class _AdamStep:
    """``optimizer.step()`` of a :func:`make_optimizer` Adam: the very fused kernel on the very
    tensors torch.optim would pass it, without torch.optim's per-call bookkeeping (hooks,
    profiler records, grouping by device), which for these small stacks costs more than the
    kernel. Any other optimiser, or one with hooks, is stepped the usual way."""

    def __init__(self, optimizer: torch.optim.Optimizer) -> None:
        from torch.optim.optimizer import (
            _global_optimizer_post_hooks,
            _global_optimizer_pre_hooks,
        )

        self.optimizer = optimizer
        group = optimizer.param_groups[0]
        self._direct = (
            type(optimizer) is torch.optim.Adam
            and len(optimizer.param_groups) == 1
            and bool(group.get("fused"))
            and not group["amsgrad"]
            and not group["maximize"]
            and not group["capturable"]
            and not group["differentiable"]
            and not group.get("decoupled_weight_decay", False)
            and not optimizer._optimizer_step_pre_hooks
            and not optimizer._optimizer_step_post_hooks
            and not _global_optimizer_pre_hooks
            and not _global_optimizer_post_hooks
            and getattr(optimizer, "grad_scale", None) is None
            and getattr(optimizer, "found_inf", None) is None
        )
        self._tensors: tuple[list[torch.Tensor], ...] | None = None

    def _gather(self) -> tuple[list[torch.Tensor], ...] | None:
        params = self.optimizer.param_groups[0]["params"]
        states = [st for p in params if (st := self.optimizer.state.get(p))]
        if any(p.grad is None for p in params) or len(states) < len(params):
            return None  # torch.optim initialises the state or skips the parameter
        return (
            params,
            [p.grad for p in params],
            [st["exp_avg"] for st in states],
            [st["exp_avg_sq"] for st in states],
            [st["step"] for st in states],
        )

    def __call__(self) -> None:
        if not self._direct:
            self.optimizer.step()
            return
        if self._tensors is None:
            self._tensors = self._gather()
            if self._tensors is None:
                self.optimizer.step()
                self._tensors = self._gather()
                return
        params, grads, exp_avgs, exp_avg_sqs, steps = self._tensors
        group = self.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(
            params,
            grads,
            exp_avgs,
            exp_avg_sqs,
            [],
            steps,
            amsgrad=False,
            lr=group["lr"],
            beta1=float(beta1),
            beta2=float(beta2),
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )


@functools.cache
def _blas_controller() -> Any:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def single_threaded_blas() -> contextlib.AbstractContextManager[Any]:
    """A context in which numpy's BLAS uses one thread (restored on exit)."""
    return _blas_controller().limit(limits=1, user_api="blas")
