"""End-to-end training speed of PG-Meta-MORL, split by phase, beside the raw physics speed.

Usage::

    python benchmarks/training.py [--env mo-HalfCheetah-v2] [--total-steps 200000] [--algo pg-meta-morl]
    python benchmarks/training.py --env mo-Humanoid-v2 --threads 1 2 [--repeats 2]

Prints one table: learning env-steps per second of the whole run (wall time of the iterations,
including evaluation and task selection, excluding start-up), the seconds spent in rollouts,
PPO updates, evaluation and task selection, and for reference the raw physics throughput of the
same environment (open-loop batched stepping of as many copies as the run's task rollouts use,
no policy, in the same process). Target (issue 4): at least 6,500 learning steps/s on
mo-HalfCheetah-v2, 10x morl-baselines' PGMORL (651 steps/s on this machine).

``--threads 1 2`` runs the same training once per physics thread count (``RunConfig.threads``,
``--threads`` of ``pgmm train``), one column each, and prints the speed-up of each over the
first. With ``--repeats R`` the thread counts take turns R times and each keeps its fastest
round, so a busy machine hurts every column alike. Same seed, same run: the columns also check
that the archive does not depend on the thread count.
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np

from pgmm.config import PPOConfig, RunConfig
from pgmm.envs import physics_threads
from pgmm.trainer import Settings, algorithm_spec, train


def physics_steps_per_second(
    env_id: str, num_envs: int, steps: int = 2000, *, threads: int | None = None
) -> float:
    """Batched vector env stepped with random actions: the ceiling for learning throughput."""
    envs = gymnasium.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        num_threads=physics_threads(threads, num_envs),
    )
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


def measure(args: argparse.Namespace, threads: int | None) -> dict[str, float]:
    """One training run and one physics measurement with ``threads`` physics threads."""
    settings = Settings(
        algo=args.algo,
        run=RunConfig(env_id=args.env, total_steps=int(args.total_steps), seed=0, threads=threads),
        ppo=PPOConfig(),
        algorithm=algorithm_spec(args.algo).config_class(),
    ).resolved()  # n and the env copies as the run uses them
    result = train(settings, None, progress="none")
    last = result.metrics[-1]
    tasks = getattr(settings.algorithm, "num_tasks", None) or 6
    copies = tasks * settings.ppo.num_envs
    return {
        "learning_steps": result.learning_steps,
        "eval_steps": result.eval_steps,
        "iterations": last["iteration"],
        "wall": last["wall_seconds"],
        "rollout": last["rollout_seconds"],
        "update": last["update_seconds"],
        "evaluation": last["eval_seconds"],
        "selection": last["selection_seconds"],
        "copies": copies,
        "threads": physics_threads(threads, copies),
        "physics": physics_steps_per_second(args.env, copies, threads=threads),
        "hypervolume": float(result.archive.hypervolume()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-HalfCheetah-v2")
    parser.add_argument("--algo", default="pg-meta-morl")
    parser.add_argument("--total-steps", type=float, default=200_000)
    parser.add_argument(
        "--threads",
        type=int,
        nargs="+",
        help="physics thread counts to compare side by side (default: the run's default)",
    )
    parser.add_argument("--repeats", type=int, default=1, help="rounds over the thread counts")
    args = parser.parse_args()

    counts: list[int | None] = list(args.threads) if args.threads else [None]
    best: dict[int | None, dict[str, float]] = {}
    for _ in range(args.repeats):
        for threads in counts:
            m = measure(args, threads)
            m["end_to_end"] = m["learning_steps"] / m["wall"]
            if threads not in best or m["end_to_end"] > best[threads]["end_to_end"]:
                best[threads] = m
    cols = [best[t] for t in counts]

    def row(name: str, fmt: str, key: str) -> tuple[str, list[str]]:
        return name, [format(c[key], fmt) for c in cols]

    rows = [
        row("physics threads", "d", "threads"),
        row("learning env steps", ",", "learning_steps"),
        row("evaluation env steps (not in the budget)", ",", "eval_steps"),
        row("iterations", ".0f", "iterations"),
        row("wall time of the iterations [s]", ".1f", "wall"),
        row("  rollouts [s]", ".1f", "rollout"),
        row("  PPO updates [s]", ".1f", "update"),
        row("  evaluation [s]", ".1f", "evaluation"),
        row("  task selection [s]", ".2f", "selection"),
        row("learning steps/s, end to end", ",.0f", "end_to_end"),
        (
            "learning steps/s during rollouts",
            [f"{c['learning_steps'] / c['rollout']:,.0f}" for c in cols],
        ),
        (
            f"raw physics steps/s ({cols[0]['copies']} copies, no policy)",
            [f"{c['physics']:,.0f}" for c in cols],
        ),
        ("final hypervolume", [f"{c['hypervolume']:.6g}" for c in cols]),
        (
            "target: end to end >= 6,500 steps/s",
            ["met" if c["end_to_end"] >= 6500 else "MISSED" for c in cols],
        ),
    ]
    if len(cols) > 1:
        base = cols[0]
        for name, key in (
            ("speed-up, end to end", "end_to_end"),
            ("speed-up, rollouts", "rollout"),
            ("speed-up, raw physics", "physics"),
        ):
            if key == "rollout":  # seconds: smaller is faster
                rows.append((name, [f"{base[key] / c[key]:.2f}x" for c in cols]))
            else:
                rows.append((name, [f"{c[key] / base[key]:.2f}x" for c in cols]))
    width = max(len(name) for name, _ in rows)
    print(
        f"{args.algo} on {args.env}, {int(args.total_steps):,} step budget, PPOConfig defaults"
        + (f", best of {args.repeats} rounds" if args.repeats > 1 else "")
    )
    for name, values in rows:
        print(f"{name.ljust(width)}  " + "  ".join(f"{v:>12}" for v in values))


if __name__ == "__main__":
    main()
