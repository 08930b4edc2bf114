"""Each learning command line with a tiny budget (smoke tests, as CI runs them).

Tiny networks (channels 4-4-8-8-4) and a few hundred steps keep every command well under a minute
on 2 CPU cores. Covers: pretrain (2 episodes, 1 epoch), train for pas-vae and one FE method,
--resume continuing the same run, an unwritable --out failing at start-up, and a non-finite loss
caught and never written.
"""

import csv
import json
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


def test_privileged_critic_trains_and_its_policy_plays_without_ground_truth(gt_vae, tmp_path):
    # 20-step episodes, so the truncation bootstrap (privileged too) runs in every rollout
    out = tmp_path / "privileged"
    r = _run("pas.train", "--config", "configs/quick.yaml", "--out", str(out), "--total-steps",
             "240", "--set", *TRAIN_TINY, f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}",
             "model.privileged_critic=true", "env.scenario.max_steps=20")
    assert r.returncode == 0, r.stderr[-2000:]
    rows = _rows(out / "progress.csv")
    assert float(rows[0]["timeout_rate"]) > 0 and all(float(x["value_loss"]) > 0 for x in rows)
    weights = torch.load(out / "best.pt", weights_only=True)["model"]
    assert weights["critic.0.weight"].shape[1] == 128 + 128  # [f, z_G]
    r = _run("pas.evaluate", "--checkpoint", str(out), "--episodes", "2",
             "--out", str(tmp_path / "eval.json"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads((tmp_path / "eval.json").read_text())["episodes"] == 2


def test_train_with_a_teacher_logs_its_loss_and_decays_its_weight(gt_vae, tmp_path):
    out = tmp_path / "teacher"
    r = _run("pas.train", "--config", "configs/quick.yaml", "--out", str(out), "--total-steps",
             "360", "--set", *TRAIN_TINY, f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}",
             "ppo.teacher=gt-orca", "ppo.teacher_coef=2.0", "ppo.teacher_decay_steps=240")
    assert r.returncode == 0, r.stderr[-2000:]
    rows = _rows(out / "progress.csv")
    # the weight of each update is set from the steps before it: 0, 120, 240 of 240
    assert [float(row["teacher_coef"]) for row in rows] == [2.0, 1.0, 0.0]
    losses = [row["teacher_loss"] for row in rows]
    assert float(losses[0]) > 0 and float(losses[1]) > 0 and losses[2] == ""
    # a teacher with weight 0 is no teacher (and says so)
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(tmp_path / "none"),
             "--total-steps", "120", "--set", *TRAIN_TINY, "ppo.teacher=obs-orca")
    assert r.returncode == 0 and "no teacher" in r.stderr, r.stderr[-2000:]


def test_time_penalty_shifts_the_trained_reward_only(tmp_path):
    # same seed and initial policy, so the first rollout is the same; only its reward moves
    means, returns = [], []
    for penalty in ("0.0", "0.5"):
        out = tmp_path / f"penalty_{penalty}"
        r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out),
                 "--total-steps", "120", "--set", *TRAIN_TINY, f"ppo.time_penalty={penalty}")
        assert r.returncode == 0, r.stderr[-2000:]
        row = _rows(out / "progress.csv")[0]
        means.append(float(row["train_reward"]))
        returns.append(row["episode_return"])
    assert means[0] - means[1] == pytest.approx(0.5, abs=1e-5)
    assert returns[0] == returns[1]  # the logged episode returns stay the paper's


def test_timeouts_as_terminal_change_the_targets_not_the_rollout(tmp_path):
    # Episodes of 5 steps: every one of the first rollout (4 envs x 30 steps) times out.
    rows = {}
    for flag in ("true", "false"):
        out = tmp_path / f"bootstrap_{flag}"
        r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out),
                 "--total-steps", "120", "--set", *TRAIN_TINY, "env.scenario.max_steps=5",
                 f"ppo.bootstrap_timeouts={flag}")
        assert r.returncode == 0, r.stderr[-2000:]
        rows[flag] = _rows(out / "progress.csv")[0]
    for k in ("timeout_rate", "episode_return", "episode_length", "train_reward"):
        assert rows["true"][k] == rows["false"][k], k  # the same seed acts the same
    assert float(rows["true"]["timeout_rate"]) == 1.0
    # the returns the critic is fitted to differ: 24 episode ends bootstrapped or cut to 0
    assert rows["true"]["value_loss"] != rows["false"]["value_loss"]


