"""TensorBoard logs of a run, read back with TensorBoard's own reader (tox installs tensorboard
in the algo environment only)."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pytest

from pgmm.cli import main
from pgmm.tensorboard_log import resolve_log_dir, scalar_tag

TOY = [
    "--env", "mo-ToyPointMass-v0", "--algo", "ra", "--num-tasks", "3", "--steps-per-task", "64",
    "--num-envs", "2", "--update-epochs", "1", "--num-minibatches", "2", "--quiet",
]  # flags beside their values  # fmt: skip


def test_where_the_logs_go():
    run = Path("runs/a")
    assert resolve_log_dir(None, run, installed=True) == run / "tensorboard"
    assert resolve_log_dir(None, run, installed=False) is None  # quietly off
    assert resolve_log_dir(None, None, installed=True) is None  # no run folder, no default
    assert resolve_log_dir(False, run, installed=True) is None
    assert resolve_log_dir(True, run, installed=True) == run / "tensorboard"
    assert resolve_log_dir("tb/x", run, installed=True) == Path("tb/x")
    with pytest.raises(ValueError, match=r"^tensorboard: the tensorboard package is not inst"):
        resolve_log_dir(True, run, installed=False)
    with pytest.raises(ValueError, match=r"^tensorboard: the tensorboard package is not inst"):
        resolve_log_dir("tb/x", run, installed=False)
    with pytest.raises(ValueError, match=r"^tensorboard: True logs into the run folder"):
        resolve_log_dir(True, None, installed=True)


def _metrics(run):
    with (run / "metrics.csv").open(newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _scalars(log_dir):
    event_accumulator = pytest.importorskip(
        "tensorboard.backend.event_processing.event_accumulator"
    )
    reader = event_accumulator.EventAccumulator(str(log_dir))
    reader.Reload()
    tags = reader.Tags()
    scalars = {tag: [(e.step, e.value) for e in reader.Scalars(tag)] for tag in tags["scalars"]}
    texts = [
        value.decode()
        for tag in tags["tensors"]
        for event in reader.Tensors(tag)
        for value in event.tensor_proto.string_val
    ]
    return scalars, texts


def _assert_logs_equal_metrics(log_dir, rows):
    scalars, texts = _scalars(log_dir)
    columns = [c for c in rows[0] if c != "learning_steps"]
    assert sorted(scalars) == sorted(scalar_tag(c) for c in columns)
    steps = [int(row["learning_steps"]) for row in rows]
    for column in columns:
        logged = scalars[scalar_tag(column)]
        assert [step for step, _ in logged] == steps  # each iteration exactly once, in order
        for (_, value), row in zip(logged, rows, strict=True):
            assert value == pytest.approx(row[column], rel=1e-6)  # stored as float32
    assert any('"env_id": "mo-ToyPointMass-v0"' in text for text in texts)  # the settings


def test_on_by_default_into_the_run_folder(tmp_path):
    pytest.importorskip("tensorboard")
    run = tmp_path / "run"
    assert main(["train", *TOY, "--total-steps", "768", "--out", str(run)]) == 0
    rows = _metrics(run)
    assert len(rows) >= 2
    _assert_logs_equal_metrics(run / "tensorboard", rows)


def test_an_explicit_folder_and_a_resumed_run_log_each_iteration_once(tmp_path):
    pytest.importorskip("tensorboard")
    from pgmm.settings import Settings
    from pgmm.trainer import train

    run, board = tmp_path / "run", tmp_path / "tb"
    assert main(["train", *TOY, "--total-steps", "384", "--out", str(run),
                 "--tensorboard", str(board)]) == 0  # flags beside their values  # fmt: skip
    assert not (run / "tensorboard").exists()
    first = _metrics(run)
    # as if a killed process had logged an iteration its checkpoint never got
    from torch.utils.tensorboard import SummaryWriter

    stray = SummaryWriter(str(board))
    stray.add_scalar(scalar_tag("hypervolume"), -1.0, int(first[-1]["learning_steps"]) + 64)
    stray.close()
    # a larger budget, resumed: the history is written again under a purge of the old files
    from pgmm.runs import RunFolder

    settings = Settings.from_dict(RunFolder.open(run).config())
    settings = dataclasses.replace(
        settings, run=dataclasses.replace(settings.run, total_steps=1152)
    )
    train(settings, run, resume=True, progress="none", tensorboard=board)
    rows = _metrics(run)
    assert len(rows) > len(first)
    assert len(list(board.glob("events.out.tfevents.*"))) == 3
    _assert_logs_equal_metrics(board, rows)


def test_no_tensorboard_writes_nothing(tmp_path):
    run = tmp_path / "run"
    assert main(["train", *TOY, "--total-steps", "384", "--out", str(run), "--no-tensorboard"]) == 0
    assert not (run / "tensorboard").exists()
