"""Which tasks PG-Meta-MORL's Algorithm 4 picks each iteration, beside the meta-policy's F.

Usage::

    python benchmarks/task_selection.py [--seed 0] [pgmm train options ...]

Runs ``pgmm train`` (by default the main job: PG-Meta-MORL on mo-HalfCheetah-v2 with the
default budget) with :meth:`PGMetaMORL._select_tasks` wrapped, and prints one line per
iteration: whether the selection fell back to evenly spread preferences (no candidate
predicted to improve the archive), the first objective's weight of each selected task, the
meta-policy's objectives F the prediction started from, and the archive's hypervolume and
best first objective. It then counts the iterations whose tasks include the first objective's
unit preference. Diagnostics of the standing-still phase on HalfCheetah (README, Results).
"""

from __future__ import annotations

import argparse
import tempfile
from typing import Any

import numpy as np

import mo_metrics
from pgmm.algorithms import pg_meta_morl
from pgmm.cli import main as pgmm_main


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    args, train_options = parser.parse_known_args()
    log: list[dict[str, Any]] = []
    select = pg_meta_morl.PGMetaMORL._select_tasks

    def logged(self: pg_meta_morl.PGMetaMORL, base: np.ndarray) -> np.ndarray:
        tasks = select(self, base)
        spread = mo_metrics.uniform_weights(self.bench.reward_dim, self.num_tasks)
        log.append(
            {
                "iteration": self.iteration,
                "fallback": tasks.shape == spread.shape and bool(np.allclose(tasks, spread)),
                "first_weights": tasks[:, 0].round(3).tolist(),
                "meta_F": base.round(1).tolist(),
                "hv": float(self.archive.hypervolume()),
                "best_first": float(self.archive.objectives[:, 0].max()),
            }
        )
        return tasks

    pg_meta_morl.PGMetaMORL._select_tasks = logged  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory() as out:
        argv = ["train", "--seed", str(args.seed), "--out", out, "--quiet", *train_options]
        code = pgmm_main(argv)
    for row in log:
        print(
            f"{row['iteration']:>3} {'even spread' if row['fallback'] else 'predicted  '} "
            f"first weights {row['first_weights']} meta F {row['meta_F']} "
            f"H {row['hv']:.3g} best first objective {row['best_first']:.0f}"
        )
    unit = sum(1.0 in row["first_weights"] for row in log)
    fallbacks = sum(row["fallback"] for row in log)
    print(
        f"{len(log)} selections: {unit} include the unit preference of the first objective, "
        f"{fallbacks} fell back to evenly spread preferences"
    )
    raise SystemExit(code)


if __name__ == "__main__":
    main()
