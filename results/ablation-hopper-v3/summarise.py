"""The Hopper-v3 ablation's table (markdown on stdout), from the run folders' own files.

    python results/ablation-hopper-v3/summarise.py > results/ablation-hopper-v3/table.md

Per variant and seed: the final archive's hypervolume (metrics.csv, objective vectors with a
negative entry left out, as in Table I), the first iteration whose hypervolume exceeds twice
that of a standing robot (the archive's way out of the trivial corner; a Hopper standing still
for its 500 steps scores (500, 245, 2500) in (run, jump, energy), H = 3.06e8) with the learning
steps by then, and the archive's best run and jump objectives. The full method's runs are the
campaign's.
"""

from __future__ import annotations

import csv
import json
import statistics
from pathlib import Path

HERE = Path(__file__).resolve().parent
CAMPAIGN = HERE.parent / "campaign" / "runs" / "mo-Hopper-v3" / "pg-meta-morl"
VARIANTS = {
    "PG-Meta-MORL (campaign)": CAMPAIGN,
    "without Algorithm 3": HERE / "runs" / "no-augment",
    "random tasks instead of Algorithm 4": HERE / "runs" / "random-tasks",
    "without both (Meta-MORL's meta phase)": HERE / "runs" / "neither",
}
STANDING_H = 500.0 * 245.0 * 2500.0
SEEDS = (0, 1, 2)


def summarise_run(folder: Path) -> dict[str, float] | None:
    metrics_file, archive_file = folder / "metrics.csv", folder / "archive.json"
    finished = (folder / "done").exists() or (folder / "done.json").exists()  # run.sh, bench
    if not finished:
        return None
    with metrics_file.open() as f:
        rows = list(csv.DictReader(f))
    leaves = next((r for r in rows if float(r["hypervolume"]) > 2 * STANDING_H), None)
    entries = json.loads(archive_file.read_text())["entries"]
    objectives = [e["objectives"] for e in entries]
    return {
        "iterations": float(rows[-1]["iteration"]),
        "hypervolume": float(rows[-1]["hypervolume"]),
        "leaves": float("nan") if leaves is None else float(leaves["iteration"]),
        "leaves_steps": float("nan") if leaves is None else float(leaves["learning_steps"]),
        "best_run": max(o[0] for o in objectives),
        "best_jump": max(o[1] for o in objectives),
    }


def _cell(values: list[float], fmt: str) -> str:
    return ", ".join("never" if v != v else format(v, fmt) for v in values)


def main() -> None:
    print(
        "mo-Hopper-v3, PG-Meta-MORL ablation, `--preset campaign` (1M learning steps), seeds "
        f"{', '.join(map(str, SEEDS))}; H ×10^9, mean ± std (population, as Table I), then "
        "per seed\n"
    )
    print(
        "| variant | H (×10^9) | H per seed | leaves the corner at iteration (learning steps) "
        "| best run objective | best jump objective |"
    )
    print("|---|---|---|---|---|---|")
    for name, folder in VARIANTS.items():
        runs = [summarise_run(folder / f"s{seed}") for seed in SEEDS]
        done = [r for r in runs if r is not None]
        if not done:
            print(f"| {name} | no finished run yet | | | | |")
            continue
        h = [r["hypervolume"] / 1e9 for r in done]
        spread = statistics.pstdev(h)  # as Table I (numpy's std)
        leaves = ", ".join(
            "never"
            if r["leaves"] != r["leaves"]
            else f"{r['leaves']:.0f} ({r['leaves_steps'] / 1e3:.0f}k)"
            for r in done
        )
        missing = "" if len(done) == len(SEEDS) else f" ({len(done)} of {len(SEEDS)} seeds)"
        print(
            f"| {name}{missing} | {statistics.mean(h):.2f} ± {spread:.2f} | {_cell(h, '.2f')} "
            f"| {leaves} | {_cell([r['best_run'] for r in done], '.0f')} "
            f"| {_cell([r['best_jump'] for r in done], '.0f')} |"
        )


if __name__ == "__main__":
    main()
