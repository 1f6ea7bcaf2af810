"""Same seed, same archive: short training runs of two source trees compared bit for bit.

A speed-up that only reorders work must leave every run unchanged. This script trains the same
short runs with the sources of this checkout and with those of another checkout (e.g. the
commit before the speed-up, made with ``git worktree add /tmp/before <commit>``), each in its
own process through ``python -m pgmm train``, and compares the run folders: every archived
policy's objective vector, preference, step and origin (``archive.json``), every tensor of
``policies.pt`` (the meta-policy and the archived policies' weights and normaliser moments),
and the learning and evaluation steps of every iteration (``metrics.csv``).

Usage::

    git worktree add /tmp/before 4e3b321
    python benchmarks/same_archive.py --before /tmp/before [--envs mo-HalfCheetah-v2,mo-Hopper-v2]
        [--algos pg-meta-morl,ra,moead,meta-morl,pgmorl,nsga2] [--total-steps 60000] [--seed 0]

Prints one row per (env, algo) and exits 1 if any run differs. Humanoid is the one environment
whose runs are expected to differ from commits before issue 8's fix: its actions now reach the
env unclipped, as in PGMORL.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parents[1]
PACKAGES = ("mo-metrics", "mo-mujoco-envs", "pgmm-algo")


def train(tree: Path, env_id: str, algo: str, steps: int, seed: int, out: Path) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(str(tree / "packages" / p / "src") for p in PACKAGES)
    env.setdefault("MUJOCO_GL", "egl")
    command = [sys.executable, "-m", "pgmm", "train", "--env", env_id, "--algo", algo]
    command += ["--total-steps", str(steps), "--seed", str(seed), "--out", str(out), "--quiet"]
    subprocess.run(command, env=env, check=True, capture_output=True, text=True)


def differences(a: Path, b: Path) -> list[str]:
    """What differs between two run folders (empty if nothing does)."""
    found = []
    archives = [json.loads((run / "archive.json").read_text()) for run in (a, b)]
    entries = [archive["entries"] for archive in archives]
    if len(entries[0]) != len(entries[1]):
        found.append(f"archive size {len(entries[0])} vs {len(entries[1])}")
    else:
        keys = ("objectives", "preference", "step", "iteration", "origin")
        for i, (x, y) in enumerate(zip(*entries, strict=True)):
            for key in keys:
                if x[key] != y[key]:
                    found.append(f"entry {i} {key}")
    policies = [torch.load(run / "policies.pt", weights_only=True) for run in (a, b)]
    flat = [dict(_tensors(p)) for p in policies]
    if flat[0].keys() != flat[1].keys():
        found.append("policies.pt keys")
    else:
        found += [f"policies.pt {k}" for k in flat[0] if not torch.equal(flat[0][k], flat[1][k])]
    steps = [_steps(run) for run in (a, b)]
    if steps[0] != steps[1]:
        found.append("metrics.csv learning/evaluation steps")
    return found


def _tensors(obj, prefix=""):
    if isinstance(obj, torch.Tensor):
        yield prefix, obj
    elif isinstance(obj, dict):
        for key, value in obj.items():
            yield from _tensors(value, f"{prefix}/{key}")
    elif isinstance(obj, list | tuple):
        for i, value in enumerate(obj):
            yield from _tensors(value, f"{prefix}/{i}")


def _steps(run: Path) -> list[tuple[str, str]]:
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    columns = [c for c in ("learning_steps", "eval_steps") if rows and c in rows[0]]
    return [tuple(row[c] for c in columns) for row in rows]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="checkout to compare with")
    parser.add_argument("--envs", default="mo-HalfCheetah-v2,mo-Hopper-v2")
    parser.add_argument("--algos", default="pg-meta-morl,ra,moead,meta-morl,pgmorl,nsga2")
    parser.add_argument("--total-steps", type=int, default=60_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    failed = False
    print(f"same seed ({args.seed}), {args.total_steps:,} steps: {args.before} vs {HERE}")
    print(f"{'env':<20} {'algo':<14} {'archive':>7}  result")
    with tempfile.TemporaryDirectory() as tmp:
        for env_id in args.envs.split(","):
            for algo in args.algos.split(","):
                runs = [Path(tmp) / f"{env_id}-{algo}-{i}" for i in (0, 1)]
                for tree, out in zip((args.before, HERE), runs, strict=True):
                    train(tree, env_id, algo, args.total_steps, args.seed, out)
                found = differences(*runs)
                size = len(json.loads((runs[1] / "archive.json").read_text())["entries"])
                result = "identical" if not found else "DIFFERENT: " + "; ".join(found[:5])
                failed |= bool(found)
                print(f"{env_id:<20} {algo:<14} {size:>7}  {result}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
