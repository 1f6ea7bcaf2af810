"""The bench grid on a Ray cluster (``pgmm bench --backend ray``): one Ray task per run.

Needs the ``ray`` extra (``pip install 'pgmm-algo[ray]'``) on the driver and on every node; Ray
is imported only when this backend runs. How a grid runs:

* The driver is the machine running ``pgmm bench``; it must be a node of the cluster (the head
  node, or one that joined with ``ray start --address=...``). Without ``--address`` it starts a
  Ray instance of its own on this machine.
* Each unfinished run is one task that asks for ``threads`` CPUs (its physics threads).
* A store actor pinned to the driver's node (no CPUs) is the only process that writes the
  benchmark folder. A task checks its run folder's files out of the store, trains in a scratch
  folder on its node, sends the folder's files back every ``sync_seconds`` (after the iteration
  that ends such an interval) and when it finishes; the store writes them into
  ``OUT/runs/<env>/<algo>/s<seed>``, ``done.json`` last. So the driver ends with exactly the
  layout of the local backend, and no node needs a shared filesystem.
* A task whose worker process or node dies is retried by Ray (``max_retries``); the retry checks
  out the files the store last wrote and resumes from that checkpoint, losing at most
  ``sync_seconds`` of work. Runs are deterministic given their seed, so the table is the same
  as the local backend's.
* Ctrl-C cancels the tasks; the benchmark folder keeps each run's last synced checkpoint and
  the next ``pgmm bench`` resumes from there (finished runs are skipped).
* Tasks report their learning steps to the store after every iteration, and the driver polls it
  for the grid's progress display.
"""

from __future__ import annotations

import logging
import os
import socket
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pgmm.executors import DONE_FILE, GridProgress, GridRun, run_cell
from pgmm.runs import read_run_files, write_run_files

INSTALL_HINT = (
    "backend: Ray is not installed (the 'ray' backend needs it); install the extra with "
    "`pip install -c constraints.txt -e 'packages/pgmm-algo[ray]'` (from the repository root)"
)


class RayUnavailableError(ValueError):
    """``--backend ray`` without Ray installed; the message says how to install it."""


def require_ray() -> Any:
    """The ``ray`` module, or :class:`RayUnavailableError` with the one-line install hint."""
    try:
        import ray
    except ImportError:
        raise RayUnavailableError(INSTALL_HINT) from None
    return ray


class RunStore:
    """The driver's end of the grid (a Ray actor on the driver's node): reads and writes OUT."""

    def __init__(self, out: str) -> None:
        self._out = Path(out)
        self._status: dict[str, dict[str, Any]] = {}
        self._synced: dict[str, int] = {}
        self._done: set[str] = set()

    def checkout(self, rel: str, host: str, pid: int) -> dict[str, bytes]:
        """The run folder's files as the driver has them; marks the run as running there."""
        status = self._status.setdefault(rel, {"attempts": 0})
        status.update(attempts=status["attempts"] + 1, host=host, pid=pid, steps=None)
        files = read_run_files(self._out / rel)
        files.pop(DONE_FILE, None)
        return files

    def progress(self, rel: str, steps: int) -> None:
        if rel in self._status:
            self._status[rel]["steps"] = steps

    def sync(self, rel: str, steps: int, files: dict[str, bytes]) -> None:
        """Write a running run's files; an older copy (from a killed attempt) is ignored."""
        self.progress(rel, steps)
        if rel in self._done or steps <= self._synced.get(rel, -1):
            return
        write_run_files(self._out / rel, files)
        self._synced[rel] = steps

    def finish(self, rel: str, files: dict[str, bytes]) -> None:
        write_run_files(self._out / rel, files, last=(DONE_FILE,))
        self._done.add(rel)
        self._status.pop(rel, None)

    def status(self) -> dict[str, dict[str, Any]]:
        """Running runs: attempts, host and pid of the worker, learning steps so far."""
        return {rel: dict(s) for rel, s in self._status.items()}


