"""PPO updates of a stack in two parts at once: one in this process, one in a worker process.

The K policies of a :class:`~pgmm.nets.StackedPolicy` are updated independently: each has its
own samples, shuffles, gradient-norm clipping and Adam state (:func:`pgmm.ppo.update_steps`, of
which every input and output row belongs to one policy). So an update can run as two updates of
about K/2 rows each, one here and one in a second process, with the same numbers, bit for bit,
as the update of the whole stack: each row goes through the same per-policy BLAS calls and
elementwise operations (``tests/algo/test_update_worker.py``).

A second process rather than a second thread: these minibatch steps are many small numpy and
torch calls, which two threads of one process mostly take in turn (the GIL, the BLAS
library's lock; a split over two threads measured slower than the whole update, README
"Performance"), while two processes each run at their own core's speed. The worker is started
once per process (:func:`shared_worker`), a fork of it that runs only the training engine's
numpy and torch code, one thread each. Until it is ready, while another thread uses it, if it
fails or has ended, and everywhere with ``PGMM_UPDATE_WORKER=0``, updates run whole in this
process: the results are the same either way, only the time differs.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import traceback
import warnings
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from pgmm.nets import StackedPolicy
from pgmm.ppo import (
    load_optimizer_policy_state,
    make_optimizer,
    optimizer_policy_state,
    update_steps,
)

if TYPE_CHECKING:
    from pgmm.config import PPOConfig

__all__ = ["UpdateWorker", "shared_worker"]


class UpdateWorker:
    """A worker process that runs part of :func:`pgmm.ppo.ppo_update`'s steps.

    Pass it as ``ppo_update(..., worker=...)``. It is used by one update at a time; an update
    that finds it busy, or not ready yet, runs whole in the calling process.
    """

    def __init__(self) -> None:
        # A fork of this process, which has imported torch and this module already (a fresh
        # interpreter would spend about 1.8 s of CPU importing them, beside the run's physics;
        # multiprocessing's spawn would also import the caller's main script again). The child
        # runs only numpy and torch on one thread each, as PyTorch's DataLoader workers do.
        context = multiprocessing.get_context("fork")
        self._conn, theirs = context.Pipe()
        self._process = context.Process(
            target=_serve, args=(theirs, self._conn), name="pgmm-update-worker", daemon=True
        )
        with warnings.catch_warnings():  # Python >= 3.12 warns at any fork beside threads
            warnings.filterwarnings(
                "ignore", "This process .* is multi-threaded", DeprecationWarning
            )
            self._process.start()
        theirs.close()
        self._ready = False
        self._warned = False
        self._lock = threading.Lock()
        self._parts = _Parts()

    def wait_ready(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for the worker to have started; True if it has."""
        with self._lock:
            return self._take_ready(timeout)

    def update_steps(
        self,
        policy: StackedPolicy,
        optimizer: torch.optim.Optimizer,
        data: list[np.ndarray],
        orders: list[np.ndarray],
        config: PPOConfig,
        learning_rate: float,
        size: int,
    ) -> dict[str, np.ndarray] | None:
        """:func:`pgmm.ppo.update_steps` with rows ``K - K // 2`` onward in the worker and the
        others here, each on copies of the rows (parameters and Adam states) written back at
        the end; None, with nothing done, if K is 1 or the worker is busy or not ready (the
        caller then runs the steps itself). If the worker fails, its rows are updated here
        after ours (the same numbers again)."""
        k = policy.num_policies
        if k < 2 or not self._lock.acquire(blocking=False):
            return None
        here = k - k // 2

        def part(rows: range) -> dict[str, Any]:
            return _part_message(policy, optimizer, rows, data, orders, config, learning_rate, size)

        try:  # the lock also guards this side's stacks (self._parts)
            if not self._take_ready(0.0):
                return None
            sent = self._send(part(range(here, k)))
            try:
                ours = self._parts.update(part(range(here)))
            finally:
                theirs = self._result() if sent else None  # off the pipe, whatever happened
            if theirs is None:
                theirs = self._parts.update(part(range(here, k)))
        finally:
            self._lock.release()
        for result in (ours, theirs):
            _write_back(policy, optimizer, result)
        return {
            name: np.concatenate([ours["stats"][name], theirs["stats"][name]])
            for name in ours["stats"]
        }

    def _take_ready(self, timeout: float) -> bool:
        # with the lock held: read the worker's "ready" if it has come within timeout
        if not self._ready and self._alive() and self._conn.poll(timeout):
            try:
                self._ready = self._conn.recv() == ("ready", None)
            except (EOFError, OSError):
                self._ready = False
        return self._ready and self._alive()

    def _alive(self) -> bool:
        if self._process.is_alive():
            return True
        if not self._warned:
            self._warned = True
            warnings.warn(
                f"pgmm update worker: the process ended (exit code {self._process.exitcode});"
                " PPO updates run whole in this process from now on (the same results, slower)",
                RuntimeWarning,
                stacklevel=4,
            )
        return False

    def _send(self, message: dict[str, Any]) -> bool:
        try:
            self._conn.send(message)
        except OSError:  # the process has ended
            self._process.join()
            self._alive()
            return False
        return True

    def _result(self) -> dict[str, Any] | None:
        try:
            status, value = self._conn.recv()
        except (EOFError, OSError):  # the process has ended
            self._process.join()
            self._alive()
            return None
        if status == "error":  # the rows are updated here instead: a real error is raised here
            warnings.warn(
                f"pgmm update worker: its part of the update failed there, so it runs here:\n"
                f"{value}",
                RuntimeWarning,
                stacklevel=4,
            )
            return None
        return value

    def close(self) -> None:
        """Stop the worker process."""
        if self._process.is_alive():
            with contextlib.suppress(OSError):
                self._conn.send(None)
            self._process.join(5.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join()
        self._conn.close()


_shared: UpdateWorker | None = None
_shared_lock = threading.Lock()


def shared_worker() -> UpdateWorker | None:
    """This process's update worker, started at the first call; it stops when this process
    exits. None if no process can be started, off Linux, or if the environment variable
    ``PGMM_UPDATE_WORKER`` is ``0`` (every update then runs in this process: the same results)."""
    global _shared
    if os.environ.get("PGMM_UPDATE_WORKER", "1").strip() == "0":
        return None
    if sys.platform != "linux":  # fork is missing (Windows) or unsafe beside threads (macOS)
        return None
    with _shared_lock:
        if _shared is None:
            try:
                _shared = UpdateWorker()
            except (AssertionError, OSError):  # a daemonic parent, no processes left
                return None
            atexit.register(_shared.close)
        return _shared


def _state_arrays(optimizer: torch.optim.Optimizer, k: int) -> dict[str, np.ndarray]:
    return {name: value.numpy() for name, value in optimizer_policy_state(optimizer, k).items()}


def _part_message(
    policy: StackedPolicy,
    optimizer: torch.optim.Optimizer,
    rows: range,
    data: list[np.ndarray],
    orders: list[np.ndarray],
    config: PPOConfig,
    learning_rate: float,
    size: int,
) -> dict[str, Any]:
    # what update_steps needs for some rows of a stack, as numpy (sent to the worker as it is)
    rows_of = slice(rows.start, rows.stop)
    return {
        "rows": rows,
        "sizes": (policy.obs_dim, policy.act_dim, policy.reward_dim),
        "hidden_sizes": policy.hidden_sizes,
        "flat": policy.flat_parameters[rows_of].numpy(),
        "adam": [_state_arrays(optimizer, r) for r in rows],
        "data": [d[rows_of] for d in data],
        "orders": [o[rows_of] for o in orders],
        "config": config,
        "learning_rate": learning_rate,
        "size": size,
    }


class _Parts:
    """update_steps on copies of some rows of a stack, in stacks kept per shape (fresh ones
    would pay for their first-touch allocations at every update)."""

    def __init__(self) -> None:
        self._stacks: dict[tuple[Any, ...], tuple[StackedPolicy, torch.optim.Optimizer]] = {}

    def update(self, message: dict[str, Any]) -> dict[str, Any]:
        flat, config = message["flat"], message["config"]
        key = (len(flat), message["sizes"], message["hidden_sizes"], config.adam_eps)
        if key not in self._stacks:
            policy = StackedPolicy(
                len(flat),
                *message["sizes"],
                hidden_sizes=message["hidden_sizes"],
                _initialise=False,
            )
            self._stacks[key] = policy, make_optimizer(policy, config)
        policy, optimizer = self._stacks[key]
        with torch.no_grad():
            policy.flat_parameters.copy_(torch.from_numpy(flat))
        _load_states(optimizer, range(len(flat)), message["adam"])
        stats = update_steps(
            policy,
            optimizer,
            message["data"],
            message["orders"],
            config,
            message["learning_rate"],
            message["size"],
        )
        return {
            "rows": message["rows"],
            "flat": policy.flat_parameters.numpy().copy(),
            "grad": policy.flat_gradients.numpy().copy(),
            "adam": [_state_arrays(optimizer, r) for r in range(len(flat))],
            "stats": stats,
        }


def _write_back(
    policy: StackedPolicy, optimizer: torch.optim.Optimizer, part: dict[str, Any]
) -> None:
    rows = part["rows"]
    rows_of = slice(rows.start, rows.stop)
    with torch.no_grad():
        policy.flat_parameters[rows_of].copy_(torch.from_numpy(part["flat"]))
        policy.flat_gradients[rows_of].copy_(torch.from_numpy(part["grad"]))
    _load_states(optimizer, rows, part["adam"])


def _load_states(
    optimizer: torch.optim.Optimizer, rows: range, states: list[dict[str, np.ndarray]]
) -> None:
    # the Adam states of _state_arrays, back into the optimiser's policies at rows
    for r, state in zip(rows, states, strict=True):
        tensors = {name: torch.from_numpy(value) for name, value in state.items()}
        load_optimizer_policy_state(optimizer, r, tensors)


def _serve(conn: Connection, parent_end: Connection) -> None:
    from threadpoolctl import threadpool_limits

    parent_end.close()  # this process's copy of the parent's end: EOF here when the parent goes
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    torch.set_num_threads(1)
    with threadpool_limits(limits=1, user_api="blas"):
        parts = _Parts()
        conn.send(("ready", None))
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):  # the parent has gone
                return
            if message is None:
                return
            try:
                conn.send(("ok", parts.update(message)))
            except Exception:
                conn.send(("error", traceback.format_exc()))
