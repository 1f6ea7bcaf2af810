"""End-to-end training speed of PG-Meta-MORL, split by phase, beside the raw physics speed.

Usage::

    python benchmarks/training.py [--env mo-HalfCheetah-v2] [--total-steps 200000] [--algo pg-meta-morl]

Prints one table: learning env-steps per second of the whole run (wall time of the iterations,
including evaluation and task selection, excluding start-up), the seconds spent in rollouts,
PPO updates, evaluation and task selection, and for reference the raw physics throughput of the
same environment (open-loop batched stepping of as many copies as the run's task rollouts use,
no policy, in the same process). Target (issue 4): at least 6,500 learning steps/s on
mo-HalfCheetah-v2, 10x morl-baselines' PGMORL (651 steps/s on this machine).
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

from pgmm.config import PPOConfig, RunConfig
from pgmm.envs import env_dims
from pgmm.trainer import Settings, algorithm_spec, train


def physics_steps_per_second(env_id: str, num_envs: int, steps: int = 2000) -> float:
    """Batched vector env stepped with random actions: the ceiling for learning throughput."""
    envs = gymnasium.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    low, high = envs.single_action_space.low, envs.single_action_space.high
    actions = rng.uniform(low, high, size=(steps, num_envs, len(low))).astype(np.float32)
    start = time.perf_counter()
    for t in range(steps):
        envs.step(actions[t])
    elapsed = time.perf_counter() - start
    envs.close()
    return steps * num_envs / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-HalfCheetah-v2")
    parser.add_argument("--algo", default="pg-meta-morl")
    parser.add_argument("--total-steps", type=float, default=200_000)
    args = parser.parse_args()

    ppo = PPOConfig()
    algo_config = algorithm_spec(args.algo).config_class()
    settings = Settings(
        algo=args.algo,
        run=RunConfig(env_id=args.env, total_steps=int(args.total_steps), seed=0),
        ppo=ppo,
        algorithm=algo_config,
    )
    result = train(settings, None, progress="none")
    last = result.metrics[-1]
    wall = last["wall_seconds"]
    tasks = getattr(algo_config, "num_tasks", 6)
    copies = tasks * ppo.with_env_copies_for(env_dims(args.env).max_episode_steps).num_envs
    physics = physics_steps_per_second(args.env, copies)

    rows = [
        ("learning env steps", f"{result.learning_steps:,}"),
        ("evaluation env steps (not in the budget)", f"{result.eval_steps:,}"),
        ("iterations", f"{int(last['iteration'])}"),
        ("wall time of the iterations [s]", f"{wall:.1f}"),
        ("  rollouts [s]", f"{last['rollout_seconds']:.1f}"),
        ("  PPO updates [s]", f"{last['update_seconds']:.1f}"),
        ("  evaluation [s]", f"{last['eval_seconds']:.1f}"),
        ("  task selection [s]", f"{last['selection_seconds']:.2f}"),
        ("learning steps/s, end to end", f"{result.learning_steps / wall:,.0f}"),
        (
            "learning steps/s during rollouts",
            f"{result.learning_steps / last['rollout_seconds']:,.0f}",
        ),
        (f"raw physics steps/s ({copies} copies, no policy)", f"{physics:,.0f}"),
        (
            "target: end to end >= 6,500 steps/s",
            "met" if result.learning_steps / wall >= 6500 else "MISSED",
        ),
    ]
    width = max(len(name) for name, _ in rows)
    print(f"{args.algo} on {args.env}, {int(args.total_steps):,} step budget, PPOConfig defaults")
    for name, value in rows:
        print(f"{name.ljust(width)}  {value:>12}")


if __name__ == "__main__":
    main()
