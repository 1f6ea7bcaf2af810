"""What every algorithm shares: environments, step accounting, seeding, PPO iterations.

An algorithm module asks the :class:`Workbench` to sample trajectories, evaluate policies and run
PPO updates; the workbench counts every env step (learning steps toward the budget, evaluation
steps separately), checks the data for NaN, and derives every random stream from the run's seed so
that the same seed gives the same run, also across a resume.

Determinism across resume: every rollout starts from freshly reset environments seeded from
``(seed, number of rollouts so far)``, so no hidden simulator state has to be checkpointed. The
cost is that an episode never spans two rollouts, so a copy only ever learns from the first
``steps_per_task / num_envs`` steps of an episode. That is why ``num_envs`` defaults to the
largest number of copies (up to 4) that still gives each copy a whole episode
(:meth:`~pgmm.config.PPOConfig.with_env_copies_for`): with pgmm's default of 2048 steps per task, 4
copies of 512 steps for the 500-step episodes of six environments, 2 copies of 1024 steps for
Humanoid's 1000-step episodes. PGMORL's own setting (``--preset paper``, :mod:`pgmm.protocol`)
is 4 copies of 2048 steps (8 for Humanoid): several whole episodes per copy.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

import gymnasium
import numpy as np
import torch
from gymnasium.vector import AutoresetMode

from pgmm.config import PPOConfig, RunConfig
from pgmm.envs import env_dims, physics_threads
from pgmm.evaluation import evaluate
from pgmm.nets import StackedPolicy
from pgmm.ppo import PPOBatch, linear_lr, make_batch, ppo_update, single_threaded_blas
from pgmm.rollout import Rollout, RolloutCollector
from pgmm.update_worker import UpdateWorker, shared_worker

_B = TypeVar("_B")
_F = TypeVar("_F")

# Evaluation envs are kept per stack size; Algorithm 3's screened subsets come in many sizes.
_EVAL_ENV_CACHE = 8


class TrainingDivergedError(RuntimeError):
    """NaN or inf appeared in observations, rewards or losses; says where."""


def _seed_for(seed: int, *stream: int) -> int:
    return int(np.random.SeedSequence([seed, *stream]).generate_state(1)[0])


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block with torch's intra-op thread pool at ``count`` threads, then restore it.

    The pool is process-wide, so ``PPOConfig.torch_threads`` is applied only while the library
    trains or evaluates (:func:`pgmm.trainer.train`, :func:`pgmm.adaptation.adapt` and
    :func:`pgmm.adaptation.evaluate_run` enter this), never by a constructor or an import, and
    the caller's setting is back once they return.
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def check_finite(where: str, **arrays: Any) -> None:
    """Raise :class:`TrainingDivergedError` naming ``where`` and the array if any is not finite."""
    for name, value in arrays.items():
        data = (
            value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)
        )
        if data.size and not np.all(np.isfinite(data)):
            bad = int(np.size(data) - np.count_nonzero(np.isfinite(data)))
            raise TrainingDivergedError(
                f"{where}: {name} has {bad} non-finite value(s); the run stops here and the last "
                "checkpoint (the previous iteration) is kept intact"
            )


@dataclass
class Counters:
    """Step accounting and stream counters, saved in every checkpoint."""

    learning_steps: int = 0
    eval_steps: int = 0
    rollouts: int = 0
    evaluations: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def add_time(self, phase: str, started: float) -> None:
        elapsed = time.perf_counter() - started
        with self._lock:  # phases of :meth:`Workbench.overlap` end in two threads
            self.seconds[phase] = self.seconds.get(phase, 0.0) + elapsed


class Workbench:
    """Environments, counters and random streams of one run."""

    def __init__(self, run: RunConfig, ppo: PPOConfig) -> None:
        self.run = run
        dims = env_dims(run.env_id)
        self.obs_dim, self.act_dim, self.reward_dim = dims.obs_dim, dims.act_dim, dims.reward_dim
        self.max_episode_steps = dims.max_episode_steps
        self.ppo = ppo.with_env_copies_for(dims.max_episode_steps)
        self.counters = Counters()
        self.rng = np.random.default_rng(_seed_for(run.seed, 0))
        self.torch_generator = torch.Generator().manual_seed(_seed_for(run.seed, 1))
        self._collectors: dict[int, RolloutCollector] = {}
        self._eval_envs: dict[tuple[int, int], gymnasium.vector.VectorEnv] = {}
        self._background: ThreadPoolExecutor | None = None
        self._thread = threading.local()  # `beside` is True in :meth:`overlap`'s background
        self._overlapping = False  # True while :meth:`overlap` runs its two pieces
        self.env_kwargs = env_kwargs(run)
        self.lr_schedule = (0, run.total_steps)
        """Learning steps over which the step size decays: ``(start, end)``; an algorithm
        with phases (Meta-MORL) gives each phase its own schedule."""

    # --- policies -------------------------------------------------------------------------------
    def new_policy(self, num_policies: int) -> StackedPolicy:
        return StackedPolicy.from_config(
            num_policies,
            self.obs_dim,
            self.act_dim,
            self.reward_dim,
            self.ppo,
            generator=self.torch_generator,
        )

    def learning_rate(self) -> float:
        """Linearly decayed step size, by the fraction of :attr:`lr_schedule` used."""
        start, end = self.lr_schedule
        return linear_lr(self.ppo, max(0, self.counters.learning_steps - start), end - start)

    # --- interaction ----------------------------------------------------------------------------
    def _physics_threads(self, num_envs: int) -> int:
        threads = physics_threads(self.run.threads, num_envs)
        if getattr(self._thread, "beside", False):  # leave the foreground its core
            threads -= 1
        return max(1, threads)

    def _make_vector_env(self, num_envs: int) -> gymnasium.vector.VectorEnv:
        return gymnasium.make_vec(
            self.run.env_id,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            autoreset_mode=AutoresetMode.SAME_STEP,
            num_threads=self._physics_threads(num_envs),
            **self.env_kwargs,
        )

    def collect(self, policy: StackedPolicy, *, where: str) -> Rollout:
        """Sample ``steps_per_task`` env steps per policy; they count toward the budget."""
        k = policy.num_policies
        if k not in self._collectors:
            copies = self.ppo.num_envs
            assert copies is not None  # with_env_copies_for resolved it
            env = self._make_vector_env(k * copies)
            self._collectors[k] = RolloutCollector(env, k, config=self.ppo)
        collector = self._collectors[k]
        collector.reset(seed=_seed_for(self.run.seed, 2, self.counters.rollouts))
        self.counters.rollouts += 1
        started = time.perf_counter()
        rollout = collector.collect(policy, self.ppo.rollout_length)
        self.counters.add_time("rollout", started)
        self.counters.learning_steps += rollout.num_steps
        check_finite(where, observations=rollout.obs, rewards=rollout.raw_rewards)
        return rollout

    def evaluate(self, policy: StackedPolicy) -> np.ndarray:
        """Objective vectors F(π) [K, m]: raw undiscounted returns of deterministic episodes."""
        return self.evaluate_many([policy])[0]

    def evaluate_many(self, policies: Sequence[StackedPolicy]) -> list[np.ndarray]:
        """F(π) of several stacks in one batched pass: one vector env runs all their episodes.

        Stack j gets the episode seeds that the j-th of as many :meth:`evaluate` calls in a row
        would get, so the results are those of the separate calls, at a fraction of the cost
        (every env step serves all the stacks).
        """
        sizes = [p.num_policies for p in policies]
        if not sizes:
            return []
        episodes = self.run.eval_episodes
        num_envs = sum(sizes) * episodes
        key = (num_envs, self._physics_threads(num_envs))
        if key not in self._eval_envs:
            if len(self._eval_envs) >= _EVAL_ENV_CACHE:  # stacks of many sizes: keep a few
                oldest = next(iter(self._eval_envs))
                self._eval_envs.pop(oldest).close()
            self._eval_envs[key] = self._make_vector_env(num_envs)
        started = time.perf_counter()
        first = self.counters.evaluations
        seeds: int | list[int] = _seed_for(self.run.seed, 3, first)
        if len(sizes) > 1:
            seeds = [
                _seed_for(self.run.seed, 3, first + j) + i
                for j, k in enumerate(sizes)
                for i in range(k * episodes)
            ]
        policy = policies[0] if len(policies) == 1 else StackedPolicy.concatenate(policies)
        result = evaluate(
            self._eval_envs[key],
            policy,
            episodes_per_policy=episodes,
            deterministic=True,
            seed=seeds,
        )
        self.counters.add_time("evaluation", started)
        self.counters.evaluations += len(sizes)
        self.counters.eval_steps += int(result.num_steps)
        check_finite("evaluation", objectives=result.objectives)
        objectives = np.asarray(result.objectives, dtype=np.float64)
        return np.split(objectives, np.cumsum(sizes)[:-1])

    def measure(self, policy: StackedPolicy, rollout: Rollout | None = None) -> np.ndarray:
        """F(π) [K, m] as ``objective_estimate`` says.

        ``'evaluate'``: deterministic evaluation episodes (:meth:`evaluate`). ``'rollout'``:
        the mean return of the first episode of each env copy in ``rollout``, which the same
        policy must have sampled, unchanged since; a stack in which some policy finished no
        episode there is evaluated instead.
        """
        if self.run.objective_estimate == "rollout" and rollout is not None:
            returns = rollout.first_episode_returns()
            if returns is not None:
                return returns
        return self.evaluate(policy)

    def overlap(self, background: Callable[[], _B], foreground: Callable[[], _F]) -> tuple[_B, _F]:
        """``background()`` in a second thread while ``foreground()`` runs in this one.

        For two pieces of an iteration that share no state, such as evaluation episodes (MuJoCo
        steps and numpy products, which release the GIL) beside PPO updates (numpy products):
        an update uses one core, so the evaluation fills the others. The background's vector
        envs step on one physics thread fewer than the run's (``benchmarks/training.py``: with
        two cores, two physics threads beside an update gain almost nothing over running in
        turn, one gains) and numpy's BLAS is on one thread for both, as updates always run it.
        Thread counts do not change results. Only evaluation belongs in the background (rollouts
        would reuse its vector envs with its thread count), and the foreground must neither
        evaluate nor use the evaluated policies (their forward buffers are in use). Returns
        both results; if either raises, the other is still waited for, then the exception
        propagates (the foreground's first). Random streams are the caller's to keep apart: a
        stream must be drawn by one of the two only. A run given one thread (``threads=1``,
        as ``pgmm bench`` runs side by side and Ray tasks are) or one CPU runs the two in turn,
        background first (an error there stops it), so that it uses one core.
        """
        if not self._has_second_core():
            return background(), foreground()
        if self._background is None:
            self._background = ThreadPoolExecutor(1, thread_name_prefix="pgmm-background")

        def in_background() -> _B:
            self._thread.beside = True
            try:
                return background()
            finally:
                self._thread.beside = False

        with single_threaded_blas():
            future = self._background.submit(in_background)
            self._overlapping = True  # the second core is the background's
            try:
                result = foreground()
            except BaseException:
                future.exception()  # waits; the foreground's error is the one to report
                raise
            finally:
                self._overlapping = False
            return future.result(), result

    # --- learning -------------------------------------------------------------------------------
    def objective_advantages(self, rollout: Rollout, policy: StackedPolicy) -> torch.Tensor:
        """[K, m, S] advantages of each objective alone, in raw reward units.

        Scalarising is linear, so the advantage of objective j is the scalarised advantage for
        the unit preference e_j; :func:`make_batch` undoes the reward scaling.
        """
        k, m = policy.num_policies, self.reward_dim
        unit = np.tile(np.eye(m), (k, 1))
        batch = make_batch(
            rollout,
            policy,
            unit,
            config=self.ppo,
            recompute_log_prob=False,
            copies=np.repeat(np.arange(k), m),  # copy j of policy k at k·m + j
        )
        return batch.advantages.reshape(k, m, -1)

    def update(
        self,
        policy: StackedPolicy,
        optimizer: torch.optim.Optimizer,
        batch: PPOBatch,
        *,
        where: str,
        epochs: int | None = None,
    ) -> dict[str, np.ndarray]:
        """One batched PPO update of all K policies; stops the run on a non-finite loss."""
        config = self.ppo if epochs is None else dataclasses.replace(self.ppo, update_epochs=epochs)
        started = time.perf_counter()
        stats = ppo_update(
            policy,
            optimizer,
            batch,
            config=config,
            learning_rate=self.learning_rate(),
            generator=self.torch_generator,
            worker=self._update_worker(),
        )
        self.counters.add_time("update", started)
        check_finite(where, **{f"loss '{k}'": v for k, v in stats.items()})
        check_finite(where, parameters=policy.flat_parameters)
        return stats

    def _update_worker(self) -> UpdateWorker | None:
        # A run with two cores updates half of a stack in a second process (the same results),
        # unless :meth:`overlap` has given the second core to an evaluation (measured: Algorithm
        # 3's step took 118 ms split beside it, 105 ms whole); a run given one thread (side by
        # side with others, a Ray task) keeps to its core.
        if self._overlapping or not self._has_second_core():
            return None
        return shared_worker()

    def _has_second_core(self) -> bool:
        # the run's thread budget (threads, else the CPUs it may use), capped at 2
        return physics_threads(self.run.threads, 2) >= 2

    def ppo_iteration(
        self,
        policy: StackedPolicy,
        optimizer: torch.optim.Optimizer,
        preferences: np.ndarray,
        *,
        where: str,
    ) -> Rollout:
        """Plain PPO: sample with each policy, then update each on its own data and preference."""
        rollout = self.collect(policy, where=f"{where} (rollout)")
        batch = make_batch(rollout, policy, preferences, config=self.ppo)
        self.update(policy, optimizer, batch, where=f"{where} (update)")
        return rollout

    # --- state ----------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "counters": {
                "learning_steps": self.counters.learning_steps,
                "eval_steps": self.counters.eval_steps,
                "rollouts": self.counters.rollouts,
                "evaluations": self.counters.evaluations,
                "seconds": dict(self.counters.seconds),
            },
            "numpy_rng": _bit_generator_state(self.rng),
            "torch_generator": self.torch_generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        c = state["counters"]
        self.counters = Counters(
            learning_steps=int(c["learning_steps"]),
            eval_steps=int(c["eval_steps"]),
            rollouts=int(c["rollouts"]),
            evaluations=int(c["evaluations"]),
            seconds={k: float(v) for k, v in c["seconds"].items()},
        )
        self.rng.bit_generator.state = state["numpy_rng"]
        self.torch_generator.set_state(state["torch_generator"])

    def close(self) -> None:
        if self._background is not None:
            self._background.shutdown()
            self._background = None
        for collector in self._collectors.values():
            collector.close()
        for env in self._eval_envs.values():
            env.close()
        self._collectors.clear()
        self._eval_envs.clear()


def env_kwargs(run: RunConfig) -> dict[str, Any]:
    """Constructor options of ``run.env_id`` that the run config sets (checked against the env).

    Only ``contact_forces`` so far: ``False`` zeroes Humanoid's cfrc_ext observation entries as
    PGMORL's MuJoCo 2.0 did; an env without contact forces in its observation refuses it.
    """
    if run.contact_forces:
        return {}
    spec = gymnasium.registry[run.env_id]
    robot = _env_class(spec.entry_point)
    if robot is None or "contact_forces" not in inspect.signature(robot).parameters:
        raise ValueError(
            f"contact_forces: {run.env_id} has no contact forces in its observation (only "
            "mo-Humanoid-v2 does); expected true, got false"
        )
    return {"contact_forces": False}


def _env_class(entry_point: Any) -> Any:
    if callable(entry_point):
        return entry_point
    if isinstance(entry_point, str) and ":" in entry_point:
        module, name = entry_point.split(":", 1)
        return getattr(importlib.import_module(module), name, None)
    return None


def _bit_generator_state(rng: np.random.Generator) -> dict[str, Any]:
    return dict(rng.bit_generator.state)
