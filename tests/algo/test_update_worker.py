"""pgmm.update_worker: a stack's PPO update split between this process and a worker process,
with the numbers of the whole update, bit for bit (a real worker process in every test)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from pgmm.config import PPOConfig, RunConfig
from pgmm.nets import StackedPolicy
from pgmm.ppo import PPOBatch, make_optimizer, ppo_update
from pgmm.update_worker import UpdateWorker, shared_worker
from pgmm.workbench import Workbench
from tests.algo.conftest import random_batch

OBS, ACT, M, S = 5, 2, 2, 64
CONFIG = PPOConfig(num_minibatches=4, update_epochs=3)


def _ready(worker: UpdateWorker, timeout: float = 120.0) -> UpdateWorker:
    assert worker.wait_ready(timeout), "the update worker did not start"
    return worker


@pytest.fixture(scope="module")
def worker():
    worker = _ready(UpdateWorker())
    yield worker
    worker.close()


def _batch(k: int, seed: int) -> PPOBatch:
    return random_batch(k, S, torch.Generator().manual_seed(seed), obs_dim=OBS, act_dim=ACT, m=M)


def _train(k: int, worker: UpdateWorker | None, updates: int = 2) -> dict[str, object]:
    """Two updates of a fresh stack (Adam's first steps, then steps from a saved state)."""
    g = torch.Generator().manual_seed(1)
    policy = StackedPolicy(k, OBS, ACT, M, generator=g)
    with torch.no_grad():  # distinct normalisers per policy, as after rollouts
        policy.obs_mean.copy_(torch.randn(k, OBS, generator=g, dtype=torch.float64))
    optimizer = make_optimizer(policy, CONFIG)
    generator = torch.Generator().manual_seed(2)
    stats = [
        ppo_update(
            policy,
            optimizer,
            _batch(k, seed),
            config=CONFIG,
            learning_rate=1e-3 * (seed + 1),
            generator=generator,
            worker=worker,
        )
        for seed in range(updates)
    ]
    params = optimizer.param_groups[0]["params"]
    return {
        "flat": policy.flat_parameters.clone(),
        "grad": policy.flat_gradients.clone(),
        "adam": [{n: v.clone() for n, v in optimizer.state[p].items()} for p in params],
        "stats": stats,
        "generator": generator.get_state(),
    }


def _assert_same(ours: dict[str, object], theirs: dict[str, object]) -> None:
    assert torch.equal(ours["flat"], theirs["flat"])
    assert torch.equal(ours["grad"], theirs["grad"])
    assert torch.equal(ours["generator"], theirs["generator"])
    for a, b in zip(ours["adam"], theirs["adam"], strict=True):
        assert a.keys() == b.keys() == {"step", "exp_avg", "exp_avg_sq"}
        assert all(torch.equal(a[n], b[n]) for n in a)
    for a, b in zip(ours["stats"], theirs["stats"], strict=True):
        assert a.keys() == b.keys()
        assert all(np.array_equal(a[n], b[n]) for n in a)


def _counting(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The K of every update the worker took part in."""
    calls: list[int] = []
    update_steps = UpdateWorker.update_steps

    def counted(self, policy, *args):  # type: ignore[no-untyped-def]
        stats = update_steps(self, policy, *args)
        if stats is not None:
            calls.append(policy.num_policies)
        return stats

    monkeypatch.setattr(UpdateWorker, "update_steps", counted)
    return calls


@pytest.mark.parametrize("k", [2, 5, 6])
def test_a_split_update_is_the_whole_update_bit_for_bit(worker, monkeypatch, k):
    calls = _counting(monkeypatch)
    _assert_same(_train(k, worker), _train(k, None))
    assert calls == [k, k]  # both updates were split


def test_one_policy_or_a_busy_worker_means_the_whole_update_here(worker, monkeypatch):
    calls = _counting(monkeypatch)
    _assert_same(_train(1, worker), _train(1, None))
    with worker._lock:  # busy: held by another update
        _assert_same(_train(3, worker), _train(3, None))
    assert calls == []


def test_a_failure_in_the_worker_updates_its_rows_here(worker):
    reference = _train(4, None, updates=1)
    # the worker's rows get data it cannot use: it fails, those rows are redone here
    original = UpdateWorker._send

    def corrupt(self, message):  # type: ignore[no-untyped-def]
        message = {**message, "data": message["data"][:2]}
        return original(self, message)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(UpdateWorker, "_send", corrupt)
        with pytest.warns(RuntimeWarning, match="failed there, so it runs here"):
            split = _train(4, worker, updates=1)
    _assert_same(split, reference)
    # and the worker serves the next update
    _assert_same(_train(4, worker), _train(4, None))


def test_a_worker_that_ended_leaves_updates_whole_with_a_warning():
    worker = _ready(UpdateWorker())
    try:
        worker._process.kill()
        worker._process.join()
        with pytest.warns(RuntimeWarning, match=r"the process ended \(exit code -9\)"):
            assert not worker.wait_ready(0.0)
        assert not worker.wait_ready(0.0)  # warned once
        _assert_same(_train(3, worker), _train(3, None))
    finally:
        worker.close()


def test_the_worker_is_ended_by_close():
    worker = UpdateWorker()
    worker.close()
    assert not worker._process.is_alive()
    assert worker._process.exitcode == 0


def test_workbench_splits_only_with_two_cores_and_outside_overlap():
    def bench(threads: int) -> Workbench:
        run = RunConfig(env_id="mo-HalfCheetah-v2", total_steps=10_000, threads=threads)
        return Workbench(run, dataclasses.replace(CONFIG, steps_per_task=64, num_envs=2))

    one, two = bench(1), bench(2)
    try:
        assert one._update_worker() is None
        assert two._update_worker() is shared_worker()
        _, inside = two.overlap(lambda: None, two._update_worker)
        assert inside is None  # the evaluation beside has the second core
        assert two._update_worker() is shared_worker()
    finally:
        one.close()
        two.close()


def test_pgmm_update_worker_0_turns_it_off(monkeypatch):
    monkeypatch.setenv("PGMM_UPDATE_WORKER", "0")
    assert shared_worker() is None
    run = RunConfig(env_id="mo-HalfCheetah-v2", total_steps=10_000, threads=2)
    bench = Workbench(run, dataclasses.replace(CONFIG, steps_per_task=64, num_envs=2))
    try:
        assert bench._update_worker() is None
    finally:
        bench.close()
