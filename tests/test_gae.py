"""GAE with termination and time-limit bootstrapping: hand-computed values (unit tests)."""

import pytest
import torch

from pas.learn.ppo.gae import compute_gae


def _col(*xs):
    return torch.tensor(xs, dtype=torch.float32).view(-1, 1)


def _run(dones=(0, 0, 0), truncated=(0, 0, 0), final=(0, 0, 0), gamma=0.5, lam=0.5):
    # rewards 1, 2, 3; values 0.5, 1.0, 1.5; V(s_T) = 2
    return compute_gae(_col(1, 2, 3), _col(0.5, 1.0, 1.5), _col(*dones), _col(*truncated),
                       _col(*final), torch.tensor([2.0]), gamma, lam)


def test_gae_no_episode_end():
    adv, ret = _run()
    # delta2 = 3 + .5*2 - 1.5 = 2.5; delta1 = 2 + .5*1.5 - 1 = 1.75; delta0 = 1 + .5*1 - .5 = 1
    # A2 = 2.5, A1 = 1.75 + .25*2.5 = 2.375, A0 = 1 + .25*2.375 = 1.59375
    assert adv[:, 0].tolist() == pytest.approx([1.59375, 2.375, 2.5])
    assert ret[:, 0].tolist() == pytest.approx([2.09375, 3.375, 4.0])


def test_gae_termination_cuts_bootstrap_and_trace():
    adv, _ = _run(dones=(0, 1, 0))
    # delta1 = 2 + 0 - 1 = 1, nothing flows from step 2; A0 = 1 + .25*1 = 1.25
    assert adv[:, 0].tolist() == pytest.approx([1.25, 1.0, 2.5])


def test_gae_truncation_bootstraps_from_final_observation():
    adv, _ = _run(dones=(0, 1, 0), truncated=(0, 1, 0), final=(0, 4.0, 0))
    # delta1 = 2 + .5*4 - 1 = 3; the trace is still cut: A0 = 1 + .25*3 = 1.75
    assert adv[:, 0].tolist() == pytest.approx([1.75, 3.0, 2.5])


def test_gae_final_values_ignored_where_not_truncated():
    a, _ = _run(dones=(0, 1, 0), final=(9.0, 9.0, 9.0))
    b, _ = _run(dones=(0, 1, 0))
    assert torch.equal(a, b)


def test_gae_last_step_done_ignores_last_value():
    adv, _ = _run(dones=(0, 0, 1))
    # delta2 = 3 - 1.5 = 1.5; A1 = 1.75 + .25*1.5 = 2.125; A0 = 1 + .25*2.125 = 1.53125
    assert adv[:, 0].tolist() == pytest.approx([1.53125, 2.125, 1.5])


def test_gae_lambda_one_gamma_one_is_return_to_go_minus_value():
    adv, ret = _run(gamma=1.0, lam=1.0)
    # returns: 1+2+3+2 = 8, 2+3+2 = 7, 3+2 = 5
    assert ret[:, 0].tolist() == pytest.approx([8.0, 7.0, 5.0])
    assert adv[:, 0].tolist() == pytest.approx([7.5, 6.0, 3.5])


def test_gae_lambda_zero_is_one_step_td():
    adv, _ = _run(lam=0.0)
    assert adv[:, 0].tolist() == pytest.approx([1.0, 1.75, 2.5])


def test_gae_envs_are_independent():
    rewards = torch.tensor([[1.0, 1.0], [1.0, 1.0]])
    values = torch.zeros(2, 2)
    dones = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    zeros = torch.zeros(2, 2)
    adv, _ = compute_gae(rewards, values, dones, zeros, zeros, torch.tensor([0.0, 10.0]),
                         gamma=1.0, gae_lambda=1.0)
    # env 0: episode ends at t=0 -> A0 = 1; new episode t=1 -> A1 = 1 + 0 (V_T = 0)
    # env 1: A1 = 1 + 10 = 11, A0 = 1 + 11 = 12
    assert adv.flatten().tolist() == pytest.approx([1.0, 12.0, 1.0, 11.0])
