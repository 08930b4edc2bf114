"""Learning learns: PPO training raises validation success from about 0 to at least 0.8 on a small
task, and the PaS encoder's matching loss falls well below that of predicting the mean target.

Kinds: learning tests (real training, fixed seeds, one torch thread; each well under two minutes
on one core here). They fail when nothing is learned: with ``ppo.learning_rate=1e-12`` every
validation of the first test stays at 0.0.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import pas

torch = pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]

# The task: no humans, goal at the origin, start 3-4.2 m from it, the robot at 1 m/s (a 0.25 m
# step cannot jump the 0.5 m goal disk), 60 steps (15 s). A tiny obs-fe network (no GT-VAE).
# Validation after every 2nd update of 8 envs x 32 steps on 20 fixed episodes.
TASK = ["train.torch_threads=1", "env.scenario.num_humans=0", "env.scenario.max_steps=60",
        "env.scenario.start_half_width=3.0", "env.scenario.min_start_goal_dist=3.0",
        "env.scenario.robot_max_speed=1.0", "env.scenario.robot_radius=0.5",
        "model.channels=[4,4,4,4,4]", "model.latent_dim=16", "model.rnn_hidden=16",
        "model.rnn_input=16", "model.actor_hidden=32", "model.critic_hidden=[32,32]",
        "model.state_embed=8", "ppo.num_envs=8", "ppo.num_steps=32", "ppo.num_minibatches=2",
        "ppo.update_epochs=4", "ppo.learning_rate=5e-4", "ppo.anneal_lr=true",
        "ppo.clip_vloss=false", "eval.val_episodes=20", "eval.num_envs=20",
        "train.val_interval=2", "train.checkpoint_interval=100", "train.log_interval=10"]
STEPS = 12288  # 48 updates


def _run(*args, timeout=240):
    env = dict(os.environ, PYTHONPATH=str(Path(pas.__file__).resolve().parents[1]))
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


def train_and_validate(out: Path, *extra: str) -> tuple[list[float], dict]:
    """Trains the task; returns the validation success rates in order and the test result of
    best.pt on 50 test episodes."""
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out), "--total-steps",
             str(STEPS), "--set", *TASK, *extra)
    assert r.returncode == 0, r.stderr[-2000:]
    with open(out / "progress.csv") as fh:
        val = [float(row["val_success_rate"]) for row in csv.DictReader(fh)
               if row["val_success_rate"]]
    res = out / "test.json"
    r = _run("pas.evaluate", "--checkpoint", str(out), "--episodes", "50", "--threads", "1",
             "--no-is", "--quiet", "--out", str(res))
    assert r.returncode == 0, r.stderr[-2000:]
    return val, json.loads(res.read_text())


def test_training_learns_to_reach_the_goal(tmp_path):
    val, test = train_and_validate(tmp_path / "run")
    assert len(val) == STEPS // 256 // 2
    assert val[0] <= 0.2, val  # the untrained policy barely moves
    assert max(val) >= 0.8, val
    # ...and the kept checkpoint is a policy that reaches the goal, not a lucky validation
    assert test["success_rate"] >= 0.8 and test["episodes"] == 50, test["success_rate"]


# ---- the PaS matching loss ----------------------------------------------------------------------


def test_pas_encoder_matching_loss_falls_well_below_the_mean_target():
    """A small GT-VAE is trained on G_t of ORCA-driven episodes and frozen; a PaS encoder is then
    trained on the same steps' observation stacks O_t to match its mean latents (L_PaS). Its
    loss must fall well below that of predicting the mean target: on the training frames, and on
    episodes it never saw."""
    from pas.config import load_config
    from pas.learn.models.encoders import PaSEncoder
    from pas.learn.models.vae import GTVAE, elbo_loss
    from pas.learn.ppo.loss import pas_matching_loss
    from pas.learn.pretrain import collect_frames

    torch.set_num_threads(1)
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(0)
    cfg = load_config([], ["model.channels=[4,4,8,8,4]", "model.latent_dim=16"])
    channels, latent = cfg.model.channels, cfg.model.latent_dim
    train = collect_frames(cfg, 16, 100_000, {"gt": 1, "grid": cfg.env.obs_frames})
    held_out = collect_frames(cfg, 6, 200_000, {"gt": 1, "grid": cfg.env.obs_frames})
    assert len(train["gt"]) > 600 and train["gt"].any()  # humans in the grids

    def batches():
        return torch.randperm(len(train["gt"]), generator=gen).split(32)

    vae = GTVAE(channels, latent)
    opt = torch.optim.Adam(vae.parameters(), 1e-3)
    for _ in range(3):
        vae.train()
        for idx in batches():
            x = train["gt"][idx].float() * 0.5
            recon, mu, logvar = vae(x)
            loss = elbo_loss(recon, x, mu, logvar, cfg.pretrain.kl_coef)[0]
            opt.zero_grad()
            loss.backward()
            opt.step()
    vae.eval()
    with torch.no_grad():  # the frozen targets z^G (means)
        z_train = vae.encoder(train["gt"].float() * 0.5)[0]
        z_held = vae.encoder(held_out["gt"].float() * 0.5)[0]
    mean = z_train.mean(0, keepdim=True)
    base_train = float(pas_matching_loss(mean.expand_as(z_train), z_train))
    base_held = float(pas_matching_loss(mean.expand_as(z_held), z_held))
    assert base_train > 0.1 and base_held > 0.1  # the targets vary

    enc = PaSEncoder(cfg.env.obs_frames, channels, latent)
    opt = torch.optim.Adam(enc.parameters(), 1e-3)
    for _ in range(5):
        enc.train()
        for idx in batches():
            loss = pas_matching_loss(enc(train["grid"][idx].float() * 0.5)[0], z_train[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    enc.eval()
    with torch.no_grad():
        l_train = float(pas_matching_loss(enc(train["grid"].float() * 0.5)[0], z_train))
        l_held = float(pas_matching_loss(enc(held_out["grid"].float() * 0.5)[0], z_held))
    # measured: 0.1-0.2x on the training frames, 0.5-0.55x on the unseen episodes
    assert l_train < 0.3 * base_train, (l_train, base_train)
    assert l_held < 0.7 * base_held, (l_held, base_held)
