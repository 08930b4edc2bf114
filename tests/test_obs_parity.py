"""Observation parity between the core env and the deployed driver (an align test).

One world, two paths, for each robot: the holonomic paper robot and the Turtlebot 2i (unicycle,
configs/turtlebot.yaml's env overrides). The core env (through the Python bindings) plays one test
seed for a few steps under its ORCA robot; every step gives its scan, the humans it detected, the
robot pose, heading and velocity, the goal, and its own observation stack and robot state. The
same world is then played to the real pas_driver binary as ROS messages
(cpp/ros/tests/world_player.py, under the Python that has rospy: TF map -> base_link with the
heading as a quaternion, odometry with its twist in base_link, a PoseArray of the detections in
the laser frame, the LaserScan in the robot's frame), with a real roscore on 127.0.0.1 and the
tcpq hub. What the driver sends over LCM (observation_t: the grid stack, pose, heading, velocity,
goal), turned into the policy's state by pas.infer's own ``state_vector``, and the grid it
publishes on /pas_driver/grid must equal the core's value for value: frame order (oldest first),
row = y and column = x both increasing with the world axes, padding with the first frame at the
episode start, state layout (x - g_x, y - g_y, v_x, v_y[, heading, v, omega]) and units.

The driver runs with launch/driver_params.yaml (the Turtlebot's values, as the launch files load
it) and the robot's kinematics; the holonomic one at 2 m/s. The grids and the holonomic state are
compared exactly. The humans' radius is the disk the driver paints per detection
(``person_radius``; a detector reports no radius, the core paints each human's own): 0.35 m in
the holonomic world, and the Turtlebot's humans are all 0.3 m, the parameter file's value. A
holonomic heading is 0, so no rotation rounds a pose. A unicycle's heading goes through a
quaternion (yaw -> (z, w) -> atan2), which rounds: the heading the driver sends may differ from
the core's by HEADING_TOL (one float64 step at pi), and v_x, v_y (the odometry's v rotated by that
heading) by VEL_TOL; in the policy's float32 state those four components (heading, v, v_x, v_y)
may then be one float32 step off, which happens only when the core's value lies that close to a
float32 rounding boundary. Position, goal and omega pass unrounded and are compared exactly.

Heading-aligned grids (env.grid.heading_aligned, the Turtlebot's design): the unicycle's episode
again with the grids in the robot's axes, the driver given ``grid_heading_aligned`` (a model
brings it in its metadata) and its laser mounted a quarter turn to the left on base_link (the
scan's beam j is the core's beam j + 360; the detections in the laser's axes), so that a driver
that builds the grid in the laser's axes is caught. The core paints each frame of the stack once,
at its own time, in the robot's heading then, and keeps it: older frames are neither turned nor
re-rendered when the robot turns (CrowdEnv::observe into a ring of frames). The driver's stack
must equal the core's exactly, as above, and /pas_driver/grid's origin turns with the heading.
Its controls (``test_heading_aligned_controls_are_caught``) rebuild the stacks with the core's own
grid builder from the world's inputs: the rule above reproduces the core's stacks exactly, and the
map's axes, older frames re-rendered in the newest heading, the heading negated or one step old,
the laser's axes, and the laser's scan taken for base_link's must each differ from them.

Negative controls run the same comparison on the driver's data transposed, flipped, with its
frames reversed, with unknown instead of first-frame padding, with state components swapped or in
other units, and for the unicycle with the heading negated, offset, a turn off (not wrapped), in
degrees or one step old, v and omega swapped, omega per step or in degrees per second and the
velocity left in base_link, and require each to be caught.

Walls (docs/walls.md): the same comparison on the corridor and the corner (configs/corridor.yaml,
configs/corner.yaml, each for both robots). The core paints the cell of every laser return on a
wall within the grid's reach occupied (GridBuilder::paint_returns with the laser's segment ids);
the driver knows no walls: it paints every return that lies outside each detection's disk grown
by person_return_margin (launch/driver_params.yaml), with the same function. The two
classifications agree by construction where
  1. every human the laser hits within reach is detected: the core's perfect detector (env.detector
     all zero) reports exactly the humans with a return within reach (CrowdEnv::observe), and the
     world gives the driver those detections;
  2. a human's returns lie on its own circle, whose radius is person_radius here (above), inside
     the grown disk;
  3. no wall return lies within person_radius + person_return_margin of a detected human: a
     person that close to a wall has the wall's returns there given to them by the driver and
     painted by the core (docs/walls.md, "On the robot"). The seeds are ones where no step comes
     that close; ``agreement`` checks 1 and 3 on every step and the test requires it, so that a
     mismatch is the driver's and never the scene's.
The negative control: the corridor played to a driver with ``static_returns`` false must differ
from the core, and only where the core painted a wall's return.

obs-orca's action (observation_t.obs_orca_action, the prior of a policy that corrects obs-orca):
in the open worlds the driver's must be the core's obs-orca of the same step
(``env.orca_actions(False, robot_orca)``, float32) within one float32 step, wherever the driver's
tracker associates the detections as the core's identities; the driver is given the variant's
robot ORCA values and scenario values (``orca_args``), and its humans are person_radius disks of
the core's own radius (above). Whether the association is the identities is judged by a
reference of the tracker's rule (``reference_matches``, greedy nearest pairs within
tracker_gate); the steps where it is not are counted and printed (none in these worlds). The
world's positions reach the driver through the laser frame ((x_h - x) + x), which rounds: hence
a float32 step rather than bit equality (cpp/ros/tests/obs_orca_test.cc compares the same code
bit for bit on 40 episodes per robot). Negative controls: the core's obs-orca one step late, with
its components swapped, and gt-orca (every human with the true velocity; on the steps where the
core's two differ, which the holonomic world has) must each be caught.
With walls the core's obs-orca avoids the walls it sees and the driver's knows none, so the wall
worlds are not compared (a policy that corrects obs-orca and was trained with walls is refused
at export).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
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

from pas import _core  # noqa: E402
from pas.config import config_to_dict, load_config  # noqa: E402
from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.infer import state_vector  # noqa: E402
from pas.deploy.lcm_tools import free_port, start_hub, stop_process  # noqa: E402
from pas.sim.envs import CrowdVectorEnv  # noqa: E402

STEPS = 8    # two full turns of the 4-frame ring
OCC = {0: 0, 1: -1, 2: 100}  # grid code -> nav_msgs/OccupancyGrid value
DRIVER_PARAMS = ROOT / "launch" / "driver_params.yaml"  # the Turtlebot's, as the launch files load
TURTLEBOT = yaml.safe_load((ROOT / "configs" / "turtlebot.yaml").read_text())
# The quaternion round trip of a heading, yaw -> (z, w) = (sin, cos)(yaw / 2) -> atan2(2 w z,
# 1 - 2 z^2), errs by at most one float64 step at |yaw| = pi (its worst error over 2e6 uniform
# angles). (v_x, v_y) = v (cos, sin) of that heading: the angle error times the Turtlebot's
# 0.5 m/s, plus four float64 roundings at 0.5 m/s (v from the core's (v_x, v_y), the products
# of the driver and of the core).
HEADING_TOL = float(np.spacing(np.pi))                            # 4.4e-16 rad
VEL_TOL = 0.5 * HEADING_TOL + 4 * float(np.spacing(0.5))          # 6.7e-16 m/s
IX, IY, IVX, IVY, IHEADING, IV, IOMEGA = range(7)                 # the core's state layout


@dataclass(frozen=True)
class Variant:
    """One robot: the core env's episode and the driver as that robot runs it."""
    kinematics: str        # holonomic or unicycle
    seed: int              # test episode
    env: dict              # core env overrides
    robot_orca: dict       # the ORCA robot's overrides
    driver: tuple          # private parameters over launch/driver_params.yaml
    rounded: tuple = ()    # state components through the quaternion (see the module docstring)
    laser_yaw_beams: int = 0  # the laser's mounting yaw on base_link, in beam increments

    @property
    def aligned(self) -> bool:
        return bool(self.env.get("grid", {}).get("heading_aligned", False))


