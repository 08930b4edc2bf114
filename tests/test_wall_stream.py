"""The wall scenarios give the episodes they gave before their step was made faster: the whole
stream of a few seeds (every output buffer of the core: observation and ground-truth grids, the
final frames of ended episodes, robot state, reward, episode end, outcome code, gap, swept flag,
wall collisions, episode statistics and, where ORCA drives, the robot's actions)
is hashed and compared with the digests recorded on the code before that work (a regression
test of bit-identity, as tests/test_open_stream.py for the open scenarios).

Random actions drive the robot into a wall every dozen steps, so every stream holds many resets
(new layouts, dimensions, angles and mirrors); the ORCA-driven streams reach the goal and walk
along the walls. The Turtlebot variant turns its sensor frame with the robot.
"""

from __future__ import annotations

import pytest
from stream_digest import env_stream_digest

from pas.config import load_config

# Recorded on commit 35742cd, before the wall step was made faster.
DIGESTS = {
    "corner-6-random": "c592a5e79f540ffeaa3da7ff543616de2fecf10fe128bd09a37e8a0ab0bcabea",
    "corner-gt-orca": "d8df496aa264c7fc15866a119b3284f679d674279993c97c7e6ef0465e746567",
    "corner-random": "7822cd6593272b70a4904e4eccfb6e9a5213559dd6acc26f13091df1adb9571c",
    "corner-turtlebot-aligned-random": "e2ab3f9795a9a9c66ab73e2c9072439fecef225042e5330b0d0caa4c1ebaf03c",
    "corner-turtlebot-random": "72a56b29d0ccee936502a41a37faaa1622e7b50b79dd2a74e5d3c95165d450d2",
    "corridor-6-random": "43bc7aeb613a6d9ce9f62dba12393d026f5fd7ab8eb85167ce9313989c820e1e",
    "corridor-float16-random": "67efd7b75aa04e3367d4fc4606b1acfd9a3c28576cccfb990ac9c3e1ad9ada1d",
    "corridor-obs-orca": "2202d5119a1fdb0ee88e8189c9e33f3e6c9ee7be80a4e87b27b2209923b8124f",
    "corridor-random": "05db64d15fe3e4e3c0b425ef5319eabe95a2dcaf2be4a3b9d0fa812e1216c6ed",
    "corridor-turtlebot-obs-orca": "3a5e247e157aeebcdc6d9f6b9dc1028a73a90082608612f2fbf6c23c802f32a9",
    "open-obstacles-random": "24f94c02ddc7fbb1cc6300a085133cbda6fac63f1473d1da1c173ee3629eff98",
}

SQUARE = "[[1,-1],[2,-1],[2,1],[1,1]]"
TRIANGLE = "[[-3,2],[-1,2],[-2,3.5]]"

SETTINGS = {
    "corridor-random": (["configs/corridor.yaml"], [], "random", 1000),
    "corner-random": (["configs/corner.yaml"], [], "random", 2000),
    "corridor-6-random": (["configs/corridor.yaml"], ["env.scenario.num_humans=6"], "random", 3000),
    "corner-6-random": (["configs/corner.yaml"], ["env.scenario.num_humans=6"], "random", 4000),
    "corridor-obs-orca": (["configs/corridor.yaml"], [], "obs", 5000),
    "corner-gt-orca": (["configs/corner.yaml"], [], "gt", 6000),
    "corner-turtlebot-random": (["configs/turtlebot.yaml", "configs/corner.yaml"], [], "random",
                                7000),
    "corridor-turtlebot-obs-orca": (["configs/turtlebot.yaml", "configs/corridor.yaml"], [],
                                    "obs", 8000),
    "corner-turtlebot-aligned-random": (["configs/turtlebot.yaml", "configs/corner.yaml"],
                                        ["env.grid.heading_aligned=true"], "random", 9000),
    "corridor-float16-random": (["configs/corridor.yaml"], ["env.grid_dtype=float16"], "random",
                                10000),
    "open-obstacles-random": ([], [f"env.scenario.obstacles=[{SQUARE},{TRIANGLE}]"], "random",
                              11000),
}

def stream_digest(name: str, steps: int = 300, num_envs: int = 4) -> str:
    files, overrides, driver, seed = SETTINGS[name]
    return env_stream_digest(load_config(files, overrides).env, driver=driver, seed_base=seed,
                             rng_seed=seed, steps=steps, num_envs=num_envs)


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_wall_stream_is_bit_identical_to_before_the_faster_step(name):
    assert stream_digest(name) == DIGESTS[name]


if __name__ == "__main__":  # prints the digests (to record them)
    for key in sorted(SETTINGS):
        print(f'    "{key}": "{stream_digest(key)}",')
