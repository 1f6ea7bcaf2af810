"""A run killed with SIGKILL loses at most one iteration and resumes to the same archive.

The budget holds 16 iterations and the kill comes after the second checkpoint, so the child is
still running when it is killed; the test fails if it is not (a kill that never happened
proves nothing about resuming).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from pgmm.runs import RunFolder

ARGS = [
    "--env", "mo-HalfCheetah-v2", "--total-steps", "4096", "--seed", "5", "--quiet",
    "--steps-per-task", "64", "--num-envs", "2", "--update-epochs", "1",
    "--num-minibatches", "2", "--num-tasks", "3", "--candidates", "8",
    "--augment-preferences", "2",
]  # flags beside their values  # fmt: skip


def _pgmm(*argv: str) -> list[str]:
    return [sys.executable, "-m", "pgmm", *argv]


def _archive(folder):
    record = json.loads((folder / "archive.json").read_text())
    return [(e["objectives"], e["preference"], e["step"]) for e in record["entries"]]


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_then_resume_matches_an_uninterrupted_run(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    subprocess.run(_pgmm("train", "--out", str(whole), *ARGS), check=True, capture_output=True)

    proc = subprocess.Popen(
        _pgmm("train", "--out", str(cut), *ARGS),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    checkpoint = cut / "checkpoint.pt"
    while time.monotonic() < deadline and proc.poll() is None:
        if checkpoint.exists() and RunFolder(cut).load_checkpoint()["iteration"] >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be killed mid-run"
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    killed_at = RunFolder(cut).load_checkpoint()["iteration"]
    assert 2 <= killed_at < 16  # killed mid-run: the resume has real work to do
    # at most the iteration in flight is lost; files derived from the checkpoint may lag it
    # by one (a kill between their writes) and are rewritten on resume
    iteration = RunFolder(cut).load_checkpoint()["iteration"]
    assert iteration - len(RunFolder(cut).load_metrics()) in (0, 1)

    subprocess.run(_pgmm("train", "--resume", str(cut), "--quiet"), check=True, capture_output=True)
    assert _archive(cut) == _archive(whole)
    assert RunFolder(cut).load_metrics()[-1]["learning_steps"] == 4096