VARIANTS = {
    # Two humans detected, one of them occluded for three steps in between.
    "holonomic": Variant("holonomic", 1025,
                         {"scenario": {"human_radius_min": 0.35, "human_radius_max": 0.35}}, {},
                         ("_kinematics:=holonomic", "_max_linear_speed:=2.0",
                          "_person_radius:=0.35")),
    # Two humans detected; the robot starts facing its goal (heading 0.90 rad) and turns both
    # ways (omega from 1 to -0.68 rad/s) while it speeds up to 0.5 m/s. On four of the eight
    # steps its heading comes back from the quaternion one float64 step (2.2e-16 rad) off.
    "unicycle": Variant("unicycle", 1052, TURTLEBOT["env"], TURTLEBOT["robot_orca"],
                        ("_kinematics:=unicycle",), (IVX, IVY, IHEADING, IV)),
    # The same episode on heading-aligned grids (each frame in the robot's axes of its own time;
    # the Turtlebot's design), the laser mounted a quarter turn to the left on base_link: the
    # driver must build the grid in base_link's axes, not the laser's.
    "unicycle-aligned": Variant("unicycle", 1052,
                                {**TURTLEBOT["env"], "grid": {"heading_aligned": True}},
                                TURTLEBOT["robot_orca"],
                                ("_kinematics:=unicycle", "_grid_heading_aligned:=true"),
                                (IVX, IVY, IHEADING, IV), laser_yaw_beams=360),
}
PARAMS = yaml.safe_load(DRIVER_PARAMS.read_text())
MARGIN = PARAMS["person_return_margin"]  # the driver's, as the launch files load it
GATE = PARAMS["tracker_gate"]


