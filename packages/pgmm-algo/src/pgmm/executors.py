"""Where the runs of a bench grid train: a local process pool, or Ray (:mod:`pgmm.ray_backend`).

A grid run (one environment x algorithm x seed) is the unit an executor distributes. It owns its
folder ``OUT/runs/<env>/<algo>/s<seed>``, resumes from the checkpoint in it, and leaves
``done.json`` there when it is finished; :func:`run_cell` does all of that for one run, in
whatever folder it is given. The local executor calls it in worker processes on the driver's own
filesystem. The Ray backend calls it on a cluster node in a scratch folder that starts as a copy
of the driver's and whose files go back to the driver (:func:`pgmm.runs.read_run_files`), so the
same run code serves both and workers need no shared filesystem.

:class:`GridProgress` is the one progress display of a grid, whichever executor runs it: runs
finished / running / pending, learning steps per second over all workers and the time left.
"""

from __future__ import annotations

import json
import multiprocessing
import queue as queue_module
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from pgmm.runs import CHECKPOINT_FILE, CONFIG_FILE, RunFolder, atomic_write_text
from pgmm.settings import Settings

DONE_FILE = "done.json"


@dataclass(frozen=True)
class GridRun:
    """One cell of the grid, as an executor sees it."""

    env: str
    algo: str
    seed: int
    record: dict[str, Any]
    """The run's settings (:meth:`pgmm.settings.Settings.to_dict`)."""
    rel: str
    """Its folder relative to the benchmark folder: ``runs/<env>/<algo>/s<seed>``."""
    budget: int
    """Learning-step budget."""
    threads: int | None
    """Physics threads (also the CPUs a Ray task asks for); ``None``: what the machine has."""
    done_steps: int = 0
    """Learning steps already in its folder when the grid started (a resumed run)."""

    @property
    def name(self) -> str:
        return f"{self.env}/{self.algo}/s{self.seed}"


class GridError(RuntimeError):
    """Some runs of the grid failed; the others finished and are in the table."""


def checkpoint_steps(folder: str | Path) -> int:
    """Learning steps in a run folder's checkpoint (0 when there is none)."""
    run = RunFolder(Path(folder))
    if not run.has_checkpoint:
        return 0
    return int(run.load_checkpoint()["workbench"]["counters"]["learning_steps"])


def recorded_steps(folder: str | Path) -> int:
    """Learning steps of a run folder by its metrics (cheap; may lag the checkpoint by one)."""
    rows = RunFolder(Path(folder)).load_metrics()
    return int(rows[-1]["learning_steps"]) if rows else 0


def run_cell(
    record: dict[str, Any],
    folder: str | Path,
    *,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
) -> dict[str, Any]:
    """Train one grid run in ``folder`` (resuming what is there) and write its ``done.json``.

    Returns the summary written to ``done.json``: hypervolume, sparsity, archive size, learning
    and evaluation steps, and ``resumed_from_steps``, the learning steps the folder held when
    this call started (0 for a run trained in one go).
    """
    from pgmm.trainer import train

    settings = Settings.from_dict(record)
    path = Path(folder)
    resume = (path / CONFIG_FILE).exists()
    start = checkpoint_steps(path) if resume and (path / CHECKPOINT_FILE).exists() else 0
    result = train(settings, path, resume=resume, progress="none", on_iteration=on_iteration)
    positive = settings.run.positive_front_only
    summary = {
        "hypervolume": result.archive.hypervolume(positive_only=positive),
        "sparsity": result.archive.sparsity(positive_only=positive),
        "archive_size": len(result.archive),
        "learning_steps": result.learning_steps,
        "eval_steps": result.eval_steps,
        "resumed_from_steps": start,
    }
    atomic_write_text(path / DONE_FILE, json.dumps(summary, indent=2) + "\n")
    return summary


# --- the progress display --------------------------------------------------------------------


def _duration(seconds: float) -> str:
    whole = round(seconds)
    days, rest = divmod(whole, 86400)
    hours, rest = divmod(rest, 3600)
    minutes, secs = divmod(rest, 60)
    clock = f"{hours}:{minutes:02d}:{secs:02d}"
    return f"{days}d {clock}" if days else clock


