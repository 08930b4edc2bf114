"""bench/imitation_fit.py on a tiny Turtlebot run: its labels, its features and its report."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from pas.config import load_config  # noqa: E402
from pas.learn.models.actions import squash_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("imitation_fit", ROOT / "bench" / "imitation_fit.py")
imitation_fit = importlib.util.module_from_spec(spec)
spec.loader.exec_module(imitation_fit)

CONFIGS = [str(ROOT / "configs" / "quick_fast.yaml"), str(ROOT / "configs" / "turtlebot.yaml")]
SETS = ["env.grid.heading_aligned=true", "model.action_dist=squashed", "model.state_frame=robot"]


def _cfg():
    return load_config(CONFIGS, SETS)


def test_labels_are_the_teachers_actions_and_features_the_detections():
    cfg = _cfg()
    d = imitation_fit.collect(cfg, 64, 4, 1000, 0.0, np.random.default_rng(0))
    assert d["grid"].shape[:2] == (16, 4) and d["u"].shape == (16, 4, 2)
    assert torch.all(d["start"][0] == 1)
    # Noise 0: the frames are obs-orca's own episodes, so the squash of each label u is the
    # action obs-orca took there (within the env's limits, 1e-3 inside them).
    from pas.sim.envs import CrowdVectorEnv
    from pas.sim.orca_policy import OrcaPolicy
    envs = CrowdVectorEnv(4, cfg.env, seed_base=1000)
    obs, _ = envs.reset(seed=1000)
    teacher = OrcaPolicy("obs-orca", cfg)
    limits = imitation_fit.action_limits(cfg)
    squash = squash_for(cfg)
    for t in range(16):
        a = np.clip(teacher.act(envs, obs, None), -limits, limits)
        got = squash(d["u"][t], torch.from_numpy(obs["state"])).numpy()
        assert np.allclose(got, a, atol=1e-3 * limits.max() + 1e-6)
        seen = d["det"][t].reshape(4, -1, 5)[..., 4].sum(1).numpy()
        for i in range(4):
            state = envs.env_state(i)
            assert seen[i] == int((np.asarray(state["detections"])[:, 3] >= 0).sum())
        obs, *_ = envs.step(a.astype(np.float32))


def test_report_fits_both_inputs_and_plays_each_round(tmp_path):
    out = tmp_path / "fit.json"
    assert imitation_fit.main(["--config", CONFIGS[0], "--config", CONFIGS[1], "--set", *SETS,
                               "--frames", "256", "--held-out", "128", "--envs", "8",
                               "--epochs", "1", "--dagger", "1", "--episodes", "8",
                               "--window", "8", "--burn-in", "2", "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["constant"] > 0 and 0 <= r["teacher_at_limit"] <= 1
    assert len(r["detections"]["held_out_distance"]) == 1
    rounds = r["grids"]["rounds"]
    assert [row["frames"] for row in rounds] == [256, 512]  # the policy's own frames added
    assert "own_frames_distance" in rounds[0] and "own_frames_distance" not in rounds[1]
    assert rounds[0]["detections_own_frames_distance"] > 0
    for row in rounds + [{"closed_loop": r["teacher_closed_loop"]}]:
        rates = row["closed_loop"]
        assert rates["episodes"] == 8
        assert abs(rates["success_rate"] + rates["collision_rate"] + rates["timeout_rate"]
                   - 1) < 1e-9


def test_unknown_input_is_refused(tmp_path):
    with pytest.raises(SystemExit, match="unknown input"):
        imitation_fit.main(["--config", CONFIGS[0], "--config", CONFIGS[1], "--set", *SETS,
                            "--inputs", "pixels", "--frames", "32", "--held-out", "32",
                            "--envs", "4", "--episodes", "0"])