def wall_variant(layout: str, base: Variant, seed: int, driver=()) -> Variant:
    """``base``'s robot in the layout's preset (configs/<layout>.yaml's scenario over base's)."""
    scenario = yaml.safe_load((ROOT / "configs" / f"{layout}.yaml").read_text())["env"]["scenario"]
    env = dict(base.env, scenario={**base.env["scenario"], **scenario})
    return Variant(base.kinematics, seed, env, base.robot_orca, base.driver + tuple(driver),
                   base.rounded)


# Eight steps of each with people detected on every step and walls in view on all of them; the
# nearest wall return to a detected human lies 0.49 to 0.74 m beyond its radius (agreement()).
WALL_VARIANTS = {f"{layout}-{kin}": wall_variant(layout, VARIANTS[kin], 1000)
                 for layout in ("corridor", "corner") for kin in ("holonomic", "unicycle")}
STATIC_OFF = wall_variant("corridor", VARIANTS["holonomic"], 1000, ("_static_returns:=false",))


def agreement(st: dict, config, person_radius: float) -> dict:
    """Of one step: the returns within reach on a human's circle and the others (the walls'),
    the humans hit but not detected (condition 1 of the module docstring), and the wall returns
    within person_radius + MARGIN of a detected human (condition 3)."""
    (x, y), th = st["robot_position"], st["robot_heading"]
    r = st["scan"].astype(np.float64)
    n = config.laser.num_beams
    a = th - np.pi + np.arange(n) * (2 * np.pi / n)
    seen = (r > 0) & (r < min(config.grid.fov_radius, config.laser.range_max))
    r, a = r[seen], a[seen]
    end = np.stack([x + r * np.cos(a), y + r * np.sin(a)], 1)
    humans, detected = st["humans"], st["detected"].astype(bool)
    to_centre = np.linalg.norm(end[:, None] - humans[None, :, :2], axis=2)
    on = np.abs(to_centre - humans[None, :, 4]) < 1e-3  # (return, human): on its circle
    wall = ~on.any(1)
    near = to_centre[wall][:, detected] < person_radius + MARGIN
    return {"human_returns": int(on.any(1).sum()), "wall_returns": int(wall.sum()),
            "missed": int((on.any(0) & ~detected).sum()), "claimed": int(near.any(1).sum())}


