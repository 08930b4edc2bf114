"""The obstacle-free scenarios give the episodes they gave before static obstacles existed: the
whole stream of a few seeds (every observation and ground-truth grid, robot state, reward,
episode end, outcome code, gap, swept flag and the ORCA robot's actions) is hashed and compared
with the digests recorded before walls were added (a regression test of bit-identity).

Four settings: the paper scenario driven by gt-orca, the Turtlebot variant driven by obs-orca,
the robust preset's per-episode ranges (crowd size, visibility, detector faults) with random
actions, and the analytic grids in the robot's frame with random actions; each over enough
steps that episodes end and auto-reset.
"""

from __future__ import annotations

import pytest
from stream_digest import env_stream_digest

from pas.config import load_config

# Recorded on the commit before static obstacles (54b336b).
DIGESTS = {
    "paper-gt-orca": "011ab0447ea2b2aab7b4bbcba5a684f6c5abb2bc7735dc67085bd5fe36718046",
    "turtlebot-obs-orca": "0056b52c9334fb10e4f663a1f7c9543051c3d8cd11b2212ad1a53b7713705879",
    "analytic-aligned-random": "ce42bb8752f42214170a2f416d299a5b7dc93963c20b05d1f91d03e45c129092",
    "robust-random": "4fc39523b166ea759105fd985e5378cb83fd655e15b0e2b13b54def8a8c8afd9",
}

SETTINGS = {
    "paper-gt-orca": ([], [], "gt"),
    "turtlebot-obs-orca": (["configs/turtlebot.yaml"], [], "obs"),
    "robust-random": ([], ["env.scenario.num_humans=[2,15]", "env.scenario.robot_visible=0.5",
                           "env.detector.miss_prob=[0,0.3]", "env.detector.latency_steps=[0,2]",
                           "env.detector.false_positives=[0,1]",
                           "env.detector.position_noise=[0,0.05]", "env.gt_frames=2"], "random"),
    "analytic-aligned-random": (["configs/turtlebot.yaml"], ["env.grid_source=analytic",
                                "env.grid.heading_aligned=true"], "random"),
}

BUFFERS = ("obs", "gt", "state", "reward", "terminated", "truncated", "info", "min_dist", "swept",
           "episode_seed", "episode_length", "episode_return")


def stream_digest(name: str, steps: int = 160, num_envs: int = 3) -> str:
    files, overrides, driver = SETTINGS[name]
    return env_stream_digest(load_config(files, overrides).env, driver=driver, seed_base=1000,
                             rng_seed=7, steps=steps, num_envs=num_envs, keys=BUFFERS)


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_obstacle_free_stream_is_bit_identical_to_before_walls(name):
    assert stream_digest(name) == DIGESTS[name]


if __name__ == "__main__":  # prints the digests (to record them)
    for key in sorted(SETTINGS):
        print(f'    "{key}": "{stream_digest(key)}",')
