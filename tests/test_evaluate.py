"""pas.evaluate and pas.table: tiny real command lines, bad input failing before any work, and
the learned-policy path with a fake agent (and a real random checkpoint when torch is there)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pas
from pas.config import load_config

SPEC_KEYS = ("method", "episodes", "success_rate", "collision_rate", "timeout_rate",
             "discomfort_rate", "nav_time", "path_length")


def run_cli(module: str, *args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    # The subprocess imports the same pas package as this test process.
    package_root = os.path.dirname(os.path.dirname(os.path.abspath(pas.__file__)))
    env["PYTHONPATH"] = package_root + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


@pytest.mark.parametrize("method", ["gt-orca", "obs-orca"])
def test_cli_tiny_run_writes_spec_json_and_config(tmp_path, method):
    out = tmp_path / "sub" / f"{method}.json"
    r = run_cli("pas.evaluate", "--method", method, "--episodes", "10", "--num-envs", "4",
                "--out", str(out))
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    for k in SPEC_KEYS:
        assert k in res
    for k in SPEC_KEYS[2:]:
        assert f"{k}_se" in res
    for k in ("swept_collision_rate", "swept_collision_rate_se", "is_obs_occupied_free",
              "is_obs_occupied_free_se", "is_obs_total_upstream", "wall_time_s", "command",
              "config_hash"):
        assert k in res
    assert res["method"] == method and res["episodes"] == 10
    assert res["success_rate"] + res["collision_rate"] + res["timeout_rate"] == pytest.approx(1)
    assert res["seed_base"] == 1000 and res["num_envs"] == 4
    assert "--method " + method in res["command"]
    cfg = load_config([tmp_path / "sub" / f"{method}.config.yaml"])
    assert cfg.method == method and cfg.eval.episodes == 10 and cfg.eval.num_envs == 4
    assert "| success rate [%] |" in r.stdout  # the printed table
    assert sorted(p.name for p in out.parent.iterdir()) == [f"{method}.config.yaml",
                                                           f"{method}.json"]


def test_episodes_csv_agrees_with_the_summary(tmp_path):
    import csv
    out, rows_file = tmp_path / "r.json", tmp_path / "per" / "episodes.csv"
    r = run_cli("pas.evaluate", "--method", "obs-orca", "--episodes", "12", "--num-envs", "5",
                "--no-is", "--out", str(out), "--episodes-csv", str(rows_file))
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    rows = list(csv.DictReader(rows_file.open()))
    from pas.eval.evaluate import EPISODE_COLUMNS
    assert tuple(rows[0]) == EPISODE_COLUMNS
    assert [int(x["seed"]) for x in rows] == list(range(1000, 1012))
    outcome = [x["outcome"] for x in rows]
    assert outcome.count("success") == res["successes"]
    assert [int(x["seed"]) for x in rows if x["outcome"] == "collision"] == res["collision_seeds"]
    assert sum(int(x["steps"]) for x in rows) == res["steps"]
    for x in rows:
        gap, closest = float(x["final_gap_m"]), float(x["min_gap_m"])
        assert closest <= gap
        if x["outcome"] == "success":  # within the robot radius of the goal, untouched
            assert float(x["final_goal_dist_m"]) < 0.3 and gap >= 0
        if x["outcome"] == "collision":  # the last step made the contact
            assert gap < 0 and closest == gap
        assert 0 <= float(x["final_speed_mps"]) <= 2.0 + 1e-4
    # An unwritable CSV path fails before any episode is played, and writes nothing.
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_cli("pas.evaluate", "--method", "obs-orca", "--episodes", "3", "--out",
                str(tmp_path / "r2.json"), "--episodes-csv", str(blocker / "e.csv"))
    assert r.returncode != 0 and "--episodes-csv" in r.stderr
    assert not (tmp_path / "r2.json").exists()


def test_results_do_not_depend_on_batch_size():
    from pas.eval.evaluate import OrcaPolicy, run_evaluation
    cfg = load_config([], ["method=obs-orca"])
    a = run_evaluation(cfg, OrcaPolicy("obs-orca", cfg), episodes=12, num_envs=5, progress=False)
    b = run_evaluation(cfg, OrcaPolicy("obs-orca", cfg), episodes=12, num_envs=12, progress=False)
    for k in ("success_rate", "collision_rate", "discomfort_rate", "nav_time", "path_length",
              "is_obs_occupied_free", "collision_seeds", "steps"):
        assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), k


def test_unwritable_out_fails_at_start_and_writes_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_cli("pas.evaluate", "--method", "gt-orca", "--episodes", "10",
                "--out", str(blocker / "result.json"))
    assert r.returncode != 0
    assert "cannot write" in r.stderr
    assert "eval" not in r.stderr  # no progress bar: it failed before any work
    assert [p.name for p in tmp_path.iterdir()] == ["file"]
    r = run_cli("pas.evaluate", "--method", "gt-orca", "--out", str(tmp_path))
    assert r.returncode != 0 and "is a folder" in r.stderr


@pytest.mark.parametrize("args, message", [
    (["--method", "rvo"], "invalid choice"),
    (["--method", "gt-orca", "--episodes", "0"], "positive integer"),
    (["--method", "gt-orca", "--num-envs", "x"], "positive integer"),
    (["--episodes", "3"], "exactly one of --method or --checkpoint"),
    (["--method", "gt-orca", "--set", "robot_orca.safety_spac=0.2"],
     "robot_orca.safety_spac: unknown key"),
    (["--method", "gt-orca", "--set", "robot_orca.time_horizon=0"], "robot_orca.time_horizon"),
])
def test_bad_arguments_fail_before_any_work(tmp_path, args, message):
    out = tmp_path / "r.json"
    r = run_cli("pas.evaluate", *args, "--out", str(out))
    assert r.returncode != 0
    assert message in r.stderr
    assert not out.exists()
    assert not any(p.suffix == ".yaml" for p in tmp_path.iterdir())


def test_bad_config_file_names_file_and_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env:\n  scenario:\n    num_humans: lots\n")
    out = tmp_path / "r.json"
    r = run_cli("pas.evaluate", "--method", "gt-orca", "--config", str(bad), "--out", str(out))
    assert r.returncode != 0
    assert str(bad) in r.stderr and "env.scenario.num_humans" in r.stderr
    assert not out.exists()


# ---- learned policies ---------------------------------------------------------------------------


class FakeAgent:
    """The Agent contract: walks straight to the goal; decodes the ground truth exactly."""

    def __init__(self, config, with_decoder=True):
        self.config = config
        self.input_key = "grid"
        self.with_decoder = with_decoder
        self.starts = []

    def initial_state(self, n):
        return np.zeros((n, 3), np.float32)

    def act(self, obs, hidden, episode_start, deterministic=True, prior=None):
        assert deterministic and prior is None  # no model.prior in these configs
        self.starts.append(np.asarray(episode_start).copy())
        hidden = np.where(np.asarray(episode_start)[:, None], 0.0, hidden + 1.0)
        d = -obs["state"][:, :2]
        v = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-6) * 1.5
        return v.astype(np.float32), hidden

    def decode(self, obs):
        if not self.with_decoder:
            return None
        return obs["gt"][:, -1].astype(np.float32) * 0.5


def test_agent_policy_with_decoder_reports_estimate_is():
    from pas.eval.evaluate import make_policy, run_evaluation
    cfg = load_config([], ["method=pas-vae", "env.scenario.max_steps=30"])
    agent = FakeAgent(cfg)
    res = run_evaluation(cfg, make_policy(cfg.method, cfg, agent), episodes=6, num_envs=3,
                         progress=False)
    assert res["episodes"] == 6
    # The "estimate" is G_t itself: a perfect occupied/free map.
    assert res["is_est_occupied_free"] == 0.0
    assert res["is_est_occupied"] == 0.0 and res["is_est_free"] == 0.0
    assert res["is_est_occluded_upstream"] == 0.0  # no uncertain cell in the estimate
    assert res["is_est_occluded"] > 0  # but O_t has an unobserved region
    assert res["is_est_steps"] == res["is_obs_steps"]
    # A perfect map finds every hidden human and marks nothing free as occupied.
    assert res["occluded_humans_per_frame"] > 0  # the 3 m field of view hides most of them
    assert res["occluded_recall"] == 1.0 and res["est_false_occupied_m2"] == 0.0
    assert res["occluded_frames"] == res["is_est_steps"]
    assert agent.starts[0].all()  # the first observation starts every episode
    assert sum(s.sum() for s in agent.starts[1:]) > 0  # and autoreset starts new ones


def test_agent_policy_without_decoder_has_no_estimate_keys():
    from pas.eval.evaluate import make_policy, run_evaluation
    cfg = load_config([], ["method=obs-fe", "env.scenario.max_steps=20"])
    res = run_evaluation(cfg, make_policy(cfg.method, cfg, FakeAgent(cfg, with_decoder=False)),
                         episodes=3, num_envs=3, progress=False)
    assert "is_est_occupied_free" not in res and "is_obs_occupied_free" in res


def random_checkpoint(run: Path) -> Path:
    """A run folder ``run`` with a tiny untrained pas-vae agent (best.pt) and its config."""
    torch = pytest.importorskip("torch")
    agent_mod = pytest.importorskip("pas.learn.agent")
    from pas.config import save_config
    cfg = load_config([], ["method=pas-vae", "model.channels=[4, 4, 4, 4, 4]",
                           "model.latent_dim=8"])
    agent = agent_mod.build_agent(cfg, "cpu", load_gt_vae=False)
    run.mkdir()
    save_config(cfg, run / "config.yaml")
    torch.save({"model": agent.model.state_dict()}, run / "best.pt")
    return run


def test_cli_checkpoint_with_a_random_agent(tmp_path):
    run = random_checkpoint(tmp_path / "run")
    out = tmp_path / "test.json"
    r = run_cli("pas.evaluate", "--checkpoint", str(run), "--episodes", "3", "--num-envs", "3",
                "--set", "env.scenario.max_steps=15", "--device", "cpu", "--threads", "1",
                "--out", str(out))
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert res["method"] == "pas-vae" and res["checkpoint"] == str(run)
    assert "is_est_occupied_free" in res
    resolved = load_config([tmp_path / "test.config.yaml"])
    assert resolved.model.channels == (4, 4, 4, 4, 4)  # the checkpoint's config is the base
    assert resolved.env.scenario.max_steps == 15
    r = run_cli("pas.evaluate", "--checkpoint", str(tmp_path / "none"), "--out", str(out))
    assert r.returncode != 0 and "not a run folder or weights file" in r.stderr
    # One weights file of the run (here a top/ candidate) instead of the folder's best.pt.
    (run / "top").mkdir()
    (run / "best.pt").rename(run / "top" / "step_000000030.pt")
    r = run_cli("pas.evaluate", "--checkpoint", str(run / "top" / "step_000000030.pt"),
                "--episodes", "3", "--num-envs", "3", "--set", "env.scenario.max_steps=15",
                "--device", "cpu", "--threads", "1", "--out", str(tmp_path / "top.json"))
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "top.json").read_text())["success_rate"] == res["success_rate"]
    stray = tmp_path / "stray.pt"
    stray.write_bytes((run / "top" / "step_000000030.pt").read_bytes())
    r = run_cli("pas.evaluate", "--checkpoint", str(stray), "--out", str(tmp_path / "s.json"))
    assert r.returncode != 0 and "no config.yaml beside it" in r.stderr


# ---- pas.table ----------------------------------------------------------------------------------


def test_table_side_by_side(tmp_path):
    from pas.eval.table import format_table
    a = {"method": "gt-orca", "episodes": 500, "success_rate": 0.964, "success_rate_se": 0.0083,
         "nav_time": 12.25, "nav_time_se": 0.2, "path_length": None}
    b = {"method": "obs-orca", "episodes": 500, "success_rate": 0.8, "success_rate_se": 0.0179,
         "nav_time": 9.0, "nav_time_se": 0.1, "is_obs_occupied_free": 43.21,
         "is_obs_occupied_free_se": 1.5}
    t = format_table([a, b])
    lines = t.splitlines()
    assert lines[0] == "| metric | gt-orca | obs-orca |"
    assert "| success rate [%] | 96.4 ± 0.8 | 80.0 ± 1.8 |" in lines
    assert "| navigation time [s] | 12.25 ± 0.20 | 9.00 ± 0.10 |" in lines
    assert "| path length [m] | – | – |" in lines
    assert "| IS O_t: occupied + free | – | 43.21 ± 1.50 |" in lines
    assert not any("timeout" in line for line in lines)  # no result has it
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(a))
    pb.write_text(json.dumps(b))
    md = tmp_path / "t.md"
    r = run_cli("pas.table", str(pa), str(pb), "--names", "A,B", "--out", str(md))
    assert r.returncode == 0, r.stderr
    assert md.read_text().splitlines()[0] == "| metric | A | B |"
    r = run_cli("pas.table", str(tmp_path / "missing.json"))
    assert r.returncode != 0 and "cannot read" in r.stderr


def test_paired_comparison_counts_discordant_episodes(tmp_path):
    from pas.eval.table import paired_comparison
    a = {"method": "x", "episodes": 10, "seed_base": 1000, "collision_seeds": [1000, 1001],
         "timeout_seeds": [1002]}
    b = {"method": "y", "episodes": 10, "seed_base": 1000, "collision_seeds": [1001, 1003, 1004,
         1005, 1006, 1007, 1008], "timeout_seeds": []}
    c = paired_comparison(a, b)
    assert (c["fail_only_a"], c["fail_only_b"], c["fail_both"]) == (2, 6, 1)
    assert abs(c["sign_test_p"] - 0.2890625) < 1e-9  # 2 * P(X <= 2), X ~ Bin(8, 1/2) = 2 * 37/256
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(a))
    pb.write_text(json.dumps(b))
    r = run_cli("pas.table", str(pa), str(pb), "--paired")
    assert r.returncode == 0, r.stderr
    assert "| x vs y | 2 | 6 | 1 | 0.289 |" in r.stdout
    pb.write_text(json.dumps({**b, "episodes": 20}))
    r = run_cli("pas.table", str(pa), str(pb), "--paired")
    assert r.returncode != 0 and "different seeds" in r.stderr
