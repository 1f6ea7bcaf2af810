"""The improvement prediction model Δ of PG-Meta-MORL (Section IV.C) and its data buffer R.

For every objective ``i`` the expected improvement of a policy adapted from the meta-policy with
preference ``ω`` is modelled by the monotonic hyperbolic function of the paper::

    Δ_i(ω_i) = d · (e^{a(ω_i − b)} − 1) / (e^{a(ω_i − b)} + 1) + c = d · tanh(a(ω_i − b) / 2) + c

and the predicted objective vector of the task is ``F(π_θ) + Δ(ω)``. The four parameters are
fitted per objective (:func:`fit_hyperbolic`) on the RL data buffer R (:class:`TaskBuffer`) of
tuples ``(ω, F(π_θ), F(π_θi))``, with ``x = ω_i`` and ``y = F_i(π_θi) − F_i(π_θ)``;
:class:`ImprovementModel` fits the recent tuples and predicts. Scaling, bounds, loss, initial
guess and degenerate data, where the paper is silent: the package README, "The improvement
model Δ".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from pgmm._validation import (
    RowsLike,
    check_non_negative_int,
    check_reward_dim,
    finite_matrix,
    finite_vector,
    preference_matrix,
)

__all__ = [
    "HyperbolicFit",
    "ImprovementModel",
    "TaskBuffer",
    "fit_hyperbolic",
    "hyperbolic",
]

_A_BOUNDS = (0.1, 20.0)
_A_START = 5.0
_DISTINCT_TOL = 1e-6
_RELATIVE_F_SCALE = 0.1  # soft_l1's f_scale, in units of the data spread
_MIN_PREFERENCES = 4  # distinct preferences the window reaches back for: one per parameter


def hyperbolic(w: ArrayLike, a: float, b: float, c: float, d: float) -> NDArray[np.float64]:
    """Evaluate the hyperbolic improvement model ``d·(e^{a(w−b)} − 1)/(e^{a(w−b)} + 1) + c``.

    Computed as ``d·tanh(a(w − b)/2) + c``, which is the same function without overflow for
    large ``|a(w − b)|``.

    Parameters
    ----------
    w : array_like
        Preference weights of one objective, any shape.
    a, b, c, d : float
        Steepness, inflection point, offset (the value at ``w = b``) and half-amplitude.

    Returns
    -------
    numpy.ndarray
        ``Δ(w)`` with the shape of ``w``.

    Examples
    --------
    >>> from pgmm.prediction import hyperbolic
    >>> hyperbolic([0.0, 0.5, 1.0], a=2.0, b=0.5, c=1.0, d=3.0).round(4)
    array([-0.3864,  1.    ,  2.3864])
    >>> float(hyperbolic(1.0, a=1e4, b=0.0, c=0.0, d=1.0))  # no overflow
    1.0
    """
    w = np.asarray(w, dtype=np.float64)
    return d * np.tanh(0.5 * a * (w - b)) + c


@dataclass(frozen=True)
class HyperbolicFit:
    """Fitted parameters of one objective's improvement model, in raw units.

    Attributes
    ----------
    a, b, c, d : float
        Parameters of :func:`hyperbolic`.
    cost : float
        Final value of the robust cost ``0.5 Σ ρ(r²)`` in raw units (scipy's definition).
    success : bool
        Whether the optimiser reported convergence (always true for the constant model).
    kind : {"hyperbolic", "fixed_shape", "constant"}
        Which model was fitted: all four parameters, only ``c`` and ``d`` (two or three distinct
        preference values), or only ``c`` (one preference value).
    n_points : int
        Number of data points used.
    """

    a: float
    b: float
    c: float
    d: float
    cost: float
    success: bool
    kind: str = "hyperbolic"
    n_points: int = 0

    def __call__(self, w: ArrayLike) -> NDArray[np.float64]:
        """Predicted improvement at preference weights ``w`` (see :func:`hyperbolic`)."""
        return hyperbolic(w, self.a, self.b, self.c, self.d)


def fit_hyperbolic(
    w: ArrayLike,
    delta: ArrayLike,
    /,
    *,
    sample_weight: ArrayLike | None = None,
) -> HyperbolicFit:
    """Fit ``Δ(w) = d·tanh(a(w − b)/2) + c`` to observed improvements with a robust loss.

    The scaling, the bounds, the ``soft_l1`` loss and its threshold are fixed (the package
    README, "The improvement model Δ").

    Parameters
    ----------
    w : array_like, shape (N,)
        Preference weight of the objective for each observation (``ω_i``).
    delta : array_like, shape (N,)
        Observed improvement of the objective (``F_i(π') − F_i(π)``), raw units.
    sample_weight : array_like, shape (N,), optional
        Non-negative weight of each observation (multiplies its squared residual).

    Returns
    -------
    HyperbolicFit
        Parameters in raw units, the final cost, the convergence flag and the kind of model
        (``"constant"`` for one distinct ``w``, ``"fixed_shape"`` for two or three).

    Raises
    ------
    ValueError
        If ``w`` and ``delta`` are not finite 1-D arrays of the same non-zero length, or the
        weights are not valid.

    Examples
    --------
    >>> import numpy as np
    >>> from pgmm.prediction import fit_hyperbolic, hyperbolic
    >>> w = np.linspace(0.0, 1.0, 21)
    >>> fit = fit_hyperbolic(w, hyperbolic(w, a=8.0, b=0.4, c=50.0, d=100.0))
    >>> fit.kind, round(fit.a, 3), round(fit.b, 3), round(fit.c, 2), round(fit.d, 2)
    ('hyperbolic', 8.0, 0.4, 50.0, 100.0)
    >>> fit_hyperbolic([0.5, 0.5, 0.5], [1.0, 2.0, 3.0]).kind  # one preference: constant
    'constant'
    """
    x = finite_vector(w, "w")
    y = finite_vector(delta, "delta")
    if x.shape != y.shape:
        raise ValueError(f"delta: expected shape {x.shape} like w, got {y.shape}")
    if x.size == 0:
        raise ValueError("w: expected at least one observation, got 0")
    if sample_weight is None:
        sqrt_weight = np.ones_like(x)
    else:
        weight = finite_vector(sample_weight, "sample_weight")
        if weight.shape != x.shape or (weight < 0).any() or not weight.any():
            raise ValueError(
                f"sample_weight: expected {x.size} non-negative weights, not all zero, "
                f"got shape {weight.shape}"
            )
        sqrt_weight = np.sqrt(weight)

    centre = float(np.median(y))
    spread = _spread(y)
    yn = (y - centre) / spread
    lower, upper = _normalised_bounds(x, yn)

    distinct = np.unique(np.round(x / _DISTINCT_TOL)).size
    if distinct >= 4:
        kind = "hyperbolic"
        free = (True, True, True, True)
        start = _initial_guess(x, yn)
    else:
        lo_x, hi_x = float(x.min()), float(x.max())
        b_fixed = 0.5 * (lo_x + hi_x)
        a_fixed = float(np.clip(2.0 / max(hi_x - lo_x, 1e-3), *_A_BOUNDS))
        if distinct > 1:
            kind, free = "fixed_shape", (False, False, True, True)
            d_start = 0.5 * (lower[3] + upper[3]) if lower[3] > 0 else 0.1 * upper[3]
        else:
            kind, free = "constant", (False, False, True, False)
            d_start = 0.0
        start = np.array([a_fixed, b_fixed, float(np.median(yn)), d_start])

    (a, b, cn, dn), cost, success = _least_squares(x, yn, sqrt_weight, start, free, lower, upper)
    return HyperbolicFit(
        a=float(a),
        b=float(b),
        c=float(cn * spread + centre),
        d=float(dn * spread),
        cost=float(cost * spread**2),
        success=bool(success),
        kind=kind,
        n_points=int(x.size),
    )


def _least_squares(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    sqrt_weight: NDArray[np.float64],
    start: NDArray[np.float64],
    free: tuple[bool, ...],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
) -> tuple[NDArray[np.float64], float, bool]:
    """Minimise the robust cost over the free parameters (normalised units)."""
    mask = np.array(free)
    fixed = start.copy()

    def full(p: NDArray[np.float64]) -> NDArray[np.float64]:
        params = fixed.copy()
        params[mask] = p
        return params

    def residuals(p: NDArray[np.float64]) -> NDArray[np.float64]:
        a, b, c, d = full(p)
        return sqrt_weight * (d * np.tanh(0.5 * a * (x - b)) + c - y)

    def jacobian(p: NDArray[np.float64]) -> NDArray[np.float64]:
        a, b, _, d = full(p)
        t = np.tanh(0.5 * a * (x - b))
        slope = 0.5 * d * (1.0 - t * t)
        columns = (slope * (x - b), -slope * a, np.ones_like(x), t)
        return sqrt_weight[:, None] * np.stack(columns, axis=1)[:, mask]

    p0 = np.clip(start[mask], lower[mask], upper[mask])
    result = least_squares(
        residuals,
        p0,
        jac=jacobian,
        bounds=(lower[mask], upper[mask]),
        loss="soft_l1",
        f_scale=_RELATIVE_F_SCALE,
        x_scale="jac",
    )
    return full(result.x), float(result.cost), bool(result.success)


def _spread(y: NDArray[np.float64]) -> float:
    for spread in (np.subtract(*np.percentile(y, [75, 25])), np.ptp(y)):
        if spread > 1e-12 * max(1.0, float(np.abs(y).max())):
            return float(spread)
    return 1.0


def _normalised_bounds(
    x: NDArray[np.float64], yn: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    d_max = max(float(np.ptp(yn)), 1.0)
    lower = np.array([_A_BOUNDS[0], x.min() - 1.0, yn.min() - d_max, 0.0])
    upper = np.array([_A_BOUNDS[1], x.max() + 1.0, yn.max() + d_max, d_max])
    return lower, upper


def _initial_guess(x: NDArray[np.float64], yn: NDArray[np.float64]) -> NDArray[np.float64]:
    slope, intercept = np.polyfit(x, yn, 1)
    half_range = 0.5 * float(np.ptp(yn))
    b0 = float(np.median(x))
    return np.array(
        [_A_START, b0, slope * b0 + intercept, half_range if slope > 0 else 0.1 * half_range]
    )


class TaskBuffer:
    """The RL data buffer R: one ``(ω, F(π_θ), F(π_θi), iteration)`` tuple per adapted policy.

    Parameters
    ----------
    reward_dim : int
        Number of objectives ``m`` (at least 2).

    Examples
    --------
    >>> from pgmm.prediction import TaskBuffer
    >>> buffer = TaskBuffer(2)
    >>> buffer.append([0.2, 0.8], [10.0, 20.0], [12.0, 29.0], iteration=0)
    >>> buffer.extend([[0.5, 0.5], [0.9, 0.1]], [10.0, 20.0], [[15, 25], [19, 21]], iteration=0)
    >>> len(buffer), buffer.improvements.tolist()
    (3, [[2.0, 9.0], [5.0, 5.0], [9.0, 1.0]])
    >>> TaskBuffer.from_json_dict(buffer.to_json_dict()).preferences.shape
    (3, 2)
    """

    def __init__(self, reward_dim: int) -> None:
        self._m = check_reward_dim(reward_dim)
        self._size = 0
        self._preferences = np.empty((0, self._m))
        self._base = np.empty((0, self._m))
        self._adapted = np.empty((0, self._m))
        self._iterations = np.empty(0, dtype=np.int64)

    @property
    def reward_dim(self) -> int:
        """Number of objectives ``m``."""
        return self._m

    def __len__(self) -> int:
        return self._size

    def __repr__(self) -> str:
        return f"TaskBuffer(reward_dim={self._m}, len={self._size})"

    def append(
        self,
        preference: ArrayLike,
        base_objectives: ArrayLike,
        adapted_objectives: ArrayLike,
        iteration: int,
    ) -> None:
        """Store one tuple ``(ω, F(π_θ), F(π_θi))`` found at training iteration ``iteration``."""
        self.extend([preference], base_objectives, [adapted_objectives], iteration=iteration)

    def extend(
        self,
        preferences: RowsLike,
        base_objectives: RowsLike,
        adapted_objectives: RowsLike,
        iteration: int | ArrayLike,
    ) -> None:
        """Store ``k`` tuples at once.

        Parameters
        ----------
        preferences : array_like, shape (k, m)
            Preferences ``ω`` on the simplex (non-negative, summing to 1).
        base_objectives : array_like, shape (m,) or (k, m)
            ``F(π_θ)`` of the policy the adaptations started from (broadcast if one vector).
        adapted_objectives : array_like, shape (k, m)
            ``F(π_θi)`` of the adapted policies.
        iteration : int or array_like of k ints
            Training iteration (non-negative) of these tuples, one for all or one each.
        """
        prefs = preference_matrix(preferences, "preferences", self._m)
        k = prefs.shape[0]
        adapted = finite_matrix(adapted_objectives, "adapted_objectives", self._m, rows=k)
        base = np.asarray(base_objectives, dtype=np.float64)
        if base.ndim == 1:
            base = np.broadcast_to(finite_vector(base, "base_objectives", self._m), (k, self._m))
        base = finite_matrix(base, "base_objectives", self._m, rows=k)
        iterations = _iterations(iteration, k)
        self._reserve(self._size + k)
        rows = slice(self._size, self._size + k)
        self._preferences[rows] = prefs
        self._base[rows] = base
        self._adapted[rows] = adapted
        self._iterations[rows] = iterations
        self._size += k

    def _reserve(self, size: int) -> None:
        capacity = self._iterations.shape[0]
        if size <= capacity:
            return
        capacity = max(size, 2 * capacity, 64)
        for name in ("_preferences", "_base", "_adapted", "_iterations"):
            old = getattr(self, name)
            new = np.empty((capacity, *old.shape[1:]), dtype=old.dtype)
            new[: self._size] = old[: self._size]
            setattr(self, name, new)

    def _view(self, array: NDArray[Any]) -> NDArray[Any]:
        view = array[: self._size]
        view.flags.writeable = False
        return view

    @property
    def preferences(self) -> NDArray[np.float64]:
        """Read-only ``[N, m]`` view of the preferences ``ω``."""
        return self._view(self._preferences)

    @property
    def base_objectives(self) -> NDArray[np.float64]:
        """Read-only ``[N, m]`` view of ``F(π_θ)``."""
        return self._view(self._base)

    @property
    def adapted_objectives(self) -> NDArray[np.float64]:
        """Read-only ``[N, m]`` view of ``F(π_θi)``."""
        return self._view(self._adapted)

    @property
    def iterations(self) -> NDArray[np.int64]:
        """Read-only ``[N]`` view of the iteration of each tuple."""
        return self._view(self._iterations)

    @property
    def improvements(self) -> NDArray[np.float64]:
        """``F(π_θi) − F(π_θ)``, shape ``[N, m]`` (a new array)."""
        return self._adapted[: self._size] - self._base[: self._size]

    def to_json_dict(self) -> dict[str, Any]:
        """A JSON-serialisable dict of the whole buffer (floats round-trip exactly)."""
        return {
            "format": "pgmm.TaskBuffer",
            "version": 1,
            "reward_dim": self._m,
            "preferences": self.preferences.tolist(),
            "base_objectives": self.base_objectives.tolist(),
            "adapted_objectives": self.adapted_objectives.tolist(),
            "iterations": self.iterations.tolist(),
        }

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> TaskBuffer:
        """Rebuild a buffer from :meth:`to_json_dict` output; ValueError if it is malformed."""
        if not isinstance(data, dict) or data.get("format") != "pgmm.TaskBuffer":
            raise ValueError("data: expected a dict written by TaskBuffer.to_json_dict")
        if data.get("version") != 1:
            raise ValueError(f"data: expected version 1, got {data.get('version')!r}")
        try:
            buffer = cls(data["reward_dim"])
            preferences, base, adapted = (
                data[key] for key in ("preferences", "base_objectives", "adapted_objectives")
            )
            iterations = data["iterations"]
        except KeyError as error:
            raise ValueError(f"data: missing key {error}") from None
        if len(iterations):
            buffer.extend(preferences, base, adapted, iteration=iterations)
        return buffer


class ImprovementModel:
    """Per-objective hyperbolic prediction model Δ fitted on a :class:`TaskBuffer`.

    Parameters
    ----------
    reward_dim : int, optional
        Number of objectives ``m``; by default taken from the first buffer fitted.
    window : int or None, default 3
        Fit only the tuples of the ``window`` most recent iterations present in the buffer
        (``None``: all tuples). The window reaches further back, one iteration at a time, while
        the selected tuples cover fewer than four distinct preferences (which identify the four
        parameters).

    Examples
    --------
    >>> import numpy as np
    >>> from pgmm.prediction import ImprovementModel, TaskBuffer, hyperbolic
    >>> buffer = TaskBuffer(2)
    >>> w0 = np.linspace(0.0, 1.0, 11)
    >>> prefs = np.stack([w0, 1.0 - w0], axis=1)
    >>> gains = np.stack([hyperbolic(w0, 6, 0.5, 40, 50), hyperbolic(1 - w0, 6, 0.5, 10, 20)], 1)
    >>> buffer.extend(prefs, [100.0, 100.0], 100.0 + gains, iteration=0)
    >>> model = ImprovementModel(2).fit(buffer)
    >>> model.predict([200.0, 100.0], [[1.0, 0.0], [0.5, 0.5]]).round(1)
    array([[285.3,  91.9],
           [240. , 110. ]])
    """

    def __init__(
        self,
        reward_dim: int | None = None,
        *,
        window: int | None = 3,
    ) -> None:
        self._m = None if reward_dim is None else check_reward_dim(reward_dim)
        if window is not None:
            window = check_non_negative_int(window, "window")
            if window == 0:
                raise ValueError("window: expected a positive number of iterations or None, got 0")
        self.window = window
        self._fits: tuple[HyperbolicFit, ...] | None = None

    @property
    def reward_dim(self) -> int | None:
        """Number of objectives ``m`` (None until given or learnt from the first fitted buffer)."""
        return self._m

    @property
    def fits(self) -> tuple[HyperbolicFit, ...]:
        """The fitted model of each objective (raises RuntimeError before :meth:`fit`)."""
        if self._fits is None:
            raise RuntimeError("ImprovementModel: call fit(buffer) before using the model")
        return self._fits

    def window_mask(self, buffer: TaskBuffer) -> NDArray[np.bool_]:
        """Which tuples of ``buffer`` the fit uses (see the ``window`` parameter)."""
        iterations = buffer.iterations
        if self.window is None:
            return np.ones(len(buffer), dtype=bool)
        recent = np.unique(iterations)[::-1]
        count = min(self.window, recent.size)
        while True:
            mask = iterations >= recent[count - 1]
            distinct = np.unique(np.round(buffer.preferences[mask] / _DISTINCT_TOL), axis=0)
            if count == recent.size or distinct.shape[0] >= _MIN_PREFERENCES:
                return mask
            count += 1

    def fit(self, buffer: TaskBuffer) -> ImprovementModel:
        """Fit one hyperbolic per objective on ``x = ω_i``, ``y = F_i(π_θi) − F_i(π_θ)``.

        Returns ``self``. Raises ValueError if the buffer is empty or of another ``reward_dim``.
        """
        if not isinstance(buffer, TaskBuffer):
            raise ValueError(f"buffer: expected a TaskBuffer, got {type(buffer).__name__}")
        m = buffer.reward_dim
        if self._m is not None and m != self._m:
            raise ValueError(f"buffer: expected reward_dim {self._m}, got a buffer with {m}")
        if len(buffer) == 0:
            raise ValueError("buffer: expected at least one tuple, got an empty buffer")
        mask = self.window_mask(buffer)
        prefs = buffer.preferences[mask]
        gains = buffer.improvements[mask]
        self._fits = tuple(fit_hyperbolic(prefs[:, i], gains[:, i]) for i in range(m))
        self._m = m
        return self

    def predict_improvement(self, preferences: ArrayLike) -> NDArray[np.float64]:
        """``Δ(ω)`` for each row of ``preferences`` ``[K, m]``, raw units, shape ``[K, m]``."""
        fits = self.fits
        prefs = preference_matrix(preferences, "preferences", len(fits))
        return np.stack([fit(prefs[:, i]) for i, fit in enumerate(fits)], axis=1)

    def predict(self, base_objectives: ArrayLike, preferences: ArrayLike) -> NDArray[np.float64]:
        """Predicted objective vectors ``F(π_θ) + Δ(ω)``, shape ``[K, m]``.

        Parameters
        ----------
        base_objectives : array_like, shape (m,)
            ``F(π_θ)`` of the current meta-policy.
        preferences : array_like, shape (K, m)
            Candidate preferences on the simplex.
        """
        base = finite_vector(base_objectives, "base_objectives", len(self.fits))
        return base + self.predict_improvement(preferences)


# --- validation helpers of this module --------------------------------------------------------


def _iterations(value: Any, rows: int) -> NDArray[np.int64]:
    if np.ndim(value) == 0:
        return np.full(rows, check_non_negative_int(value, "iteration"), dtype=np.int64)
    array = np.asarray(value)
    if array.shape != (rows,) or not np.issubdtype(array.dtype, np.integer) or (array < 0).any():
        raise ValueError(
            f"iteration: expected a non-negative integer or {rows} of them, got {value!r}"
        )
    return array.astype(np.int64)
