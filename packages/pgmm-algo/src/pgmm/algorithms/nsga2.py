"""NSGA-II (Deb et al., 2002) over a population of PPO policies, each with its own preference.

The paper's future work ("It would be interesting to examine the performance of more MOEAs,
e.g., NSGA-II"), on the same PPO core, evaluation and step accounting as the other algorithms:
an individual is a policy with the preference ω it is refined on; every parent makes one
offspring by PPO on a mutated ω (:func:`mutate_preferences`), and the next parents are the
2N's best by non-dominated sorting and crowding distance (:func:`nsga2_survivors`). The scheme
step by step and its defaults: the package README, "NSGA-II".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

import mo_metrics
from pgmm._validation import finite_matrix
from pgmm.algorithms.common import archive_state, train_and_archive
from pgmm.archive import ParetoArchive
from pgmm.config import NSGA2Config
from pgmm.ppo import load_optimizer_policy_state, make_optimizer, optimizer_policy_state
from pgmm.workbench import Workbench

__all__ = [
    "NSGA2",
    "NSGA2Config",
    "crowding_distance",
    "mutate_preferences",
    "nondominated_ranks",
    "nsga2_survivors",
    "project_to_simplex",
]


# --- pure pieces ------------------------------------------------------------------------------


def nondominated_ranks(objectives: ArrayLike, /) -> NDArray[np.int64]:
    """Non-dominated sorting: the front index of every point (0 for the Pareto front).

    Objectives are maximised. Front k is the set of points non-dominated once fronts
    0..k-1 are removed; identical points share a front. This is ``mo_metrics.pareto_rank``
    behind pgmm's input check.

    Examples
    --------
    >>> nondominated_ranks([[1, 5], [2, 2], [3, 3], [1, 1], [0, 6], [2, 2]])
    array([0, 1, 0, 2, 0, 1])
    """
    points = finite_matrix(objectives, "objectives")
    return mo_metrics.pareto_rank(points, maximise=True).astype(np.int64, copy=False)


def crowding_distance(objectives: ArrayLike, /) -> NDArray[np.float64]:
    """NSGA-II crowding distance of each point of one front.

    For every objective the points are sorted (stably, ties by index); the two extreme points
    get infinity, every other point adds the gap between its two neighbours divided by the
    objective's range (nothing if the range is zero). Fronts of one or two points are all
    infinite.

    Examples
    --------
    >>> crowding_distance([[0, 10], [1, 6], [4, 5], [10, 0]])
    array([inf, 0.9, 1.5, inf])
    """
    points = finite_matrix(objectives, "objectives")
    n, m = points.shape
    distance = np.zeros(n)
    if n <= 2:
        return np.full(n, np.inf)
    for j in range(m):
        order = np.argsort(points[:, j], kind="stable")
        values = points[order, j]
        span = values[-1] - values[0]
        distance[order[[0, -1]]] = np.inf
        if span > 0:
            distance[order[1:-1]] += (values[2:] - values[:-2]) / span
    return distance


def nsga2_survivors(objectives: ArrayLike, n: int, /) -> NDArray[np.int64]:
    """Indices of the ``n`` points NSGA-II keeps: by front, then by descending crowding distance
    (computed within each front), then by index; in that order.

    Examples
    --------
    >>> F = [[0, 10], [1, 6], [4, 5], [10, 0], [3, 3], [1, 1]]
    >>> nsga2_survivors(F, 3)  # the front's extremes, then its least crowded interior point
    array([0, 3, 2])
    >>> nsga2_survivors(F, 5)
    array([0, 3, 2, 1, 4])
    """
    points = finite_matrix(objectives, "objectives")
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 0 <= n <= len(points):
        raise ValueError(f"n: expected an integer in [0, {len(points)}], got {n!r}")
    ranks = nondominated_ranks(points)
    crowding = np.empty(len(points))
    for front in np.unique(ranks):
        members = np.flatnonzero(ranks == front)
        crowding[members] = crowding_distance(points[members])
    order = np.lexsort((np.arange(len(points)), -crowding, ranks))
    return order[:n].astype(np.int64)


def project_to_simplex(points: ArrayLike, /) -> NDArray[np.float64]:
    """Euclidean projection of each row onto the probability simplex {w >= 0, Σw = 1}.

    The sort-based algorithm (Held et al., 1974; Duchi et al., 2008): ``w = max(v − τ, 0)`` with
    the threshold ``τ`` that makes the row sum to 1.

    Examples
    --------
    >>> project_to_simplex([[0.3, 0.7], [1.2, 0.0], [0.6, 0.6], [0.5, 0.2]])
    array([[0.3 , 0.7 ],
           [1.  , 0.  ],
           [0.5 , 0.5 ],
           [0.65, 0.35]])
    """
    v = finite_matrix(points, "points")
    n, m = v.shape
    u = -np.sort(-v, axis=1)
    cumulative = np.cumsum(u, axis=1) - 1.0
    k = np.arange(1, m + 1)
    support = u - cumulative / k > 0
    last = m - 1 - np.argmax(support[:, ::-1], axis=1)  # largest k with a positive gap
    tau = cumulative[np.arange(n), last] / (last + 1)
    return np.maximum(v - tau[:, None], 0.0)


def mutate_preferences(
    preferences: ArrayLike, /, *, scale: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """NSGA-II's mutation of preferences: a Gaussian step within the simplex's plane, projected.

    ``ω' = project_to_simplex(ω + σ·(ε − mean(ε)))`` with ``ε ~ N(0, I_m)`` per row.

    Examples
    --------
    >>> w = mutate_preferences([[0.5, 0.5], [1.0, 0.0]], scale=0.1, rng=np.random.default_rng(0))
    >>> w.shape, bool(np.allclose(w.sum(axis=1), 1.0)), bool((w >= 0).all())
    ((2, 2), True, True)
    """
    w = finite_matrix(preferences, "preferences")
    if not (math.isfinite(scale) and scale >= 0):
        raise ValueError(f"scale: expected a finite value >= 0, got {scale!r}")
    noise = rng.standard_normal(w.shape)
    noise -= noise.mean(axis=1, keepdims=True)
    return project_to_simplex(w + scale * noise)


# --- the algorithm ------------------------------------------------------------------------------


@dataclass
class Individual:
    """A parent: its policy, Adam moments, preference and measured objective vector."""

    policy: dict[str, torch.Tensor]
    adam: dict[str, torch.Tensor]
    preference: NDArray[np.float64]
    objectives: NDArray[np.float64]

    def state_dict(self) -> dict[str, Any]:
        return {
            "policy": self.policy,
            "adam": self.adam,
            "preference": torch.as_tensor(self.preference),
            "objectives": torch.as_tensor(self.objectives),
        }

    @classmethod
    def from_state_dict(cls, state: dict[str, Any]) -> Individual:
        return cls(
            policy=dict(state["policy"]),
            adam=dict(state["adam"]),
            preference=state["preference"].numpy().astype(np.float64),
            objectives=state["objectives"].numpy().astype(np.float64),
        )


class NSGA2:
    """NSGA-II over PPO policies; drive it with :func:`pgmm.trainer.train`."""

    def __init__(self, bench: Workbench, config: NSGA2Config) -> None:
        self.bench = bench
        config = config.resolved(bench.reward_dim)
        assert config.population_size is not None  # resolved() sets it
        self.config = config
        self.population_size = n = config.population_size
        self.generation_iterations = max(1, round(config.refine_steps / bench.ppo.steps_per_task))
        self.policy = bench.new_policy(n)  # the offspring of the current generation
        self.optimizer = make_optimizer(self.policy, bench.ppo)
        self.preferences = mo_metrics.uniform_weights(bench.reward_dim, n)
        self.archive = ParetoArchive(bench.reward_dim, ref_point=bench.run.ref_point)
        self.parents: list[Individual] = []
        self.iteration = 0
        self.generation = 0
        self.stage_iteration = 0

    def iteration_cost(self) -> int:
        return self.population_size * self.bench.ppo.steps_per_task

    def iterate(self) -> None:
        bench = self.bench
        if not self.parents:
            self.parents = self._individuals(bench.evaluate(self.policy))
            self._breed()
        objectives = train_and_archive(
            bench,
            self.policy,
            self.optimizer,
            self.preferences,
            self.archive,
            iteration=self.iteration,
            origin="nsga2",
        )
        self.iteration += 1
        self.stage_iteration += 1
        if self.stage_iteration == self.generation_iterations:
            pool = self.parents + self._individuals(objectives)
            keep = nsga2_survivors(np.stack([ind.objectives for ind in pool]), self.population_size)
            self.parents = [pool[i] for i in keep]
            self.generation += 1
            self.stage_iteration = 0
            self._breed()

    def _individuals(self, objectives: np.ndarray) -> list[Individual]:
        """The rows of the offspring stack as individuals."""
        return [
            Individual(
                policy=self.policy.policy_state(k),
                adam=optimizer_policy_state(self.optimizer, k),
                preference=np.array(self.preferences[k], dtype=np.float64),
                objectives=np.array(objectives[k], dtype=np.float64),
            )
            for k in range(self.population_size)
        ]

    def _breed(self) -> None:
        """Copy every parent into its offspring row, with a mutated preference."""
        for k, parent in enumerate(self.parents):
            self.policy.load_policy_state(k, parent.policy)
            load_optimizer_policy_state(self.optimizer, k, parent.adam)
        self.preferences = mutate_preferences(
            np.stack([p.preference for p in self.parents]),
            scale=self.config.mutation_scale,
            rng=self.bench.rng,
        )

    # --- results and state ----------------------------------------------------------------------
    def meta_policy_state(self) -> None:
        return None

    def state_dict(self) -> dict[str, Any]:
        return {
            "iteration": self.iteration,
            "generation": self.generation,
            "stage_iteration": self.stage_iteration,
            "preferences": torch.as_tensor(self.preferences),
            "policy": self.policy.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "parents": [ind.state_dict() for ind in self.parents],
            "archive": archive_state(self.archive),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.iteration = int(state["iteration"])
        self.generation = int(state["generation"])
        self.stage_iteration = int(state["stage_iteration"])
        self.preferences = state["preferences"].numpy().astype(np.float64)
        self.policy.load_state_dict(state["policy"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.parents = [Individual.from_state_dict(s) for s in state["parents"]]
        saved = state["archive"]
        self.archive = ParetoArchive.from_json_dict(
            saved["record"], policy_states=saved["policies"]
        )
