"""Networks of SPEC section 4: shapes, parameter counts against upstream (notes 4.1-4.4 and
appendix A), the frozen GT-VAE, deterministic acting and the on-robot module (unit tests)."""

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from pas.learn.agent import Agent, build_agent, load_agent
from pas.config import ConfigError, load_config, save_config
from pas.learn.models import (GTVAE, CNNFeatureExtractor, PaSEncoder, build_model, check_method,
                        input_channels)
from pas.learn.models.vae import conv_out_size
from pas.learn.ppo import kl_loss, pas_matching_loss, policy_loss, value_loss
from pas.learn.ppo.storage import grid_to_float

SMALL = "model.channels=[4,4,8,8,4]"


def n_params(m):
    return sum(p.numel() for p in m.parameters())


def test_parameter_counts_match_upstream():
    vae = GTVAE()
    assert n_params(vae) == 835_201
    assert n_params(vae.encoder) == 468_928
    assert n_params(vae.decoder) == 366_273
    assert n_params(PaSEncoder(4)) == 470_464
    assert n_params(CNNFeatureExtractor(1)) == 366_144    # Sensor_CNN
    assert n_params(CNNFeatureExtractor(4)) == 367_680    # Sensor_CNN_seq
    model = build_model(load_config([], []))
    outside = n_params(model) - n_params(model.encoder) - n_params(model.gt_vae)
    assert outside == 154_325


def test_encoder_spatial_sizes_and_gt_vae_shapes():
    assert conv_out_size(100, 5) == 3
    vae = GTVAE((4, 4, 8, 8, 4)).eval()
    sizes = []
    x = torch.rand(2, 1, 100, 100)
    for layer in vae.encoder.trunk:
        x = layer(x)
        if isinstance(layer, torch.nn.Conv2d):
            sizes.append(x.shape[-1])
    assert sizes == [50, 25, 12, 6, 3]
    recon, mu, logvar = vae(torch.rand(3, 1, 100, 100))
    assert recon.shape == (3, 1, 100, 100) and mu.shape == logvar.shape == (3, 128)
    assert 0 <= recon.min() and recon.max() <= 1


def test_logvar_is_log_softplus_and_eval_uses_mean():
    vae = GTVAE((4, 4, 8, 8, 4)).eval()
    x = torch.rand(2, 1, 100, 100)
    h = vae.encoder.fc(torch.flatten(vae.encoder.trunk(x), 1))
    mu, logvar = vae.encoder(x)
    assert torch.allclose(logvar, torch.log(F.softplus(vae.encoder.var(h))), atol=1e-6)
    assert torch.equal(vae(x)[0], vae.decoder(mu))


def test_method_configs_checked():
    with pytest.raises(ConfigError, match="gt_frames"):
        check_method(load_config(["configs/seq_gt_fe.yaml"], ["env.gt_frames=1"]))
    with pytest.raises(ConfigError, match="needs model"):
        check_method(load_config(["configs/obs_fe.yaml"], ["model.sequence=true"]))
    with pytest.raises(ConfigError, match="model-based"):
        check_method(load_config([], ["method=gt-orca"]))
    expected = {"obs_fe": 1, "gt_fe": 1, "seq_obs_fe": 4, "seq_gt_fe": 4, "pas_vae": 4,
                "seq_gt_vae": 4, "quick": 4}
    for name, channels in expected.items():
        cfg = load_config([f"configs/{name}.yaml"])
        check_method(cfg)
        assert input_channels(cfg) == channels, name


def _obs(n=3, frames=4, seed=0):
    rng = np.random.default_rng(seed)
    return {"grid": rng.integers(0, 3, (n, frames, 100, 100), dtype=np.uint8),
            "gt": (rng.random((n, 1, 100, 100)) < 0.05).astype(np.uint8) * 2,
            "state": rng.normal(size=(n, 4)).astype(np.float32)}


def _randomise_bn(model):
    # Non-trivial running statistics, so eval mode differs from the defaults.
    g = torch.Generator().manual_seed(1)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.copy_(torch.rand(m.num_features, generator=g) * 0.2)
            m.running_var.copy_(torch.rand(m.num_features, generator=g) + 0.5)


