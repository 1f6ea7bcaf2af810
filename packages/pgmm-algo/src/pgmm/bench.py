"""``pgmm bench``: rerun the paper's comparisons (Table I, Fig. 4, Fig. 5) with one command.

A benchmark is the grid environments × algorithms × seeds, every run with the same PPO core, the
same evaluation and the same step accounting. Each run lives in ``OUT/runs/<env>/<algo>/s<seed>``;
a finished run leaves ``done.json`` there and is skipped by the next ``pgmm bench`` on the same
``OUT`` (an unfinished one is resumed from its checkpoint), so an interrupted benchmark continues
where it stopped. The grid is planned (:func:`grid_runs`), handed to an executor
(:mod:`pgmm.executors`: ``--jobs`` parallel processes on this machine, or ``--backend ray``,
one Ray task per run on a cluster, :mod:`pgmm.ray_backend`), and the table and figures are
built from the folders the runs leave, whichever executor ran them.

Outputs:

* ``table.md`` / ``table.csv``: mean and standard deviation over seeds of the hypervolume H and
  the sparsity S of each algorithm's final Pareto archive, per environment, with each
  algorithm's rank per row (1 is best: largest H, smallest S; ties share the average rank) and
  the average rank per metric, laid out like Table I of the paper.
* ``fronts_<env>.png`` (Fig. 4): the non-dominated objective vectors of each algorithm (the union
  of its seeds' archives, filtered), one colour per algorithm.
* with ``--adaptation``, ``adaptation_<env>.png``, ``.md`` and ``.json`` (Fig. 5): hypervolume of
  the policies adapted to 30 random new preferences over the adaptation iterations, starting
  from each seed's PG-Meta-MORL meta-policy versus from a random policy; mean ± std over seeds.
  The paper shows it for Ant and Humanoid (a preset's ``adaptation_envs``).

As in PGMORL, H uses the origin as reference point and objective vectors with a negative entry
are left out of the front H and S are computed on; the table's header says so.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, TypeVar

import numpy as np

import mo_metrics
from pgmm import plotting, protocol
from pgmm.algorithms import algorithm, algorithm_label
from pgmm.config import AlgorithmConfig, config_to_dict
from pgmm.envs import available_cpus, env_dims
from pgmm.executors import DONE_FILE, GridError, GridProgress, GridRun, recorded_steps, run_local
from pgmm.runs import POLICIES_FILE, RunFolder, atomic_write_text
from pgmm.settings import Settings, settings_from_tables

ADAPTATION_FILE = "adaptation.json"  # a pg-meta-morl run's Fig. 5 curves, once computed

BACKENDS = ("local", "ray")

RAY_THREADS = 1
"""CPUs (physics threads) a Ray task asks for without ``--threads``: one, so that a node of C
CPUs trains C runs at once. A second physics thread made a run at most a few percent faster
here, and HalfCheetah slower (see the README), while it halves the runs a node holds."""


@dataclass(frozen=True)
class BenchPlan:
    """The grid of one benchmark and how each of its runs is set up.

    A run's settings are, from lowest to highest priority: the config defaults, the preset's
    values for its (env, algorithm) (:meth:`pgmm.protocol.Preset.values`), the algorithm's entry
    in ``algorithm_configs`` and the explicit ``overrides``.
    """

    envs: tuple[str, ...]
    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    preset: str | None = None
    overrides: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    """Config values by section (``run``, ``ppo``, ``algorithm``) set for every run."""
    algorithm_configs: dict[str, AlgorithmConfig] = dataclasses.field(default_factory=dict)
    """Config object per algorithm name; an algorithm not listed runs with its defaults."""
    adaptation_envs: tuple[str, ...] = ()
    """Envs of Fig. 5 (``--adaptation``); empty: every env of the grid."""
    adaptation_preferences: int = 30
    adaptation_iterations: int = 15

    def run_dir(self, out: Path, env: str, algo: str, seed: int) -> Path:
        return out / "runs" / env / algo / f"s{seed}"

    def settings(self, env: str, algo: str, seed: int) -> Settings:
        """The resolved settings of one run of the grid."""
        layers = []
        if self.preset is not None:
            layers.append(protocol.preset(self.preset).values(env, algo))
        if algo in self.algorithm_configs:
            layers.append({"algorithm": config_to_dict(self.algorithm_configs[algo])})
        layers.append(self.overrides)
        layers.append({"run": {"env_id": env, "seed": seed}})
        return settings_from_tables(algo, protocol.merge_tables(*layers)).resolved()

    def figure_envs(self) -> tuple[str, ...]:
        return tuple(e for e in self.envs if e in self.adaptation_envs) or self.envs


def make_plan(
    *,
    preset: str | None = None,
    envs: Sequence[str] | None = None,
    algos: Sequence[str] | None = None,
    seeds: int | None = None,
    total_steps: int | None = None,
    ppo_overrides: dict[str, Any] | None = None,
    run_overrides: dict[str, Any] | None = None,
    algorithm_configs: dict[str, Any] | None = None,
    adaptation_preferences: int | None = None,
    adaptation_iterations: int | None = None,
) -> BenchPlan:
    """Resolve a preset and explicit options (which win) into a :class:`BenchPlan`."""
    base = protocol.preset(preset) if preset is not None else None
    env_list = tuple(envs) if envs else (base.envs if base else ("mo-HalfCheetah-v2",))
    algo_list = tuple(algos) if algos else (base.algos if base else protocol.TABLE_I_ALGOS)
    for algo in algo_list:
        algorithm(algo, argument="algos")
    from pgmm.envs import check_env_id

    for env in env_list:
        check_env_id(env, argument="envs")
    n_seeds = seeds if seeds is not None else (base.seeds if base else 5)
    if n_seeds <= 0:
        raise ValueError(f"seeds: expected a positive number, got {n_seeds}")
    run = dict(run_overrides or {})
    if total_steps is not None:
        if total_steps <= 0:
            raise ValueError(f"total_steps: expected a positive number, got {total_steps}")
        run["total_steps"] = int(total_steps)
    elif base is None:
        raise ValueError("total_steps: required without a preset")
    plan = BenchPlan(
        envs=env_list,
        algos=algo_list,
        seeds=tuple(range(n_seeds)),
        preset=preset,
        overrides={"run": run, "ppo": dict(ppo_overrides or {})},
        algorithm_configs=dict(algorithm_configs or {}),
        adaptation_envs=base.adaptation_envs if base else (),
        adaptation_preferences=adaptation_preferences
        or (base.adaptation_preferences if base else 30),
        adaptation_iterations=adaptation_iterations or (base.adaptation_iterations if base else 15),
    )
    for env in env_list:  # fail now, not hours into the grid
        for algo in algo_list:
            plan.settings(env, algo, 0)
    return plan


def _comparable(record: dict[str, Any]) -> dict[str, Any]:
    """A run's settings without the physics threads, which do not change its results."""
    record = json.loads(json.dumps(record))
    record.get("run", {}).pop("threads", None)
    return record


