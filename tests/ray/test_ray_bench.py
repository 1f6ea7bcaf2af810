"""`pgmm bench --backend ray` on a real 2-CPU Ray cluster: same table as the local backend,
a killed worker is retried and resumes, an interrupted driver resumes without redoing runs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.ray.cluster import Cluster, _processes, cluster_pids

pytestmark = [pytest.mark.ray, pytest.mark.slow]

# Walker2d and Hopper end an episode when the robot falls: short evaluation episodes.
ENVS = ("mo-Walker2d-v2", "mo-Hopper-v2")
ALGOS = ("ra", "pg-meta-morl")
SEEDS = (0, 1)
# 2 envs x 2 algorithms x 2 seeds; 4 iterations of a few hundred steps per run.
GRID = [
    "--envs", ",".join(ENVS), "--algos", ",".join(ALGOS), "--seeds", str(len(SEEDS)),
    "--total-steps", "1792", "--steps-per-task", "64",
]  # flags beside their values  # fmt: skip
RUNS = [f"runs/{env}/{algo}/s{seed}" for env in ENVS for algo in ALGOS for seed in SEEDS]
# What a run's done.json says about its results (not how it got there).
RESULT_KEYS = ("hypervolume", "sparsity", "archive_size", "learning_steps", "eval_steps")


def _bench(out: Path, *options: str) -> list[str]:
    return [sys.executable, "-m", "pgmm", "bench", *GRID, "--out", str(out), *options]


def _ray_options(cluster: Cluster) -> list[str]:
    # One CPU a run, so the 2-CPU cluster runs two at once; every iteration is sent back.
    return ["--backend", "ray", "--address", cluster.address, "--threads", "1", "--sync-every", "0"]


def _interruptible() -> None:
    """Ctrl-C's default in the child: a shell starts background jobs (CI, ``nohup ... &``) with
    SIGINT ignored, children inherit that, and Python then never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run(command: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{command} failed:\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="session")
def local_reference(tmp_path_factory) -> Path:
    """The grid run by the local backend (a pool of 2 processes)."""
    out = tmp_path_factory.mktemp("local") / "bench"
    _run(_bench(out, "--jobs", "2"))
    return out


def assert_same_results(out: Path, reference: Path) -> None:
    assert (out / "table.md").read_text() == (reference / "table.md").read_text()
    assert (out / "table.csv").read_text() == (reference / "table.csv").read_text()
    for rel in RUNS:
        mine, theirs = out / rel, reference / rel
        assert sorted(p.name for p in mine.iterdir() if not p.name.startswith(".")) == sorted(
            p.name for p in theirs.iterdir() if not p.name.startswith(".")
        ), rel
        assert (mine / "archive.json").read_text() == (theirs / "archive.json").read_text(), rel
        done, expected = (json.loads((f / "done.json").read_text()) for f in (mine, theirs))
        assert {k: done[k] for k in RESULT_KEYS} == {k: expected[k] for k in RESULT_KEYS}, rel


def _worker_of(cluster: Cluster, rel: str) -> int | None:
    """pid of the cluster's worker process running the task of run ``rel`` (Ray titles it)."""
    env, algo, seed = rel.split("/")[1:]
    title = f"ray::pgmm {env}/{algo}/{seed}"
    pids = cluster_pids(cluster.temp_dir)
    for pid, (_, _, cmdline) in _processes().items():
        if pid in pids and cmdline.strip() == title:
            return pid
    return None


def _grid_workers(cluster: Cluster) -> list[int]:
    pids = cluster_pids(cluster.temp_dir)
    return [p for p, (_, _, c) in _processes().items() if p in pids and c.startswith("ray::pgmm ")]


