"""Offline replay equals the live driver (an align test), and its commands are the policy's.

The simulated chain runs with real processes: roscore on 127.0.0.1, launch/sim.launch (fake
robot, pas_driver, tcpq hub) with ``record_bag:=`` (rosbag record of the driver's inputs and its
receipt log), and pas.infer on the scripted goal-seeker policy, started by the test. A goal is
given once the recorder is connected to every input and to the receipt log. The test listens on
LCM to every observation the driver sends and every command pas.infer answers, until the robot
has reached the goal. Then ``python -m pas.replay`` rebuilds the observations from the bag
through the driver's own code (pas_replay, in the driver's receipt order) and runs the policy on
them:

- the rebuilt observations equal the live ones value for value (seq, stamp, episode, pose,
  velocity, goal, geometry, every grid cell), in the same number, and every receipt of the log
  found its message;
- commands.csv equals the policy run here on those observations, and pas.infer's live answers;
- the animation has one frame per observation.

Negative control: the same bag with the scan of one observation removed gives another stream,
the comparison says where, and the summary counts the receipt without its message. Order
control: the same bag with the recorder's receipt times of every input shuffled by up to 40 ms
and every PoseArray moved to just after its scan still gives the live stream (the receipts
decide the order and the times); without the receipt log the same bag replays in its own
order, says so, and gives another stream. Every process is stopped by PID (process group) in a
finally block.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import time
import xmlrpc.client
from pathlib import Path

import numpy as np
import pytest
from ros_build import ros_package_dir

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
ROS_PYTHON = "/usr/bin/python3"  # Debian's rospy and rosbag live here, not in the test's Python
PKG = ros_package_dir()
if PKG is None or not (PKG / "pas_replay").is_file() or shutil.which("roscore") is None or \
        shutil.which("roslaunch") is None or not Path(ROS_PYTHON).is_file():
    pytest.skip("needs roscore/roslaunch, Debian's rospy and rosbag, and the CMake build of "
                "pas_driver and pas_replay (build*/ros/pas_ros)", allow_module_level=True)
lcm = pytest.importorskip("lcm")
pytest.importorskip("torch")

from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.infer import PolicyRunner, action_to_command  # noqa: E402
from pas.deploy.lcm_tools import free_port, stop_process  # noqa: E402
from pas.deploy.replay import (DEFAULT_PARAMS, driver_arguments, order_note,  # noqa: E402
                               read_observation_log, rebuild_observations)
from test_ros_chain import _connect, _stop_group, start_roscore  # noqa: E402

RECORDER = "/record_driver_inputs"  # the rosbag record node of the launch files
RECEIPTS = "/pas_driver/receipts"   # the driver's receipt log ("pas_driver/receipts" in the bag)
INPUTS = ["/scan", "/dr_spaam_detections", "/odom", "/tf", "/tf_static",
          "/move_base_simple/goal"]
PERSON_RADIUS = "0.35"  # sim.launch's value for the holonomic robot
FIELDS = ["seq", "utime", "episode_id", "kinematics", "x", "y", "theta", "vx", "vy", "v",
          "omega", "goal_x", "goal_y", "obs_orca_action", "time_step", "resolution", "num_frames",
          "rows", "cols", "num_cells"]

# Publishes one goal at the origin in map, 50 ms (half a scan period) after a scan, once both
# the driver and the recorder are connected to it; run with Debian's rospy.
GOAL_AFTER_SCAN = """
import sys, time, rospy
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import LaserScan
rospy.init_node("replay_test_goal", disable_signals=True)
pub = rospy.Publisher("move_base_simple/goal", PoseStamped, queue_size=1)
end = time.monotonic() + 20
while pub.get_num_connections() < 2:
    if time.monotonic() > end:
        sys.exit("the driver and the recorder did not subscribe to the goal")
    time.sleep(0.02)
