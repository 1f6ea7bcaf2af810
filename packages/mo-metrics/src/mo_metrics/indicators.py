"""Quality indicators beyond the hypervolume: sparsity, utility-based metrics, IGD, cardinality.

All of them take objective vectors as rows. The utility-based metrics use the linear utility
``u(f) = w . f`` of the MORL literature, to be maximised.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from mo_metrics._validation import as_nonempty_points, as_points, as_weights
from mo_metrics.dominance import is_nondominated

__all__ = ["cardinality", "expected_utility", "igd", "maximum_utility_loss", "sparsity"]

# Entries of the (reference point x front point) distance matrix computed at once in igd.
_DISTANCE_BLOCK_ELEMENTS = 1 << 20


def sparsity(points: ArrayLike, /) -> float:
    r"""Sparsity of a Pareto front approximation (Definition 2 of the PG-Meta-MORL paper).

    .. math::

        S(Q) = \frac{1}{|Q| - 1} \sum_{i=1}^{m} \sum_{j=1}^{|Q|-1}
               \big(\hat{Q}_i(j) - \hat{Q}_i(j + 1)\big)^2

    where :math:`\hat{Q}_i(j)` is the j-th value of objective i sorted over the set. Lower is
    denser. For a 2-D front this is the mean squared distance between neighbouring points.

    Parameters
    ----------
    points : array_like, shape (n_points, n_objectives)
        The front Q, used as given: no dominance filtering is done here, pass a front (for
        example :func:`~mo_metrics.pareto_front` of an archive).

    Returns
    -------
    float
        The sparsity, >= 0. It is 0.0 when there are fewer than two points: there is no gap to
        measure (and the formula's 1 / (|Q| - 1) is undefined for one point).

    Raises
    ------
    ValueError
        If ``points`` is not 2-D or holds NaN or inf.

    Examples
    --------
    Four points with consecutive squared distances 2, 2 and 8, as in Fig. 2(b) of the paper:

    >>> from mo_metrics import sparsity
    >>> sparsity([[0, 4], [1, 3], [2, 2], [4, 0]])
    4.0
    >>> sparsity([[1.0, 2.0]])
    0.0
    """
    Q = as_points(points)
    n = len(Q)
    if n < 2:
        return 0.0
    gaps = np.diff(np.sort(Q, axis=0), axis=0)
    return float(np.sum(gaps * gaps) / (n - 1))


def expected_utility(front: ArrayLike, /, weights: ArrayLike) -> float:
    """Expected utility of a front under linear utilities: the mean over weights of the best
    ``w . f`` in the front.

    Parameters
    ----------
    front : array_like, shape (n_points, n_objectives)
        Objective vectors (maximised); at least one point.
    weights : array_like, shape (n_weights, n_objectives) or (n_objectives,)
        Preference weights, each non-negative and summing to 1 (for example
        :func:`~mo_metrics.uniform_weights`).

    Returns
    -------
    float
        ``mean_w max_f w . f``.

    Raises
    ------
    ValueError
        If ``front`` is empty, not 2-D or not finite, or if ``weights`` has the wrong number of
        objectives, a negative entry or a row not summing to 1.

    Examples
    --------
    >>> from mo_metrics import expected_utility
    >>> expected_utility([[1, 0], [0, 1]], [[1, 0], [0.5, 0.5], [0, 1]])
    0.8333333333333334
    """
    F = as_nonempty_points(front, "front")
    W = as_weights(weights, F.shape[1])
    return float(np.mean(_best_utilities(F, W)))


def maximum_utility_loss(
    front: ArrayLike, /, reference_front: ArrayLike, weights: ArrayLike
) -> float:
    """Maximum utility loss: the largest shortfall, over the weights, of the front's best linear
    utility against the reference front's best.

    Parameters
    ----------
    front : array_like, shape (n_points, n_objectives)
        Objective vectors (maximised); at least one point.
    reference_front : array_like, shape (n_reference, n_objectives)
        The reference (for example the true or best known) front; at least one point.
    weights : array_like, shape (n_weights, n_objectives) or (n_objectives,)
        Preference weights, each non-negative and summing to 1.

    Returns
    -------
    float
        ``max_w (max_r w . r - max_f w . f)``. It is 0 when the front attains the reference's
        best utility for every weight, and negative if the front beats the reference for every
        weight.

    Raises
    ------
    ValueError
        As for :func:`expected_utility`, and if ``reference_front`` is empty or its number of
        objectives differs from the front's.

    Examples
    --------
    >>> from mo_metrics import maximum_utility_loss
    >>> maximum_utility_loss([[1, 0], [0, 1]], [[1, 0], [0, 1], [0.75, 0.75]], [[0.5, 0.5]])
    0.25
    """
    F = as_nonempty_points(front, "front")
    R = as_nonempty_points(reference_front, "reference_front", n_objectives=F.shape[1])
    W = as_weights(weights, F.shape[1])
    return float(np.max(_best_utilities(R, W) - _best_utilities(F, W)))


def igd(front: ArrayLike, /, reference_front: ArrayLike) -> float:
    """Inverted generational distance: the mean Euclidean distance from each reference point to
    its nearest point of the front.

    Parameters
    ----------
    front : array_like, shape (n_points, n_objectives)
        The approximation; at least one point.
    reference_front : array_like, shape (n_reference, n_objectives)
        The reference front; at least one point.

    Returns
    -------
    float
        ``mean_r min_f ||r - f||_2``; 0 when every reference point is in the front. Lower is
        better. Direction-free: maximisation and minimisation give the same value.

    Raises
    ------
    ValueError
        If either set is empty, not 2-D or not finite, or their numbers of objectives differ.

    Examples
    --------
    >>> from mo_metrics import igd
    >>> igd([[0, 0]], [[3, 4], [0, 0]])
    2.5
    """
    F = as_nonempty_points(front, "front")
    R = as_nonempty_points(reference_front, "reference_front", n_objectives=F.shape[1])
    nearest = np.empty(len(R))
    step = max(1, _DISTANCE_BLOCK_ELEMENTS // len(F))
    for lo in range(0, len(R), step):
        diff = R[lo : lo + step, None, :] - F[None, :, :]
        nearest[lo : lo + step] = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff).min(axis=1))
    return float(nearest.mean())


def cardinality(front: ArrayLike, /, *, maximise: bool | ArrayLike = True) -> int:
    """Number of distinct non-dominated points.

    Parameters
    ----------
    front : array_like, shape (n_points, n_objectives)
        Objective vectors; may be empty.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised; one bool for all or one per objective.

    Returns
    -------
    int
        ``len(pareto_front(front))``: dominated points and extra copies of a point are not
        counted, so for a front without duplicates this is just its length.

    Raises
    ------
    ValueError
        If ``front`` is not 2-D or holds NaN or inf.

    Examples
    --------
    >>> from mo_metrics import cardinality
    >>> cardinality([[1, 2], [2, 1], [2, 1], [0, 0]])
    2
    """
    return int(np.count_nonzero(is_nondominated(front, maximise=maximise)))


def _best_utilities(F: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Best linear utility in ``F`` for every weight row of ``W``."""
    return (W @ F.T).max(axis=1)
