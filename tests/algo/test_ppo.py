"""The PPO core's pure functions against hand-computed values, and the batched update against
the autograd form of its loss (tests/algo/reference.py)."""

from dataclasses import fields

import numpy as np
import pytest
import torch

from pgmm.config import PPOConfig
from pgmm.evaluation import evaluate
from pgmm.nets import StackedPolicy
from pgmm.normalization import merge_moments_
from pgmm.ppo import (
    PPOBatch,
    clip_grad_norm_per_policy_,
    gae,
    linear_lr,
    load_optimizer_policy_state,
    make_batch,
    make_optimizer,
    normalise,
    optimizer_policy_state,
    ppo_update,
    scalarise,
)
from pgmm.rollout import RolloutCollector
from tests.algo import reference
from tests.algo.conftest import random_batch
from tests.algo.toy_env import make_toy_vector_env


# ------------------------------------------------------------------------ running moments
def test_merge_moments_hand_computed():
    # {1} merged with {2, 4} is {1, 2, 4}: mean 7/3, population variance 14/9
    mean, var, count = np.array([1.0]), np.array([0.0]), np.array(1.0)
    merge_moments_(mean, var, count, np.array([[2.0], [4.0]]))
    assert mean == pytest.approx([7 / 3])
    assert var == pytest.approx([14 / 9])
    assert count == 3.0


def test_merge_moments_equals_moments_of_the_union_per_group():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 7, 3)), rng.normal(2.0, 3.0, size=(2, 5, 3))
    mean, var, count = a.mean(1), a.var(1), np.full(2, 7.0)
    merge_moments_(mean, var, count, b)
    union = np.concatenate([a, b], axis=1)
    np.testing.assert_allclose(mean, union.mean(1))
    np.testing.assert_allclose(var, union.var(1))
    np.testing.assert_array_equal(count, [12.0, 12.0])


# ----------------------------------------------------------------------------------- GAE
# Three steps of one env; rewards 1, 2, 3; V(s_t) = 0.5, 1, 1.5; V(s_{t+1}) = 1, 1.5, 2;
# γ = λ = 0.5, so γλ = 0.25.
R = np.array([1.0, 2.0, 3.0])
V = np.array([0.5, 1.0, 1.5])
NV = np.array([1.0, 1.5, 2.0])


def _gae1(rewards, values, next_values, terminated, dones, **kw):
    adv, ret = gae(
        np.asarray(rewards)[:, None, None],
        np.asarray(values)[:, None, None],
        np.asarray(next_values)[:, None, None],
        np.asarray(terminated)[:, None],
        np.asarray(dones)[:, None],
        **{"gamma": 0.5, "gae_lambda": 0.5, **kw},
    )
    return adv[:, 0, 0], ret[:, 0, 0]


def test_gae_without_episode_ends():
    # δ = 1 + 0.5 − 0.5 = 1, 2 + 0.75 − 1 = 1.75, 3 + 1 − 1.5 = 2.5
    adv, ret = _gae1(R, V, NV, [False] * 3, [False] * 3)
    np.testing.assert_allclose(adv, [1.0 + 0.25 * 2.375, 1.75 + 0.25 * 2.5, 2.5])
    np.testing.assert_allclose(ret, adv + V)


def test_gae_termination_cuts_bootstrap_and_trace():
    # terminated at t = 1: δ1 = 2 − 1 = 1 whatever V(s_2) says; A0 = 1 + 0.25·1
    adv, _ = _gae1(R, V, [1.0, 100.0, 2.0], [False, True, False], [False, True, False])
    np.testing.assert_allclose(adv, [1.25, 1.0, 2.5])


def test_gae_truncation_bootstraps_from_final_value_and_cuts_trace():
    # truncated at t = 1 with V(final obs) = 4: δ1 = 2 + 0.5·4 − 1 = 3; A0 = 1 + 0.25·3
    adv, _ = _gae1(R, V, [1.0, 4.0, 2.0], [False, False, False], [False, True, False])
    np.testing.assert_allclose(adv, [1.75, 3.0, 2.5])


