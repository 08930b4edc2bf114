"""model.prior: a policy whose action mean corrects obs-orca's action (ours). Untrained, its mean
policy drives exactly obs-orca's episodes; the collector stores obs-orca's sample per step and the
PPO pass uses it, so the ratio is exact; without the prior it refuses to act. On the robot the
driver computes obs-orca's action and the exported module takes it (OnRobotPriorPolicy)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from pas.config import config_hash, load_config
from pas.learn.models import build_model

OBS_FE = Path(__file__).resolve().parents[1] / "configs" / "obs_fe.yaml"
TINY = ["model.latent_dim=16", "model.rnn_hidden=16", "model.rnn_input=16",
        "model.actor_hidden=16", "model.critic_hidden=[16,16]", "model.state_embed=8",
        "env.grid.size=50", "env.grid.resolution=0.2", "model.channels=[4,4,8,4]"]
UNICYCLE = ["env.scenario.kinematics=unicycle", "env.scenario.robot_max_speed=0.5",
            "robot_orca.pref_speed=0.5"]


def _cfg(*sets):
    return load_config([OBS_FE], [*TINY, "model.prior=obs-orca", *sets])


@pytest.mark.parametrize("sets", [
    [*UNICYCLE, "model.action_dist=squashed"],
    [*UNICYCLE, "model.action_dist=command"],
    ["model.action_dist=squashed"],
    ["model.action_dist=gaussian"],
])
def test_the_untrained_mean_policy_drives_obs_orcas_episodes(sets):
    from pas.config import config_to_dict
    from pas.eval.episodes import run_episodes
    from pas.learn.agent import AgentPolicy, build_agent
    from pas.sim.envs import CrowdVectorEnv
    from pas.sim.orca_policy import OrcaPolicy

    cfg = _cfg(*sets)
    torch.manual_seed(0)
    agent = build_agent(cfg)
    squash = agent.model.action_squash

    class Checked(AgentPolicy):
        """The agent, its every action checked against obs-orca's in the same state."""

        def act(self, env, obs, episode_start):
            a = super().act(env, obs, episode_start)
            orca = env.orca_actions(False, config_to_dict(cfg.robot_orca))
            if squash is not None:   # obs-orca's action as the squash gives it (1e-3 inside)
                state = torch.from_numpy(np.asarray(obs["state"], np.float32))
                orca = squash(squash.preimage(torch.from_numpy(orca), state), state).numpy()
            np.testing.assert_allclose(a, orca, atol=1e-5)
            return a

    runs = []
    for policy in (Checked(agent), OrcaPolicy("obs-orca", cfg)):
        env = CrowdVectorEnv(4, cfg.env, seed_base=1000)
        records, _ = run_episodes(env, policy, 8, 1000)
        runs.append(sorted((r.seed, r.code, r.steps) for r in records))
    # the same outcomes; an action at a limit is taken 1e-3 inside it, which may shift an
    # arrival by a step
    assert [(s, c) for s, c, _ in runs[0]] == [(s, c) for s, c, _ in runs[1]]
    assert max(abs(a[2] - b[2]) for a, b in zip(*runs)) <= 2


def test_acting_without_the_prior_is_refused():
    cfg = _cfg(*UNICYCLE, "model.action_dist=squashed")
    model = build_model(cfg)
    grid = torch.zeros(2, model.in_channels, 50, 50)
    with pytest.raises(ValueError, match="corrects obs-orca"):
        model.step(grid, torch.zeros(2, 7), torch.zeros(2, 16), torch.ones(2))


