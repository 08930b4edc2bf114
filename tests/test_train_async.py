"""Sampling and learning at the same time (``pas.train --async-collect``, ``pas.learn.actor``).

The update sees exactly the frames the envs were given and returned (recorded at the env), each
rollout was acted with the weights from before the previous update (policy lag of one), and a
run stopped after a checkpoint and resumed ends with the uninterrupted run's weights."""

import copy
import threading
from pathlib import Path

import pytest
import torch

import pas.learn.rollout as rollout_module
from pas.config import load_config
from pas.learn.models import GTVAE, build_model
from pas.learn.pretrain import save_gt_vae
from pas.learn.ppo.storage import grid_to_float
from pas.learn.train import train
from pas.learn.update import PPOUpdate
from pas.sim.envs import CrowdVectorEnv

N, T, UPDATES = 4, 8, 3
TINY = ["model.channels=[4,4,8,8,4]", "train.torch_threads=1", f"ppo.num_envs={N}",
        f"ppo.num_steps={T}", "ppo.num_minibatches=2", "ppo.update_epochs=2",
        f"ppo.total_steps={N * T * UPDATES}", "eval.val_episodes=2", "eval.num_envs=2",
        "train.val_interval=100", "train.checkpoint_interval=1", "env.scenario.max_steps=12"]


class RecordingEnv(CrowdVectorEnv):
    """Keeps a copy of every observation returned and every action received."""

    def reset(self, *args, **kwargs):
        obs, info = super().reset(*args, **kwargs)
        self.seen = [copy.deepcopy({k: obs[k] for k in ("grid", "state")})]
        self.actions = []
        return obs, info

    def step(self, actions):
        self.actions.append(actions.copy())
        out = super().step(actions)
        self.seen.append(copy.deepcopy({k: out[0][k] for k in ("grid", "state")}))
        return out


@pytest.fixture
def recorded(tmp_path, monkeypatch):
    envs, reads = [], []
    cfg = load_config(["configs/quick.yaml"], [*TINY, f"ppo.gt_vae={tmp_path / 'gt.pt'}"])
    torch.manual_seed(0)
    save_gt_vae(GTVAE(cfg.model.channels, cfg.model.latent_dim), tmp_path / "gt.pt")

    def make_env(*args, **kwargs):
        envs.append(RecordingEnv(*args, **kwargs))
        return envs[-1]

    original_run = PPOUpdate.run

    def run(self, storage):
        reads.append({"weights": copy.deepcopy(self.model.state_dict()),
                      **{name: getattr(storage, name).clone()
                         for name in ("grid", "state", "actions", "logprobs", "noise",
                                      "hidden", "episode_start")}})
        return original_run(self, storage)

    monkeypatch.setattr(rollout_module, "CrowdVectorEnv", make_env)
    monkeypatch.setattr(PPOUpdate, "run", run)
    train(cfg, tmp_path / "run", async_collect=True)
    return cfg, envs[0], reads


def test_the_update_reads_exactly_the_frames_acted_on(recorded):
    cfg, env, reads = recorded
    assert len(reads) == UPDATES and len(env.actions) == UPDATES * T  # no rollout wasted
    for k, read in enumerate(reads):
        for t in range(T):
            before = env.seen[k * T + t]
            assert torch.equal(read["actions"][t], torch.as_tensor(env.actions[k * T + t]))
            assert torch.equal(read["state"][t], torch.as_tensor(before["state"]))
            assert torch.equal(read["grid"][t], torch.as_tensor(before["grid"][:, -4:]))


