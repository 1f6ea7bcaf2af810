"""Cost of the multi-objective PPO core: one full update and one rollout forward, for K policies.

Prints milliseconds per full PPO update (2048 samples per policy, 10 epochs, 32 minibatches of
64, PGMORL's setup, with mo-HalfCheetah's sizes: obs 17, act 6, 2 objectives) for K policies:

- ``stacked``: :func:`pgmm.ppo.ppo_update` on a :class:`pgmm.nets.StackedPolicy` (one batched
  forward/backward per minibatch for all K, the backward written out in numpy);
- ``bmm+autograd``: the same stack and loss (``ppo_loss`` of the tests' reference,
  ``tests/algo/reference.py``) through ``torch.baddbmm`` and autograd;
- ``vmap``: the same maths with ``torch.func.vmap`` over ``functional_call`` of one policy;
- ``loop``: K separate ``nn.Sequential`` actor-critics with their own Adam, one after another
  (the usual way, as in morl-baselines' PGMORL).

Then milliseconds per rollout forward (sample actions, log-probs and values) for K·E
observations, stacked vs. a loop of K ``nn.Sequential`` models, and the collector's per-step
overhead on the pure-numpy toy env. Times are the best of a few repeats (CPU time of this
process, torch with one thread), since the machine is shared.

First, the updates of one PG-Meta-MORL iteration with the default config (adaptation: K = 6
copies, 10 epochs; Algorithm 3: K = 24, one epoch; meta-update: K = 1 on the 6 x 2048 adapted
samples, 10 epochs), each in a fresh process, best CPU time (all the process's threads) of a
few repeats, with one torch thread; with ``--before DIR`` (a checkout of an older commit, e.g.
``git worktree add /tmp/before 4e3b321``) the same measurement of that checkout's sources,
alternately, with numpy's default BLAS threads and with one. Then the same updates on the wall
clock in this process alone and with half of each stack's policies in the update worker process
(:mod:`pgmm.update_worker`, which training runs with two cores use outside the evaluation beside
the updates).

    python benchmarks/ppo_update.py [--quick] [--before DIR]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.func import functional_call, vmap

from pgmm.config import PPOConfig
from pgmm.nets import StackedPolicy
from pgmm.ppo import PPOBatch, clip_grad_norm_per_policy_, make_optimizer, ppo_update
from pgmm.rollout import RolloutCollector

# The tests' reference and toy env are imported where used, from this checkout: the
# --iteration-child processes run another checkout's pgmm, which they may not fit.
ROOT = Path(__file__).resolve().parents[1]

OBS, ACT, M, S = 17, 6, 2, 2048
CONFIG = PPOConfig().with_env_copies_for(500)  # mo-HalfCheetah's 500-step episodes: 4 copies


def best_of(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return min(times)


def random_batch(k: int, generator: torch.Generator, samples: int = S) -> PPOBatch:
    return PPOBatch(
        obs=torch.randn(k, samples, OBS, dtype=torch.float64, generator=generator),
        actions=torch.randn(k, samples, ACT, generator=generator),
        log_prob=torch.randn(k, samples, generator=generator) - 8.0,
        advantages=torch.randn(k, samples, generator=generator),
        returns=torch.randn(k, samples, M, generator=generator),
    )


# ------------------------------------------------------------------ the naive reference
class SeparatePolicy(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        h = CONFIG.hidden_sizes
        self.actor = nn.Sequential(
            nn.Linear(OBS, h[0]), nn.Tanh(), nn.Linear(h[0], h[1]), nn.Tanh(), nn.Linear(h[1], ACT)
        )
        self.critic = nn.Sequential(
            nn.Linear(OBS, h[0]), nn.Tanh(), nn.Linear(h[0], h[1]), nn.Tanh(), nn.Linear(h[1], M)
        )
        self.log_std = nn.Parameter(torch.zeros(ACT))

    def forward(self, x, actions):
        mean = self.actor(x)
        z = (actions - mean) * torch.exp(-self.log_std)
        log_prob = (
            -0.5 * z.square().sum(-1) - self.log_std.sum() - ACT * 0.5 * math.log(2 * math.pi)
        )
        return log_prob, self.critic(x)


def separate_loss(log_prob, old_log_prob, adv, values, returns):
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = (log_prob - old_log_prob).exp()
    clipped = ratio.clamp(1 - CONFIG.clip_coef, 1 + CONFIG.clip_coef)
    pg = torch.maximum(-adv * ratio, -adv * clipped).mean()
    return pg + CONFIG.value_coef * 0.5 * (values - returns).square().mean()


def loop_update(models, optimizers, batch: PPOBatch) -> None:
    size = S // CONFIG.num_minibatches
    x_all = batch.obs.float()  # normalisation is not what differs between the variants
    for k, (model, optimizer) in enumerate(zip(models, optimizers, strict=True)):
        for _ in range(CONFIG.update_epochs):
            order = torch.randperm(S)
            for start in range(0, S, size):
                idx = order[start : start + size]
                log_prob, values = model(x_all[k, idx], batch.actions[k, idx])
                loss = separate_loss(
                    log_prob,
                    batch.log_prob[k, idx],
                    batch.advantages[k, idx],
                    values,
                    batch.returns[k, idx],
                )
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(model.parameters(), CONFIG.max_grad_norm)
                optimizer.step()


# ------------------------------------------------------- the stack through autograd
def autograd_update(policy: StackedPolicy, optimizer, batch: PPOBatch) -> None:
    """The stacked update with torch.baddbmm forward and autograd backward (ppo_loss)."""
    sys.path.insert(0, str(ROOT))
    from tests.algo.reference import assign_gradients, ppo_loss

    k, size = batch.num_policies, S // CONFIG.num_minibatches
    rows = torch.arange(k)[:, None]
    data = (batch.obs, batch.actions, batch.log_prob, batch.advantages, batch.returns)
    parameters = list(policy.parameters())
    for _ in range(CONFIG.update_epochs):
        order = torch.rand(k, S).argsort(dim=1)
        epoch = [d[rows, order] for d in data]
        for start in range(0, S, size):
            mb = [d[:, start : start + size] for d in epoch]
            loss = ppo_loss(policy, *mb, config=CONFIG)
            grads = assign_gradients(policy, torch.autograd.grad(loss.sum(), parameters))
            clip_grad_norm_per_policy_(grads, CONFIG.max_grad_norm)
            optimizer.step()


# ------------------------------------------------------------------ the vmap variant
def vmap_update(template, params, optimizer, batch: PPOBatch) -> None:
    k = batch.num_policies
    size = S // CONFIG.num_minibatches
    x_all = batch.obs.float()
    rows = torch.arange(k)[:, None]
    names = list(params)

    def one_policy(p, x, a, old, adv, ret):
        log_prob, values = functional_call(template, p, (x, a), strict=True)
        return separate_loss(log_prob, old, adv, values, ret)

    batched = vmap(one_policy)
    for _ in range(CONFIG.update_epochs):
        order = torch.rand(k, S).argsort(dim=1)
        data = [
            d[rows, order]
            for d in (x_all, batch.actions, batch.log_prob, batch.advantages, batch.returns)
        ]
        for start in range(0, S, size):
            mb = [d[:, start : start + size] for d in data]
            loss = batched(params, *mb).sum()
            grads = torch.autograd.grad(loss, [params[n] for n in names])
            norms = torch.sqrt(sum(g.reshape(k, -1).square().sum(1) for g in grads))
            scale = (CONFIG.max_grad_norm / (norms + 1e-6)).clamp(max=1.0)
            for name, g in zip(names, grads, strict=True):
                params[name].grad = g * scale.view(k, *([1] * (g.ndim - 1)))
            optimizer.step()


def forward_loop(models, obs_k):
    with torch.inference_mode():
        for model, obs in zip(models, obs_k, strict=True):
            mean = model.actor(obs)
            actions = mean + torch.randn_like(mean) * model.log_std.exp()
            model.critic(obs)
    return actions


def bench_update(k: int, repeats: int, generator: torch.Generator) -> tuple[float, ...]:
    batch = random_batch(k, generator)
    policy = StackedPolicy(k, OBS, ACT, M, generator=generator)
    optimizer = make_optimizer(policy, CONFIG)
    stacked = best_of(
        partial(ppo_update, policy, optimizer, batch, config=CONFIG, learning_rate=3e-4),
        repeats,
    )
    autograd = best_of(partial(autograd_update, policy, optimizer, batch), repeats)

    template = SeparatePolicy().to("meta")
    replicas = [dict(SeparatePolicy().named_parameters()) for _ in range(k)]
    params = {
        name: torch.stack([r[name].detach() for r in replicas]).requires_grad_()
        for name in replicas[0]
    }
    vmap_opt = torch.optim.Adam(params.values(), lr=3e-4, eps=CONFIG.adam_eps)
    vmapped = best_of(partial(vmap_update, template, params, vmap_opt, batch), repeats)

    models = [SeparatePolicy() for _ in range(k)]
    optimizers = [torch.optim.Adam(m.parameters(), lr=3e-4, eps=CONFIG.adam_eps) for m in models]
    looped = best_of(partial(loop_update, models, optimizers, batch), repeats)
    return stacked, autograd, vmapped, looped


def bench_forward(k: int, e: int, repeats: int, n: int = 2000) -> tuple[float, float]:
    policy = StackedPolicy(k, OBS, ACT, M)
    models = [SeparatePolicy() for _ in range(k)]
    obs = np.random.default_rng(0).standard_normal((k, e, OBS))
    rng = np.random.default_rng(0)

    def stacked() -> None:
        for _ in range(n):
            policy.act(obs, rng=rng)

    def looped() -> None:
        obs_t = torch.from_numpy(obs).float()
        for _ in range(n):
            forward_loop(models, obs_t)

    return best_of(stacked, repeats) / n, best_of(looped, repeats) / n


def bench_collect(k: int, e: int, repeats: int, steps: int = 256) -> tuple[float, float]:
    sys.path.insert(0, str(ROOT))
    from tests.algo.toy_env import make_toy_vector_env

    env = make_toy_vector_env(k * e, seed=0)
    collector = RolloutCollector(env, k, config=CONFIG, seed=0)
    policy = StackedPolicy(k, 3, 2, 2)
    actions = np.zeros((k * e, 2), dtype=np.float32)

    def env_only() -> None:
        for _ in range(steps):
            env.step(actions)

    collect = best_of(partial(collector.collect, policy, steps), repeats)
    return collect / steps, best_of(env_only, repeats) / steps


# (name, K, samples per policy, epochs) of the stacked updates in one PG-Meta-MORL iteration
ITERATION_UPDATES = (
    ("adaptation (Eq. 1)", 6, S, CONFIG.update_epochs),
    ("Algorithm 3", 24, S, 1),
    ("meta-update (Eq. 2)", 1, 6 * S, CONFIG.update_epochs),
)


def iteration_updates(repeats: int) -> list[float]:
    """Best CPU seconds (all of this process's threads) of each update of ITERATION_UPDATES."""
    generator = torch.Generator().manual_seed(0)
    best = []
    for _, k, samples, epochs in ITERATION_UPDATES:
        config = dataclasses.replace(CONFIG, update_epochs=epochs)
        batch = PPOBatch(
            obs=torch.randn(k, samples, OBS, dtype=torch.float64, generator=generator),
            actions=torch.randn(k, samples, ACT, generator=generator),
            log_prob=torch.randn(k, samples, generator=generator) - 8.0,
            advantages=torch.randn(k, samples, generator=generator),
            returns=torch.randn(k, samples, M, generator=generator),
        )
        policy = StackedPolicy(k, OBS, ACT, M, generator=generator)
        optimizer = make_optimizer(policy, config)
        run = partial(ppo_update, policy, optimizer, batch, config=config, learning_rate=3e-4)
        run()  # warm-up (and Adam's state)
        times = []
        for _ in range(repeats):
            start = time.process_time()
            run()
            times.append(time.process_time() - start)
        best.append(min(times))
    return best


def split_updates(repeats: int) -> list[tuple[float, float]]:
    """Best wall seconds of each update of ITERATION_UPDATES in this process alone and with
    half of the policies in the update worker (:mod:`pgmm.update_worker`), alternately."""
    from pgmm.update_worker import shared_worker

    worker = shared_worker()
    assert worker is not None
    assert worker.wait_ready(120.0), "the update worker did not start"
    generator = torch.Generator().manual_seed(0)
    best = []
    for _, k, samples, epochs in ITERATION_UPDATES:
        config = dataclasses.replace(CONFIG, update_epochs=epochs)
        batch = random_batch(k, generator, samples)
        runs = {}
        for name, use in (("whole", None), ("split", worker)):
            policy = StackedPolicy(k, OBS, ACT, M, generator=torch.Generator().manual_seed(1))
            optimizer = make_optimizer(policy, config)
            runs[name] = partial(
                ppo_update,
                policy,
                optimizer,
                batch,
                config=config,
                learning_rate=3e-4,
                worker=use,
            )
            runs[name]()  # warm-up (and Adam's state)
        times: dict[str, list[float]] = {"whole": [], "split": []}
        for _ in range(repeats):
            for name, run in runs.items():
                start = time.perf_counter()
                run()
                times[name].append(time.perf_counter() - start)
        best.append((min(times["whole"]), min(times["split"])))
    return best


def print_split_updates(repeats: int) -> None:
    print(
        "The same updates on the wall clock: in this process alone, and with the policies after "
        f"the first half in the update worker process (bit-identical results); best of {repeats}"
    )
    print(f"{'update':<22} {'K':>3} {'whole ms':>9} {'split ms':>9} {'split/whole':>12}")
    results = split_updates(repeats)
    for (label, k, _, _), (whole, split) in zip(ITERATION_UPDATES, results, strict=True):
        print(f"{label:<22} {k:>3} {whole * 1e3:>9.0f} {split * 1e3:>9.0f} {split / whole:>12.2f}")
    whole, split = (sum(t[i] for t in results) for i in (0, 1))
    print(
        f"{'iteration total':<22} {'':>3} {whole * 1e3:>9.0f} {split * 1e3:>9.0f} "
        f"{split / whole:>12.2f}"
    )
    print()


def iteration_updates_of(tree: Path, repeats: int, blas_threads: int | None = None) -> list[float]:
    """:func:`iteration_updates` in a fresh process running the sources of checkout ``tree``
    (with numpy's BLAS limited to ``blas_threads`` threads if given)."""
    env = dict(os.environ)
    if blas_threads is not None:
        env["OPENBLAS_NUM_THREADS"] = str(blas_threads)
    packages = ("mo-metrics", "mo-mujoco-envs", "pgmm-algo")
    env["PYTHONPATH"] = os.pathsep.join(str(tree / "packages" / p / "src") for p in packages)
    command = [sys.executable, str(Path(__file__).resolve()), "--iteration-child", str(repeats)]
    done = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def print_iteration_updates(before: Path | None, repeats: int, rounds: int) -> None:
    trees: list[tuple[str, Path, int | None]] = [("now", ROOT, None)]
    if before:
        # before with numpy's default BLAS threads, and with one (as the update now runs)
        trees += [("before", before, None), ("before 1blas", before, 1)]
    best: dict[str, list[float]] = {}
    for _ in range(rounds):  # alternately, so that all see the same machine load
        for name, tree, blas in trees:
            times = iteration_updates_of(tree, repeats, blas)
            best[name] = [min(a, b) for a, b in zip(best.get(name, times), times, strict=True)]
    print(
        f"Stacked PPO updates of one PG-Meta-MORL iteration (default config, obs {OBS}, act {ACT}, "
        f"m {M}); torch {torch.__version__}, 1 thread; CPU ms of the process (all threads), "
        f"best of {rounds} x {repeats}"
    )
    columns = "".join(f" {name + ' ms':>15}" for name, _, _ in trees)
    ratios = f" {'now/before':>11} {'now/1blas':>10}" if before else ""
    print(f"{'update':<22} {'K':>3} {'samples':>8} {'epochs':>6}{columns}{ratios}")
    rows = [*ITERATION_UPDATES, ("iteration total", None, None, None)]
    for i, (label, k, samples, epochs) in enumerate(rows):
        values = {name: (sum(t) if k is None else t[i]) for name, t in best.items()}
        cells = "".join(f" {values[name] * 1e3:>15.0f}" for name, _, _ in trees)
        ratio = ""
        if before:
            ratio = f" {values['now'] / values['before']:>11.2f}"
            ratio += f" {values['now'] / values['before 1blas']:>10.2f}"
        print(f"{label:<22} {k or '':>3} {samples or '':>8} {epochs or '':>6}{cells}{ratio}")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="K = 1 and 6 only, one repeat")
    parser.add_argument("--before", type=Path, help="an older checkout, measured alongside")
    parser.add_argument(
        "--iteration-only", action="store_true", help="only the PG-Meta-MORL iteration table"
    )
    parser.add_argument("--iteration-child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.iteration_child is not None:
        print(json.dumps(iteration_updates(args.iteration_child)))
        return
    print_iteration_updates(args.before, 1 if args.quick else 3, 1 if args.quick else 3)
    print_split_updates(1 if args.quick else 5)
    if args.iteration_only:
        return
    repeats = 1 if args.quick else 3
    ks = (1, 6) if args.quick else (1, 6, 20)
    generator = torch.Generator().manual_seed(0)
    e = CONFIG.num_envs

    print(
        f"PPO update: {S} samples/policy x {CONFIG.update_epochs} epochs x "
        f"{CONFIG.num_minibatches} minibatches, obs {OBS}, act {ACT}, m {M}; "
        f"torch {torch.__version__}, 1 thread; CPU ms of this process, best of {repeats}"
    )
    print(
        f"{'K':>3} {'stacked ms':>11} {'bmm+autograd ms':>16} {'vmap ms':>9} {'loop ms':>9} "
        f"{'loop/stacked':>13}"
    )
    for k in ks:
        stacked, autograd, vmapped, looped = bench_update(k, repeats, generator)
        print(
            f"{k:>3} {stacked * 1e3:>11.0f} {autograd * 1e3:>16.0f} {vmapped * 1e3:>9.0f} "
            f"{looped * 1e3:>9.0f} {looped / stacked:>13.1f}"
        )

    print(f"\nRollout forward (act: sample + log-prob + values) for K x E={e} observations")
    print(f"{'K':>3} {'stacked us':>11} {'loop us':>9}")
    for k in ks:
        stacked, looped = bench_forward(k, e, repeats)
        print(f"{k:>3} {stacked * 1e6:>11.0f} {looped * 1e6:>9.0f}")

    print(f"\nRolloutCollector on the toy env (E={e}), µs per vector step of K x E envs")
    print(f"{'K':>3} {'collect':>9} {'env only':>9} {'overhead':>9}")
    for k in ks:
        collect, env_time = bench_collect(k, e, repeats)
        print(
            f"{k:>3} {collect * 1e6:>9.0f} {env_time * 1e6:>9.0f} "
            f"{(collect - env_time) * 1e6:>9.0f}"
        )


if __name__ == "__main__":
    main()
