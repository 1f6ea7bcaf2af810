"""Typed configuration: the single source of defaults, their documentation and the CLI options.

Every field carries its one-line doc in ``field(metadata={"doc": ...})`` and a type that says
which values it takes (``Literal[...]`` for a choice); the ``pgmm`` command line and the TOML
loader are generated from these dataclasses (:mod:`pgmm._options`), so a default changed here
changes everywhere. Defaults follow the PGMORL reference setup (Xu et al., 2020, Appendix),
which the PG-Meta-MORL paper adopts for all its algorithms ("we set all the shared
hyperparameters to be the same").
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import typing
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, TypeVar

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")  # a config dataclass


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
    num_envs: int | None = field(
        default=None,
        metadata=_doc(
            "env copies per policy in a rollout (None: the most, up to 4, whose share of "
            "steps_per_task still covers a whole episode)"
        ),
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
        metadata=_doc(
            "torch intra-op threads (1 is as fast for these small nets; physics gets the rest)"
        ),
    )

    def __post_init__(self) -> None:
        _check_ints(self, "steps_per_task", "update_epochs", "num_minibatches", "torch_threads")
        _check_ints(self, "num_envs")
        _check_positive(self, "learning_rate", "clip_coef", "max_grad_norm")
        _check_positive(self, "adam_eps", "obs_clip", "reward_clip")
        for name in ("value_coef", "entropy_coef"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: expected a value >= 0, got {getattr(self, name)!r}")
        if self.num_envs is not None and self.steps_per_task % self.num_envs:
            raise ValueError(
                f"steps_per_task: expected a multiple of num_envs={self.num_envs}, "
                f"got {self.steps_per_task}"
            )
        if self.steps_per_task // self.num_minibatches < 2:
            raise ValueError(
                f"num_minibatches: expected at most steps_per_task / 2 = "
                f"{self.steps_per_task // 2} (minibatches of 2 or more samples), "
                f"got {self.num_minibatches}"
            )
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma: expected a value in (0, 1], got {self.gamma}")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(f"gae_lambda: expected a value in [0, 1], got {self.gae_lambda}")
        if not self.hidden_sizes or any(h <= 0 for h in self.hidden_sizes):
            raise ValueError(
                f"hidden_sizes: expected one or more positive widths, got {self.hidden_sizes}"
            )

    @property
    def rollout_length(self) -> int:
        """Time steps per env copy in one rollout (``num_envs`` must be resolved)."""
        assert self.num_envs is not None, "resolve num_envs with with_env_copies_for first"
        return self.steps_per_task // self.num_envs

    def with_env_copies_for(self, max_episode_steps: int | None) -> PPOConfig:
        """This config with ``num_envs`` resolved for episodes of ``max_episode_steps``.

        Every rollout starts from freshly reset environments (see :mod:`pgmm.workbench`), so a
        copy only ever trains on the first ``steps_per_task / num_envs`` steps of an episode.
        The automatic choice is the largest number of copies, up to 4 (PGMORL's processes),
        that divides ``steps_per_task`` and still leaves each copy a whole episode; 1 if even
        one copy cannot hold a whole episode.
        """
        if self.num_envs is not None:
            return self
        horizon = max_episode_steps or 0
        for copies in (4, 3, 2):
            if self.steps_per_task % copies == 0 and self.steps_per_task // copies >= horizon:
                return dataclasses.replace(self, num_envs=copies)
        return dataclasses.replace(self, num_envs=1)


_type_hints = functools.cache(typing.get_type_hints)


def field_types(cls: type) -> dict[str, Any]:
    """Map each field of a config dataclass to its type (``int``, ``int | None``, ...)."""
    return dict(_type_hints(cls))


def field_choices(cls: type) -> dict[str, tuple[str, ...]]:
    """Map each choice field (typed ``Literal[...]``) of a config dataclass to its choices."""
    return {
        name: typing.get_args(kind)
        for name, kind in _type_hints(cls).items()
        if typing.get_origin(kind) is Literal
    }


def _is_optional(cls: type, name: str) -> bool:
    return type(None) in typing.get_args(_type_hints(cls)[name])


def _check_ints(config: object, *names: str, minimum: int = 1) -> None:
    """Each field of ``names`` holds a whole number >= ``minimum``, or None if its type allows."""
    for name in names:
        value = getattr(config, name)
        optional = _is_optional(type(config), name)
        if value is None and optional:
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
            wanted = {0: "a non-negative integer", 1: "a positive integer"}.get(
                minimum, f"an integer >= {minimum}"
            )
            raise ValueError(
                f"{name}: expected {wanted}{' or None' if optional else ''}, got {value!r}"
            )


def _check_positive(config: object, *names: str, finite: bool = False) -> None:
    """Each field of ``names`` holds a number > 0 (and finite with ``finite``)."""
    for name in names:
        value = getattr(config, name)
        # `not value > 0` also rejects NaN; typeshed's numbers.Real declares no __gt__.
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value > 0:  # type: ignore[operator]
            raise ValueError(f"{name}: expected a positive number, got {value!r}")
        if finite and not math.isfinite(value):
            raise ValueError(f"{name}: expected a finite positive number, got {value!r}")


def _check_choices(config: object) -> None:
    """Each choice field holds one of the values its ``Literal`` type lists."""
    for name, choices in field_choices(type(config)).items():
        value = getattr(config, name)
        if value not in choices:
            quoted = [repr(c) for c in choices]
            wanted = " or ".join(quoted) if len(quoted) <= 2 else "one of " + ", ".join(quoted)
            raise ValueError(f"{name}: expected {wanted}, got {value!r}")


def default_num_tasks(reward_dim: int) -> int:
    """PGMORL's n: the preferences of the lattice of step 1/d on the simplex.

    PGMORL runs 6 tasks for two objectives (``--delta-weight 0.2``) and 15 for three (0.25,
    ``scripts/hopper-v3.py``): the smallest lattice on which three objectives get interior
    preferences (with 6, every preference of three objectives lies on an edge). For m >= 4,
    the lattice of step 1/m, the coarsest with an interior point.
    """
    if reward_dim <= 0:
        raise ValueError(f"reward_dim: expected a positive integer, got {reward_dim}")
    divisions = {1: 0, 2: 5, 3: 4}.get(reward_dim, reward_dim)
    return math.comb(divisions + reward_dim - 1, reward_dim - 1)


_TASKS_DOC = "(None: PGMORL's 6 for two objectives, 15 for three)"


def _resolve_tasks(config: T, reward_dim: int, *names: str) -> T:
    """``config`` with each ``None`` field of ``names`` set to :func:`default_num_tasks`."""
    n = default_num_tasks(reward_dim)
    values = {name: n for name in names if getattr(config, name) is None}
    return dataclasses.replace(config, **values) if values else config


def field_docs(cls: type) -> dict[str, str]:
    """Map each field of a config dataclass to its one-line doc."""
    return {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}


def config_to_dict(config: RunConfig | PPOConfig | AlgorithmConfig) -> dict[str, Any]:
    """A JSON-ready dict of a config dataclass (tuples become lists)."""
    return {
        f.name: list(v) if isinstance(v := getattr(config, f.name), tuple) else v
        for f in dataclasses.fields(config)
    }


@dataclass(frozen=True)
class RunConfig:
    """What to train on, for how long, and how objective vectors are measured."""

    env_id: str = field(
        default="mo-HalfCheetah-v2", metadata=_doc("environment id (see `pgmm envs`)")
    )
    total_steps: int = field(
        default=800_000,
        metadata=_doc(
            "env-step budget: learning steps, plus evaluation steps with "
            "budget_includes_evaluation (both are always counted and reported)"
        ),
    )
    budget_includes_evaluation: bool = field(
        default=False,
        metadata=_doc(
            "stop when learning plus evaluation steps would pass total_steps (the same total "
            "interaction for every algorithm, whatever its evaluation needs)"
        ),
    )
    seed: int = field(default=0, metadata=_doc("seed of every random stream (same seed, same run)"))
    eval_episodes: int = field(
        default=1,
        metadata=_doc("deterministic evaluation episodes per policy when measuring F(π)"),
    )
    objective_estimate: Literal["evaluate", "rollout"] = field(
        default="evaluate",
        metadata=_doc(
            "how F(π) is measured: 'evaluate' (deterministic episodes, raw undiscounted returns, "
            "as PGMORL) or 'rollout' (pg-meta-morl only: the first episode of each env copy "
            "of the policy's own rollout, stochastic actions, no extra steps)"
        ),
    )
    ref_point: tuple[float, ...] | None = field(
        default=None, metadata=_doc("hypervolume reference point (default: the origin)")
    )
    contact_forces: bool = field(
        default=True,
        metadata=_doc(
            "mo-Humanoid-v2: observe the real cfrc_ext contact forces (false: zeros, as under "
            "PGMORL's MuJoCo 2.0; --preset paper)"
        ),
    )
    positive_front_only: bool = field(
        default=True,
        metadata=_doc("as PGMORL, leave objective vectors with a negative entry out of HV/S"),
    )
    threads: int | None = field(
        default=None,
        metadata=_doc(
            "physics threads of each vector env (None: the CPUs this process may use, up to "
            "the env copies; 2 or more also let evaluation run beside PPO updates and half of "
            "a stack update in a worker process); results do not depend on it, so a resumed "
            "run may change it"
        ),
    )

    def __post_init__(self) -> None:
        _check_ints(self, "total_steps", "eval_episodes", "threads")
        _check_ints(self, "seed", minimum=0)
        _check_choices(self)


@dataclass(frozen=True)
class PGMetaMORLConfig:
    """PG-Meta-MORL (Algorithms 2-4 of the paper) on top of the PPO core."""

    num_tasks: int | None = field(
        default=None, metadata=_doc(f"n: preferences (tasks) adapted to per iteration {_TASKS_DOC}")
    )
    adaptation_updates: int = field(
        default=1,
        metadata=_doc("PPO updates on D from θ per task (Eq. 1, Alg. 2 lines 7-8)"),
    )
    augment_preferences: int = field(
        default=4,
        metadata=_doc("M of Algorithm 3: random preferences per adapted policy (0 disables it)"),
    )
    augment_epochs: int = field(
        default=1,
        metadata=_doc(
            "passes over D_i for each Algorithm 3 step (one gradient 'step' of the paper)"
        ),
    )
    augment_estimate: Literal["surrogate", "evaluate"] = field(
        default="surrogate",
        metadata=_doc(
            "F of Algorithm 3's policies: 'surrogate' (importance-weighted advantages on D_i, "
            "no interaction) or 'evaluate' (evaluation episodes, counted as evaluation steps)"
        ),
    )
    meta_updates: int = field(
        default=1, metadata=_doc("first-order PPO updates of θ on the adapted data (Eq. 2)")
    )
    candidates: int = field(
        default=50,
        metadata=_doc("M of Algorithm 4: evenly spaced candidates (plus as many random ones)"),
    )
    eta: float = field(
        default=0.5, metadata=_doc("η: weight of sparsity in the hybrid metric H − η·S")
    )
    prediction_window: int = field(
        default=3,
        metadata=_doc("iterations of R the improvement model is fitted on (recent ones)"),
    )
    prediction_data: Literal["all", "adaptation"] = field(
        default="all",
        metadata=_doc(
            "tuples of R the model Δ is fitted on: 'all' (adaptations from θ and Algorithm 3's "
            "steps from θ_i, as Algorithms 2-3 store them) or 'adaptation' (only (ω_i, F(π_θ), "
            "F(π_θi)), the improvement task selection predicts)"
        ),
    )
    task_selection: Literal["prediction", "random"] = field(
        default="prediction",
        metadata=_doc(
            "how the next n tasks are chosen: 'prediction' (Algorithm 4) or 'random' (uniform "
            "on the simplex each iteration, as Meta-MORL samples its tasks: an ablation)"
        ),
    )

    def __post_init__(self) -> None:
        _check_ints(self, "num_tasks", "adaptation_updates", "augment_epochs", "meta_updates")
        _check_ints(self, "candidates", "prediction_window")
        _check_ints(self, "augment_preferences", minimum=0)
        _check_choices(self)
        if self.num_tasks is not None and self.num_tasks > 2 * self.candidates:
            raise ValueError(
                f"num_tasks: expected at most 2 x candidates = {2 * self.candidates} "
                f"(Algorithm 4 picks distinct candidates), got {self.num_tasks}"
            )
        if not 0.0 <= self.eta <= 1.0:
            raise ValueError(f"eta: expected a value in [0, 1] (the paper's range), got {self.eta}")

    def resolved(self, reward_dim: int) -> PGMetaMORLConfig:
        """This config with ``num_tasks`` set for ``reward_dim`` objectives if it is None."""
        return _resolve_tasks(self, reward_dim, "num_tasks")


@dataclass(frozen=True)
class PGMORLConfig:
    """PGMORL (Xu et al., 2020) on top of the PPO core; defaults from its reference code."""

    num_tasks: int | None = field(
        default=None,
        metadata=_doc(
            "n: (policy, preference) pairs trained per generation and warm-up preferences "
            "(None: PGMORL's 6 for two objectives, 15 for three)"
        ),
    )
    warmup_steps: int = field(
        default=655_360,
        metadata=_doc("env steps per policy in the warm-up stage (PGMORL: 80 iterations x 8192)"),
    )
    update_steps: int = field(
        default=163_840,
        metadata=_doc(
            "env steps per selected policy between two task selections (PGMORL: 20 x 8192)"
        ),
    )
    num_buffers: int | None = field(
        default=None,
        metadata=_doc(
            "performance buffers: angular sectors (2 objectives) or lattice of step "
            "1/(this-1) of directions (3+) (None: PGMORL's 100 for two, 20 for three)"
        ),
    )
    buffer_size: int = field(
        default=2, metadata=_doc("policies kept per performance buffer (PGMORL: 2)")
    )
    weight_candidates: int = field(
        default=7, metadata=_doc("candidate preferences per population member (PGMORL: 7)")
    )
    candidate_divisions: int = field(
        default=8,
        metadata=_doc("3+ objectives: candidates on the lattice of step 1/this (PGMORL: 8)"),
    )
    eta: float | None = field(
        default=None,
        metadata=_doc(
            "η: weight of sparsity in H - η·S (None: PGMORL's 1 for two objectives, 1e6 for "
            "three, in raw units)"
        ),
    )
    metric_units: Literal["raw", "normalised"] = field(
        default="raw",
        metadata=_doc(
            "units of H - η·S: 'raw' returns (PGMORL) or 'normalised' (dimensionless, as "
            "pg-meta-morl)"
        ),
    )
    neighbourhood_threshold: float = field(
        default=0.1,
        metadata=_doc("initial relative radius of a policy's neighbourhood in F (PGMORL: 0.1)"),
    )
    neighbourhood_sigma: float = field(
        default=0.03,
        metadata=_doc("initial width of the Gaussian weighting of neighbours (PGMORL: 0.03)"),
    )

    def __post_init__(self) -> None:
        _check_ints(self, "num_tasks", "warmup_steps", "update_steps", "buffer_size")
        _check_ints(self, "candidate_divisions")
        _check_ints(self, "num_buffers", "weight_candidates", minimum=2)
        if self.eta is not None and not (math.isfinite(self.eta) and self.eta >= 0):
            raise ValueError(f"eta: expected a finite value >= 0 or None, got {self.eta}")
        _check_choices(self)
        _check_positive(self, "neighbourhood_threshold", "neighbourhood_sigma", finite=True)

    def resolved(self, reward_dim: int) -> PGMORLConfig:
        """This config with every ``None`` replaced by PGMORL's value for ``reward_dim``."""
        two = reward_dim == 2
        n = default_num_tasks(reward_dim)
        return dataclasses.replace(
            self,
            num_tasks=self.num_tasks if self.num_tasks is not None else n,
            num_buffers=self.num_buffers if self.num_buffers is not None else (100 if two else 20),
            eta=self.eta if self.eta is not None else (1.0 if two else 1e6),
        )


@dataclass(frozen=True)
class NSGA2Config:
    """NSGA-II over PPO policies: PPO refinement on a mutated preference, then Pareto survival."""

    population_size: int | None = field(
        default=None,
        metadata=_doc(f"N: policies in the population, one offspring each {_TASKS_DOC}"),
    )
    refine_steps: int = field(
        default=40_960,
        metadata=_doc("env steps of PPO refinement per offspring (one generation)"),
    )
    mutation_scale: float = field(
        default=0.1,
        metadata=_doc("sigma: std of the Gaussian step of a preference within the simplex"),
    )

    def __post_init__(self) -> None:
        _check_ints(self, "population_size", "refine_steps")
        if not (math.isfinite(self.mutation_scale) and self.mutation_scale >= 0):
            raise ValueError(
                f"mutation_scale: expected a finite value >= 0, got {self.mutation_scale}"
            )

    def resolved(self, reward_dim: int) -> NSGA2Config:
        """This config with ``population_size`` set for ``reward_dim`` objectives if None."""
        return _resolve_tasks(self, reward_dim, "population_size")


@dataclass(frozen=True)
class RAConfig:
    """Radial Algorithm: n fixed, evenly spread preferences, one PPO policy each."""

    num_tasks: int | None = field(
        default=None, metadata=_doc(f"n: fixed preferences, one policy each {_TASKS_DOC}")
    )

    def __post_init__(self) -> None:
        _check_ints(self, "num_tasks")

    def resolved(self, reward_dim: int) -> RAConfig:
        """This config with ``num_tasks`` set for ``reward_dim`` objectives if it is None."""
        return _resolve_tasks(self, reward_dim, "num_tasks")


@dataclass(frozen=True)
class MOEADConfig:
    """MOEA/D over PPO policies: a sub-problem per evenly spread weight, sharing with neighbours."""

    num_tasks: int | None = field(
        default=None, metadata=_doc(f"n: sub-problems (weights), one policy each {_TASKS_DOC}")
    )
    neighbourhood: int = field(
        default=3, metadata=_doc("T: nearest weights (including its own) a sub-problem looks at")
    )
    share_interval: int = field(
        default=5, metadata=_doc("iterations between two rounds of solution sharing")
    )
    scalarisation: Literal["weighted-sum", "tchebycheff"] = field(
        default="weighted-sum",
        metadata=_doc("sub-problem objective: 'weighted-sum' or 'tchebycheff'"),
    )

    def __post_init__(self) -> None:
        _check_ints(self, "num_tasks", "neighbourhood", "share_interval")
        if self.num_tasks is not None and self.neighbourhood > self.num_tasks:
            raise ValueError(
                f"neighbourhood: expected at most num_tasks={self.num_tasks}, "
                f"got {self.neighbourhood}"
            )
        _check_choices(self)

    def resolved(self, reward_dim: int) -> MOEADConfig:
        """This config with ``num_tasks`` set for ``reward_dim`` objectives if it is None."""
        return _resolve_tasks(self, reward_dim, "num_tasks")


@dataclass(frozen=True)
class MetaMORLConfig:
    """Meta-MORL (Chen et al., 2019; Algorithm 1): random tasks, then fine-tuning."""

    num_tasks: int | None = field(
        default=None, metadata=_doc(f"n: random preferences per meta iteration {_TASKS_DOC}")
    )
    adaptation_updates: int = field(
        default=1, metadata=_doc("PPO updates on D from θ per task (Algorithm 1 line 6)")
    )
    meta_updates: int = field(
        default=1, metadata=_doc("first-order PPO updates of θ on the adapted data (line 8)")
    )
    finetune_fraction: float = field(
        default=0.2, metadata=_doc("share of the step budget spent in the fine-tuning phase")
    )
    finetune_tasks: int | None = field(
        default=None,
        metadata=_doc(f"evenly spread preferences fine-tuned from the meta-policy {_TASKS_DOC}"),
    )

    def __post_init__(self) -> None:
        _check_ints(self, "num_tasks", "adaptation_updates", "meta_updates", "finetune_tasks")
        if not 0.0 <= self.finetune_fraction < 1.0:
            raise ValueError(
                f"finetune_fraction: expected a value in [0, 1), got {self.finetune_fraction}"
            )

    def resolved(self, reward_dim: int) -> MetaMORLConfig:
        """This config with ``num_tasks`` and ``finetune_tasks`` set for ``reward_dim`` if None."""
        return _resolve_tasks(self, reward_dim, "num_tasks", "finetune_tasks")


AlgorithmConfig = (
    PGMetaMORLConfig | RAConfig | MOEADConfig | MetaMORLConfig | PGMORLConfig | NSGA2Config
)
"""The config of any registered algorithm (:mod:`pgmm.algorithms`)."""
