"""Meta-MORL (Chen et al., 2019), Algorithm 1 of the paper.

Meta RL phase: every iteration samples n preferences uniformly at random on the simplex, adapts
n copies of the meta-policy to them on the meta-policy's data D (line 6), samples D_i with each
copy (line 7) and updates the meta-policy from all D_i (line 8) — the same first-order pieces as
PG-Meta-MORL (:mod:`pgmm.algorithms.meta_rl`), without data augmentation or task selection.

Fine-tuning phase (line 11): the last ``finetune_fraction`` of the step budget trains
``finetune_tasks`` copies of the meta-policy, one per evenly spread preference, with plain PPO.
As the paper does for its comparison, the Pareto archive is maintained during the whole run: the
adapted policies of the meta phase and the fine-tuned ones are all offered to it.

Each phase has its own step-size schedule: the meta phase decays it over the meta budget, and
fine-tuning starts again from ``learning_rate`` and decays it over the rest. With one schedule
over the whole budget, fine-tuning would run at most at 0.2 × the initial step size (the share
of ``finetune_fraction``), handicapping this baseline against the others.
"""

from __future__ import annotations

from typing import Any

import torch

import mo_metrics
from pgmm.algorithms.common import (
    archive_entries,
    archive_state,
    train_and_archive,
)
from pgmm.algorithms.meta_rl import adapt_to_tasks, meta_update
from pgmm.archive import ParetoArchive
from pgmm.config import MetaMORLConfig
from pgmm.nets import StackedPolicy
from pgmm.ppo import make_optimizer
from pgmm.workbench import Workbench


class MetaMORL:
    """The Meta-MORL learner; drive it with :func:`pgmm.trainer.train`."""

    def __init__(self, bench: Workbench, config: MetaMORLConfig) -> None:
        self.bench = bench
        config = config.resolved(bench.reward_dim)
        # resolved() sets both
        assert config.num_tasks is not None
        assert config.finetune_tasks is not None
        self.config = config
        self.num_tasks, self.finetune_tasks = config.num_tasks, config.finetune_tasks
        self.meta = bench.new_policy(1)
        self.meta_optimizer = make_optimizer(self.meta, bench.ppo)
        self.archive = ParetoArchive(bench.reward_dim, ref_point=bench.run.ref_point)
        self.iteration = 0
        self.finetune_preferences = mo_metrics.uniform_weights(
            bench.reward_dim, self.finetune_tasks
        )
        self.finetune: StackedPolicy | None = None
        self.finetune_optimizer: torch.optim.Optimizer | None = None
        meta_budget = (1.0 - config.finetune_fraction) * bench.run.total_steps
        self.finetune_start: int | None = None  # learning steps when fine-tuning began
        bench.lr_schedule = (0, max(1, int(meta_budget)))
        if self._meta_cost() > meta_budget:
            raise ValueError(
                f"total_steps: the meta phase of meta-morl ({1 - config.finetune_fraction:.0%} "
                f"of {bench.run.total_steps} steps) cannot hold one meta iteration "
                f"({self._meta_cost()} steps); raise total_steps or lower finetune_fraction"
            )

    def _meta_cost(self) -> int:
        return (1 + self.num_tasks) * self.bench.ppo.steps_per_task

    def _in_meta_phase(self) -> bool:
        if self.finetune is not None:
            return False
        if self.config.finetune_fraction == 0.0:
            return True
        meta_budget = (1.0 - self.config.finetune_fraction) * self.bench.run.total_steps
        return self.bench.counters.learning_steps + self._meta_cost() <= meta_budget

    def iteration_cost(self) -> int:
        if self._in_meta_phase():
            return self._meta_cost()
        return self.finetune_tasks * self.bench.ppo.steps_per_task

    def iterate(self) -> None:
        bench = self.bench
        if self._in_meta_phase():
            weights = mo_metrics.random_weights(bench.reward_dim, self.num_tasks, rng=bench.rng)
            tasks = adapt_to_tasks(
                bench, self.meta, weights, adaptation_updates=self.config.adaptation_updates
            )
            objectives = bench.evaluate(tasks.policy)
            self.archive.add(
                archive_entries(
                    bench,
                    tasks.policy,
                    weights,
                    objectives,
                    iteration=self.iteration,
                    origin="adapted",
                )
            )
            meta_update(
                bench, self.meta, self.meta_optimizer, tasks, updates=self.config.meta_updates
            )
        else:
            if self.finetune is None:
                self.finetune = self.meta.replicate(self.finetune_tasks)
                self.finetune_optimizer = make_optimizer(self.finetune, bench.ppo)
                self.finetune_start = bench.counters.learning_steps
                bench.lr_schedule = (self.finetune_start, bench.run.total_steps)
            assert self.finetune_optimizer is not None
            train_and_archive(
                bench,
                self.finetune,
                self.finetune_optimizer,
                self.finetune_preferences,
                self.archive,
                iteration=self.iteration,
                origin="fine-tuned",
            )
        self.iteration += 1

    def meta_policy_state(self) -> dict[str, torch.Tensor]:
        return self.meta.policy_state(0)

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {
            "iteration": self.iteration,
            "meta": self.meta.state_dict(),
            "meta_optimizer": self.meta_optimizer.state_dict(),
            "archive": archive_state(self.archive),
            "finetune": None,
            "finetune_start": self.finetune_start,
        }
        if self.finetune is not None and self.finetune_optimizer is not None:
            state["finetune"] = {
                "policy": self.finetune.state_dict(),
                "optimizer": self.finetune_optimizer.state_dict(),
            }
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.iteration = int(state["iteration"])
        self.meta.load_state_dict(state["meta"])
        self.meta_optimizer.load_state_dict(state["meta_optimizer"])
        saved = state["archive"]
        self.archive = ParetoArchive.from_json_dict(
            saved["record"], policy_states=saved["policies"]
        )
        self.finetune_start = state.get("finetune_start")
        if self.finetune_start is not None:
            self.bench.lr_schedule = (self.finetune_start, self.bench.run.total_steps)
        if state["finetune"] is not None:
            self.finetune = self.meta.replicate(self.finetune_tasks)
            self.finetune.load_state_dict(state["finetune"]["policy"])
            self.finetune_optimizer = make_optimizer(self.finetune, self.bench.ppo)
            self.finetune_optimizer.load_state_dict(state["finetune"]["optimizer"])
