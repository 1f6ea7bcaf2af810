"""morl-baselines' PGMORL beside ``pgmm train --algo pgmorl`` and ``--algo pg-meta-morl``.

Usage::

    python -m venv /work/peers-venv      # once: morl-baselines lives in its own venv
    /work/peers-venv/bin/pip install -c constraints.txt -r benchmarks/requirements-peers.txt
    nice python benchmarks/peers.py [--env mo-HalfCheetah-v2] [--total-steps 196608] [--seed 0]
        [--peers-python /work/peers-venv/bin/python] [--out peers-out]

One run of each, one after another, on the same env id of ours and the same learning-step
budget. Each uses its own PPO, wrappers and settings: morl-baselines' PGMORL its defaults
(``benchmarks/_peers_morl_baselines.py`` says how, and how its schedule is scaled to the
budget); pgmm the PGMORL protocol of ``--preset paper`` (8192 steps per policy per PPO
iteration, 6 policies, 10 epochs of 32 minibatches), with PGMORL's warm-up and update stages
scaled to the budget in the same 80/20 split of the same number of iterations. Every process
uses one torch thread.

The table: wall time of each training process (interpreter start to the end of training,
evaluation during training included), learning steps per second of that wall time, and the
hypervolume of each final archive re-measured the same way for all three: deterministic
episodes (the Gaussian's mean), raw undiscounted returns, each policy's frozen observation
statistics (``pgmm eval``'s :func:`pgmm.adaptation.evaluate_run` for pgmm; for morl-baselines
the moments of its training env's NormalizeObservation wrappers). H takes the non-dominated
re-measured vectors with no negative entry, reference point the origin (PGMORL's convention).
morl-baselines' own archive values are discounted returns of its training-time evaluation, in
other units; the JSON keeps them, the table does not compare them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import mo_metrics
from pgmm.adaptation import evaluate_run
from pgmm.runs import RunFolder

ROOT = Path(__file__).resolve().parents[1]
POPULATION, STEPS_PER_ITERATION = 6, 4 * 2048  # PGMORL: 6 policies, 4 env copies x 2048 steps


def schedule(total_steps: int) -> tuple[int, int]:
    """(warm-up, evolutionary) iterations of the whole population that fit in the budget."""
    iterations = total_steps // (POPULATION * STEPS_PER_ITERATION)
    if iterations < 2:
        raise SystemExit(
            f"--total-steps: expected at least {2 * POPULATION * STEPS_PER_ITERATION} "
            f"(two PGMORL iterations of 6 policies), got {total_steps}"
        )
    warmup = min(iterations - 1, max(1, round(0.8 * iterations)))
    return warmup, iterations - warmup


def hypervolume(points: list[list[float]]) -> tuple[float, int]:
    """H of the non-dominated vectors with no negative entry (reference: origin), and their count."""
    arr = np.asarray(points, dtype=np.float64).reshape(len(points), -1)
    arr = arr[np.all(arr >= 0, axis=1)]
    if len(arr) == 0:
        return 0.0, 0
    front = mo_metrics.pareto_front(arr)
    return float(mo_metrics.hypervolume(front, np.zeros(arr.shape[1]))), len(front)


def _timed(cmd: list[str], log: Path, env: dict[str, str] | None = None) -> float:
    started = time.perf_counter()
    with log.open("w", encoding="utf-8") as f:
        subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env, check=True)
    return time.perf_counter() - started


def run_morl_baselines(args: argparse.Namespace, out: Path) -> dict:
    result = out / "morl-baselines.json"
    env = dict(os.environ)
    sources = [ROOT / "packages" / p / "src" for p in ("mo-metrics", "mo-mujoco-envs")]
    env["PYTHONPATH"] = os.pathsep.join(str(s) for s in sources)
    env["OMP_NUM_THREADS"] = "1"
    cmd = [
        args.peers_python,
        str(ROOT / "benchmarks" / "_peers_morl_baselines.py"),
        "--env", args.env,
        "--total-steps", str(args.total_steps),
        "--seed", str(args.seed),
        "--episodes", str(args.episodes),
        "--out", str(result),
    ]  # flags beside their values  # fmt: skip
    _timed(cmd, out / "morl-baselines.log", env)
    record = json.loads(result.read_text(encoding="utf-8"))
    record["hypervolume"], record["front_size"] = hypervolume(record["objectives"])
    return record


def run_pgmm(args: argparse.Namespace, out: Path, algo: str) -> dict:
    folder = out / f"pgmm-{algo}"
    if folder.exists():
        raise SystemExit(f"--out: {folder} exists; choose a fresh --out")
    cmd = [
        sys.executable, "-m", "pgmm", "train", "--algo", algo, "--preset", "paper",
        "--env", args.env, "--total-steps", str(args.total_steps), "--seed", str(args.seed),
        "--out", str(folder), "--quiet", "--no-tensorboard",
    ]  # flags beside their values  # fmt: skip
    if algo == "pgmorl":
        warmup, evolutionary = schedule(args.total_steps)
        cmd += ["--warmup-steps", str(warmup * STEPS_PER_ITERATION)]
        cmd += ["--update-steps", str(evolutionary * STEPS_PER_ITERATION)]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    wall = _timed(cmd, out / f"pgmm-{algo}.log", env)
    run = RunFolder.open(folder)
    steps = int(run.load_metrics()[-1]["learning_steps"])
    archive = evaluate_run(run, episodes=args.episodes, seed=args.seed)
    objectives = archive.objectives.tolist()
    h, size = hypervolume(objectives)
    return {
        "implementation": "pgmm",
        "algorithm": {"pgmorl": "PGMORL", "pg-meta-morl": "PG-Meta-MORL"}[algo],
        "learning_steps": steps,
        "wall_seconds": wall,
        "objectives": objectives,
        "hypervolume": h,
        "front_size": size,
    }


def table(records: list[dict]) -> str:
    base = records[0]["learning_steps"] / records[0]["wall_seconds"]
    lines = [
        "| implementation | algorithm | learning steps | wall time | learning steps/s "
        "| speed vs morl-baselines | policies on the re-measured front | H (re-measured) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        rate = r["learning_steps"] / r["wall_seconds"]
        lines.append(
            f"| {r['implementation']} | {r['algorithm']} | {r['learning_steps']:,} | "
            f"{r['wall_seconds']:.0f} s | {rate:,.0f} | {rate / base:.2f}x | "
            f"{r['front_size']} | {r['hypervolume']:.4g} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-HalfCheetah-v2")
    parser.add_argument("--total-steps", type=int, default=196_608)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=1, help="re-measurement episodes")
    parser.add_argument("--peers-python", default="/work/peers-venv/bin/python")
    parser.add_argument("--out", type=Path, default=Path("peers-out"))
    args = parser.parse_args()
    if not Path(args.peers_python).is_file():
        raise SystemExit(
            f"--peers-python: {args.peers_python} does not exist; make the venv as the usage says"
        )
    schedule(args.total_steps)  # refuse a too-small budget before any work
    args.out.mkdir(parents=True, exist_ok=True)
    records = [run_morl_baselines(args, args.out)]
    print(f"morl-baselines done in {records[0]['wall_seconds']:.0f} s", flush=True)
    for algo in ("pgmorl", "pg-meta-morl"):
        records.append(run_pgmm(args, args.out, algo))
        print(f"pgmm {algo} done in {records[-1]['wall_seconds']:.0f} s", flush=True)
    (args.out / "peers.json").write_text(json.dumps(records, indent=1) + "\n", encoding="utf-8")
    warmup, evolutionary = schedule(args.total_steps)
    print(
        f"\n{args.env}, seed {args.seed}, budget {args.total_steps:,} learning steps "
        f"(PGMORL schedule: {warmup} warm-up + {evolutionary} evolutionary iterations of 6 "
        f"policies x 8192 steps); {platform.machine()}, {os.cpu_count()} CPUs, "
        f"{time.strftime('%Y-%m-%d')}\n"
    )
    print(table(records))
    if not math.isfinite(records[0]["hypervolume"]):
        raise SystemExit("morl-baselines: non-finite hypervolume")


if __name__ == "__main__":
    main()