def grid_runs(
    plan: BenchPlan, out: Path, *, threads: int | None = None
) -> tuple[list[GridRun], list[GridRun]]:
    """The grid's runs as ``(finished, to_run)``; refuses a folder holding other settings."""
    finished: list[GridRun] = []
    todo: list[GridRun] = []
    for env in plan.envs:
        for algo in plan.algos:
            for seed in plan.seeds:
                folder = plan.run_dir(out, env, algo, seed)
                settings = plan.settings(env, algo, seed)
                settings = dataclasses.replace(
                    settings, run=dataclasses.replace(settings.run, threads=threads)
                )
                record = settings.to_dict()
                done_steps = 0
                if (folder / "config.json").exists():
                    stored = RunFolder.open(folder).config()
                    if _comparable(stored) != _comparable(record):
                        raise ValueError(
                            f"out: {folder} holds a run with other settings than this "
                            "benchmark's; use another --out (or delete that folder)"
                        )
                    done_steps = recorded_steps(folder)
                run = GridRun(
                    env=env,
                    algo=algo,
                    seed=seed,
                    record=record,
                    rel=folder.relative_to(out).as_posix(),
                    budget=settings.run.total_steps,
                    threads=threads,
                    done_steps=done_steps,
                )
                (finished if (folder / DONE_FILE).exists() else todo).append(run)
    return finished, todo