rospy.wait_for_message("scan", LaserScan, timeout=10)
time.sleep(0.05)
g = PoseStamped()
g.header.frame_id, g.header.stamp = "map", rospy.Time.now()
g.pose.orientation.w = 1.0
pub.publish(g)
time.sleep(0.5)
"""

# Copies the bag without the scan whose stamp is argv[3] [us, as observation_t.utime] (topics as
# the launch file names them: rosbag record keeps relative names).
DROP_SCAN = """
import sys, rosbag
with rosbag.Bag(sys.argv[2], "w") as out:
    for topic, msg, t in rosbag.Bag(sys.argv[1]).read_messages():
        if topic.lstrip("/") == "scan" and msg.header.stamp.to_nsec() // 1000 == int(sys.argv[3]):
            continue
        out.write(topic, msg, t)
"""

# Copies the bag with the recorder's order and times of the inputs changed, the receipt log
# (argv[3]) unchanged: every input's receipt time moved by a random offset within +-40 ms
# (seeded), then every PoseArray to 1 us after the scan of its stamp (a detector that answers
# after its scan, as DR-SPAAM does). Prints how many PoseArrays moved, and how many neighbours
# in the new order (of different topics) the recorder had received the other way round.
SHUFFLE_INPUTS = """
import random, sys, rosbag, rospy
rng = random.Random(7)
msgs = [[topic, m, t] for topic, m, t in rosbag.Bag(sys.argv[1]).read_messages()]
inputs = [i for i, (topic, m, t) in enumerate(msgs) if topic != sys.argv[3]]
for i in inputs:
    msgs[i][2] += rospy.Duration(0, rng.randrange(-40000000, 40000000))
scan_time = {m.header.stamp: t for topic, m, t in msgs if topic.lstrip("/") == "scan"}
moved = 0
for entry in msgs:
    if entry[0].lstrip("/") == "dr_spaam_detections" and entry[1].header.stamp in scan_time:
        entry[2], moved = scan_time[entry[1].header.stamp] + rospy.Duration(0, 1000), moved + 1
order = sorted(inputs, key=lambda i: msgs[i][2])
swapped = sum(a > b and msgs[a][0] != msgs[b][0] for a, b in zip(order, order[1:]))
with rosbag.Bag(sys.argv[2], "w") as out:
    for topic, m, t in msgs:
        out.write(topic, m, t)
print(moved, swapped)
"""

# Copies the bag without the topic argv[3] (a bag recorded before the driver had a receipt log).
DROP_TOPIC = """
import sys, rosbag
with rosbag.Bag(sys.argv[2], "w") as out:
    for topic, msg, t in rosbag.Bag(sys.argv[1]).read_messages():
        if topic != sys.argv[3]:
            out.write(topic, msg, t)
