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

PAS_CHAIN_EPISODES=N plays seeds 1000..1000+N-1 (default 2, about 50 s here). A length may differ
from the core's by STEP_TOL steps in every test of this file.

The Turtlebot: TURTLEBOT (docs/results/pas_vae_turtlebot, the policy launch/turtlebot2i.launch
takes; a run folder whose episodes.csv is ``python -m pas.evaluate --checkpoint
docs/results/pas_vae_turtlebot --episodes 500``) is exported here and played with
``kinematics:=unicycle config:=<its config.yaml>``: the fake robot plays the scenario the policy
was trained and evaluated in (4 humans of 0.3 m at 0.5 m/s, the robot at 0.5 m/s; the time step
and the base's limits are sim.launch's, 0.25 s with core_timing and dv 0.1 m/s, dtheta 0.25 rad
per step, the env's own), and the driver builds the grid of the model's metadata, heading-aligned
for a policy trained so. This chain replays the core: the driver paints each person with
person_radius 0.3 m, every Turtlebot human's own radius, so its grids are the core's
(tests/test_obs_parity.py); the fake robot steps the core env with the commands, and pas.infer
applies the env's limits. Paths still part in some episodes from rounding that grows (the
exported TorchScript module against the eager policy, the heading through a quaternion): of the
shipped policy's seeds 1000, 1001, 1003, 1005 and 1006, four kept the core's path to the trace's
six digits and ended at the core's step; 1003 parted by 1 mm at step 33 and by 0.14 m at its end,
a success one step early (56 steps, the core 57). The seeds played are therefore those whose end
such a parting cannot change, taken from the CSV by rule (``robust_seeds``), not by number, so
that a new policy in the folder needs no edit here: the first success whose closest approach to
anyone (min_gap_m) is at least CLEARANCE, 0.15 m (more than the largest parting seen), and the
shortest collision (the least time to part, as in the corridor below). Each must end as in the
CSV, within STEP_TOL steps. For the shipped policy they are seed 1000 (success in 60 steps, 0.18
m of clearance) and 1302 (collision at step 34), both at the core's step, in about 40 s here. An
untrained policy of the next design (model.prior obs-orca on heading-aligned grids, the state in
the robot's frame, squashed actions; evaluated on the same 500 seeds: 97.8 % success) played with
PAS_TURTLEBOT_POLICY=DIR ended seeds 1000 (success, 56 steps) and 1358 (collision, step 42) at
the core's step too.

A policy that corrects obs-orca (``model.prior: obs-orca``): untrained, its mean policy is
obs-orca itself, so exported (its prior is the fourth input of the TorchScript module) and driven
through the chain it must do what obs-orca does: the driver computes obs-orca's action from its
tracked detections with every observation (observation_t.obs_orca_action), pas.infer passes it
to the policy, and the robot reaches the goal in most of PRIOR_EPISODES test episodes, the
outcomes compared with the core's obs-orca on the same seeds (the driver paints every person
with person_radius 0.35 m where the core knows each one's 0.3 to 0.4 m, so a path can part;
here all four end as the core's, at the same step: success in 44, 82 and 41 steps, the
collision of seed 1001 at step 18).

A policy inside the obs-orca shield (``model.shield: obs-orca``): pas.infer sends its velocity as
it is and pas_driver shields it (ObsOrca::shield: the velocity obs-orca's ORCA step chooses with
it as its preferred velocity, in the state of the observation it answers, then the env's
limits). An untrained prior policy pushed by a constant (0.5, 0.5) m/s, so that the shield turns
it, played in a scenario whose humans all have the driver's person_radius (0.35 m): here all
four episodes end as the shielded core's, at the same step (successes in 28 to 183 steps), where
the same policy without the shield collides in three of them.

Walls: ``sim.launch config:=configs/corridor.yaml`` (or ``corner.yaml``) makes the fake robot
play that wall scenario (docs/walls.md, "On the robot"), whose wall returns the driver paints
into the grid as the core does. WALL_POLICY drives each scenario's test episodes, and the
chain's outcome, its length and whether the collision was with a wall are compared with the
core's evaluation of that policy on the same seeds, docs/results/walls/<policy>_<scenario>_
episodes.csv, written by

    python -m pas.evaluate --checkpoint docs/results/pas_vae --config configs/corridor.yaml \
        --episodes 20 --num-envs 20 --threads 1 --no-is --out docs/results/walls/pas_vae_corridor.json \
        --episodes-csv docs/results/walls/pas_vae_corridor_episodes.csv