def grid_summary(plan: BenchPlan, out: Path) -> str:
    """What the grid will do: its runs, their learning-step budgets, what is left to run."""
    finished, todo = grid_runs(plan, Path(out))
    runs = finished + todo
    total = sum(run.budget for run in runs)
    budgets: dict[str, set[int]] = {}
    for run in runs:
        budgets.setdefault(run.env, set()).add(run.budget)
    per_env = ", ".join(
        f"{env} {min(b):,}" + (f" to {max(b):,}" if len(b) > 1 else "")
        for env, b in budgets.items()
    )
    left = sum(max(0, run.budget - run.done_steps) for run in todo)
    resumed = sum(1 for run in todo if run.done_steps)
    return (
        f"grid: {len(runs)} runs ({len(plan.envs)} environments x {len(plan.algos)} algorithms "
        f"x {len(plan.seeds)} seeds), {total:,} learning steps in all (per run: {per_env})\n"
        f"{len(finished)} finished, {len(todo)} to run ({resumed} resume from a checkpoint), "
        f"{left:,} learning steps left"
    )


def run_grid(
    plan: BenchPlan,
    out: Path,
    *,
    jobs: int = 1,
    backend: str = "local",
    address: str | None = None,
    threads: int | None = None,
    max_retries: int = 3,
    sync_seconds: float = 30.0,
    log: Any = print,
    progress_stream: TextIO | bool = True,
) -> list[Path]:
    """Run every unfinished run of the grid; returns the folders that were (re)run.

    ``backend='local'`` trains in this process (``jobs=1``) or a pool of ``jobs`` processes,
    each with ``threads`` physics threads (default: this machine's CPUs shared among the jobs).
    ``backend='ray'`` makes every run a Ray task asking for ``threads`` CPUs (default
    :data:`RAY_THREADS`) on the cluster at ``address`` (see :mod:`pgmm.ray_backend`). Raises
    :class:`~pgmm.executors.GridError` after the other runs finish if some run failed.
    ``progress_stream`` gets the grid's status line (``True``: standard error; ``False``: none).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {list(BACKENDS)}, got {backend!r}")
    if jobs <= 0:
        raise ValueError(f"jobs: expected a positive number, got {jobs}")
    if threads is not None and threads <= 0:
        raise ValueError(f"threads: expected a positive number, got {threads}")
    if backend == "local" and address is not None:
        raise ValueError("address: only with the 'ray' backend")
    if backend == "ray" and jobs != 1:
        raise ValueError("jobs: only with the 'local' backend (Ray runs as many as fit)")
    if threads is None:
        threads = RAY_THREADS if backend == "ray" else _local_threads(jobs)
    if backend == "ray":
        from pgmm.ray_backend import require_ray

        require_ray()  # before any work: the install hint, not a traceback
    finished, todo = grid_runs(plan, out, threads=threads)
    for run in finished:
        log(f"skip (finished): {plan.run_dir(out, run.env, run.algo, run.seed)}")
    stream = sys.stderr if progress_stream is True else (progress_stream or None)
    progress = GridProgress(todo, finished=len(finished), log=log, stream=stream)
    try:
        if backend == "ray":
            from pgmm.ray_backend import run_ray

            run_ray(
                todo,
                out,
                progress,
                address=address,
                max_retries=max_retries,
                sync_seconds=sync_seconds,
            )
        else:
            run_local(todo, out, progress, jobs=jobs)
    finally:
        progress.close()
    if progress.failures:
        details = "; ".join(f"{run.name}: {error}" for run, error in progress.failures)
        raise GridError(
            f"{len(progress.failures)} of {len(todo)} runs failed ({details}); the other runs "
            "are in the table, and the next `pgmm bench` retries the failed ones"
        )
    return [out / run.rel for run in todo]


def _local_threads(jobs: int) -> int | None:
    """One run: every CPU (``None``); a pool: the CPUs shared among its processes."""
    return None if jobs == 1 else max(1, available_cpus() // jobs)


# --- the table -----------------------------------------------------------------------------------


def average_ranks(values: Sequence[float], *, larger_is_better: bool) -> list[float]:
    """Rank 1 = best; tied values share the mean of the ranks they span.

    Examples
    --------
    >>> average_ranks([5.0, 7.0, 5.0, 1.0], larger_is_better=True)
    [2.5, 1.0, 2.5, 4.0]
    >>> average_ranks([0.2, 0.1], larger_is_better=False)
    [2.0, 1.0]
    """
    keys = [-v if larger_is_better else v for v in values]
    order = sorted(range(len(keys)), key=lambda i: keys[i])
    ranks = [0.0] * len(keys)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and keys[order[j + 1]] == keys[order[i]]:
            j += 1
        for t in range(i, j + 1):
            ranks[order[t]] = (i + j) / 2 + 1
        i = j + 1
    return ranks


@dataclass(frozen=True)
class CellStats:
    mean: float
    std: float
    runs: int


# What done.json records, by the metric name the table uses.
_SUMMARY_KEYS = {
    "H": "hypervolume",
    "S": "sparsity",
    "learning_steps": "learning_steps",
    "eval_steps": "eval_steps",
}


def collect_results(plan: BenchPlan, out: Path) -> dict[tuple[str, str, str], CellStats]:
    """(env, algo, metric) → mean/std over the finished seeds.

    metric is 'H', 'S', 'learning_steps' or 'eval_steps' (the interaction each run spent).
    """
    stats: dict[tuple[str, str, str], CellStats] = {}
    for env in plan.envs:
        for algo in plan.algos:
            values: dict[str, list[float]] = {metric: [] for metric in _SUMMARY_KEYS}
            for seed in plan.seeds:
                done = plan.run_dir(out, env, algo, seed) / DONE_FILE
                if done.exists():
                    summary = json.loads(done.read_text())
                    for metric, key in _SUMMARY_KEYS.items():
                        values[metric].append(float(summary[key]))
            for metric, vals in values.items():
                if vals:
                    stats[env, algo, metric] = CellStats(
                        float(np.mean(vals)), float(np.std(vals)), len(vals)
                    )
    return stats


def _exponent(values: Sequence[float]) -> int:
    finite = [abs(v) for v in values if math.isfinite(v) and v != 0]
    return math.floor(math.log10(max(finite))) if finite else 0


def build_table(
    plan: BenchPlan, stats: dict[tuple[str, str, str], CellStats]
) -> tuple[str, list[dict[str, Any]]]:
    """The Table I layout as Markdown, plus the same content as CSV rows."""
    labels = [algorithm_label(a) for a in plan.algos]
    lines = [
        "Hypervolume H (reference point: the origin) and sparsity S of the final Pareto archive; "
        "objective vectors with a negative entry are left out of the front (as PGMORL). "
        f"Mean ± std over {len(plan.seeds)} seed(s); (rank), 1 = best (largest H, smallest S).",
        "",
        "| Environment | Metric | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    csv_rows: list[dict[str, Any]] = []
    rank_sums = {metric: [0.0] * len(plan.algos) for metric in ("H", "S")}
    rows_per_metric = {"H": 0, "S": 0}
    for env in plan.envs:
        _steps_rows(plan, stats, env, lines, csv_rows)
        for metric in ("H", "S"):
            cells = _complete([stats.get((env, a, metric)) for a in plan.algos])
            if cells is None:
                lines.append(f"| {env} | {metric} | " + " | ".join("—" for _ in plan.algos) + " |")
                continue
            means = [c.mean for c in cells]
            ranks = average_ranks(means, larger_is_better=metric == "H")
            for i, r in enumerate(ranks):
                rank_sums[metric][i] += r
            rows_per_metric[metric] += 1
            exp = _exponent(means)
            scale = 10.0**exp
            best = min(ranks)
            text = []
            for c, r in zip(cells, ranks, strict=True):
                cell = f"{c.mean / scale:.2f} ± {c.std / scale:.2f} ({_rank_text(r)})"
                text.append(f"**{cell}**" if r == best else cell)
            lines.append(f"| {env} | {metric} (×10^{exp}) | " + " | ".join(text) + " |")
            for algo, c, r in zip(plan.algos, cells, ranks, strict=True):
                csv_rows.append(_csv_row(env, metric, algo, c, r))
    for metric in ("H", "S"):
        n = rows_per_metric[metric]
        if n:
            avg = [s / n for s in rank_sums[metric]]
            lines.append(
                f"| Average rank | {metric} | " + " | ".join(f"{a:.2f}" for a in avg) + " |"
            )
            for algo, a in zip(plan.algos, avg, strict=True):
                csv_rows.append(_csv_row("average", metric, algo, None, a))
    return "\n".join(lines) + "\n", csv_rows


def _steps_rows(
    plan: BenchPlan,
    stats: dict[tuple[str, str, str], CellStats],
    env: str,
    lines: list[str],
    csv_rows: list[dict[str, Any]],
) -> None:
    """The env's row of learning + evaluation steps per algorithm (mean over seeds), if known."""
    learning = _complete([stats.get((env, a, "learning_steps")) for a in plan.algos])
    evaluation = _complete([stats.get((env, a, "eval_steps")) for a in plan.algos])
    if learning is None or evaluation is None:
        return
    cells = [
        f"{lc.mean / 1e6:.2f} + {ec.mean / 1e6:.2f}"
        for lc, ec in zip(learning, evaluation, strict=True)
    ]
    lines.append(f"| {env} | steps: learning + evaluation (×10^6) | " + " | ".join(cells) + " |")
    for metric, cells_of in (("learning_steps", learning), ("eval_steps", evaluation)):
        for algo, c in zip(plan.algos, cells_of, strict=True):
            csv_rows.append(_csv_row(env, metric, algo, c, None))


