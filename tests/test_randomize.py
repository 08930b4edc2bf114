"""Per-episode scenario ranges from the config: ``env.scenario.num_humans: [lo, hi]``,
``env.scenario.robot_visible`` (a probability) and ``env.detector.*: [lo, hi]``. A single value is
the fixed setting of before (same hash, same episodes); a fixed ``--set`` replaces a range."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from pas.config import ConfigError, config_hash, load_config
from pas.sim.envs import CrowdVectorEnv

RANDOM = ["env.scenario.num_humans=[2,15]", "env.scenario.robot_visible=0.5",
          "env.detector.miss_prob=[0,0.3]", "env.detector.latency_steps=[0,2]"]


def episode_settings(cfg, seeds):
    env = CrowdVectorEnv(1, cfg.env, seed_base=0, copy=False)
    try:
        out = []
        for seed in seeds:
            env.core.reset_env(0, seed)
            st = env.env_state(0)
            out.append((len(st["humans"]), st["robot_visible"], st["detector_levels"]))
        return out
    finally:
        env.close()


def test_ranges_parse_and_reach_the_core():
    cfg = load_config([], RANDOM)
    assert cfg.env.scenario.num_humans == (2, 15)
    assert cfg.env.max_humans() == 15 and cfg.env.randomized()
    core = cfg.env.core_params()
    assert (core["scenario"]["num_humans"], core["scenario"]["num_humans_max"]) == (2, 15)
    assert (core["detector"]["miss_prob"], core["detector"]["miss_prob_max"]) == (0.0, 0.3)
    assert core["detector"]["false_positives_max"] == -1.0
    fixed = load_config([], [])
    assert not fixed.env.randomized() and fixed.env.max_humans() == 6


def test_a_range_of_one_value_is_that_value_with_the_same_hash():
    cfg = load_config([], ["env.scenario.num_humans=[6,6]", "env.detector.miss_prob=[0,0]"])
    assert cfg.env.scenario.num_humans == 6 and cfg.env.detector.miss_prob == 0
    assert config_hash(cfg) == config_hash(load_config([], []))


def test_a_fixed_crowd_set_on_top_of_a_range_replaces_it():
    robust = load_config([], RANDOM)
    pinned = load_config([], ["env.scenario.num_humans=10", "env.scenario.robot_visible=0"],
                         base=robust)
    assert pinned.env.scenario.num_humans == 10
    assert {n for n, _, _ in episode_settings(pinned, range(30))} == {10}
    assert not any(v for _, v, _ in episode_settings(pinned, range(30)))


def test_every_episode_draws_its_settings_and_the_seed_decides():
    cfg = load_config([], RANDOM)
    a = episode_settings(cfg, range(300))
    assert a == episode_settings(cfg, range(300))
    sizes = collections.Counter(n for n, _, _ in a)
    assert set(sizes) == set(range(2, 16))
    seen = sum(v for _, v, _ in a) / len(a)
    assert 0.4 < seen < 0.6
    levels = [d for _, _, d in a]
    assert {d["latency_steps"] for d in levels} == {0, 1, 2}
    miss = np.array([d["miss_prob"] for d in levels])
    assert miss.min() >= 0 and miss.max() < 0.3 and miss.std() > 0.05
    assert all(d["false_positives"] == 0 for d in levels)


def test_without_ranges_nothing_is_drawn_and_episodes_stay_as_they_were():
    cfg = load_config([], [])
    settings = episode_settings(cfg, range(5))
    assert all(n == 6 and not v and d["miss_prob"] == 0 for n, v, d in settings)


def test_a_randomised_env_steps_with_buffers_of_the_largest_crowd():
    cfg = load_config([], RANDOM)
    env = CrowdVectorEnv(4, cfg.env, seed_base=100, copy=False)
    try:
        env.reset()
        actions = np.zeros((4, 2), np.float32)
        for _ in range(250):  # past episode ends: auto-resets draw new crowds
            env.step(actions)
        assert all(2 <= len(env.env_state(i)["humans"]) <= 15 for i in range(4))
    finally:
        env.close()


@pytest.mark.parametrize("override, match", [
    ("env.scenario.num_humans=[5,2]", "lo <= hi"),
    ("env.scenario.num_humans=[2,3,4]", "range"),
    ("env.scenario.num_humans=[2,1001]", "<= 1000"),
    ("env.scenario.num_humans=[2.5,4]", "integer"),
    ("env.detector.miss_prob=[0,1.5]", "<= 1"),
    ("env.scenario.robot_visible=1.5", "<= 1"),
    ("env.scenario.robot_visible=[0,1]", "number"),  # a probability, not a range
])
def test_bad_ranges_fail_naming_the_key(override, match):
    key = override.split("=")[0]
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as err:
        load_config([], [override])
    assert match in str(err.value)


def test_fault_ranges_need_scan_grids():
    with pytest.raises(ConfigError, match="env.detector"):
        load_config([], ["env.grid_source=analytic", "env.detector.latency_steps=[0,2]"])
