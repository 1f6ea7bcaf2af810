"""Small pieces several algorithm modules share."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from pgmm.archive import ArchiveEntry, ParetoArchive
from pgmm.nets import StackedPolicy
from pgmm.workbench import Workbench


def archive_entries(
    bench: Workbench,
    policy: StackedPolicy,
    preferences: np.ndarray,
    objectives: np.ndarray,
    *,
    iteration: int,
    origin: str,
    indices: Sequence[int] | None = None,
) -> list[ArchiveEntry]:
    """Archive candidates for policies of a stack, stamped with the learning steps used so far."""
    chosen = range(policy.num_policies) if indices is None else indices
    return [
        ArchiveEntry(
            objectives=np.asarray(objectives[k], dtype=np.float64),
            preference=np.asarray(preferences[k], dtype=np.float64),
            step=bench.counters.learning_steps,
            iteration=iteration,
            policy_state=policy.policy_state(int(k)),
            origin=origin,
        )
        for k in chosen
    ]


def archive_state(archive: ParetoArchive) -> dict[str, Any]:
    """The archive as checkpoint data: its JSON record plus the policy states, in entry order
    (``ParetoArchive.from_json_dict(state["record"], policy_states=state["policies"])`` is the
    inverse)."""
    return {
        "record": archive.to_json_dict(),
        "policies": [entry.policy_state for entry in archive.entries],
    }


def train_and_archive(
    bench: Workbench,
    policy: StackedPolicy,
    optimizer: torch.optim.Optimizer,
    preferences: np.ndarray,
    archive: ParetoArchive,
    *,
    iteration: int,
    origin: str,
) -> np.ndarray:
    """One PPO iteration of each stacked policy on its own preference, then evaluate each and
    offer it to the archive. Returns the objective vectors [K, m]."""
    bench.ppo_iteration(policy, optimizer, preferences, where=origin)
    objectives = bench.evaluate(policy)
    archive.add(
        archive_entries(bench, policy, preferences, objectives, iteration=iteration, origin=origin)
    )
    return objectives
