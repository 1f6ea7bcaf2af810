"""Preference weights on the probability simplex: an even, reproducible spread and random ones."""

from __future__ import annotations

import numbers
from itertools import combinations
from math import comb

import numpy as np
from numpy.typing import NDArray

from mo_metrics._validation import as_positive_int

__all__ = ["random_weights", "uniform_weights"]

# When n is not a simplex-lattice size, n points are picked from a lattice this many times
# larger (more candidates give a more even spread, at linear cost).
_CANDIDATES_PER_WEIGHT = 10


def uniform_weights(m: int, n: int) -> NDArray[np.float64]:
    """``n`` evenly spread preference weights for ``m`` objectives.

    The result is deterministic (no randomness), so it is exactly reproducible.

    - ``m = 2``: the paper's evenly spaced grid, row ``i`` is ``[i / (n-1), 1 - i / (n-1)]``,
      from ``[0, 1]`` to ``[1, 0]``.
    - ``m >= 3`` and ``n`` a simplex-lattice size ``C(H + m - 1, m - 1)`` (3, 6, 10, 15, ...
      for m = 3): all weights with entries in ``{0, 1/H, ..., 1}`` (the Das-Dennis lattice).
    - otherwise: ``n`` points picked from a finer lattice by farthest-point sampling, starting
      from the unit vectors (pure preferences for one objective), so every objective's corner
      is included when ``n >= m``.

    Rows are in lexicographic order (first entry ascending, then the second, ...). For
    ``n = 1`` the single row is the centre ``[1/m, ..., 1/m]``; for ``m = 1`` every row is
    ``[1.0]``.

    Parameters
    ----------
    m : int
        Number of objectives, >= 1.
    n : int
        Number of weight vectors, >= 1.

    Returns
    -------
    numpy.ndarray, shape (n, m)
        Non-negative rows summing to 1.

    Raises
    ------
    ValueError
        If ``m`` or ``n`` is not a positive integer.

    See Also
    --------
    random_weights : weights drawn uniformly at random from the simplex.

    Examples
    --------
    >>> from mo_metrics import uniform_weights
    >>> uniform_weights(2, 5)
    array([[0.  , 1.  ],
           [0.25, 0.75],
           [0.5 , 0.5 ],
           [0.75, 0.25],
           [1.  , 0.  ]])
    >>> uniform_weights(3, 6)
    array([[0. , 0. , 1. ],
           [0. , 0.5, 0.5],
           [0. , 1. , 0. ],
           [0.5, 0. , 0.5],
           [0.5, 0.5, 0. ],
           [1. , 0. , 0. ]])
    """
    m = as_positive_int(m, "m")
    n = as_positive_int(n, "n")
    if m == 1:
        return np.ones((n, 1))
    if n == 1:
        return np.full((1, m), 1.0 / m)
    divisions = _smallest_lattice(m, n)
    if comb(divisions + m - 1, m - 1) == n:
        return _lattice(m, divisions)
    candidates = _lattice(m, _smallest_lattice(m, _CANDIDATES_PER_WEIGHT * n))
    return candidates[np.sort(_farthest_points(candidates, n))]


def random_weights(m: int, n: int, *, rng: int | np.random.Generator) -> NDArray[np.float64]:
    """``n`` preference weights drawn uniformly from the simplex of ``m`` objectives.

    Uniform on the simplex means the flat Dirichlet(1, ..., 1) distribution, sampled as
    normalised standard exponentials.

    Parameters
    ----------
    m : int
        Number of objectives, >= 1.
    n : int
        Number of weight vectors, >= 1.
    rng : int or numpy.random.Generator
        A seed (a non-negative int, for reproducible weights) or a generator to draw from (its
        state advances).

    Returns
    -------
    numpy.ndarray, shape (n, m)
        Non-negative rows summing to 1.

    Raises
    ------
    ValueError
        If ``m`` or ``n`` is not a positive integer, or ``rng`` a negative seed.
    TypeError
        If ``rng`` is neither an int nor a ``numpy.random.Generator``.

    See Also
    --------
    uniform_weights : an evenly spread, deterministic set.

    Examples
    --------
    >>> from mo_metrics import random_weights
    >>> w = random_weights(3, 4, rng=0)
    >>> w.shape, bool(np.allclose(w.sum(axis=1), 1.0)), bool((w >= 0).all())
    ((4, 3), True, True)
    >>> bool(np.array_equal(w, random_weights(3, 4, rng=0)))
    True
    """
    m = as_positive_int(m, "m")
    n = as_positive_int(n, "n")
    draws = _generator(rng).standard_exponential((n, m))
    draws /= draws.sum(axis=1, keepdims=True)
    return draws


def _generator(rng: object) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, bool) or not isinstance(rng, numbers.Integral):
        raise TypeError(
            f"rng: expected an int seed or a numpy.random.Generator, got {type(rng).__name__}"
        )
    if rng < 0:
        raise ValueError(f"rng: expected a non-negative seed, got {rng}")
    return np.random.default_rng(int(rng))


def _smallest_lattice(m: int, size: int) -> int:
    """Fewest divisions H whose simplex lattice has at least ``size`` points."""
    divisions = 1
    while comb(divisions + m - 1, m - 1) < size:
        divisions += 1
    return divisions


def _lattice(m: int, divisions: int) -> NDArray[np.float64]:
    """All weights with entries in {0, 1/H, ..., 1}, in lexicographic order (stars and bars)."""
    slots = divisions + m - 1
    bars = np.array(list(combinations(range(slots), m - 1)), dtype=np.intp)
    edges = np.concatenate(
        [np.full((len(bars), 1), -1), bars, np.full((len(bars), 1), slots)], axis=1
    )
    return (np.diff(edges, axis=1) - 1) / divisions


def _farthest_points(candidates: NDArray[np.float64], n: int) -> NDArray[np.intp]:
    """Indices of ``n`` candidates chosen greedily, each farthest from those chosen before it,
    starting with the unit vectors."""
    m = candidates.shape[1]
    corners = [int(i) for i in candidates.argmax(axis=0)][: min(n, m)]
    nearest = np.full(len(candidates), np.inf)
    for i in corners:
        np.minimum(nearest, np.sum((candidates - candidates[i]) ** 2, axis=1), out=nearest)
    chosen = list(corners)
    while len(chosen) < n:
        i = int(nearest.argmax())  # first index on ties: deterministic
        chosen.append(i)
        np.minimum(nearest, np.sum((candidates - candidates[i]) ** 2, axis=1), out=nearest)
    return np.array(chosen, dtype=np.intp)