def test_each_rollout_was_acted_with_the_weights_before_the_previous_update(recorded):
    cfg, _, reads = recorded
    model = build_model(cfg)
    for k, read in enumerate(reads):
        model.load_state_dict(reads[max(k - 1, 0)]["weights"])  # lag of one update
        with torch.no_grad():
            ev = model.evaluate(grid_to_float(read["grid"]), read["state"], read["hidden"][0],
                                read["episode_start"], read["actions"], read["noise"])
        torch.testing.assert_close(ev["logprob"], read["logprobs"], atol=1e-4, rtol=1e-4)
        if k >= 2:  # and not with the learner's own weights of that update
            model.load_state_dict(read["weights"])
            with torch.no_grad():
                other = model.evaluate(grid_to_float(read["grid"]), read["state"],
                                       read["hidden"][0], read["episode_start"],
                                       read["actions"], read["noise"])
            assert not torch.allclose(other["logprob"], read["logprobs"], atol=1e-4)


class Stop(Exception):
    pass


def test_an_async_run_killed_after_a_checkpoint_resumes_exactly(tmp_path):
    cfg = load_config(["configs/quick.yaml"], [*TINY, f"ppo.gt_vae={tmp_path / 'gt.pt'}",
                                               "ppo.total_steps=160"])  # 5 updates
    save_gt_vae(GTVAE(cfg.model.channels, cfg.model.latent_dim), tmp_path / "gt.pt")
    train(cfg, tmp_path / "whole", async_collect=True)

    def stop_at_3(update, *_):
        if update == 3:  # latest.pt holds update 2 and the rollout collected during it
            raise Stop

    with pytest.raises(Stop):
        train(cfg, tmp_path / "cut", on_update=stop_at_3, async_collect=True)
    for thread in threading.enumerate():  # the actor of the stopped run
        if thread.name == "pas-actor":
            thread.join()
    assert torch.load(tmp_path / "cut" / "latest.pt", weights_only=True)["update"] == 2
    resumed = load_config([tmp_path / "cut" / "config.yaml"])
    train(resumed, tmp_path / "cut", resume=True, async_collect=True)
    whole = torch.load(tmp_path / "whole" / "latest.pt", weights_only=True)["model"]
    cut = torch.load(tmp_path / "cut" / "latest.pt", weights_only=True)["model"]
    assert whole.keys() == cut.keys()
    for name in whole:
        assert torch.equal(whole[name], cut[name]), name


def test_async_flag_is_a_config_key_so_resume_keeps_it(tmp_path):
    """--async-collect sets train.async_collect, which the run's config.yaml keeps: a resumed
    run collects the same way without the flag."""
    from pas.config import load_config, save_config
    from pas.learn.train import parse_args, run_config

    cfg, resume = run_config(parse_args(["--config", "configs/obs_fe.yaml", "--out",
                                         str(tmp_path), "--async-collect"]))
    assert cfg.train.async_collect and not resume
    save_config(cfg, tmp_path / "config.yaml")
    assert load_config([tmp_path / "config.yaml"]).train.async_collect
    plain, _ = run_config(parse_args(["--config", "configs/obs_fe.yaml", "--out",
                                      str(tmp_path / "other")]))
    assert not plain.train.async_collect


def test_resuming_a_finished_async_run_collects_nothing_and_exits_cleanly(tmp_path):
    """A sweep resumes a run whose training ended (e.g. after a later step failed): with nothing
    left to train, no actor thread may start (one still stepping the C++ envs when the
    interpreter exits aborts it: "terminate called without an active exception")."""
    import os
    import subprocess
    import sys

    cfg = load_config(["configs/quick.yaml"], [*TINY, f"ppo.gt_vae={tmp_path / 'gt.pt'}",
                                               "train.async_collect=true"])  # in config.yaml
    save_gt_vae(GTVAE(cfg.model.channels, cfg.model.latent_dim), tmp_path / "gt.pt")
    train(cfg, tmp_path / "run")
    before = torch.load(tmp_path / "run" / "latest.pt", weights_only=True)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "python"))
    r = subprocess.run([sys.executable, "-m", "pas.train", "--config",
                        str(tmp_path / "run" / "config.yaml"), "--out", str(tmp_path / "run"),
                        "--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "terminate called" not in r.stderr and "synchronous run" not in r.stderr, r.stderr
    after = torch.load(tmp_path / "run" / "latest.pt", weights_only=True)
    assert after["update"] == before["update"] == UPDATES
