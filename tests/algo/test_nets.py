"""StackedPolicy: stacking never mixes policies, and it is the usual actor-critic."""

import copy
import io
import math

import numpy as np
import pytest
import torch
from torch import nn

from pgmm.config import PPOConfig
from pgmm.nets import StackedPolicy
from pgmm.ppo import clip_grad_norm_per_policy_
from tests.algo.reference import assign_gradients

OBS, ACT, M = 5, 3, 2


def _stack(k=3, seed=0, **kwargs):
    policy = StackedPolicy(k, OBS, ACT, M, generator=torch.Generator().manual_seed(seed), **kwargs)
    # distinct normaliser moments and log-stds per policy, so that mix-ups would show
    rng = np.random.default_rng(seed)
    policy.update_obs_normalizer(rng.normal(1.0, 2.0, size=(k, 20, OBS)))
    with torch.no_grad():
        policy.log_std.copy_(torch.linspace(-1.0, 0.5, k * ACT).reshape(k, ACT))
    return policy


def _obs(k, b=7, seed=1):
    return np.random.default_rng(seed).normal(1.0, 3.0, size=(k, b, OBS))


def test_shapes_and_dtypes():
    policy = _stack()
    obs = _obs(3)
    actions, log_prob, values = policy.act(obs, rng=np.random.default_rng(0))
    assert actions.shape == (3, 7, ACT)
    assert log_prob.shape == (3, 7)
    assert values.shape == (3, 7, M)
    assert actions.dtype == log_prob.dtype == values.dtype == np.float32
    lp, entropy, v = policy.evaluate_actions(obs, torch.from_numpy(actions))
    assert lp.shape == entropy.shape == (3, 7)
    assert v.shape == (3, 7, M)
    assert policy.values(obs).shape == (3, 7, M)
    assert (policy.num_policies, policy.obs_dim, policy.act_dim, policy.reward_dim) == (
        3,
        OBS,
        ACT,
        M,
    )


def test_policy_in_a_stack_computes_the_same_as_alone():
    stack = _stack(k=4)
    obs = _obs(4)
    actions = torch.randn(4, 7, ACT)
    lp, ent, values = stack.evaluate_actions(obs, actions)
    mean = stack.act(obs, deterministic=True)[0]
    for k in (0, 2, 3):
        alone = stack.select([k])
        lp_k, ent_k, values_k = alone.evaluate_actions(obs[k : k + 1], actions[k : k + 1])
        torch.testing.assert_close(lp_k[0], lp[k])
        torch.testing.assert_close(ent_k[0], ent[k])
        torch.testing.assert_close(values_k[0], values[k])
        np.testing.assert_allclose(alone.act(obs[k : k + 1], deterministic=True)[0][0], mean[k])


def test_stacked_policy_is_the_usual_mlp_actor_critic():
    # Rebuild policy 1 as nn.Linear/nn.Tanh modules from its state and compare.
    stack = _stack()
    state = stack.policy_state(1)

    def sequential(prefix):
        layers = []
        for i in range(3):
            w, b = state[f"{prefix}_w{i}"], state[f"{prefix}_b{i}"]
            linear = nn.Linear(*w.shape)
            with torch.no_grad():
                linear.weight.copy_(w.T)
                linear.bias.copy_(b[0])
            layers += [linear, nn.Tanh()]
        return nn.Sequential(*layers[:-1])

    actor, critic = sequential("actor"), sequential("critic")
    obs = torch.from_numpy(_obs(3)[1])
    x = ((obs - state["obs_mean"]) / torch.sqrt(state["obs_var"] + 1e-8)).clamp(-10, 10).float()
    actions = torch.randn(7, ACT)
    dist = torch.distributions.Normal(actor(x), state["log_std"].exp())
    lp, entropy, values = stack.evaluate_actions(_obs(3), actions.expand(3, 7, ACT))
    torch.testing.assert_close(lp[1], dist.log_prob(actions).sum(-1))
    torch.testing.assert_close(entropy[1], dist.entropy().sum(-1))
    torch.testing.assert_close(values[1], critic(x))


