"""Turn array-likes into checked float arrays, and word the errors, in one place.

Every public function goes through these helpers, so every error message names the argument
and states what was expected and what was received. The returned arrays may share memory with
the caller's input: the rest of the package treats them as read-only.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

# Weight rows must sum to 1 within this absolute tolerance (float32 round-off passes).
WEIGHT_SUM_ATOL = 1e-6

# The dtypes the validators guarantee, for the signatures of the modules that use them.
FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IndexArray = NDArray[np.intp]


def as_float_array(value: ArrayLike, name: str) -> FloatArray:
    """Convert ``value`` to a float64 array (no copy when it already is one)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"{name}: expected a numeric array-like, got {type(value).__name__} ({err})"
        ) from None
    if arr.dtype.kind == "c":
        raise ValueError(f"{name}: expected real values, got an array of complex dtype {arr.dtype}")
    try:
        if arr.dtype.kind not in "biufO":
            raise TypeError
        return arr.astype(np.float64, copy=False)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}: expected numbers (convertible to float), got an array of dtype {arr.dtype}"
        ) from None


def check_finite(arr: np.ndarray, name: str) -> None:
    """Raise if ``arr`` holds a NaN or an infinity, pointing at the first offender."""
    # The sum is one fast pass; it is non-finite whenever an element is (or on overflow,
    # which the exact check below then clears).
    if math.isfinite(arr.sum()):
        return
    bad = np.argwhere(~np.isfinite(arr))
    if len(bad) == 0:
        return
    where = ", ".join(str(int(i)) for i in bad[0])
    raise ValueError(f"{name}: expected finite values, got {arr[tuple(bad[0])]} at index ({where})")


def as_points(
    points: ArrayLike, name: str = "points", *, n_objectives: int | None = None
) -> FloatArray:
    """Return ``points`` as a finite 2-D float array of shape (n_points, n_objectives).

    An empty 1-D input (``[]``) means "no points"; it becomes shape (0, n_objectives), with
    n_objectives 0 when not known.
    """
    arr = as_float_array(points, name)
    if arr.ndim == 1 and arr.size == 0:
        return np.empty((0, 0 if n_objectives is None else n_objectives))
    if arr.ndim != 2:
        raise ValueError(
            f"{name}: expected a 2-D array of shape (n_points, n_objectives), got a {arr.ndim}-D"
            f" array of shape {arr.shape}"
        )
    if arr.shape[1] == 0 and arr.shape[0] > 0:
        raise ValueError(f"{name}: expected at least one objective (column), got shape {arr.shape}")
    if n_objectives is not None and arr.shape[1] != n_objectives:
        raise ValueError(
            f"{name}: expected {n_objectives} objectives (columns), got shape {arr.shape}"
        )
    check_finite(arr, name)
    return arr


def as_nonempty_points(
    points: ArrayLike, name: str, *, n_objectives: int | None = None
) -> FloatArray:
    """Like :func:`as_points`, for quantities that are undefined on an empty set."""
    arr = as_points(points, name, n_objectives=n_objectives)
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one point, got an empty array")
    return arr


def as_ref(ref: ArrayLike, n_objectives: int, name: str = "ref") -> FloatArray:
    """Return the reference point as a finite 1-D float array with one value per objective."""
    arr = as_float_array(ref, name)
    if arr.ndim != 1:
        raise ValueError(
            f"{name}: expected a 1-D array with one value per objective, got a {arr.ndim}-D array"
            f" of shape {arr.shape}"
        )
    if n_objectives == 0:
        # No points to tell the number of objectives; the reference point decides it.
        if arr.size == 0:
            raise ValueError(f"{name}: expected at least one value, got an empty array")
    elif arr.size != n_objectives:
        raise ValueError(
            f"{name}: expected length {n_objectives} (one value per objective of the points),"
            f" got length {arr.size}"
        )
    check_finite(arr, name)
    return arr


def as_maximise(maximise: bool | ArrayLike, n_objectives: int) -> bool | BoolArray:
    """Return ``maximise`` as one bool for all objectives, or a bool array of length m."""
    if maximise is True or maximise is False:  # the common case, kept cheap
        return maximise
    arr = np.asarray(maximise)
    if arr.dtype != np.bool_:
        raise ValueError(
            "maximise: expected a bool or a sequence of bools (one per objective), got"
            f" {maximise!r} of dtype {arr.dtype}"
        )
    if arr.ndim == 0:
        return bool(arr)
    if arr.ndim != 1 or arr.size != n_objectives:
        raise ValueError(
            f"maximise: expected a bool or {n_objectives} bools (one per objective),"
            f" got shape {arr.shape}"
        )
    return arr


def to_minimisation(points: FloatArray, maximise: bool | BoolArray) -> FloatArray:
    """Return a new array in which every objective is to be minimised."""
    if maximise is True or maximise is False:
        return -points if maximise else points.copy()
    if maximise.all():
        return -points
    if not maximise.any():
        return points.copy()
    return np.where(maximise, -points, points)


def as_weights(weights: ArrayLike, n_objectives: int, name: str = "weights") -> FloatArray:
    """Return preference weights as a 2-D array (n_weights, n_objectives) of simplex points.

    A 1-D input is a single weight vector.
    """
    arr = as_float_array(weights, name)
    if arr.ndim == 1 and arr.size > 0:
        arr = arr[np.newaxis, :]
    if arr.ndim != 2:
        raise ValueError(
            f"{name}: expected a 1-D weight vector or a 2-D array of shape (n_weights,"
            f" n_objectives), got a {arr.ndim}-D array of shape {arr.shape}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one weight vector, got shape {arr.shape}")
    if arr.shape[1] != n_objectives:
        raise ValueError(
            f"{name}: expected {n_objectives} columns (one entry per objective), got"
            f" shape {arr.shape}"
        )
    check_finite(arr, name)
    negative = np.argwhere(arr < 0)
    if len(negative):
        row, col = (int(i) for i in negative[0])
        raise ValueError(
            f"{name}: expected non-negative weights, got {arr[row, col]} in row {row}, column {col}"
        )
    sums = arr.sum(axis=1)
    off = np.flatnonzero(np.abs(sums - 1.0) > WEIGHT_SUM_ATOL)
    if len(off):
        row = int(off[0])
        raise ValueError(
            f"{name}: expected rows summing to 1 (within {WEIGHT_SUM_ATOL}), got a sum of"
            f" {float(sums[row])!r} in row {row}"
        )
    return arr


def as_positive_int(value: object, name: str) -> int:
    """Return ``value`` as a Python int >= 1 (bools are rejected)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}: expected a positive integer, got {value!r}")
    if value < 1:
        raise ValueError(f"{name}: expected a positive integer (>= 1), got {value}")
    return int(value)
