"""End-to-end training speed, split by phase, as ratios to the raw physics of the same copies.

Usage::

    python benchmarks/training.py [--env mo-HalfCheetah-v2 | --env all] [--total-steps 200000]
        [--algo pg-meta-morl] [--before /tmp/before] [--repeats 1] [--threads 1 2]

Each run trains with the default config in a fresh process (this file with ``--child``), and
the same process times the raw physics just before and just after it (the faster counts):
open-loop batched stepping of as many copies as the run's task rollouts use (n tasks x env
copies), no policy. Printed per
environment: learning env steps per second of the whole run (wall time of the iterations,
including evaluation and task selection, excluding start-up) and during the rollouts, both as
a fraction of that physics speed; evaluation steps per second as a fraction of the rollouts';
and the seconds per iteration of each phase ("beside": the part of the evaluation's seconds
spent in a second thread beside PPO updates, off the iteration's critical path; those
evaluation steps run slower, on one physics thread, so eval/rollout counts them at the
speed they ran). ``--before DIR`` runs the same with the sources
of another checkout (e.g. ``git worktree add /tmp/before <commit>``) in the same invocation,
run for run alternately, so that both are measured under the same machine load.
``--without-worker`` adds a row of this checkout with ``PGMM_UPDATE_WORKER=0``: every PPO update
in the training process, none of it in the update worker (:mod:`pgmm.update_worker`).
``--threads 1 2`` does the same for physics thread counts (``RunConfig.threads``, ``--threads``
of ``pgmm train``): one row per count, run for run alternately, and a speed-up line per
environment (each count's steps/s over the first count's, end to end, in the rollouts and in
raw physics).

A second table times the same runs against the physics of the copies each phase really steps:
the run's batched steps are counted per phase (all rollouts; the rollouts of more than one
policy, D_i; evaluation passes) and per copy count, and each count is priced at raw physics of
that many copies (a meta-policy rollout D steps E copies, an evaluation pass K x episodes,
both fewer than the first table's n x E). Its e2e column is that physics time of all
rollouts and evaluations over the run's wall time.

Targets (issue 10, HalfCheetah, default config): end to end >= 0.25x physics, rollouts >= 0.7x
physics, evaluation >= 1.0x the rollouts' steps/s.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
PACKAGES = ("mo-metrics", "mo-mujoco-envs", "pgmm-algo")
ENVS = (
    "mo-HalfCheetah-v2",
    "mo-Hopper-v2",
    "mo-Hopper-v3",
    "mo-Swimmer-v2",
    "mo-Walker2d-v2",
    "mo-Ant-v2",
    "mo-Humanoid-v2",
)


def physics_steps_per_second(
    env_id: str, num_envs: int, steps: int = 2000, *, threads: int | None = None
) -> float:
    """Batched vector env stepped with random actions: the ceiling for learning throughput."""
    import gymnasium
    import numpy as np

    import mo_mujoco_envs  # noqa: F401

    try:
        from pgmm.envs import physics_threads
    except ImportError:  # an older checkout (--before): its vector env's own thread default
        thread_kwargs = {}
    else:
        thread_kwargs = {"num_threads": physics_threads(threads, num_envs)}
    envs = gymnasium.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **thread_kwargs
    )
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    low, high = envs.single_action_space.low, envs.single_action_space.high
    actions = rng.uniform(low, high, size=(steps, num_envs, len(low))).astype(np.float32)
    best = float("inf")
    for _ in range(3):  # best of three: the machine is shared
        start = time.perf_counter()
        for t in range(steps // 3):
            envs.step(actions[t])
        best = min(best, time.perf_counter() - start)
    envs.close()
    return (steps // 3) * num_envs / best


def child(env_id: str, algo: str, total_steps: int, threads: int | None) -> dict[str, float]:
    """One training run and its physics reference, in this process."""
    from pgmm.config import PPOConfig, RunConfig
    from pgmm.envs import env_dims
    from pgmm.trainer import train

    try:
        from pgmm.algorithms import config_class
        from pgmm.settings import Settings
    except ImportError:  # an older checkout (--before): both in pgmm.trainer
        from pgmm.trainer import Settings, algorithm_spec

        def config_class(name: str) -> type:
            return algorithm_spec(name).config_class

    ppo = PPOConfig()
    threads_kwargs = {} if threads is None else {"threads": threads}
    algo_config = config_class(algo)()
    settings = Settings(
        algo=algo,
        # an older checkout (--before) may predate RunConfig.threads
        run=RunConfig(env_id=env_id, total_steps=total_steps, seed=0, **threads_kwargs),
        ppo=ppo,
        algorithm=algo_config,
    )
    dims = env_dims(env_id)
    if hasattr(algo_config, "resolved"):  # None fields take their per-environment values
        algo_config = algo_config.resolved(dims.reward_dim)
    tasks = getattr(algo_config, "num_tasks", None) or 6
    copies = tasks * ppo.with_env_copies_for(dims.max_episode_steps).num_envs
    physics_before = physics_steps_per_second(env_id, copies, threads=threads)
    phases, phases_seconds = _count_batched_steps()
    result = train(settings, None, progress="none")
    last = result.metrics[-1]
    # the physics limit of the work the run did: each phase's batched steps at its own copy
    # count, timed as raw physics of that many copies (a meta-policy rollout D steps only E
    # copies, an evaluation pass K * episodes; the 'physics' column is n * E copies)
    limit = {}
    for phase, by_copies in phases.items():
        limit[phase] = sum(
            steps * n / physics_steps_per_second(env_id, n, threads=threads)
            for n, steps in by_copies.items()
        )
    return {
        "learning_steps": result.learning_steps,
        "eval_steps": result.eval_steps,
        "iterations": int(last["iteration"]),
        "wall": last["wall_seconds"],
        "rollout": last["rollout_seconds"],
        "update": last["update_seconds"],
        "evaluation": last["eval_seconds"],
        "selection": last.get("selection_seconds", 0.0),
        "copies": copies,
        "rollout_limit": limit.get("rollout", 0.0),
        "eval_limit": limit.get("evaluation", 0.0),
        "stacked_rollout_limit": limit.get("stacked rollout", 0.0),
        "stacked_rollout": phases_seconds.get("stacked rollout", 0.0),
        "eval_beside": phases_seconds.get("evaluation beside", 0.0),
        # the faster of just before and just after the run: the machine may be shared
        "physics": max(physics_before, physics_steps_per_second(env_id, copies, threads=threads)),
    }


def _count_batched_steps() -> tuple[dict[str, dict[int, int]], dict[str, float]]:
    """Count, from now on in this process, the vector env's steps per phase and copy count.

    Phases: 'rollout' (every :meth:`RolloutCollector.collect`), 'stacked rollout' (those of
    more than one policy: the adapted policies' D_i, not the meta-policy's D) and 'evaluation'
    (every evaluation pass). Returns the live counts {phase: {copies: steps}} and the live wall
    seconds of the stacked rollouts. Instrumentation of this benchmark only: it wraps the
    methods in this child process. Evaluations in a second thread (beside PPO updates,
    ``Workbench.overlap``) add their wall seconds to 'evaluation beside'; no env steps in the
    main thread while they run, so the step counts stay per phase.
    """
    import pgmm.rollout
    import pgmm.workbench
    from mo_mujoco_envs.vector import MOMujocoVectorEnv

    counts: dict[str, dict[int, int]] = {"rollout": {}, "stacked rollout": {}, "evaluation": {}}
    seconds: dict[str, float] = {"stacked rollout": 0.0, "evaluation beside": 0.0}
    current: list[str] = []
    env_step = MOMujocoVectorEnv.step
    collect = pgmm.rollout.RolloutCollector.collect
    evaluate = pgmm.workbench.evaluate

    def counted_step(self, actions):  # type: ignore[no-untyped-def]
        for phase in current:
            counts[phase][self.num_envs] = counts[phase].get(self.num_envs, 0) + 1
        return env_step(self, actions)

    def counted_collect(self, policy, *args, **kwargs):  # type: ignore[no-untyped-def]
        phases = ["rollout"] + (["stacked rollout"] if policy.num_policies > 1 else [])
        current[:] = phases
        started = time.perf_counter()
        try:
            return collect(self, policy, *args, **kwargs)
        finally:
            if len(phases) > 1:
                seconds["stacked rollout"] += time.perf_counter() - started
            current[:] = []

    def counted_evaluate(*args, **kwargs):  # type: ignore[no-untyped-def]
        current[:] = ["evaluation"]
        started = time.perf_counter()
        try:
            return evaluate(*args, **kwargs)
        finally:
            if threading.current_thread() is not threading.main_thread():
                seconds["evaluation beside"] += time.perf_counter() - started
            current[:] = []

    MOMujocoVectorEnv.step = counted_step  # type: ignore[method-assign]
    pgmm.rollout.RolloutCollector.collect = counted_collect  # type: ignore[method-assign]
    pgmm.workbench.evaluate = counted_evaluate
    return counts, seconds


def run_child(
    tree: Path,
    env_id: str,
    algo: str,
    total_steps: int,
    threads: int | None = None,
    extra_env: dict[str, str] | None = None,
) -> dict[str, float]:
    env = {**os.environ, **(extra_env or {})}
    env["PYTHONPATH"] = os.pathsep.join(str(tree / "packages" / p / "src") for p in PACKAGES)
    env.setdefault("MUJOCO_GL", "egl")
    command = [sys.executable, str(Path(__file__).resolve()), "--child", "--env", env_id]
    command += ["--algo", algo, "--total-steps", str(total_steps)]
    if threads is not None:
        command += ["--threads", str(threads)]
    done = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def ratios(r: dict[str, float]) -> dict[str, float]:
    learning, wall = r["learning_steps"], r["wall"]
    rollout_rate = learning / r["rollout"]
    eval_rate = r["eval_steps"] / r["evaluation"] if r["evaluation"] > 0 else float("nan")
    per_iteration = r["iterations"]
    limit = r.get("rollout_limit", 0.0) + r.get("eval_limit", 0.0)
    return {
        # against the physics of the copies each phase really steps (nan for old checkouts)
        "rollout_same_x": _ratio(r.get("rollout_limit", 0.0), r["rollout"]),
        "stacked_same_x": _ratio(
            r.get("stacked_rollout_limit", 0.0), r.get("stacked_rollout", 0.0)
        ),
        "eval_same_x": _ratio(r.get("eval_limit", 0.0), r["evaluation"]),
        "e2e_same_x": _ratio(limit, wall),
        "e2e": learning / wall,
        "e2e_x": learning / wall / r["physics"],
        "rollout_x": rollout_rate / r["physics"],
        "eval_x": eval_rate / rollout_rate,
        "update_it": r["update"] / per_iteration,
        "rollout_it": r["rollout"] / per_iteration,
        "eval_it": r["evaluation"] / per_iteration,
        "eval_beside_it": r.get("eval_beside", 0.0) / per_iteration,
        "rollout_rate": rollout_rate,
        "physics": r["physics"],
    }


def _ratio(limit: float, seconds: float) -> float:
    return limit / seconds if limit > 0 and seconds > 0 else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-HalfCheetah-v2", help="an env id or 'all'")
    parser.add_argument("--algo", default="pg-meta-morl")
    parser.add_argument("--total-steps", type=float, default=200_000)
    parser.add_argument("--before", type=Path, help="another checkout, measured alongside")
    parser.add_argument("--repeats", type=int, default=1, help="runs per tree (median shown)")
    parser.add_argument(
        "--threads", type=int, nargs="+", help="physics thread counts, one row each"
    )
    parser.add_argument(
        "--without-worker",
        action="store_true",
        help="also a row of this checkout with PGMM_UPDATE_WORKER=0 (no update worker process)",
    )
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    steps = int(args.total_steps)
    if args.child:
        threads = args.threads[0] if args.threads else None
        print(json.dumps(child(args.env, args.algo, steps, threads)))
        return

    envs = ENVS if args.env == "all" else tuple(args.env.split(","))
    trees = [("now", HERE)] + ([("before", args.before)] if args.before else [])
    if args.without_worker:
        trees.insert(1, ("no-wkr", HERE))
    counts: list[int | None] = list(args.threads) if args.threads else [None]
    rows = [(name, tree, t) for name, tree in trees for t in counts]
    extra_env = {"no-wkr": {"PGMM_UPDATE_WORKER": "0"}}
    print(
        f"{args.algo}, {steps:,}-step budget, default config, {args.repeats} run(s) per row "
        f"(median); physics = raw batched vector-env steps/s of the same copies, no policy"
    )
    header = (
        f"{'environment':<18} {'tree':<7} {'threads':>7} {'e2e steps/s':>11} {'e2e/phys':>8} "
        f"{'rollout/phys':>12} {'eval/rollout':>12} {'rollout s/it':>12} "
        f"{'update s/it':>11} {'eval s/it':>9} {'beside':>6} {'physics':>8}"
    )
    print(header)
    same_copies: list[tuple[str, str, str, dict[str, float]]] = []
    for env_id in envs:
        runs: dict[tuple[str, int | None], list[dict[str, float]]] = {
            (name, t): [] for name, _, t in rows
        }
        for _ in range(args.repeats):
            for name, tree, t in rows:  # alternately, so all see the same machine load
                result = run_child(tree, env_id, args.algo, steps, t, extra_env.get(name))
                runs[name, t].append(ratios(result))
        medians = {}
        for name, _, t in rows:
            med = {
                key: statistics.median(r[key] for r in runs[name, t]) for key in runs[name, t][0]
            }
            medians[name, t] = med
            shown = "auto" if t is None else str(t)
            same_copies.append((env_id, name, shown, med))
            print(
                f"{env_id:<18} {name:<7} {shown:>7} {med['e2e']:>11,.0f} {med['e2e_x']:>8.2f} "
                f"{med['rollout_x']:>12.2f} {med['eval_x']:>12.2f} {med['rollout_it']:>12.2f} "
                f"{med['update_it']:>11.2f} {med['eval_it']:>9.2f} {med['eval_beside_it']:>6.2f} "
                f"{med['physics']:>8,.0f}",
                flush=True,
            )
        if len(counts) > 1:
            base = medians["now", counts[0]]
            for t in counts[1:]:
                m = medians["now", t]
                print(
                    f"{env_id:<18} speed-up of {t} threads over {counts[0]}: end to end "
                    f"{m['e2e'] / base['e2e']:.2f}x, rollouts "
                    f"{m['rollout_rate'] / base['rollout_rate']:.2f}x, raw physics "
                    f"{m['physics'] / base['physics']:.2f}x",
                    flush=True,
                )

    print(
        "\nthe same runs against the physics of the copies each phase steps (the time raw "
        "physics\nwould take for the same batched steps at each phase's own copy count; "
        "D_i = rollouts of\nmore than one policy, i.e. without the meta-policy's D)"
    )
    print(
        f"{'environment':<18} {'tree':<7} {'threads':>7} {'e2e':>6} {'rollouts':>8} "
        f"{'D_i':>6} {'evaluation':>10}"
    )
    for env_id, name, shown, med in same_copies:
        print(
            f"{env_id:<18} {name:<7} {shown:>7} {med['e2e_same_x']:>6.2f} "
            f"{med['rollout_same_x']:>8.2f} {med['stacked_same_x']:>6.2f} "
            f"{med['eval_same_x']:>10.2f}"
        )


if __name__ == "__main__":
    main()
