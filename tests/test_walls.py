"""Static obstacles from the config to the picture: the layout keys reach the core, the hashes of
every existing config stay as they were, each malformed scenario is refused with a message that
names it (at load by the loader, or by the core when the env is built: the same ConfigError),
the env reports wall collisions apart, the evaluation counts them, and pas.render and
pas.scenario draw the walls."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from pas.config import ConfigError, config_hash, load_config
from pas.sim.envs import CrowdVectorEnv
from test_evaluate import run_cli

# Hashes of every preset, recorded before the static obstacles' keys existed: options at their
# defaults must leave them as they were (runs resume, results keep their config hash).
HASHES_BEFORE_WALLS = {
    "configs/gt_fe.yaml": "cda951abe6c8079d19b2b9a09c4a3947508f7c6abf8aa2993c0826b95cc31b12",
    "configs/gt_vae.yaml": "2c16cb6ef48bd572eef418d40d0e9e2f71b73bce8dc03317c9f1cb3f36220a88",
    "configs/gt_vae_fast.yaml": "657a218923ddf40ec818d136584f94af382d86a45dc6c5f0ba5b782cb7186e22",
    "configs/gt_vae_fast_converged.yaml":
        "65003a096f2e1eb33fa03f71b86451147741bf718fa975e4aa8918879d9ac6d4",
    "configs/gt_vae_quick.yaml": "0b67fb91fd47a3f66d79ac0806b86eaa7a3f78dd9fb68ae618fc7c4a34591d93",
    "configs/gt_vae_robust.yaml":
        "667bedc2d646483364137253b9be98f378497d32e999080036b2557558932509",
    "configs/gt_vae_turtlebot_aligned.yaml":
        "9587aac394ba4307219664e6cd5fe437425ab3c0e49ef25c8d79e263ba71094c",
    "configs/obs_fe.yaml": "2b538adac976ff9e18a7a5d4ea68b371139ff28a2c4b36e913bcd10ef92f09d5",
    "configs/paper.yaml": "2c16cb6ef48bd572eef418d40d0e9e2f71b73bce8dc03317c9f1cb3f36220a88",
    "configs/pas_vae.yaml": "7cbcd9e2b3f40315660a3055bee256c21ec93b5154d5d3dac227304d7c71990e",
    "configs/quick.yaml": "2c462a865659b5aabb0f62409c8c6293bcab5745de47246f7596fccbc61e84a5",
    "configs/quick_fast.yaml": "39adb9a4c7995ad2bfc7ac5cc4127592375075fdc8cc734daf50e552aec4c5e7",
    "configs/robot_orca_crowdnav.yaml":
        "b1176015fc2cb3fbd0b2569b490aff1d6573bd65c6c0b2610bcef2ad9da24f42",
    "configs/robust.yaml": "749bbf25b1971888a4d22dd0e138a4b13d22cbba6fcfaaea42cfbc589b39b283",
    "configs/seq_gt_fe.yaml": "1a5d90f654181f3a8575868f8ad5294696951b6eaf0af724f7c4f295dba1ca91",
    "configs/seq_gt_vae.yaml": "0de2e7a3c5b1c307aecc67a4062047561d0de8ebca407072f417f3c32fa42776",
    "configs/seq_obs_fe.yaml": "934ea00025095855a45e0393613fccf629180fd83639719e1e61497c415cd74d",
    "configs/turtlebot.yaml": "183943cc4e99ce5b98220038691325cb3807332b10202c64e233a7d1d3193ac1",
}

SQUARE = "[[1,-1],[2,-1],[2,1],[1,1]]"


def env_error(overrides: list[str]) -> str:
    """The message with which the config (loading, then building an env) is refused."""
    with pytest.raises(ConfigError) as e:
        cfg = load_config([], overrides)
        CrowdVectorEnv(1, cfg.env, seed_base=1000).close()
    return str(e.value)


@pytest.mark.parametrize("path", sorted(HASHES_BEFORE_WALLS))
def test_every_preset_keeps_the_hash_it_had_before_walls(path):
    assert config_hash(load_config([path])) == HASHES_BEFORE_WALLS[path]


def test_the_wall_presets_reach_the_core_with_their_ranges():
    cfg = load_config(["configs/corner.yaml"])
    assert cfg.env.has_walls() and not cfg.env.randomized()  # no crowd, visibility or faults range
    core = cfg.env.core_params()["scenario"]
    assert core["layout"] == "corner"
    assert (core["corner_arm_width"], core["corner_arm_width_max"]) == (3.0, 4.0)
    assert (core["layout_angle"], core["layout_angle_max"]) == (0.0, 2 * np.pi)
    assert core["corridor_width_max"] == -1.0 and core["obstacles"] == []
    assert config_hash(cfg) != config_hash(load_config([]))
    corridor = load_config(["configs/corridor.yaml"])
    assert corridor.env.scenario.layout == "corridor" and corridor.env.scenario.num_humans == 4


def test_obstacles_load_as_tuples_and_save_as_lists(tmp_path):
    from pas.config import save_config
    cfg = load_config([], [f"env.scenario.obstacles=[{SQUARE}]"])
    assert cfg.env.scenario.obstacles == (((1.0, -1.0), (2.0, -1.0), (2.0, 1.0), (1.0, 1.0)),)
    save_config(cfg, tmp_path / "c.yaml")
    again = load_config([tmp_path / "c.yaml"])
    assert again.env.scenario.obstacles == cfg.env.scenario.obstacles
    assert config_hash(again) == config_hash(cfg)


@pytest.mark.parametrize("overrides, message", [
    (["env.scenario.obstacles=3"], "env.scenario.obstacles: expected a list of polygons"),
    (["env.scenario.obstacles=[5]"], r"env.scenario.obstacles\[0\]: expected a polygon"),
    (["env.scenario.obstacles=[[1,2,3]]"],
     r"env.scenario.obstacles\[0\] vertex 0: expected \[x, y\]"),
    (["env.scenario.obstacles=[[[1,2],[3]]]"],
     r"env.scenario.obstacles\[0\] vertex 1: expected \[x, y\], two finite numbers"),
    (["env.scenario.obstacles=[[[1,2],[3,.inf],[4,4]]]"], r"obstacles\[0\] vertex 1"),
    (["env.scenario.layout=maze"], "env.scenario.layout: must be one of open, corridor, corner"),
    (["env.scenario.layout=corridor", "env.scenario.corridor_width=1.2"],
     r"env.scenario.corridor_width: must be > 2 \(max\(robot_radius, human_radius_max\) \+ "
     r"spawn_gap\) = 1.3 m"),
    (["env.scenario.layout=corner", "env.grid_source=analytic"],
     "walls .* need env.grid_source 'scan'"),
])
def test_malformed_scenarios_are_refused_at_load(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_config([], overrides)


@pytest.mark.parametrize("overrides, message", [
    (["env.scenario.obstacles=[[[1,0],[2,0]]]"],
     r"env.scenario.obstacles\[0\] of layout 'open': has 2 vertices, a polygon needs at least 3"),
    (["env.scenario.obstacles=[[[1,-1],[1,1],[2,1],[2,-1]]]"],
     r"env.scenario.obstacles\[0\] of layout 'open': the vertices run clockwise"),
    ([f"env.scenario.obstacles=[{SQUARE},[[1,3],[2,4],[2,3],[1,4]]]"],
     r"env.scenario.obstacles\[1\] of layout 'open': edge 0 \(vertices 0-1\) and edge 2 "
     r"\(vertices 2-3\) cross or touch: the polygon must be simple"),
    (["env.scenario.obstacles=[[[1,0],[2,0],[2,0],[1,1]]]"], r"vertex 2 repeats vertex 1"),
    (["env.scenario.obstacles=[[[1,0],[2e4,0],[1,1]]]"],
     r"obstacles\[0\] of layout 'open': vertex 1 is more than 10 km from the origin"),
    (["env.scenario.obstacles=[[[-0.3,-0.3],[0.3,-0.3],[0.3,0.3],[-0.3,0.3]]]"],
     r"env.scenario.obstacles\[0\] of layout 'open': the robot's goal \(0, 0\) is inside a wall"),
    (["env.scenario.obstacles=[[[-3,-3],[3,-3],[3,-2.5],[-3,-2.5]],[[2.5,-2.5],[3,-2.5],[3,2.5],"
      "[2.5,2.5]],[[-3,2.5],[3,2.5],[3,3],[-3,3]],[[-3,-2.5],[-2.5,-2.5],[-2.5,2.5],[-3,2.5]]]"],
     r"env.scenario.obstacles\[0\], \[1\], \[2\], \[3\] of layout 'open': no robot start in the "
     r"start square .* can reach the goal"),
    (["env.scenario.layout=corridor", "env.scenario.obstacles=[[[-1,-2],[-0.8,-2],[-0.8,2],"
      "[-1,2]]]"],
     r"env.scenario.obstacles\[0\] of layout 'corridor': the robot's start area is cut off from "
     r"its goal area"),
    (["env.scenario.layout=corner", "env.scenario.obstacles=[[[-6,0],[-1,0],[-1,2.5],[-6,2.5]]]"],
     r"env.scenario.obstacles\[0\] of layout 'corner': the robot's start area is covered"),
])
def test_unplayable_scenarios_are_refused_naming_the_polygon(overrides, message):
    assert __import__("re").search(message, env_error(overrides)), env_error(overrides)


def test_the_command_line_refuses_a_bad_polygon_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env:\n  scenario:\n    obstacles: [[[1, -1], [1, 1], [2, 1], [2, -1]]]\n")
    r = run_cli("pas.evaluate", "--method", "gt-orca", "--config", str(bad), "--episodes", "2",
                "--out", str(tmp_path / "r.json"), "--no-is", "--quiet")
    assert r.returncode == 1
    assert r.stderr.strip().count("\n") == 0, r.stderr
    assert "env.scenario.obstacles[0] of layout 'open': the vertices run clockwise" in r.stderr


def test_a_wall_collision_is_a_collision_counted_apart():
    cfg = load_config(["configs/corridor.yaml"]).env
    env = CrowdVectorEnv(1, cfg, seed_base=1000, copy=True)
    try:
        state = env.env_state(0)
        assert state["layout"] == "corridor" and len(state["walls"]) == 4
        assert state["walls_seen"].shape == (4,) and state["walls_seen"].any()
        # Drive sideways at full speed: the corridor's side wall is at most 2 m away.
        walls = np.concatenate(state["walls"])
        direction = np.array([-(walls[1] - walls[0])[1], (walls[1] - walls[0])[0]])
        action = (2.0 * direction / np.linalg.norm(direction)).astype(np.float32)[None]
        for _ in range(40):
            _, reward, term, _, info = env.step(action)
            if term[0]:
                break
        assert term[0] and info["code"][0] == 2 and info["wall_collision"][0]
        assert reward[0] == cfg.scenario.collision_penalty
    finally:
        env.close()


def test_the_evaluation_counts_wall_collisions_apart(tmp_path):
    out = tmp_path / "r.json"
    r = run_cli("pas.evaluate", "--method", "obs-orca", "--config", "configs/corner.yaml",
                "--episodes", "4", "--num-envs", "2", "--no-is", "--quiet", "--out", str(out),
                "--episodes-csv", str(tmp_path / "e.csv"))
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert {"wall_collision_rate", "wall_collision_rate_se", "wall_collisions",
            "wall_collision_seeds"} <= set(res)
    with open(tmp_path / "e.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and all(row["wall_collision"] in ("0", "1") for row in rows)
    assert sum(int(row["wall_collision"]) for row in rows) == res["wall_collisions"]
    open_run = tmp_path / "open.json"
    r = run_cli("pas.evaluate", "--method", "gt-orca", "--episodes", "2", "--no-is", "--quiet",
                "--out", str(open_run))
    assert r.returncode == 0 and "wall_collision_rate" not in json.loads(open_run.read_text())


def test_render_draws_the_walls_of_a_wall_episode(tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    from pas.eval.render import record_episode, render_trajectory
    from pas.sim.orca_policy import OrcaPolicy
    cfg = load_config(["configs/corner.yaml"], ["method=gt-orca", "env.scenario.max_steps=6"])
    rec = record_episode(cfg, OrcaPolicy("gt-orca", cfg), 1000)
    assert len(rec.walls) == 4 and all(w.shape[1] == 2 for w in rec.walls)
    assert len(rec.walls_seen) == rec.steps + 1 and rec.waypoints.shape == (1, 2)
    png = tmp_path / "t.png"
    render_trajectory(rec, png)
    image = imageio.imread(png)[..., :3].reshape(-1, 3)
    # The walls' grey fill (#9a9a9a) covers a visible part of the picture.
    grey = np.all(np.abs(image.astype(int) - 0x9A) <= 2, axis=1)
    assert grey.mean() > 0.005
    no_walls = load_config([], ["method=gt-orca", "env.scenario.max_steps=6"])
    assert record_episode(no_walls, OrcaPolicy("gt-orca", no_walls), 1000).walls == []


def test_scenario_command_draws_a_look_at_the_layout(tmp_path):
    out = tmp_path / "corner.png"
    r = run_cli("pas.scenario", "--config", "configs/corner.yaml", "--seeds", "1000,1001",
                "--grids", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "layout corner: 4 walls" in r.stdout and out.stat().st_size > 10_000
    r = run_cli("pas.scenario", "--set", "env.scenario.obstacles=[[[0,0],[0,1],[1,1]]]", "--out",
                str(tmp_path / "x.png"))
    assert r.returncode == 1 and "run clockwise" in r.stderr
    assert not (tmp_path / "x.png").exists()


def _outcomes(path) -> dict:
    """seed -> (outcome, steps, wall_collision) of an episodes CSV (pas.evaluate --episodes-csv)."""
    with open(path) as fh:
        return {int(r["seed"]): (r["outcome"], r["steps"], r["wall_collision"])
                for r in csv.DictReader(fh)}


@pytest.mark.parametrize("scenario", ["corridor", "corner"])
@pytest.mark.parametrize("method", ["gt-orca", "obs-orca"])
def test_the_committed_wall_baselines_replay_exactly(scenario, method, tmp_path):
    """The first 40 test seeds of docs/results/walls give the committed outcome and length."""
    from pathlib import Path
    stem = Path(__file__).resolve().parents[1] / "docs" / "results" / "walls" / \
        f"{scenario}_{method.replace('-', '_')}"
    committed = _outcomes(f"{stem}_episodes.csv")
    r = run_cli("pas.evaluate", "--method", method, "--config", f"configs/{scenario}.yaml",
                "--episodes", "40", "--num-envs", "8", "--no-is", "--quiet",
                "--out", str(tmp_path / "r.json"), "--episodes-csv", str(tmp_path / "e.csv"))
    assert r.returncode == 0, r.stderr
    rows = _outcomes(tmp_path / "e.csv")
    assert rows == {s: committed[s] for s in range(1000, 1040)}


def test_the_shipped_policy_corridor_episodes_replay_exactly(tmp_path):
    """docs/results/walls/pas_vae_corridor_episodes.csv, the chain test's reference for its
    corridor episodes (tests/test_chain_episodes.py), is what the command in
    docs/results/walls/README.md gives."""
    pytest.importorskip("torch")
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    committed = _outcomes(root / "docs" / "results" / "walls" / "pas_vae_corridor_episodes.csv")
    r = run_cli("pas.evaluate", "--checkpoint", str(root / "docs" / "results" / "pas_vae"),
                "--config", str(root / "configs" / "corridor.yaml"), "--episodes", "20",
                "--num-envs", "20", "--threads", "1", "--no-is", "--quiet",
                "--out", str(tmp_path / "r.json"), "--episodes-csv", str(tmp_path / "e.csv"))
    assert r.returncode == 0, r.stderr
    rows = _outcomes(tmp_path / "e.csv")
    assert rows == committed
