"""RA, the Radial Algorithm (Parisi et al., 2014), as the paper runs it.

n preferences evenly spread on the simplex are fixed at the start; each gets its own PPO policy,
trained independently for the whole budget (all n in one stacked network). After every iteration
each policy is evaluated and offered to the Pareto archive, as for every algorithm here.
"""

from __future__ import annotations

from typing import Any

import mo_metrics
from pgmm.algorithms.common import archive_state, train_and_archive
from pgmm.archive import ParetoArchive
from pgmm.config import RAConfig
from pgmm.ppo import make_optimizer
from pgmm.workbench import Workbench


class RadialAlgorithm:
    """The Radial Algorithm learner; drive it with :func:`pgmm.trainer.train`."""

    def __init__(self, bench: Workbench, config: RAConfig) -> None:
        self.bench = bench
        config = config.resolved(bench.reward_dim)
        assert config.num_tasks is not None  # resolved() sets it
        self.config = config
        self.num_tasks = config.num_tasks
        self.preferences = mo_metrics.uniform_weights(bench.reward_dim, self.num_tasks)
        self.policy = bench.new_policy(self.num_tasks)
        self.optimizer = make_optimizer(self.policy, bench.ppo)
        self.archive = ParetoArchive(bench.reward_dim, ref_point=bench.run.ref_point)
        self.iteration = 0

    def iteration_cost(self) -> int:
        return self.num_tasks * self.bench.ppo.steps_per_task

    def iterate(self) -> None:
        train_and_archive(
            self.bench,
            self.policy,
            self.optimizer,
            self.preferences,
            self.archive,
            iteration=self.iteration,
            origin="ra",
        )
        self.iteration += 1

    def meta_policy_state(self) -> None:
        return None

    def state_dict(self) -> dict[str, Any]:
        return {
            "iteration": self.iteration,
            "policy": self.policy.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "archive": archive_state(self.archive),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.iteration = int(state["iteration"])
        self.policy.load_state_dict(state["policy"])
        self.optimizer.load_state_dict(state["optimizer"])
        saved = state["archive"]
        self.archive = ParetoArchive.from_json_dict(
            saved["record"], policy_states=saved["policies"]
        )