def test_frozen_gt_vae_unchanged_by_an_rl_update():
    cfg = load_config(["configs/quick.yaml"], [SMALL, "ppo.gt_vae=", "ppo.est_coef=1.0"])
    model = build_model(cfg)
    _randomise_bn(model)
    before = {k: v.clone() for k, v in model.gt_vae.state_dict().items()}
    enc_before = [p.clone() for p in model.encoder.parameters()]
    opt = torch.optim.Adam(model.policy_parameters(), lr=1e-2)
    model.train()  # whatever the caller does, the GT-VAE stays in eval mode
    assert not model.gt_vae.training
    T, B = 5, 2
    obs = _obs(T * B)
    grid = grid_to_float(torch.as_tensor(obs["grid"])).view(T, B, 4, 100, 100)
    gt = grid_to_float(torch.as_tensor(obs["gt"]))
    ev = model.evaluate(grid, torch.as_tensor(obs["state"]).view(T, B, 4), torch.zeros(B, 128),
                        torch.zeros(T, B), torch.randn(T, B, 2), torch.randn(T, B, 128))
    pg, _ = policy_loss(ev["logprob"], ev["logprob"].detach() - 0.1, torch.randn(T, B), 0.2)
    loss = (pg + value_loss(ev["value"], torch.zeros(T, B), torch.ones(T, B), 0.2)
            + pas_matching_loss(ev["z"], model.gt_latent(gt)) + kl_loss(ev["mu"], ev["logvar"])
            + (model.decode(ev["z"]) - gt).pow(2).sum())
    loss.backward()
    assert all(p.grad is None for p in model.gt_vae.parameters())
    opt.step()
    model.refresh_norm_stats(grid.view(T * B, 4, 100, 100))
    after = model.gt_vae.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert any(not torch.equal(a, b) for a, b in zip(enc_before, model.encoder.parameters()))


def test_estimation_loss_has_a_gradient_path_to_the_encoder():
    cfg = load_config(["configs/quick.yaml"], [SMALL, "ppo.gt_vae="])
    model = build_model(cfg)
    obs = _obs(4)
    z, _, _, _ = model.latent(grid_to_float(torch.as_tensor(obs["grid"])))
    (model.decode(z) - grid_to_float(torch.as_tensor(obs["gt"]))).pow(2).sum().backward()
    grads = [p.grad for p in model.encoder.parameters()]
    assert all(g is not None for g in grads) and sum(g.abs().sum() for g in grads) > 0


def _agent(config="configs/quick.yaml", *extra):
    torch.manual_seed(0)
    agent = build_agent(load_config([config], [SMALL, "ppo.gt_vae=", *extra]))
    _randomise_bn(agent.model)
    return agent


def test_deterministic_act_uses_latent_and_action_means():
    agent = _agent()
    obs = _obs(3)
    h0 = agent.initial_state(3)
    start = np.ones(3, bool)
    a1, h1 = agent.act(obs, h0, start, deterministic=True)
    a2, h2 = agent.act(obs, h0, start, deterministic=True)
    assert a1.shape == (3, 2) and a1.dtype == np.float32
    assert np.array_equal(a1, a2) and torch.equal(h1, h2)
    # By hand: latent mean -> core -> action mean.
    m = agent.model
    with torch.no_grad():
        mu, _ = m.encoder(grid_to_float(torch.as_tensor(obs["grid"])))
        f, h = m.core(mu, torch.as_tensor(obs["state"]), h0, torch.ones(3))
        mean, _ = m.heads(f)
    assert np.allclose(a1, mean.numpy(), atol=1e-6)
    a3, _ = agent.act(obs, h0, start, deterministic=False)
    assert not np.allclose(a1, a3)


def test_episode_start_resets_hidden_state():
    agent = _agent()
    obs = _obs(2)
    _, h = agent.act(obs, agent.initial_state(2), np.ones(2, bool))
    a_reset, _ = agent.act(obs, h, np.array([True, False]))
    a_fresh, _ = agent.act(obs, agent.initial_state(2), np.ones(2, bool))
    assert np.allclose(a_reset[0], a_fresh[0], atol=1e-6)
    assert not np.allclose(a_reset[1], a_fresh[1])


