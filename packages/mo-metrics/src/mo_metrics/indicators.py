"""Quality indicators beyond the hypervolume: sparsity, utility-based metrics, IGD, IGD+, the
additive and multiplicative epsilon indicators, cardinality.

All of them take objective vectors as rows. The utility-based metrics use the linear utility
``u(f) = w . f`` of the MORL literature, to be maximised. The reference-set indicators (IGD+,
epsilon) compare a front with a reference front; lower values are better for all of them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from mo_metrics._validation import (
    FloatArray,
    as_maximise,
    as_nonempty_points,
    as_points,
    as_weights,
    to_minimisation,
)
from mo_metrics.dominance import is_nondominated

__all__ = [
    "cardinality",
    "epsilon_additive",
    "epsilon_multiplicative",
    "expected_utility",
    "igd",
    "igd_plus",
    "maximum_utility_loss",
    "sparsity",
]

# Entries of the (reference point x front point) matrices computed at once in igd, igd_plus and
# the epsilon indicators: bounds their temporary arrays (two of this many floats).
_DISTANCE_BLOCK_ELEMENTS = 1 << 18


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
    nearest = _nearest(F, R, _sum_of_squares)
    return float(np.sqrt(nearest).mean())


def igd_plus(
    front: ArrayLike, /, reference_front: ArrayLike, *, maximise: bool | ArrayLike = True
) -> float:
    r"""IGD+ (Ishibuchi et al., 2015): the mean over the reference points of the distance to the
    front that counts only the objectives in which a front point is worse.

    For maximised objectives

    .. math::

        \mathrm{IGD^+}(A, R) = \frac{1}{|R|} \sum_{r \in R} \min_{a \in A}
            \sqrt{\sum_{j=1}^{m} \max(r_j - a_j, 0)^2}

    (``max(a_j - r_j, 0)`` for minimised ones). Unlike :func:`igd` it is weakly Pareto
    compliant: a front that weakly dominates another never has a larger IGD+.

    Parameters
    ----------
    front : array_like, shape (n_points, n_objectives)
        The approximation A; at least one point.
    reference_front : array_like, shape (n_reference, n_objectives)
        The reference set R (for example the true or best known front); at least one point.
        This is moocore's ``ref`` argument: ``igd_plus(A, R)`` here is
        ``moocore.igd_plus(A, ref=R, maximise=True)``.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised (the MORL convention; moocore minimises by default);
        one bool for all objectives or one per objective.

    Returns
    -------
    float
        IGD+, >= 0; 0 exactly when every reference point is weakly dominated by a point of the
        front. Lower is better.

    Raises
    ------
    ValueError
        If either set is empty, not 2-D or not finite, their numbers of objectives differ, or
        ``maximise`` has the wrong length.

    See Also
    --------
    igd : the plain (not Pareto-compliant) distance.

    Examples
    --------
    Example 4 of Ishibuchi et al.: A is better than B in the Pareto sense, and IGD+ (unlike IGD)
    says so. Here the objectives are minimised.

    >>> from mo_metrics import igd, igd_plus
    >>> R = [[10, 0], [6, 1], [2, 2], [1, 6], [0, 10]]
    >>> A = [[4, 2], [3, 3], [2, 4]]
    >>> B = [[8, 2], [4, 4], [2, 8]]
    >>> round(igd_plus(A, R, maximise=False), 6), round(igd_plus(B, R, maximise=False), 6)
    (1.482843, 2.260113)
    >>> round(igd(A, R), 6), round(igd(B, R), 6)
    (3.707092, 2.591483)
    >>> igd_plus([[2, 2]], [[1, 2], [2, 1]])  # maximised: the front dominates both
    0.0
    """
    F, R, flip = _front_and_reference(front, reference_front, maximise)
    A = to_minimisation(F, flip)
    nearest = _nearest(A, to_minimisation(R, flip), _sum_of_squared_shortfalls)
    return float(np.sqrt(nearest).mean())


def epsilon_additive(
    front: ArrayLike, /, reference_front: ArrayLike, *, maximise: bool | ArrayLike = True
) -> float:
    r"""Additive epsilon indicator (Zitzler et al., 2003): the smallest amount by which every
    point of the front must be improved, in every objective, so that the front weakly dominates
    the reference front.

    For maximised objectives

    .. math::

        \varepsilon_+(A, R) = \max_{r \in R} \min_{a \in A} \max_{j} (r_j - a_j)

    (``a_j - r_j`` for minimised ones), that is the smallest ε such that every reference point
    is weakly dominated by some ``a + ε`` (``a - ε`` when minimising).

    Parameters
    ----------
    front : array_like, shape (n_points, n_objectives)
        The approximation A; at least one point.
    reference_front : array_like, shape (n_reference, n_objectives)
        The reference set R; at least one point. This is moocore's ``ref`` argument:
        ``epsilon_additive(A, R)`` here is ``moocore.epsilon_additive(A, ref=R, maximise=True)``.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised (moocore minimises by default); one bool for all or
        one per objective.

    Returns
    -------
    float
        ε, in objective units; lower is better. It is <= 0 exactly when the front already weakly
        dominates every reference point, 0 when the reference front is a subset of the front,
        and negative when the front is strictly better than needed in every objective.

    Raises
    ------
    ValueError
        As for :func:`igd_plus`.

    See Also
    --------
    epsilon_multiplicative : the scale-free variant for positive objectives.

    Examples
    --------
    >>> from mo_metrics import epsilon_additive
    >>> epsilon_additive([[1, 3], [3, 1]], [[2, 2], [0, 4]])  # lift by 1 to cover both
    1.0
    >>> epsilon_additive([[2, 2]], [[1, 1]])  # already better by 1
    -1.0
    >>> epsilon_additive([[1, 3], [3, 1]], [[1, 3], [3, 1]], maximise=False)
    0.0
    """
    F, R, flip = _front_and_reference(front, reference_front, maximise)
    nearest = _nearest(to_minimisation(F, flip), to_minimisation(R, flip), _largest)
    return float(nearest.max())


def epsilon_multiplicative(
    front: ArrayLike, /, reference_front: ArrayLike, *, maximise: bool | ArrayLike = True
) -> float:
    r"""Multiplicative epsilon indicator (Zitzler et al., 2003) for strictly positive objectives:
    the smallest factor by which the front must be scaled so that it weakly dominates the
    reference front.

    For maximised objectives

    .. math::

        \varepsilon_\times(A, R) = \max_{r \in R} \min_{a \in A} \max_{j} \frac{r_j}{a_j}

    (``a_j / r_j`` for minimised ones), that is the smallest ε such that every reference point
    is weakly dominated by some ``ε a`` (``a / ε`` when minimising).

    Parameters
    ----------
    front : array_like, shape (n_points, n_objectives)
        The approximation A; at least one point, every value > 0.
    reference_front : array_like, shape (n_reference, n_objectives)
        The reference set R; at least one point, every value > 0. This is moocore's ``ref``
        argument: ``epsilon_multiplicative(A, R)`` here is
        ``moocore.epsilon_mult(A, ref=R, maximise=True)``.
    maximise : bool or sequence of bool, default True
        Whether objectives are maximised (moocore minimises by default); one bool for all or
        one per objective.

    Returns
    -------
    float
        ε > 0, a ratio; lower is better. It is <= 1 exactly when the front already weakly
        dominates every reference point, and 1 when the reference front is a subset of the
        front.

    Raises
    ------
    ValueError
        As for :func:`igd_plus`, and if a value of either set is not strictly positive (the
        ratio is meaningless across zero: shift the objectives first, or use
        :func:`epsilon_additive`).

    See Also
    --------
    epsilon_additive : the same idea in objective units, for any sign.

    Examples
    --------
    >>> from mo_metrics import epsilon_multiplicative
    >>> epsilon_multiplicative([[1, 4], [4, 1]], [[2, 2]])  # double either point
    2.0
    >>> epsilon_multiplicative([[1, 4], [4, 1]], [[2, 2]], maximise=False)
    2.0
    >>> epsilon_multiplicative([[4, 4]], [[2, 1]])
    0.5
    """
    F, R, flip = _front_and_reference(front, reference_front, maximise)
    _check_positive(F, "front")
    _check_positive(R, "reference_front")
    # max_j a_j / r_j (minimised) or r_j / a_j (maximised) as max_j A_j * B_j.
    A = np.where(flip, 1.0 / F, F)
    B = np.where(flip, R, 1.0 / R)
    nearest = _nearest(A, B, _largest, pair=np.multiply)
    return float(nearest.max())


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


def _front_and_reference(
    front: ArrayLike, reference_front: ArrayLike, maximise: bool | ArrayLike
) -> tuple[np.ndarray, np.ndarray, bool | np.ndarray]:
    F = as_nonempty_points(front, "front")
    R = as_nonempty_points(reference_front, "reference_front", n_objectives=F.shape[1])
    return F, R, as_maximise(maximise, F.shape[1])


def _check_positive(arr: np.ndarray, name: str) -> None:
    bad = np.argwhere(arr <= 0)
    if len(bad):
        row, col = (int(i) for i in bad[0])
        raise ValueError(
            f"{name}: expected values > 0 (the multiplicative epsilon compares ratios),"
            f" got {arr[row, col]} at index ({row}, {col})"
        )


# The reference-set indicators are minima over the front, for each reference point, of terms
# accumulated one objective at a time over whole (reference x front) slices: numpy reduces 2-D
# slices far faster than a (reference, front, objective) array over its short last axis. Each
# fold takes the running total (None before the first objective) and this objective's slice,
# which it may overwrite.
Fold = Callable[[np.ndarray | None, np.ndarray], np.ndarray]


def _sum_of_squares(total: np.ndarray | None, diff: np.ndarray) -> np.ndarray:
    np.multiply(diff, diff, out=diff)
    return diff.copy() if total is None else np.add(total, diff, out=total)


def _sum_of_squared_shortfalls(total: np.ndarray | None, diff: np.ndarray) -> np.ndarray:
    np.maximum(diff, 0.0, out=diff)
    return _sum_of_squares(total, diff)


def _largest(total: np.ndarray | None, term: np.ndarray) -> np.ndarray:
    return term.copy() if total is None else np.maximum(total, term, out=total)


def _nearest(
    A: np.ndarray, B: np.ndarray, fold: Fold, *, pair: np.ufunc = np.subtract
) -> np.ndarray:
    """For each row b of B, the minimum over the rows a of A of ``fold`` accumulated over the
    objectives j of ``pair(a_j, b_j)``."""
    n_front, m = A.shape
    columns = [np.ascontiguousarray(A[:, j]) for j in range(m)]
    nearest = np.empty(len(B))
    step = max(1, _DISTANCE_BLOCK_ELEMENTS // n_front)
    scratch = np.empty((min(step, len(B)), n_front))
    for lo in range(0, len(B), step):
        rows = B[lo : lo + step]
        work = scratch[: len(rows)]
        total = None
        for j in range(m):
            pair(columns[j], rows[:, j, None], out=work)
            total = fold(total, work)
        assert total is not None
        nearest[lo : lo + len(rows)] = total.min(axis=1)
    return nearest


def _best_utilities(F: FloatArray, W: FloatArray) -> FloatArray:
    """Best linear utility in ``F`` for every weight row of ``W``."""
    # numpy's stubs type a reduction along an axis as Any; the dtype is float64 here.
    best: FloatArray = (W @ F.T).max(axis=1)
    return best
