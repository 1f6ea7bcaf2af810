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
"Performance"), while two processes each run at their own core's speed. The worker is spawned
once per process (:func:`shared_worker`) as a fresh interpreter that imports only this
package's training engine, and
until it is ready, or while another thread uses it, updates run whole in this process: the
results are the same either way, only the time differs.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import socket
import subprocess
import sys
import threading
import traceback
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
    that finds it busy, or not ready yet (it imports torch first, about two seconds), runs
    whole in the calling process.
    """

    def __init__(self) -> None:
        # A fresh interpreter running only this module: multiprocessing's spawn would import
        # the caller's main script again in the child (a script without a __main__ guard would
        # run twice), and fork would copy a process that runs physics and BLAS threads.
        ours, theirs = socket.socketpair()
        with theirs:
            self._process = subprocess.Popen(
                [sys.executable, "-c", _CHILD, str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
                env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)},
            )
        self._conn = Connection(ours.detach())
        self._ready = False
        self._lock = threading.Lock()

    def acquire(self) -> bool:
        """Reserve the worker for one update if it is ready and idle; never waits."""
        if not self._lock.acquire(blocking=False):
            return False
        try:
            if not self._ready and self._process.poll() is None and self._conn.poll():
                self._ready = self._receive() == "ready"
        except BaseException:
            self._lock.release()
            raise
        if not self._ready:
            self._lock.release()
        return self._ready

    def split_update_steps(
        self,
        policy: StackedPolicy,
        optimizer: torch.optim.Optimizer,
        data: list[np.ndarray],
        orders: list[np.ndarray],
        config: PPOConfig,
        learning_rate: float,
        size: int,
    ) -> dict[str, np.ndarray]:
        """:func:`pgmm.ppo.update_steps` with rows ``K // 2 + K % 2`` onward in the worker, the
        others here, each on copies (policy rows and their Adam states) written back at the
        end; call after :meth:`acquire` returned True (this releases the worker)."""
        k = policy.num_policies
        here = k - k // 2
        sent = False
        try:
            self._conn.send(
                {
                    "sizes": (policy.obs_dim, policy.act_dim, policy.reward_dim),
                    "hidden_sizes": policy.hidden_sizes,
                    "flat": policy.flat_parameters[here:].numpy().copy(),
                    "adam": [_state_arrays(optimizer, r) for r in range(here, k)],
                    "data": [d[here:] for d in data],
                    "orders": [o[here:] for o in orders],
                    "config": config,
                    "learning_rate": learning_rate,
                    "size": size,
                }
            )
            sent = True
            part = policy.select(range(here))
            part_optimizer = make_optimizer(part, config)
            for r in range(here):
                load_optimizer_policy_state(part_optimizer, r, optimizer_policy_state(optimizer, r))
            stats = update_steps(
                part,
                part_optimizer,
                [d[:here] for d in data],
                [o[:here] for o in orders],
                config,
                learning_rate,
                size,
            )
        except BaseException:
            if sent:  # take the worker's answer off the pipe before it serves another update
                with contextlib.suppress(RuntimeError):
                    self._receive()
            self._lock.release()
            raise
        try:
            remote = self._receive()
        finally:
            self._lock.release()
        with torch.no_grad():
            policy.flat_parameters[:here].copy_(part.flat_parameters)
            policy.flat_parameters[here:].copy_(torch.from_numpy(remote["flat"]))
            policy.flat_gradients[:here].copy_(part.flat_gradients)
            policy.flat_gradients[here:].copy_(torch.from_numpy(remote["grad"]))
        for r in range(here):
            load_optimizer_policy_state(optimizer, r, optimizer_policy_state(part_optimizer, r))
        for r, state in enumerate(remote["adam"], start=here):
            tensors = {name: torch.from_numpy(value) for name, value in state.items()}
            load_optimizer_policy_state(optimizer, r, tensors)
        return {
            name: np.concatenate([values, remote["stats"][name]]) for name, values in stats.items()
        }

    def _receive(self) -> Any:
        try:
            status, value = self._conn.recv()
        except (EOFError, OSError):
            try:
                code = self._process.wait(1.0)
            except subprocess.TimeoutExpired:
                code = None
            raise RuntimeError(f"update worker: the process ended (exit code {code})") from None
        if status == "error":
            raise RuntimeError(f"update worker: the update failed there:\n{value}")
        return value

    def close(self) -> None:
        """Stop the worker process."""
        if self._process.poll() is None:
            with contextlib.suppress(OSError):
                self._conn.send(None)
            try:
                self._process.wait(5.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._conn.close()


_shared: UpdateWorker | None = None
_shared_lock = threading.Lock()


def shared_worker() -> UpdateWorker | None:
    """This process's update worker, started at the first call (None if no process can be
    started); it stops when this process exits."""
    global _shared
    with _shared_lock:
        if _shared is None:
            try:
                _shared = UpdateWorker()
            except OSError:  # no processes or file descriptors left
                return None
            atexit.register(_shared.close)
        return _shared


def _state_arrays(optimizer: torch.optim.Optimizer, k: int) -> dict[str, np.ndarray]:
    return {name: value.numpy() for name, value in optimizer_policy_state(optimizer, k).items()}


_CHILD = "import sys; from pgmm.update_worker import _serve; _serve(int(sys.argv[1]))"


def _serve(fd: int) -> None:
    from threadpoolctl import threadpool_limits

    conn = Connection(fd)
    torch.set_num_threads(1)
    with threadpool_limits(limits=1, user_api="blas"):
        make_optimizer(StackedPolicy(1, 1, 1, 1), _default_config())  # torch.optim's imports
        conn.send(("ready", "ready"))
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):  # the parent has gone
                return
            if message is None:
                return
            try:
                conn.send(("ok", _update_part(message)))
            except Exception:
                conn.send(("error", traceback.format_exc()))


def _default_config() -> PPOConfig:
    from pgmm.config import PPOConfig

    return PPOConfig()


def _update_part(message: dict[str, Any]) -> dict[str, Any]:
    flat = message["flat"]
    config = message["config"]
    policy = StackedPolicy(
        len(flat), *message["sizes"], hidden_sizes=message["hidden_sizes"], _initialise=False
    )
    with torch.no_grad():
        policy.flat_parameters.copy_(torch.from_numpy(flat))
    optimizer = make_optimizer(policy, config)
    for r, state in enumerate(message["adam"]):
        tensors = {name: torch.from_numpy(value) for name, value in state.items()}
        load_optimizer_policy_state(optimizer, r, tensors)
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
        "flat": policy.flat_parameters.numpy(),
        "grad": policy.flat_gradients.numpy(),
        "adam": [_state_arrays(optimizer, r) for r in range(len(flat))],
        "stats": stats,
    }