@pytest.mark.parametrize("config", ["configs/quick.yaml", "configs/obs_fe.yaml",
                                    "configs/seq_gt_fe.yaml"])
def test_on_robot_module_matches_act_and_scripts(config):
    agent = _agent(config)
    obs = _obs(1, frames=4)
    obs["gt"] = np.repeat(obs["gt"], agent.config.env.gt_frames, axis=1)
    module = agent.on_robot_module()
    scripted = torch.jit.script(module)
    key = agent.input_key
    h_act = agent.initial_state(1)
    h_mod = torch.zeros(1, agent.model.rnn_hidden)
    start = np.ones(1, bool)
    for k in range(3):
        o = _obs(1, seed=k)
        o["gt"] = np.repeat(o["gt"], agent.config.env.gt_frames, axis=1)
        a, h_act = agent.act(o, h_act, start)
        grid = torch.as_tensor(o[key]).float() * 0.5
        with torch.no_grad():
            am, h_mod = module(grid, torch.as_tensor(o["state"]), h_mod)
            asc, _ = scripted(grid, torch.as_tensor(o["state"]), h_mod * 0 + h_mod)
        assert np.allclose(a, am.numpy(), atol=1e-5)
        start = np.zeros(1, bool)
    assert torch.allclose(h_act, h_mod, atol=1e-5)


def test_decode_only_for_vae_methods():
    agent = _agent()
    est = agent.decode(_obs(2))
    assert est.shape == (2, 100, 100) and est.dtype == np.float32
    assert 0 <= est.min() and est.max() <= 1
    assert _agent("configs/obs_fe.yaml").decode(_obs(2)) is None
    assert _agent("configs/gt_fe.yaml").input_key == "gt"


def test_load_agent_round_trip(tmp_path):
    agent = _agent()
    save_config(agent.config, tmp_path / "config.yaml")
    torch.save({"model": agent.model.state_dict()}, tmp_path / "best.pt")
    loaded = load_agent(tmp_path)
    assert isinstance(loaded, Agent)
    obs = _obs(2)
    a, _ = agent.act(obs, agent.initial_state(2), np.ones(2, bool))
    b, _ = loaded.act(obs, loaded.initial_state(2), np.ones(2, bool))
    assert np.allclose(a, b, atol=1e-6)
    assert np.allclose(agent.decode(obs), loaded.decode(obs), atol=1e-6)
    # A weights file in top/ finds the run's config one folder up.
    (tmp_path / "top").mkdir()
    (tmp_path / "best.pt").rename(tmp_path / "top" / "step_000000001.pt")
    again = load_agent(tmp_path / "top" / "step_000000001.pt")
    c, _ = again.act(obs, again.initial_state(2), np.ones(2, bool))
    assert np.array_equal(b, c)


def test_sequence_features_equal_the_step_by_step_recurrence():
    # The PPO pass runs the GRU over stretches between episode starts; it must compute exactly
    # what acting computes one step at a time, resets included (at step 0 and mid-sequence).
    m = _agent().model
    T, B = 9, 3
    g = torch.Generator().manual_seed(3)
    z = torch.randn(T, B, m.latent_dim, generator=g)
    state = torch.randn(T, B, 4, generator=g)
    h0 = torch.randn(B, m.rnn_hidden, generator=g)
    starts = torch.zeros(T, B)
    starts[0, 1] = starts[3, 0] = starts[3, 2] = starts[7, 1] = 1.0
    with torch.no_grad():
        fast = m.sequence_features(z, state, h0, starts)
        h, slow = h0, []
        for t in range(T):
            f, h = m.core(z[t], state[t], h, starts[t])
            slow.append(f)
    assert fast.shape == (T, B, m.rnn_out.out_features)
    assert torch.allclose(fast, torch.stack(slow), atol=1e-5)
    # No episode start anywhere: one GRU call over the whole sequence, still the same.
    with torch.no_grad():
        h, slow = h0, []
        for t in range(T):
            f, h = m.core(z[t], state[t], h, torch.zeros(B))
            slow.append(f)
        assert torch.allclose(m.sequence_features(z, state, h0, torch.zeros(T, B)),
                              torch.stack(slow), atol=1e-5)
