"""Task selection of PG-Meta-MORL (Section IV.C, Eq. 3–4, Algorithm 4).

The next ``n`` preferences are chosen greedily among ``2M`` candidates (``M`` evenly spaced, ``M``
random) to maximise the hybrid metric of a virtual archive ``P̂``::

    O(P̂) = H(Q) − η · S(Q),    Q = Φ(F(P) ∪ {F(π_θ) + Δ(ω^i)})

where ``Φ`` keeps the non-dominated vectors, ``H`` is the hypervolume and ``S`` the sparsity
(paper Def. 2). Starting from ``P̂ = P``, each round picks the candidate whose predicted objective
vector gives the largest ``O(P̂ ∪ {prediction})`` and inserts that prediction into ``P̂``. The
predictions come from the caller (PG-Meta-MORL's :class:`~pgmm.prediction.ImprovementModel`,
PGMORL's neighbourhood fits), so the selection is the same greedy search for both.

Choices where the paper is silent:

* **Units of H and S** (``scale``). ``H`` has units of return^m and ``S`` of return², so a fixed
  ``η ∈ [0, 1]`` weighs them arbitrarily in raw units, where ``H`` (~1e6–1e10 on the paper's
  benchmarks) swamps ``S`` (~1e3–1e4). PGMORL's reference code works in raw units with
  ``η = 1`` (its ``--sparsity`` option), so there the sparsity term hardly ever matters. By
  default (``scale="auto"``) every objective is measured relative to the reference point and
  divided by its largest value over the archive and all predictions (``(F − r) / (max F − r)``),
  so that both terms are dimensionless: ``H ∈ [0, 1]``, and filling a gap of relative size ``g``
  in a front of ``k`` points changes ``H`` by ``~g²/4`` and ``S`` by ``~3g²/k`` (2-D), which makes
  ``η ∈ [0, 1]`` a real trade-off. ``scale=None`` reproduces raw units; an array fixes the scale.
  The scale is computed once per call, so every candidate and round is compared in the same
  units.
* **Points outside the reference box.** They add no hypervolume, but would change ``S``; as in
  PGMORL (which drops objective vectors with a negative entry, its reference point being the
  origin) they are left out of ``Q``.
* **Repeats.** Algorithm 4 lets one candidate win several rounds; its second pick can never
  improve ``O`` (the prediction is already in ``P̂``). Each candidate is picked at most once, as
  in PGMORL's reference code.
* **Ties** go to the candidate listed first (Algorithm 4's strict ``>``), so the result is
  deterministic; when no candidate improves ``O`` all tie and the first available one is picked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

import mo_metrics
from pgmm._validation import (
    check_non_negative_int,
    check_reward_dim,
    finite_matrix,
    finite_vector,
    preference_matrix,
)

__all__ = ["SelectionResult", "candidate_preferences", "hybrid_metric", "select_tasks"]


@dataclass(frozen=True)
class SelectionResult:
    """The outcome of :func:`select_tasks`.

    Attributes
    ----------
    preferences : numpy.ndarray, shape (n, m)
        The chosen preferences, in the order they were picked.
    predicted : numpy.ndarray, shape (n, m)
        Their predicted objective vectors ``F(π_θ) + Δ(ω)``, raw units.
    scores : numpy.ndarray, shape (n,)
        Hybrid metric ``O`` of the virtual archive after each pick (in the units set by
        ``scale``); non-decreasing unless ``η > 0`` forces a pick that raises ``S``.
    indices : numpy.ndarray of int, shape (n,)
        Rows of ``candidates`` that were picked.
    scale : numpy.ndarray, shape (m,)
        Per-objective scale the metric was computed in (ones for raw units).
    """

    preferences: NDArray[np.float64]
    predicted: NDArray[np.float64]
    scores: NDArray[np.float64]
    indices: NDArray[np.int64]
    scale: NDArray[np.float64]


def candidate_preferences(
    m: int, M: int, *, rng: np.random.Generator | int | None
) -> NDArray[np.float64]:
    """The ``2M`` candidate preferences of Algorithm 4: ``M`` evenly spaced, then ``M`` random.

    Parameters
    ----------
    m : int
        Number of objectives (at least 2).
    M : int
        Number of evenly spaced and of random candidates (at least 1).
    rng : numpy.random.Generator or int or None
        Source of the random half (an int or None seeds a new generator).

    Returns
    -------
    numpy.ndarray, shape (2M, m)
        Rows on the probability simplex: ``mo_metrics.uniform_weights(m, M)`` followed by
        ``mo_metrics.random_weights(m, M, rng=rng)``.

    Examples
    --------
    >>> from pgmm.selection import candidate_preferences
    >>> candidates = candidate_preferences(2, 3, rng=0)
    >>> candidates.shape, bool((candidates.sum(axis=1).round(12) == 1).all())
    ((6, 2), True)
    >>> candidates[:3]
    array([[0. , 1. ],
           [0.5, 0.5],
           [1. , 0. ]])
    """
    m = check_reward_dim(m, "m")
    M = check_non_negative_int(M, "M")
    if M == 0:
        raise ValueError("M: expected a positive number of candidates, got 0")
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    even = np.asarray(mo_metrics.uniform_weights(m, M), dtype=np.float64)
    random = np.asarray(mo_metrics.random_weights(m, M, rng=generator), dtype=np.float64)
    return np.concatenate([even, random])


def hybrid_metric(
    points: ArrayLike,
    /,
    *,
    ref_point: ArrayLike,
    eta: float,
    scale: ArrayLike | None = None,
) -> float:
    """Hybrid metric ``H(Φ(points)) − η · S(Φ(points))`` of Eq. 3.

    Parameters
    ----------
    points : array_like, shape (n, m)
        Objective vectors (maximised); dominated ones and duplicates are filtered out (``Φ``),
        and so are those not weakly dominating ``ref_point`` (they add no hypervolume).
    ref_point : array_like, shape (m,)
        Reference point of the hypervolume.
    eta : float
        Weight of the sparsity penalty (``η ≥ 0``; the paper uses ``[0, 1]``).
    scale : array_like, shape (m,), optional
        Positive per-objective scale: the metric is computed on ``(points − ref_point) / scale``
        (reference point at the origin), making ``H`` and ``S`` dimensionless. Default: raw
        units.

    Returns
    -------
    float

    Examples
    --------
    >>> from pgmm.selection import hybrid_metric
    >>> front = [[1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [1.0, 1.0]]
    >>> hybrid_metric(front, ref_point=[0.0, 0.0], eta=0.0)  # hypervolume
    6.0
    >>> hybrid_metric(front, ref_point=[0.0, 0.0], eta=0.5)  # 6 - 0.5 * sparsity 2
    5.0
    >>> round(hybrid_metric(front, ref_point=[0, 0], eta=0.5, scale=[3, 3]), 6)  # 6/9 - 0.5 * 2/9
    0.555556
    """
    ref = finite_vector(ref_point, "ref_point")
    m = ref.shape[0]
    array = np.asarray(points, dtype=np.float64)
    z = finite_matrix(array.reshape(0, m) if array.size == 0 else array, "points", m)
    factor = _scale(scale, m)
    eta = _non_negative_float(eta, "eta")
    z = (z - ref) / factor
    return _metric(_pareto(z[(z >= 0).all(axis=1)]), eta)


def select_tasks(
    archive: ArrayLike,
    candidates: ArrayLike,
    predicted: ArrayLike,
    n: int,
    /,
    *,
    ref_point: ArrayLike | None = None,
    eta: float,
    scale: ArrayLike | Literal["auto"] | None = "auto",
) -> SelectionResult:
    """Greedy task selection (Algorithm 4): ``n`` preferences that best improve ``O(P̂)``.

    Parameters
    ----------
    archive : array_like, shape (P, m)
        Objective vectors ``F(P)`` of the Pareto archive (``P`` may be 0).
    candidates : array_like, shape (C, m)
        Candidate preferences, e.g. from :func:`candidate_preferences`.
    predicted : array_like, shape (C, m)
        Predicted objective vector of each candidate's task, raw units (for PG-Meta-MORL
        ``F(π_θ) + Δ(ω)``, :meth:`pgmm.prediction.ImprovementModel.predict`).
    n : int
        Number of preferences to select, at most ``C`` (each candidate is picked at most once).
    ref_point : array_like, shape (m,), optional
        Hypervolume reference point; default the origin.
    eta : float
        Weight ``η ≥ 0`` of the sparsity penalty.
    scale : "auto", array_like of shape (m,), or None, default "auto"
        Units of the metric: ``"auto"`` divides by ``max F − ref`` over archive and predictions
        (see the module docstring), an array fixes the scale, ``None`` is raw units.

    Returns
    -------
    SelectionResult
        The chosen preferences, their predictions, the metric after each pick, the candidate
        rows picked and the scale used.

    Examples
    --------
    >>> import numpy as np
    >>> from pgmm.selection import select_tasks
    >>> archive = [[4.0, 0.5], [0.5, 4.0]]  # two ends of a front, its middle missing
    >>> candidates = np.array([[1.0, 0.0], [0.75, 0.25], [0.5, 0.5], [0.25, 0.75], [0.0, 1.0]])
    >>> predicted = 1.0 + 2.0 * candidates  # a toy model: F = (1, 1) + 2ω
    >>> result = select_tasks(archive, candidates, predicted, 2, eta=0.0)
    >>> result.preferences  # the middle first; then (3, 1) and (2.5, 1.5) tie: first one wins
    array([[0.5, 0.5],
           [1. , 0. ]])
    >>> result.indices.tolist(), result.predicted.tolist()
    ([2, 0], [[2.0, 2.0], [3.0, 1.0]])
    """
    m = finite_matrix(candidates, "candidates").shape[1]
    prefs = preference_matrix(candidates, "candidates", m)
    num = prefs.shape[0]
    if num == 0:
        raise ValueError("candidates: expected at least one candidate, got 0")
    predicted = finite_matrix(predicted, "predicted", m, rows=num)
    points = np.asarray(archive, dtype=np.float64)
    points = finite_matrix(points.reshape(0, m) if points.size == 0 else points, "archive", m)
    ref = np.zeros(m) if ref_point is None else finite_vector(ref_point, "ref_point", m)
    eta = _non_negative_float(eta, "eta")
    n = check_non_negative_int(n, "n")
    if n > num:
        raise ValueError(f"n: expected at most {num} (the number of candidates), got {n}")

    if isinstance(scale, str) and scale == "auto":
        factor = _auto_scale(np.concatenate([points, predicted]), ref)
    else:
        factor = _scale(scale, m)

    def units(p: NDArray[np.float64]) -> NDArray[np.float64]:
        return (p - ref) / factor

    front = units(points)
    front = _pareto(front[np.all(front >= 0, axis=1)])
    proposals = units(predicted)
    inside = np.all(proposals >= 0, axis=1)
    available = np.ones(num, dtype=bool)
    current = _metric(front, eta)

    picks, scores = [], []
    for _ in range(n):
        values = np.full(num, current)
        # A candidate weakly dominated by P̂ (or outside the box) leaves Q, hence O, unchanged.
        covered = np.all(front[None, :, :] >= proposals[:, None, :], axis=2).any(axis=1)
        for c in np.flatnonzero(available & inside & ~covered):
            survivors = front[~(proposals[c] >= front).all(axis=1)]
            values[c] = _metric(np.concatenate([survivors, proposals[c : c + 1]]), eta)
        values[~available] = -np.inf
        best = int(np.argmax(values))  # first maximum: ties go to the earlier candidate
        if inside[best] and not covered[best]:
            front = np.concatenate(
                [front[~(proposals[best] >= front).all(axis=1)], proposals[[best]]]
            )
        current = float(values[best])
        picks.append(best)
        scores.append(current)
        available[best] = False

    indices = np.array(picks, dtype=np.int64)
    return SelectionResult(
        preferences=prefs[indices],
        predicted=predicted[indices],
        scores=np.array(scores, dtype=np.float64),
        indices=indices,
        scale=factor,
    )


def _pareto(z: NDArray[np.float64]) -> NDArray[np.float64]:
    if z.shape[0] <= 1:
        return z
    keep = np.asarray(mo_metrics.is_nondominated(z, keep_duplicates=False), dtype=bool)
    return z[keep]


def _metric(front: NDArray[np.float64], eta: float) -> float:
    """``H − η S`` of a non-dominated set with the reference point at the origin."""
    if front.shape[0] == 0:
        return 0.0
    value = float(mo_metrics.hypervolume(front, ref=np.zeros(front.shape[1])))
    if eta and front.shape[0] > 1:
        value -= eta * float(mo_metrics.sparsity(front))
    return value


def _auto_scale(points: NDArray[np.float64], ref: NDArray[np.float64]) -> NDArray[np.float64]:
    top = points.max(axis=0) - ref if points.shape[0] else np.zeros_like(ref)
    return np.where(top > 0, top, 1.0)


def _scale(value: ArrayLike | None, m: int) -> NDArray[np.float64]:
    if value is None:
        return np.ones(m)
    factor = finite_vector(value, "scale", m)
    if (factor <= 0).any():
        raise ValueError(f"scale: expected positive values, got {factor.tolist()}")
    return factor


def _non_negative_float(value: float, name: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = np.nan
    if not (np.isfinite(number) and number >= 0):
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return number
