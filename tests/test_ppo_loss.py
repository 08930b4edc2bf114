"""Clipped PPO losses and the PaS auxiliary losses: hand-computed values (unit tests)."""

import math

import pytest
import torch

from pas.learn.models.vae import elbo_loss
from pas.learn.ppo.loss import (annealed_lr, estimation_loss, kl_loss, normalize_advantages,
                                pas_matching_loss, policy_loss, value_loss)


def test_policy_loss_clipped_surrogate_values_and_gradient():
    ratios = torch.tensor([1.5, 0.5, 1.1])
    old = torch.zeros(3)
    new = ratios.log().requires_grad_()
    adv = torch.tensor([1.0, 1.0, -2.0])
    loss, stats = policy_loss(new, old, adv, clip_coef=0.2)
    # max(-A r, -A clip(r)): -1.2 (clipped at 1.2), -0.5 (unclipped: 0.5 < 0.8), 2.2
    assert loss.item() == pytest.approx((-1.2 - 0.5 + 2.2) / 3)
    assert stats["clipfrac"].item() == pytest.approx(2 / 3)
    kl = ((0.5 - math.log(1.5)) + (-0.5 - math.log(0.5)) + (0.1 - math.log(1.1))) / 3
    assert stats["approx_kl"].item() == pytest.approx(kl, rel=1e-5)
    loss.backward()
    # d/dlogp of -A r is -A r where unclipped, 0 where the clipped branch is active
    assert new.grad.tolist() == pytest.approx([0.0, -0.5 / 3, 2.2 / 3], rel=1e-5)


def test_policy_loss_ratio_one_is_minus_mean_advantage():
    adv = torch.tensor([1.0, -3.0, 5.0])
    loss, stats = policy_loss(torch.zeros(3), torch.zeros(3), adv, 0.2)
    assert loss.item() == pytest.approx(-1.0)
    assert stats["clipfrac"].item() == 0.0


def test_value_loss_clipped_and_unclipped():
    new = torch.tensor([1.0, 3.0])
    old = torch.tensor([0.0, 2.9])
    ret = torch.tensor([2.0, 2.0])
    # sample 0: max((1-2)^2, (0.2-2)^2) = 3.24; sample 1: max(1, (3.0-2)^2) = 1
    assert value_loss(new, old, ret, 0.2, clip=True).item() == pytest.approx(0.5 * (3.24 + 1) / 2)
    assert value_loss(new, old, ret, 0.2, clip=False).item() == pytest.approx(0.5)


def test_pas_matching_loss_is_element_mean_and_target_fixed():
    z_obs = torch.tensor([[1.0, 2.0], [3.0, 4.0]], requires_grad=True)
    z_gt = torch.tensor([[0.0, 2.0], [1.0, 1.0]], requires_grad=True)
    loss = pas_matching_loss(z_obs, z_gt)
    assert loss.item() == pytest.approx((1 + 0 + 4 + 9) / 4)
    loss.backward()
    assert z_gt.grad is None
    assert z_obs.grad.flatten().tolist() == pytest.approx([0.5, 0.0, 1.0, 1.5])  # 2 (zo - zg) / 4


def test_kl_loss_values():
    assert kl_loss(torch.zeros(3, 4), torch.zeros(3, 4)).item() == 0.0
    mu = torch.tensor([[1.0, 2.0]])
    logvar = torch.tensor([[0.0, math.log(2.0)]])
    # -1/2 [(1 + 0 - 1 - 1) + (1 + ln 2 - 4 - 2)] = 3 - ln(2)/2
    assert kl_loss(mu, logvar).item() == pytest.approx(3 - math.log(2) / 2)


def test_estimation_and_elbo_sum_over_cells_mean_over_batch():
    decoded = torch.ones(2, 1, 2, 2)
    gt = torch.zeros(2, 1, 2, 2)
    assert estimation_loss(decoded, gt).item() == pytest.approx(4.0)
    mu = torch.tensor([[1.0, 2.0], [0.0, 0.0]])
    logvar = torch.zeros(2, 2)
    loss, rec, kl = elbo_loss(decoded, gt, mu, logvar, kl_coef=0.5)
    assert rec.item() == pytest.approx(4.0)
    assert kl.item() == pytest.approx((0.5 * 5 + 0.0) / 2)  # KL = |mu|^2 / 2 with sigma = 1
    assert loss.item() == pytest.approx(4.0 + 0.5 * 1.25)


def test_normalize_advantages():
    out = normalize_advantages(torch.tensor([1.0, 2.0, 3.0]))
    assert out.tolist() == pytest.approx([-1 / (1 + 1e-5), 0.0, 1 / (1 + 1e-5)])


def test_annealed_lr_plain_line_and_knee():
    # knee at the end: the plain decay lr * (1 - t), bit for bit
    for u in (0, 1, 37, 99):
        assert annealed_lr(3e-4, u, 100) == 3e-4 * (1.0 - u / 100)
    # knee at 3/4 of the updates at 3e-5: 3e-4 -> 3e-5 over 0..75, then 3e-5 -> 0 over 75..100
    assert annealed_lr(3e-4, 0, 100, 0.75, 3e-5) == pytest.approx(3e-4)
    assert annealed_lr(3e-4, 25, 100, 0.75, 3e-5) == pytest.approx(2.1e-4)
    assert annealed_lr(3e-4, 75, 100, 0.75, 3e-5) == pytest.approx(3e-5)
    assert annealed_lr(3e-4, 90, 100, 0.75, 3e-5) == pytest.approx(1.2e-5)
    assert annealed_lr(3e-4, 100, 100, 0.75, 3e-5) == 0.0