T = TypeVar("T")


def _complete(cells: Sequence[T | None]) -> list[T] | None:
    """``cells`` as a list if none is missing (None), else None."""
    present = [c for c in cells if c is not None]
    return present if len(present) == len(cells) else None


def _csv_row(
    env: str, metric: str, algo: str, cell: CellStats | None, rank: float | None
) -> dict[str, Any]:
    """One row of table.csv; empty fields where a row has no such value."""
    return {
        "env": env,
        "metric": metric,
        "algo": algo,
        "mean": "" if cell is None else cell.mean,
        "std": "" if cell is None else cell.std,
        "runs": "" if cell is None else cell.runs,
        "rank": "" if rank is None else rank,
    }


def _rank_text(rank: float) -> str:
    return str(int(rank)) if float(rank).is_integer() else f"{rank:.1f}"


def paper_table_ranks() -> dict[str, tuple[list[float], list[float]]]:
    """Ranks of the four algorithms per environment of :data:`~pgmm.protocol.PAPER_TABLE_I`,
    in H (larger is better) and S (smaller is better)."""
    return {
        env_id: (
            average_ranks(row.h, larger_is_better=True),
            average_ranks(row.s, larger_is_better=False),
        )
        for env_id, row in protocol.PAPER_TABLE_I.items()
    }


