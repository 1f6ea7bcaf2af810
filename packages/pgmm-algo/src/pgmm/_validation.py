"""One place that checks user input for the pgmm modules and words the errors.

Every check raises ``ValueError`` naming the argument and saying what was expected.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

# A matrix given as rows that are each array-like ([w1, w2]); numpy's ArrayLike has no such member.
RowsLike = ArrayLike | Sequence[ArrayLike]


def check_reward_dim(value: Any, name: str = "reward_dim") -> int:
    """A number of objectives: an integer of at least 2."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 2:
        raise ValueError(f"{name}: expected an integer >= 2, got {value!r}")
    return int(value)


def check_non_negative_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ValueError(f"{name}: expected a non-negative integer, got {value!r}")
    return int(value)


def finite_vector(value: ArrayLike, name: str, length: int | None = None) -> NDArray[np.float64]:
    """A new 1-D float64 array of finite numbers (of ``length`` entries, if given)."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a 1-D array of numbers, got {value!r}") from None
    if array.ndim != 1 or (length is not None and array.shape[0] != length):
        expected = "(n,)" if length is None else f"({length},)"
        raise ValueError(f"{name}: expected shape {expected}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: expected finite values, got {array.tolist()}")
    return array


def finite_matrix(
    value: RowsLike,
    name: str,
    columns: int | None = None,
    rows: int | None = None,
    *,
    empty_any_width: bool = False,
) -> NDArray[np.float64]:
    """A new 2-D float64 array of finite numbers, ``(rows, columns)`` where given.

    With ``empty_any_width``, a 2-D array of no rows is accepted whatever its width and
    returned as ``(0, columns)``.
    """
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a 2-D array of numbers, got {value!r}") from None
    if empty_any_width and columns is not None and array.ndim == 2 and array.shape[0] == 0:
        array = array.reshape(0, columns)
    if (
        array.ndim != 2
        or (columns is not None and array.shape[1] != columns)
        or (rows is not None and array.shape[0] != rows)
    ):
        expected = f"({'n' if rows is None else rows}, {'m' if columns is None else columns})"
        raise ValueError(f"{name}: expected shape {expected}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: expected finite values")
    return array


def preference_matrix(value: RowsLike, name: str, columns: int) -> NDArray[np.float64]:
    """Preferences ω, one per row: ``columns`` finite non-negative weights summing to 1.

    The one preference check of pgmm (task selection, the data buffer R, adaptation and the
    ``--weights`` of the command line, which passes its flag as ``name``). Entries down to
    −1e-9 and sums within 1e-6 of 1 pass, for rounding.
    """
    array = finite_matrix(value, name)
    if array.shape[1] != columns:
        raise ValueError(
            f"{name}: expected {columns} weights per preference (one per objective), "
            f"got {array.shape[1]}"
        )
    sums = array.sum(axis=1)
    bad = np.flatnonzero((array < -1e-9).any(axis=1) | (np.abs(sums - 1.0) > 1e-6))
    if bad.size:
        row = int(bad[0])
        where = ("", "") if array.shape[0] == 1 else (" in every row", f"row {row}: ")
        raise ValueError(
            f"{name}: expected non-negative weights summing to 1{where[0]}, got {where[1]}"
            f"{array[row].tolist()} (sum {sums[row]:.6g})"
        )
    return array
