"""PGMORL (Xu et al., 2020): prediction-guided evolutionary MORL over a population of PPO policies.

"Prediction-Guided Multi-Objective Reinforcement Learning for Continuous Robot Control" (ICML
2020), the algorithm PG-Meta-MORL builds on, as its reference implementation (mit-gfx/PGMORL,
``morl/``) runs it: a warm-up of n policies on evenly spread preferences, then generations of
performance buffers (:func:`performance_buffers`), candidate preferences
(:func:`candidate_weights`), hyperbolic prediction on each policy's neighbourhood
(:class:`OptimizationGraph`), greedy ``H − η·S`` selection and n PPO trainings in one stacked
network. The scheme step by step, PGMORL's defaults and where this differs: the package README,
"PGMORL".
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

import mo_metrics
from pgmm._validation import finite_matrix, finite_vector, preference_matrix
from pgmm.algorithms.common import archive_state, train_and_archive
from pgmm.archive import ParetoArchive
from pgmm.config import PGMORLConfig
from pgmm.ppo import load_optimizer_policy_state, make_optimizer, optimizer_policy_state
from pgmm.prediction import fit_hyperbolic
from pgmm.selection import select_tasks
from pgmm.workbench import Workbench

__all__ = [
    "PGMORL",
    "OptimizationGraph",
    "PGMORLConfig",
    "buffer_directions",
    "candidate_weights",
    "neighbourhood_weights",
    "performance_buffer_ids",
    "performance_buffers",
]

_POSITIVE_EPS = 1e-7  # PGMORL: a point enters a bucket only if every F_i − r_i is above this
_SCALE_FLOOR = 1e-8  # floor of |F_c| in the neighbourhood test (a zero objective would empty it)
_DUPLICATE_TOL = 1e-3  # PGMORL: a candidate this close to a tried preference is a repeat
_DISTINCT_TOL = 1e-5  # PGMORL: preferences this close count as one when fitting
_MIN_DISTINCT = 4  # PGMORL: the neighbourhood grows until it holds more than 3 preferences
_CANDIDATE_ANGLE = math.pi / 4.0  # PGMORL: candidates lie within 45° of the last preference


# --- performance buffers ----------------------------------------------------------------------


def buffer_directions(m: int, num_buffers: int) -> NDArray[np.float64]:
    """Unit directions of the buffers for ``m >= 3`` objectives: the simplex lattice of step
    ``1 / (num_buffers − 1)``, normalised, in ``mo_metrics.uniform_weights`` order.

    Examples
    --------
    >>> buffer_directions(3, 2).round(3)
    array([[0., 0., 1.],
           [0., 1., 0.],
           [1., 0., 0.]])
    >>> buffer_directions(3, 20).shape
    (210, 3)
    """
    if m < 3:
        raise ValueError(f"m: expected 3 or more objectives (two use angles), got {m}")
    if num_buffers < 2:
        raise ValueError(f"num_buffers: expected at least 2, got {num_buffers}")
    divisions = num_buffers - 1
    lattice = mo_metrics.uniform_weights(m, math.comb(divisions + m - 1, m - 1))
    return lattice / np.linalg.norm(lattice, axis=1, keepdims=True)


def performance_buffer_ids(
    objectives: ArrayLike, /, *, num_buffers: int, ref_point: ArrayLike | None = None
) -> NDArray[np.int64]:
    """The performance buffer of each objective vector, ``-1`` where it enters none.

    Parameters
    ----------
    objectives : array_like, shape (n, m)
        Objective vectors (maximised).
    num_buffers : int
        For ``m = 2``, the number of equal angular sectors of the quadrant above ``ref_point``,
        numbered by the angle of ``F − r`` from the second objective's axis; for ``m >= 3``,
        the lattice parameter of :func:`buffer_directions` (the buffer is the direction with
        the largest dot product, the first on ties).
    ref_point : array_like, shape (m,), optional
        Reference point ``r``; default the origin. Points with some ``F_i − r_i <= 1e-7`` enter
        no buffer.

    Returns
    -------
    numpy.ndarray of int, shape (n,)

    Examples
    --------
    >>> performance_buffer_ids([[1.0, 3.0], [3.0, 1.0], [1.0, 0.0]], num_buffers=4)
    array([ 0,  3, -1])
    """
    points = finite_matrix(objectives, "objectives")
    n, m = points.shape
    ref = np.zeros(m) if ref_point is None else finite_vector(ref_point, "ref_point", m)
    if not isinstance(num_buffers, int | np.integer) or num_buffers < (1 if m == 2 else 2):
        raise ValueError(f"num_buffers: expected a positive integer, got {num_buffers!r}")
    f = points - ref
    ids = np.full(n, -1, dtype=np.int64)
    inside = (f >= _POSITIVE_EPS).all(axis=1) if n else np.zeros(0, dtype=bool)
    if not inside.any():
        return ids
    g = f[inside]
    if m == 2:
        theta = np.arccos(np.clip(g[:, 1] / np.linalg.norm(g, axis=1), -1.0, 1.0))
        sector = np.floor(theta / (0.5 * math.pi / num_buffers)).astype(np.int64)
        ids[inside] = np.where(sector < num_buffers, sector, -1)
    else:
        ids[inside] = np.argmax(g @ buffer_directions(m, int(num_buffers)).T, axis=1)
    return ids


def performance_buffers(
    objectives: ArrayLike,
    /,
    *,
    num_buffers: int,
    buffer_size: int,
    ref_point: ArrayLike | None = None,
) -> NDArray[np.int64]:
    """Rows kept by the performance buffers: in each buffer the ``buffer_size`` farthest from
    ``ref_point`` (earlier rows win ties), listed buffer by buffer, farthest first.

    See :func:`performance_buffer_ids` for the buckets.

    Examples
    --------
    >>> F = [[1.0, 3.0], [3.0, 1.0], [2.0, 6.0], [-1.0, 5.0]]
    >>> performance_buffers(F, num_buffers=4, buffer_size=1)  # [2, 6] beats [1, 3] in sector 0
    array([2, 1])
    >>> performance_buffers(F, num_buffers=4, buffer_size=2)
    array([2, 0, 1])
    """
    points = finite_matrix(objectives, "objectives")
    if not isinstance(buffer_size, int | np.integer) or buffer_size <= 0:
        raise ValueError(f"buffer_size: expected a positive integer, got {buffer_size!r}")
    ids = performance_buffer_ids(points, num_buffers=num_buffers, ref_point=ref_point)
    ref = np.zeros(points.shape[1]) if ref_point is None else np.asarray(ref_point, float)
    distance = np.linalg.norm(points - ref, axis=1)
    rows = np.flatnonzero(ids >= 0)
    # by buffer, then farthest first, then oldest first
    order = rows[np.lexsort((rows, -distance[rows], ids[rows]))]
    rank_in_buffer = np.zeros(len(order), dtype=np.int64)
    for i in range(1, len(order)):
        same = ids[order[i]] == ids[order[i - 1]]
        rank_in_buffer[i] = rank_in_buffer[i - 1] + 1 if same else 0
    return order[rank_in_buffer < buffer_size]


# --- candidates and neighbourhoods ------------------------------------------------------------


def candidate_weights(
    centre: ArrayLike,
    /,
    *,
    num: int,
    tried: ArrayLike | None = None,
    divisions: int = 8,
    rng: np.random.Generator | None = None,
) -> NDArray[np.float64]:
    """PGMORL's candidate preferences around the preference ``centre`` a policy came from.

    Parameters
    ----------
    centre : array_like, shape (m,)
        Preference on the simplex.
    num : int
        For ``m = 2``: ``num`` angles evenly spaced over ``[α − π/4, α + π/4]`` (``α`` the angle
        of ``centre``), of which those inside the quadrant are kept. For ``m >= 3``: at most
        ``num`` preferences, ``centre`` first, then lattice points in random order whose angle to
        ``centre`` is below π/4.
    tried : array_like, shape (k, m), optional
        Preferences already trained from this policy; candidates in the same direction (within
        1e-3) are left out.
    divisions : int, default 8
        ``m >= 3``: the lattice of step ``1 / divisions``.
    rng : numpy.random.Generator, optional
        ``m >= 3``: the order in which lattice points are tried (required there).

    Returns
    -------
    numpy.ndarray, shape (c, m)
        Candidate preferences (rows sum to 1), ``c <= num``.

    Examples
    --------
    >>> candidate_weights([1.0, 0.0], num=7).round(4)  # 0°, 15°, 30°, 45° from the first axis
    array([[1.    , 0.    ],
           [0.7887, 0.2113],
           [0.634 , 0.366 ],
           [0.5   , 0.5   ]])
    >>> candidate_weights([0.5, 0.5], num=3, tried=[[0.5, 0.5]])
    array([[1., 0.],
           [0., 1.]])
    """
    m = finite_vector(centre, "centre").shape[0]
    w = preference_matrix([centre], "centre", m)[0]
    if not isinstance(num, int | np.integer) or num < 2:
        raise ValueError(f"num: expected an integer >= 2, got {num!r}")
    done = (
        np.empty((0, m))
        if tried is None
        else finite_matrix(tried, "tried", m, empty_any_width=True)
    )
    if m == 2:
        return _candidates_2d(w, int(num), done)
    if rng is None:
        raise ValueError("rng: expected a numpy Generator for three or more objectives")
    return _candidates_nd(w, int(num), done, divisions, rng)


def _unit(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _is_tried(weights: NDArray[np.float64], tried: NDArray[np.float64]) -> NDArray[np.bool_]:
    if tried.shape[0] == 0:
        return np.zeros(weights.shape[0], dtype=bool)
    gaps = np.linalg.norm(_unit(weights)[:, None, :] - _unit(tried)[None, :, :], axis=-1)
    return (gaps < _DUPLICATE_TOL).any(axis=1)


def _candidates_2d(
    centre: NDArray[np.float64], num: int, tried: NDArray[np.float64]
) -> NDArray[np.float64]:
    alpha = math.atan2(centre[1], centre[0])
    angles = np.linspace(alpha - _CANDIDATE_ANGLE, alpha + _CANDIDATE_ANGLE, num)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    directions = directions[(directions >= -1e-7).all(axis=1)]
    directions = directions[~_is_tried(directions, tried)]
    directions = np.where(directions > 1e-12, directions, 0.0)  # cos(π/2) is 6e-17, not 0
    return directions / directions.sum(axis=1, keepdims=True)


def _candidates_nd(
    centre: NDArray[np.float64],
    num: int,
    tried: NDArray[np.float64],
    divisions: int,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    m = centre.shape[0]
    lattice = mo_metrics.uniform_weights(m, math.comb(divisions + m - 1, m - 1))
    lattice = lattice[rng.permutation(lattice.shape[0])]
    chosen = [] if _is_tried(centre[None], tried)[0] else [centre]
    cosine = np.clip(_unit(lattice) @ _unit(centre), -1.0, 1.0)
    keep = (
        (np.linalg.norm(lattice - centre, axis=1) >= _DUPLICATE_TOL)
        & (np.arccos(cosine) < _CANDIDATE_ANGLE)
        & ~_is_tried(lattice, tried)
    )
    chosen += list(lattice[keep][: num - len(chosen)])
    return np.array(chosen, dtype=np.float64).reshape(-1, m)


def neighbourhood_weights(
    objectives: ArrayLike, centre: ArrayLike, /, *, threshold: float, sigma: float
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """PGMORL's neighbourhood of ``centre`` in objective space and the weight of each point.

    A point ``F_i`` is a neighbour when ``|F_i − F_c| < threshold · |F_c|`` in every objective;
    its weight is ``exp(−½ (‖(F_i − F_c) / |F_c|‖ / σ)²)`` (``|F_c|`` floored at 1e-8).

    Returns
    -------
    mask : numpy.ndarray of bool, shape (n,)
    weights : numpy.ndarray, shape (n,)
        The Gaussian weights of all points (also of non-neighbours).

    Examples
    --------
    >>> mask, w = neighbourhood_weights(
    ...     [[10.0, 20.0], [10.5, 21.0], [12.0, 20.0]], [10.0, 20.0], threshold=0.1, sigma=0.03
    ... )
    >>> mask, w.round(4)
    (array([ True,  True, False]), array([1.    , 0.0622, 0.    ]))
    """
    points = finite_matrix(objectives, "objectives")
    c = finite_vector(centre, "centre", points.shape[1])
    scale = np.maximum(np.abs(c), _SCALE_FLOOR)
    relative = (points - c) / scale
    mask = np.all(np.abs(relative) < threshold, axis=1)
    weights = np.exp(-0.5 * np.square(np.linalg.norm(relative, axis=1) / sigma))
    return mask, weights


class OptimizationGraph:
    """PGMORL's training history: one node per policy state, edges for training steps.

    A root is an untrained policy; every other node records the preference it was trained with,
    the objective vector it reached and its parent, so an edge gives one sample
    ``(ω, F_after − F_before)`` of the improvement model.

    Examples
    --------
    >>> graph = OptimizationGraph(2)
    >>> graph.add([[0.5, 0.5]], [[10.0, 10.0]], [-1]).tolist()
    [0]
    >>> graph.add([[0.8, 0.2], [0.2, 0.8]], [[14.0, 10.5], [10.25, 13.0]], [0, 0]).tolist()
    [1, 2]
    >>> graph.improvements[1:].tolist(), graph.tried(0).tolist()
    ([[4.0, 0.5], [0.25, 3.0]], [[0.8, 0.2], [0.2, 0.8]])
    """

    def __init__(self, reward_dim: int) -> None:
        self._m = int(reward_dim)
        self.preferences = np.empty((0, self._m))
        self.objectives = np.empty((0, self._m))
        self.parents = np.empty(0, dtype=np.int64)

    def __len__(self) -> int:
        return int(self.parents.shape[0])

    def add(
        self, preferences: ArrayLike, objectives: ArrayLike, parents: ArrayLike
    ) -> NDArray[np.int64]:
        """Add nodes (``parents`` -1 for roots); returns their ids."""
        prefs = finite_matrix(preferences, "preferences", self._m, empty_any_width=True)
        objs = finite_matrix(objectives, "objectives", self._m, empty_any_width=True)
        prev = np.asarray(parents, dtype=np.int64).reshape(-1)
        if not prefs.shape[0] == objs.shape[0] == prev.shape[0]:
            raise ValueError(
                f"parents: expected {prefs.shape[0]} entries like preferences and objectives, "
                f"got {prev.shape[0]} and {objs.shape[0]} objective vectors"
            )
        bad = np.flatnonzero((prev < -1) | (prev >= len(self)))
        if bad.size:
            raise ValueError(
                f"parents: expected -1 or existing node ids (below {len(self)}), "
                f"got {int(prev[bad[0]])} at position {int(bad[0])}"
            )
        first = len(self)
        self.preferences = np.concatenate([self.preferences, prefs])
        self.objectives = np.concatenate([self.objectives, objs])
        self.parents = np.concatenate([self.parents, prev])
        return np.arange(first, len(self), dtype=np.int64)

    @property
    def improvements(self) -> NDArray[np.float64]:
        """``F(node) − F(parent)`` per node (zeros for roots)."""
        base = np.where(self.parents[:, None] >= 0, self.objectives[self.parents], self.objectives)
        return self.objectives - base

    def tried(self, node: int) -> NDArray[np.float64]:
        """Preferences already trained from ``node`` (those of its children)."""
        return self.preferences[self.parents == node]

    def samples_around(
        self, node: int, *, threshold: float, sigma: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Training steps from the neighbourhood of ``node``: preferences, improvements, weights.

        The steps whose starting node is a :func:`neighbourhood_weights` neighbour of ``node``;
        threshold and σ are doubled together until these hold at least four distinct
        preferences or every step of the graph.
        """
        children = np.flatnonzero(self.parents >= 0)
        if children.size == 0:
            raise ValueError("graph: expected at least one training step to learn from, got none")
        sources = self.parents[children]
        centre = self.objectives[node]
        while True:
            near, weights = neighbourhood_weights(
                self.objectives, centre, threshold=threshold, sigma=sigma
            )
            use = near[sources]
            prefs = self.preferences[children[use]]
            distinct = np.unique(np.round(prefs / _DISTINCT_TOL), axis=0).shape[0]
            if distinct >= _MIN_DISTINCT or use.all():
                break
            threshold, sigma = 2.0 * threshold, 2.0 * sigma
        gains = self.objectives[children[use]] - self.objectives[sources[use]]
        return prefs, gains, weights[sources[use]]

    def predict(
        self, node: int, candidates: ArrayLike, *, threshold: float, sigma: float
    ) -> NDArray[np.float64]:
        """Predicted ``F(node) + Δ(ω)`` for each candidate preference, shape ``(c, m)``."""
        prefs, gains, weights = self.samples_around(node, threshold=threshold, sigma=sigma)
        omega = finite_matrix(candidates, "candidates", self._m, empty_any_width=True)
        # PGMORL multiplies each residual by its weight: squared residuals by weight².
        delta = [
            fit_hyperbolic(prefs[:, i], gains[:, i], sample_weight=np.square(weights))(omega[:, i])
            for i in range(self._m)
        ]
        return self.objectives[node] + np.stack(delta, axis=1)

    def state_dict(self) -> dict[str, Any]:
        return {
            "preferences": torch.as_tensor(self.preferences),
            "objectives": torch.as_tensor(self.objectives),
            "parents": torch.as_tensor(self.parents),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.preferences = state["preferences"].numpy().astype(np.float64)
        self.objectives = state["objectives"].numpy().astype(np.float64)
        self.parents = state["parents"].numpy().astype(np.int64)


# --- the algorithm ------------------------------------------------------------------------------


@dataclass
class Member:
    """A policy of the population (or an offspring waiting to enter it)."""

    policy: dict[str, torch.Tensor]
    adam: dict[str, torch.Tensor]
    objectives: NDArray[np.float64]
    node: int

    def state_dict(self) -> dict[str, Any]:
        return {
            "policy": self.policy,
            "adam": self.adam,
            "objectives": torch.as_tensor(self.objectives),
            "node": self.node,
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Member:
        return cls(
            policy=dict(state["policy"]),
            adam=dict(state["adam"]),
            objectives=state["objectives"].numpy().astype(np.float64),
            node=int(state["node"]),
        )


class PGMORL:
    """The PGMORL learner; drive it with :func:`pgmm.trainer.train`."""

    def __init__(self, bench: Workbench, config: PGMORLConfig) -> None:
        m = bench.reward_dim
        self.bench = bench
        self.config = config.resolved(m)
        n = self.num_tasks
        steps = bench.ppo.steps_per_task
        self.warmup_iterations = max(1, round(self.config.warmup_steps / steps))
        self.update_iterations = max(1, round(self.config.update_steps / steps))
        self.policy = bench.new_policy(n)
        self.optimizer = make_optimizer(self.policy, bench.ppo)
        self.preferences = mo_metrics.uniform_weights(m, n)
        self.archive = ParetoArchive(m, ref_point=bench.run.ref_point)
        self.graph = OptimizationGraph(m)
        self.population: list[Member] = []
        self.offspring: list[Member] = []
        self.row_nodes: list[int] | None = None  # graph node each row started its stage from
        self.iteration = 0
        self.generation = 0  # 0 is the warm-up stage
        self.stage_iteration = 0

    @property
    def num_tasks(self) -> int:
        assert self.config.num_tasks is not None
        return self.config.num_tasks

    def iteration_cost(self) -> int:
        return self.num_tasks * self.bench.ppo.steps_per_task

    def iterate(self) -> None:
        bench = self.bench
        if self.row_nodes is None:
            # the random initial policies are the roots of the optimisation graph
            roots = self.graph.add(
                self.preferences, bench.evaluate(self.policy), [-1] * self.num_tasks
            )
            self.row_nodes = roots.tolist()
        objectives = train_and_archive(
            bench,
            self.policy,
            self.optimizer,
            self.preferences,
            self.archive,
            iteration=self.iteration,
            origin="warm-up" if self.generation == 0 else "evolution",
        )
        self.iteration += 1
        self.stage_iteration += 1
        length = self.warmup_iterations if self.generation == 0 else self.update_iterations
        if self.stage_iteration % self.update_iterations == 0 or self.stage_iteration == length:
            self._record_offspring(objectives)
        if self.stage_iteration == length:
            started = time.perf_counter()
            self._update_population()
            self._select_tasks()
            bench.counters.add_time("selection", started)
            self.generation += 1
            self.stage_iteration = 0

    # --- pieces ---------------------------------------------------------------------------------
    def _record_offspring(self, objectives: np.ndarray) -> None:
        assert self.row_nodes is not None
        nodes = self.graph.add(self.preferences, objectives, self.row_nodes)
        self.row_nodes = nodes.tolist()
        for k, node in enumerate(self.row_nodes):
            self.offspring.append(
                Member(
                    policy=self.policy.policy_state(k),
                    adam=optimizer_policy_state(self.optimizer, k),
                    objectives=np.array(objectives[k], dtype=np.float64),
                    node=node,
                )
            )

    def _update_population(self) -> None:
        pool = self.population + self.offspring
        kept = performance_buffers(
            np.stack([member.objectives for member in pool]),
            num_buffers=int(self.config.num_buffers or 0),
            buffer_size=self.config.buffer_size,
            ref_point=self.archive.ref_point,
        )
        # no point above the reference point yet: go on from the latest policies
        self.population = [pool[i] for i in kept] or self.offspring[-self.num_tasks :]
        self.offspring = []

    def _select_tasks(self) -> None:
        cfg, n = self.config, self.num_tasks
        owners, prefs, predicted = [], [], []
        for i, member in enumerate(self.population):
            node = member.node
            weights = candidate_weights(
                self.graph.preferences[node],
                num=cfg.weight_candidates,
                tried=self.graph.tried(node),
                divisions=cfg.candidate_divisions,
                rng=self.bench.rng,
            )
            if len(weights) == 0:
                continue
            owners += [i] * len(weights)
            prefs.append(weights)
            predicted.append(
                self.graph.predict(
                    node,
                    weights,
                    threshold=cfg.neighbourhood_threshold,
                    sigma=cfg.neighbourhood_sigma,
                )
            )
        if not owners:
            return  # every direction was tried from every member: continue as we are
        candidates = np.concatenate(prefs)
        result = select_tasks(
            self.archive.objectives,
            candidates,
            np.concatenate(predicted),
            min(n, len(owners)),
            ref_point=self.archive.ref_point,
            eta=float(cfg.eta or 0.0),
            scale=None if cfg.metric_units == "raw" else "auto",
        )
        picks = [int(result.indices[k % len(result.indices)]) for k in range(n)]
        assert self.row_nodes is not None
        for k, pick in enumerate(picks):
            member = self.population[owners[pick]]
            self.policy.load_policy_state(k, member.policy)
            load_optimizer_policy_state(self.optimizer, k, member.adam)
            self.preferences[k] = candidates[pick]
            self.row_nodes[k] = member.node

    # --- results and state ----------------------------------------------------------------------
    def meta_policy_state(self) -> None:
        return None

    def state_dict(self) -> dict[str, Any]:
        return {
            "iteration": self.iteration,
            "generation": self.generation,
            "stage_iteration": self.stage_iteration,
            "row_nodes": None if self.row_nodes is None else list(self.row_nodes),
            "preferences": torch.as_tensor(self.preferences),
            "policy": self.policy.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "graph": self.graph.state_dict(),
            "population": [member.state_dict() for member in self.population],
            "offspring": [member.state_dict() for member in self.offspring],
            "archive": archive_state(self.archive),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.iteration = int(state["iteration"])
        self.generation = int(state["generation"])
        self.stage_iteration = int(state["stage_iteration"])
        nodes = state["row_nodes"]
        self.row_nodes = None if nodes is None else [int(v) for v in nodes]
        self.preferences = state["preferences"].numpy().astype(np.float64)
        self.policy.load_state_dict(state["policy"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.graph.load_state_dict(state["graph"])
        self.population = [Member.from_state_dict(s) for s in state["population"]]
        self.offspring = [Member.from_state_dict(s) for s in state["offspring"]]
        saved = state["archive"]
        self.archive = ParetoArchive.from_json_dict(
            saved["record"], policy_states=saved["policies"]
        )
