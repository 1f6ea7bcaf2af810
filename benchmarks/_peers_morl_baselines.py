"""morl-baselines' PGMORL on one of our env ids: train, then re-measure its archive; JSON out.

Run by ``benchmarks/peers.py`` with the Python of a separate venv that has morl-baselines
(``benchmarks/requirements-peers.txt``); our packages come from the repository through
PYTHONPATH. Not a test, not a runtime dependency: nothing in ``packages/`` imports this.

Training is morl-baselines' own: ``PGMORL(env_id, ...)`` builds its vector env with its own
wrappers (``make_env``: ClipAction, NormalizeObservation, clip to ±10, MONormalizeReward and
MOClipReward per objective), its own PPO and its own task selection, evaluated during training
on ``mo_gym.make(env_id)`` as morl-baselines' benchmark launcher does. Only the schedule is
scaled to the budget: PGMORL's 80 warm-up and 20 evolutionary iterations, once the budget is
divided by one iteration of the whole population (pop_size x num_envs x steps_per_iteration
learning steps), become the same 80/20 split of that number (at least one of each); its
defaults would otherwise spend 100 iterations (4.9M steps) whatever the budget.

Re-measurement, the same for every implementation in the table: each archived agent acts
deterministically (its Gaussian's mean, clipped to the action box) for whole episodes of the
raw env, its observations normalised with the training env's NormalizeObservation moments,
frozen (the four env copies' moments merged; morl-baselines shares that one vector env, and so
one set of moments, across its whole population and does not snapshot it per agent), and the
objective vector is the mean raw undiscounted return.
"""

from __future__ import annotations

import time

STARTED = time.perf_counter()  # before the heavy imports, as a `pgmm train` process is timed

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
from importlib import metadata  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

import mo_mujoco_envs  # noqa: E402, F401  (registers our ids)


def _wrapper(env, cls):
    while env is not None:
        if isinstance(env, cls):
            return env
        env = getattr(env, "env", None)
    raise LookupError(f"no {cls.__name__} wrapper")


def frozen_moments(vector_env) -> tuple[np.ndarray, np.ndarray, float]:
    """Mean, variance and epsilon of the observation normalisers of the training env copies,
    merged (Chan et al.'s parallel update) into the moments of all the observations they saw."""
    normalisers = [_wrapper(e, gymnasium.wrappers.NormalizeObservation) for e in vector_env.envs]
    count, mean, m2 = 0.0, None, None
    for n in normalisers:
        c, mu, var = float(n.obs_rms.count), np.asarray(n.obs_rms.mean), np.asarray(n.obs_rms.var)
        if mean is None:
            count, mean, m2 = c, mu.copy(), var * c
            continue
        delta = mu - mean
        total = count + c
        mean = mean + delta * c / total
        m2 = m2 + var * c + delta**2 * count * c / total
        count = total
    return mean, m2 / count, float(normalisers[0].epsilon)


def measure(agent, env_id: str, moments, episodes: int, seed: int) -> np.ndarray:
    mean, var, eps = moments
    env = gymnasium.make(env_id)
    low, high = env.action_space.low, env.action_space.high
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            x = np.clip((obs - mean) / np.sqrt(var + eps), -10.0, 10.0)
            with torch.no_grad():
                action = agent.networks.actor_mean(torch.as_tensor(x, dtype=torch.float32))
            obs, reward, terminated, truncated, _ = env.step(np.clip(action.numpy(), low, high))
            total = total + np.asarray(reward, dtype=np.float64)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return np.mean(returns, axis=0)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--env", required=True)
    parser.add_argument("--total-steps", type=int, required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--steps-per-iteration", type=int, default=2048, help="PPO steps per env")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    import mo_gymnasium as mo_gym
    from morl_baselines.multi_policy.pgmorl.pgmorl import PGMORL

    torch.set_num_threads(1)  # as pgmm's runs (torch_threads = 1): one core per implementation
    m = gymnasium.make(args.env).unwrapped.reward_dim
    num_envs, pop_size = 4, 6  # morl-baselines' defaults (and steps_per_iteration = 2048)
    steps_per_iteration = args.steps_per_iteration
    iterations = args.total_steps // (pop_size * num_envs * steps_per_iteration)
    if iterations < 2:
        raise SystemExit(
            f"--total-steps: morl-baselines' PGMORL needs at least 2 population iterations "
            f"({2 * pop_size * num_envs * steps_per_iteration} steps), got {args.total_steps}"
        )
    warmup = min(iterations - 1, max(1, round(0.8 * iterations)))
    origin = np.zeros(m)
    algo = PGMORL(
        env_id=args.env,
        origin=origin,
        num_envs=num_envs,
        pop_size=pop_size,
        steps_per_iteration=steps_per_iteration,
        warmup_iterations=warmup,
        evolutionary_iterations=iterations - warmup,
        seed=args.seed,
        log=False,
    )
    algo.train(total_timesteps=args.total_steps, eval_env=mo_gym.make(args.env), ref_point=origin)
    wall = time.perf_counter() - STARTED

    moments = frozen_moments(algo.env)
    started = time.perf_counter()
    objectives = [
        measure(agent, args.env, moments, args.episodes, args.seed).tolist()
        for agent in algo.archive.individuals
    ]
    record = {
        "implementation": "morl-baselines",
        "algorithm": "PGMORL",
        "learning_steps": int(algo.global_step),
        "wall_seconds": wall,
        "schedule": {"warmup_iterations": warmup, "evolutionary_iterations": iterations - warmup},
        "objectives": objectives,
        "own_evaluations": [np.asarray(e).tolist() for e in algo.archive.evaluations],
        "measure_seconds": time.perf_counter() - started,
        "versions": {
            "python": platform.python_version(),
            **{p: metadata.version(p) for p in ("morl-baselines", "mo-gymnasium", "torch")},
        },
    }
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(record, f, indent=1)


if __name__ == "__main__":
    main()
