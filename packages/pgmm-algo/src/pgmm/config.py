"""Typed configuration: the single source of defaults, their documentation and the CLI options.

Every field carries its one-line doc in ``field(metadata={"doc": ...})``; the ``pgmm`` command line
and the TOML loader are generated from these dataclasses, so a default changed here changes
everywhere. Defaults follow the PGMORL reference setup (Xu et al., 2020, Appendix), which the
PG-Meta-MORL paper adopts for all its algorithms ("we set all the shared hyperparameters to be the
same").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


def _doc(text: str) -> dict[str, str]:
    return {"doc": text}


@dataclass(frozen=True)
class PPOConfig:
    """Hyperparameters of the multi-objective PPO core shared by every algorithm."""

    hidden_sizes: tuple[int, ...] = field(
        default=(64, 64), metadata=_doc("hidden layer widths of the separate actor and critic MLPs")
    )
    init_log_std: float = field(
        default=0.0, metadata=_doc("initial value of the state-independent log-std")
    )
    learning_rate: float = field(default=3e-4, metadata=_doc("Adam step size at the start"))
    lr_decay: bool = field(
        default=True, metadata=_doc("decay the step size linearly to 0 over the step budget")
    )
    adam_eps: float = field(default=1e-5, metadata=_doc("Adam epsilon"))
    num_envs: int = field(
        default=4, metadata=_doc("parallel environment copies per policy during rollouts")
    )
    steps_per_task: int = field(
        default=2048, metadata=_doc("env steps per policy per rollout (all of its env copies)")
    )
    update_epochs: int = field(default=10, metadata=_doc("passes over a rollout per PPO update"))
    num_minibatches: int = field(default=32, metadata=_doc("minibatches per epoch"))
    gamma: float = field(default=0.995, metadata=_doc("discount factor of every objective"))
    gae_lambda: float = field(default=0.95, metadata=_doc("GAE lambda"))
    clip_coef: float = field(default=0.2, metadata=_doc("PPO ratio clipping epsilon"))
    value_coef: float = field(default=0.5, metadata=_doc("weight of the critic's MSE loss"))
    entropy_coef: float = field(default=0.0, metadata=_doc("weight of the entropy bonus"))
    max_grad_norm: float = field(
        default=0.5, metadata=_doc("per-policy gradient norm clipping threshold")
    )
    normalize_obs: bool = field(
        default=True, metadata=_doc("running observation normalisation (mean/std per policy)")
    )
    obs_clip: float = field(default=10.0, metadata=_doc("clip normalised observations to ±this"))
    scale_rewards: bool = field(
        default=True,
        metadata=_doc("scale each objective by the running std of its discounted return"),
    )
    reward_clip: float = field(default=10.0, metadata=_doc("clip scaled rewards to ±this"))
    normalize_advantages: bool = field(
        default=True, metadata=_doc("normalise scalarised advantages per minibatch")
    )
    torch_threads: int = field(
        default=1,
        metadata=_doc("torch intra-op threads (1 is as fast for these small nets; physics gets the rest)"),
    )

    def __post_init__(self) -> None:
        _check_positive(self, "num_envs", "steps_per_task", "update_epochs", "num_minibatches")
        _check_positive(self, "learning_rate", "clip_coef", "max_grad_norm", "torch_threads")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma: expected a value in (0, 1], got {self.gamma}")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(f"gae_lambda: expected a value in [0, 1], got {self.gae_lambda}")
        if self.steps_per_task % self.num_envs:
            raise ValueError(
                f"steps_per_task: expected a multiple of num_envs={self.num_envs}, "
                f"got {self.steps_per_task}"
            )
        if not self.hidden_sizes or any(h <= 0 for h in self.hidden_sizes):
            raise ValueError(
                f"hidden_sizes: expected one or more positive widths, got {self.hidden_sizes}"
            )

    @property
    def rollout_length(self) -> int:
        """Time steps per env copy in one rollout."""
        return self.steps_per_task // self.num_envs


def _check_positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not value > 0:
            raise ValueError(f"{name}: expected a positive value, got {value!r}")


def field_docs(cls: type) -> dict[str, str]:
    """Map each field of a config dataclass to its one-line doc."""
    return {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}
