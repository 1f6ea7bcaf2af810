"""Few-shot adaptation to new preferences (Section V.B.2, Fig. 5) and re-evaluation of a run.

:func:`adapt` trains K copies of a starting policy, one per given preference, with plain
multi-objective PPO for a number of iterations, all K in one stacked network, and measures each
copy's objective vector after every iteration. Starting from the meta-policy versus a randomly
initialised policy (``initial_state=None``) is the paper's Fig. 5 comparison.

The step size stays at the run's ``learning_rate`` for all iterations: the run's linear decay
over a budget of 15 iterations would reach zero at the last one, which is not few-shot
adaptation. :func:`adapt_run` uses the run's own PPO and evaluation settings (episodes per
policy, Humanoid's contact forces).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from pgmm._validation import preference_matrix
from pgmm.archive import ArchiveEntry, ParetoArchive
from pgmm.config import PPOConfig, RunConfig
from pgmm.envs import env_dims
from pgmm.nets import StackedPolicy
from pgmm.ppo import make_optimizer
from pgmm.runs import RunFolder, RunFolderError
from pgmm.settings import Settings
from pgmm.workbench import Workbench, torch_threads


@dataclass
class AdaptationResult:
    """Outcome of :func:`adapt` for K preferences."""

    preferences: np.ndarray
    """[K, m] the preferences adapted to."""
    objectives: np.ndarray
    """[K, m] objective vectors after the last iteration."""
    history: np.ndarray
    """[iterations + 1, K, m] objective vectors before training and after each iteration."""
    policy_states: list[dict[str, Any]]
    learning_steps: int
    eval_steps: int


def adapt(
    env_id: str,
    initial_state: dict[str, Any] | None,
    preferences: Any,
    *,
    iterations: int = 15,
    ppo: PPOConfig | None = None,
    seed: int = 0,
    eval_episodes: int = 1,
    threads: int | None = None,
    contact_forces: bool = True,
) -> AdaptationResult:
    """Adapt a policy (or, with ``initial_state=None``, a random one) to each preference.

    Parameters
    ----------
    env_id
        Environment id, e.g. ``"mo-HalfCheetah-v2"``.
    initial_state
        A policy state (e.g. a run's meta-policy from ``policies.pt``), or ``None`` for random
        initialisation.
    preferences
        [K, m] preferences, non-negative, rows summing to 1.
    iterations
        PPO iterations per preference (the paper uses 15).
    ppo
        PPO settings (default: :class:`~pgmm.config.PPOConfig`); the step size is held at
        ``ppo.learning_rate`` (no decay).
    eval_episodes, contact_forces
        As in :class:`~pgmm.config.RunConfig`: how F(π) is measured and what the env observes.
    threads
        Physics threads of the vector envs (default: the CPUs available, up to the copies).
        Torch uses ``ppo.torch_threads`` while adapting (:func:`~pgmm.workbench.torch_threads`).
    """
    if iterations <= 0:
        raise ValueError(f"iterations: expected a positive number, got {iterations}")
    ppo = dataclasses.replace(PPOConfig() if ppo is None else ppo, lr_decay=False)
    prefs = preference_matrix(preferences, "preferences", env_dims(env_id).reward_dim)
    k = prefs.shape[0]
    run = RunConfig(
        env_id=env_id,
        total_steps=iterations * k * ppo.steps_per_task,
        seed=seed,
        eval_episodes=eval_episodes,
        threads=threads,
        contact_forces=contact_forces,
    )
    with torch_threads(ppo.torch_threads):
        bench = Workbench(run, ppo)
        try:
            if initial_state is None:
                policy = bench.new_policy(k)
            else:
                policy = StackedPolicy.from_states(
                    [initial_state] * k, normalize_obs=ppo.normalize_obs, obs_clip=ppo.obs_clip
                )
            optimizer = make_optimizer(policy, bench.ppo)
            history = [bench.evaluate(policy)]
            for i in range(iterations):
                bench.ppo_iteration(policy, optimizer, prefs, where=f"adaptation iteration {i + 1}")
                history.append(bench.evaluate(policy))
            return AdaptationResult(
                preferences=prefs,
                objectives=history[-1],
                history=np.stack(history),
                policy_states=[policy.policy_state(j) for j in range(k)],
                learning_steps=bench.counters.learning_steps,
                eval_steps=bench.counters.eval_steps,
            )
        finally:
            bench.close()


def adapt_run(
    run: RunFolder,
    preferences: Any,
    *,
    iterations: int = 15,
    init: str = "meta",
    seed: int = 0,
    threads: int | None = None,
) -> AdaptationResult:
    """:func:`adapt` from a run folder's meta-policy (``init='meta'``) or from scratch."""
    settings = Settings.from_dict(run.config())
    if init not in ("meta", "random"):
        raise ValueError(f"init: expected 'meta' or 'random', got {init!r}")
    state = None
    if init == "meta":
        state = run.load_policies().get("meta")
        if state is None:
            raise RunFolderError(
                f"run: {run.path} was trained with {settings.algo!r}, which has no meta-policy; "
                "use init='random'"
            )
    return adapt(
        settings.run.env_id,
        state,
        preferences,
        iterations=iterations,
        ppo=settings.ppo,
        seed=seed,
        eval_episodes=settings.run.eval_episodes,
        threads=threads,
        contact_forces=settings.run.contact_forces,
    )


def evaluate_run(run: RunFolder, *, episodes: int = 1, seed: int = 0) -> ParetoArchive:
    """Re-measure every archived policy of a run; returns the archive of the new measurements."""
    settings = Settings.from_dict(run.config())
    record = run.load_archive()
    states = run.load_policies().get("archive", [])
    archive = ParetoArchive.from_json_dict(record, policy_states=states)
    fresh = ParetoArchive(archive.reward_dim, ref_point=archive.ref_point)
    if len(archive) == 0:
        return fresh
    config = dataclasses.replace(settings.run, eval_episodes=episodes, seed=seed)
    with torch_threads(settings.ppo.torch_threads):
        bench = Workbench(config, settings.ppo)
        try:
            policy = StackedPolicy.from_states(
                [e.policy_state for e in archive.entries],
                normalize_obs=settings.ppo.normalize_obs,
                obs_clip=settings.ppo.obs_clip,
            )
            objectives = bench.evaluate(policy)
        finally:
            bench.close()
    fresh.add(
        [
            ArchiveEntry(
                objectives=objectives[i],
                preference=e.preference,
                step=e.step,
                iteration=e.iteration,
                policy_state=e.policy_state,
                origin=e.origin,
            )
            for i, e in enumerate(archive.entries)
        ]
    )
    return fresh
