"""The training loop shared by every algorithm: budget, checkpoints, metrics, progress.

An algorithm is an object with ``archive`` (a :class:`~pgmm.archive.ParetoArchive`),
``iteration``, ``iteration_cost()`` (learning steps its next iteration will use), ``iterate()``,
``state_dict()``/``load_state_dict()`` and ``meta_policy_state()`` (``None`` when it has no
meta-policy). :func:`train` runs iterations while the next one fits in the budget, so the learning
steps used never exceed ``total_steps``, and after each iteration atomically rewrites the run
folder, so a killed run resumes from its last finished iteration and ends as an uninterrupted one.
"""

from __future__ import annotations

import itertools
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO

from pgmm.algorithms import Algorithm, learner_class
from pgmm.archive import ParetoArchive
from pgmm.runs import RunFolder
from pgmm.settings import Settings
from pgmm.tensorboard_log import open_log, resolve_log_dir, tensorboard_installed
from pgmm.workbench import Workbench, torch_threads

if TYPE_CHECKING:
    from tqdm import tqdm


@dataclass
class TrainResult:
    """What a finished (or budget-exhausted) run returns."""

    archive: ParetoArchive
    meta_policy_state: dict[str, Any] | None
    metrics: list[dict[str, float]]
    learning_steps: int
    eval_steps: int
    run_folder: Path | None


def build(settings: Settings) -> tuple[Workbench, Algorithm]:
    if settings.run.objective_estimate == "rollout" and settings.algo != "pg-meta-morl":
        raise ValueError(
            "objective_estimate: 'rollout' is supported by pg-meta-morl only (the other "
            "algorithms archive policies updated after their last rollout); use 'evaluate'"
        )
    bench = Workbench(settings.run, settings.ppo)
    try:
        algorithm = learner_class(settings.algo)(bench, settings.algorithm)
    except BaseException:
        bench.close()
        raise
    return bench, algorithm


def train(
    settings: Settings,
    out: str | Path | None,
    *,
    resume: bool = False,
    progress: str = "bar",
    stream: TextIO | None = None,
    tensorboard: bool | str | Path | None = None,
    max_iterations: int | None = None,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
) -> TrainResult:
    """Run (or, with ``resume``, continue) a training run until the budget is used.

    ``progress`` is ``"bar"`` (a progress bar with steps, steps/s, HV, archive size and ETA),
    ``"log"`` (one line per iteration, for log files) or ``"none"``. ``max_iterations`` stops
    early (used to test interruption; the budget still bounds the run). ``tensorboard``: None
    logs into ``RUN/tensorboard`` if tensorboard is installed, False never, True there always, a
    path there (:mod:`pgmm.tensorboard_log`).
    ``on_iteration`` is called with each iteration's metrics row once the run folder holds that
    iteration (the bench grid reports progress and ships checkpoints with it).
    The run uses ``settings.ppo.torch_threads`` torch threads; the caller's thread count is
    restored on return (:func:`~pgmm.workbench.torch_threads`).
    """
    with torch_threads(settings.ppo.torch_threads):
        return _train(
            settings,
            out,
            resume=resume,
            progress=progress,
            stream=stream,
            tensorboard=tensorboard,
            max_iterations=max_iterations,
            on_iteration=on_iteration,
        )


def _train(
    settings: Settings,
    out: str | Path | None,
    *,
    resume: bool,
    progress: str,
    stream: TextIO | None,
    tensorboard: bool | str | Path | None,
    max_iterations: int | None,
    on_iteration: Callable[[dict[str, float]], None] | None,
) -> TrainResult:
    if progress not in ("bar", "log", "none"):
        raise ValueError(f"progress: expected 'bar', 'log' or 'none', got {progress!r}")
    resolve_log_dir(
        tensorboard, None if out is None else Path(out), installed=tensorboard_installed()
    )
    stream = sys.stderr if stream is None else stream
    settings = settings.resolved()
    # Build (and so validate) everything before the run folder is created.
    bench, algorithm = build(settings)
    total = settings.run.total_steps
    try:
        cost = algorithm.iteration_cost()
        if not resume and cost > total:
            raise ValueError(
                f"total_steps: {total} is less than one iteration of {settings.algo} "
                f"({cost} learning steps); raise it, or lower steps_per_task or the number of "
                "policies trained per iteration"
            )
        folder: RunFolder | None = None
        if out is not None:
            folder = RunFolder.open(out) if resume else RunFolder.create(out, settings.to_dict())
        metrics: list[dict[str, float]] = []
        if resume:
            assert folder is not None
            folder.update_config(settings.to_dict())
            if folder.has_checkpoint:
                state = folder.load_checkpoint()
                algorithm.load_state_dict(state["algorithm"])
                bench.load_state_dict(state["workbench"])
                metrics = [dict(row) for row in state["metrics"]]
                # A kill between the checkpoint and the files derived from it leaves them stale.
                _save(folder, bench, algorithm, metrics)
        _run_iterations(
            bench,
            algorithm,
            folder,
            metrics,
            total,
            progress=progress,
            stream=stream,
            tensorboard=tensorboard,
            max_iterations=max_iterations,
            on_iteration=on_iteration,
        )
    finally:
        bench.close()
    return TrainResult(
        archive=algorithm.archive,
        meta_policy_state=algorithm.meta_policy_state(),
        metrics=metrics,
        learning_steps=bench.counters.learning_steps,
        eval_steps=bench.counters.eval_steps,
        run_folder=None if out is None else Path(out),
    )