def test_norm_reward_scales_the_trained_reward_and_resumes_its_state(tmp_path):
    out = tmp_path / "scaled"
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out),
             "--total-steps", "120", "--set", *TRAIN_TINY, "ppo.norm_reward=true")
    assert r.returncode == 0, r.stderr[-2000:]
    row = _rows(out / "progress.csv")[0]
    assert float(row["reward_scale"]) > 0 and float(row["reward_scale"]) != 1.0
    saved = torch.load(out / "latest.pt", weights_only=True)["reward_scaler"]
    assert saved["count"] == 120 and len(saved["returns"]) == 4
    r = _run("pas.train", "--out", str(out), "--resume", "--total-steps", "240")
    assert r.returncode == 0, r.stderr[-2000:]
    resumed = torch.load(out / "latest.pt", weights_only=True)["reward_scaler"]
    assert resumed["count"] == 240  # continued from the saved statistics, not afresh
    # without the option the divisor is 1 and nothing is saved
    out = tmp_path / "plain"
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out),
             "--total-steps", "120", "--set", *TRAIN_TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    assert float(_rows(out / "progress.csv")[0]["reward_scale"]) == 1.0
    assert "reward_scaler" not in torch.load(out / "latest.pt", weights_only=True)


def test_ema_weights_follow_the_recurrence_and_are_what_best_keeps(tmp_path):
    out, d = tmp_path / "ema", 0.75
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out),
             "--total-steps", "120", "--set", *TRAIN_TINY, f"train.ema_decay={d}")
    assert r.returncode == 0, r.stderr[-2000:]
    first = torch.load(out / "latest.pt", weights_only=True)
    params = [k for k in first["model"] if k.endswith(("weight", "bias")) and "gt_vae" not in k]
    # the first average is a copy of the trained weights
    assert int(first["ema"]["n_averaged"]) == 1
    for k in params:
        assert torch.equal(first["ema"]["module." + k], first["model"][k]), k
    r = _run("pas.train", "--out", str(out), "--resume", "--total-steps", "240")
    assert r.returncode == 0, r.stderr[-2000:]
    second = torch.load(out / "latest.pt", weights_only=True)
    assert int(second["ema"]["n_averaged"]) == 2
    moved = 0
    for k in params:
        expect = d * first["model"][k] + (1 - d) * second["model"][k]
        assert torch.allclose(second["ema"]["module." + k], expect, atol=1e-6), k
        moved += not torch.equal(second["ema"]["module." + k], second["model"][k])
    assert moved > 0  # the average lags the trained weights
    # validation played (and best.pt keeps) the average of its update, not the trained weights
    best = torch.load(out / "best.pt", weights_only=True)
    assert best["ema_decay"] == d
    at = {1: first, 2: second}[int(best["update"])]
    for k in params:
        assert torch.equal(best["model"][k], at["ema"]["module." + k]), k
    assert load_agent(out).config.train.ema_decay == d


def test_linear_log_std_schedule_is_set_not_trained(tmp_path):
    out = tmp_path / "std"
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out),
             "--total-steps", "360", "--set", *TRAIN_TINY, "ppo.log_std_schedule=linear",
             "model.init_log_std=0.0", "ppo.final_log_std=-1.0")
    assert r.returncode == 0, r.stderr[-2000:]
    # 3 updates: 0 at the first, -1 at the last, linear between; PPO does not move it
    assert [float(row["log_std"]) for row in _rows(out / "progress.csv")] == \
        pytest.approx([0.0, -0.5, -1.0], abs=1e-6)


def test_target_kl_ends_the_epochs_early_and_is_inert_when_never_reached(tmp_path):
    rows = {}
    for name, target in (("off", "0.0"), ("loose", "1000.0"), ("tight", "1e-12")):
        out = tmp_path / name
        r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out),
                 "--total-steps", "240", "--set", *TRAIN_TINY, f"ppo.target_kl={target}")
        assert r.returncode == 0, r.stderr[-2000:]
        rows[name] = _rows(out / "progress.csv")
    # 2 epochs x 2 minibatches per update unless stopped
    assert [int(x["grad_steps"]) for x in rows["off"]] == [4, 4]
    keys = ("policy_loss", "value_loss", "approx_kl", "grad_steps", "success_rate")
    assert [[x[k] for k in keys] for x in rows["loose"]] == \
        [[x[k] for k in keys] for x in rows["off"]]  # a bound never reached changes nothing
    # The first minibatch is scored against the very policy that acted (KL about 0); after a
    # step the next one is past any tiny bound, so at most one step is taken per update.
    assert all(int(x["grad_steps"]) <= 1 for x in rows["tight"])
    assert rows["tight"][1]["policy_loss"] != rows["off"][1]["policy_loss"]


