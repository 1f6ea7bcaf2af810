"""The test oracle (tests/algo/reference.py) against hand-computed values, so that the library
code held to it is held to the paper's maths."""

import math

import numpy as np
import pytest
import torch

from tests.algo.reference import clipped_policy_loss, scale_rewards_, value_loss


# ---------------------------------------------------------------------------------- losses
def test_clipped_policy_loss_four_clip_cases():
    # (A, δ): (1, 1.5) clipped at 1.2; (1, 0.5) unclipped; (−1, 1.5) unclipped; (−1, 0.5) clipped
    adv = torch.tensor([[1.0, 1.0, -1.0, -1.0]])
    log_prob = torch.log(torch.tensor([[1.5, 0.5, 1.5, 0.5]])).requires_grad_()
    out = clipped_policy_loss(log_prob, torch.zeros(1, 4), adv, clip_coef=0.2)
    assert out.loss.item() == pytest.approx((-1.2 - 0.5 + 1.5 + 0.8) / 4)
    assert out.clip_fraction.item() == 1.0
    kl = np.mean([r - 1 - math.log(r) for r in (1.5, 0.5, 1.5, 0.5)])
    assert out.approx_kl.item() == pytest.approx(kl, rel=1e-6)
    (grad,) = torch.autograd.grad(out.loss.sum(), log_prob)
    # no gradient where the clipped term is the max; −A·δ/4 elsewhere
    np.testing.assert_allclose(grad.numpy(), [[0.0, -0.5 / 4, 1.5 / 4, 0.0]], atol=1e-7)


def test_clipped_policy_loss_inside_the_clip_range_and_per_policy():
    log_prob = torch.log(torch.tensor([[1.1, 1.1], [1.0, 1.0]]))
    adv = torch.tensor([[2.0, 2.0], [1.0, -1.0]])
    out = clipped_policy_loss(log_prob, torch.zeros(2, 2), adv, clip_coef=0.2)
    torch.testing.assert_close(out.loss, torch.tensor([-2.2, 0.0]))
    torch.testing.assert_close(out.clip_fraction, torch.zeros(2))


def test_value_loss_hand_computed():
    values = torch.tensor([[[1.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]]])
    torch.testing.assert_close(value_loss(values, torch.zeros(2, 2, 2)), torch.tensor([0.625, 0.0]))


# ---------------------------------------------------------------------------- reward scaler
def test_scale_rewards_hand_computed_two_steps():
    # One env, one objective, γ = 0.5, prior moments (mean 0, var 1, count 1).
    mean, var, count = np.zeros((1, 1)), np.ones((1, 1)), np.ones(1)
    ret = np.zeros((1, 1, 1))
    # step 1: return 2; moments of {prior, 2}: mean 1, var (1 + 0 + 4·½)/2 = 1.5
    scaled = scale_rewards_(
        np.full((1, 1, 1), 2.0), ret, np.zeros((1, 1), bool), mean, var, count, gamma=0.5, clip=10
    )
    assert ret[0, 0, 0] == pytest.approx(2.0)
    assert var[0, 0] == pytest.approx(1.5)
    assert scaled[0, 0, 0] == pytest.approx(2.0 / math.sqrt(1.5 + 1e-8))
    # step 2 ends the episode: return 0.5·2 + 2 = 3; var (1.5·2 + 0 + 2²·(2·1/3))/3 = 17/9
    scaled = scale_rewards_(
        np.full((1, 1, 1), 2.0), ret, np.ones((1, 1), bool), mean, var, count, gamma=0.5, clip=10
    )
    assert mean[0, 0] == pytest.approx(5 / 3)
    assert var[0, 0] == pytest.approx(17 / 9)
    assert count[0] == 3.0
    assert scaled[0, 0, 0] == pytest.approx(2.0 / math.sqrt(17 / 9 + 1e-8))
    assert ret[0, 0, 0] == 0.0  # reset at the episode's end


def test_scale_rewards_clip_and_groups():
    # two groups (policies) of one env; a huge count keeps the tiny variance 1e-4 in place
    def moments():
        return np.zeros((2, 2)), np.full((2, 2), 1e-4), np.full(2, 1e12)

    rewards = np.array([[[1.0, -1.0]], [[0.0, 0.0]]])
    no_dones = np.zeros((2, 1), bool)
    clipped = scale_rewards_(rewards, np.zeros((2, 1, 2)), no_dones, *moments(), gamma=0.9, clip=10)
    np.testing.assert_allclose(clipped, [[[10.0, -10.0]], [[0.0, 0.0]]])  # ±100 clipped
    unclipped = scale_rewards_(
        rewards, np.zeros((2, 1, 2)), no_dones, *moments(), gamma=0.9, clip=None
    )
    np.testing.assert_allclose(unclipped[0, 0], np.array([1, -1]) / np.sqrt(1e-4 + 1e-8), rtol=1e-6)
