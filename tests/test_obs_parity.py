"""Observation parity between the core env and the deployed driver (an align test).

One world, two paths. The core env (through the Python bindings) plays seed 1025 for a few steps
under its ORCA robot; every step gives its scan, the humans it detected, the robot pose and
velocity, the goal, and its own observation stack and robot state. The same world is then played
to the real pas_driver binary as ROS messages (cpp/ros/tests/world_player.py, under the Python
that has rospy: TF map -> base_link, odometry, a PoseArray of the detections in the laser frame,
the LaserScan), with a real roscore on 127.0.0.1 and the tcpq hub. What the driver sends over LCM
(observation_t: the grid stack, pose, velocity, goal), turned into the policy's state by
pas.infer's own ``state_vector``, and the grid it publishes on /pas_driver/grid must equal the
core's value for value: frame order (oldest first), row = y and column = x both increasing
with the world axes, padding with the first frame at the episode start, state layout and units.

The comparison is exact. Two choices make it so, and both are sim-to-real facts, not tolerances:
the humans all have radius 0.35 m, the disk the driver paints per detection (``person_radius``;
a detector reports no radius, the core paints each human's own), and the robot is holonomic,
whose sensor frame stays on the world axes (heading 0), so no rotation rounds a pose.

Negative controls run the same comparison on the driver's data transposed, flipped, with its
frames reversed, with unknown instead of first-frame padding and with state components swapped
or in other units, and require each to be caught.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from ros_build import ros_package_dir

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
PLAYER = ROOT / "cpp" / "ros" / "tests" / "world_player.py"
ROS_PYTHON = "/usr/bin/python3"  # Debian's rospy lives here, not in the test's Python
PKG = ros_package_dir()
if PKG is None or shutil.which("roscore") is None or not Path(ROS_PYTHON).is_file():
    pytest.skip("needs roscore, Debian's rospy and the CMake build of pas_driver",
                allow_module_level=True)
lcm = pytest.importorskip("lcm")

from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.infer import state_vector  # noqa: E402
from pas.deploy.lcm_tools import free_port, start_hub, stop_process  # noqa: E402
from pas.sim.envs import CrowdVectorEnv  # noqa: E402

SEED = 1025  # two humans detected, one of them occluded for three steps in between
STEPS = 8    # two full turns of the 4-frame ring
PERSON_RADIUS = 0.35
OCC = {0: 0, 1: -1, 2: 100}  # grid code -> nav_msgs/OccupancyGrid value


def record_world():
    """The core's episode: per step its inputs to the driver and its own observation."""
    env = CrowdVectorEnv(1, {"scenario": {"human_radius_min": PERSON_RADIUS,
                                          "human_radius_max": PERSON_RADIUS}}, seed_base=SEED)
    obs, _ = env.reset(seed=SEED)
    steps, stacks, states = [], [], []
    for _ in range(STEPS):
        st = env.env_state(0)
        humans = st["humans"]
        (x, y), (vx, vy) = st["robot_position"], st["robot_velocity"]
        steps.append({"x": x, "y": y, "yaw": st["robot_heading"], "vx": vx, "vy": vy,
                      "v": 0.0, "omega": 0.0,
                      "people": humans[st["detected"].astype(bool), :2].tolist(),
                      "scan": st["scan"].tolist()})
        stacks.append(obs["grid"][0].copy())
        states.append(obs["state"][0].copy())
        obs, *_ = env.step(env.orca_actions(True))
    c = env.config
    laser = {"angle_min": -np.pi, "angle_increment": 2 * np.pi / c.laser.num_beams,
             "num_beams": c.laser.num_beams, "range_min": c.laser.range_min,
             "range_max": c.laser.range_max}
    world = {"goal": list(st["goal"]), "laser": laser, "steps": steps}
    return world, np.stack(stacks), np.stack(states)


def play_to_driver(world, tmp: Path):
    """Runs roscore, the hub and pas_driver, plays the world; returns (observations, grids)."""
    ros_port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{ros_port}", ROS_IP="127.0.0.1",
               ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(tmp / "ros_home"))
    (tmp / "world.json").write_text(json.dumps(world))
    procs, observations = [], []
    try:
        hub, url = start_hub()
        procs.append(hub)
        lc = lcm.LCM(url)
        lc.subscribe(M.OBS_CHANNEL, lambda c, d: observations.append(M.decode_observation(d)))
        procs.append(subprocess.Popen(["roscore", "-p", str(ros_port)], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True))
        end = time.monotonic() + 30
        while subprocess.run(["rosparam", "list"], env=env, capture_output=True,
                             timeout=10).returncode != 0:
            assert time.monotonic() < end, "roscore did not come up"
            time.sleep(0.3)
        procs.append(subprocess.Popen(
            [str(PKG / "pas_driver"), "__name:=pas_driver", f"_lcm_url:={url}",
             "_kinematics:=holonomic", "_max_linear_speed:=2.0", f"_person_radius:={PERSON_RADIUS}",
             "_builtin_detector:=false"],
            env=env, stdout=open(tmp / "driver.log", "w"), stderr=subprocess.STDOUT))
        player = subprocess.Popen([ROS_PYTHON, str(PLAYER), str(tmp / "world.json"),
                                   str(tmp / "grids.json")], env=env,
                                  stdout=open(tmp / "player.log", "w"), stderr=subprocess.STDOUT)
        procs.append(player)
        end = time.monotonic() + 40 + 0.5 * STEPS
        while player.poll() is None and time.monotonic() < end:
            lc.handle_timeout(50)
        for _ in range(10):  # the last observation may still be on its way
            lc.handle_timeout(20)
        assert player.returncode == 0, (tmp / "player.log").read_text()[-2000:] + \
            (tmp / "driver.log").read_text()[-2000:]
        return observations, json.loads((tmp / "grids.json").read_text())
    finally:
        for p in reversed(procs):
            stop_process(p, 10)


