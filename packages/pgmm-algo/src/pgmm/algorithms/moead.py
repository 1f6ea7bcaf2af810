"""MOEA/D (Zhang & Li, 2007) over a population of PPO policies.

The multi-objective problem is decomposed into n sub-problems, one per evenly spread weight
vector ω_i; sub-problem i is solved by its own PPO policy trained on the ω_i-scalarised advantage
(all n in one stacked network). Each sub-problem's neighbourhood B(i) is the ``neighbourhood``
weight vectors closest to ω_i (Euclidean, itself included).

Solution sharing, the cooperative step the paper credits MOEA/D's strength to: every
``share_interval`` iterations, after evaluation, each sub-problem i looks at the policies of its
neighbourhood and adopts the one that scores best on *its own* scalarisation g_i (weighted sum
ω_i·F, or Tchebycheff −max_j ω_ij·(z*_j − F_j) with z* the best value of each objective seen so
far), if that one is strictly better than its own. Adoption copies the neighbour's weights,
normalisers and Adam moments; all adoptions of one round are decided from the same snapshot, so
they do not chain within a round. Every evaluated policy is offered to the Pareto archive.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

import mo_metrics
from pgmm.algorithms.common import archive_state, train_and_archive
from pgmm.archive import ParetoArchive
from pgmm.config import MOEADConfig
from pgmm.ppo import load_optimizer_policy_state, make_optimizer, optimizer_policy_state
from pgmm.workbench import Workbench


def neighbourhoods(weights: np.ndarray, size: int) -> np.ndarray:
    """[n, size] indices of the ``size`` weight vectors nearest to each (itself first)."""
    distances = np.linalg.norm(weights[:, None, :] - weights[None, :, :], axis=-1)
    return np.argsort(distances, axis=1, kind="stable")[:, :size]


def scalarise_objectives(
    objectives: np.ndarray, weights: np.ndarray, *, kind: str, ideal: np.ndarray
) -> np.ndarray:
    """g_i(F_j) for every weight i and point j, [n_weights, n_points]; larger is better."""
    if kind == "weighted-sum":
        return weights @ objectives.T
    gaps = ideal[None, None, :] - objectives[None, :, :]
    return -np.max(weights[:, None, :] * gaps, axis=-1)


def adoptions(
    objectives: np.ndarray,
    weights: np.ndarray,
    neighbours: np.ndarray,
    *,
    kind: str,
    ideal: np.ndarray,
) -> np.ndarray:
    """For each sub-problem, the index of the policy it should hold after one sharing round."""
    scores = scalarise_objectives(objectives, weights, kind=kind, ideal=ideal)
    chosen = np.arange(len(weights))
    for i, hood in enumerate(neighbours):
        best = hood[np.argmax(scores[i, hood])]
        if scores[i, best] > scores[i, i]:
            chosen[i] = best
    return chosen


class MOEAD:
    """The MOEA/D learner; drive it with :func:`pgmm.trainer.train`."""

    def __init__(self, bench: Workbench, config: MOEADConfig) -> None:
        self.bench = bench
        config = config.resolved(bench.reward_dim)
        assert config.num_tasks is not None  # resolved() sets it
        self.config = config
        self.num_tasks = config.num_tasks
        self.preferences = mo_metrics.uniform_weights(bench.reward_dim, self.num_tasks)
        self.neighbours = neighbourhoods(self.preferences, config.neighbourhood)
        self.policy = bench.new_policy(self.num_tasks)
        self.optimizer = make_optimizer(self.policy, bench.ppo)
        self.archive = ParetoArchive(bench.reward_dim, ref_point=bench.run.ref_point)
        self.ideal = np.full(bench.reward_dim, -np.inf)
        self.iteration = 0
        self.adopted = 0

    def iteration_cost(self) -> int:
        return self.num_tasks * self.bench.ppo.steps_per_task

    def iterate(self) -> None:
        objectives = train_and_archive(
            self.bench,
            self.policy,
            self.optimizer,
            self.preferences,
            self.archive,
            iteration=self.iteration,
            origin="moead",
        )
        self.ideal = np.maximum(self.ideal, objectives.max(axis=0))
        self.iteration += 1
        if self.iteration % self.config.share_interval == 0:
            chosen = adoptions(
                objectives,
                self.preferences,
                self.neighbours,
                kind=self.config.scalarisation,
                ideal=self.ideal,
            )
            self._adopt(chosen)

    def _adopt(self, chosen: np.ndarray) -> None:
        """Sub-problem i takes over policy chosen[i]: weights, normalisers and Adam state."""
        moved = np.flatnonzero(chosen != np.arange(len(chosen)))
        # snapshot first, so that adoptions of one round do not chain
        policies = [self.policy.policy_state(int(j)) for j in chosen[moved]]
        adam = [optimizer_policy_state(self.optimizer, int(j)) for j in chosen[moved]]
        for i, policy_state, adam_state in zip(moved, policies, adam, strict=True):
            self.policy.load_policy_state(int(i), policy_state)
            load_optimizer_policy_state(self.optimizer, int(i), adam_state)
        self.adopted += len(moved)

    def meta_policy_state(self) -> None:
        return None

    def state_dict(self) -> dict[str, Any]:
        return {
            "iteration": self.iteration,
            "policy": self.policy.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "ideal": torch.as_tensor(self.ideal),
            "adopted": self.adopted,
            "archive": archive_state(self.archive),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.iteration = int(state["iteration"])
        self.policy.load_state_dict(state["policy"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.ideal = state["ideal"].numpy().astype(np.float64)
        self.adopted = int(state["adopted"])
        saved = state["archive"]
        self.archive = ParetoArchive.from_json_dict(
            saved["record"], policy_states=saved["policies"]
        )
