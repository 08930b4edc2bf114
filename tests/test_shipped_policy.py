"""The shipped policy (docs/results/pas_vae) loads from a clean clone and replays its
recorded test episodes: same outcome and length per seed as its committed episodes.csv."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import pas

pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "docs" / "results" / "pas_vae"


def _rows(path: Path) -> dict[int, dict]:
    with open(path) as fh:
        return {int(r["seed"]): r for r in csv.DictReader(fh)}


def test_shipped_policy_replays_its_recorded_test_episodes(tmp_path):
    recorded = _rows(SHIPPED / "episodes.csv")
    episodes = 12  # seeds 1000..1011: nine successes, collisions in 1001, 1008 and 1010
    out = tmp_path / "replay.json"
    env = dict(os.environ, PYTHONPATH=str(Path(pas.__file__).resolve().parents[1]))
    r = subprocess.run([sys.executable, "-m", "pas.evaluate", "--checkpoint", str(SHIPPED),
                        "--episodes", str(episodes), "--threads", "1", "--no-is", "--out",
                        str(out), "--episodes-csv", str(tmp_path / "replay.csv")],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    replay = _rows(tmp_path / "replay.csv")
    assert sorted(replay) == list(range(1000, 1000 + episodes))
    # Here every episode replays exactly. Another CPU may round a convolution differently
    # (oneDNN picks kernels by instruction set), and a crowd episode can amplify that, so up to
    # two episodes may go their own way; a different or broken policy misses most of them.
    same = [seed for seed, row in replay.items()
            if (row["outcome"], row["steps"]) == (recorded[seed]["outcome"],
                                                  recorded[seed]["steps"])
            and abs(float(row["path_length_m"]) - float(recorded[seed]["path_length_m"])) < 1e-3]
    assert len(same) >= episodes - 2, sorted(set(replay) - set(same))
    # the folder's own result is the 500-episode run those rows come from
    result = json.loads((SHIPPED / "evaluation.json").read_text())
    assert result["episodes"] == len(recorded) == 500
    assert result["successes"] == sum(r["outcome"] == "success" for r in recorded.values())
