"""The running normalisers of the PPO core: observation moments and return scaling (numpy).

A leaf module (numpy only) under the networks, the rollouts and the update: each policy of a
:class:`~pgmm.nets.StackedPolicy` owns its moments, the rollout collector updates them as it
acts, and the update reads them.

- Observations are standardised with the running mean and variance of every observation seen
  (Chan et al.'s parallel merge of batch moments).
- Each objective's reward is divided by the running standard deviation of its discounted
  return (baselines' ``VecNormalize``, per objective, as PGMORL uses it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "NORM_EPS",
    "RunningMoments",
    "ScaledRewards",
    "merge_moments_",
    "merge_running_moments",
    "scale_rewards",
    "scale_rewards_",
]

NORM_EPS = 1e-8  # added to a variance before the square root (observations, returns), as baselines

Array = Any  # numpy array or torch tensor: merge_running_moments takes either


class RunningMoments(NamedTuple):
    """Mean, (population) variance and sample count of a running statistic."""

    mean: Array
    var: Array
    count: Array


def merge_running_moments(
    mean: Array,
    var: Array,
    count: Array,
    batch_mean: Array,
    batch_var: Array,
    batch_count: Array,
    /,
) -> RunningMoments:
    """Merge the moments of a new batch into running moments (Chan et al.'s parallel variance).

    Parameters
    ----------
    mean, var : array [..., d]
        Running mean and population variance.
    count : array [...]
        Running sample count (the moments' shape without the last axis).
    batch_mean, batch_var : array [..., d]
        Mean and population variance of the new batch.
    batch_count : array [...]
        Number of samples in the new batch.

    Returns
    -------
    RunningMoments
        The moments of the union of both sample sets. Works on numpy arrays (returns float64
        arrays) and on torch tensors (returns tensors); the inputs are not modified.

    Examples
    --------
    >>> m = merge_running_moments([1.0], [0.0], 1.0, [3.0], [1.0], 2.0)
    >>> m.mean, m.var, float(m.count)
    (array([2.33333333]), array([1.55555556]), 3.0)
    """
    if not type(mean).__module__.startswith("torch"):  # tensors stay tensors
        mean, var, count, batch_mean, batch_var, batch_count = (
            np.asarray(a, dtype=np.float64)
            for a in (mean, var, count, batch_mean, batch_var, batch_count)
        )
    total = count + batch_count
    delta = batch_mean - mean
    new_mean = mean + delta * (batch_count / total)[..., None]
    m2 = (
        var * count[..., None]
        + batch_var * batch_count[..., None]
        + delta * delta * (count * batch_count / total)[..., None]
    )
    return RunningMoments(new_mean, m2 / total[..., None], total)


class ScaledRewards(NamedTuple):
    """Result of :func:`scale_rewards`."""

    rewards: np.ndarray
    returns: np.ndarray
    moments: RunningMoments


def scale_rewards(
    rewards: ArrayLike,
    returns: ArrayLike,
    dones: ArrayLike,
    moments: RunningMoments,
    /,
    *,
    gamma: float,
    clip: float | None = 10.0,
    update: bool = True,
) -> ScaledRewards:
    """Scale each objective's reward by the running std of its discounted return (one step).

    The per-env discounted-return accumulator becomes ``returns·γ + rewards``; with ``update``
    its values are merged into the running return moments of their group (the envs of one
    policy); the rewards are divided by ``sqrt(var + 1e-8)`` of the (updated) moments and
    clipped to ±``clip``; the accumulators of finished episodes are reset to 0. This is
    baselines' ``VecNormalize`` return scaling, per objective, as PGMORL uses it.

    Parameters
    ----------
    rewards, returns : array_like [..., E, m]
        Raw rewards of this step and the discounted-return accumulators of E envs per group.
    dones : array_like [..., E]
        Whether the episode ended (terminated or truncated) at this step.
    moments : RunningMoments
        Running moments of the discounted return: mean, var ``[..., m]``, count ``[...]``.
    gamma : float
        Discount factor of the accumulators.
    clip : float or None, default 10.0
        Clip scaled rewards to ±this.
    update : bool, default True
        Merge this step's returns into the moments; if False the moments come back unchanged.

    Returns
    -------
    ScaledRewards
        ``rewards`` (scaled), ``returns`` (new accumulators) and ``moments`` (new moments).

    Examples
    --------
    >>> m = RunningMoments(np.zeros(1), np.full(1, 4.0), np.asarray(1e8))
    >>> out = scale_rewards([[2.0]], [[1.0]], [True], m, gamma=0.5)
    >>> out.rewards, out.returns
    (array([[1.]]), array([[0.]]))
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    returns = np.asarray(returns, dtype=np.float64)
    dones = np.asarray(dones, dtype=bool)
    if rewards.ndim < 2 or returns.shape != rewards.shape:
        raise ValueError(
            f"returns: expected the shape of rewards [..., E, m] {list(rewards.shape)}, "
            f"got {list(returns.shape)}"
        )
    if dones.shape != rewards.shape[:-1]:
        raise ValueError(
            f"dones: expected shape {list(rewards.shape[:-1])}, got {list(dones.shape)}"
        )
    returns = returns.copy()
    moments = RunningMoments(*(np.array(a, dtype=np.float64) for a in moments))
    scaled = scale_rewards_(
        rewards, returns, dones, *moments, gamma=gamma, clip=clip, update=update
    )
    return ScaledRewards(scaled, returns, moments)


def scale_rewards_(
    rewards: np.ndarray,
    returns: np.ndarray,
    dones: np.ndarray,
    mean: np.ndarray,
    var: np.ndarray,
    count: np.ndarray,
    /,
    *,
    gamma: float,
    clip: float | None,
    update: bool,
) -> np.ndarray:
    """:func:`scale_rewards` updating ``returns`` and the moments in place (no checks).

    The per-step kernel of the rollout collector; returns the scaled rewards.
    """
    returns *= gamma
    returns += rewards
    if update:
        merge_moments_(mean, var, count, returns)
    scaled = rewards / np.sqrt(var + NORM_EPS)[..., None, :]
    if clip is not None:
        np.clip(scaled, -clip, clip, out=scaled)
    returns[dones] = 0.0
    return scaled


def merge_moments_(
    mean: np.ndarray, var: np.ndarray, count: np.ndarray, batch: np.ndarray, /
) -> None:
    """Merge samples ``batch [..., N, d]`` into float64 moments ``[..., d]``/``[...]``, in place.

    The same update as :func:`merge_running_moments`, without its allocations and checks.
    """
    n = batch.shape[-2]
    batch_mean = batch.mean(axis=-2)
    centred = batch - batch_mean[..., None, :]
    batch_var = np.square(centred).mean(axis=-2)
    total = count + n
    delta = batch_mean - mean
    weight = (count * n / total)[..., None]
    mean += delta * (n / total)[..., None]
    var *= count[..., None]
    var += batch_var * n + delta * delta * weight
    var /= total[..., None]
    count[...] = total
