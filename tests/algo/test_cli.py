"""The `pgmm` command line, in process, on the toy env (and one real env)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pgmm.cli import main

TINY = [
    "--steps-per-task", "64", "--num-envs", "2", "--update-epochs", "1",
    "--num-minibatches", "2", "--num-tasks", "3", "--candidates", "8",
    "--augment-preferences", "2",
]  # flags beside their values  # fmt: skip


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    code = main(
        ["train", "--env", "mo-ToyPointMass-v0", "--total-steps", "1.024e3", "--out", str(out),
         "--quiet", *TINY]
    )  # flags beside their values  # fmt: skip
    assert code == 0
    return out


def test_eval_prints_the_front(trained_run, capsys):
    assert (trained_run / "archive.json").exists()
    assert main(["eval", str(trained_run)]) == 0
    out = capsys.readouterr().out
    assert "hypervolume" in out
    assert "sparsity" in out
    assert "F1" in out


def test_train_output(tmp_path, capsys):
    code = main(
        ["train", "--env", "mo-ToyPointMass-v0", "--total-steps", "512", "--out",
         str(tmp_path / "r"), "--quiet", "--seed", "3", *TINY]
    )  # flags beside their values  # fmt: skip
    assert code == 0
    captured = capsys.readouterr()
    assert "Pareto front" in captured.out
    assert "learning steps" in captured.out
    assert "iteration 1:" in captured.err
    config = json.loads((tmp_path / "r" / "config.json").read_text())["config"]
    assert config["run"]["seed"] == 3
    assert config["run"]["total_steps"] == 512
    assert config["ppo"]["steps_per_task"] == 64


def test_toml_config_and_command_line_precedence(tmp_path):
    toml = tmp_path / "run.toml"
    toml.write_text(
        '[run]\nenv_id = "mo-ToyPointMass-v0"\ntotal_steps = 512\nseed = 7\n'
        "[ppo]\nsteps_per_task = 64\nnum_envs = 2\nnum_minibatches = 2\nupdate_epochs = 1\n"
        "[algorithm]\nnum_tasks = 3\ncandidates = 8\naugment_preferences = 0\n"
    )
    out = tmp_path / "r"
    assert main(["train", "--config", str(toml), "--seed", "9", "--out", str(out), "--quiet"]) == 0
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["run"]["seed"] == 9  # the command line wins
    assert config["algorithm"]["augment_preferences"] == 0  # the file wins over the default


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--env", "mo-Hoper-v3"], "--env: unknown environment 'mo-Hoper-v3'; did you mean"),
        (["train", "--env", "mo-ToyPointMass-v0", "--total-steps", "0"], "--total-steps: expected a positive integer, got 0"),
        (["train", "--env", "mo-ToyPointMass-v0", "--total-steps", "lots"], "--total-steps: expected a whole number"),
        (["train", "--gamma", "2"], "gamma: expected a value in"),
        (["train", "--config", "/nonexistent/run.toml"], "--config: /nonexistent/run.toml does not exist"),
        (["train", "--resume", "/nonexistent/run"], "is not a folder"),
        (["eval", "/nonexistent/run"], "is not a folder"),
    ],
)  # one case a line: argv, then the message  # fmt: skip
def test_bad_input_is_named_before_any_work(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_errors_name_the_option_given_and_the_key_of_the_file(tmp_path, capsys):
    toml = tmp_path / "run.toml"
    toml.write_text('[run]\nenv_id = "mo-ToyPointMass-v0"\ntotal_steps = 0\n')
    assert main(["train", "--config", str(toml)]) == 2
    err = capsys.readouterr().err
    assert "pgmm train: error: total_steps: expected a positive integer, got 0" in err
    assert main(["train", "--config", str(toml), "--total-steps", "-3"]) == 2
    assert "error: --total-steps: expected a positive integer, got -3" in capsys.readouterr().err
    bench = ["bench", "--out", str(tmp_path / "b"), "--total-steps", "1e4", "--dry-run"]
    assert main([*bench, "--envs", "mo-Nowhere-v0"]) == 2
    assert "error: --envs: unknown environment 'mo-Nowhere-v0'" in capsys.readouterr().err
    assert main([*bench, "--algos", "dqn"]) == 2
    assert "error: --algos: unknown algorithm 'dqn'" in capsys.readouterr().err
    assert main([*bench, "--total-steps", "many"]) == 2
    assert "error: --total-steps: expected a whole number, got 'many'" in capsys.readouterr().err
    assert main(["bench", "--out", str(tmp_path / "b"), "--dry-run"]) == 2
    assert "error: --total-steps: required without a preset" in capsys.readouterr().err


def test_choice_options_list_their_choices(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["train", "--objective-estimate", "guess"])
    assert stop.value.code == 2
    assert "invalid choice: 'guess' (choose from" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--algo", "moead", "--help"])
    assert "--scalarisation {weighted-sum,tchebycheff}" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ("0.5,0.3,0.2", "--weights: expected 2 weights per preference (one per objective), got 3"),
        ("1.5,-0.5", "--weights: expected non-negative weights summing to 1, got [1.5, -0.5]"),
        (
            "0.5,0.6",
            "--weights: expected non-negative weights summing to 1, got [0.5, 0.6] (sum 1.1)",
        ),
        ("0.5,nan", "--weights: expected finite values"),
        ("a,b", "--weights: expected comma-separated numbers"),
    ],
)
def test_adapt_checks_the_weights(trained_run, weights, message, capsys):
    assert main(["adapt", str(trained_run), "--weights", weights]) == 2
    assert message in capsys.readouterr().err


def test_adapt_from_the_meta_policy_and_from_scratch(trained_run, tmp_path, capsys):
    for init in ("meta", "random"):
        save = tmp_path / f"{init}.pt"
        argv = ["adapt", str(trained_run), "--weights", "0.3,0.7", "--iterations", "2",
                "--init", init, "--save", str(save)]  # flags beside their values  # fmt: skip
        assert main(argv) == 0
        out = capsys.readouterr().out
        assert "objective vector:" in out
        assert save.exists()


def test_plot_writes_a_png(trained_run, tmp_path):
    png = tmp_path / "front.png"
    assert main(["plot", str(trained_run), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_resume_a_finished_run_with_a_larger_budget(tmp_path, capsys):
    out = tmp_path / "r"
    base = ["--env", "mo-ToyPointMass-v0", "--out", str(out), "--quiet", *TINY]
    assert main(["train", "--total-steps", "512", *base]) == 0
    assert main(["train", "--resume", str(out), "--total-steps", "1024", "--quiet"]) == 0
    assert "1024 learning steps" in capsys.readouterr().out


def test_envs_lists_the_seven_benchmarks(capsys):
    assert main(["envs"]) == 0
    out = capsys.readouterr().out
    for env_id in ("mo-HalfCheetah-v2", "mo-Hopper-v3", "mo-Humanoid-v2"):
        assert env_id in out
    assert "run, jump, energy" in out


def test_train_on_a_real_env(tmp_path, capsys):
    argv = ["train", "--env", "mo-HalfCheetah-v2", "--total-steps", "512", "--out",
            str(tmp_path / "c"), "--quiet", *TINY]  # flags beside their values  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "hypervolume" in out
    header = next(line for line in out.splitlines() if line.strip().startswith("#"))
    assert header.split()[-3:] == ["run", "energy", "step"]  # the env's objective names


def test_resume_keeps_the_new_budget_and_refuses_other_changes(tmp_path, capsys):
    out = tmp_path / "r"
    base = ["--env", "mo-ToyPointMass-v0", "--out", str(out), "--quiet", *TINY]
    assert main(["train", "--total-steps", "512", *base]) == 0
    assert main(["train", "--resume", str(out), "--total-steps", "1024", "--quiet"]) == 0
    assert json.loads((out / "config.json").read_text())["config"]["run"]["total_steps"] == 1024
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--quiet"]) == 0  # nothing left to do
    assert "1024 learning steps" in capsys.readouterr().out
    assert main(["train", "--resume", str(out), "--eval-episodes", "5"]) == 2
    assert "only --total-steps and --threads may change (got --eval-episodes)" in (
        capsys.readouterr().err
    )
    assert main(["train", "--resume", str(out), "--algo", "ra"]) == 2


def test_a_diverged_run_ends_with_a_message_not_a_traceback(tmp_path, capsys):
    argv = ["train", "--env", "mo-ToyNaN-v0", "--algo", "ra", "--total-steps", "2048",
            "--out", str(tmp_path / "nan"), "--quiet", *TINY[:8]]  # flags beside their values  # fmt: skip
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "training stopped:" in err
    assert "non-finite" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("normalize", ["--normalize-obs", "--no-normalize-obs"])
def test_eval_reproduces_the_archived_objectives(tmp_path, normalize, capsys):
    from pgmm.adaptation import evaluate_run
    from pgmm.runs import RunFolder

    out = tmp_path / "c"
    argv = ["train", "--env", "mo-HalfCheetah-v2", "--total-steps", "512", "--out", str(out),
            "--quiet", normalize, *TINY]  # flags beside their values  # fmt: skip
    assert main(argv) == 0
    stored = json.loads((out / "archive.json").read_text())["entries"]
    again = evaluate_run(RunFolder.open(out))
    # deterministic policy, deterministic start: the same numbers
    np.testing.assert_allclose(
        sorted(map(tuple, again.objectives)), sorted(tuple(e["objectives"]) for e in stored)
    )


def _imported_modules(*args: str) -> set[str]:
    """Top-level names of the modules ``python -m pgmm ARGS`` imports (-X importtime)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "pgmm", *args],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    names = [line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines()]
    return {name for name in names if name and not name.startswith("import time")}


@pytest.mark.parametrize("args", [["--help"], ["train", "--help"], ["envs"]])
def test_help_and_envs_start_without_torch_or_rendering(args):
    modules = _imported_modules(*args)
    assert "pgmm.cli" in modules  # the list is real
    for heavy in ("torch", "gymnasium.envs.mujoco.mujoco_rendering", "glfw", "OpenGL"):
        assert heavy not in modules, f"pgmm {' '.join(args)} imports {heavy}"