def test_refreshed_latents_change_the_later_epochs_not_the_rollout(gt_vae, tmp_path):
    base = ["ppo.encoder_epochs=1", "ppo.num_minibatches=1"]
    for config, extra in (("configs/pas_vae.yaml", [f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}"]),
                          ("configs/obs_fe.yaml", [])):  # Gaussian and deterministic encoders
        rows = {}
        for flag in ("false", "true"):
            out = tmp_path / f"{Path(config).stem}_{flag}"
            r = _run("pas.train", "--config", config, "--out", str(out), "--total-steps", "240",
                     "--set", *TRAIN_TINY, *base, *extra, f"ppo.refresh_latents={flag}")
            assert r.returncode == 0, r.stderr[-2000:]
            rows[flag] = _rows(out / "progress.csv")
        first = ("success_rate", "episode_return", "train_reward")
        assert [rows["true"][0][k] for k in first] == [rows["false"][0][k] for k in first]
        # epoch 2 of the first update already fits the heads to the refreshed latents
        assert rows["true"][0]["policy_loss"] != rows["false"][0]["policy_loss"], config
        assert load_agent(tmp_path / f"{Path(config).stem}_true").config.ppo.refresh_latents
    # without an epoch that skips the encoder there is nothing to refresh: refused, clearly
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(tmp_path / "bad"),
             "--total-steps", "240", "--set", *TRAIN_TINY, "ppo.refresh_latents=true")
    assert r.returncode != 0 and "ppo.refresh_latents needs" in r.stderr
    assert not (tmp_path / "bad" / "latest.pt").exists()


def test_train_obs_fe(tmp_path):
    out = tmp_path / "fe"
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(out), "--total-steps",
             "240", "--set", *TRAIN_TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (out / "best.pt").is_file()
    agent = load_agent(out)
    assert agent.config.method == "obs-fe" and agent.model.gt_vae is None


def test_init_from_fine_tunes_a_new_run(tmp_path):
    base, ft = tmp_path / "base", tmp_path / "ft"
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(base), "--total-steps",
             "120", "--set", *TRAIN_TINY)
    assert r.returncode == 0, r.stderr[-2000:]
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(ft), "--total-steps",
             "120", "--init-from", str(base), "--set", *TRAIN_TINY, "ppo.learning_rate=1e-9")
    assert r.returncode == 0, r.stderr[-2000:]
    info = json.loads((ft / "init_from.json").read_text())
    assert info["checkpoint"].endswith("best.pt") and info["update"] == 1
    # A learning rate of 1e-9: the weights are still the base run's.
    a = torch.load(base / "best.pt", weights_only=True)["model"]
    b = torch.load(ft / "latest.pt", weights_only=True)["model"]
    w = "actor_mean.weight" if "actor_mean.weight" in a else next(k for k in a if "weight" in k)
    assert torch.allclose(a[w], b[w], atol=1e-6)
    assert ckpt_counter(ft) == 1  # counters start afresh
    # Another architecture: refused with a clear message, nothing trained.
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(tmp_path / "bad"),
             "--total-steps", "120", "--init-from", str(base / "best.pt"), "--set", *TRAIN_TINY,
             "model.channels=[4,4,8,8,8]")
    assert r.returncode != 0 and "does not fit this config's model" in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "bad" / "latest.pt").exists()


def ckpt_counter(run):
    return int(torch.load(run / "latest.pt", weights_only=True)["update"])


def test_unwritable_out_fails_at_start_up(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    r = _run("pas.train", "--config", "configs/obs_fe.yaml", "--out", str(blocker / "run"),
             "--total-steps", "120", "--set", *TRAIN_TINY, timeout=60)
    assert r.returncode != 0 and "not writable" in r.stderr


def test_non_finite_loss_is_skipped_and_aborts(tmp_path, monkeypatch):
    import pas.learn.train as train

    monkeypatch.setattr(train, "value_loss", lambda *a, **k: torch.tensor(float("nan")))
    out = tmp_path / "nan"
    with pytest.raises(SystemExit, match="non-finite"):
        train.main(["--config", "configs/obs_fe.yaml", "--out", str(out), "--total-steps", "240",
                    "--set", *TRAIN_TINY, "train.max_nonfinite=3"])
    assert not (out / "latest.pt").exists()  # nothing was written from the failed update


@pytest.mark.parametrize("module", ["pas.learn.train", "pas.learn.pretrain"])
def test_repeated_set_keeps_every_override(module):
    """`--set a=1 --set b=2` and `--set a=1 b=2` both apply a and b (a repeated --set once
    silently replaced the earlier ones)."""
    import importlib
    parse = importlib.import_module(module).parse_args
    for argv in (["--set", "ppo.learning_rate=1e-4", "--set", "model.init_log_std=-0.5"],
                 ["--set", "ppo.learning_rate=1e-4", "model.init_log_std=-0.5"]):
        args = parse(["--config", "c.yaml", "--out", "x", *argv])
        assert args.set == ["ppo.learning_rate=1e-4", "model.init_log_std=-0.5"]


@pytest.fixture(scope="module")
def pas_encoder(gt_vae, tmp_path_factory):
    out = tmp_path_factory.mktemp("pas_encoder")
    r = _run("pas.pretrain_encoder", "--config", "configs/quick.yaml", "--config",
             "configs/pas_encoder_quick.yaml", "--out", str(out), "--epochs", "2", "--set",
             *TINY, f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}", "pretrain.train_episodes=3",
             "pretrain.val_episodes=2", "pretrain.batch_size=16")
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def test_pretrain_encoder_writes_weights_metrics_and_picture(pas_encoder):
    for name in ("pas_encoder.pt", "estimates.png", "metrics.json", "config.yaml"):
        assert (pas_encoder / name).is_file(), name
    ckpt = torch.load(pas_encoder / "pas_encoder.pt", weights_only=True)
    assert ckpt["channels"] == [4, 4, 8, 8, 4] and ckpt["in_channels"] == 4
    assert ckpt["epoch"] == 2
    m = json.loads((pas_encoder / "metrics.json").read_text())
    assert [h["epoch"] for h in m["history"]] == [1, 2]
    assert m["val_baseline"] > 0 and m["val_pas"] == pytest.approx(ckpt["val_pas"])


