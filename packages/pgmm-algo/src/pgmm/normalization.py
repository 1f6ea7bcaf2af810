"""The running normalisers of the PPO core: the moments they keep, merged batch by batch (numpy).

A leaf module (numpy only) under the networks, the rollouts and the update: each policy of a
:class:`~pgmm.nets.StackedPolicy` owns its moments, the rollout collector updates them as it
acts, and the update reads them.

- Observations are standardised with the running mean and variance of every observation seen
  (Chan et al.'s parallel merge of batch moments, :func:`merge_moments_`).
- Each objective's reward is divided by the running standard deviation of its discounted
  return (baselines' ``VecNormalize``, per objective, as PGMORL uses it); the collector keeps
  those moments with the same merge (:class:`pgmm.rollout.RolloutCollector`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NORM_EPS", "merge_moments_"]

NORM_EPS = 1e-8  # added to a variance before the square root (observations, returns), as baselines


def merge_moments_(
    mean: np.ndarray, var: np.ndarray, count: np.ndarray, batch: np.ndarray, /
) -> None:
    """Merge samples ``batch [..., N, d]`` into float64 moments ``[..., d]``/``[...]``, in place.

    ``mean`` and ``var`` (population variance) become those of the union of the samples seen so
    far (``count`` of them, also updated) and ``batch``, by Chan et al.'s parallel formula. No
    checks: the callers hold arrays of matching shapes.

    Examples
    --------
    >>> mean, var, count = np.array([1.0]), np.array([0.0]), np.array(1.0)
    >>> merge_moments_(mean, var, count, np.array([[2.0], [4.0]]))  # {1} with {2, 4}
    >>> mean, var, float(count)
    (array([2.33333333]), array([1.55555556]), 3.0)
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