and the same with corner (docs/results/walls/README.md). The seeds played are the CSV's first
success and its shortest wall collision, so that a new wall policy is one constant: WALL_POLICY,
with its CSVs made the same way. The shortest, because the two paths part from the first step
on: the driver paints every person with person_radius (0.35 m), the core each with its own (0.3
to 0.4 m), and the learned policy answers the few cells of difference (seed 1000 of the
corridor: 3 cells of one person's rim in the first grid; the core's robot touches a wall at step
15, the chain's passes 0.12 m from it and meets a person at step 21). With the shipped policy
(trained in the open), seed 1017 of the corridor succeeds in 40 steps and seed 1018 hits a wall
at step 3 in both; in the corner it succeeds in none of 20 episodes, and seed 1008 hits a wall
at step 3 in both.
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
STEP_TOL = 3  # [steps] a chain episode's length against the core's (the module docstring)
PRIOR_EPISODES = 4  # seeds 1000..1003: the core's obs-orca reaches the goal in 3 of them
MAX_STEPS, ROBOT_RADIUS = 200, 0.3  # the paper scenario (SPEC section 2)
WALL_POLICY = SHIPPED  # the policy that drives the wall episodes (a run folder)
WALL_SCENARIOS = {"corridor": 4, "corner": 4}  # scenario (configs/<name>.yaml) -> its walls


def wall_episodes(scenario: str) -> Path:
    """The core's evaluation of WALL_POLICY in a wall scenario (the module docstring)."""
    return ROOT / "docs" / "results" / "walls" / f"{WALL_POLICY.name}_{scenario}_episodes.csv"
# The shipped Turtlebot policy (a run folder with its episodes.csv); PAS_TURTLEBOT_POLICY=DIR
# plays another one, e.g. a candidate before it replaces it.
TURTLEBOT = Path(os.environ.get("PAS_TURTLEBOT_POLICY",
                                ROOT / "docs" / "results" / "pas_vae_turtlebot"))
CLEARANCE = 0.15  # [m] the least gap to everyone of a Turtlebot success that is played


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


def play(seed: int, model: Path, env: dict, tmp: Path, config: Path | None = None,
         kinematics: str = "holonomic") -> tuple[str, int]:
    trace = tmp / f"trace{seed}.csv"
    launch = subprocess.Popen(
        ["roslaunch", str(ROOT / "launch" / "sim.launch"), f"model:={model}",
         f"kinematics:={kinematics}", f"seed:={seed}", "core_timing:=true", f"trace:={trace}",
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


def play_seeds(seeds, model: Path, tmp: Path, config: Path | None = None,
               kinematics: str = "holonomic") -> dict:
    """seed -> (outcome, steps) of each seed played through the chain, under one roscore."""
    ros_port = free_port()
    env = chain_env(tmp, ros_port)
    roscore = start_roscore(ros_port, env)
    try:
        return {seed: play(seed, model, env, tmp, config, kinematics) for seed in seeds}
    finally:
        _stop_group(roscore)


def test_chain_plays_the_core_episodes(tmp_path):
    model = export(SHIPPED, tmp_path / "pas_vae.ts")
    core = core_episodes(SHIPPED / "episodes.csv")
    chain = play_seeds(range(1000, 1000 + EPISODES), model, tmp_path)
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
    assert all(abs(chain[s][1] - core[s][1]) <= STEP_TOL for s in both), "\n".join(rows)


@pytest.mark.parametrize("scenario", sorted(WALL_SCENARIOS))
def test_chain_plays_a_wall_episode(tmp_path, scenario):
    """A wall scenario through the chain: the fake robot's walls stop its laser, the driver paints
    their returns, and the episode ends as the core's evaluation of WALL_POLICY ended it."""
    episodes = wall_episodes(scenario)
    core = core_episodes(episodes)
    # The first success and the shortest wall collision (the least time for the two paths to
    # part before the wall).
    seeds = [min((core[s][1] if kind == "wall collision" else 0, s) for s in core
                 if core[s][0] == kind)[1]
             for kind in ("success", "wall collision") if any(v[0] == kind for v in core.values())]
    assert seeds, f"{episodes}: no success and no wall collision to play"
    model = export(WALL_POLICY, tmp_path / "wall_policy.ts")
    chain = play_seeds(seeds, model, tmp_path, ROOT / "configs" / f"{scenario}.yaml")
    rows = [f"seed {s}: chain {chain[s][0]} in {chain[s][1]} steps, core {core[s][0]} in "
            f"{core[s][1]} steps" for s in chain]
    print("\n".join(rows))
    log = (tmp_path / f"launch{seeds[0]}.log").read_text()
    assert f"layout {scenario} with {WALL_SCENARIOS[scenario]} walls" in log, log[-3000:]
    # The same episode, ended the same way at about the same step (the gate's limits differ
    # slightly from the core's, test_chain_plays_the_core_episodes).
    assert all(chain[s][0] == core[s][0] for s in chain), "\n".join(rows)
    assert all(abs(chain[s][1] - core[s][1]) <= STEP_TOL for s in chain), "\n".join(rows)


def robust_seeds(path: Path) -> list[int]:
    """The seeds of an episodes CSV of python -m pas.evaluate whose ends a small parting of the
    paths cannot change: its first success that kept CLEARANCE (min_gap_m) from everyone, and its
    shortest collision (the least time to part), each where the CSV has one."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    wide = [int(r["seed"]) for r in rows
            if r["outcome"] == "success" and float(r["min_gap_m"]) >= CLEARANCE]
    collisions = sorted((int(r["steps"]), int(r["seed"])) for r in rows
                        if r["outcome"] == "collision")
    return wide[:1] + [seed for _, seed in collisions[:1]]


def test_chain_plays_the_turtlebot_episodes(tmp_path):
    """The Turtlebot policy through the chain, unicycle, in the scenario of its own config (the
    fake robot plays config.yaml's env.scenario; the driver builds the grid of the model's
    metadata, heading-aligned or not): each played seed ends as in its episodes.csv."""
    from pas.config import load_config

    cfg = load_config([TURTLEBOT / "config.yaml"])
    sc, grid = cfg.env.scenario, cfg.env.grid
    assert sc.kinematics == "unicycle", f"{TURTLEBOT}: a {sc.kinematics} policy"
    core = core_episodes(TURTLEBOT / "episodes.csv")
    seeds = robust_seeds(TURTLEBOT / "episodes.csv")
    assert seeds and core[seeds[0]][0] == "success", \
        f"{TURTLEBOT / 'episodes.csv'}: no success with {CLEARANCE} m of clearance to play"
    model = export(TURTLEBOT, tmp_path / "turtlebot.ts")
    chain = play_seeds(seeds, model, tmp_path, TURTLEBOT / "config.yaml", sc.kinematics)
    rows = [f"seed {s}: chain {chain[s][0]} in {chain[s][1]} steps, core {core[s][0]} in "
            f"{core[s][1]} steps" for s in chain]
    print("\n".join(rows))
    log = (tmp_path / f"launch{seeds[0]}.log").read_text()
    assert f"{sc.num_humans} humans, unicycle" in log, log[-3000:]
    axes = "the robot's (heading-aligned)" if grid.heading_aligned else "the map's"
    assert (f"grid {cfg.env.obs_frames} x {grid.size} x {grid.size} at {grid.resolution:g} m in "
            f"{axes} axes") in log, log[-3000:]
    assert all(chain[s][0] == core[s][0] for s in chain), "\n".join(rows)
    assert all(abs(chain[s][1] - core[s][1]) <= STEP_TOL for s in chain), "\n".join(rows)


def core_orca_episodes(cfg, seeds) -> dict:
    """seed -> (outcome, steps) of the core's obs-orca (the untrained prior policy's mean)."""
    from pas.eval.episodes import run_episodes
    from pas.sim.envs import CrowdVectorEnv
    from pas.sim.orca_policy import OrcaPolicy

    names = {1: "success", 2: "collision", 3: "timeout"}
    env = CrowdVectorEnv(1, cfg.env, seed_base=seeds[0])
    records, _ = run_episodes(env, OrcaPolicy("obs-orca", cfg), len(seeds), seeds[0])
    return {r.seed: (names[r.code], r.steps) for r in records}


def test_chain_drives_an_untrained_policy_that_corrects_obs_orca(tmp_path):
    import torch

    from pas.config import load_config
    from pas.deploy.export import export_policy
    from pas.learn.agent import build_agent

    cfg = load_config([ROOT / "configs" / "obs_fe.yaml"], [
        "model.prior=obs-orca", "model.latent_dim=16", "model.rnn_hidden=16",
        "model.rnn_input=16", "model.actor_hidden=16", "model.critic_hidden=[16,16]",
        "model.state_embed=8", "env.grid.size=50", "env.grid.resolution=0.2",
        "model.channels=[4,4,8,4]"])
    torch.manual_seed(0)
    model = tmp_path / "prior.ts"
    meta = export_policy(build_agent(cfg), model, parity_steps=8)
    assert meta["prior"] == "obs-orca"
    seeds = list(range(1000, 1000 + PRIOR_EPISODES))
    core = core_orca_episodes(cfg, seeds)
    chain = play_seeds(seeds, model, tmp_path)
    rows = [f"seed {s}: chain {chain[s][0]} in {chain[s][1]} steps, core obs-orca {core[s][0]} "
            f"in {core[s][1]} steps" for s in seeds]
    print("\n".join(rows))
    log = (tmp_path / f"launch{seeds[0]}.log").read_text()
    assert "from the model, the policy's prior" in log, log[-3000:]
    successes = sum(chain[s][0] == "success" for s in seeds)
    assert successes >= PRIOR_EPISODES - 1, "\n".join(rows)
    assert sum(chain[s][0] == core[s][0] for s in seeds) >= PRIOR_EPISODES - 1, "\n".join(rows)
    # Here every episode ends as the core's, at the same step.
    both = [s for s in seeds if chain[s][0] == core[s][0] == "success"]
    assert all(abs(chain[s][1] - core[s][1]) <= STEP_TOL for s in both), "\n".join(rows)


def test_chain_shields_a_policy_as_the_core_does(tmp_path):
    """A policy inside the obs-orca shield (``model.shield``) through the chain: pas.infer sends
    its velocity as it is, pas_driver replaces it with the velocity obs-orca's ORCA step chooses
    with it as the preferred velocity and applies the env's limits (ObsOrca::shield), and each
    episode ends as the core's evaluation of the same policy. The policy corrects obs-orca with
    a constant push of (0.5, 0.5) m/s, so the shield has work to do; humans of the driver's
    person_radius (0.35 m) in the fake robot's scenario, so that the driver's grids and obs-orca
    are the core's."""
    import torch
    import yaml

    from pas.config import load_config
    from pas.deploy.export import export_policy
    from pas.eval.episodes import run_episodes
    from pas.learn.agent import AgentPolicy, build_agent
    from pas.sim.envs import CrowdVectorEnv

    radius = ["env.scenario.human_radius_min=0.35", "env.scenario.human_radius_max=0.35"]
    cfg = load_config([ROOT / "configs" / "obs_fe.yaml"], [
        "model.prior=obs-orca", "model.shield=obs-orca", "model.latent_dim=16",
        "model.rnn_hidden=16", "model.rnn_input=16", "model.actor_hidden=16",
        "model.critic_hidden=[16,16]", "model.state_embed=8", "env.grid.size=50",
        "env.grid.resolution=0.2", "model.channels=[4,4,8,4]", *radius])
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"env": {"scenario": {
        "human_radius_min": 0.35, "human_radius_max": 0.35}}}))
    torch.manual_seed(0)
    agent = build_agent(cfg)
    with torch.no_grad():
        agent.model.action_mean.bias.fill_(0.5)
    model = tmp_path / "shield.ts"
    meta = export_policy(agent, model, parity_steps=8)
    assert meta["shield"] == "obs-orca"
    seeds = list(range(1000, 1000 + PRIOR_EPISODES))
    names = {1: "success", 2: "collision", 3: "timeout"}
    core = {}
    for policy in ("shielded", "unshielded"):
        p = AgentPolicy(agent)
        if policy == "unshielded":
            p.shield = None
        records, _ = run_episodes(CrowdVectorEnv(1, cfg.env, seed_base=seeds[0]), p,
                                  len(seeds), seeds[0])
        core[policy] = {r.seed: (names[r.code], r.steps) for r in records}
    chain = play_seeds(seeds, model, tmp_path, scenario)
    rows = [f"seed {s}: chain {chain[s][0]} in {chain[s][1]} steps, core {core['shielded'][s][0]} "
            f"in {core['shielded'][s][1]} steps (unshielded {core['unshielded'][s][0]} in "
            f"{core['unshielded'][s][1]})" for s in seeds]
    print("\n".join(rows))
    log = (tmp_path / f"launch{seeds[0]}.log").read_text()
    assert "through the model's obs-orca shield" in log, log[-3000:]
    # the shield matters in these episodes ...
    assert core["shielded"] != core["unshielded"], "\n".join(rows)
    # ... and the chain ends them as the shielded core does
    assert all(chain[s][0] == core["shielded"][s][0] for s in seeds), "\n".join(rows)
    assert all(abs(chain[s][1] - core["shielded"][s][1]) <= STEP_TOL for s in seeds), \
        "\n".join(rows)
