"""`python -m pas.bench` runs end to end and reports the figures the issue asks for."""

import json
import subprocess
import sys


def test_bench_json_smoke():
    out = subprocess.run([sys.executable, "-m", "pas.bench", "--quick", "--repeats", "1", "--json"],
                         capture_output=True, text=True, check=True, timeout=300)
    res = json.loads(out.stdout)
    for key in ("env_steps_per_s", "orca_agent_steps_per_s", "laser_scans_per_s",
                "observation_grid_us"):
        assert res[key] > 0


def test_bench_learning_pieces():
    from pas.eval.bench import run_learning
    res = run_learning(quick=True, repeats=1)
    assert set(res) >= {"learn_act_step_ms", "learn_minibatch_encoder_ms",
                        "learn_minibatch_latents_ms", "learn_minibatch_steploop_ms",
                        "learn_norm_refresh_ms", "learn_norm_refresh_stride4_ms"}
    assert all(v > 0 for v in res.values())


def test_bench_rejects_bad_arguments():
    out = subprocess.run([sys.executable, "-m", "pas.bench", "--repeats", "0"],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert "--repeats" in out.stderr


def test_bench_training_reports_the_warm_loop(tmp_path):
    from pas.eval.bench import PIECES, run_training
    res = run_training("quick", steps=1, threads=1,
                       overrides=["model.channels=[4,4,8,8,4]", "ppo.num_envs=4",
                                  "ppo.num_steps=8", "ppo.num_minibatches=2",
                                  "ppo.update_epochs=1"])
    assert res["train_frames_per_s"] > 0 and res["steps"] == 32 and res["updates"] == 1
    assert set(res["share"]) >= {"inference", "simulation", "update", "other", *PIECES}
    for key in ("cores", "torch_threads", "device", "preset", "warm_seconds",
                "load_average_1min"):
        assert key in res
    assert res["torch_threads"] == 1 and res["preset"] == "quick"
    bound = res["lower_bound"]
    assert bound["mflop_per_frame"] > 0 and bound["frames_per_s"] > 0


def test_flop_lower_bound_counts_the_encoder_passes():
    """The bound's FLOPs per frame grow with every epoch that re-runs the encoder."""
    from pas.eval.bench import flop_lower_bound, training_config
    small = ["model.channels=[4,4,8,8,4]", "ppo.gt_vae=unused.pt"]
    one = flop_lower_bound(training_config("quick", 1, 1, [*small, "ppo.encoder_epochs=1"]),
                           batch=8, repeats=1)
    every = flop_lower_bound(training_config("quick", 1, 1, [*small, "ppo.encoder_epochs=0"]),
                             batch=8, repeats=1)
    assert every["mflop_per_frame"] > 3 * one["mflop_per_frame"] / 2
    # (Its frames/s are measured: on a shared machine they may come in any order, so they are
    # only checked to be there.)
    assert every["frames_per_s"] > 0 and one["frames_per_s"] > 0