"""


def _recorder_connected(master: str) -> bool:
    """Whether the recorder is subscribed to every driver input and connected to the publishers
    of all but the goal (whose publisher the goal script waits for) and of the receipt log (ROS
    master and slave APIs: getBusInfo lists [id, publisher, direction, transport, topic,
    connected, ...])."""
    api = xmlrpc.client.ServerProxy(master)
    _, _, state = api.getSystemState("/replay_test")
    subs = {topic: nodes for topic, nodes in state[1]}
    if not all(RECORDER in subs.get(t, []) for t in INPUTS + [RECEIPTS]):
        return False
    code, _, uri = api.lookupNode("/replay_test", RECORDER)
    if code != 1:
        return False
    links = xmlrpc.client.ServerProxy(uri).getBusInfo("/replay_test")[2]
    inbound = {link[4] for link in links if link[2] == "i" and link[5]}
    return set(INPUTS[:-1] + [RECEIPTS]) <= inbound


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(live observations, live commands by obs_seq, bag, model, tmp) of one goal."""
    tmp = tmp_path_factory.mktemp("replay")
    model, bag = tmp / "goal_seeker.ts", tmp / "inputs.bag"
    pyenv = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(ROOT / "python"), os.environ.get("PYTHONPATH")) if p))
    export = subprocess.run([sys.executable, "-m", "pas.export", "--goal-seeker", "--out",
                             str(model)], env=pyenv, capture_output=True, text=True, timeout=120)
    assert export.returncode == 0, export.stderr[-2000:]
    ros_port, lcm_port = free_port(), free_port()
    master = f"http://127.0.0.1:{ros_port}"
    env = dict(pyenv, ROS_MASTER_URI=master, ROS_IP="127.0.0.1", ROS_HOSTNAME="127.0.0.1",
               ROS_HOME=str(tmp / "ros_home"), PYTHONUNBUFFERED="1",
               ROS_PACKAGE_PATH=f"{PKG.parent}:{os.environ.get('ROS_PACKAGE_PATH', '/usr/share')}")
    url = f"tcpq://127.0.0.1:{lcm_port}"
    procs = {}
    observations, commands = [], {}
    try:
        procs["roscore"] = start_roscore(ros_port, env)
        procs["launch"] = subprocess.Popen(
            ["roslaunch", str(ROOT / "launch" / "sim.launch"), "with_infer:=false",
             "auto_goal:=false", f"lcm_port:={lcm_port}", "kinematics:=holonomic",
             f"model:={model}", f"record_bag:={bag}"],
            env=env, stdout=open(tmp / "launch.log", "w"), stderr=subprocess.STDOUT,
            start_new_session=True)
        procs["infer"] = subprocess.Popen(
            [sys.executable, "-m", "pas.infer", "--model", str(model), "--lcm-url", url],
            env=env, stdout=open(tmp / "infer.log", "w"), stderr=subprocess.STDOUT,
            start_new_session=True)
        lc = _connect(url)
        ready = []
        lc.subscribe(M.HEARTBEAT_CHANNEL, lambda c, d: ready.append(M.decode_heartbeat(d).state))
        lc.subscribe(M.OBS_CHANNEL, lambda c, d: observations.append(M.decode_observation(d)))

        def on_cmd(channel, data):
            cmd = M.decode_velocity_cmd(data)
            commands.setdefault(cmd.obs_seq, (cmd.vx, cmd.vy, cmd.v, cmd.omega))

        lc.subscribe(M.CMD_CHANNEL, on_cmd)
        end = time.monotonic() + 40
        while 2 not in ready or not _recorder_connected(master):
            assert time.monotonic() < end, "pas.infer not ready or the recorder not connected"
            assert procs["launch"].poll() is None, (tmp / "launch.log").read_text()[-2000:]
            lc.handle_timeout(100)
        procs["goal"] = subprocess.Popen([ROS_PYTHON, "-c", GOAL_AFTER_SCAN], env=env,
                                         stdout=open(tmp / "goal.log", "w"),
                                         stderr=subprocess.STDOUT, start_new_session=True)
        # Until the goal is reached: observations stop (the goal-seeker needs ~5 s for 6 m).
        end, last = time.monotonic() + 30, time.monotonic()
        while time.monotonic() < end:
            n = len(observations)
            lc.handle_timeout(50)
            if len(observations) > n:
                last = time.monotonic()
            if len(observations) >= 5 and time.monotonic() - last > 1.5:
                break
        assert procs["goal"].wait(10) == 0, (tmp / "goal.log").read_text()
    finally:
        for name in ("goal", "infer"):
            stop_process(procs.get(name))
        _stop_group(procs.get("launch"))
        _stop_group(procs.get("roscore"))
    assert "reached" in (tmp / "launch.log").read_text(), "the goal was not reached"
    assert bag.is_file(), "rosbag record did not close the bag"
    return observations, commands, bag, model, tmp


def mismatch(live, replayed) -> str:
    """'' when the observation streams are equal value for value, else the first difference."""
    if len(live) != len(replayed):
        return f"{len(replayed)} observations replayed, {len(live)} live"
    for a, b in zip(live, replayed):
        for f in FIELDS:
            if getattr(a, f) != getattr(b, f):
                return (f"observation {a.seq}: {f} {getattr(b, f)!r} replayed, "
                        f"{getattr(a, f)!r} live")
        ga, gb = np.frombuffer(bytes(a.grid), np.uint8), np.frombuffer(bytes(b.grid), np.uint8)
        if not np.array_equal(ga, gb):
            return f"observation {a.seq}: {int(np.sum(ga != gb))} grid cells differ"
    return ""