class GridProgress:
    """Progress of a grid: one status line, plus a log line per run started, finished or failed.

    On a terminal the status line is redrawn in place (at most twice a second); otherwise it is
    printed every ``interval`` seconds, so a log file gets a readable history.
    """

    def __init__(
        self,
        runs: Sequence[GridRun],
        *,
        finished: int = 0,
        log: Callable[[str], Any] = print,
        stream: TextIO | None = None,
        interval: float = 30.0,
    ) -> None:
        self._runs = {run.rel: run for run in runs}
        self._state = {run.rel: "pending" for run in runs}
        self._steps = {run.rel: run.done_steps for run in runs}
        self._finished_before = finished
        self._learned = 0
        self._started = time.monotonic()
        self._log = log
        self._stream = stream
        self._tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._interval = 0.5 if self._tty else interval
        self._last_draw = self._started
        self._drawn = False
        self.failures: list[tuple[GridRun, str]] = []

    # --- events -----------------------------------------------------------------------------
    def started(self, rel: str, steps: int | None = None) -> None:
        run = self._runs[rel]
        if steps is not None:
            self._steps[rel] = steps
        if self._state[rel] == "pending":
            self._state[rel] = "running"
            done = self._steps[rel]
            self.note(f"run: {run.rel}" + (f" (resumes at {done:,} steps)" if done else ""))

    def advanced(self, rel: str, steps: int) -> None:
        if self._state[rel] == "pending":
            self.started(rel)
        # A retried task resumes from an older checkpoint: steps may go down; work done counts.
        self._learned += max(0, steps - self._steps[rel])
        self._steps[rel] = steps

    def finished(self, rel: str, summary: dict[str, Any]) -> None:
        self.advanced(rel, int(summary["learning_steps"]))
        self._state[rel] = "finished"
        self.note(f"finished: {rel} (H {summary['hypervolume']:.6g}, S {summary['sparsity']:.6g})")

    def failed(self, rel: str, error: str) -> None:
        self._state[rel] = "failed"
        self.failures.append((self._runs[rel], error))
        self.note(f"failed: {rel}: {error}")

    # --- display ----------------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        counts = {"finished": self._finished_before, "running": 0, "pending": 0, "failed": 0}
        for state in self._state.values():
            counts[state] += 1
        return counts

    def rate(self) -> float:
        """Learning steps per second over all workers since this grid started."""
        elapsed = time.monotonic() - self._started
        return self._learned / elapsed if elapsed > 0 else 0.0

    def line(self) -> str:
        c = self.counts()
        total = c["finished"] + c["running"] + c["pending"] + c["failed"]
        left = sum(
            max(0, run.budget - self._steps[rel])
            for rel, run in self._runs.items()
            if self._state[rel] in ("pending", "running")
        )
        rate = self.rate()
        eta = _duration(left / rate) if rate > 0 and left else ("0:00:00" if not left else "?")
        failed = f", {c['failed']} failed" if c["failed"] else ""
        return (
            f"grid: {c['finished']}/{total} finished, {c['running']} running, "
            f"{c['pending']} pending{failed} | {rate:,.0f} learning steps/s | "
            f"{left:,} steps left | ETA {eta}"
        )

    def tick(self, *, force: bool = False) -> None:
        """Redraw the status line if it is due (or ``force``)."""
        if self._stream is None:
            return
        now = time.monotonic()
        if not force and now - self._last_draw < self._interval:
            return
        self._last_draw = now
        if self._tty:
            self._stream.write("\r" + self.line() + "\x1b[K")
            self._drawn = True
        else:
            self._stream.write(self.line() + "\n")
        self._stream.flush()

    def note(self, text: str) -> None:
        """A log line, printed without mangling the status line."""
        self._clear()
        self._log(text)
        if self._tty:
            self.tick(force=True)

    def close(self) -> None:
        if self._stream is None:
            return
        self._clear()
        self._stream.write(self.line() + "\n")
        self._stream.flush()

    def _clear(self) -> None:
        if self._tty and self._drawn and self._stream is not None:
            self._stream.write("\r\x1b[K")
            self._stream.flush()
            self._drawn = False


# --- the local executor ------------------------------------------------------------------------

_PROGRESS_QUEUE: Any = None


def _set_progress_queue(q: Any) -> None:
    global _PROGRESS_QUEUE
    _PROGRESS_QUEUE = q


def _pool_cell(record: dict[str, Any], folder: str, rel: str) -> dict[str, Any]:
    """:func:`run_cell` in a pool worker, reporting progress to the driver through a queue."""
    q = _PROGRESS_QUEUE
    q.put((rel, "started", recorded_steps(folder)))
    return run_cell(
        record, folder, on_iteration=lambda row: q.put((rel, "steps", int(row["learning_steps"])))
    )


def _drain(q: Any, progress: GridProgress) -> None:
    while True:
        try:
            rel, kind, steps = q.get_nowait()
        except queue_module.Empty:
            return
        if kind == "started":
            progress.started(rel, steps)
        else:
            progress.advanced(rel, steps)


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def run_local(runs: Sequence[GridRun], out: Path, progress: GridProgress, *, jobs: int) -> None:
    """Train ``runs`` on this machine: in this process (``jobs=1``) or a pool of ``jobs``."""
    if jobs == 1:
        for run in runs:
            folder = out / run.rel
            progress.started(run.rel, recorded_steps(folder))

            def report(row: dict[str, float], rel: str = run.rel) -> None:
                progress.advanced(rel, int(row["learning_steps"]))
                progress.tick()

            try:
                summary = run_cell(run.record, folder, on_iteration=report)
            except Exception as exc:  # one failed run must not lose the others
                progress.failed(run.rel, _error_text(exc))
            else:
                progress.finished(run.rel, summary)
        return
    context = multiprocessing.get_context()
    q = context.Queue()
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=_set_progress_queue, initargs=(q,)
    )
    try:
        futures = {
            pool.submit(_pool_cell, run.record, str(out / run.rel), run.rel): run for run in runs
        }
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            _drain(q, progress)
            for future in done:
                run = futures[future]
                try:
                    summary = future.result()
                except Exception as exc:
                    progress.failed(run.rel, _error_text(exc))
                else:
                    progress.finished(run.rel, summary)
            progress.tick()
    except BaseException:
        # Interrupted: stop the workers now rather than wait for their runs to end; their
        # folders keep the last finished iteration, which the next `pgmm bench` resumes.
        for process in list(getattr(pool, "_processes", {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
