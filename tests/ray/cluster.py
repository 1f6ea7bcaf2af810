"""A real Ray cluster on 127.0.0.1 for the tests of `pgmm bench --backend ray`: start, find, stop.

The cluster is started with `ray start --head` in a temporary folder of its own and stopped in
teardown, also when a test fails. `ray stop` would stop every Ray on the machine (it matches
processes by name), so teardown stops only this cluster's processes: those whose command line
holds its temporary folder, and everything they started (the workers rename themselves
`ray::...`, but they are the raylet's children).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Cluster:
    address: str
    temp_dir: Path
    env: dict[str, str]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_executable() -> str:
    beside = Path(sys.executable).parent / "ray"
    found = str(beside) if beside.exists() else shutil.which("ray")
    if found is None:
        raise RuntimeError("the `ray` command is not installed beside this Python")
    return found


def _processes() -> dict[int, tuple[int, str, str]]:
    """pid -> (parent pid, state, command line) of every process."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="utf-8", errors="replace") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmdline = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        table[int(entry)] = (int(fields[1]), fields[0], cmdline)
    return table


def cluster_pids(temp_dir: Path) -> set[int]:
    """Live processes of the cluster whose temporary folder is ``temp_dir``."""
    ray_dir = importlib.util.find_spec("ray").submodule_search_locations[0]
    table = _processes()
    children: dict[int, list[int]] = {}
    for pid, (ppid, _, _) in table.items():
        children.setdefault(ppid, []).append(pid)
    tag = str(temp_dir)
    roots = [
        pid
        for pid, (_, _, cmdline) in table.items()
        if tag in cmdline and ray_dir in cmdline and pid != os.getpid()
    ]
    found: set[int] = set()
    stack = list(roots)
    while stack:
        pid = stack.pop()
        if pid not in found:
            found.add(pid)
            stack += children.get(pid, [])
    return {pid for pid in found if table[pid][1] != "Z"}


def stop_cluster(temp_dir: Path, *, grace: float = 5.0) -> None:
    """SIGTERM the cluster's processes, then SIGKILL what is left after ``grace`` seconds."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in cluster_pids(temp_dir):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
        deadline = time.monotonic() + grace
        while cluster_pids(temp_dir) and time.monotonic() < deadline:
            time.sleep(0.1)
        if not cluster_pids(temp_dir):
            return


def start_cluster(temp_dir: Path) -> Cluster:
    """A 2-CPU Ray head node on 127.0.0.1 in ``temp_dir``: no dashboard, no usage stats."""
    port = _free_port()
    env = dict(os.environ)
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    # On Linux Ray would advertise the machine's network address even for --node-ip-address
    # 127.0.0.1; this switch (Ray's single-machine mode on Windows and macOS) keeps every
    # address of the cluster on the loopback interface.
    env["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    # Token authentication with a token of its own (cluster and driver alike), so that the
    # test neither depends on nor touches ~/.ray/auth_token.
    env["RAY_AUTH_MODE"] = "token"
    env["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    command = [
        _ray_executable(),
        "start",
        "--head",
        f"--port={port}",
        "--num-cpus=2",
        f"--temp-dir={temp_dir}",
        "--include-dashboard=false",
        "--disable-usage-stats",
        "--node-ip-address=127.0.0.1",
    ]
    started = subprocess.run(command, env=env, capture_output=True, text=True, timeout=180)
    if started.returncode != 0:
        raise RuntimeError(f"ray start failed:\n{started.stdout}\n{started.stderr}")
    return Cluster(address=f"127.0.0.1:{port}", temp_dir=temp_dir, env=env)
