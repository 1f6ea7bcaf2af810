"""The main job as a newcomer runs it: `pgmm train` with no options, over several seeds.

Usage::

    python benchmarks/main_job.py [--seeds 0 1 2 3 4] [--out DIR] [--pgmm .venv/bin/pgmm]

Each seed runs ``pgmm train --seed S --out DIR/sS`` (nothing else: the defaults are what is
measured) one after another in its own process, timed from launch to exit. Printed per seed:
the wall time, the hypervolume after the first iteration and at the end and their ratio, the
number of policies on the final front and the range of each objective across it (the spread of
the objective values, not of the preferences, shows the trade-off). The checks of issue 11 are
printed beside the table: every run within 3 minutes, final H >= 1.5x the first iteration's, at
least 5 front policies, and each objective spanning at least a tenth of its largest value.
Exits 1 when a check fails. A seed whose run this script finished before in DIR (its wall
time is in ``DIR/sS/main_job.json``) is read, not rerun.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]
LIMIT_SECONDS = 180.0
MIN_HV_RATIO = 1.5
MIN_FRONT = 5
MIN_SPAN = 0.1


def front_objectives(run: Path) -> np.ndarray:
    """The objective vectors of the final archive: the front `pgmm train` prints."""
    from mo_metrics import pareto_front

    entries = json.loads((run / "archive.json").read_text())["entries"]
    points = np.array([e["objectives"] for e in entries], dtype=float)
    return pareto_front(points) if len(points) else points


def summarize(run: Path, wall: float) -> dict[str, object]:
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    first, last = float(rows[0]["hypervolume"]), float(rows[-1]["hypervolume"])
    front = front_objectives(run)
    span = front.max(axis=0) - front.min(axis=0) if len(front) else np.zeros(0)
    scale = np.abs(front).max(axis=0) if len(front) else np.zeros(0)
    return {
        "wall": wall,
        "first": first,
        "final": last,
        "ratio": last / first if first > 0 else float("inf"),
        "front": len(front),
        "span": span,
        "relative_span": span / np.where(scale > 0, scale, 1.0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--out", type=Path, default=HERE / "bench" / "main_job")
    parser.add_argument("--pgmm", default=str(Path(sys.executable).with_name("pgmm")))
    args = parser.parse_args()
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    results = {}
    for seed in args.seeds:
        run = args.out / f"s{seed}"
        timing = run / "main_job.json"
        if timing.exists():
            results[seed] = summarize(run, json.loads(timing.read_text())["wall_seconds"])
            continue
        if run.exists():
            sys.exit(f"--out: {run} holds an unfinished run; remove it or choose another --out")
        started = time.perf_counter()
        subprocess.run(
            [args.pgmm, "train", "--seed", str(seed), "--out", str(run), "--quiet"],
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - started
        timing.write_text(
            json.dumps({"wall_seconds": wall, "command": f"pgmm train --seed {seed}"})
        )
        results[seed] = summarize(run, wall)

    print("seed  wall s   H first iter   H final   ratio  front  objective ranges across the front")
    failures = []
    for seed, r in results.items():
        spans = "  ".join(f"{s:,.0f}" for s in r["span"])
        print(
            f"{seed:>4}  {r['wall']:>6.0f}  {r['first']:>12.4g}  {r['final']:>8.4g}"
            f"  {r['ratio']:>5.2f}  {r['front']:>5}  {spans}"
        )
        if r["wall"] > LIMIT_SECONDS:
            failures.append(f"seed {seed}: {r['wall']:.0f} s > {LIMIT_SECONDS:.0f} s")
        if r["ratio"] < MIN_HV_RATIO:
            failures.append(f"seed {seed}: H ratio {r['ratio']:.2f} < {MIN_HV_RATIO}")
        if r["front"] < MIN_FRONT:
            failures.append(f"seed {seed}: {r['front']} front policies < {MIN_FRONT}")
        if len(r["relative_span"]) and r["relative_span"].min() < MIN_SPAN:
            failures.append(
                f"seed {seed}: an objective spans < {MIN_SPAN:.0%} of its largest value"
            )
    print(
        f"checks: wall <= {LIMIT_SECONDS:.0f} s, H final >= {MIN_HV_RATIO}x first iteration, "
        f">= {MIN_FRONT} front policies, every objective spans >= {MIN_SPAN:.0%} of its largest value"
    )
    print("all passed" if not failures else "FAILED: " + "; ".join(failures))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
