"""The pieces of the training loop, one by one: rollout collection, advantages, the PPO update,
the non-finite guard, checkpoints and progress.csv (unit tests, tiny networks, CPU)."""

import numpy as np
import pytest
import torch

from pas.config import load_config
from pas.learn.agent import build_agent
from pas.learn.checkpoints import (PROGRESS_FIELDS, ProgressLog, RunCheckpoints, rng_state,
                                   set_rng_state)
from pas.learn.rollout import RolloutCollector, replay_steps
from pas.learn.train import new_storage
from pas.learn.update import (NonFiniteAbort, NonFiniteGuard, PPOUpdate, compute_advantages,
                              make_optimizer)
from pas.sim.envs import CrowdVectorEnv

TINY = ["model.channels=[4,4,8,8,4]", "ppo.num_envs=4", "ppo.num_steps=12",
        "ppo.num_minibatches=2", "ppo.update_epochs=2", "env.scenario.max_steps=10"]


@pytest.fixture
def parts():
    torch.manual_seed(0)
    cfg = load_config(["configs/obs_fe.yaml"], TINY)
    agent = build_agent(cfg)
    device = torch.device("cpu")
    return cfg, agent.model, RolloutCollector(cfg, device), new_storage(cfg, agent.model, device)


def test_collection_fills_the_storage_and_bootstraps_timeouts(parts):
    cfg, model, collector, storage = parts
    out = collector.collect(model, storage)
    T = cfg.ppo.num_steps
    assert storage.episode_start[0].eq(1).all()  # the first observation starts every episode
    # 10-step episodes in 12 steps: every env ends one; timeouts carry V(final observation)
    ended = storage.dones.sum(0)
    assert (ended >= 1).all()
    trunc = storage.truncated.bool()
    assert trunc.any() and torch.all(storage.final_values[trunc] != 0)
    assert torch.all(storage.final_values[~trunc] == 0)
    assert out["reward_sum"] == pytest.approx(float(storage.rewards.sum()), rel=1e-5)
    assert len(collector.recent) == int(ended.sum()) and storage.last_value.abs().sum() > 0
    # the next rollout starts where this one stopped (episode starts after the ends)
    assert torch.equal(collector.episode_start, storage.dones[T - 1])


def test_collector_state_puts_the_envs_back_in_their_episodes(parts):
    cfg, model, collector, storage = parts
    torch.manual_seed(1)
    collector.collect(model, storage)
    state = collector.state_dict()
    again = RolloutCollector(cfg, torch.device("cpu"))
    again.load_state_dict(state)
    for key in ("grid", "gt", "state"):
        assert np.array_equal(again.obs[key], collector.obs[key]), key
    assert torch.equal(again.hidden, collector.hidden)
    assert list(again.recent) == list(collector.recent)
    # and both go on identically
    torch.manual_seed(2)
    collector.collect(model, storage)
    first = storage.rewards.clone()
    torch.manual_seed(2)
    again.collect(model, storage)
    assert torch.equal(storage.rewards, first)


def test_replay_aligns_episodes_of_different_lengths():
    cfg = load_config([], ["env.scenario.max_steps=50"])
    ref = CrowdVectorEnv(3, cfg.env, seed_base=40, copy=True)
    ref.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (5, 3, 2)).astype(np.float32)
    lengths = np.array([5, 0, 2])
    for k in range(5):  # each env steps its own count: the others replay their first steps
        obs, *_ = ref.step(actions[k])
        if k == 1:
            after2 = obs["state"][2].copy()
    env = CrowdVectorEnv(3, cfg.env, seed_base=7, copy=True)
    env.reset()
    replay_steps(env, np.array([40, 41, 42]), lengths, actions)
    state = env.buffers["state"]
    assert np.array_equal(state[0], obs["state"][0]) and np.array_equal(state[2], after2)
    fresh = CrowdVectorEnv(3, cfg.env, seed_base=40, copy=True)
    assert np.array_equal(state[1], fresh.reset()[0]["state"][1])