def test_replay_equals_live_driver_and_policy(recorded):
    live, live_cmds, bag, model, tmp = recorded
    assert [o.seq for o in live] == list(range(1, len(live) + 1)) and len(live) >= 10
    out = tmp / "out"
    r = subprocess.run([sys.executable, "-m", "pas.replay", str(bag), "--model", str(model),
                        "--out", str(out), "--set", f"person_radius={PERSON_RADIUS}"],
                       env=dict(os.environ, PYTHONPATH=str(ROOT / "python")),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((out / "replay.json").read_text())["pas_replay"]
    assert summary["order"] == "receipts" and "not exact" not in r.stderr, r.stderr[-3000:]
    assert summary["unmatched_receipts"] == "0" and summary["missed_receipts"] == "0"
    assert int(summary["ticks"]) > 0
    replayed = [st.obs for st in read_observation_log(out / "observations.lcmlog")]
    assert mismatch(live, replayed) == ""
    # Commands: the policy on the rebuilt observations, and what pas.infer answered live.
    with open(out / "commands.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["obs_seq"]) for r in rows] == [o.seq for o in replayed]
    runner = PolicyRunner(model, threads=1)
    for o, row in zip(replayed, rows):
        written = tuple(float(row[k]) for k in ("vx", "vy", "v", "omega"))
        assert written == action_to_command("holonomic", runner.step(o), o, runner.limits)
        assert written == live_cmds[o.seq], f"observation {o.seq}: pas.infer answered otherwise"
    assert float(rows[0]["stamp"]) == replayed[0].utime * 1e-6
    import imageio.v3 as iio
    assert iio.improps(out / "replay.gif", index=None).shape[0] == len(replayed)


def test_dropped_scan_changes_the_stream(recorded):
    """Negative control: the bag without the scan of observation 3."""
    live, _, bag, model, tmp = recorded
    cut = tmp / "cut.bag"
    r = subprocess.run([ROS_PYTHON, "-c", DROP_SCAN, str(bag), str(cut),
                        str(live[2].utime)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    out = tmp / "cut_out"
    out.mkdir()
    args = driver_arguments(model, ROOT / DEFAULT_PARAMS, [f"person_radius={PERSON_RADIUS}"])
    steps, cut_summary = rebuild_observations(cut, out, PKG / "pas_replay", args)
    full, full_summary = rebuild_observations(bag, out, PKG / "pas_replay", args)
    scans = [int(s["messages"][s["topics"]["scan"]]) for s in (cut_summary, full_summary)]
    assert scans[0] == scans[1] - 1
    # The driver's receipt of that scan names a message the bag no longer has.
    assert cut_summary["unmatched_receipts_by_input"] == {"scan": "1"}
    assert "1 of the driver's" in order_note(cut_summary)
    assert mismatch(live, [st.obs for st in full]) == ""
    why = mismatch(live, [st.obs for st in steps])
    assert why.startswith("observation 3:") and "utime" in why, why


def test_the_receipts_decide_the_order(recorded):
    """The bag with the recorder's order and times of the inputs shuffled (within 40 ms, and
    every PoseArray after its scan) gives the live stream: the driver's receipts decide the
    order, the times and the ticks. The same bag without the log replays in its own order, says
    so, and gives another stream (the shuffle matters)."""
    live, _, bag, model, tmp = recorded
    shuffled, old = tmp / "shuffled.bag", tmp / "shuffled_no_receipts.bag"
    r = subprocess.run([ROS_PYTHON, "-c", SHUFFLE_INPUTS, str(bag), str(shuffled),
                        RECEIPTS.lstrip("/")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    moved, swapped = map(int, r.stdout.split())
    assert moved >= len(live), "fewer PoseArrays moved than observations"
    assert swapped >= 50, f"only {swapped} messages changed order"
    args = driver_arguments(model, ROOT / DEFAULT_PARAMS, [f"person_radius={PERSON_RADIUS}"])
    out = tmp / "shuffled_out"
    out.mkdir()
    steps, summary = rebuild_observations(shuffled, out, PKG / "pas_replay", args)
    assert summary["order"] == "receipts" and order_note(summary) is None, summary
    assert mismatch(live, [st.obs for st in steps]) == ""

    r = subprocess.run([ROS_PYTHON, "-c", DROP_TOPIC, str(shuffled), str(old),
                        RECEIPTS.lstrip("/")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    steps, summary = rebuild_observations(old, out, PKG / "pas_replay", args)
    assert summary["order"] == "bag" and "receipts" not in summary["topics"], summary
    assert "recorder's order" in order_note(summary)
    assert mismatch(live, [st.obs for st in steps]) != ""
