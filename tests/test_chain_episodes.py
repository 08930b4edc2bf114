"""Test episodes of the core env played through the whole ROS chain (an end-to-end test).

``launch/sim.launch core_timing:=true seed:=S`` makes the fake robot play the core env's test
episode S: the same start, goal and humans (the fake robot is the core's CrowdEnv, reset with S),
stepped at the core's 0.25 s with one scan per step, the world held until the first command.
Humans do not see the robot, so their paths are the core's whatever the robot does. The shipped
learned policy (docs/results/pas_vae, exported here) then drives through roscore, pas_driver,
the tcpq hub and pas.infer, and each episode's outcome is judged from the fake robot's trace as
the core judges it (collision: a surface gap < 0 after a step; success: within 0.3 m of the goal;
timeout after 200 steps), then compared with the committed evaluation of the same seeds
(docs/results/pas_vae/episodes.csv, written by ``python -m pas.evaluate --checkpoint
docs/results/pas_vae --episodes 500``). The robot's own path can differ slightly: the driver's
gate limits a command's speed before its acceleration, the core limits the velocity change first.

PAS_CHAIN_EPISODES=N plays seeds 1000..1000+N-1 (default 2, about 50 s here).

Walls: ``sim.launch config:=configs/corridor.yaml`` makes the fake robot play the corridor
(docs/walls.md, "On the robot"), whose wall returns the driver paints into the grid as the core
does. No policy trained with walls exists yet: WALL_POLICY, the shipped policy (trained in the
open), drives the corridor's test episodes, and the chain's outcome, its length and whether the
collision was with a wall are compared with the core's evaluation of that policy on the same
seeds, docs/results/walls/<policy>_corridor_episodes.csv, written by

    python -m pas.evaluate --checkpoint docs/results/pas_vae --config configs/corridor.yaml \
        --episodes 20 --num-envs 20 --threads 1 --no-is --out docs/results/walls/pas_vae_corridor.json \
        --episodes-csv docs/results/walls/pas_vae_corridor_episodes.csv

(docs/results/walls/README.md). The seeds played are the CSV's first success and its shortest
wall collision, so that a wall policy is one constant: WALL_POLICY, with its CSV made the same
way. The shortest, because the two paths part from the first step on: the driver paints every
person with person_radius (0.35 m), the core each with its own (0.3 to 0.4 m), and the learned
policy answers the few cells of difference (seed 1000: 3 cells of one person's rim in the first
grid; the core's robot touches a wall at step 15, the chain's passes 0.12 m from it and meets a
person at step 21). Seed 1017 succeeds in 40 steps and seed 1018 hits a wall at step 3 in both.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_build import ros_package_dir

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "docs" / "results" / "pas_vae"
PKG = ros_package_dir()
if PKG is None or shutil.which("roscore") is None or shutil.which("roslaunch") is None:
    pytest.skip("needs roscore/roslaunch and the CMake build of pas_driver (build*/ros/pas_ros)",
                allow_module_level=True)
pytest.importorskip("lcm")
pytest.importorskip("torch")

from pas.deploy.lcm_tools import free_port  # noqa: E402
from test_ros_chain import _read_trace, _stop_group, start_roscore  # noqa: E402

EPISODES = int(os.environ.get("PAS_CHAIN_EPISODES", "2"))
MAX_STEPS, ROBOT_RADIUS = 200, 0.3  # the paper scenario (SPEC section 2)
WALL_POLICY = SHIPPED  # the policy that drives the wall episodes (a run folder)
WALL_CONFIG = ROOT / "configs" / "corridor.yaml"
WALL_EPISODES = ROOT / "docs" / "results" / "walls" / f"{WALL_POLICY.name}_corridor_episodes.csv"


def outcome(rows: list[dict]) -> tuple[str, int] | None:
    """(outcome, steps) as the core env would end the episode, or None while it runs; a
    collision with a wall (and no person) is "wall collision"."""
    for k, r in enumerate(rows, 1):
        if r["min_gap"] < 0:
            return "collision", k
        if r.get("wall_contacts", 0) > 0:
            return "wall collision", k
        if r["goal_dist"] < ROBOT_RADIUS:
            return "success", k
    return ("timeout", MAX_STEPS) if len(rows) >= MAX_STEPS else None


def export(policy: Path, out: Path) -> Path:
    subprocess.run([sys.executable, "-m", "pas.export", "--checkpoint", str(policy), "--out",
                    str(out), "--parity-steps", "8"], check=True, capture_output=True,
                   env=dict(os.environ, PYTHONPATH=str(ROOT / "python")), timeout=120)
    return out


def chain_env(tmp: Path, ros_port: int) -> dict:
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{ros_port}", ROS_IP="127.0.0.1",
               ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(tmp / "ros_home"),
               ROS_PACKAGE_PATH=f"{PKG.parent}:{os.environ.get('ROS_PACKAGE_PATH', '/usr/share')}")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (env.get("PYTHONPATH"), str(ROOT / "python"))
                                        if p)
    return env


def core_episodes(path: Path) -> dict:
    """seed -> (outcome, steps) of an episodes CSV of python -m pas.evaluate, a wall's collision
    as "wall collision"."""
    with open(path) as f:
        return {int(r["seed"]): ("wall collision" if r.get("wall_collision") == "1"
                                 else r["outcome"], int(r["steps"])) for r in csv.DictReader(f)}


def play(seed: int, model: Path, env: dict, tmp: Path, config: Path | None = None
         ) -> tuple[str, int]:
    trace = tmp / f"trace{seed}.csv"
    launch = subprocess.Popen(
        ["roslaunch", str(ROOT / "launch" / "sim.launch"), f"model:={model}",
         "kinematics:=holonomic", f"seed:={seed}", "core_timing:=true", f"trace:={trace}",
         f"lcm_port:={free_port()}", *([f"config:={config}"] if config else [])],
        env=env, stdout=open(tmp / f"launch{seed}.log", "w"), stderr=subprocess.STDOUT,
        start_new_session=True)
    try:
        end = time.monotonic() + 40 + MAX_STEPS * 0.25
        while time.monotonic() < end:
            assert launch.poll() is None, (tmp / f"launch{seed}.log").read_text()[-3000:]
            result = outcome(_read_trace(trace))
            if result:
                return result
            time.sleep(0.25)
        raise AssertionError(f"seed {seed}: no outcome; {(tmp / f'launch{seed}.log').read_text()[-3000:]}")
    finally:
        _stop_group(launch)


def test_chain_plays_the_core_episodes(tmp_path):
    model = export(SHIPPED, tmp_path / "pas_vae.ts")
    ros_port = free_port()
    env = chain_env(tmp_path, ros_port)
    core = core_episodes(SHIPPED / "episodes.csv")
    roscore = start_roscore(ros_port, env)
    chain = {}
    try:
        for seed in range(1000, 1000 + EPISODES):
            chain[seed] = play(seed, model, env, tmp_path)
    finally:
        _stop_group(roscore)
    rows = [f"seed {s}: chain {chain[s][0]} in {chain[s][1]} steps, core {core[s][0]} in "
            f"{core[s][1]} steps" for s in chain]
    print("\n".join(rows))
    rate = {name: sum(v[0] == "success" for v in d.values()) / len(chain)
            for name, d in (("chain", chain), ("core", {s: core[s] for s in chain}))}
    print(f"success rate over {len(chain)} episodes: chain {rate['chain']:.2f}, "
          f"core {rate['core']:.2f}")
    assert len(chain) == EPISODES
    # The same episode: where both reach the goal, they take about as long (seed 1000: 69 steps
    # in both here). Outcomes can differ where the robot grazes a human (seed 1001: the core's
    # robot collides at step 55, the chain's passes and arrives at step 77).
    both = [s for s in chain if chain[s][0] == core[s][0] == "success"]
    assert both, "\n".join(rows)
    assert all(abs(chain[s][1] - core[s][1]) <= 3 for s in both), "\n".join(rows)


def test_chain_plays_a_corridor_episode(tmp_path):
    """The corridor through the chain: the fake robot's walls stop its laser, the driver paints
    their returns, and the episode ends as the core's evaluation of WALL_POLICY ended it."""
    core = core_episodes(WALL_EPISODES)
    # The first success and the shortest wall collision (the least time for the two paths to
    # part before the wall).
    seeds = [min((core[s][1] if kind == "wall collision" else 0, s) for s in core
                 if core[s][0] == kind)[1]
             for kind in ("success", "wall collision") if any(v[0] == kind for v in core.values())]
    assert seeds, f"{WALL_EPISODES}: no success and no wall collision to play"
    model = export(WALL_POLICY, tmp_path / "wall_policy.ts")
    ros_port = free_port()
    env = chain_env(tmp_path, ros_port)
    roscore = start_roscore(ros_port, env)
    chain = {}
    try:
        for seed in seeds:
            chain[seed] = play(seed, model, env, tmp_path, WALL_CONFIG)
    finally:
        _stop_group(roscore)
    rows = [f"seed {s}: chain {chain[s][0]} in {chain[s][1]} steps, core {core[s][0]} in "
            f"{core[s][1]} steps" for s in chain]
    print("\n".join(rows))
    log = (tmp_path / f"launch{seeds[0]}.log").read_text()
    assert "layout corridor with 4 walls" in log, log[-3000:]
    # The same episode, ended the same way at about the same step (the gate's limits differ
    # slightly from the core's, test_chain_plays_the_core_episodes).
    assert all(chain[s][0] == core[s][0] for s in chain), "\n".join(rows)
    assert all(abs(chain[s][1] - core[s][1]) <= 3 for s in chain), "\n".join(rows)
