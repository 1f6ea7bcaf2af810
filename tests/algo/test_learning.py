"""Does it learn? Behaviour the paper's algorithms must show on the toy env, not just run.

Each test checks one claim with a margin over the seed-to-seed noise of the toy env (the
constants were checked over several seeds, not tuned to the one each test uses).
"""

from __future__ import annotations

import numpy as np
import pytest

from pgmm.algorithms.meta_rl import adapt_to_tasks, meta_update
from pgmm.algorithms.pg_meta_morl import PGMetaMORL
from pgmm.config import MetaMORLConfig, PGMetaMORLConfig, PPOConfig, RAConfig, RunConfig
from pgmm.ppo import make_batch, make_optimizer
from pgmm.settings import Settings
from pgmm.trainer import build, train
from pgmm.workbench import Workbench

FAST_PPO = PPOConfig(steps_per_task=400, num_envs=4, num_minibatches=4, learning_rate=3e-3)


def _bench(seed: int, ppo: PPOConfig = FAST_PPO, **run: object) -> Workbench:
    config = RunConfig(env_id="mo-ToyPointMass-v0", total_steps=10**6, seed=seed, **run)
    return Workbench(config, ppo)


@pytest.mark.slow
def test_the_meta_update_improves_the_meta_policys_scalarised_objective():
    """Eq. 2: θ trained on the adapted policies' data gets better at the tasks' ω.

    The tasks share a region of the simplex: on this env the two targets pull apart, so no
    single policy serves opposite preferences (there, θ's share of each is a trade-off).
    Measured over seeds 0-3: from about 0.0 to 0.45-0.58.
    """
    bench = _bench(1)
    meta = bench.new_policy(1)
    optimizer = make_optimizer(meta, bench.ppo)
    preferences = np.array([[0.9, 0.1], [0.8, 0.2], [0.7, 0.3]])
    before = preferences @ bench.evaluate(meta)[0]
    for _ in range(4):
        tasks = adapt_to_tasks(bench, meta, preferences, adaptation_updates=1)
        meta_update(bench, meta, optimizer, tasks, updates=1)
    after = preferences @ bench.evaluate(meta)[0]
    bench.close()
    assert after.mean() > before.mean() + 0.2  # returns are at most about 1 on this env


def test_algorithm_3s_estimate_tracks_the_measured_improvement():
    """The surrogate F(π_θi) + T·E[(ρ − 1)A] moves with the measured F of the new policy.

    Steps of 4 epochs (a one-epoch step at this size moves F by less than the evaluation
    noise); over seeds 0-3 the correlation was 0.70-0.96. The estimate runs about twice the
    measured change: it is first order, and it scores the stochastic policy.
    """
    bench = _bench(2, eval_episodes=4)
    algo = PGMetaMORL(bench, PGMetaMORLConfig(num_tasks=2, candidates=8))
    parent = bench.new_policy(2)
    rollout = bench.collect(parent, where="test")
    parents = np.repeat(np.arange(2), 6)
    weights = np.tile(np.linspace([1.0, 0.0], [0.0, 1.0], 6), (2, 1))
    copies = parent.select(parents.tolist())
    batch = make_batch(rollout.select(parents.tolist()), copies, weights, config=bench.ppo)
    bench.update(copies, make_optimizer(copies, bench.ppo), batch, where="test", epochs=4)
    advantages = bench.objective_advantages(rollout, parent)[parents]
    estimate = algo._surrogate_improvement(copies, batch, advantages, rollout, parents)
    measured = bench.evaluate(copies) - bench.evaluate(parent)[parents]
    bench.close()
    assert np.corrcoef(estimate.ravel(), measured.ravel())[0, 1] > 0.6


def test_meta_morl_switches_into_fine_tuning_with_a_fresh_step_size():
    settings = Settings(
        algo="meta-morl",
        run=RunConfig(env_id="mo-ToyPointMass-v0", total_steps=2000, seed=0),
        ppo=PPOConfig(steps_per_task=64, num_envs=2, update_epochs=1, num_minibatches=2),
        algorithm=MetaMORLConfig(num_tasks=3, finetune_tasks=3, finetune_fraction=0.4),
    ).resolved()
    bench, algo = build(settings)
    phases, rates = [], []
    while bench.counters.learning_steps + algo.iteration_cost() <= settings.run.total_steps:
        phases.append("meta" if algo._in_meta_phase() else "fine-tune")
        algo.iterate()
        rates.append(bench.learning_rate())
    bench.close()
    switch = phases.index("fine-tune")
    assert phases == ["meta"] * switch + ["fine-tune"] * (len(phases) - switch)
    assert 1 <= switch < len(phases) - 1
    # the meta phase decays over its own budget (1200 steps) ...
    assert rates[switch - 1] < 0.3 * settings.ppo.learning_rate
    # ... and fine-tuning starts over from the initial step size
    fine_tune_cost = 3 * 64
    assert rates[switch] == pytest.approx(
        settings.ppo.learning_rate * (1 - fine_tune_cost / (2000 - algo.finetune_start))
    )
    assert any(entry.origin == "fine-tuned" for entry in algo.archive.entries)


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["pg-meta-morl", "ra"])
def test_training_improves_the_front(algo):
    """HV after the last iteration well above HV after the first iteration.

    The reference point (-1.5, -1.5) keeps every policy in the count (the targets pull apart,
    so the front has negative entries). Over seeds 0-2 the gain was 0.3-0.9 in 12k steps.
    """
    config = {
        "pg-meta-morl": PGMetaMORLConfig(num_tasks=4, augment_preferences=2, candidates=8),
        "ra": RAConfig(num_tasks=4),
    }[algo]
    settings = Settings(
        algo=algo,
        run=RunConfig(
            env_id="mo-ToyPointMass-v0",
            total_steps=10_000,
            seed=4,
            ref_point=(-1.5, -1.5),
            positive_front_only=False,
        ),
        ppo=FAST_PPO,
        algorithm=config,
    )
    result = train(settings, None, progress="none")
    first, last = result.metrics[0]["hypervolume"], result.metrics[-1]["hypervolume"]
    assert last > first + 0.2


def test_budget_including_evaluation_bounds_learning_plus_evaluation():
    base = dict(env_id="mo-ToyPointMass-v0", total_steps=3000, seed=0, eval_episodes=2)
    tiny = PPOConfig(steps_per_task=64, num_envs=2, update_epochs=1, num_minibatches=2)
    algorithm = PGMetaMORLConfig(num_tasks=2, augment_preferences=2, candidates=8)
    results = {
        flag: train(
            Settings(
                "pg-meta-morl",
                RunConfig(**base, budget_includes_evaluation=flag),
                tiny,
                algorithm,
            ),
            None,
            progress="none",
        )
        for flag in (False, True)
    }
    separate, included = results[False], results[True]
    assert separate.learning_steps <= 3000 < separate.learning_steps + separate.eval_steps
    assert included.learning_steps + included.eval_steps <= 3000
    assert included.learning_steps < separate.learning_steps
    # both are reported per iteration
    row = included.metrics[-1]
    assert (
        row["learning_steps"] + row["eval_steps"] == included.learning_steps + included.eval_steps
    )