def test_advantages_are_normalised_and_the_update_moves_the_weights(parts):
    cfg, model, collector, storage = parts
    collector.collect(model, storage)
    compute_advantages(model, storage, cfg.ppo)
    assert abs(float(storage.advantages.mean())) < 1e-5
    assert float(storage.advantages.std()) == pytest.approx(1.0, abs=1e-3)
    optimizer, groups = make_optimizer(model, cfg.ppo)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    stats = PPOUpdate(model, optimizer, groups, cfg.ppo, torch.Generator().manual_seed(0),
                      NonFiniteGuard()).run(storage)
    assert stats["grad_steps"] == cfg.ppo.update_epochs * cfg.ppo.num_minibatches
    assert {"policy_loss", "value_loss", "entropy", "approx_kl", "clipfrac"} <= set(stats)
    assert not torch.equal(before["action_mean.weight"], model.state_dict()["action_mean.weight"])


def test_the_guard_skips_then_aborts_after_a_run_of_bad_steps():
    guard = NonFiniteGuard(limit=3)
    guard.bad()
    guard.good()
    guard.bad()
    guard.bad()
    assert guard.total == 3 and guard.in_a_row == 2
    with pytest.raises(NonFiniteAbort, match="3 non-finite losses or gradients in a row"):
        guard.bad()


def test_checkpoints_keep_the_best_and_refuse_non_finite_weights(tmp_path):
    cps = RunCheckpoints(tmp_path, keep_top=1)
    good, bad = {"w": torch.ones(2)}, {"w": torch.tensor([1.0, float("nan")])}
    cps.validated(good, 1, 100, {"success_rate": 0.5})
    cps.validated(bad, 2, 200, {"success_rate": 0.9})
    assert cps.best_val == 0.5 and torch.load(tmp_path / "best.pt")["global_step"] == 100
    assert [p.name for p in (tmp_path / "top").iterdir()] == ["step_000000100.pt"]
    assert not cps.save_latest({"model": bad}) and not (tmp_path / "latest.pt").exists()
    assert cps.save_latest({"model": good, "global_step": 100})
    resumed = RunCheckpoints(tmp_path, 1, torch.load(tmp_path / "latest.pt"))
    assert resumed.best_val == 0.5


def test_rng_state_round_trip_includes_the_minibatch_generator():
    gen = torch.Generator().manual_seed(3)
    saved = rng_state(gen)
    a = (torch.rand(3), np.random.rand(), torch.randperm(8, generator=gen))
    set_rng_state(saved, gen)
    b = (torch.rand(3), np.random.rand(), torch.randperm(8, generator=gen))
    assert torch.equal(a[0], b[0]) and a[1] == b[1] and torch.equal(a[2], b[2])


def test_progress_log_drops_the_rows_after_the_resumed_update(tmp_path):
    log = ProgressLog(tmp_path / "progress.csv")
    for u in (1, 2, 3):
        log.append({"update": u, "global_step": 10 * u})
    assert ProgressLog(tmp_path / "progress.csv", resumed_update=2).rows()[-1]["update"] == "2"
    assert list(log.rows()[0]) == PROGRESS_FIELDS