def _run_iterations(
    bench: Workbench,
    algorithm: Algorithm,
    folder: RunFolder | None,
    metrics: list[dict[str, float]],
    total: int,
    *,
    progress: str,
    stream: TextIO,
    tensorboard: bool | str | Path | None,
    max_iterations: int | None,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
) -> None:
    """Iterate while the next iteration fits in the budget, saving the run after each one."""
    writer = open_log(
        tensorboard,
        None if folder is None else folder.path,
        history=metrics,
        config=None if folder is None else folder.config(),
    )
    bar = _progress_bar(total, _budget_used(bench), stream) if progress == "bar" else None
    started = time.perf_counter() - (metrics[-1]["wall_seconds"] if metrics else 0.0)
    eval_per_iteration = _largest_eval_increment(metrics)
    done = 0
    try:
        while (
            _budget_used(bench)
            + algorithm.iteration_cost()
            + _eval_estimate(bench, eval_per_iteration)
            <= total
        ):
            if max_iterations is not None and done >= max_iterations:
                break
            before = _budget_used(bench)
            eval_before = bench.counters.eval_steps
            algorithm.iterate()
            eval_per_iteration = max(eval_per_iteration, bench.counters.eval_steps - eval_before)
            done += 1
            row = _metrics_row(bench, algorithm, time.perf_counter() - started)
            metrics.append(row)
            if folder is not None:
                _save(folder, bench, algorithm, metrics)
            if on_iteration is not None:
                on_iteration(row)
            if writer is not None:
                writer.write(row)
            if bar is not None:
                bar.set_postfix(hv=f"{row['hypervolume']:.4g}", archive=int(row["archive_size"]))
                bar.update(_budget_used(bench) - before)
            elif progress == "log":
                print(_log_line(row, total), file=stream, flush=True)
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()


def _budget_used(bench: Workbench) -> int:
    """Steps that count toward ``total_steps``: learning steps, plus evaluation if it counts."""
    used = bench.counters.learning_steps
    return used + bench.counters.eval_steps if bench.run.budget_includes_evaluation else used


def _eval_estimate(bench: Workbench, eval_per_iteration: int) -> int:
    """Evaluation steps the next iteration is expected to add to the budget (0 if they don't).

    Episodes end early when a robot falls, so the next iteration's evaluation is only known
    after it; the estimate is the largest evaluation any iteration of the run has used.
    """
    return eval_per_iteration if bench.run.budget_includes_evaluation else 0


def _largest_eval_increment(metrics: Sequence[dict[str, float]]) -> int:
    steps = [0.0] + [row["eval_steps"] for row in metrics]
    return int(max((b - a for a, b in itertools.pairwise(steps)), default=0))


def _metrics_row(bench: Workbench, algorithm: Algorithm, wall: float) -> dict[str, float]:
    archive = algorithm.archive
    positive = bench.run.positive_front_only
    seconds = bench.counters.seconds
    return {
        "iteration": float(algorithm.iteration),
        "learning_steps": float(bench.counters.learning_steps),
        "eval_steps": float(bench.counters.eval_steps),
        "wall_seconds": wall,
        "steps_per_second": bench.counters.learning_steps / wall if wall > 0 else 0.0,
        "rollout_seconds": seconds.get("rollout", 0.0),
        "update_seconds": seconds.get("update", 0.0),
        "eval_seconds": seconds.get("evaluation", 0.0),
        "selection_seconds": seconds.get("selection", 0.0),
        "hypervolume": float(archive.hypervolume(positive_only=positive)),
        "sparsity": float(archive.sparsity(positive_only=positive)),
        "archive_size": float(len(archive)),
    }


def _save(
    folder: RunFolder, bench: Workbench, algorithm: Algorithm, metrics: list[dict[str, float]]
) -> None:
    # The checkpoint goes first: the other files can always be rebuilt from it on resume.
    folder.save_checkpoint(
        {
            "iteration": algorithm.iteration,
            "algorithm": algorithm.state_dict(),
            "workbench": bench.state_dict(),
            "metrics": metrics,
        }
    )
    folder.save_archive(algorithm.archive.to_json_dict())
    folder.save_policies(
        {
            "meta": algorithm.meta_policy_state(),
            "archive": [entry.policy_state for entry in algorithm.archive.entries],
        }
    )
    folder.save_metrics(metrics)


def _progress_bar(total: int, initial: int, stream: TextIO) -> tqdm[NoReturn]:
    from tqdm import tqdm

    return tqdm(
        total=total, initial=initial, unit="step", unit_scale=True, file=stream, dynamic_ncols=True
    )


def _log_line(row: dict[str, float], total: int) -> str:
    return (
        f"iteration {int(row['iteration'])}: {int(row['learning_steps'])} learning + "
        f"{int(row['eval_steps'])} evaluation steps (budget {total}; "
        f"{row['steps_per_second']:.0f} learning steps/s), "
        f"HV {row['hypervolume']:.6g}, S {row['sparsity']:.6g}, archive {int(row['archive_size'])}"
    )