def test_frozen_warm_started_encoder_is_loaded_and_never_moves(gt_vae, pas_encoder, tmp_path):
    out = tmp_path / "frozen"
    r = _run("pas.train", "--config", "configs/quick.yaml", "--config",
             "configs/quick_frozen.yaml", "--out", str(out), "--total-steps", "240", "--set",
             *TRAIN_TINY, f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}",
             f"ppo.encoder_init={pas_encoder / 'pas_encoder.pt'}")
    assert r.returncode == 0, r.stderr[-2000:]
    start = torch.load(pas_encoder / "pas_encoder.pt", weights_only=True)["encoder"]
    end = torch.load(out / "latest.pt", weights_only=True)["model"]
    # weights and BatchNorm statistics exactly as pre-trained; the rest of the policy learnt
    for k, v in start.items():
        assert torch.equal(end["encoder." + k], v), k
    first = build_policy_weights(out)
    assert any(not torch.equal(first[k], end[k]) for k in end
               if k.startswith(("actor.", "critic.", "gru.")))
    assert (out / "pas_encoder.pt").is_file()
    assert load_agent(out).config.ppo.encoder_init == "pas_encoder.pt"
    assert all(row["pas_loss"] == "" for row in _rows(out / "progress.csv"))
    # warm start without freezing: the encoder starts there and then learns
    out2 = tmp_path / "warm"
    r = _run("pas.train", "--config", "configs/quick.yaml", "--out", str(out2), "--total-steps",
             "240", "--set", *TRAIN_TINY, f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}",
             f"ppo.encoder_init={pas_encoder / 'pas_encoder.pt'}")
    assert r.returncode == 0, r.stderr[-2000:]
    end2 = torch.load(out2 / "latest.pt", weights_only=True)["model"]
    assert not torch.equal(end2["encoder.fc.weight"], start["fc.weight"])
    assert all(row["pas_loss"] != "" for row in _rows(out2 / "progress.csv"))


def build_policy_weights(run):
    """The weights a run of `run`'s config starts from (same seed: the same initialisation)."""
    from pas.learn.agent import build_agent
    from pas.config import load_config
    from pas.learn.pretrain_encoder import load_encoder_init
    cfg = load_config([run / "config.yaml"])
    torch.manual_seed(cfg.train.seed)
    agent = build_agent(cfg, load_gt_vae=False)
    load_encoder_init(agent.model.encoder, run / "pas_encoder.pt")
    return agent.model.state_dict()


def test_encoder_init_refuses_a_foreign_file_and_freezing_a_random_encoder(gt_vae, pas_encoder,
                                                                            tmp_path):
    base = ["pas.train", "--config", "configs/quick.yaml", "--total-steps", "120", "--set",
            *TRAIN_TINY, f"ppo.gt_vae={gt_vae / 'gt_vae.pt'}"]
    r = _run(*base, "ppo.freeze_encoder=true", "--out", str(tmp_path / "a"))
    assert r.returncode != 0 and "random encoder" in r.stderr, r.stderr[-2000:]
    # another architecture: a clear error (pas.train reports it before anything is trained)
    from pas.config import ConfigError
    from pas.learn.models.encoders import PaSEncoder
    from pas.learn.pretrain_encoder import load_encoder_init
    with pytest.raises(ConfigError, match="does not fit"):
        load_encoder_init(PaSEncoder(4, (4, 4, 8, 8, 8), 128), pas_encoder / "pas_encoder.pt")
    r = _run(*base, f"ppo.encoder_init={gt_vae / 'gt_vae.pt'}", "--out", str(tmp_path / "c"))
    assert r.returncode != 0 and "not a python -m pas.pretrain_encoder" in r.stderr, \
        r.stderr[-2000:]
    for d in "ac":
        assert not (tmp_path / d / "latest.pt").exists()
