"""pas.render: a tiny real command line writes GIF, MP4, PNG and the summary JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pas.config import load_config
from test_evaluate import FakeAgent, run_cli


def test_cli_tiny_render_writes_gif_mp4_png(tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    out = tmp_path / "ep"
    r = run_cli("pas.render", "--method", "obs-orca", "--seed", "1003", "--out", str(out),
                "--set", "env.scenario.max_steps=8")
    assert r.returncode == 0, r.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["seed1003.gif", "seed1003.json", "seed1003.mp4", "seed1003_trajectory.png"]
    for n in names:
        assert (out / n).stat().st_size > 0
    summary = json.loads((out / "seed1003.json").read_text())
    assert summary["seed"] == 1003 and summary["method"] == "obs-orca"
    assert summary["frames"] == summary["steps"] + 1 <= 9
    gif = imageio.mimread(out / "seed1003.gif")
    assert len(gif) == summary["frames"]
    assert imageio.imread(out / "seed1003_trajectory.png").ndim == 3


def test_render_bad_input_fails_first(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_cli("pas.render", "--method", "gt-orca", "--out", str(blocker / "x"))
    assert r.returncode != 0 and "cannot write" in r.stderr
    r = run_cli("pas.render", "--out", str(tmp_path / "y"))
    assert r.returncode != 0 and "give --method or --checkpoint" in r.stderr
    assert not (tmp_path / "y").exists()
    r = run_cli("pas.render", "--method", "gt-orca", "--label", "a", "--label", "b", "--out",
                str(tmp_path / "y"))
    assert r.returncode != 0 and "2 given for 1 policies" in r.stderr


def test_two_policies_side_by_side_and_stills(tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    out = tmp_path / "cmp"
    r = run_cli("pas.render", "--method", "gt-orca", "--method", "obs-orca", "--seed", "1003",
                "--out", str(out), "--set", "env.scenario.max_steps=12", "--no-mp4",
                "--frames", "0,5")
    assert r.returncode == 0, r.stderr
    for label in ("gt-orca", "obs-orca"):
        s = json.loads((out / label / "seed1003.json").read_text())
        assert s["label"] == label and s["stills"] == [0, 5]
        one = imageio.imread(out / label / "seed1003_frames.png")
        frame = imageio.mimread(out / label / "seed1003.gif")[0]
        assert one.shape[0] == 2 * frame.shape[0]  # the two frames stacked
    side = imageio.imread(out / "seed1003_trajectories.png")
    single = imageio.imread(out / "gt-orca" / "seed1003_trajectory.png")
    assert side.shape[1] == 2 * single.shape[1] and side.shape[0] > single.shape[0]


def test_pick_frames_prefers_occluded_humans_in_the_window():
    from pas.eval.render import EpisodeRecord, pick_frames
    rec = EpisodeRecord(seed=0, method="x", time_step=0.25, robot_radius=0.3, fov_radius=3.0,
                        grid_extent=5.0, goal=np.zeros(2))
    for t in range(30):
        rec.robot.append(np.zeros(2))
        far = 20.0 if t != 3 else 1.0  # frame 3: the second human is inside the window
        rec.humans.append(np.array([[1.0, 1.0, 0, 0, 0.3], [far, 0.0, 0, 0, 0.3]]))
        rec.status.append(np.array([2 if t in (3, 12, 20) else 0, 2]))
    assert pick_frames(rec, n=4, gap=8) == [3, 12, 20]
    assert pick_frames(rec, n=1) == [3]  # two occluded humans inside the window


def test_record_and_draw_with_decoded_estimate():
    from pas.eval.evaluate import make_policy
    from pas.eval.render import record_episode, render_animation
    cfg = load_config([], ["method=pas-vae", "env.scenario.max_steps=5"])
    rec = record_episode(cfg, make_policy(cfg.method, cfg, FakeAgent(cfg)), 1000)
    assert rec.steps <= 5 and len(rec.decoded) == len(rec.obs) == rec.steps + 1
    assert rec.outcome in ("success", "collision", "timeout")
    # Status: 0 seen now, 1 within 1 s, 2 occluded.
    assert all(set(np.unique(s)) <= {0, 1, 2} for s in rec.status)
    frames = render_animation(rec)
    assert len(frames) == rec.steps + 1
    h, w, c = frames[0].shape
    assert c == 3 and h % 16 == 0 and w % 16 == 0  # H.264-friendly sizes; 4 panels
    assert w > 1300