def stack_mismatch(core: np.ndarray, driver: np.ndarray) -> str:
    """'' when the (T, rows, cols) code stacks are equal, else where they differ first."""
    if core.shape != driver.shape:
        return f"shape {driver.shape} != {core.shape}"
    bad = np.argwhere(core != driver)
    if len(bad) == 0:
        return ""
    f, i, j = bad[0]
    return (f"{len(bad)} cells differ, first frame {f} row {i} col {j}: driver "
            f"{driver[f, i, j]}, core {core[f, i, j]}")


def state_mismatch(core: np.ndarray, driver: np.ndarray) -> str:
    if core.dtype != driver.dtype or core.shape != driver.shape or not np.array_equal(core,
                                                                                     driver):
        return f"driver state {driver!r} != core {core!r}"
    return ""


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    world, stacks, states = record_world()
    observations, grids = play_to_driver(world, tmp_path_factory.mktemp("parity"))
    return world, stacks, states, observations, grids


def test_driver_observation_equals_core(played):
    world, stacks, states, observations, grids = played
    assert [o.seq for o in observations] == list(range(1, STEPS + 1))
    assert {o.episode_id for o in observations} == {1}
    assert len(grids) == STEPS
    for k, (o, g) in enumerate(zip(observations, grids)):
        assert (o.num_frames, o.rows, o.cols, o.kinematics) == (4, 100, 100, 0)
        assert (o.resolution, o.time_step) == (0.1, 0.25)
        driver = np.frombuffer(bytes(o.grid), np.uint8).reshape(4, 100, 100)
        assert stack_mismatch(stacks[k], driver) == "", f"step {k}: " + stack_mismatch(
            stacks[k], driver)
        assert state_mismatch(states[k], state_vector("holonomic", o)) == "", f"step {k}"
        # RViz's grid: the newest frame, row-major with rows along +y, origin at the cell (0, 0)
        # corner, robot-centred.
        newest = np.vectorize(OCC.get)(stacks[k][-1]).astype(np.int8)
        occ = np.asarray(g["data"], np.int8).reshape(g["height"], g["width"])
        assert (g["width"], g["height"]) == (100, 100) and abs(g["resolution"] - 0.1) < 1e-7
        assert np.array_equal(occ, newest), f"step {k}: /pas_driver/grid differs"
        st = world["steps"][k]
        assert g["origin"] == [st["x"] - 5.0, st["y"] - 5.0]


def test_negative_controls_are_caught(played):
    """Every plausible wiring error changes what the comparison sees."""
    _, stacks, states, observations, _ = played
    driver = [np.frombuffer(bytes(o.grid), np.uint8).reshape(4, 100, 100) for o in observations]
    first = driver[0]
    assert all(np.array_equal(first[f], first[0]) for f in range(4)), "no padding at the start"
    assert any(stacks[1][3].ravel() != stacks[1][0].ravel()), "the robot did not move"
    padded_unknown = first.copy()
    padded_unknown[:3] = 1
    controls = {
        "transposed": [(k, d.transpose(0, 2, 1)) for k, d in enumerate(driver)],
        "rows flipped (y down)": [(k, d[:, ::-1]) for k, d in enumerate(driver)],
        "columns flipped (x left)": [(k, d[:, :, ::-1]) for k, d in enumerate(driver)],
        "newest frame first": [(k, d[::-1]) for k, d in enumerate(driver) if k > 0],
        "padded with unknown": [(0, padded_unknown)],
        "stack refilled with the newest frame": [
            (1, np.stack([driver[1][3]] * 3 + [driver[1][3]]))],
    }
    for name, cases in controls.items():
        assert any(stack_mismatch(stacks[k], d) for k, d in cases), f"{name} not caught"
    moving = [k for k in range(STEPS) if abs(states[k][2]) > 0.01 and abs(states[k][3]) > 0.01]
    assert moving, "no step with both velocity components non-zero"
    k = moving[-1]
    s = state_vector("holonomic", observations[k])
    for name, bad in {"vx, vy swapped": s[[0, 1, 3, 2]],
                      "x, y swapped": s[[1, 0, 2, 3]],
                      "goal minus robot": s * np.float32([-1, -1, 1, 1]),
                      "centimetres": s * np.float32(100),
                      "float64": s.astype(np.float64)}.items():
        assert state_mismatch(states[k], bad), f"{name} not caught"
