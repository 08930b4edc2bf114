"""The simulated deployment chain with real processes: roscore on 127.0.0.1, launch/sim.launch
(fake robot + pas_driver + tcpq hub), and pas.infer started by the test so that it can kill it.

The policy is the shipped learned one (docs/results/pas_vae, holonomic, exported here with
``python -m pas.export``): it drives the fake robot through the crowd of episode seed 1000 on the
grid stack the driver builds from the scan and the detections (tests/test_obs_parity.py shows that
stack equals the core env's). Kinds: end-to-end tests (the robot reaches its goal; hostile LCM messages on both channels are
rejected and counted and neither process dies; killing the inference process gives zero velocity
within 250 ms of its last command, then zeros at >= 10 Hz for 1 s). cmd_vel is observed
independently with ``rostopic echo`` (Debian's rospy), the robot's ground truth from the fake
robot's trace, the inference process's commands from LCM. Every process is stopped by PID in a
finally block. Needs the CMake build (pas_driver, pas_fake_robot in <build>/ros/pas_ros) and ROS.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from ros_build import ros_package_dir

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
ZERO_HOLD = 1.0  # launch/driver_params.yaml: after a stop, zeros this long, then silence [s]
SHIPPED = ROOT / "docs" / "results" / "pas_vae"  # the shipped holonomic learned policy
SEED = 1000  # its test episode 1000: the core env's run reaches the goal in 12.5 s


PKG = ros_package_dir()
if PKG is None or shutil.which("roscore") is None or shutil.which("roslaunch") is None:
    pytest.skip("needs roscore/roslaunch and the CMake build of pas_driver (build*/ros/pas_ros)",
                allow_module_level=True)

lcm = pytest.importorskip("lcm")
torch = pytest.importorskip("torch")

from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.lcm_tools import free_port, stop_process  # noqa: E402


def _stop_group(proc, timeout=10.0):
    """SIGINT to the process group (roslaunch shuts its nodes down), then SIGKILL."""
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout)


class TopicLog:
    """``rostopic echo -p`` of a Twist topic in a thread: (receipt wall time, vx, vy, wz)."""

    def __init__(self, topic, env):
        self.rows: list[tuple[float, float, float, float]] = []
        self.proc = subprocess.Popen(["rostopic", "echo", "-p", "--nostr", topic], env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, bufsize=1, start_new_session=True)
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith("%"):
                continue
            f = line.strip().split(",")
            try:  # %time,linear.x,linear.y,linear.z,angular.x,angular.y,angular.z
                self.rows.append((time.time(), float(f[1]), float(f[2]), float(f[6])))
            except (IndexError, ValueError):
                pass

    def stop(self):
        _stop_group(self.proc, 5)


def start_roscore(port: int, env: dict) -> subprocess.Popen:
    """roscore on 127.0.0.1:port in its own process group, once it answers (stop: _stop_group)."""
    proc = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    end = time.monotonic() + 30
    while subprocess.run(["rosparam", "list"], env=env, capture_output=True,
                         timeout=10).returncode != 0:
        if time.monotonic() > end:
            _stop_group(proc)
            raise AssertionError("roscore did not come up")
        time.sleep(0.3)
    return proc


def _connect(url, timeout=30.0):
    end = time.monotonic() + timeout
    while True:
        try:
            return lcm.LCM(url)
        except RuntimeError:
            if time.monotonic() > end:
                raise
            time.sleep(0.2)


def _read_trace(path: Path) -> list[dict]:
    try:
        with open(path) as f:
            return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    except (OSError, ValueError):
        return []


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("chain")
    model = tmp / "pas_vae.ts"
    export = subprocess.run([sys.executable, "-m", "pas.export", "--checkpoint", str(SHIPPED),
                             "--out", str(model), "--parity-steps", "8"],
                            env=dict(os.environ, PYTHONPATH=str(ROOT / "python")),
                            capture_output=True, text=True, timeout=120)
    assert export.returncode == 0, export.stderr[-2000:]
    ros_port, lcm_port = free_port(), free_port()
    env = dict(os.environ)
    env.update(ROS_MASTER_URI=f"http://127.0.0.1:{ros_port}", ROS_IP="127.0.0.1",
               ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(tmp / "ros_home"),
               ROS_PACKAGE_PATH=f"{PKG.parent}:{env.get('ROS_PACKAGE_PATH', '/usr/share')}",
               PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (env.get("PYTHONPATH"), str(ROOT / "python"))
                                        if p)
    url = f"tcpq://127.0.0.1:{lcm_port}"
    procs = {}
    state = {"env": env, "url": url, "tmp": tmp, "trace": tmp / "trace.csv", "procs": procs,
             "latency": tmp / "latency.csv"}
    try:
        procs["roscore"] = start_roscore(ros_port, env)
        procs["launch"] = subprocess.Popen(
            ["roslaunch", str(ROOT / "launch" / "sim.launch"), "with_infer:=false",
             f"lcm_port:={lcm_port}", "kinematics:=holonomic", f"seed:={SEED}",
             f"model:={model}", f"trace:={state['trace']}",
             f"latency_log:={state['latency']}"],
            env=env, stdout=open(tmp / "launch.log", "w"), stderr=subprocess.STDOUT,
            start_new_session=True)
        procs["cmd_vel"] = TopicLog("/cmd_vel", env)
        procs["infer"] = subprocess.Popen(
            [sys.executable, "-m", "pas.infer", "--model", str(model), "--lcm-url", url],
            env=env, stdout=open(tmp / "infer.log", "w"), stderr=subprocess.STDOUT)
        lc = _connect(url)
        ready = []
        lc.subscribe(M.HEARTBEAT_CHANNEL, lambda c, d: ready.append(M.decode_heartbeat(d).state))
        end = time.monotonic() + 60
        while 2 not in ready:
            assert time.monotonic() < end, "pas.infer never became ready"
            assert procs["infer"].poll() is None, "pas.infer exited"
            lc.handle_timeout(100)
        yield state
    finally:
        stop_process(procs.get("infer"))
        stop_process(procs.get("goal_pub"))
        if "cmd_vel" in procs:
            procs["cmd_vel"].stop()
        _stop_group(procs.get("launch"))
        _stop_group(procs.get("roscore"))
        for name in ("launch.log", "infer.log"):
            p = tmp / name
            if p.is_file():
                print(f"---- {name} (tail)\n" + "".join(p.read_text().splitlines(True)[-25:]))


def _hostile_messages():
    good = M.types.velocity_cmd_t()
    good.schema_version, good.seq, good.obs_seq, good.utime = M.SCHEMA_VERSION, 10**9, 1, 1
    nan = M.types.velocity_cmd_t()
    nan.schema_version, nan.seq, nan.obs_seq, nan.utime, nan.vx = \
        M.SCHEMA_VERSION, 10**9 + 1, 1, 1, math.nan
    big = bytearray(M.types.observation_t().encode())
    big[-4:] = (2**31 - 1).to_bytes(4, "big")  # num_cells claims 2 GB in a 149-byte message
    return [good.encode()[:-3], good.encode() + b"xx", b"", b"\x00" * 5, nan.encode(),
            bytes(big), M.types.heartbeat_t().encode(), os.urandom(300), good.encode()]


def test_chain_reaches_goal_despite_hostile_messages(chain):
    lc = _connect(chain["url"])
    beats = []
    lc.subscribe(M.HEARTBEAT_CHANNEL, lambda c, d: beats.append(M.decode_heartbeat(d)))
    hostile = _hostile_messages()
    end = time.monotonic() + 60
    sent_hostile = 0
    best = math.inf
    while time.monotonic() < end:
        lc.handle_timeout(50)
        rows = _read_trace(chain["trace"])
        if rows:
            best = min(best, min(r["goal_dist"] for r in rows))
            moving = any(abs(r["vx"]) + abs(r["vy"]) > 0.05 for r in rows)
            if moving and sent_hostile < 3:  # while driving: hostile traffic on both channels
                for h in hostile:
                    lc.publish(M.CMD_CHANNEL, h)
                    lc.publish(M.OBS_CHANNEL, h)
                sent_hostile += 1
            if best < 0.3 and rows[-1]["vx"] == 0 and rows[-1]["vy"] == 0:
                break
    assert sent_hostile == 3, "the robot never moved"
    end = time.monotonic() + 2
    while time.monotonic() < end and not (beats and beats[-1].rejected >= 3 * len(hostile)):
        lc.handle_timeout(50)
    assert beats and beats[-1].rejected >= 3 * len(hostile), "pas.infer did not count them"
    log = (chain["tmp"] / "launch.log").read_text()
    assert "LCM command rejected" in log and "command refused" in log
    contacts = int(rows[-1]["contacts"]) if rows else -1
    assert best < 0.3, f"closest approach to the goal {best:.2f} m ({contacts} contact ticks)"
    procs = chain["procs"]
    assert procs["infer"].poll() is None, "pas.infer died"
    assert procs["launch"].poll() is None, "a required node (driver or fake robot) died"
    # No over-limit or non-finite Twist ever reached the robot.
    for _, vx, vy, wz in procs["cmd_vel"].rows:
        assert math.isfinite(vx) and math.isfinite(vy) and math.isfinite(wz)
        assert math.hypot(vx, vy) <= 2.0 + 1e-9 and abs(wz) <= 1.0 + 1e-9
    # Latency was recorded (docs/deployment.md reports it with bench/deploy_latency.py).
    lines = chain["latency"].read_text().splitlines()
    assert len(lines) > 5


def test_killing_inference_stops_within_250ms(chain):
    """A new goal gets the robot moving again, then pas.infer is killed mid-drive."""
    env, procs = chain["env"], chain["procs"]
    lc = _connect(chain["url"])
    last_cmd = [0.0]

    def on_cmd(channel, data):
        try:
            M.decode_velocity_cmd(data)
            last_cmd[0] = time.time()
        except M.MessageRejected:
            pass

    lc.subscribe(M.CMD_CHANNEL, on_cmd)
    log = procs["cmd_vel"]
    n0 = len(log.rows)
    # rostopic pub -1 latches for 3 s before it exits: do not wait for it.
    procs["goal_pub"] = pub = subprocess.Popen(
        ["rostopic", "pub", "-1", "/move_base_simple/goal", "geometry_msgs/PoseStamped",
         "{header: {frame_id: map}, pose: {position: {x: 4.0, y: -4.0}, orientation: {w: 1.0}}}"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 20
    while time.monotonic() < end:  # wait until it drives fast
        lc.handle_timeout(20)
        rows = log.rows[max(n0, len(log.rows) - 3):]
        if len(rows) == 3 and all(math.hypot(r[1], r[2]) > 0.5 for r in rows):
            break
    else:
        pytest.fail("the robot did not start towards the second goal")
    for _ in range(10):
        lc.handle_timeout(10)
    t_kill = time.time()
    procs["infer"].kill()
    procs["infer"].wait(5)
    t_last = last_cmd[0]
    assert t_kill - t_last < 0.2
    time.sleep(2.6)  # zeros for zero_hold = 1 s, then a second of silence to check
    after = [r for r in log.rows if r[0] > t_last]
    zeros = [r for r in after if r[1] == 0 and r[2] == 0 and r[3] == 0]
    assert zeros, "no zero Twist after the kill"
    t_zero = zeros[0][0]
    assert t_zero - t_last <= 0.25, f"first zero {1e3 * (t_zero - t_last):.0f} ms after the last command"
    assert all(r in zeros for r in after if r[0] >= t_zero), "motion after the stop"
    window = [r[0] for r in zeros if r[0] <= t_zero + 1.0]
    gaps = [b - a for a, b in zip(window, window[1:])]
    assert window[-1] - t_zero >= 0.9 and max(gaps) <= 0.1, f"zeros: {len(window)}, gap {max(gaps):.3f}"
    # ...then silence: nothing on cmd_vel after the hold (launch/driver_params.yaml zero_hold 1 s,
    # plus one publish period and receipt delay), while we watch for another second.
    late = [r for r in log.rows if r[0] > t_zero + ZERO_HOLD + 0.15]
    assert not late, f"{len(late)} Twists after the {ZERO_HOLD} s zero hold"
    assert time.time() - (t_zero + ZERO_HOLD) >= 0.9  # the silent window was watched
    assert procs["launch"].poll() is None
    stop_process(pub)
