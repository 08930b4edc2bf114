"""A mix of the wall layouts (``env.scenario.layout: {corridor: p, corner: q}``, docs/walls.md):
the preset of both wall scenarios reaches the core, each episode draws its layout at about the
given rate from the seed, an episode of the mix is the episode of its layout's own config, a
fixed layout given on top replaces the mix, bad mixes are refused naming the key, the start-up
checks cover every layout of the mix, and pas.render, pas.scenario, pas.evaluate and
pas.generalize play and draw a mixed config. Without a mix every episode is the one of before:
tests/test_open_stream.py and tests/test_wall_stream.py."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from pas.config import ConfigError, config_hash, load_config, save_config
from pas.sim.envs import CrowdVectorEnv
from test_evaluate import run_cli

MIX = "env.scenario.layout={corridor: 0.5, corner: 0.5}"


def drawn_layouts(files: list[str], overrides: list[str], seeds: range) -> list[str]:
    """The layout of each seed's episode (each env's first episode: env i plays seed_base + i)."""
    cfg = load_config(files, overrides)
    env = CrowdVectorEnv(len(seeds), cfg.env, seed_base=seeds.start, copy=False)
    try:
        return [env.env_state(i)["layout"] for i in range(len(seeds))]
    finally:
        env.close()


def stream(files: list[str], overrides: list[str], seed: int, steps: int = 60) -> list:
    """Every output buffer of a few envs over random actions (many episodes, as the digests)."""
    cfg = load_config(files, overrides)
    env = CrowdVectorEnv(3, cfg.env, seed_base=seed, copy=True)
    rng = np.random.default_rng(seed)
    out = []
    try:
        env.reset(seed=seed)
        for _ in range(steps):
            env.step(rng.uniform(-2, 2, (3, 2)).astype(np.float32))
            out.append({k: v.copy() for k, v in env.buffers.items()})
    finally:
        env.close()
    return out


def test_the_preset_mixes_both_wall_scenarios_with_their_own_ranges():
    cfg = load_config(["configs/quick_fast.yaml", "configs/walls.yaml"])
    s = cfg.env.scenario
    assert s.layouts() == {"corridor": 0.5, "corner": 0.5} and s.num_humans == 4
    corridor = load_config(["configs/corridor.yaml"]).env.scenario
    corner = load_config(["configs/corner.yaml"]).env.scenario
    for key in ("corridor_width", "corridor_length", "layout_angle"):
        assert getattr(s, key) == getattr(corridor, key), key
    for key in ("corner_arm_width", "corner_arm_length", "layout_angle", "layout_mirror"):
        assert getattr(s, key) == getattr(corner, key), key
    core = cfg.env.core_params()["scenario"]
    assert (core["layout"], core["layout_mix"]) == ("corridor", 0.5)
    assert cfg.env.has_walls() and not cfg.env.randomized()
    assert cfg.ppo.gt_vae == "runs/gt_vae_walls/gt_vae.pt" and cfg.env.grid.size == 50


def test_a_mix_saves_reloads_and_hashes_as_itself(tmp_path):
    cfg = load_config(["configs/walls.yaml"])
    save_config(cfg, tmp_path / "c.yaml")
    again = load_config([tmp_path / "c.yaml"])
    assert again.env.scenario.layout == {"corridor": 0.5, "corner": 0.5}
    assert config_hash(again) == config_hash(cfg)
    # The order of the mapping does not matter, a mix of one layout is that layout.
    swapped = load_config(["configs/walls.yaml"], ["env.scenario.layout={corner: 0.5, "
                                                   "corridor: 0.5}"])
    assert config_hash(swapped) == config_hash(cfg)
    one = load_config(["configs/corner.yaml"], ["env.scenario.layout={corner: 1.0, corridor: 0}"])
    assert one.env.scenario.layout == "corner"
    assert config_hash(one) == config_hash(load_config(["configs/corner.yaml"]))
    other = load_config(["configs/walls.yaml"], ["env.scenario.layout={corridor: 0.7, "
                                                 "corner: 0.3}"])
    assert config_hash(other) != config_hash(cfg)
    assert other.env.core_params()["scenario"]["layout_mix"] == 0.3


@pytest.mark.parametrize("corner", [0.5, 0.2])
def test_each_episode_draws_its_layout_at_about_the_given_rate(corner):
    mix = f"env.scenario.layout={{corridor: {1 - corner}, corner: {corner}}}"
    layouts = drawn_layouts(["configs/walls.yaml"], [mix], range(1000, 1800))
    assert set(layouts) == {"corridor", "corner"}
    # 800 episodes: a standard error of at most 0.018.
    assert abs(layouts.count("corner") / len(layouts) - corner) < 0.07
    # The draw is the seed's: the same seeds draw the same layouts.
    assert drawn_layouts(["configs/walls.yaml"], [mix], range(1000, 1020)) == layouts[:20]


def test_an_episode_of_the_mix_is_the_episode_of_its_layouts_own_config():
    seeds = range(3000, 3040)
    mixed = drawn_layouts(["configs/walls.yaml"], [], seeds)
    for layout in ("corridor", "corner"):
        alone = load_config(["configs/walls.yaml"], [f"env.scenario.layout={layout}"])
        env = CrowdVectorEnv(len(seeds), alone.env, seed_base=seeds.start, copy=False)
        mix_env = CrowdVectorEnv(len(seeds), load_config(["configs/walls.yaml"]).env,
                                 seed_base=seeds.start, copy=False)
        try:
            for i, drawn in enumerate(mixed):
                if drawn != layout:
                    continue
                a, b = env.env_state(i), mix_env.env_state(i)
                assert a["layout"] == b["layout"] == layout
                assert a["robot_position"] == b["robot_position"]
                np.testing.assert_array_equal(a["humans"], b["humans"])
                assert all(np.array_equal(u, v) for u, v in zip(a["walls"], b["walls"]))
        finally:
            env.close()
            mix_env.close()


def test_a_fixed_layout_on_top_replaces_the_mix_and_is_its_presets_corner():
    fixed = load_config(["configs/walls.yaml"], ["env.scenario.layout=corner"])
    assert fixed.env.scenario.layout == "corner"
    assert fixed.env.core_params()["scenario"]["layout_mix"] == 0.0
    assert set(drawn_layouts(["configs/walls.yaml"], ["env.scenario.layout=corner"],
                             range(0, 40))) == {"corner"}
    # A later file replaces it too.
    later = load_config(["configs/walls.yaml", "configs/corridor.yaml"])
    assert later.env.scenario.layout == "corridor"
    # The corner of the mix's preset is configs/corner.yaml's, episode for episode (the
    # corridor's keys draw but do not change the corner).
    a = stream(["configs/walls.yaml"], ["env.scenario.layout=corner"], 4000)
    b = stream(["configs/corner.yaml"], [], 4000)
    for x, y in zip(a, b):
        assert all(np.array_equal(x[k], y[k]) for k in x)


@pytest.mark.parametrize("override, message", [
    ("env.scenario.layout={corridor: 0.5, open: 0.5}",
     r"env.scenario.layout.open: the open circle crossing .* cannot be mixed in"),
    ("env.scenario.layout={corridor: 0.5, hall: 0.5}",
     r"env.scenario.layout.hall: unknown layout; a mix takes the wall layouts corridor, corner"),
    ("env.scenario.layout={corridor: 1.5, corner: -0.5}",
     r"env.scenario.layout.corridor: expected a probability in \[0, 1\], got 1.5"),
    ("env.scenario.layout={corridor: 0.5, corner: -0.5}",
     r"env.scenario.layout.corner: expected a probability in \[0, 1\], got -0.5"),
    ("env.scenario.layout={corridor: 0.5, corner: 0.4}",
     r"env.scenario.layout: the probabilities of a mix must sum to 1, got 0.9"),
    ("env.scenario.layout={corridor: true, corner: 0}",
     r"env.scenario.layout.corridor: expected a probability"),
    ("env.scenario.layout=[corridor, corner]",
     r"env.scenario.layout: expected one of open, corridor, corner or a mix of the wall layouts"),
    ("env.scenario.layout={}", r"env.scenario.layout: expected one of"),
])
def test_bad_mixes_are_refused_naming_the_key(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config([], [override])


def env_error(overrides: list[str]) -> str:
    with pytest.raises(ConfigError) as e:
        cfg = load_config(["configs/walls.yaml"], overrides)
        CrowdVectorEnv(1, cfg.env, seed_base=1000).close()
    return str(e.value)


def test_the_start_up_checks_cover_every_layout_of_the_mix():
    # A corner too narrow for the robot and a person side by side: refused once the mix has it.
    narrow = ["env.scenario.corner_arm_width=1.0"]
    load_config(["configs/walls.yaml"], narrow + ["env.scenario.layout=corridor"])
    assert "env.scenario.corner_arm_width: must be > 2" in env_error(narrow)
    # A wall across the corner's -x arm leaves the corridor a gap by its lower wall: a corridor
    # plays, the mix is refused naming the corner, at the core's reachability check.
    cut = ["env.scenario.obstacles=[[[-1.0,-0.5],[-0.8,-0.5],[-0.8,4.5],[-1.0,4.5]]]"]
    cfg = load_config(["configs/walls.yaml"], cut + ["env.scenario.layout=corridor"])
    CrowdVectorEnv(1, cfg.env, seed_base=1000).close()
    assert re.search(r"env.scenario.obstacles\[0\] of layout 'corner': the robot's start area "
                     r"is cut off", env_error(cut)), env_error(cut)
    bad = ["env.scenario.obstacles=[[[0,0],[0,1],[1,1]]]"]
    assert "env.scenario.obstacles[0] of layouts 'corridor' and 'corner': the vertices run " \
           "clockwise" in env_error(bad)
    assert "walls (layout 'corridor 0.5 + corner 0.5' or obstacles) need env.grid_source " \
           "'scan'" in env_error(["env.grid_source=analytic"])


def test_render_and_scenario_draw_each_episodes_layout(tmp_path):
    pytest.importorskip("imageio.v2")
    from pas.eval.render import record_episode, render_trajectory
    from pas.sim.orca_policy import OrcaPolicy
    seeds = range(1000, 1012)
    layouts = drawn_layouts(["configs/walls.yaml"], [], seeds)
    cfg = load_config(["configs/walls.yaml"], ["method=gt-orca", "env.scenario.max_steps=4"])
    for layout in ("corridor", "corner"):
        seed = seeds.start + layouts.index(layout)
        rec = record_episode(cfg, OrcaPolicy("gt-orca", cfg), seed)
        assert len(rec.walls) == 4 and rec.waypoints.shape == ((1, 2) if layout == "corner"
                                                               else (0, 2))
        assert max(len(w) for w in rec.walls) == (6 if layout == "corner" else 4)
        render_trajectory(rec, tmp_path / f"{layout}.png")
        assert (tmp_path / f"{layout}.png").stat().st_size > 10_000
    out = tmp_path / "walls.png"
    r = run_cli("pas.scenario", "--config", "configs/walls.yaml", "--seeds",
                ",".join(str(s) for s in seeds[:4]), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "layout corridor 0.5 + corner 0.5: 4 walls" in r.stdout
    assert f"({', '.join(layouts[:4])})" in r.stdout and out.stat().st_size > 10_000


def test_evaluate_and_generalize_play_a_mix(tmp_path):
    from pas.eval.generalize import main
    out = tmp_path / "r.json"
    r = run_cli("pas.evaluate", "--method", "obs-orca", "--config", "configs/walls.yaml",
                "--episodes", "4", "--num-envs", "2", "--no-is", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert res["episodes"] == 4 and "wall_collision_rate" in res
    assert main(["--method", "gt-orca", "--config", "configs/walls.yaml", "--humans", "2,4",
                 "--episodes", "3", "--quiet", "--out", str(tmp_path / "g")]) == 0
    cells = json.loads((tmp_path / "g" / "generalization.json").read_text())["cells"]
    assert [c["humans"] for c in cells] == [2, 4] and all(len(c["outcomes"]) == 3 for c in cells)