def _grid_task(record: dict[str, Any], rel: str, store: Any, sync_seconds: float) -> dict[str, Any]:
    """One run as a Ray task: check out, train in a scratch folder, ship the files back."""
    import ray

    files = ray.get(store.checkout.remote(rel, socket.gethostname(), os.getpid()))
    with tempfile.TemporaryDirectory(prefix="pgmm-run-") as scratch:
        folder = Path(scratch) / "run"
        write_run_files(folder, files)
        last_sync = time.monotonic()

        def report(row: dict[str, float]) -> None:
            nonlocal last_sync
            steps = int(row["learning_steps"])
            if time.monotonic() - last_sync >= sync_seconds:
                store.sync.remote(rel, steps, read_run_files(folder))
                last_sync = time.monotonic()
            else:
                store.progress.remote(rel, steps)

        summary = run_cell(record, folder, on_iteration=report)
        # Waited for: the task counts as done only once the driver holds the files.
        ray.get(store.finish.remote(rel, read_run_files(folder)))
    return summary


def _failure_text(ray: Any, exc: BaseException) -> str:
    if isinstance(exc, ray.exceptions.RayTaskError) and exc.cause is not None:
        cause = exc.cause
        return f"{type(cause).__name__}: {cause}"
    first = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {first[0] if first else ''}"


def _check_cpus(ray: Any, runs: Sequence[GridRun]) -> None:
    """Refuse a request no node can meet (Ray would leave such a task pending forever)."""
    if not runs:
        return
    need = max(run.threads or 1 for run in runs)
    largest = max(
        (float(n["Resources"].get("CPU", 0)) for n in ray.nodes() if n.get("Alive")), default=0.0
    )
    if need > largest:
        raise ValueError(
            f"threads: each run asks for {need} CPUs, more than the largest node of the "
            f"cluster has ({largest:g})"
        )


def run_ray(
    runs: Sequence[GridRun],
    out: Path,
    progress: GridProgress,
    *,
    address: str | None = None,
    max_retries: int = 3,
    sync_seconds: float = 30.0,
    poll_seconds: float = 0.5,
) -> None:
    """Train ``runs`` as Ray tasks on the cluster at ``address`` (a new local one if ``None``)."""
    ray = require_ray()
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    out = Path(out).resolve()
    try:
        ray.init(
            # "local": a new instance of our own, even where another Ray runs on this machine.
            address=address or "local",
            include_dashboard=False,
            log_to_driver=False,
            logging_level=logging.WARNING,
        )
    except ConnectionError as exc:
        cause = exc.__cause__ if exc.__cause__ is not None else exc
        reason = (str(cause).strip().splitlines() or [""])[-1]
        raise ValueError(
            f"address: cannot join the Ray cluster at {address} ({reason[:300]}); run "
            "`pgmm bench` on a node of that cluster, and if the cluster uses token "
            "authentication, set RAY_AUTH_MODE=token and its token (RAY_AUTH_TOKEN or "
            "~/.ray/auth_token) here too"
        ) from None
    refs: dict[Any, GridRun] = {}
    try:
        _check_cpus(ray, runs)
        here = ray.get_runtime_context().get_node_id()
        store = (
            ray.remote(RunStore)
            .options(
                num_cpus=0,
                scheduling_strategy=NodeAffinitySchedulingStrategy(node_id=here, soft=False),
            )
            .remote(str(out))
        )
        task = ray.remote(_grid_task)
        for run in runs:
            ref = task.options(
                num_cpus=run.threads or 1, max_retries=max_retries, name=f"pgmm {run.name}"
            ).remote(run.record, run.rel, store, sync_seconds)
            refs[ref] = run
        attempts: dict[str, int] = {}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=poll_seconds)
            for rel, status in ray.get(store.status.remote()).items():
                if status["attempts"] > attempts.get(rel, 1):
                    progress.note(
                        f"retry: {rel} (attempt {status['attempts']}, on {status['host']}; "
                        "its worker died), resuming from its last synced checkpoint"
                    )
                attempts[rel] = status["attempts"]
                if status["steps"] is None:
                    progress.started(rel)
                else:
                    progress.advanced(rel, int(status["steps"]))
            for ref in ready:
                run = refs.pop(ref)
                try:
                    summary = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    progress.failed(run.rel, _failure_text(ray, exc))
                else:
                    progress.finished(run.rel, summary)
            progress.tick()
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise
    finally:
        ray.shutdown()
