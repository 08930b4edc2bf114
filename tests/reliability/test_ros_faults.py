"""Fault injection on the simulated deployment chain with real processes (slow; PAS_SLOW=1).

Kinds: end-to-end fault-injection tests on the chain of tests/test_ros_chain.py (roscore,
launch/sim.launch with the fake robot, pas_driver and the lcm hub; pas.infer). What they inject
and expect (RELIABILITY.md, "driver" and "LCM"):
  * NaN, inf and wrong-frame goals: rejected with a reason, the driver stays up;
  * malformed LaserScans (NaN increment, empty, wrong count) at 20 Hz: rejected and counted,
    observations keep flowing from the good scans;
  * frozen sensors (SIGSTOP of the fake robot: scan, odometry and TF freeze): zero velocity
    within scan_timeout + one publish period, nothing but zeros while frozen;
  * frozen inference plus replayed and duplicated old commands (SIGSTOP of pas.infer, then its
    own captured velocity_cmd_t re-sent at 40 Hz): the robot never moves on them;
  * after SIGCONT the chain drives again (fresh inputs and valid commands).
The tests share one chain and run in file order.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import time

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.ros]

from helpers import SLOW  # noqa: E402

if not SLOW:
    pytest.skip("slow reliability test: run with PAS_SLOW=1", allow_module_level=True)

from test_ros_chain import M, chain, _connect  # noqa: E402,F401  (module-scoped chain fixture)

SCAN_TIMEOUT, PUBLISH_PERIOD = 0.5, 1 / 20.0  # launch/driver_params.yaml


def _pid(env, node):
    out = subprocess.run(["rosnode", "info", node], env=env, capture_output=True, text=True,
                         timeout=20).stdout
    m = re.search(r"Pid: (\d+)", out)
    return int(m.group(1)) if m else None


def _log(chain):
    return (chain["tmp"] / "launch.log").read_text()


def _pub(env, topic, typ, msg, rate=None, once=True):
    args = ["rostopic", "pub"] + (["-r", str(rate)] if rate else ["-1"] if once else []) + \
           [topic, typ, msg]
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _stop(p):
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


def _drive_to(chain, x, y, timeout=20.0):
    """Publishes a goal and waits until cmd_vel shows the robot driving fast."""
    log = chain["procs"]["cmd_vel"]
    n0 = len(log.rows)
    pub = _pub(chain["env"], "/move_base_simple/goal", "geometry_msgs/PoseStamped",
               f"{{header: {{frame_id: map}}, pose: {{position: {{x: {x}, y: {y}}}, "
               "orientation: {w: 1.0}}}")
    end = time.monotonic() + timeout
    try:
        while time.monotonic() < end:
            rows = log.rows[max(n0, len(log.rows) - 3):]
            if len(rows) == 3 and all(math.hypot(r[1], r[2]) > 0.3 for r in rows):
                return
            time.sleep(0.02)
        pytest.fail(f"the robot did not start towards ({x}, {y})")
    finally:
        _stop(pub)


def test_nan_inf_and_wrong_frame_goals_are_rejected_fault_test(chain):
    env = chain["env"]
    for msg in ["{header: {frame_id: map}, pose: {position: {x: .nan, y: 1.0}, orientation: {w: 1.0}}}",
                "{header: {frame_id: map}, pose: {position: {x: 1.0, y: .inf}, orientation: {w: 1.0}}}",
                "{header: {frame_id: map}, pose: {position: {x: 1.0, y: 1.0}, orientation: {w: .nan}}}",
                "{header: {frame_id: odom_typo}, pose: {position: {x: 1.0, y: 1.0}, orientation: {w: 1.0}}}"]:
        p = _pub(env, "/move_base_simple/goal", "geometry_msgs/PoseStamped", msg)
        time.sleep(1.5)
        _stop(p)
    log = _log(chain)
    assert len(re.findall(r"goal rejected \(non-finite\)", log)) >= 3, log[-2000:]
    assert "goal rejected (frame 'odom_typo'" in log
    assert chain["procs"]["launch"].poll() is None


def test_malformed_scans_are_rejected_and_counted_fault_test(chain):
    env = chain["env"]
    lc = _connect(chain["url"])
    obs = []
    lc.subscribe(M.OBS_CHANNEL, lambda c, d: obs.append(time.time()))
    _drive_to(chain, 4.0, 4.0)  # observations flow while a goal is active
    bad = [_pub(env, "/scan", "sensor_msgs/LaserScan",
                "{header: {frame_id: laser}, angle_min: 0.0, angle_increment: .nan, "
                "angle_max: 1.0, range_min: 0.1, range_max: 10.0, ranges: [1.0, 2.0, 3.0]}", rate=20),
           _pub(env, "/scan", "sensor_msgs/LaserScan",
                "{header: {frame_id: laser}, angle_min: -3.14, angle_increment: 0.01, "
                "angle_max: 3.14, range_min: 0.1, range_max: 10.0, ranges: [1.0, 2.0]}", rate=20)]
    end = time.monotonic() + 6.0
    while time.monotonic() < end:
        lc.handle_timeout(50)
    for p in bad:
        _stop(p)
    log = _log(chain)
    counts = [int(n) for n in re.findall(r"scan rejected \([^)]*\), (\d+) so far", log)]
    assert counts and max(counts) >= 20, log[-2000:]
    assert len(obs) >= 8, f"only {len(obs)} observations while bad scans flowed"
    assert chain["procs"]["launch"].poll() is None


def test_frozen_sensors_stop_the_robot_fault_test(chain):
    env, log = chain["env"], chain["procs"]["cmd_vel"]
    robot = _pid(env, "/fake_robot")
    assert robot
    _drive_to(chain, -4.0, 4.0)
    t_stop = time.time()
    os.kill(robot, signal.SIGSTOP)  # scan, odometry and TF all freeze
    try:
        time.sleep(2.0)
    finally:
        os.kill(robot, signal.SIGCONT)
    after = [r for r in log.rows if t_stop < r[0] < t_stop + 2.0]
    zeros = [r for r in after if r[1] == 0 and r[2] == 0 and r[3] == 0]
    assert len(zeros) >= 10, f"{len(zeros)} zero Twists while the sensors were frozen"
    t_zero = zeros[0][0]
    assert t_zero - t_stop <= SCAN_TIMEOUT + PUBLISH_PERIOD + 0.1, \
        f"first zero {1e3 * (t_zero - t_stop):.0f} ms after the freeze"
    assert all(r in zeros for r in after if r[0] >= t_zero), "motion on frozen sensors"
    _drive_to(chain, 4.0, -4.0)  # and it recovers on fresh inputs


def test_frozen_inference_and_replayed_commands_never_move_the_robot_fault_test(chain):
    env, procs, log = chain["env"], chain["procs"], chain["procs"]["cmd_vel"]
    lc = _connect(chain["url"])
    captured = []
    lc.subscribe(M.CMD_CHANNEL, lambda c, d: captured.append(d))
    _drive_to(chain, -4.0, -4.0)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        lc.handle_timeout(20)
    assert len(captured) >= 5
    infer = procs["infer"].pid
    t_freeze = time.time()
    os.kill(infer, signal.SIGSTOP)  # frozen seq: no new command
    try:
        end = time.monotonic() + 3.0
        k = 0
        while time.monotonic() < end:  # replay the old commands, each twice (duplicates)
            d = captured[k % len(captured)]
            lc.publish(M.CMD_CHANNEL, d)
            lc.publish(M.CMD_CHANNEL, d)
            k += 1
            lc.handle_timeout(25)
    finally:
        os.kill(infer, signal.SIGCONT)
    after = [r for r in log.rows if t_freeze + 0.3 < r[0] < t_freeze + 3.0]
    moving = [r for r in after if r[1] != 0 or r[2] != 0 or r[3] != 0]
    assert not moving, f"{len(moving)} non-zero Twists on replayed commands"
    # An empty window proves nothing: the driver must have been heard stopping the robot
    # (zeros at 20 Hz for the zero hold of 1 s, some of it inside the window).
    assert len(after) >= 10, f"only {len(after)} Twists while inference was frozen"
    assert "command refused" in _log(chain)
    _drive_to(chain, 4.0, 4.0)  # fresh commands after SIGCONT drive it again
    assert procs["launch"].poll() is None and procs["infer"].poll() is None