def test_the_ray_grid_equals_the_local_grid(ray_cluster, local_reference, tmp_path):
    out = tmp_path / "bench"
    done = _run(_bench(out, *_ray_options(ray_cluster)), env=ray_cluster.env)
    assert "grid: 8 runs (2 environments x 2 algorithms x 2 seeds), 14,336 learning steps" in (
        done.stdout
    )
    assert sum(line.startswith("finished: runs/") for line in done.stdout.splitlines()) == 8
    assert "grid: 8/8 finished, 0 running, 0 pending" in done.stderr
    assert_same_results(out, local_reference)


def test_a_killed_worker_is_retried_and_its_run_resumes(ray_cluster, local_reference, tmp_path):
    out = tmp_path / "bench"
    proc = subprocess.Popen(
        _bench(out, *_ray_options(ray_cluster), "--max-retries", "2"),
        env=ray_cluster.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    victim = None
    try:
        deadline = time.monotonic() + 300
        while victim is None and proc.poll() is None and time.monotonic() < deadline:
            for rel in RUNS:
                folder = out / rel
                # Mid-run: the driver holds a checkpoint of it, and it is not finished.
                if (folder / "checkpoint.pt").exists() and not (folder / "done.json").exists():
                    pid = _worker_of(ray_cluster, rel)
                    if pid is not None:
                        os.kill(pid, signal.SIGKILL)
                        victim = rel
                        break
            time.sleep(0.02)
        output, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert victim is not None, "no run was caught mid-way to kill its worker"
    assert proc.returncode == 0, output
    summary = json.loads((out / victim / "done.json").read_text())
    assert summary["resumed_from_steps"] > 0  # the retry resumed, it did not start over
    assert f"retry: {victim} (attempt 2," in output
    assert_same_results(out, local_reference)


def test_an_interrupted_driver_resumes_without_redoing_finished_runs(
    ray_cluster, local_reference, tmp_path
):
    out = tmp_path / "bench"
    log = tmp_path / "first.log"
    with log.open("w") as sink:
        proc = subprocess.Popen(
            _bench(out, *_ray_options(ray_cluster)),
            env=ray_cluster.env,
            stdout=sink,
            stderr=subprocess.STDOUT,
            preexec_fn=_interruptible,
        )
        try:
            deadline = time.monotonic() + 300
            while proc.poll() is None and time.monotonic() < deadline:
                if len(list(out.glob("runs/*/*/*/done.json"))) >= 2:
                    break
                time.sleep(0.02)
            assert proc.poll() is None, "the grid ended before it could be interrupted"
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=120) == 130, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert "pgmm bench: interrupted" in log.read_text()
    finished = {
        rel: (out / rel / "done.json") for rel in RUNS if (out / rel / "done.json").exists()
    }
    assert 2 <= len(finished) < len(RUNS)
    before = {rel: (f.read_bytes(), f.stat().st_mtime_ns) for rel, f in finished.items()}
    # The driver cancelled its tasks: none of them goes on training on the cluster.
    deadline = time.monotonic() + 30
    while _grid_workers(ray_cluster) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _grid_workers(ray_cluster) == []

    rerun = _run(_bench(out, *_ray_options(ray_cluster)), env=ray_cluster.env)
    for rel in finished:
        assert f"skip (finished): {out / rel}" in rerun.stdout
        assert f"run: {rel}" not in rerun.stdout
    assert sum(line.startswith("run: runs/") for line in rerun.stdout.splitlines()) == len(
        RUNS
    ) - len(finished)
    after = {rel: (f.read_bytes(), f.stat().st_mtime_ns) for rel, f in finished.items()}
    assert after == before
    assert_same_results(out, local_reference)


def test_more_threads_than_any_node_has_is_refused(ray_cluster, tmp_path):
    command = _bench(tmp_path / "b", "--backend", "ray", "--address", ray_cluster.address)
    done = subprocess.run(
        [*command, "--threads", "3"],
        env=ray_cluster.env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2, done.stderr
    assert (
        "pgmm bench: error: --threads: each run asks for 3 CPUs, more than the largest node "
        "of the cluster has (2)"
    ) in done.stderr
    assert "Traceback" not in done.stderr