def test_gae_is_per_objective_and_per_env():
    rewards = np.stack([np.stack([R, 2 * R], -1), np.stack([R, R], -1)], 1)  # [T, 2 envs, 2]
    values = np.broadcast_to(V[:, None, None], rewards.shape)
    next_values = np.broadcast_to(NV[:, None, None], rewards.shape)
    term = np.array([[False, False], [False, True], [False, False]])
    adv, _ = gae(rewards, values, next_values, term, term, gamma=0.5, gae_lambda=0.5)
    np.testing.assert_allclose(adv[:, 0, 0], _gae1(R, V, NV, [False] * 3, [False] * 3)[0])
    np.testing.assert_allclose(adv[:, 0, 1], _gae1(2 * R, V, NV, [False] * 3, [False] * 3)[0])
    np.testing.assert_allclose(adv[:, 1, 1], [1.25, 1.0, 2.5])


def test_gae_lambda_one_gamma_one_is_monte_carlo():
    _adv, ret = _gae1(R, V, NV, [False] * 3, [False] * 3, gamma=1.0, gae_lambda=1.0)
    np.testing.assert_allclose(ret, [1 + 2 + 3 + 2.0, 2 + 3 + 2.0, 3 + 2.0])


def test_gae_rejects_bad_arguments():
    ok = np.zeros((3, 1, 2)), np.zeros((3, 1))
    with pytest.raises(ValueError, match="gamma"):
        gae(ok[0], ok[0], ok[0], ok[1], ok[1], gamma=1.5, gae_lambda=0.9)
    with pytest.raises(ValueError, match="next_values"):
        gae(ok[0], ok[0], np.zeros((2, 1, 2)), ok[1], ok[1], gamma=0.9, gae_lambda=0.9)
    with pytest.raises(ValueError, match="dones"):
        gae(ok[0], ok[0], ok[0], ok[1], np.zeros((3, 2)), gamma=0.9, gae_lambda=0.9)


