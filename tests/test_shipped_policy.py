"""The shipped policies (docs/results/pas_vae, pas_vae_quick, pas_vae_turtlebot, pas_vae_robust)
load from a clean clone and replay their recorded test episodes: on the first 100 test seeds, the
same outcome and length per seed as the committed episodes.csv (a regression test of committed results).

100 seeds, not a dozen: the quick policy's first evaluation, made on another machine, differed
from a fresh run here in 10 of its 500 episodes, the first of them at seed 1042, which a replay of
seeds 1000..1011 could not see (docs/results/pas_vae_quick/README.md)."""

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
RESULTS = ROOT / "docs" / "results"
SHIPPED = ("pas_vae", "pas_vae_quick", "pas_vae_turtlebot", "pas_vae_robust")
REPLAYED = 100  # test seeds 1000..1099


def _rows(path: Path) -> dict[int, dict]:
    with open(path) as fh:
        return {int(r["seed"]): r for r in csv.DictReader(fh)}


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policy_replays_its_recorded_test_episodes(name, tmp_path):
    folder = RESULTS / name
    recorded = _rows(folder / "episodes.csv")
    result = json.loads((folder / "evaluation.json").read_text())
    # the folder's own result is the 500-episode run those rows come from
    assert result["episodes"] == len(recorded) == 500
    assert result["successes"] == sum(r["outcome"] == "success" for r in recorded.values())
    out = tmp_path / "replay.json"
    env = dict(os.environ, PYTHONPATH=str(Path(pas.__file__).resolve().parents[1]))
    r = subprocess.run([sys.executable, "-m", "pas.evaluate", "--checkpoint", str(folder),
                        "--episodes", str(REPLAYED), "--num-envs", str(result["num_envs"]),
                        "--threads", "1", "--no-is", "--quiet", "--out", str(out),
                        "--episodes-csv", str(tmp_path / "replay.csv")],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    replay = _rows(tmp_path / "replay.csv")
    assert sorted(replay) == list(range(1000, 1000 + REPLAYED))
    differ = {seed: ((row["outcome"], row["steps"]),
                     (recorded[seed]["outcome"], recorded[seed]["steps"]))
              for seed, row in replay.items()
              if (row["outcome"], row["steps"]) != (recorded[seed]["outcome"],
                                                    recorded[seed]["steps"])
              or abs(float(row["path_length_m"]) - float(recorded[seed]["path_length_m"])) > 1e-3}
    assert not differ, (
        f"{name}: {len(differ)} of {REPLAYED} episodes (seed: (now, committed)) differ from "
        f"{folder / 'episodes.csv'}: {dict(list(differ.items())[:5])}. If the code changed on "
        f"purpose, evaluate again with the command in {folder / 'README.md'} and commit the "
        f"files; on another CPU, torch's kernels can round differently "
        f"(docs/results/pas_vae_quick/README.md).")