def record_world(var: Variant):
    """The core's episode: per step its inputs to the driver and its own observation; the
    world's ``agreement`` per step beside the steps."""
    env = CrowdVectorEnv(1, var.env, seed_base=var.seed)
    assert env.config.scenario.kinematics == var.kinematics
    obs, _ = env.reset(seed=var.seed)
    person_radius = env.config.scenario.human_radius_max
    steps, stacks, states, agree = [], [], [], []
    obs_orca, gt_orca, ids = [], [], []
    for _ in range(STEPS):
        st = env.env_state(0)
        obs_orca.append(env.orca_actions(False, var.robot_orca)[0])
        ids.append(np.flatnonzero(st["detected"]).tolist())
        agree.append(agreement(st, env.config, person_radius))
        humans = st["humans"]
        (x, y), (vx, vy), yaw = st["robot_position"], st["robot_velocity"], st["robot_heading"]
        state = obs["state"][0].copy()
        # A unicycle's (v_x, v_y) is v along its heading; omega = dtheta / 0.25 s of a float32
        # action, so the float32 state holds it exactly. Holonomic: no v, omega.
        unicycle = var.kinematics == "unicycle"
        steps.append({"x": x, "y": y, "yaw": yaw, "vx": vx, "vy": vy,
                      "v": float(np.cos(yaw) * vx + np.sin(yaw) * vy) if unicycle else 0.0,
                      "omega": float(state[IOMEGA]) if unicycle else 0.0,
                      "people": humans[st["detected"].astype(bool), :2].tolist(),
                      "scan": st["scan"].tolist()})
        stacks.append(obs["grid"][0].copy())
        states.append(state)
        gt = env.orca_actions(True, var.robot_orca)
        gt_orca.append(gt[0])
        obs, *_ = env.step(gt)
    c = env.config
    laser = {"angle_min": -np.pi, "angle_increment": 2 * np.pi / c.laser.num_beams,
             "num_beams": c.laser.num_beams, "range_min": c.laser.range_min,
             "range_max": c.laser.range_max}
    world = {"kinematics": var.kinematics, "goal": list(st["goal"]), "laser": laser,
             "laser_yaw_beams": var.laser_yaw_beams, "grid": config_to_dict(c.grid),
             "laser_config": config_to_dict(c.laser), "person_radius": person_radius,
             "steps": steps, "agreement": agree, "obs_orca": np.stack(obs_orca).tolist(),
             "gt_orca": np.stack(gt_orca).tolist(), "ids": ids, "orca_args": orca_args(env, var)}
    return world, np.stack(stacks), np.stack(states)


def orca_args(env, var: Variant) -> list[str]:
    """The driver's obs-orca parameters for the variant's robot: its robot_orca (over the config's
    defaults) and the scenario's robot radius, radius pad and speed limit."""
    orca = config_to_dict(load_config([], [f"robot_orca.{k}={v}"
                                           for k, v in var.robot_orca.items()]).robot_orca)
    s = env.config.scenario
    values = {**{f"robot_orca_{k}": v for k, v in orca.items()}, "robot_radius": s.robot_radius,
              "orca_radius_pad": s.orca_radius_pad, "robot_max_speed": s.robot_max_speed}
    return [f"_{k}:={v!r}" for k, v in values.items()]


def reference_matches(prev: np.ndarray, cur: np.ndarray, gate: float) -> list[int]:
    """The tracker's rule (cpp/ros/include/pas_ros/person_tracker.h), slowly: per current
    detection the index of its previous one, pairs taken shortest first within the gate."""
    pairs = sorted((float(np.linalg.norm(c - q)), i, j) for i, q in enumerate(prev)
                   for j, c in enumerate(cur))
    match, used = [-1] * len(cur), set()
    for d, i, j in pairs:
        if d <= gate and i not in used and match[j] < 0:
            used.add(i)
            match[j] = i
    return match


def play_to_driver(world, var: Variant, tmp: Path):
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
        subprocess.run(["rosparam", "load", str(DRIVER_PARAMS), "/pas_driver"], env=env,
                       check=True, capture_output=True, timeout=20)
        # The test's detections always come as a PoseArray: no cluster detector behind them.
        procs.append(subprocess.Popen(
            [str(PKG / "pas_driver"), "__name:=pas_driver", f"_lcm_url:={url}",
             "_builtin_detector:=false", *world["orca_args"], *var.driver],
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


def state_mismatch(core: np.ndarray, driver: np.ndarray, rounded=()) -> str:
    """'' when the float32 states are equal, the components in ``rounded`` within one float32
    step."""
    if core.dtype != driver.dtype or core.shape != driver.shape:
        return f"driver state {driver!r} != core {core!r}"
    slack = np.zeros_like(core)
    slack[list(rounded)] = np.spacing(np.abs(core[list(rounded)]))
    if not np.all(np.abs(driver - core) <= slack):
        return f"driver state {driver!r} != core {core!r}"
    return ""


def pose_mismatch(st: dict, o, kinematics: str) -> str:
    """'' when observation_t's float64 pose, heading and velocity are the core's: exactly, but a
    unicycle's heading and (v_x, v_y) within the quaternion round trip."""
    unicycle = kinematics == "unicycle"
    fields = [("x", o.x, st["x"], 0.0), ("y", o.y, st["y"], 0.0),
              ("theta", o.theta, st["yaw"], HEADING_TOL if unicycle else 0.0),
              ("vx", o.vx, st["vx"], VEL_TOL if unicycle else 0.0),
              ("vy", o.vy, st["vy"], VEL_TOL if unicycle else 0.0)]
    if unicycle:  # a holonomic policy reads neither
        fields += [("v", o.v, st["v"], 0.0), ("omega", o.omega, st["omega"], 0.0)]
    return ", ".join(f"{name} {mine!r} != core {core!r}" for name, mine, core, tol in fields
                     if abs(mine - core) > tol)


@pytest.fixture(scope="module", params=list(VARIANTS))
def played(request, tmp_path_factory):
    var = VARIANTS[request.param]
    world, stacks, states = record_world(var)
    observations, grids = play_to_driver(world, var, tmp_path_factory.mktemp(request.param))
    return var, world, stacks, states, observations, grids


@pytest.fixture(scope="module", params=list(WALL_VARIANTS))
def played_walls(request, tmp_path_factory):
    var = WALL_VARIANTS[request.param]
    world, stacks, states = record_world(var)
    observations, grids = play_to_driver(world, var, tmp_path_factory.mktemp(request.param))
    return var, world, stacks, states, observations, grids


def test_driver_observation_equals_core(played):
    assert_equal_to_core(*played)


def test_driver_observation_with_walls_equals_core(played_walls):
    var, world = played_walls[:2]
    agree = world["agreement"]
    assert all(a["wall_returns"] > 100 for a in agree), "walls out of view"
    assert sum(a["human_returns"] > 0 for a in agree) >= STEPS // 2, "too few people seen"
    assert all(a["missed"] == 0 and a["claimed"] == 0 for a in agree), \
        f"seed {var.seed}: the classifications disagree by construction: {agree}"
    assert_equal_to_core(*played_walls)


def test_static_returns_off_is_caught(tmp_path):
    """A driver that paints people only differs from the core, on the walls' returns alone."""
    world, stacks, _ = record_world(STATIC_OFF)
    observations, _ = play_to_driver(world, STATIC_OFF, tmp_path)
    assert len(observations) == STEPS
    for k, o in enumerate(observations):
        driver = np.frombuffer(bytes(o.grid), np.uint8).reshape(4, 100, 100)
        differ = stacks[k] != driver
        assert differ[-1].sum() > 20, f"step {k}: the walls' returns not missed"
        assert (stacks[k][differ] == 2).all(), f"step {k}: differs where the core has no wall"


def assert_equal_to_core(var, world, stacks, states, observations, grids):
    assert [o.seq for o in observations] == list(range(1, STEPS + 1))
    assert {o.episode_id for o in observations} == {1}
    assert len(grids) == STEPS
    kin = {"holonomic": M.KIN_HOLONOMIC, "unicycle": M.KIN_UNICYCLE}[var.kinematics]
    for k, (o, g) in enumerate(zip(observations, grids)):
        assert (o.num_frames, o.rows, o.cols, o.kinematics) == (4, 100, 100, kin)
        assert (o.resolution, o.time_step) == (0.1, 0.25)
        driver = np.frombuffer(bytes(o.grid), np.uint8).reshape(4, 100, 100)
        assert stack_mismatch(stacks[k], driver) == "", f"step {k}: " + stack_mismatch(
            stacks[k], driver)
        st = world["steps"][k]
        assert (o.goal_x, o.goal_y) == tuple(world["goal"])
        why = pose_mismatch(st, o, var.kinematics)
        assert why == "", f"step {k}: {why}"
        s = state_vector(var.kinematics, o)
        assert state_mismatch(states[k], s, var.rounded) == "", f"step {k}: " + state_mismatch(
            states[k], s, var.rounded)
        # RViz's grid: the newest frame, row-major with rows along +y, origin at the cell (0, 0)
        # corner, robot-centred.
        newest = np.vectorize(OCC.get)(stacks[k][-1]).astype(np.int8)
        occ = np.asarray(g["data"], np.int8).reshape(g["height"], g["width"])
        assert (g["width"], g["height"]) == (100, 100) and abs(g["resolution"] - 0.1) < 1e-7
        assert np.array_equal(occ, newest), f"step {k}: /pas_driver/grid differs"
        if not var.aligned:
            assert g["origin"] == [st["x"] - 5.0, st["y"] - 5.0] and g["origin_yaw"] == 0.0
        else:  # turned with the robot about its centre (to the float64 rounding of the turn)
            c, s = np.cos(o.theta), np.sin(o.theta)
            corner = [st["x"] - 5.0 * (c - s), st["y"] - 5.0 * (s + c)]
            assert np.allclose(g["origin"], corner, rtol=0, atol=1e-12), (g["origin"], corner)
            assert abs(g["origin_yaw"] - o.theta) < 1e-12, (g["origin_yaw"], o.theta)


def rendered_stacks(world, aligned: bool, view) -> np.ndarray:
    """The core's grid builder (pas._core.GridBuilder, whose code the env and the driver paint
    with) on the world's steps: per step k the stack of frames j = k-3 .. k, oldest first, the
    first frame standing in before the episode's start; frame j painted at the robot's position
    of step j with that step's detections, from ``view(j, k)`` = (heading [rad], ranges in the
    frame of that heading)."""
    builder = _core.GridBuilder(dict(world["grid"], heading_aligned=aligned),
                                world["laser_config"])
    r = world["person_radius"]

    def frame(j: int, k: int) -> np.ndarray:
        st = world["steps"][j]
        heading, ranges = view(j, k)
        people = np.array([[x, y, r] for x, y in st["people"]], np.float64).reshape(-1, 3)
        return builder.observation_from_scan([st["x"], st["y"]], heading,
                                             np.asarray(ranges, np.float32), people)

    return np.stack([np.stack([frame(max(j, 0), k) for j in range(k - 3, k + 1)])
                     for k in range(STEPS)])


@pytest.mark.parametrize("played", [k for k, v in VARIANTS.items() if v.aligned], indirect=True)
def test_heading_aligned_controls_are_caught(played):
    """On heading-aligned grids the core paints each frame once, in the robot's heading of its
    own time, and keeps it (CrowdEnv::observe): the core's builder reproduces the core's stacks
    that way, and every other plausible rule gives other stacks: the map's axes (the model's
    heading_aligned lost), the older frames re-rendered in the newest heading, the heading
    negated or one step old, the laser's axes instead of base_link's, and the laser's scan taken
    as base_link's (its mounting yaw ignored)."""
    var, world, stacks = played[:3]
    steps, inc, m = world["steps"], world["laser"]["angle_increment"], world["laser_yaw_beams"]
    assert m % world["laser"]["num_beams"], "the laser is mounted straight: its controls are empty"

    def yaw(j: int) -> float:
        return steps[j]["yaw"]

    def scan(j: int, to: float | None = None) -> np.ndarray:
        """Step j's ranges (base_link's beams) in the frame of heading `to`, nearest beam."""
        r = np.asarray(steps[j]["scan"], np.float32)
        return r if to is None else np.roll(r, -round((to - yaw(j)) / inc))

    own = rendered_stacks(world, True, lambda j, k: (yaw(j), scan(j)))
    for k in range(STEPS):
        assert stack_mismatch(stacks[k], own[k]) == "", f"step {k}: the reference is not the core"
    turns = [abs(yaw(k) - yaw(k - 3)) for k in range(3, STEPS)]
    assert max(turns) > 0.2, f"the robot turned at most {max(turns):.2f} rad over a stack"
    def laser(j: int) -> float:
        return yaw(j) + m * inc  # the laser's heading in the map

    controls = {
        "map axes": rendered_stacks(world, False, lambda j, k: (yaw(j), scan(j))),
        "older frames re-rendered in the newest heading":
            rendered_stacks(world, True, lambda j, k: (yaw(k), scan(j, yaw(k)))),
        "heading negated": rendered_stacks(world, True, lambda j, k: (-yaw(j), scan(j))),
        "heading one step old":
            rendered_stacks(world, True, lambda j, k: (yaw(max(j - 1, 0)), scan(j))),
        "the laser's axes":
            rendered_stacks(world, True, lambda j, k: (laser(j), scan(j, laser(j)))),
        "the laser's scan as base_link's":
            rendered_stacks(world, True, lambda j, k: (yaw(j), scan(j, laser(j)))),
    }
    for name, bad in controls.items():
        differ = [k for k in range(STEPS) if stack_mismatch(stacks[k], bad[k])]
        assert differ, f"{name} not caught"
        print(f"{name}: caught on steps {differ}; step {differ[-1]}: "
              f"{stack_mismatch(stacks[differ[-1]], bad[differ[-1]])}")


def obs_orca_mismatch(driver, core) -> str:
    """'' when the driver's float64 action is the core's float32 one within one float32 step."""
    core = np.asarray(core, np.float32)
    tol = np.spacing(np.abs(core)).astype(np.float64)
    diff = np.abs(np.asarray(driver, np.float64) - core.astype(np.float64))
    return "" if np.all(diff <= tol) else f"driver {list(driver)} != core {core.tolist()}"


def associated(world) -> list[bool]:
    """Per step: whether the tracker's rule pairs the detections as the core's identities."""
    out, prev_ids, prev = [], [], np.zeros((0, 2))
    for k, st in enumerate(world["steps"]):
        cur = np.asarray(st["people"], np.float64).reshape(-1, 2)
        want = [prev_ids.index(h) if h in prev_ids else -1 for h in world["ids"][k]]
        out.append(reference_matches(prev, cur, GATE) == want)
        prev_ids, prev = world["ids"][k], cur
    return out


def test_driver_obs_orca_action_equals_the_cores(played):
    var, world, _, _, observations, _ = played
    ok = associated(world)
    same = sum(np.array_equal(np.float32(o.obs_orca_action), np.float32(c))
               for o, c in zip(observations, world["obs_orca"]))
    print(f"{var.kinematics}: association differs from the core's identities on "
          f"{ok.count(False)} of {len(ok)} steps; the driver's action in float32 is the core's "
          f"exactly on {same}")
    tracked = sum(h in world["ids"][k - 1] for k in range(1, STEPS) for h in world["ids"][k])
    assert tracked >= STEPS, "too few people seen on consecutive steps: velocities untested"
    for k, o in enumerate(observations):
        if ok[k]:
            why = obs_orca_mismatch(o.obs_orca_action, world["obs_orca"][k])
            assert why == "", f"step {k}: {why}"
    assert ok.count(False) <= STEPS // 4
    # Negative controls: a step late, the components swapped, gt-orca instead of obs-orca (on
    # the steps where the core's two differ: a human unseen, or seen for the first time).
    driver = [o.obs_orca_action for o in observations]
    core, gt = world["obs_orca"], world["gt_orca"]
    controls = {"one step late": [(k, core[k - 1]) for k in range(1, STEPS)],
                "components swapped": [(k, core[k][::-1]) for k in range(STEPS)],
                "gt-orca": [(k, gt[k]) for k in range(STEPS) if obs_orca_mismatch(gt[k], core[k])]}
    if var.kinematics == "holonomic":
        assert controls["gt-orca"], "gt-orca and obs-orca never differ: the control is empty"
    for name, cases in controls.items():
        if not cases:
            continue
        assert any(obs_orca_mismatch(driver[k], c) for k, c in cases if ok[k]), \
            f"{name} not caught"


def test_negative_controls_are_caught(played):
    """Every plausible wiring error changes what the comparison sees."""
    var, _, stacks, states, observations, _ = played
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
    moving = [k for k in range(STEPS)
              if abs(states[k][IVX]) > 0.01 and abs(states[k][IVY]) > 0.01]
    assert moving, "no step with both velocity components non-zero"
    k = moving[-1]
    if var.kinematics == "unicycle":
        heading, omega = states[:, IHEADING], states[:, IOMEGA]
        assert np.ptp(heading) > 0.2 and abs(heading).min() > 0.5, "the robot did not turn"
        assert (omega > 0.1).any() and (omega < -0.1).any(), "the robot did not turn both ways"
        # A step turning at speed (v, omega distinct), its heading changed since the step before.
        k = max(j for j in moving if j > 0 and abs(omega[j]) > 0.1 and
                abs(states[j][IV] - omega[j]) > 0.1 and abs(heading[j] - heading[j - 1]) > 0.01)
    s = state_vector(var.kinematics, observations[k])

    def changed(parts: dict) -> np.ndarray:
        bad = s.copy()
        bad[list(parts)] = list(parts.values())
        return bad

    rest = list(range(IVY + 1, len(s)))  # a unicycle's heading, v, omega
    controls = {"vx, vy swapped": s[[IX, IY, IVY, IVX, *rest]],
                "x, y swapped": s[[IY, IX, IVX, IVY, *rest]],
                "goal minus robot": changed({IX: -s[IX], IY: -s[IY]}),
                "centimetres": s * np.float32(100),
                "float64": s.astype(np.float64)}
    if var.kinematics == "unicycle":
        th, v, w = s[IHEADING], s[IV], s[IOMEGA]
        previous = state_vector(var.kinematics, observations[k - 1])[IHEADING]
        controls.update({
            "heading negated": changed({IHEADING: -th}),
            "heading offset by pi / 2": changed({IHEADING: th + np.pi / 2}),
            "heading a turn off (not wrapped to (-pi, pi])": changed({IHEADING: th + 2 * np.pi}),
            "heading in degrees": changed({IHEADING: np.degrees(th)}),
            "heading one step old": changed({IHEADING: previous}),
            "v, omega swapped": changed({IV: w, IOMEGA: v}),
            "omega per step (rad per 0.25 s)": changed({IOMEGA: w * 0.25}),
            "omega in degrees per second": changed({IOMEGA: np.degrees(w)}),
            "velocity in base_link": changed({IVX: v, IVY: 0.0}),
        })
    for name, bad in controls.items():
        assert state_mismatch(states[k], bad, var.rounded), f"{name} not caught"
