"""The episode runner shared by validation, pas.select and pas.evaluate: which seeds count, that
the batch size does not change them, and that it needs no torch."""

import subprocess
import sys

from pas import _core
from pas.config import load_config
from pas.eval.episodes import EpisodeObserver, run_episodes, success_summary
from pas.sim.envs import CrowdVectorEnv
from pas.sim.orca_policy import OrcaPolicy


def _play(num_envs: int, episodes: int = 6, observer=None):
    cfg = load_config([], ["env.scenario.max_steps=60"])
    env = CrowdVectorEnv(num_envs, cfg.env, seed_base=500, copy=False)
    return run_episodes(env, OrcaPolicy("obs-orca", cfg), episodes, 500, observer)


def test_each_seed_counts_once_whatever_the_batch():
    by_seed = {}
    for n in (1, 4, 6):
        records, steps = _play(n)
        assert sorted(r.seed for r in records) == list(range(500, 506))
        assert steps % n == 0 and steps >= sum(r.steps for r in records)
        by_seed[n] = {r.seed: r for r in records}
    assert by_seed[1] == by_seed[4] == by_seed[6]


def test_summary_and_observer_hooks():
    class Count(EpisodeObserver):
        ends, counted = 0, 0

        def episode_end(self, env_index, counted, record):
            self.ends += 1
            self.counted += bool(counted)

    seen = Count()
    records, _ = _play(4, observer=seen)
    assert seen.counted == 6 and seen.ends >= 6
    s = success_summary(records)
    codes = [r.code for r in records]
    assert s["episodes"] == 6
    assert s["success_rate"] == codes.count(_core.INFO_SUCCESS) / 6
    assert abs(s["success_rate"] + s["collision_rate"] + s["timeout_rate"] - 1) < 1e-12


def test_the_runner_imports_no_torch():
    code = "import sys, pas.eval.episodes, pas.sim.orca_policy; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr
