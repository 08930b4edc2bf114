"""Detector faults (env.detector): config ranges fail at start-up, the env reports the faulty
detections it observes, and the evaluation command takes them as ``--set`` overrides."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from pas.config import Config, ConfigError, config_hash, config_to_dict, load_config
from pas.sim.envs import CrowdVectorEnv

from test_evaluate import run_cli


@pytest.mark.parametrize("override, key", [
    ("env.detector.miss_prob=1.5", "env.detector.miss_prob"),
    ("env.detector.miss_prob=-0.1", "env.detector.miss_prob"),
    ("env.detector.false_positives=-1", "env.detector.false_positives"),
    ("env.detector.false_positives=21", "env.detector.false_positives"),
    ("env.detector.position_noise=-0.01", "env.detector.position_noise"),
    ("env.detector.position_noise=.nan", "env.detector.position_noise"),
    ("env.detector.latency_steps=-1", "env.detector.latency_steps"),
    ("env.detector.latency_steps=21", "env.detector.latency_steps"),
    ("env.detector.latency_steps=1.5", "env.detector.latency_steps"),
    ("env.detector.miss_rate=0.1", "env.detector.miss_rate"),
])
def test_out_of_range_or_unknown_detector_values_fail_naming_the_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config([], [override])


def test_detector_bounds_are_valid_values():
    cfg = load_config([], ["env.detector.miss_prob=1", "env.detector.false_positives=20",
                           "env.detector.position_noise=0.5", "env.detector.latency_steps=20"])
    d = cfg.env.detector
    assert (d.miss_prob, d.false_positives, d.position_noise, d.latency_steps) == (1, 20, 0.5, 20)


def test_faults_with_analytic_grids_fail_at_start_up():
    with pytest.raises(ConfigError, match="env.detector"):
        load_config([], ["env.grid_source=analytic", "env.detector.miss_prob=0.1"])
    load_config([], ["env.grid_source=analytic"])  # a perfect detector is fine


def test_a_default_detector_leaves_the_config_hash_as_it_was():
    d = config_to_dict(Config())
    del d["env"]["detector"]  # the config as it was before the section existed
    del d["ppo"]["rl_trains_encoder"]  # (and before that the later fields)
    del d["model"]["rl_features"]
    del d["model"]["action_dist"]
    del d["env"]["scenario"]["robot_visible"]
    del d["pretrain"]["init"]
    del d["model"]["state_frame"]
    del d["model"]["prior"]
    del d["env"]["tracker"]
    del d["model"]["shield"]
    del d["robot_orca"]["responsibility"]
    for key in ("imitation", "imitation_coef", "imitation_frac"):
        del d["ppo"][key]
    for key in ("layout", "corridor_width", "corridor_length", "corner_arm_width",
                "corner_arm_length", "wall_thickness", "layout_angle", "layout_mirror",
                "obstacles"):  # the static obstacles' keys
        del d["env"]["scenario"][key]
    before = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()
    assert config_hash(Config()) == before
    assert config_hash(load_config([], ["env.detector.latency_steps=1"])) != before
    assert config_hash(load_config([], ["ppo.rl_trains_encoder=false"])) != before
    assert config_hash(load_config([], ["model.rl_features=true"])) != before
    assert config_hash(load_config([], ["model.action_dist=squashed"])) != before
    assert config_hash(load_config([], ["env.tracker.alpha=0.5"])) != before
    assert config_hash(load_config([], ["env.scenario.robot_visible=0.5"])) != before
    assert config_hash(load_config([], ["env.scenario.num_humans=[2,15]"])) != before
    assert config_hash(load_config([], ["pretrain.init=x.pt"])) != before
    assert config_hash(load_config([], ["model.shield=obs-orca"])) != before
    assert config_hash(load_config([], ["robot_orca.responsibility=1"])) != before


def _detections_over(cfg, steps: int) -> list[np.ndarray]:
    env = CrowdVectorEnv(2, cfg.env, seed_base=1000)
    env.reset()
    out = []
    for _ in range(steps):
        out.append(env.env_state(0)["detections"])
        env.step(env.orca_actions(False))
    env.close()
    return out


def test_env_state_reports_the_faulty_detections():
    clean = _detections_over(load_config(), 30)
    assert any(len(d) for d in clean)
    for d in clean:  # perfect: real humans only, at their true radius
        assert d.shape[1] == 4 and (d[:, 3] >= 0).all()
    missed = _detections_over(load_config([], ["env.detector.miss_prob=1"]), 30)
    assert all(len(d) == 0 for d in missed)
    phantoms = _detections_over(load_config([], ["env.detector.miss_prob=1",
                                                 "env.detector.false_positives=3"]), 30)
    assert sum(len(d) for d in phantoms) > 30
    assert all((d[:, 3] == -1).all() and np.allclose(d[:, 2], 0.35) for d in phantoms)


def test_evaluate_obs_orca_with_a_detector_override(tmp_path):
    outs = {}
    for name, extra in (("clean", []), ("faulty", ["--set", "env.detector.miss_prob=0.5",
                                                    "--set", "env.detector.latency_steps=2"])):
        out = tmp_path / f"{name}.json"
        r = run_cli("pas.evaluate", "--method", "obs-orca", "--episodes", "4", "--num-envs", "2",
                    "--no-is", "--quiet", *extra, "--out", str(out))
        assert r.returncode == 0, r.stderr
        outs[name] = json.loads(out.read_text())
    cfg = load_config([tmp_path / "faulty.config.yaml"])
    assert cfg.env.detector.miss_prob == 0.5 and cfg.env.detector.latency_steps == 2
    assert outs["faulty"]["config_hash"] != outs["clean"]["config_hash"]
    assert outs["faulty"]["episodes"] == 4
    r = run_cli("pas.evaluate", "--method", "obs-orca", "--set", "env.detector.miss_prob=2",
                "--out", str(tmp_path / "bad.json"))
    assert r.returncode != 0 and "env.detector.miss_prob" in r.stderr
    assert not (tmp_path / "bad.json").exists()


@pytest.mark.parametrize("override, key", [
    ("env.tracker.alpha=0", "env.tracker.alpha"),
    ("env.tracker.alpha=1.2", "env.tracker.alpha"),
    ("env.tracker.max_gap=0", "env.tracker.max_gap"),
    ("env.tracker.max_gap=21", "env.tracker.max_gap"),
    ("env.tracker.gain=0.5", "env.tracker.gain"),
])
def test_out_of_range_or_unknown_tracker_values_fail_naming_the_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config([], [override])


def _obs_orca_actions(overrides: list[str], steps: int) -> np.ndarray:
    """obs-orca's actions over `steps` steps of 4 envs that obs-orca drives."""
    env = CrowdVectorEnv(4, load_config([], overrides).env, seed_base=1000)
    env.reset()
    out = []
    for _ in range(steps):
        a = env.orca_actions(False)
        out.append(a)
        env.step(a)
    env.close()
    return np.stack(out)


def test_the_filtered_tracker_changes_obs_orca_only_where_it_filters():
    noisy = ["env.detector.position_noise=0.05"]
    raw = _obs_orca_actions(noisy, 30)
    filtered = _obs_orca_actions(noisy + ["env.tracker.alpha=0.5", "env.tracker.max_gap=4"], 30)
    assert not np.array_equal(raw, filtered)
    # The defaults given explicitly are the tracker of before, bit for bit.
    same = _obs_orca_actions(noisy + ["env.tracker.alpha=1", "env.tracker.max_gap=1"], 30)
    np.testing.assert_array_equal(raw, same)
