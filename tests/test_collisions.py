"""pas.collisions: the categories of a collision on constructed episodes (unit tests), and the
command on a few real test seeds (a smoke test of the command line)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pas.eval.collisions import classify
from pas.eval.render import EpisodeRecord

ROOT = Path(__file__).resolve().parents[1]


def _episode(robot, robot_vel, heading, person, person_vel, status):
    """Two frames: t = 0 (before the contact) and t = 1 (the contact), one person of 0.3 m."""
    rec = EpisodeRecord(seed=1, method="pas-vae", time_step=0.25, robot_radius=0.3, fov_radius=3.0,
                        grid_extent=5.0, goal=np.array([5.0, 0.0]), outcome="collision")
    for t in range(2):
        rec.robot.append(np.asarray(robot[t], float))
        rec.robot_vel.append(np.asarray(robot_vel, float))
        rec.heading.append(heading[t])
        rec.humans.append(np.array([[*person[t], *person_vel, 0.3]], float))
        rec.status.append(np.array([status[t]]))
    return rec


def test_a_person_walking_head_on_into_a_slow_robot():
    rec = _episode(robot=[(0, 0), (0.02, 0)], robot_vel=(0.08, 0), heading=[0.0, 0.0],
                   person=[(0.8, 0.0), (0.6, 0.0)], person_vel=(-0.5, 0.0), status=[0, 0])
    c = classify(rec, unicycle=True, max_dtheta=0.25)
    assert (c["bearing"], c["approach"], c["closer"], c["seen"], c["robot"]) == (
        "front", "head-on", "person", "now", "driving")
    assert c["first_seen_step"] == 0


def test_a_turning_robot_hit_from_the_side_by_a_person_it_lost_sight_of():
    rec = _episode(robot=[(0, 0), (0.05, 0)], robot_vel=(0.2, 0), heading=[0.0, 0.2],
                   person=[(0.0, 0.9), (0.0, 0.6)], person_vel=(0.0, -0.5), status=[1, 2])
    c = classify(rec, unicycle=True, max_dtheta=0.25)
    assert (c["bearing"], c["approach"], c["closer"], c["seen"], c["robot"]) == (
        "side", "crossing", "person", "within 1 s", "turning")
    assert c["bearing_deg"] == pytest.approx(90.0)


def test_a_reversing_robot_backing_into_a_standing_person_it_never_saw():
    rec = _episode(robot=[(0, 0), (-0.05, 0)], robot_vel=(-0.2, 0), heading=[0.0, 0.0],
                   person=[(-0.7, 0.0), (-0.7, 0.0)], person_vel=(0.0, 0.0), status=[2, 2])
    c = classify(rec, unicycle=True, max_dtheta=0.25)
    assert (c["bearing"], c["approach"], c["closer"], c["seen"], c["robot"]) == (
        "rear", "standing", "robot", "never", "reversing")
    assert c["first_seen_step"] == -1 and math.isclose(c["robot_closing"], 0.2)


def test_command_on_a_few_test_seeds(tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "coll"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    r = subprocess.run([sys.executable, "-m", "pas.collisions", "--checkpoint",
                        str(ROOT / "docs" / "results" / "pas_vae_turtlebot"), "--config",
                        str(ROOT / "configs" / "turtlebot.yaml"), "--episodes", "6", "--render", "1",
                        "--out", str(out)], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 6
    assert sum(summary["outcomes"]["policy"].values()) == 6
    rows = (out / "collisions.csv").read_text().splitlines()
    assert len(rows) == 1 + summary["collisions"]
    assert summary["collisions"] == summary["outcomes"]["policy"].get("collision", 0)
    renders = list((out / "render").glob("seed*.png")) if (out / "render").exists() else []
    assert len(renders) <= 1
    obj = summary["objective"]
    assert 0 < obj["gamma"] < 1 and obj["policy"]["discounted"]["n"] == 6
    assert obj["baseline"]["return"]["n"] == 6
    assert "the training objective" in (out / "summary.md").read_text()


def test_the_objective_discounts_each_step_and_splits_by_outcome():
    from pas.eval.collisions import Objective, discounted_return

    assert discounted_return([1.0, 1.0, 10.0], 0.5) == pytest.approx(1 + 0.5 + 2.5)
    assert discounted_return([], 0.9) == 0.0
    obj = Objective(0.5)
    for outcome, rewards in (("success", [1.0, 10.0]), ("collision", [1.0, -5.0]),
                             ("success", [0.0, 0.0, 10.0])):
        rec = EpisodeRecord(seed=0, method="gt-orca", time_step=0.25, robot_radius=0.3,
                            fov_radius=3.0, grid_extent=5.0, goal=np.zeros(2), outcome=outcome)
        rec.rewards = rewards
        obj.add("policy", rec)
    s = obj.summary()["policy"]
    assert s["discounted"]["mean"] == pytest.approx((6.0 - 1.5 + 2.5) / 3, abs=1e-3)
    assert s["return"]["mean"] == pytest.approx((11.0 - 4.0 + 10.0) / 3, abs=1e-3)
    assert s["by_outcome"]["success"] == {"mean": 4.25, "se": 1.75, "n": 2}
    assert s["by_outcome"]["collision"]["n"] == 1


def test_limit_share_counts_actions_at_the_unicycle_limits():
    from pas.config import load_config
    from pas.eval.collisions import LimitShare

    cfg = load_config([ROOT / "configs" / "turtlebot.yaml"])
    share = LimitShare(cfg)
    rec = _episode(robot=[(0, 0), (0.02, 0)], robot_vel=(0.08, 0), heading=[0.0, 0.0],
                   person=[(0.8, 0.0), (0.6, 0.0)], person_vel=(-0.5, 0.0), status=[0, 0])
    rec.actions = [np.array([0.5, -0.25]), np.array([0.05, 0.1])]  # 0.1 m/s, 0.25 rad limits
    share.add(rec)
    s = share.summary()
    assert s["all steps"] == {"dv": 0.5, "dtheta": 0.5}
    assert s["last 1 s before a collision"] == {"dv": 0.5, "dtheta": 0.5}
