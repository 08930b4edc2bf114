"""ppo.imitation: a teacher robot's actions as an extra loss of PPO (ours). The preimage of a
teacher's action under each action treatment, the loss as a distance between executed actions,
the decaying weight, the teacher labels the collector stores, and a short run in which the loss
pulls the policy to the teacher."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from pas.config import config_hash, load_config
from pas.learn.models import LimitSquash, build_model
from pas.learn.train import imitation_weight

OBS_FE = Path(__file__).resolve().parents[1] / "configs" / "obs_fe.yaml"
UNICYCLE = ["env.scenario.kinematics=unicycle", "env.scenario.robot_max_speed=0.5"]
TINY = ["model.channels=[4,4,8,8,4]", "model.latent_dim=16", "model.rnn_hidden=16",
        "model.rnn_input=16", "model.actor_hidden=16", "model.critic_hidden=[16,16]",
        "model.state_embed=8", "env.grid.size=50", "env.grid.resolution=0.2",
        "model.channels=[4,4,8,4]"]


def _state(n, g):
    s = torch.randn(n, 7, generator=g, dtype=torch.float64)
    s[:, 2:4] *= 0.5
    s[:, 5] = torch.empty(n, dtype=torch.float64).uniform_(-0.5, 0.5, generator=g)
    return s


@pytest.mark.parametrize("holonomic", [True, False])
@pytest.mark.parametrize("command", [False, True])
def test_the_preimage_gives_back_the_sample_of_an_action(holonomic, command):
    g = torch.Generator().manual_seed(0)
    sq = LimitSquash(holonomic, 0.25 if holonomic else 0.1, 0.0 if holonomic else 0.25,
                     max_speed=(2.0 if holonomic else 0.5) if command else 0.0)
    state = _state(256, g)
    u = torch.randn(256, 2, generator=g, dtype=torch.float64)
    if holonomic:
        r = torch.linalg.vector_norm(u, dim=-1, keepdim=True)
        c = sq.scale * torch.tanh(r) * u / r
        teacher = c if command else state[:, 2:4] + c   # the desired velocity
    else:
        c = sq.limits.double() * torch.tanh(u)
        # a teacher gives the change towards its target speed, unclipped (the env clips it)
        teacher = torch.stack([c[:, 0] - state[:, 5], c[:, 1]], 1) if command else c
    back = sq.preimage(teacher, state)
    keep = torch.tanh(u.abs()).max(-1).values < 0.99   # away from the limit's 1e-3 margin
    assert torch.allclose(back[keep], u[keep], atol=1e-6)


def test_a_teacher_beyond_the_limits_gets_a_finite_sample_at_the_limit():
    sq = LimitSquash(False, 0.1, 0.25)
    state = torch.zeros(2, 7)
    u = sq.preimage(torch.tensor([[0.4, -3.0], [-0.1, 0.25]]), state)
    assert torch.isfinite(u).all()
    a = sq(u, state)
    assert torch.allclose(a, torch.tensor([[0.1, -0.25], [-0.1, 0.25]]), atol=1e-3)
    hol = LimitSquash(True, 0.25)
    u = hol.preimage(torch.tensor([[5.0, 0.0], [0.0, 0.0]]), torch.zeros(2, 4))
    assert torch.isfinite(u).all() and u[1].abs().max() == 0
    assert torch.allclose(hol(u, torch.zeros(2, 4))[0], torch.tensor([0.25, 0.0]), atol=1e-3)


def test_the_loss_is_the_distance_between_the_executed_actions():
    from pas.learn.ppo import imitation_loss

    sq = LimitSquash(False, 0.1, 0.25)
    state = torch.zeros(3, 7)
    teacher = sq.preimage(torch.tensor([[0.3, 0.25], [-0.05, 0.0], [0.0, -0.125]]), state)
    mean = torch.tensor([[8.0, 8.0], [0.0, 0.0], [0.0, 0.0]])   # at both limits / at zero
    # fractions of each range: (1, 1) against (1, 1); (0, 0) against (-0.5, 0); (0, 0) against
    # (0, -0.5); the teacher's 0.3 m/s is clipped to the limit
    want = (0.0 + 0.25 + 0.25) / 3
    assert imitation_loss(mean, teacher, sq).item() == pytest.approx(want, abs=2e-3)
    hol = LimitSquash(True, 0.25)
    u = torch.tensor([[0.0, 0.0]])
    t = hol.preimage(torch.tensor([[5.0, 0.0]]), torch.zeros(1, 4))   # far beyond the disk
    assert imitation_loss(u, t, hol).item() == pytest.approx(1.0, abs=2e-3)
    assert imitation_loss(torch.ones(2, 2), torch.zeros(2, 2)).item() == 2.0   # no squash


def test_the_weight_decays_to_zero_and_is_zero_without_a_teacher():
    cfg = load_config([], ["ppo.imitation=obs-orca", "ppo.imitation_coef=2.0",
                           "ppo.imitation_frac=0.5"])
    w = [imitation_weight(cfg.ppo, u, 100) for u in (0, 25, 50, 80)]
    assert w == [2.0, 1.0, 0.0, 0.0]
    assert imitation_weight(load_config([], []).ppo, 0, 100) == 0.0


def test_the_option_at_its_default_keeps_the_config_hash():
    base = load_config([], [])
    assert config_hash(base) == config_hash(load_config([], ["ppo.imitation="]))
    assert config_hash(base) != config_hash(load_config([], ["ppo.imitation=obs-orca"]))
    with pytest.raises(Exception, match="imitation"):
        load_config([], ["ppo.imitation=dwa"])


def _setup(seed, *sets):
    """A tiny unicycle obs-fe learner with obs-orca as its teacher: config, model, collector and
    storage."""
    from pas.learn.rollout import RolloutCollector
    from pas.learn.train import new_storage

    cfg = load_config([OBS_FE], [*TINY, *UNICYCLE, "model.action_dist=command",
                                 "ppo.imitation=obs-orca", *sets])
    torch.manual_seed(seed)
    model = build_model(cfg)
    col = RolloutCollector(cfg, torch.device("cpu"))
    return cfg, model, col, new_storage(cfg, model, torch.device("cpu"))


def test_the_collector_stores_the_teachers_action_in_each_state():
    from pas.config import config_to_dict
    from pas.learn.ppo.storage import grid_to_float
    from pas.sim.envs import CrowdVectorEnv

    cfg, model, col, storage = _setup(0, "ppo.num_envs=3", "ppo.num_steps=5",
                                      "ppo.num_minibatches=1")
    mirror = CrowdVectorEnv(3, cfg.env, seed_base=cfg.train.train_seed_base, copy=False)
    mirror.reset(seed=cfg.train.train_seed_base)
    col.collect(model, storage)
    for t in range(5):   # the same episodes stepped with the stored actions
        want = mirror.orca_actions(False, config_to_dict(cfg.robot_orca))
        state = storage.state[t]
        got = model.action_squash.preimage(torch.from_numpy(want).float(), state)
        assert torch.allclose(storage.teacher[t], got, atol=1e-5)
        with torch.no_grad():
            act = model.action_squash(storage.actions[t], state)
        mirror.step(act.numpy())
    assert grid_to_float(storage.grid[0]).shape[0] == 3


def test_the_loss_pulls_the_policy_to_the_teacher():
    from pas.learn.update import NonFiniteGuard, PPOUpdate, compute_advantages, make_optimizer

    cfg, model, col, storage = _setup(1, "ppo.num_envs=4", "ppo.num_steps=16",
                                      "ppo.num_minibatches=2", "ppo.update_epochs=4",
                                      "ppo.seq_len=0", "ppo.learning_rate=3e-3")
    opt, groups = make_optimizer(model, cfg.ppo)
    up = PPOUpdate(model, opt, groups, cfg.ppo, torch.Generator().manual_seed(0), NonFiniteGuard())
    up.imitation_coef = 10.0
    col.collect(model, storage)
    compute_advantages(model, storage, cfg.ppo)
    losses = [up.run(storage)["imitation_loss"] for _ in range(10)]  # the same states
    assert losses[-1] < 0.5 * losses[0], losses
    # without the weight the loss is neither computed nor logged
    up.imitation_coef = 0.0
    col.collect(model, storage)
    compute_advantages(model, storage, cfg.ppo)
    assert "imitation_loss" not in up.run(storage)
    assert np.isfinite(losses).all()
