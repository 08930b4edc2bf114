"""The robot state in the robot's own frame (``model.state_frame: robot``, models/state.py):
the rotation against hand-made cases, no jump where the heading wraps, and the export carrying
it (the driver and pas.infer keep giving the world-frame state)."""

from __future__ import annotations

import math

import pytest
import torch

from pas.config import ConfigError, load_config
from pas.learn.agent import build_agent
from pas.learn.models import RecurrentActorCritic, build_model
from pas.learn.models.state import RobotFrame

from test_action_squash import TINY, UNICYCLE


def _cfg(*sets):
    return load_config([], [*TINY, *UNICYCLE, "model.state_frame=robot", *sets])


def test_goal_ahead_and_driving_forward_read_the_same_whatever_the_heading():
    frame = RobotFrame()
    for th in (0.0, 0.7, math.pi / 2, -2.5, math.pi):
        c, s = math.cos(th), math.sin(th)
        # The goal 5 m ahead (robot - goal = -5 along the heading), driving at 0.3 m/s.
        state = torch.tensor([[-5 * c, -5 * s, 0.3 * c, 0.3 * s, th, 0.3, 0.1]])
        out = frame(state)[0]
        expect = torch.tensor([-5.0, 0.0, 0.3, 0.0, c, s, 0.3, 0.1])
        assert torch.allclose(out, expect, atol=1e-5), th


def test_a_goal_on_the_left_is_at_positive_y():
    # Facing +x with the goal at +y of the robot: robot - goal = (0, -2).
    out = RobotFrame()(torch.tensor([[0.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0]]))[0]
    assert torch.allclose(out[:2], torch.tensor([0.0, -2.0]))
    # The same scene turned by 90 degrees: facing +y, the goal at -x of the robot.
    out = RobotFrame()(torch.tensor([[2.0, 0.0, 0.0, 0.0, math.pi / 2, 0.0, 0.0]]))[0]
    assert torch.allclose(out[:2], torch.tensor([0.0, -2.0]), atol=1e-6)


def test_no_jump_where_the_heading_wraps():
    eps = 1e-4
    a = torch.tensor([[1.0, 2.0, 0.1, -0.2, math.pi - eps, 0.2, 0.0]])
    b = a.clone()
    b[0, 4] = -math.pi + eps
    assert (RobotFrame()(a) - RobotFrame()(b)).abs().max() < 1e-3
    assert (a - b).abs().max() > 6  # the raw state jumps by 2 pi


def test_sequences_and_batches_give_the_same_values():
    x = torch.randn(5, 3, 7)
    assert torch.allclose(RobotFrame()(x).reshape(15, 8), RobotFrame()(x.reshape(15, 7)))


def test_the_model_reads_eight_values_and_world_stays_as_before():
    model = build_model(_cfg())
    assert isinstance(model.state_frame, RobotFrame)
    assert model.state_embed.in_features == 8 and model.state_dim == 7
    world = build_model(load_config([], [*TINY, *UNICYCLE]))
    assert world.state_embed.in_features == 7
    assert isinstance(world.state_frame, torch.nn.Identity)
    assert not [k for k in world.state_dict() if k.startswith("state_frame")]  # old checkpoints


def test_holonomic_refuses_the_robot_frame():
    with pytest.raises(ConfigError, match="model.state_frame"):
        build_model(load_config([], [*TINY, "model.state_frame=robot"]))


def test_the_export_carries_the_frame_with_parity(tmp_path):
    from pas.deploy import export as E
    from test_export import eager_vs_scripted

    torch.manual_seed(5)
    agent = build_agent(_cfg("env.grid.size=50", "env.grid.resolution=0.2",
                             "model.channels=[4,4,8,4]", "model.action_dist=squashed"))
    out = tmp_path / "policy.ts"
    meta = E.export_policy(agent, out, parity_steps=12)
    assert meta["parity"]["max_abs_diff"] <= E.PARITY_TOL
    assert meta["config"]["model"]["state_frame"] == "robot"
    scripted = torch.jit.load(str(out))
    records = E.record_observations(agent.config, agent, steps=12, seed=3)
    d_act, d_hid, _ = eager_vs_scripted(agent, scripted, records)
    assert d_act <= E.PARITY_TOL and d_hid <= E.PARITY_TOL
    assert isinstance(agent.model, RecurrentActorCritic)
