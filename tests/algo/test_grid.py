"""The bench grid's executors without Ray: the local pool, the progress display, failures,
physics threads, `--dry-run`, and `--backend ray` where Ray is missing."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pgmm.bench import grid_runs, make_plan, run_bench
from pgmm.cli import main
from pgmm.config import PPOConfig, RAConfig, RunConfig
from pgmm.envs import physics_threads
from pgmm.executors import GridError, GridProgress, GridRun
from pgmm.runs import read_run_files, write_run_files
from pgmm.settings import Settings
from pgmm.trainer import train
from pgmm.workbench import Workbench

TINY_PPO = {"steps_per_task": 64, "num_envs": 2, "update_epochs": 1, "num_minibatches": 2}


def _toy_plan(envs=("mo-ToyPointMass-v0", "mo-ToyPointMass3-v0"), seeds=2, total_steps=384):
    return make_plan(
        envs=list(envs),
        algos=["ra"],
        seeds=seeds,
        total_steps=total_steps,
        ppo_overrides=TINY_PPO,
        algorithm_configs={"ra": RAConfig(num_tasks=3)},
    )


@pytest.mark.slow
def test_a_pool_of_two_gives_the_table_of_one_process(tmp_path):
    plan = _toy_plan()
    logs: dict[int, list[str]] = {1: [], 2: []}
    tables = {}
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        tables[jobs] = run_bench(plan, out, jobs=jobs, log=logs[jobs].append)
        assert (out / "table.csv").exists()
        for run in (out / "runs").glob("*/*/*"):
            done = json.loads((run / "done.json").read_text())
            assert done["resumed_from_steps"] == 0
            assert done["learning_steps"] == 384
    assert tables[1] == tables[2]
    assert (tmp_path / "jobs1" / "table.csv").read_text() == (
        tmp_path / "jobs2" / "table.csv"
    ).read_text()
    for jobs in (1, 2):
        assert sum(line.startswith("run: runs/") for line in logs[jobs]) == 4
        assert sum(line.startswith("finished: runs/") for line in logs[jobs]) == 4
    assert logs[2][0].startswith("grid: 4 runs (2 environments x 1 algorithms x 2 seeds)")


def test_one_failed_run_does_not_stop_the_others(tmp_path):
    # mo-ToyNaN-v0's rewards turn NaN after 150 steps of a vector env: in the evaluation of the
    # 4th iteration. That run stops; the others finish.
    plan = _toy_plan(envs=("mo-ToyPointMass-v0", "mo-ToyNaN-v0"), seeds=1, total_steps=768)
    log: list[str] = []
    with pytest.raises(GridError, match=r"1 of 2 runs failed \(mo-ToyNaN-v0/ra/s0: Training"):
        run_bench(plan, tmp_path, log=log.append)
    assert (tmp_path / "runs/mo-ToyPointMass-v0/ra/s0/done.json").exists()
    assert not (tmp_path / "runs/mo-ToyNaN-v0/ra/s0/done.json").exists()
    assert "| mo-ToyNaN-v0 | H | — |" in (tmp_path / "table.md").read_text()
    assert any(line.startswith("failed: runs/mo-ToyNaN-v0/ra/s0") for line in log)


def test_a_grid_may_resume_with_other_threads_but_not_other_settings(tmp_path):
    plan = _toy_plan(seeds=1)
    run_bench(plan, tmp_path, log=lambda _: None, threads=1)
    finished, todo = grid_runs(plan, tmp_path, threads=3)
    assert len(finished) == 2
    assert not todo
    other = make_plan(
        envs=list(plan.envs),
        algos=["ra"],
        seeds=1,
        total_steps=768,
        ppo_overrides=TINY_PPO,
        algorithm_configs={"ra": RAConfig(num_tasks=3)},
    )
    with pytest.raises(ValueError, match="holds a run with other settings"):
        grid_runs(other, tmp_path)


def _run(rel, budget, done=0):
    env, algo, seed = rel.split("/")[1:]
    return GridRun(env, algo, int(seed[1:]), {}, rel, budget, 1, done)


def test_the_progress_line_counts_runs_and_steps(tmp_path):
    runs = [
        _run("runs/e/a/s0", 1000),
        _run("runs/e/a/s1", 1000, done=400),
        _run("runs/e/b/s0", 600),
    ]
    stream = (tmp_path / "progress.txt").open("w")
    log: list[str] = []
    progress = GridProgress(runs, finished=2, log=log.append, stream=stream, interval=0.0)
    assert progress.line().startswith("grid: 2/5 finished, 0 running, 3 pending |")
    assert "2,200 steps left" in progress.line()
    progress.started("runs/e/a/s1", 400)
    progress.advanced("runs/e/a/s1", 700)
    progress.advanced("runs/e/a/s0", 500)
    line = progress.line()
    assert line.startswith("grid: 2/5 finished, 2 running, 1 pending |")
    assert "1,400 steps left" in line
    assert progress.rate() > 0  # 800 steps learned since the grid started
    assert "ETA ?" not in line
    # a retried run resumes from an older checkpoint: the work done still counts
    progress.advanced("runs/e/a/s0", 300)
    assert "1,600 steps left" in progress.line()
    progress.finished("runs/e/a/s0", {"learning_steps": 1000, "hypervolume": 2.0, "sparsity": 0.5})
    progress.failed("runs/e/b/s0", "TrainingDivergedError: NaN")
    assert progress.line().startswith("grid: 3/5 finished, 1 running, 0 pending, 1 failed |")
    progress.tick(force=True)
    progress.close()
    stream.close()
    assert log == [
        "run: runs/e/a/s1 (resumes at 400 steps)",
        "run: runs/e/a/s0",
        "finished: runs/e/a/s0 (H 2, S 0.5)",
        "failed: runs/e/b/s0: TrainingDivergedError: NaN",
    ]
    assert len((tmp_path / "progress.txt").read_text().splitlines()) == 2


def test_run_files_round_trip_in_a_resumable_order(tmp_path):
    settings = Settings(
        "ra",
        RunConfig(env_id="mo-ToyPointMass-v0", total_steps=384),
        PPOConfig(**TINY_PPO),
        RAConfig(num_tasks=3),
    )
    train(settings, tmp_path / "a", progress="none", tensorboard=False)
    files = read_run_files(tmp_path / "a")
    assert set(files) == {
        "config.json",
        "metrics.csv",
        "archive.json",
        "policies.pt",
        "checkpoint.pt",
    }
    files["done.json"] = b"{}\n"
    write_run_files(tmp_path / "b", files, last=("done.json",))
    assert read_run_files(tmp_path / "b") == files
    written = sorted((tmp_path / "b").iterdir(), key=lambda p: p.stat().st_mtime_ns)
    assert [p.name for p in written][:2] == ["config.json", "checkpoint.pt"]
    assert written[-1].name == "done.json"
    assert read_run_files(tmp_path / "nothing") == {}
    write_run_files(tmp_path / "d", {"tensorboard/events.1": b"x", "config.json": b"{}"})
    assert read_run_files(tmp_path / "d") == {"config.json": b"{}", "tensorboard/events.1": b"x"}
    for bad in ("../x", "/etc/x", "a/../../x", ".hidden", ""):
        with pytest.raises(ValueError, match="expected relative paths inside the run folder"):
            write_run_files(tmp_path / "c", {bad: b""})


def test_physics_threads_reach_the_vector_env_and_do_not_change_the_run():
    assert physics_threads(1, 24) == 1
    assert physics_threads(16, 3) == 3
    run = RunConfig(env_id="mo-HalfCheetah-v2", total_steps=768, threads=2)
    bench = Workbench(run, PPOConfig(**TINY_PPO))
    try:
        assert bench._make_vector_env(4).num_threads == 2
        assert bench._make_vector_env(1).num_threads == 1
    finally:
        bench.close()
    archives = []
    for threads in (1, 2):
        settings = Settings(
            "ra",
            RunConfig(env_id="mo-HalfCheetah-v2", total_steps=384, threads=threads),
            PPOConfig(**TINY_PPO),
            RAConfig(num_tasks=3),
        )
        archive = train(settings, None, progress="none").archive
        archives.append(archive.objectives.tolist())
    assert archives[0] == archives[1]
    with pytest.raises(ValueError, match=r"^threads: expected a positive integer or None, got 0"):
        RunConfig(threads=0)


def test_dry_run_prints_the_budget_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", "--preset", "paper", "--out", str(out), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "grid: 140 runs (7 environments x 4 algorithms x 5 seeds)" in text
    assert "8,160,000,000 learning steps in all" in text
    assert "0 finished, 140 to run" in text
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--address", "127.0.0.1:6379"], "--address: only with --backend ray"),
        (["--threads", "0"], "--threads: expected a positive number, got 0"),
        (["--max-retries", "-1"], "--max-retries: expected 0 or more, got -1"),
    ],
)
def test_bad_grid_options_are_named(tmp_path, argv, message, capsys):
    code = main(["bench", "--preset", "quick", "--out", str(tmp_path), "--dry-run", *argv])
    assert code == 2
    assert message in capsys.readouterr().err


def test_backend_ray_without_ray_says_how_to_install_it(tmp_path):
    # `sys.modules["ray"] = None` makes `import ray` fail as in an env without the extra (the
    # `algo` tox env has none; this also holds where Ray happens to be installed).
    code = (
        "import sys; sys.modules['ray'] = None; from pgmm.cli import main; "
        f"sys.exit(main(['bench', '--preset', 'quick', '--out', {str(tmp_path / 'b')!r}, "
        "'--backend', 'ray']))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stdout == ""
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert "Ray is not installed" in lines[0]
    assert "pip install" in lines[0]
    assert "pgmm-algo[ray]" in lines[0]
    assert not (tmp_path / "b").exists()


def test_resume_may_change_the_threads(tmp_path, capsys):
    out = str(tmp_path / "r")
    argv = ["train", "--env", "mo-ToyPointMass-v0", "--total-steps", "384", "--out", out,
            "--quiet", "--algo", "ra", "--num-tasks", "3", "--steps-per-task", "64",
            "--num-envs", "2", "--update-epochs", "1", "--num-minibatches", "2"]  # flags beside their values  # fmt: skip
    assert main(argv) == 0
    assert main(["train", "--resume", out, "--threads", "2", "--total-steps", "768"]) == 0
    config = json.loads((tmp_path / "r" / "config.json").read_text())["config"]
    assert config["run"]["threads"] == 2
    assert config["run"]["total_steps"] == 768
