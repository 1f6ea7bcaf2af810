"""PG-Meta-MORL: prediction-guided meta-learning for multi-objective RL (Algorithms 2-4).

One call of :meth:`PGMetaMORL.iterate` is one pass of Algorithm 2's while loop::

    5:  D    <- rollout of the meta-policy π_θ
    6-8:     θ_i <- PPO adaptation of θ on D for preference ω_i, i = 1..n      (Eq. 1)
    9:  D_i  <- rollouts of the adapted policies π_θi
    10:      R <- R ∪ {(ω_i, F(π_θ), F(π_θi))}
    11:      Data Augment (Algorithm 3) on each (D_i, π_θi)
    13:      θ <- PPO update of θ on ∪ D_i, each sample scalarised by its own ω_i  (Eq. 2)
    14:      P <- P ∪ {(π_θi, F(π_θi))}
    15:      fit the hyperbolic improvement model Δ on R
    16:      {ω_i} <- Task Selection (Algorithm 4)

All n adapted policies (and all n·M augmented ones) live in one stacked network, so each of
these lines is one batched rollout or one batched update. The choices the paper leaves open
(how F is measured, Eq. 1 and 2 as PPO updates, Algorithm 3's estimate, what R holds), each a
config field: the package README, "PG-Meta-MORL".
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

import mo_metrics
from pgmm.algorithms.common import archive_entries, archive_state
from pgmm.algorithms.meta_rl import AdaptedTasks, adapt_to_tasks, meta_update
from pgmm.archive import ArchiveEntry, ParetoArchive
from pgmm.config import PGMetaMORLConfig
from pgmm.nets import StackedPolicy
from pgmm.ppo import PPOBatch, make_batch, make_optimizer
from pgmm.prediction import ImprovementModel, TaskBuffer
from pgmm.rollout import Rollout
from pgmm.selection import candidate_preferences, hybrid_metric, select_tasks
from pgmm.workbench import Workbench, check_finite


@dataclass
class _AugmentStep:
    """Algorithm 3's PPO step of one iteration: what does not depend on F(π_θi)."""

    policy: StackedPolicy
    weights: np.ndarray
    parents: np.ndarray
    surrogate: np.ndarray


@dataclass
class _Augmented:
    """Algorithm 3's policies of one iteration, before their evaluation."""

    policy: StackedPolicy
    weights: np.ndarray
    parents: np.ndarray
    adapted_objectives: np.ndarray
    estimates: np.ndarray
    to_measure: np.ndarray


