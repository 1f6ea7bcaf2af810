"""Workbench.overlap: evaluation in a second thread beside work in this one."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from threadpoolctl import threadpool_info

from pgmm.config import PPOConfig, RunConfig
from pgmm.workbench import Workbench

TINY_PPO = {"steps_per_task": 64, "num_minibatches": 2, "update_epochs": 1, "num_envs": 2}


def _bench(threads: int = 2, seed: int = 0) -> Workbench:
    run = RunConfig(env_id="mo-HalfCheetah-v2", total_steps=10_000, threads=threads, seed=seed)
    return Workbench(run, PPOConfig(**TINY_PPO))


def _blas_threads() -> list[int]:
    return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]


def test_overlap_runs_the_background_in_another_thread_with_one_physics_thread_fewer():
    bench = _bench(threads=2)
    policy = bench.new_policy(3)
    seen: dict[str, object] = {}

    def background() -> np.ndarray:
        seen["background"] = threading.get_ident()
        seen["background physics"] = bench._physics_threads(8)
        seen["background blas"] = _blas_threads()
        return bench.evaluate(policy)

    def foreground() -> str:
        seen["foreground physics"] = bench._physics_threads(8)
        seen["foreground blas"] = _blas_threads()
        return "done"

    try:
        beside, result = bench.overlap(background, foreground)
        assert result == "done"
        assert seen["background"] != threading.get_ident()
        assert seen["background physics"] == 1
        assert seen["foreground physics"] == 2
        assert seen["background blas"] == seen["foreground blas"]
        assert set(seen["background blas"]) == {1}  # type: ignore[arg-type]
        assert bench._physics_threads(8) == 2  # back to the run's count after the overlap
        assert [key[1] for key in bench._eval_envs] == [1]
    finally:
        bench.close()
    # The same policies (same seed), evaluated in turn with two physics threads: the same F.
    again = _bench(threads=2)
    try:
        in_turn = again.evaluate(again.new_policy(3))
        assert [key[1] for key in again._eval_envs] == [2]
    finally:
        again.close()
    np.testing.assert_array_equal(beside, in_turn)
    assert bench.counters.evaluations == again.counters.evaluations == 1
    assert bench.counters.eval_steps == again.counters.eval_steps > 0


def test_overlap_waits_for_the_background_before_raising_the_foregrounds_error():
    bench = _bench()
    finished = threading.Event()

    def background() -> None:
        time.sleep(0.2)
        finished.set()

    def foreground() -> None:
        raise RuntimeError("foreground failed")

    try:
        with pytest.raises(RuntimeError, match="foreground failed"):
            bench.overlap(background, foreground)
        assert finished.is_set()
    finally:
        bench.close()


def test_overlap_raises_the_backgrounds_error_after_the_foreground_has_finished():
    bench = _bench()
    finished = threading.Event()

    def background() -> None:
        raise ValueError("background failed")

    def foreground() -> None:
        time.sleep(0.1)
        finished.set()

    try:
        with pytest.raises(ValueError, match="background failed"):
            bench.overlap(background, foreground)
        assert finished.is_set()
        # the worker thread survives an error: the next overlap works
        assert bench.overlap(lambda: 1, lambda: 2) == (1, 2)
    finally:
        bench.close()
    assert bench._background is None


def test_phase_times_from_two_threads_are_all_counted():
    bench = _bench()

    def add_many() -> None:
        for _ in range(20_000):  # each call adds one second and a little
            bench.counters.add_time("phase", time.perf_counter() - 1.0)

    try:
        bench.overlap(add_many, add_many)
    finally:
        bench.close()
    # an update lost between the two threads would take at least a second off the sum
    assert 40_000 <= bench.counters.seconds["phase"] < 40_001


def test_a_run_given_one_thread_overlaps_nothing():
    bench = _bench(threads=1)
    order: list[tuple[str, int]] = []
    try:
        result = bench.overlap(
            lambda: order.append(("background", threading.get_ident())) or "b",
            lambda: order.append(("foreground", threading.get_ident())) or "f",
        )
    finally:
        bench.close()
    assert result == ("b", "f")
    here = threading.get_ident()
    assert order == [("background", here), ("foreground", here)]
    assert bench._background is None