def test_sequences_of_seq_len_cover_the_rollout_once_from_the_stored_states(parts):
    cfg, model, collector, storage = parts  # 4 envs x 12 steps
    collector.collect(model, storage)
    compute_advantages(model, storage, cfg.ppo)
    T, N, L = storage.num_steps, storage.num_envs, 4
    # tag every stored frame with its (step, env) so the minibatches can be traced back
    tag = torch.arange(T * N, dtype=torch.float32).view(T, N)
    storage.returns.copy_(tag)
    seen = []
    for batch in storage.minibatches(3, torch.Generator().manual_seed(0), seq_len=L):
        steps = batch["returns"].long()                      # (L, B): t * N + env
        assert steps.shape == (L, N * (T // L) // 3)
        t, env = steps // N, steps % N
        assert torch.equal(env, env[:1].expand_as(env))      # one env per sequence
        assert torch.equal(t - t[:1], torch.arange(L).unsqueeze(1).expand_as(t))  # consecutive
        assert torch.equal(t[0] % L, torch.zeros_like(t[0]))  # starting on a stretch boundary
        # each sequence restarts from the GRU state acting had before its first step
        assert torch.equal(batch["hidden0"], storage.hidden[t[0], env[0]])
        assert torch.equal(batch["state"], storage.state[t, env])
        assert torch.equal(batch["episode_start"], storage.episode_start[t, env])
        seen.append(steps.flatten())
    assert torch.equal(torch.cat(seen).sort().values, torch.arange(T * N))
    # seq_len 0 and seq_len T are the whole-rollout minibatches of before, in the same order
    whole = [b["returns"] for b in storage.minibatches(2, torch.Generator().manual_seed(5))]
    same = [b["returns"] for b in storage.minibatches(2, torch.Generator().manual_seed(5),
                                                      seq_len=T)]
    assert all(torch.equal(a, b) for a, b in zip(whole, same))
    assert all(a.shape == (T, N // 2) for a in whole)
    with pytest.raises(ValueError, match="seq_len"):
        next(storage.minibatches(2, seq_len=5))
    with pytest.raises(ValueError, match="num_minibatches"):
        next(storage.minibatches(5, seq_len=4))


def test_an_update_on_short_sequences_matches_acting_at_ratio_one(parts):
    # Before any step, the log-probabilities the update recomputes on 4-step sequences started
    # from the stored GRU states are those acting drew: the ratio is 1 (no truncation error).
    cfg, model, collector, storage = parts
    collector.collect(model, storage)
    model.eval()  # as acting and the update run it (BatchNorm on its refreshed statistics)
    for seq_len in (0, 4, 2):
        for batch in storage.minibatches(2, torch.Generator().manual_seed(0), seq_len=seq_len):
            with torch.no_grad():
                ev = model.evaluate(batch["grid"].float() * 0.5, batch["state"],
                                    batch["hidden0"], batch["episode_start"], batch["actions"],
                                    batch["noise"])
            assert torch.allclose(ev["logprob"], batch["logprobs"], atol=1e-4)
            assert torch.allclose(ev["value"], batch["values"], atol=1e-4)
    cfg2 = load_config(["configs/obs_fe.yaml"], [*TINY, "ppo.seq_len=4", "ppo.num_minibatches=3"])
    optimizer, groups = make_optimizer(model, cfg2.ppo)
    compute_advantages(model, storage, cfg2.ppo)
    stats = PPOUpdate(model, optimizer, groups, cfg2.ppo, torch.Generator().manual_seed(0),
                      NonFiniteGuard()).run(storage)
    assert stats["grad_steps"] == cfg2.ppo.update_epochs * 3


def test_host_arrays_reach_the_device_unchanged():
    from pas.learn.ppo.storage import to_device
    cpu = torch.device("cpu")
    codes = np.random.default_rng(0).integers(0, 3, (4, 2, 5, 5), dtype=np.uint8)
    t = to_device(codes[:, -1:], cpu)  # a strided view of the env's buffer, as acted on
    assert t.dtype == torch.uint8 and np.array_equal(t.numpy(), codes[:, -1:])
    done = np.array([True, False, True])
    assert to_device(done, cpu, torch.float32).tolist() == [1.0, 0.0, 1.0]
    state = np.arange(6, dtype=np.float32).reshape(3, 2)
    assert to_device(state, cpu).data_ptr() == state.ctypes.data  # no copy on the CPU
    if torch.cuda.is_available():
        cuda, expected = torch.device("cuda"), codes[:, -1:].copy()
        on_gpu = to_device(codes[:, -1:], cuda)
        codes[:] = 0  # the pinned staging copy was taken before the array changed
        assert on_gpu.device.type == "cuda"
        assert np.array_equal(on_gpu.cpu().numpy(), expected)


@pytest.mark.parametrize("rl_trains_encoder", [True, False])
def test_rl_trains_the_vae_encoder_only_when_asked(rl_trains_encoder):
    # With the PaS and KL weights at 0 the RL losses are the encoder's only teacher: it moves
    # when their gradient reaches it and stays put when the policy takes its latent as given
    # (ppo.rl_trains_encoder false), while the heads learn either way.
    torch.manual_seed(0)
    cfg = load_config(["configs/pas_vae.yaml"], [
        *TINY, "ppo.pas_coef=0", "ppo.kl_coef=0", "ppo.gt_vae=",
        f"ppo.rl_trains_encoder={str(rl_trains_encoder).lower()}"])
    model = build_agent(cfg, load_gt_vae=False).model
    device = torch.device("cpu")
    storage = new_storage(cfg, model, device)
    RolloutCollector(cfg, device).collect(model, storage)
    compute_advantages(model, storage, cfg.ppo)
    optimizer, groups = make_optimizer(model, cfg.ppo)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    PPOUpdate(model, optimizer, groups, cfg.ppo, torch.Generator().manual_seed(0),
              NonFiniteGuard()).run(storage)
    after = model.state_dict()
    conv = [k for k in before if k.startswith("encoder.") and k.endswith("weight")]
    assert conv and any(not torch.equal(before[k], after[k]) for k in conv) == rl_trains_encoder
    assert not torch.equal(before["action_mean.weight"], after["action_mean.weight"])


def test_a_cnn_encoder_without_the_rl_gradient_is_refused(tmp_path):
    from pas.learn.train import train
    from pas.util import PasError
    cfg = load_config(["configs/obs_fe.yaml"], [*TINY, "ppo.rl_trains_encoder=false"])
    with pytest.raises(PasError, match="rl_trains_encoder"):
        train(cfg, tmp_path / "run")


def test_the_rl_features_cnn_learns_from_the_rl_beside_a_detached_latent():
    # model.rl_features: the policy reads [c, z], c from a CNN of its own. With the latent
    # detached and the PaS and KL weights at 0, the RL moves that CNN and leaves the VAE encoder
    # alone; the epochs that skip the encoders (encoder_epochs 1) replay the stored [c, z], so
    # their ratio is 1 before any step, as for the other models.
    torch.manual_seed(0)
    cfg = load_config(["configs/pas_vae.yaml"], [
        *TINY, "ppo.pas_coef=0", "ppo.kl_coef=0", "ppo.gt_vae=", "ppo.rl_trains_encoder=false",
        "model.rl_features=true", "ppo.encoder_epochs=1"])
    model = build_agent(cfg, load_gt_vae=False).model
    assert model.reads_dim == 2 * cfg.model.latent_dim
    device = torch.device("cpu")
    storage = new_storage(cfg, model, device)
    RolloutCollector(cfg, device).collect(model, storage)
    assert storage.latents.shape[-1] == model.reads_dim
    for batch in storage.minibatches(2, torch.Generator().manual_seed(0)):
        with torch.no_grad():
            ev = model.evaluate(None, batch["state"], batch["hidden0"], batch["episode_start"],
                                batch["actions"], latents=batch["latents"])
        assert torch.allclose(ev["logprob"], batch["logprobs"], atol=1e-4)
    compute_advantages(model, storage, cfg.ppo)
    optimizer, groups = make_optimizer(model, cfg.ppo)
    assert len(groups) == 3  # the VAE encoder, the RL's CNN, the rest: clipped apart
    before = {k: v.clone() for k, v in model.state_dict().items()}
    PPOUpdate(model, optimizer, groups, cfg.ppo, torch.Generator().manual_seed(0),
              NonFiniteGuard()).run(storage)
    after = model.state_dict()
    moved = {k for k in before if k.endswith("weight") and not torch.equal(before[k], after[k])}
    assert not any(k.startswith("encoder.") for k in moved)
    assert any(k.startswith("rl_encoder.trunk") for k in moved)


def test_rl_features_are_refused_for_a_cnn_encoder():
    from pas.config import ConfigError
    cfg = load_config(["configs/obs_fe.yaml"], [*TINY, "model.rl_features=true"])
    with pytest.raises(ConfigError, match="rl_features"):
        build_agent(cfg)