def test_the_collector_stores_the_prior_and_the_ppo_pass_gives_back_the_acting_logprob():
    from pas.config import config_to_dict
    from pas.learn.rollout import RolloutCollector
    from pas.learn.train import new_storage
    from pas.learn.update import compute_advantages
    from pas.sim.envs import CrowdVectorEnv

    cfg = _cfg(*UNICYCLE, "model.action_dist=squashed", "ppo.num_envs=3", "ppo.num_steps=6",
               "ppo.num_minibatches=1")
    torch.manual_seed(0)
    model = build_model(cfg)
    with torch.no_grad():   # a correction that is not zero, so the sum is checked too
        model.action_mean.bias.fill_(0.3)
    col = RolloutCollector(cfg, torch.device("cpu"))
    storage = new_storage(cfg, model, torch.device("cpu"))
    mirror = CrowdVectorEnv(3, cfg.env, seed_base=cfg.train.train_seed_base, copy=False)
    mirror.reset(seed=cfg.train.train_seed_base)
    col.collect(model, storage)
    for t in range(6):
        want = mirror.orca_actions(False, config_to_dict(cfg.robot_orca))
        u = model.action_squash.preimage(torch.from_numpy(want).float(), storage.state[t])
        assert torch.allclose(storage.prior[t], u, atol=1e-5)
        with torch.no_grad():
            mirror.step(model.action_squash(storage.actions[t], storage.state[t]).numpy())
    compute_advantages(model, storage, cfg.ppo)
    batch = next(storage.minibatches(1))
    with torch.no_grad():
        from pas.learn.ppo.storage import grid_to_float
        ev = model.evaluate(grid_to_float(batch["grid"]), batch["state"], batch["hidden0"],
                            batch["episode_start"], batch["actions"], batch["noise"],
                            prior=batch["prior"])
    assert torch.allclose(ev["logprob"], batch["logprobs"], atol=1e-4)
    assert torch.allclose(ev["mean"], batch["prior"] + 0.3, atol=1e-5)


def test_the_on_robot_module_of_a_prior_policy_takes_the_prior():
    """OnRobotPolicy (three inputs) refuses a policy with a prior; OnRobotPriorPolicy takes
    obs-orca's action and gives the eager mean action (tests/test_export.py checks the exported
    file against the agent on simulated episodes)."""
    from pas.learn.models import OnRobotPolicy, OnRobotPriorPolicy

    model = build_model(_cfg(*UNICYCLE, "model.action_dist=squashed"))
    with pytest.raises(ValueError, match="OnRobotPriorPolicy"):
        OnRobotPolicy(model)
    with torch.no_grad():
        model.action_mean.bias.fill_(0.3)
        grid = torch.rand(1, model.in_channels, 50, 50).round() * 0.5
        state = torch.tensor([[1.0, -2.0, 0.1, 0.2, 0.4, 0.2, 0.1]])
        orca = torch.tensor([[0.05, -0.1]])
        u = model.action_squash.preimage(orca, state)
        eager = model.step(grid, state, torch.zeros(1, 16), torch.ones(1), deterministic=True,
                           prior=u)
        a, h = OnRobotPriorPolicy(model)(grid, state, torch.zeros(1, 16), orca)
    assert torch.allclose(a, eager["action"], atol=1e-6)
    assert torch.allclose(h, eager["hidden"], atol=1e-6)


def test_the_option_at_its_default_keeps_the_config_hash_and_bad_values_are_refused():
    base = load_config([], [])
    assert config_hash(base) == config_hash(load_config([], ["model.prior="]))
    assert config_hash(base) != config_hash(load_config([], ["model.prior=obs-orca"]))
    with pytest.raises(Exception, match="prior"):
        load_config([], ["model.prior=gt-orca"])
    assert np.isclose(build_model(_cfg()).log_std.exp().detach().numpy(), 0.3).all()


def test_the_correction_bench_measures_zero_for_the_untrained_policy_and_more_after_a_change(
        tmp_path):
    import importlib.util
    import json

    from pas.config import save_config

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("prior_correction",
                                                  root / "bench" / "prior_correction.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    cfg = _cfg(*UNICYCLE, "model.action_dist=squashed")
    torch.manual_seed(0)
    model = build_model(cfg)
    figures = []
    for k, bias in enumerate((0.0, 0.5)):
        run = tmp_path / f"run{k}"
        run.mkdir()
        save_config(cfg, run / "config.yaml")
        with torch.no_grad():
            model.action_mean.bias.fill_(bias)
        torch.save({"model": model.state_dict()}, run / "best.pt")
        out = tmp_path / f"c{k}.json"
        assert bench.main(["--checkpoint", str(run), "--episodes", "4", "--out", str(out)]) == 0
        figures.append(json.loads(out.read_text()))
    assert max(figures[0]["mean_abs_diff_of_range"]) < 1e-4
    assert min(figures[1]["mean_abs_diff_of_range"]) > 0.01
    assert figures[0]["steps"] > 0
    plain = tmp_path / "plain"
    plain.mkdir()
    save_config(load_config([OBS_FE], TINY), plain / "config.yaml")
    torch.save({"model": build_model(load_config([OBS_FE], TINY)).state_dict()}, plain / "best.pt")
    assert bench.main(["--checkpoint", str(plain), "--episodes", "1"]) == 2