def test_numpy_acting_path_matches_the_torch_networks():
    policy = _stack()
    obs = _obs(3)
    actions, log_prob, values = policy.act(obs, rng=np.random.default_rng(0))
    lp, _, v = policy.evaluate_actions(obs, torch.from_numpy(actions))
    np.testing.assert_allclose(log_prob, lp.detach().numpy(), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(values, v.detach().numpy(), rtol=1e-5, atol=1e-6)
    mean, lp_mean, _ = policy.act(obs, deterministic=True)
    x = policy.normalize_observations(obs)
    np.testing.assert_allclose(mean, policy.train_forward(x.numpy())[0], rtol=1e-6)
    np.testing.assert_allclose(
        lp_mean, policy.evaluate_actions(obs, torch.from_numpy(mean))[0].detach().numpy(), rtol=1e-5
    )


def test_gradients_of_one_policy_leave_the_others_alone():
    policy = _stack()
    obs, actions = _obs(3), torch.randn(3, 7, ACT)
    lp, _, values = policy.evaluate_actions(obs, actions)
    loss = lp[1].sum() + values[1].square().sum()
    grads = assign_gradients(policy, torch.autograd.grad(loss, list(policy.parameters())))
    assert grads[1].abs().sum() > 0
    assert grads[0].abs().sum() == 0
    assert grads[2].abs().sum() == 0
    # the numpy engine too
    mean, values, cache = policy.train_forward(policy.normalize_observations(obs).numpy())
    grad_mean, grad_values = np.zeros_like(mean), np.zeros_like(values)
    grad_mean[2], grad_values[2] = 1.0, 1.0
    grads = policy.train_backward(cache, grad_mean, np.zeros((3, ACT), np.float32), grad_values)
    assert grads[2].abs().sum() > 0
    assert grads[0].abs().sum() == 0
    assert grads[1].abs().sum() == 0


def test_train_backward_matches_autograd():
    policy = _stack()
    x = policy.normalize_observations(_obs(3))
    grad_mean = torch.randn(3, 7, ACT)
    grad_log_std = torch.randn(3, ACT)
    grad_values = torch.randn(3, 7, M)
    _mean, _values, cache = policy.train_forward(x.numpy())
    manual = policy.train_backward(
        cache, grad_mean.numpy(), grad_log_std.numpy(), grad_values.numpy()
    ).clone()
    from pgmm.nets import _mlp

    out = (_mlp(x, policy._actor_layers) * grad_mean).sum() + (policy.log_std * grad_log_std).sum()
    out = out + (_mlp(x, policy._critic_layers) * grad_values).sum()
    reference = assign_gradients(policy, torch.autograd.grad(out, list(policy.parameters())))
    torch.testing.assert_close(manual, reference, atol=1e-5, rtol=1e-5)


def test_per_policy_gradient_clipping_on_the_flat_gradients():
    policy = _stack()
    grads = policy.flat_gradients
    grads.copy_(torch.randn_like(grads))
    grads[1] *= 1e-3
    before = grads.clone()
    norms = clip_grad_norm_per_policy_(grads, 0.5)
    torch.testing.assert_close(
        torch.linalg.vector_norm(grads, dim=1)[[0, 2]], torch.full((2,), 0.5), rtol=1e-5, atol=0
    )
    torch.testing.assert_close(grads[1], before[1])  # below the threshold: untouched
    torch.testing.assert_close(norms, torch.linalg.vector_norm(before, dim=1))


def test_initialisation():
    policy = StackedPolicy(
        2, OBS, ACT, M, init_log_std=-0.5, generator=torch.Generator().manual_seed(0)
    )
    for name, gain in (
        ("actor_w0", math.sqrt(2)),
        ("actor_w1", math.sqrt(2)),
        ("actor_w2", 0.01),
        ("critic_w1", math.sqrt(2)),
        ("critic_w2", 1.0),
    ):
        w = getattr(policy, name).detach()[1]
        small = min(w.shape)
        gram = w.T @ w if w.shape[0] >= w.shape[1] else w @ w.T
        torch.testing.assert_close(gram, gain**2 * torch.eye(small), atol=1e-5, rtol=1e-4)
    assert all(getattr(policy, f"actor_b{i}").abs().sum() == 0 for i in range(3))
    torch.testing.assert_close(policy.log_std.detach(), torch.full((2, ACT), -0.5))
    assert not torch.equal(policy.actor_w0[0], policy.actor_w0[1])  # independent draws
    same = StackedPolicy(2, OBS, ACT, M, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(same.flat_parameters[:, :10], policy.flat_parameters[:, :10])


def test_from_config_uses_the_network_settings():
    config = PPOConfig(hidden_sizes=(8, 4, 6), init_log_std=-1.0, obs_clip=3.0)
    policy = StackedPolicy.from_config(2, OBS, ACT, M, config)
    assert policy.hidden_sizes == (8, 4, 6)
    assert policy.actor_w3.shape == (2, 6, ACT)
    assert policy.obs_clip == 3.0
    assert policy.log_std.detach()[0, 0].item() == -1.0
    assert policy.act(_obs(2))[0].shape == (2, 7, ACT)


def test_observation_normaliser():
    policy = StackedPolicy(2, OBS, ACT, M)
    rng = np.random.default_rng(0)
    a, b = rng.normal(3.0, 2.0, (2, 40, OBS)), rng.normal(-1.0, 0.5, (2, 25, OBS))
    policy.update_obs_normalizer(a)
    policy.update_obs_normalizer(b)
    both = np.concatenate([a, b], axis=1)
    # the prior (mean 0, var 1) weighs a pseudo-count of 1e-4
    np.testing.assert_allclose(policy.obs_mean.numpy(), both.mean(1), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(policy.obs_var.numpy(), both.var(1), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(policy.obs_count.numpy(), 65 + 1e-4)
    x = policy.normalize_observations(np.full((2, 1, OBS), 1e6))
    assert torch.all(x == 10.0)
    raw = StackedPolicy(2, OBS, ACT, M, normalize_obs=False)
    raw.update_obs_normalizer(a)
    torch.testing.assert_close(raw.normalize_observations(a), torch.from_numpy(a).float())


def test_policy_state_round_trip_through_torch_save():
    source = _stack(seed=2)
    buffer = io.BytesIO()
    torch.save(source.policy_state(2), buffer)
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)
    target = _stack(k=2, seed=5)
    target.load_policy_state(0, state)
    obs = _obs(1)
    np.testing.assert_array_equal(target.obs_mean[0].numpy(), source.obs_mean[2].numpy())
    np.testing.assert_allclose(
        target.select([0]).act(obs, deterministic=True)[0],
        source.select([2]).act(obs, deterministic=True)[0],
    )
    # the other policy of the target is untouched
    assert not torch.equal(target.flat_parameters[1], source.flat_parameters[2])


def test_whole_stack_state_dict_round_trip():
    source, target = _stack(seed=3), _stack(seed=4)
    buffer = io.BytesIO()
    torch.save(source.state_dict(), buffer)
    buffer.seek(0)
    target.load_state_dict(torch.load(buffer, weights_only=True))
    torch.testing.assert_close(target.flat_parameters, source.flat_parameters)
    torch.testing.assert_close(target.obs_var, source.obs_var)
    # still live views: the numpy acting path sees the loaded weights
    np.testing.assert_allclose(
        target.act(_obs(3), deterministic=True)[0], source.act(_obs(3), deterministic=True)[0]
    )


def test_select_replicate_from_states_and_copies():
    stack = _stack(k=2)
    rep = stack.replicate(3)
    assert rep.num_policies == 6
    for j in range(6):
        torch.testing.assert_close(rep.flat_parameters[j], stack.flat_parameters[j // 3])
        torch.testing.assert_close(rep.obs_mean[j], stack.obs_mean[j // 3])
    both = StackedPolicy.from_states([stack.policy_state(1), stack.policy_state(0)])
    torch.testing.assert_close(both.flat_parameters, stack.flat_parameters[[1, 0]])
    for clone in (stack.copy(), copy.deepcopy(stack)):
        with torch.no_grad():
            clone.flat_parameters.add_(1.0)
        assert not torch.equal(clone.flat_parameters, stack.flat_parameters)
        np.testing.assert_allclose(
            clone.act(_obs(2), deterministic=True)[0],
            clone.select([0, 1]).act(_obs(2), deterministic=True)[0],
        )


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="obs_dim"):
        StackedPolicy(1, 0, 2, 2)
    with pytest.raises(ValueError, match="hidden_sizes"):
        StackedPolicy(1, 3, 2, 2, hidden_sizes=())
    policy = _stack()
    with pytest.raises(ValueError, match="obs"):
        policy.act(np.zeros((2, 4, OBS)))
    with pytest.raises(ValueError, match="obs"):
        policy.evaluate_actions(np.zeros((3, 4, OBS + 1)), torch.zeros(3, 4, ACT))
    with pytest.raises(ValueError, match="k"):
        policy.policy_state(3)
    state = policy.policy_state(0)
    with pytest.raises(ValueError, match="missing"):
        policy.load_policy_state(0, {k: v for k, v in state.items() if k != "log_std"})
    with pytest.raises(ValueError, match="obs_mean"):
        policy.load_policy_state(0, {**state, "obs_mean": torch.zeros(OBS + 1)})
    with pytest.raises(ValueError, match="states"):
        StackedPolicy.from_states([])
