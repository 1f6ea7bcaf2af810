"""Which tuples of the buffer R should PG-Meta-MORL's improvement model Δ be fitted on?

Algorithms 2-3 store two kinds of tuples in R: n adaptations from the meta-policy,
(ω_i, F(π_θ), F(π_θi)), and n·M Algorithm-3 steps from the adapted policies,
(ω_j, F(π_θi), F(π_θij)). Task selection predicts the first kind. This script trains
PG-Meta-MORL with ``prediction_data='all'`` and ``'adaptation'`` on two environments with three
seeds (100-102: not the seeds any reported result uses) under the campaign protocol at a reduced
budget, and prints the final hypervolume and sparsity of each, mean ± std over the seeds.

    python benchmarks/r_buffer.py --out bench/r_buffer [--total-steps 300000] [--jobs 2]

Resumable: finished runs are skipped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from pgmm.bench import DONE_FILE, make_plan, run_grid
from pgmm.config import PGMetaMORLConfig

ENVS = ("mo-HalfCheetah-v2", "mo-Hopper-v2")
SEEDS = (100, 101, 102)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--total-steps", type=int, default=300_000)
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    rows = []
    for data in ("all", "adaptation"):
        plan = make_plan(
            preset="campaign",
            envs=ENVS,
            algos=["pg-meta-morl"],
            total_steps=args.total_steps,
            algorithm_configs={"pg-meta-morl": PGMetaMORLConfig(prediction_data=data)},
        )
        plan = dataclasses.replace(plan, seeds=SEEDS)
        out = args.out / data
        run_grid(plan, out, jobs=args.jobs)
        for env in ENVS:
            summaries = [
                json.loads((plan.run_dir(out, env, "pg-meta-morl", s) / DONE_FILE).read_text())
                for s in SEEDS
            ]
            hv = np.array([s["hypervolume"] for s in summaries])
            sp = np.array([s["sparsity"] for s in summaries])
            rows.append((env, data, hv, sp))
    print(f"PG-Meta-MORL, {args.total_steps:,} learning steps, seeds {SEEDS}, campaign protocol")
    print("| Environment | fitted on | H | S |")
    print("|---|---|---|---|")
    for env, data, hv, sp in rows:
        print(
            f"| {env} | {data} | {hv.mean():.4g} ± {hv.std():.2g} | {sp.mean():.4g} ± {sp.std():.2g} |"
        )


if __name__ == "__main__":
    main()