# ---------------------------------------------------------------- scalarisation, clipping
def test_scalarise_and_normalise():
    adv = np.array([[[1.0, 2.0], [3.0, -1.0]]])
    np.testing.assert_allclose(scalarise(adv, [[[0.25, 0.75]]]), [[1.75, 0.0]])
    x = np.array([[1.0, 2.0, 3.0], [2.0, 2.0, 5.0]])
    np.testing.assert_allclose(normalise(x, eps=0.0)[0], [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(normalise(x), reference.normalise(torch.tensor(x)).numpy())
    assert normalise(x.astype(np.float32)).dtype == np.float32


def test_clip_grad_norm_per_policy():
    grads = torch.tensor([[3.0, 4.0], [0.3, 0.4]])
    norms = clip_grad_norm_per_policy_(grads, 1.0)
    torch.testing.assert_close(norms, torch.tensor([5.0, 0.5]))
    torch.testing.assert_close(grads, torch.tensor([[0.6, 0.8], [0.3, 0.4]]))


def test_linear_lr():
    config = PPOConfig(learning_rate=1e-3)
    assert linear_lr(config, 0, 100) == 1e-3
    assert linear_lr(config, 75, 100) == pytest.approx(2.5e-4)
    assert linear_lr(config, 150, 100) == 0.0
    assert linear_lr(PPOConfig(learning_rate=1e-3, lr_decay=False), 75, 100) == 1e-3
    with pytest.raises(ValueError, match="total_steps"):
        linear_lr(config, 0, 0)


# ------------------------------------------------------------------------ make_batch
def _rollout(k=2, e=2, steps=12, max_steps=5, seed=0):
    env = make_toy_vector_env(k * e, seed=seed, max_episode_steps=max_steps)
    policy = StackedPolicy(k, 3, 2, 2, generator=torch.Generator().manual_seed(seed))
    collector = RolloutCollector(env, k, config=PPOConfig(gamma=0.9), seed=seed)
    return policy, collector.collect(policy, steps)


def test_make_batch_matches_gae_with_truncation_bootstrap():
    policy, rollout = _rollout()
    config = PPOConfig(gamma=0.9, gae_lambda=0.8)
    prefs = np.array([[0.3, 0.7], [1.0, 0.0]])
    batch = make_batch(rollout, policy, prefs, config=config)
    k, t, e = rollout.log_prob.shape
    assert rollout.truncated[:, 4].all()
    assert rollout.truncated.sum() == 2 * k * e

    done = rollout.terminated | rollout.truncated
    arrays = (rollout.rewards, rollout.values, rollout.next_values, rollout.terminated, done)
    adv, ret = gae(*(np.moveaxis(a, 1, 0) for a in arrays), gamma=0.9, gae_lambda=0.8)
    adv, ret = np.moveaxis(adv, 0, 1), np.moveaxis(ret, 0, 1)
    # each objective's advantage back in raw units before the weighted sum (PGMORL)
    scale = np.sqrt(policy.ret_var.numpy() + 1e-8)[:, None, None, :]
    assert not np.allclose(scale, 1.0)
    expected = (adv * scale * prefs[:, None, None, :]).sum(-1).reshape(k, t * e)
    np.testing.assert_allclose(batch.advantages.numpy(), expected, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(
        batch.returns.numpy(), ret.reshape(k, t * e, 2), rtol=1e-4, atol=1e-5
    )
    assert batch.obs.shape == (k, t * e, 3)
    assert batch.actions.shape == (k, t * e, 2)


def test_make_batch_log_prob_options_and_no_scaling():
    policy, rollout = _rollout()
    prefs = np.full((2, 2), 0.5)
    config = PPOConfig()
    recomputed = make_batch(rollout, policy, prefs, config=config)
    with torch.no_grad():
        log_prob = policy.evaluate_actions(
            rollout.obs.reshape(2, -1, 3), torch.from_numpy(rollout.actions.reshape(2, -1, 2))
        )[0]
    torch.testing.assert_close(recomputed.log_prob, log_prob)
    recorded = make_batch(rollout, policy, prefs, config=config, recompute_log_prob=False)
    np.testing.assert_array_equal(recorded.log_prob.numpy(), rollout.log_prob.reshape(2, -1))
    # without reward scaling the advantages are scalarised as they are
    unscaled = PPOConfig(scale_rewards=False, gamma=0.9, gae_lambda=0.8)
    raw = make_batch(rollout, policy, prefs, config=unscaled, recompute_log_prob=False)
    done = rollout.terminated | rollout.truncated
    arrays = (rollout.rewards, rollout.values, rollout.next_values, rollout.terminated, done)
    adv, _ = gae(*(np.moveaxis(a, 1, 0) for a in arrays), gamma=0.9, gae_lambda=0.8)
    expected = (np.moveaxis(adv, 0, 1) * 0.5).sum(-1).reshape(2, -1)
    np.testing.assert_allclose(raw.advantages.numpy(), expected, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("recompute", [True, False])
def test_make_batch_of_copies_is_the_batch_of_the_copied_rollout(recompute):
    policy, rollout = _rollout()
    copies = [1, 0, 0, 1, 1]
    prefs = np.random.default_rng(0).dirichlet(np.ones(2), size=len(copies))
    config = PPOConfig(gamma=0.9, gae_lambda=0.8)
    ours = make_batch(
        rollout, policy, prefs, config=config, recompute_log_prob=recompute, copies=copies
    )
    theirs = make_batch(
        rollout.select(copies),
        policy.select(copies),
        prefs,
        config=config,
        recompute_log_prob=recompute,
    )
    for f in fields(PPOBatch):  # bit for bit: the same numbers, computed once per policy
        assert torch.equal(getattr(ours, f.name), getattr(theirs, f.name)), f.name
    assert not torch.equal(ours.advantages[1], ours.advantages[2])  # same data, own ω


def test_make_batch_rejects_bad_copies():
    policy, rollout = _rollout()
    for copies, match in (
        ([0, 2], r"copies: expected indices in \[0, 2\), got \[0, 2\]"),
        ([], "copies: expected a non-empty list of policy indices"),
        ([0.5], "copies: expected a non-empty list of policy indices"),
    ):
        prefs = np.ones((max(len(copies), 1), 2))
        with pytest.raises(ValueError, match=match):
            make_batch(rollout, policy, prefs, config=PPOConfig(), copies=copies)
    with pytest.raises(ValueError, match=r"preferences: expected shape \[3, 2\]"):
        make_batch(rollout, policy, np.ones((2, 2)), config=PPOConfig(), copies=[0, 1, 1])


def test_make_batch_rejects_bad_preferences_and_policy():
    policy, rollout = _rollout()
    with pytest.raises(ValueError, match="preferences"):
        make_batch(rollout, policy, np.ones((2, 3)), config=PPOConfig())
    with pytest.raises(ValueError, match="policy"):
        make_batch(rollout, policy.select([0]), np.ones((1, 2)), config=PPOConfig())


def test_batch_merge_policies_and_shape_checks():
    k, s = 3, 4
    batch = PPOBatch(
        torch.randn(k, s, 5),
        torch.randn(k, s, 2),
        torch.randn(k, s),
        torch.arange(k * s, dtype=torch.float32).reshape(k, s),
        torch.randn(k, s, 2),
    )
    merged = batch.merge_policies()
    assert merged.num_policies == 1
    assert merged.num_samples == k * s
    torch.testing.assert_close(merged.advantages[0], torch.arange(k * s, dtype=torch.float32))
    with pytest.raises(ValueError, match="returns"):
        PPOBatch(
            torch.randn(k, s, 5),
            torch.randn(k, s, 2),
            torch.randn(k, s),
            torch.randn(k, s),
            torch.randn(k, s + 1, 2),
        )


# ---------------------------------------------------------------------------- the update
@pytest.mark.parametrize("normalize_advantages", [True, False])
def test_one_update_step_follows_the_autograd_gradient_of_ppo_loss(normalize_advantages):
    # One epoch of one minibatch (order does not matter for a mean): the hand-written gradient
    # must move the parameters exactly as Adam on autograd's gradient of ppo_loss does.
    g = torch.Generator().manual_seed(0)
    config = PPOConfig(
        update_epochs=1,
        num_minibatches=1,
        entropy_coef=0.01,
        max_grad_norm=1e9,
        normalize_advantages=normalize_advantages,
        clip_coef=0.1,
    )
    policy = StackedPolicy(3, 4, 2, 2, init_log_std=-0.5, generator=g)
    policy.update_obs_normalizer(torch.randn(3, 50, 4, generator=g))
    batch = random_batch(3, 64, g)
    oracle = policy.copy()

    ppo_update(policy, make_optimizer(policy, config), batch, config=config, learning_rate=1e-3)

    loss = reference.ppo_loss(
        oracle,
        batch.obs,
        batch.actions,
        batch.log_prob,
        batch.advantages,
        batch.returns,
        config=config,
    )
    grads = torch.autograd.grad(loss.sum(), list(oracle.parameters()))
    assert reference.assign_gradients(oracle, grads).abs().max() > 0
    optimizer = make_optimizer(oracle, config)
    for group in optimizer.param_groups:
        group["lr"] = 1e-3
    optimizer.step()
    torch.testing.assert_close(policy.flat_parameters, oracle.flat_parameters, atol=1e-6, rtol=0)


def test_update_of_a_stack_equals_updates_of_each_policy_alone():
    # Stacking must not mix policies: not in the forward, the gradients, the per-policy
    # gradient clipping (active here, with different norms) or Adam's state.
    g = torch.Generator().manual_seed(1)
    config = PPOConfig(update_epochs=3, num_minibatches=1, max_grad_norm=0.05)
    stack = StackedPolicy(2, 4, 2, 2, generator=g)
    batch = random_batch(2, 32, g)
    batch = PPOBatch(
        batch.obs,
        batch.actions,
        batch.log_prob,
        batch.advantages * torch.tensor([[1.0], [10.0]]),
        batch.returns,
    )
    alone = [stack.select([k]) for k in range(2)]
    stats = ppo_update(
        stack, make_optimizer(stack, config), batch, config=config, learning_rate=3e-4, generator=g
    )
    for k, policy in enumerate(alone):
        ppo_update(
            policy,
            make_optimizer(policy, config),
            reference.select_policies(batch, [k]),
            config=config,
            learning_rate=3e-4,
            generator=g,
        )
        torch.testing.assert_close(
            stack.flat_parameters[k], policy.flat_parameters[0], atol=1e-6, rtol=0
        )
    assert set(stats) == {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"}
    assert all(v.shape == (2,) for v in stats.values())


def test_update_accepts_a_batch_broadcast_from_one_policy():
    # e.g. n copies of the meta-policy adapting on the meta-policy's own data
    g = torch.Generator().manual_seed(4)
    config = PPOConfig(update_epochs=1, num_minibatches=1)
    copies = StackedPolicy(1, 4, 2, 2, generator=g).replicate(3)
    one = random_batch(1, 32, g)
    shared = PPOBatch(
        *(
            t.expand(3, *t.shape[1:])
            for t in (one.obs, one.actions, one.log_prob, one.advantages, one.returns)
        )
    )
    ppo_update(copies, make_optimizer(copies, config), shared, config=config, learning_rate=1e-3)
    torch.testing.assert_close(copies.flat_parameters[0], copies.flat_parameters[2])


def test_update_rejects_foreign_optimizer_and_tiny_batches():
    g = torch.Generator().manual_seed(2)
    policy, other = StackedPolicy(1, 4, 2, 2), StackedPolicy(1, 4, 2, 2)
    with pytest.raises(ValueError, match="optimizer"):
        ppo_update(
            policy,
            make_optimizer(other, PPOConfig()),
            random_batch(1, 64, g),
            config=PPOConfig(),
            learning_rate=1e-3,
        )
    with pytest.raises(ValueError, match=r"samples per policy \(\d per minibatch\), got"):
        ppo_update(
            policy,
            make_optimizer(policy, PPOConfig()),
            random_batch(1, 40, g),
            config=PPOConfig(),
            learning_rate=1e-3,
        )


def test_optimizer_state_per_policy_round_trip_and_zero_grad_is_harmless():
    g = torch.Generator().manual_seed(3)
    config = PPOConfig(update_epochs=1, num_minibatches=2)
    policy = StackedPolicy(2, 4, 2, 2, generator=g)
    optimizer = make_optimizer(policy, config)
    ppo_update(policy, optimizer, random_batch(2, 16, g), config=config, learning_rate=1e-3)
    state = optimizer_policy_state(optimizer, 1)
    assert float(state["step"]) == 2.0
    assert state["exp_avg"].shape == (policy.flat_parameters.shape[1],)
    fresh_policy = policy.select([1])
    fresh = make_optimizer(fresh_policy, config)
    load_optimizer_policy_state(fresh, 0, state)
    torch.testing.assert_close(optimizer_policy_state(fresh, 0)["exp_avg_sq"], state["exp_avg_sq"])
    optimizer.zero_grad()  # detaches the gradient buffer; the next update must reattach it
    ppo_update(policy, optimizer, random_batch(2, 16, g), config=config, learning_rate=1e-3)
    assert policy.policy_parameters[0].grad is not None
    assert float(optimizer_policy_state(optimizer, 0)["step"]) == 4.0


# ------------------------------------------------------------------------- learning smoke
def test_ppo_learns_two_preferences_in_one_stack():
    # Two policies in one stack, preferring objective 0 and objective 1 of the toy env (reach
    # target 0, reach target 1). Within a few thousand steps each, the scalarised return must
    # clearly improve and each policy must move towards its own target.
    config = PPOConfig(steps_per_task=512, num_envs=4, num_minibatches=8)
    prefs = np.array([[0.9, 0.1], [0.1, 0.9]])
    g = torch.Generator().manual_seed(0)
    policy = StackedPolicy.from_config(2, 3, 2, 2, config, generator=g)
    optimizer = make_optimizer(policy, config)
    collector = RolloutCollector(make_toy_vector_env(8, seed=0), 2, config=config, seed=0)
    eval_env = make_toy_vector_env(4, seed=100)

    def scalarised():
        result = evaluate(eval_env, policy, episodes_per_policy=2, seed=1)
        return (result.objectives * prefs).sum(1), result.objectives

    before, _ = scalarised()
    for _ in range(8):
        rollout = collector.collect(policy, config.rollout_length)
        batch = make_batch(rollout, policy, prefs, config=config)
        ppo_update(policy, optimizer, batch, config=config, learning_rate=3e-4, generator=g)
    after, objectives = scalarised()
    assert np.all(after > before + 0.3), (before, after)
    assert np.all(after > 0.5), after  # the best possible is about 0.83
    assert objectives[0, 0] > objectives[1, 0] + 0.5
    assert objectives[1, 1] > objectives[0, 1] + 0.5


def test_direct_fused_adam_step_is_bit_identical_to_torch_optim():
    from pgmm.ppo import _AdamStep

    config = PPOConfig()
    policies = [StackedPolicy(3, 4, 2, 2, generator=torch.Generator().manual_seed(1)) for _ in "ab"]
    optimizers = [make_optimizer(p, config) for p in policies]
    direct = _AdamStep(optimizers[1])
    grads = torch.Generator().manual_seed(2)
    for step in range(4):
        g = torch.randn(policies[0].flat_gradients.shape, generator=grads)
        for policy in policies:
            policy.flat_gradients.copy_(g)
        for opt in optimizers:
            opt.param_groups[0]["lr"] = 1e-3 / (step + 1)
        optimizers[0].step()
        direct()
    np.testing.assert_array_equal(
        policies[0].flat_parameters.numpy(), policies[1].flat_parameters.numpy()
    )
    for k in range(3):
        a, b = (optimizer_policy_state(opt, k) for opt in optimizers)
        for name in ("exp_avg", "exp_avg_sq", "step"):
            np.testing.assert_array_equal(a[name].numpy(), b[name].numpy())