def paper_table() -> str:
    """Markdown of the paper's Table I with ranks and average ranks (the README shows it)."""
    labels = [algorithm_label(algo) for algo in protocol.TABLE_I_ALGOS]
    rows = [
        "| Environment | Metric | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    ranks = paper_table_ranks()
    for env_id, row in protocol.PAPER_TABLE_I.items():
        h_ranks, s_ranks = ranks[env_id]
        for name, exponent, values, metric_ranks in (
            ("H", row.h_exponent, row.h, h_ranks),
            ("S", row.s_exponent, row.s, s_ranks),
        ):
            cells = [
                f"**{v:.2f} (1)**" if r == 1 else f"{v:.2f} ({_rank_text(r)})"
                for v, r in zip(values, metric_ranks, strict=True)
            ]
            rows.append(f"| {env_id} | {name} (×10^{exponent}) | " + " | ".join(cells) + " |")
    for metric, index in (("H", 0), ("S", 1)):
        averages = [
            sum(r[index][a] for r in ranks.values()) / len(ranks) for a in range(len(labels))
        ]
        rows.append(
            f"| Average rank | {metric} | " + " | ".join(f"{v:.2f}" for v in averages) + " |"
        )
    return "\n".join(rows) + "\n"


def write_table(plan: BenchPlan, out: Path) -> str:
    stats = collect_results(plan, out)
    markdown, rows = build_table(plan, stats)
    atomic_write_text(out / "table.md", markdown)
    buffer = io.StringIO()
    writer = csv.DictWriter(
        buffer,
        fieldnames=["env", "metric", "algo", "mean", "std", "runs", "rank"],
        lineterminator="\n",
    )
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / "table.csv", buffer.getvalue())
    return markdown


# --- figures -------------------------------------------------------------------------------------


def _front_of_runs(folders: Sequence[Path], positive_only: bool) -> np.ndarray:
    points = []
    for folder in folders:
        if (folder / DONE_FILE).exists():
            record = RunFolder.open(folder).load_archive()
            points += [entry["objectives"] for entry in record["entries"]]
    if not points:
        return np.empty((0, 0))
    arr = np.asarray(points, dtype=np.float64)
    if positive_only:
        arr = arr[np.all(arr >= 0, axis=1)]
    return mo_metrics.pareto_front(arr) if len(arr) else arr


