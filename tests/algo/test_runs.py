"""The run folder: atomic files, clear errors on missing or corrupt folders."""

from __future__ import annotations

import os

import pytest
import torch

from pgmm.runs import RunFolder, RunFolderError, atomic_write_text, load_torch


def test_create_open_and_refuse_to_overwrite(tmp_path):
    run = RunFolder.create(tmp_path / "run", {"algo": "ra"})
    assert RunFolder.open(tmp_path / "run").config() == {"algo": "ra"}
    with pytest.raises(RunFolderError, match="already holds a run"):
        RunFolder.create(tmp_path / "run", {"algo": "ra"})
    assert not run.has_checkpoint


def test_missing_and_corrupt_folders_are_named(tmp_path):
    with pytest.raises(RunFolderError, match="is not a folder"):
        RunFolder.open(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunFolderError, match=r"has no config\.json"):
        RunFolder.open(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text("{not json")
    with pytest.raises(RunFolderError, match="corrupt"):
        RunFolder.open(bad)


def test_checkpoint_round_trip_loads_without_executing_code(tmp_path):
    run = RunFolder.create(tmp_path / "run", {})
    state = {"iteration": 3, "weights": torch.arange(4.0), "nested": {"a": [1, 2.5, None]}}
    run.save_checkpoint(state)
    loaded = run.load_checkpoint()
    assert loaded["iteration"] == 3
    assert torch.equal(loaded["weights"], torch.arange(4.0))
    assert loaded["nested"] == {"a": [1, 2.5, None]}
    # weights_only loading: a pickled arbitrary object is refused, not executed
    torch.save({"iteration": 1, "evil": RunFolder}, tmp_path / "run" / "checkpoint.pt")
    with pytest.raises(RunFolderError, match="corrupt or not a pgmm file"):
        run.load_checkpoint()


def test_truncated_checkpoint_is_reported(tmp_path):
    run = RunFolder.create(tmp_path / "run", {})
    run.save_checkpoint({"iteration": 1, "x": torch.zeros(1000)})
    path = tmp_path / "run" / "checkpoint.pt"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFolderError, match="checkpoint"):
        run.load_checkpoint()


def test_atomic_write_leaves_no_temporary_files(tmp_path):
    target = tmp_path / "file.txt"
    atomic_write_text(target, "one")
    atomic_write_text(target, "two")
    assert target.read_text() == "two"
    assert os.listdir(tmp_path) == ["file.txt"]


def test_metrics_csv_round_trip(tmp_path):
    run = RunFolder.create(tmp_path / "run", {})
    rows = [{"iteration": 1.0, "hypervolume": 2.5}, {"iteration": 2.0, "hypervolume": 3.0}]
    run.save_metrics(rows)
    assert run.load_metrics() == rows


def test_load_torch_names_what_is_missing(tmp_path):
    with pytest.raises(RunFolderError, match=r"policies: .* does not exist"):
        load_torch(tmp_path / "policies.pt", what="policies")
