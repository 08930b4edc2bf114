"""Each learning command line with a tiny budget (smoke tests, as CI runs them).

Tiny networks (channels 4-4-8-8-4) and a few hundred steps keep every command well under a minute
on 2 CPU cores. Covers: pretrain (2 episodes, 1 epoch), train for pas-vae and one FE method,
--resume continuing the same run (tests/test_resume_exact.py checks that it is the same run), an
unwritable --out failing at start-up, a non-finite loss caught and never written, and a retired
option refused with its message.
"""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import pas
from pas.learn.agent import load_agent
from pas.learn.train import PROGRESS_FIELDS

ROOT = Path(__file__).resolve().parents[1]
TINY = ["model.channels=[4,4,8,8,4]", "train.torch_threads=1"]
TRAIN_TINY = TINY + ["ppo.num_envs=4", "ppo.num_steps=30", "ppo.num_minibatches=2",
                     "ppo.update_epochs=2", "eval.val_episodes=4", "eval.num_envs=4",
                     "train.val_interval=2", "train.checkpoint_interval=1",
                     "train.log_interval=1"]


def _run(*args, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(Path(pas.__file__).resolve().parents[1]))
    r = subprocess.run([sys.executable, "-m", *args], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=timeout)
    return r


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def gt_vae(tmp_path_factory):
    out = tmp_path_factory.mktemp("gt_vae")
    r = _run("pas.pretrain", "--config", "configs/gt_vae.yaml", "--out", str(out), "--epochs",
             "1", "--set", *TINY, "pretrain.train_episodes=2", "pretrain.val_episodes=1",
             "pretrain.test_episodes=1")
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def test_pretrain_cli_writes_checkpoint_pictures_and_metrics(gt_vae):
    for name in ("gt_vae.pt", "reconstructions.png", "metrics.json", "config.yaml"):
        assert (gt_vae / name).is_file(), name
    ckpt = torch.load(gt_vae / "gt_vae.pt", weights_only=True)
    assert ckpt["channels"] == [4, 4, 8, 8, 4] and ckpt["epoch"] == 1
    assert (gt_vae / "latest.pt").is_file()


def test_pretrain_resume_refuses_another_config(gt_vae, tmp_path):
    import shutil
    out = tmp_path / "copy"
    shutil.copytree(gt_vae, out)
    args = ["--config", "configs/gt_vae.yaml", "--out", str(out), "--set", *TINY,
            "pretrain.train_episodes=2", "pretrain.val_episodes=1", "pretrain.test_episodes=1"]
    r = _run("pas.pretrain", *args, "--epochs", "2", "--resume")
    assert r.returncode != 0 and "differs from this config" in r.stderr, r.stderr[-2000:]
    r = _run("pas.pretrain", *args, "--epochs", "1", "--resume")  # finished: nothing more
    assert r.returncode == 0 and "resuming" in r.stdout and "1 epochs" in r.stdout, r.stdout
    r = _run("pas.pretrain", *args, "--out", str(tmp_path / "none"), "--resume")
    assert r.returncode != 0 and "nothing to go on from" in r.stderr


def test_train_pas_vae_then_resume(gt_vae, tmp_path):
    out = tmp_path / "run"
    r = _run("pas.train", "--config", "configs/quick.yaml", "--out", str(out), "--total-steps",
             "240", "--set", *TRAIN_TINY, f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}")
    assert r.returncode == 0, r.stderr[-2000:]
    for name in ("config.yaml", "gt_vae.pt", "latest.pt", "best.pt", "progress.csv",
                 "curves.png", "throughput.json"):
        assert (out / name).is_file(), name
    assert [int(row["global_step"]) for row in _rows(out / "progress.csv")] == [120, 240]
    agent = load_agent(out)  # the copied GT-VAE is referenced relatively
    assert agent.config.ppo.gt_vae == "gt_vae.pt"

    with open(out / "progress.csv", "a") as fh:  # a row logged after the last checkpoint
        fh.write("3,360" + "," * (len(PROGRESS_FIELDS) - 2) + "\n")
    r = _run("pas.train", "--out", str(out), "--resume", "--total-steps", "360")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "resumed" in r.stdout
    rows = _rows(out / "progress.csv")
    assert [int(row["update"]) for row in rows] == [1, 2, 3]
    ckpt = torch.load(out / "latest.pt", weights_only=True)
    assert ckpt["update"] == 3 and ckpt["global_step"] == 360


def test_train_obs_fe(tmp_path):
    out = tmp_path / "fe"
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out), "--total-steps",
             "240", "--set", *TRAIN_TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (out / "best.pt").is_file()
    agent = load_agent(out)
    assert agent.config.method == "obs-fe" and agent.model.gt_vae is None


def test_unwritable_out_fails_at_start_up(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(blocker / "run"),
             "--total-steps", "120", "--set", *TRAIN_TINY, timeout=60)
    assert r.returncode != 0 and "not writable" in r.stderr


def test_non_finite_loss_is_skipped_and_aborts(tmp_path, monkeypatch):
    import pas.learn.train as train
    import pas.learn.update as update
    from pas.util import PasError

    monkeypatch.setattr(update, "value_loss", lambda *a, **k: torch.tensor(float("nan")))
    monkeypatch.setattr(update, "MAX_NONFINITE", 3)
    out = tmp_path / "nan"
    with pytest.raises(PasError, match="3 non-finite losses or gradients in a row at update 0"):
        train.main(["--config", "configs/obs_fe.yaml", "--out", str(out), "--total-steps", "240",
                    "--set", *TRAIN_TINY])
    assert not (out / "latest.pt").exists()  # nothing was written from the failed update


@pytest.mark.parametrize("module", ["pas.learn.train", "pas.learn.pretrain"])
def test_repeated_set_keeps_every_override(module):
    """`--set a=1 --set b=2` and `--set a=1 b=2` both apply a and b (a repeated --set once
    silently replaced the earlier ones)."""
    import importlib
    parse = importlib.import_module(module).parse_args
    for argv in (["--set", "ppo.learning_rate=1e-4", "--set", "ppo.gamma=0.9"],
                 ["--set", "ppo.learning_rate=1e-4", "ppo.gamma=0.9"]):
        args = parse(["--config", "c.yaml", "--out", "x", *argv])
        assert args.set == ["ppo.learning_rate=1e-4", "ppo.gamma=0.9"]


def test_a_retired_option_is_refused_before_any_work(tmp_path):
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(tmp_path / "r"),
             "--total-steps", "120", "--set", *TRAIN_TINY, "ppo.teacher=gt-orca", timeout=60)
    assert r.returncode == 1 and "ppo.teacher: retired in schema version 2" in r.stderr
    assert not (tmp_path / "r").exists()