def plot_fronts(plan: BenchPlan, out: Path) -> list[Path]:
    """Fig. 4: ``fronts_<env>.png`` per environment, every algorithm's non-dominated vectors."""
    written = []
    for env in plan.envs:
        fronts = {
            algorithm_label(algo): _front_of_runs(
                [plan.run_dir(out, env, algo, s) for s in plan.seeds], True
            )
            for algo in plan.algos
        }
        path = out / f"fronts_{env}.png"
        plotting.plot_fronts(fronts, env_dims(env).objective_names, env, path)
        written.append(path)
    return written


class MissingAdaptationData(ValueError):
    """:func:`adaptation_curves` found no finished pg-meta-morl run of the environment, or none
    with its policies or its cached curves: nothing to draw Fig. 5 from."""


def adaptation_curves(plan: BenchPlan, out: Path, env: str, *, log: Any = print) -> dict[str, Any]:
    """Fig. 5 data: HV of the adapted policies per iteration, meta-policy vs random init.

    For every seed with a finished pg-meta-morl run: ``adaptation_preferences`` random new
    preferences (drawn from the seed), each adapted for ``adaptation_iterations`` PPO
    iterations from that run's meta-policy and from a random policy, with the run's PPO and
    evaluation settings (:func:`pgmm.adaptation.adapt_run`). Returns (and writes to
    ``adaptation_<env>.json``) the per-seed curves and their mean and std over seeds.
    Each adaptation computed (not read from a run's cache) is logged when it starts and ends:
    on Ant one seed takes minutes.
    """
    from pgmm.adaptation import adapt_run

    seeds = [
        s for s in plan.seeds if (plan.run_dir(out, env, "pg-meta-morl", s) / DONE_FILE).exists()
    ]
    if not seeds:
        raise MissingAdaptationData(
            f"adaptation: needs a finished pg-meta-morl run for {env} in "
            f"{plan.run_dir(out, env, 'pg-meta-morl', 0).parent}"
        )
    per_seed: dict[str, list[list[float]]] = {"meta-policy": [], "random": []}
    used = []
    for seed in seeds:
        run = RunFolder.open(plan.run_dir(out, env, "pg-meta-morl", seed))
        cache = run.path / ADAPTATION_FILE
        key = {
            "preferences": plan.adaptation_preferences,
            "iterations": plan.adaptation_iterations,
        }
        record = json.loads(cache.read_text()) if cache.exists() else {}
        if record.get("settings") != key and not (run.path / POLICIES_FILE).exists():
            continue  # results without policies (copied without their .pt files)
        if record.get("settings") != key:
            # the run's own adaptation, kept beside it: a results folder without the policies
            # (committed without its .pt files) still rebuilds the figure
            m = int(run.load_archive()["reward_dim"])
            rng = np.random.default_rng(10_000 + seed)
            preferences = mo_metrics.random_weights(m, plan.adaptation_preferences, rng=rng)
            record = {"settings": key, "preferences": preferences.tolist()}
            starts = (("meta-policy", "meta", "the meta-policy"), ("random", "random", "scratch"))
            for label, init, start in starts:
                what = f"adaptation: {env} seed {seed}, from {start}"
                log(
                    f"{what}: {plan.adaptation_preferences} preferences x "
                    f"{plan.adaptation_iterations} iterations"
                )
                started = time.perf_counter()
                result = adapt_run(
                    run, preferences, iterations=plan.adaptation_iterations, init=init, seed=seed
                )
                record[label] = [_positive_hv(h) for h in result.history]
                log(
                    f"{what}: done in {time.perf_counter() - started:.0f} s "
                    f"(H {record[label][0]:.4g} before, {record[label][-1]:.4g} after)"
                )
            atomic_write_text(cache, json.dumps(record, indent=2) + "\n")
        for label in per_seed:
            per_seed[label].append(record[label])
        used.append(seed)
    if not per_seed["meta-policy"]:
        raise MissingAdaptationData(
            f"adaptation: no run of {env} has its policies or its {ADAPTATION_FILE} for "
            f"{plan.adaptation_preferences} preferences x {plan.adaptation_iterations} iterations"
        )
    curves: dict[str, Any] = {"seeds": used}
    for label, runs in per_seed.items():
        values = np.asarray(runs, dtype=np.float64)
        curves[label] = {
            "per_seed": runs,
            "mean": values.mean(axis=0).tolist(),
            "std": values.std(axis=0).tolist(),
        }
    atomic_write_text(out / f"adaptation_{env}.json", json.dumps(curves, indent=2) + "\n")
    return curves


