"""model.shield: obs-orca, a safety layer between a policy and the robot (ours). The policy's
action is the preferred velocity of obs-orca's ORCA step and the robot is sent the velocity ORCA
chooses among the people it detects and the walls it sees. The collector stores the policy's own
sample (what PPO learns from) and steps the envs with the shielded one; evaluation shields the
same way; a unicycle, bad buffers and an export trained with walls are refused with a message;
the export names the shield in its metadata (tests/test_chain_episodes.py drives one through
the robot chain)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from pas.config import config_hash, config_to_dict, load_config

OBS_FE = Path(__file__).resolve().parents[1] / "configs" / "obs_fe.yaml"
TINY = ["model.latent_dim=16", "model.rnn_hidden=16", "model.rnn_input=16",
        "model.actor_hidden=16", "model.critic_hidden=[16,16]", "model.state_embed=8",
        "env.grid.size=50", "env.grid.resolution=0.2", "model.channels=[4,4,8,4]"]


def _cfg(*sets):
    return load_config([OBS_FE], [*TINY, "model.shield=obs-orca", *sets])


def test_obs_orcas_own_action_passes_and_a_rush_at_a_person_is_turned():
    from pas.sim.envs import CrowdVectorEnv

    cfg = _cfg()
    orca = config_to_dict(cfg.robot_orca)
    env = CrowdVectorEnv(6, cfg.env, seed_base=1000)
    obs, _ = env.reset(seed=1000)
    turned = 0
    for _ in range(30):
        a = env.orca_actions(False, orca)
        # obs-orca's velocity already keeps clear of what it sees: the shield leaves it
        np.testing.assert_allclose(env.orca_shield(a, orca), a, atol=1e-5)
        rush = -np.asarray(obs["state"][:, :2], np.float32)  # fast, towards the goal
        rush = 2.0 * rush / np.maximum(np.linalg.norm(rush, axis=1, keepdims=True), 1e-6)
        turned += int(np.sum(np.linalg.norm(env.orca_shield(rush, orca) - rush, axis=1) > 1e-4))
        obs, *_ = env.step(a)
    assert turned > 0


def test_a_policy_that_ignores_people_collides_less_inside_the_shield():
    """A goal-seeker at full speed that never looks at the crowd, with and without the shield,
    on the same seeds (perfect detector): the shield removes collisions with people it sees."""
    from pas.eval.episodes import run_episodes
    from pas.sim.envs import CrowdVectorEnv
    from pas import _core
    from pas.sim.orca_policy import make_shield

    cfg = _cfg()

    class Rush:
        has_decoder = False

        def __init__(self, shield):
            self.shield = shield

        def reset(self, num_envs):
            pass

        def act(self, env, obs, episode_start):
            g = -np.asarray(obs["state"][:, :2], np.float32)  # towards the goal
            a = np.ascontiguousarray(
                1.0 * g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-6), np.float32)
            return a if self.shield is None else self.shield(env, a)

        def decode(self, obs):
            return None

    collisions = []
    for shield in (None, make_shield(cfg)):
        env = CrowdVectorEnv(8, cfg.env, seed_base=1000)
        records, _ = run_episodes(env, Rush(shield), 32, 1000)
        collisions.append(sum(r.code == _core.INFO_COLLISION for r in records))
    assert collisions[0] >= 4, collisions   # the crowd must be in the way
    assert collisions[1] < collisions[0], collisions


def test_the_collector_stores_the_policys_sample_and_steps_the_envs_with_the_shielded_one():
    from pas.learn.models import build_model
    from pas.learn.rollout import RolloutCollector
    from pas.learn.train import new_storage
    from pas.sim.envs import CrowdVectorEnv

    cfg = _cfg("ppo.num_envs=3", "ppo.num_steps=6", "ppo.num_minibatches=1")
    orca = config_to_dict(cfg.robot_orca)
    torch.manual_seed(0)
    model = build_model(cfg)
    with torch.no_grad():
        model.action_mean.bias.fill_(0.8)
    col = RolloutCollector(cfg, torch.device("cpu"))
    storage = new_storage(cfg, model, torch.device("cpu"))
    mirror = CrowdVectorEnv(3, cfg.env, seed_base=cfg.train.train_seed_base, copy=False)
    mirror.reset(seed=cfg.train.train_seed_base)
    col.collect(model, storage)
    differs = 0
    for t in range(6):
        # the mirror, stepped with the shielded samples, stands where the collector's envs stood
        np.testing.assert_allclose(mirror._obs()["state"], storage.state[t].numpy(), atol=1e-6)
        sample = np.ascontiguousarray(storage.actions[t].numpy())
        sent = mirror.orca_shield(sample, orca)
        differs += int(np.abs(sent - sample).max() > 1e-4)
        mirror.step(sent)
    np.testing.assert_allclose(mirror._obs()["state"], np.asarray(col.obs["state"]), atol=1e-6)
    assert differs > 0


def test_evaluation_sends_the_shielded_action():
    from pas.learn.agent import AgentPolicy, build_agent
    from pas.sim.envs import CrowdVectorEnv

    cfg = _cfg()
    torch.manual_seed(0)
    agent = build_agent(cfg)
    with torch.no_grad():
        agent.model.action_mean.bias.fill_(1.5)
    env = CrowdVectorEnv(4, cfg.env, seed_base=1000)
    obs, _ = env.reset(seed=1000)
    shielded, plain = AgentPolicy(agent), AgentPolicy(agent)
    plain.shield = None
    start = np.ones(4, bool)
    for p in (shielded, plain):
        p.reset(4)
    raw = plain.act(env, obs, start)
    np.testing.assert_allclose(shielded.act(env, obs, start),
                               env.orca_shield(raw, config_to_dict(cfg.robot_orca)), atol=1e-6)


def test_a_unicycle_bad_actions_and_a_walls_export_are_refused(tmp_path):
    from pas.deploy import export as E
    from pas.learn.agent import build_agent
    from pas.sim.envs import CrowdVectorEnv
    from pas.sim.orca_policy import Shield

    uni = load_config([OBS_FE], [*TINY, "env.scenario.kinematics=unicycle",
                                 "env.scenario.robot_max_speed=0.5", "robot_orca.pref_speed=0.5"])
    with pytest.raises(ValueError, match="holonomic"):
        Shield(uni)
    env = CrowdVectorEnv(2, uni.env)
    env.reset(seed=1000)
    with pytest.raises(ValueError, match="unicycle"):
        env.orca_shield(np.zeros((2, 2), np.float32))
    cfg = _cfg()
    env = CrowdVectorEnv(2, cfg.env)
    env.reset(seed=1000)
    with pytest.raises(ValueError, match="shape"):
        env.core.orca_shield(np.zeros((3, 2), np.float32), {})
    with pytest.raises(TypeError, match="float32"):
        env.core.orca_shield(np.zeros((2, 2), np.float64), {})
    # exported with its shield named in the metadata (pas_driver then shields its commands)
    torch.manual_seed(0)
    meta = E.export_policy(build_agent(cfg), tmp_path / "policy.ts", parity_steps=4)
    assert meta["shield"] == "obs-orca" and "prior" not in meta
    assert E.read_metadata(tmp_path / "policy.ts")["shield"] == "obs-orca"
    with pytest.raises(E.ModelFileError, match="shield"):
        E.check_metadata(dict(meta, shield="gt-orca"))
    # pas.infer sends its velocity without the env's limits (the driver shields, then limits)
    from types import SimpleNamespace

    from pas.deploy.infer import PolicyRunner, action_to_command
    runner = PolicyRunner(tmp_path / "policy.ts")
    obs = SimpleNamespace(vx=0.0, vy=0.0, v=0.0)
    assert runner.command(np.array([1.9, -0.4]), obs) == (1.9, -0.4, 0.0, 0.0)
    assert runner.command(np.array([np.nan, 1.0]), obs) == (0.0, 0.0, 0.0, 0.0)
    assert action_to_command("holonomic", np.array([1.9, -0.4]), obs, runner.limits) != \
        (1.9, -0.4, 0.0, 0.0)   # the limits would have changed it
    # trained with walls it is refused: the driver's shield knows no walls
    walls = _cfg("env.scenario.layout=corridor")
    with pytest.raises(ValueError, match="shield and was trained with walls"):
        E.export_policy(build_agent(walls), tmp_path / "walls.ts", parity_steps=4)
    assert not (tmp_path / "walls.ts").exists()


def test_the_option_at_its_default_keeps_the_config_hash_and_bad_values_are_refused():
    base = load_config([], [])
    assert config_hash(base) == config_hash(load_config([], ["model.shield="]))
    # left out of the hash at its default, so every run made before the option keeps its hash
    # (tests/test_committed_results.py checks the committed exports' hashes)
    from pas.config.loader import HASH_OMITS_AT_DEFAULT
    assert "model.shield" in HASH_OMITS_AT_DEFAULT
    assert config_hash(base) != config_hash(load_config([], ["model.shield=obs-orca"]))
    with pytest.raises(Exception, match="shield"):
        load_config([], ["model.shield=gt-orca"])


def test_the_robots_share_of_the_avoidance_reaches_obs_orca_and_the_shield():
    """robot_orca.responsibility (RVO2: 0.5) is the share of each person's avoidance the robot's
    ORCA takes; 1 (people who do not see the robot) turns obs-orca and the shield further."""
    from pas.sim.envs import CrowdVectorEnv

    half = config_to_dict(_cfg().robot_orca)
    whole = config_to_dict(_cfg("robot_orca.responsibility=1").robot_orca)
    assert (half["responsibility"], whole["responsibility"]) == (0.5, 1.0)
    env = CrowdVectorEnv(6, _cfg().env, seed_base=1000)
    obs, _ = env.reset(seed=1000)
    differ = 0
    for _ in range(30):
        a = env.orca_actions(False, half)
        b = env.orca_actions(False, whole)
        rush = -np.asarray(obs["state"][:, :2], np.float32)
        differ += int(np.sum(np.linalg.norm(a - b, axis=1) > 1e-4))
        differ += int(np.sum(np.linalg.norm(env.orca_shield(rush, half)
                                            - env.orca_shield(rush, whole), axis=1) > 1e-4))
        obs, *_ = env.step(a)
    assert differ > 0
    with pytest.raises(ValueError, match="robot_orca.responsibility"):
        env.orca_actions(False, {**half, "responsibility": 1.5})
    for bad in ("1.5", "-0.1"):
        with pytest.raises(Exception, match="responsibility"):
            load_config([], [f"robot_orca.responsibility={bad}"])
