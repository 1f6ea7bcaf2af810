"""Where an evaluation step's time goes, and whether a thread could hide evaluation.

Usage::

    python benchmarks/step_overhead.py [--env mo-HalfCheetah-v2] [--copies 24] [--steps 500]

Prints, for one vector env of ``--copies`` copies (each its own policy, as in an evaluation
pass), measured side by side in this process:

- the deterministic actor's time per step (normalisation and the stacked forward);
- ``step`` inside the evaluation loop (actions from the policies) against ``step`` called back
  to back with stored actions, and back to back with a busy-wait between calls (the physics
  threads idle while Python computes the next actions);
- an evaluation pass and a loop of small numpy matrix updates (the shape of a PPO minibatch
  step, one BLAS thread) one after the other and in two threads at once: a ratio near 1
  means the GIL serialises them and a thread cannot hide evaluation behind the updates.

A report, not a test: every number is a ratio or a time of this run on this machine.
"""

from __future__ import annotations

import argparse
import threading
import time

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode
from threadpoolctl import threadpool_limits

import mo_mujoco_envs  # noqa: F401
from pgmm.envs import physics_threads, space_size, vector_reward_dim
from pgmm.evaluation import evaluate
from pgmm.nets import StackedPolicy


def best_of(repeats: int, run) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - started)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="mo-HalfCheetah-v2")
    parser.add_argument("--copies", type=int, default=24)
    parser.add_argument("--steps", type=int, default=500)
    args = parser.parse_args()
    k, steps = args.copies, args.steps
    env = gymnasium.make_vec(
        args.env,
        num_envs=k,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        num_threads=physics_threads(None, k),
    )
    d = space_size(env.single_observation_space, "observation space")
    a = space_size(env.single_action_space, "action space")
    policy = StackedPolicy(k, d, a, vector_reward_dim(env))
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, k, a)).astype(np.float32)

    # the evaluation loop, split into the actor and the env step
    actor_s = step_s = 0.0
    obs, _ = env.reset(seed=0)
    x = np.empty((k, 1, d), dtype=np.float32)
    mean, std = policy.obs_mean.numpy()[:, None], np.sqrt(policy.obs_var.numpy() + 1e-8)[:, None]
    for _ in range(steps):
        started = time.perf_counter()
        np.copyto(x, np.clip((obs.reshape(k, 1, d) - mean) / std, -10, 10), casting="same_kind")
        act = policy.forward_numpy(x)[0].reshape(k, a)
        between = time.perf_counter()
        obs, *_ = env.step(act)
        step_s += time.perf_counter() - between
        actor_s += between - started

    def back_to_back(gap: float) -> float:
        env.reset(seed=0)
        total = 0.0
        for t in range(steps):
            until = time.perf_counter() + gap
            while time.perf_counter() < until:
                pass
            started = time.perf_counter()
            env.step(actions[t])
            total += time.perf_counter() - started
        return total

    raw_s = back_to_back(0.0)
    gap = actor_s / steps
    gapped_s = back_to_back(gap)
    us = 1e6 / steps
    print(f"{args.env}, {k} copies, {steps} steps, {physics_threads(None, k)} physics threads")
    print(f"deterministic actor per step          {actor_s * us:8.0f} µs")
    print(f"step inside the evaluation loop       {step_s * us:8.0f} µs")
    print(f"step back to back                     {raw_s * us:8.0f} µs")
    print(f"step back to back, {gap * 1e6:4.0f} µs busy gap   {gapped_s * us:8.0f} µs")

    # evaluation beside a PPO-sized update loop: in turn, then in two threads
    rng = np.random.default_rng(1)
    weights = [rng.standard_normal((k, i, o)) * 0.1 for i, o in ((d, 64), (64, 64), (64, a))]
    batch = rng.standard_normal((k, 64, d))

    def updates() -> None:  # forward and backward of a tanh MLP on minibatches of 64, K at once
        for _ in range(400):
            layers = [batch]
            for w in weights:
                layers.append(np.tanh(layers[-1] @ w))
            delta = layers[-1]
            for w, h_in, h_out in reversed(
                list(zip(weights, layers[:-1], layers[1:], strict=True))
            ):
                delta = delta * (1.0 - h_out * h_out)
                grad = np.swapaxes(h_in, 1, 2) @ delta
                delta = delta @ np.swapaxes(w, 1, 2)
                w -= 1e-6 * grad

    def evaluation() -> None:
        evaluate(env, policy, seed=0)

    with threadpool_limits(1):
        alone = best_of(3, evaluation) + best_of(3, updates)

        def together() -> None:
            thread = threading.Thread(target=evaluation)
            thread.start()
            updates()
            thread.join()

        both = best_of(3, together)
    print(
        f"evaluation + updates in turn {alone:.3f} s, in two threads {both:.3f} s "
        f"(threaded / in turn {both / alone:.2f})"
    )
    env.close()


if __name__ == "__main__":
    main()