def adaptation_table(curves: dict[str, Any], env: str) -> str:
    """Markdown: HV of the adapted policies per iteration, mean ± std over seeds, both inits."""
    labels = [label for label in ("meta-policy", "random") if label in curves]
    means = [v for label in labels for v in curves[label]["mean"]]
    exp = _exponent(means)
    lines = [
        f"{env}: hypervolume of the policies adapted to new preferences (×10^{exp}), mean ± std "
        f"over seeds {', '.join(map(str, curves['seeds']))}",
        "",
        "| iteration | " + " | ".join(f"from {label}" for label in labels) + " |",
        "|---|" + "---|" * len(labels),
    ]
    for i in range(len(curves[labels[0]]["mean"])):
        cells = [
            f"{curves[label]['mean'][i] / 10**exp:.2f} ± {curves[label]['std'][i] / 10**exp:.2f}"
            for label in labels
        ]
        lines.append(f"| {i} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _positive_hv(points: np.ndarray) -> float:
    kept = points[np.all(points >= 0, axis=1)]
    return float(mo_metrics.hypervolume(kept, np.zeros(points.shape[1]))) if len(kept) else 0.0


def _merged_plan_record(path: Path, record: dict[str, Any]) -> dict[str, Any]:
    """``record`` as JSON data, listing also the envs of the plan already in ``path`` if that
    plan is the same but for its envs: a folder filled one environment at a time (as the
    campaign's ``run.sh`` does) records every environment it holds, not the last one."""
    record = json.loads(json.dumps(record, default=list))
    if not path.exists():
        return record
    try:
        previous = json.loads(path.read_text())
    except json.JSONDecodeError:
        return record
    if not isinstance(previous, dict) or not isinstance(previous.get("envs"), list):
        return record
    same = {k: v for k, v in previous.items() if k != "envs"} == {
        k: v for k, v in record.items() if k != "envs"
    }
    if same:
        record["envs"] = list(dict.fromkeys([*previous["envs"], *record["envs"]]))
    return record


def run_bench(
    plan: BenchPlan,
    out: str | Path,
    *,
    jobs: int = 1,
    adaptation: bool = False,
    table_only: bool = False,
    log: Any = print,
    **grid: Any,
) -> str:
    """Run the grid, then write the table, the front plots and (optionally) Fig. 5.

    ``table_only`` runs nothing: it rebuilds the outputs from the finished runs in ``out``
    (e.g. a committed ``results/`` folder, which holds no policies); environments without the
    runs or curves Fig. 5 needs are then logged and left out of it instead of failing.
    ``grid`` takes the options of :func:`run_grid` (``backend``, ``address``, ``threads``, ...).
    The table and figures are written even when some runs failed; then the
    :class:`~pgmm.executors.GridError` is raised.
    """
    out = Path(out)
    if table_only and not out.is_dir():
        raise ValueError(f"out: {out} is not a benchmark folder")
    if not table_only:
        log(grid_summary(plan, out))
    out.mkdir(parents=True, exist_ok=True)
    record = dataclasses.asdict(plan)
    record["algorithm_configs"] = {
        name: config_to_dict(config) for name, config in plan.algorithm_configs.items()
    }
    failure = None
    if not table_only:
        record = _merged_plan_record(out / "plan.json", record)
        atomic_write_text(out / "plan.json", json.dumps(record, indent=2) + "\n")
        try:
            run_grid(plan, out, jobs=jobs, log=log, **grid)
        except GridError as exc:
            failure = exc
    markdown = write_table(plan, out)
    plot_fronts(plan, out)
    if failure is not None:
        raise failure
    if adaptation:
        for env in plan.figure_envs():
            try:
                curves = adaptation_curves(plan, out, env, log=log)
            except MissingAdaptationData as exc:
                if not table_only:
                    raise
                # a folder still being filled: draw Fig. 5 of the environments that are done
                log(f"{exc}; no Fig. 5 for {env}")
                continue
            plotting.plot_adaptation(curves, env, out / f"adaptation_{env}.png")
            atomic_write_text(out / f"adaptation_{env}.md", adaptation_table(curves, env))
    return markdown