class PGMetaMORL:
    """The PG-Meta-MORL learner; drive it with :func:`pgmm.trainer.train`."""

    def __init__(self, bench: Workbench, config: PGMetaMORLConfig) -> None:
        self.bench = bench
        config = config.resolved(bench.reward_dim)
        assert config.num_tasks is not None  # resolved() sets it
        self.config = config
        self.num_tasks = config.num_tasks
        m = bench.reward_dim
        self.meta = bench.new_policy(1)
        self.meta_optimizer = make_optimizer(self.meta, bench.ppo)
        self.preferences = mo_metrics.uniform_weights(m, self.num_tasks)
        self.buffer = TaskBuffer(m)
        self.archive = ParetoArchive(m, ref_point=bench.run.ref_point)
        self.iteration = 0
        self.meta_objectives: np.ndarray | None = None

    # --- Algorithm 2 ----------------------------------------------------------------------------
    def iteration_cost(self) -> int:
        """Learning steps of one iteration: D plus the n rollouts D_i."""
        return (1 + self.num_tasks) * self.bench.ppo.steps_per_task

    def iterate(self) -> None:
        bench, cfg = self.bench, self.config
        from_rollouts = bench.run.objective_estimate == "rollout"
        if self.meta_objectives is None and not from_rollouts:
            self.meta_objectives = bench.evaluate(self.meta)[0]

        # lines 5-9: sample D with θ, adapt n copies on D (Eq. 1), sample D_i with each copy
        tasks = adapt_to_tasks(
            bench, self.meta, self.preferences, adaptation_updates=cfg.adaptation_updates
        )
        adapted = tasks.policy
        if from_rollouts:  # θ has not changed since it sampled D
            self.meta_objectives = bench.measure(self.meta, tasks.meta_rollout)[0]
        base = self.meta_objectives
        assert base is not None

        # lines 10, 11 and 13 side by side: F(π_θi) is measured (evaluation episodes) in a second
        # thread while Algorithm 3's PPO step and the meta-update run in this one; neither reads
        # F(π_θi) and the evaluation reads neither's results, only Algorithm 3's screening does.
        # The evaluation uses `adapted` (and its forward buffers); this thread only its copies.
        def augment_and_meta_update() -> _AugmentStep | None:
            step = self._augment_step(tasks) if cfg.augment_preferences else None  # line 11
            # line 13: first-order meta-update on the adapted policies' data (Eq. 2)
            meta_update(bench, self.meta, self.meta_optimizer, tasks, updates=cfg.meta_updates)
            return step

        adapted_objectives, step = bench.overlap(
            lambda: bench.measure(adapted, tasks.rollout), augment_and_meta_update
        )

        # line 10: store (ω_i, F(π_θ), F(π_θi)) in R
        for w, f in zip(self.preferences, adapted_objectives, strict=True):
            self.buffer.append(w, base, f, self.iteration)
        new_entries = archive_entries(
            bench,
            adapted,
            self.preferences,
            adapted_objectives,
            iteration=self.iteration,
            origin="adapted",
        )
        augmented = None if step is None else self._screen(step, adapted_objectives)

        # F of the augmented policies worth measuring and of the updated θ, in one batched
        # evaluation (neither depends on the other, nor on the meta-update's RNG use)
        to_measure = [] if augmented is None or not len(augmented.to_measure) else [augmented]
        stacks = [a.policy.select(a.to_measure.tolist()) for a in to_measure]
        measured = bench.evaluate_many([*stacks, *([] if from_rollouts else [self.meta])])
        if augmented is not None:
            new_entries += self._augmented_entries(augmented, measured[0] if to_measure else None)

        # line 14: update the Pareto archive
        self.archive.add(new_entries)

        # lines 15-16: fit Δ on R and select the next n tasks (Algorithm 4), predicting from
        # the updated θ's measured F (with 'rollout', from θ before the update: no new samples)
        if not from_rollouts:
            base = self.meta_objectives = measured[-1][0]
        started = time.perf_counter()
        self.preferences = self._select_tasks(base)
        bench.counters.add_time("selection", started)
        self.iteration += 1

    # --- pieces ---------------------------------------------------------------------------------
    def _augment_step(self, tasks: AdaptedTasks) -> _AugmentStep:
        """Algorithm 3's policies for all n adapted policies at once: n·M one-pass PPO steps on
        D_i, each toward a random preference, and their surrogate improvement estimates."""
        bench, cfg = self.bench, self.config
        adapted, rollout = tasks.policy, tasks.rollout
        n, m, big_m = adapted.num_policies, bench.reward_dim, cfg.augment_preferences
        parents = np.repeat(np.arange(n), big_m)
        weights = mo_metrics.random_weights(m, n * big_m, rng=bench.rng)
        augmented = adapted.select(parents.tolist())
        batch = make_batch(rollout, adapted, weights, config=bench.ppo, copies=parents)
        optimizer = make_optimizer(augmented, bench.ppo)
        bench.update(
            augmented, optimizer, batch, where="data augment (Alg. 3)", epochs=cfg.augment_epochs
        )
        surrogate = self._surrogate_improvement(
            augmented,
            batch,
            bench.objective_advantages(rollout, adapted)[parents],
            rollout,
            parents,
        )
        return _AugmentStep(augmented, weights, parents, surrogate)

    def _screen(self, step: _AugmentStep, adapted_objectives: np.ndarray) -> _Augmented:
        """Algorithm 3's F estimates (the parent's measured F plus the surrogate) and which of
        the augmented policies to measure (all of them with 'evaluate')."""
        estimates = adapted_objectives[step.parents] + step.surrogate
        if self.config.augment_estimate == "evaluate":
            to_measure = np.arange(len(step.parents))
        else:
            to_measure = self._worth_measuring(estimates, adapted_objectives)
        return _Augmented(
            step.policy, step.weights, step.parents, adapted_objectives, estimates, to_measure
        )

    def _augmented_entries(
        self, aug: _Augmented, measured: np.ndarray | None
    ) -> list[ArchiveEntry]:
        """R gets Algorithm 3's tuples (measured F with 'evaluate', else the estimates); the
        measured augmented policies become archive candidates."""
        estimates = measured if self.config.augment_estimate == "evaluate" else aug.estimates
        assert estimates is not None
        if self.config.prediction_data == "all":
            for j in range(len(aug.parents)):
                self.buffer.append(
                    aug.weights[j],
                    aug.adapted_objectives[aug.parents[j]],
                    estimates[j],
                    self.iteration,
                )
        if measured is None:
            return []
        objectives = np.empty_like(aug.estimates)
        objectives[aug.to_measure] = measured
        return archive_entries(
            self.bench,
            aug.policy,
            aug.weights,
            objectives,
            iteration=self.iteration,
            origin="augmented",
            indices=aug.to_measure.tolist(),
        )

    def _surrogate_improvement(
        self,
        augmented: StackedPolicy,
        batch: PPOBatch,
        objective_advantages: torch.Tensor,
        rollout: Rollout,
        parents: np.ndarray,
    ) -> np.ndarray:
        """ΔF ≈ T·E_π[(ρ − 1)·A]: the first-order policy-improvement estimate, [n·M, m].

        ρ is the likelihood ratio of the augmented policy to its parent on the parent's samples
        and A the parent's per-objective advantage in raw reward units; T is the mean length of
        the parent's completed episodes (the rollout length per env if none completed).
        """
        with torch.no_grad():
            log_prob, _, _ = augmented.evaluate_actions(batch.obs, batch.actions)
        ratio = torch.exp(log_prob - batch.log_prob).to(torch.float64)  # [n·M, S]
        per_step = ((ratio - 1.0)[:, None, :] * objective_advantages.to(torch.float64)).mean(-1)
        horizon = np.array(
            [
                float(np.mean(lengths)) if len(lengths) else float(rollout.rollout_length)
                for lengths in rollout.episode_lengths
            ]
        )[parents]
        delta = per_step.numpy() * horizon[:, None]
        check_finite("data augment (Alg. 3) surrogate estimate", estimate=delta)
        return delta

    def _worth_measuring(self, estimates: np.ndarray, adapted_objectives: np.ndarray) -> np.ndarray:
        """Indices of augmented policies whose estimate would be on the front of P ∪ new."""
        existing = self.archive.objectives
        pool = np.concatenate([existing, adapted_objectives, estimates])
        keep = mo_metrics.is_nondominated(pool)
        return np.flatnonzero(keep[len(existing) + len(adapted_objectives) :])

    def _select_tasks(self, base: np.ndarray) -> np.ndarray:
        bench, cfg = self.bench, self.config
        if cfg.task_selection == "random":
            return mo_metrics.random_weights(bench.reward_dim, self.num_tasks, rng=bench.rng)
        model = ImprovementModel(window=cfg.prediction_window).fit(self.buffer)
        candidates = candidate_preferences(bench.reward_dim, cfg.candidates, rng=bench.rng)
        result = select_tasks(
            self.archive.objectives,
            candidates,
            model.predict(base, candidates),
            self.num_tasks,
            ref_point=self.archive.ref_point,
            eta=cfg.eta,
        )
        current = hybrid_metric(
            self.archive.objectives,
            ref_point=self.archive.ref_point,
            eta=cfg.eta,
            scale=result.scale,
        )
        if len(self.archive) and np.max(result.scores) <= current:
            # No candidate is predicted to improve the archive, so all tie and the greedy picks
            # would pile up on the first candidates (one corner of the simplex): spread the
            # tasks evenly instead, as at the start.
            return mo_metrics.uniform_weights(bench.reward_dim, self.num_tasks)
        return np.asarray(result.preferences, dtype=np.float64)

    # --- results and state ----------------------------------------------------------------------
    def meta_policy_state(self) -> dict[str, torch.Tensor]:
        return self.meta.policy_state(0)

    def state_dict(self) -> dict[str, Any]:
        return {
            "iteration": self.iteration,
            "meta": self.meta.state_dict(),
            "meta_optimizer": self.meta_optimizer.state_dict(),
            "preferences": torch.as_tensor(self.preferences),
            "meta_objectives": None
            if self.meta_objectives is None
            else torch.as_tensor(self.meta_objectives),
            "buffer": self.buffer.to_json_dict(),
            "archive": archive_state(self.archive),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.iteration = int(state["iteration"])
        self.meta.load_state_dict(state["meta"])
        self.meta_optimizer.load_state_dict(state["meta_optimizer"])
        self.preferences = state["preferences"].numpy().astype(np.float64)
        mo = state["meta_objectives"]
        self.meta_objectives = None if mo is None else mo.numpy().astype(np.float64)
        self.buffer = TaskBuffer.from_json_dict(state["buffer"])
        saved = state["archive"]
        self.archive = ParetoArchive.from_json_dict(
            saved["record"], policy_states=saved["policies"]
        )
