"""End-to-end faults of the simulated deployment chain: the driver killed and restarted mid-drive,
and an LCM wire that drops and reorders messages between the driver and pas.infer.

Kinds: end-to-end fault-injection tests with real processes, each started here and stopped by PID
(also on failure): roscore on 127.0.0.1, the tcpq hub (``python -m pas.lcm_tools hub``, with
``--drop``/``--swap`` for the faulty wire), pas_fake_robot, pas_driver (with the parameters of
launch/driver_params.yaml; not through sim.launch, where the driver is ``required`` and killing it
ends the launch), and pas.infer with the scripted goal seeker (holonomic, 1 m/s: it heads straight
for the goal, so progress is easy to judge). A rospy probe (Debian's /usr/bin/python3) records
/odom (the fake base's ground truth) and /cmd_vel with receipt times, and publishes goals
(not latched, so a restarted driver cannot pick up an old one). What they check (RELIABILITY.md,
"driver" and "LCM"; figures in docs/reliability.md, "End-to-end faults"):

  * driver killed (SIGKILL) while the robot drives: nothing publishes cmd_vel any more and the
    base stops by its own command timeout (0.6 s, like the Kobuki), then stands still; the
    restarted driver reconnects to the hub and pas.infer, publishes nothing and the robot does
    not move while the commands of before the restart are replayed to it (each refused and
    counted), and it drives to a NEW goal once one is sent;
  * drop 10 % and swap 20 % of all LCM messages: every non-zero cmd_vel follows, within the
    250 ms freshness window, a command that the driver's own rules accept (a shadow gate fed
    with the same stream, because the hub gives every subscriber the same fate); reordered
    commands are refused and counted by the driver (its exit line), and the robot still gets
    to its goal.

Three in-process or single-process tests pin what these found in pas.infer and is fixed there:
a reordered observation was answered out of order and reset the recurrent state; pas.infer died
when the hub went away.
"""

from __future__ import annotations

import collections
import math
import os
import re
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
PKG = ros_package_dir()
if PKG is None or not (PKG / "pas_fake_robot").is_file() or not Path("/usr/bin/python3").is_file():
    pytest.skip("needs roscore, Debian's rospy and the CMake build of pas_driver and "
                "pas_fake_robot (build*/ros/pas_ros)", allow_module_level=True)

lcm = pytest.importorskip("lcm")
pytest.importorskip("torch")

from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.lcm_tools import free_port, start_hub, stop_process  # noqa: E402
from test_infer import memq_node, obs_msg, pump  # noqa: E402
from test_ros_chain import _connect, _stop_group, start_roscore  # noqa: E402

SPEED = 1.0             # goal seeker, driver and fake robot speed limit [m/s]
BASE_ACCEL = 1.0        # the fake base's acceleration limit [m/s^2] (sim.launch, holonomic)
BASE_TIMEOUT = 0.6      # the fake base zeroes its command this long after the last cmd_vel [s]
FRESH = 0.25            # RELIABILITY.md: zero within 250 ms of the last fresh valid command [s]
MAX_OBS_AGE = 0.6       # launch/driver_params.yaml max_observation_age [s]
TIME_STEP = 0.25        # the goal seeker's control period [s]
START = (4.31, 4.18)    # the fake robot's start for seed 1000

# Records /odom (header stamp, position, speed) and /cmd_vel (receipt time), one line each on
# stdout; reads "x y" lines on stdin and publishes each as a goal in map (not latched).
PROBE = r"""
import sys, threading, time, math
import rospy
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
rospy.init_node("chain_probe", anonymous=True, disable_signals=True)
lock = threading.Lock()
def say(line):
    with lock:
        sys.stdout.write(line + "\n"); sys.stdout.flush()
def on_odom(m):
    t = m.twist.twist.linear
    p = m.pose.pose.position
    say("odom %.6f %.6f %.6f %.6f" % (m.header.stamp.to_sec(), p.x, p.y, math.hypot(t.x, t.y)))
def on_cmd(m):
    say("cmd %.6f %.6f %.6f %.6f" % (time.time(), m.linear.x, m.linear.y, m.angular.z))
rospy.Subscriber("/odom", Odometry, on_odom, queue_size=50, tcp_nodelay=True)
rospy.Subscriber("/cmd_vel", Twist, on_cmd, queue_size=50, tcp_nodelay=True)
pub = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1)
say("ready")
for line in sys.stdin:
    x, y = map(float, line.split())
    end = time.time() + 10
    while pub.get_num_connections() == 0 and time.time() < end:
        time.sleep(0.05)
    g = PoseStamped()
    g.header.frame_id, g.header.stamp = "map", rospy.Time.now()
    g.pose.position.x, g.pose.position.y, g.pose.orientation.w = x, y, 1.0
    pub.publish(g)
    say("goal %.6f %.3f %.3f" % (time.time(), x, y))
"""


class Probe:
    """The rospy probe process: .odom rows (t, x, y, speed), .cmd rows (t, vx, vy, wz)."""

    def __init__(self, env):
        self.odom: list[tuple[float, float, float, float]] = []
        self.cmd: list[tuple[float, float, float, float]] = []
        self.ready = threading.Event()
        self.proc = subprocess.Popen(["/usr/bin/python3", "-c", PROBE], env=env, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, bufsize=1)
        threading.Thread(target=self._read, daemon=True).start()
        assert self.ready.wait(30), "the rospy probe did not start"

    def _read(self):
        for line in self.proc.stdout:
            f = line.split()
            if f[0] == "ready":
                self.ready.set()
            elif f[0] in ("odom", "cmd") and len(f) == 5:
                getattr(self, f[0]).append(tuple(map(float, f[1:])))

    def goal(self, x, y):
        self.proc.stdin.write(f"{x} {y}\n")
        self.proc.stdin.flush()

    def pose(self):
        return self.odom[-1] if self.odom else None

    def stop(self):
        stop_process(self.proc)


class Chain:
    """Hub, fake robot, driver and pas.infer on one roscore; every process stopped by PID."""

    def __init__(self, world, tmp: Path, drop=0.0, swap=0.0, seed=0):
        self.world, self.tmp, self.env = world, tmp, world["env"]
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self.driver_runs = 0
        port = free_port()
        self.hub_log = tmp / "hub.log"
        with open(self.hub_log, "w") as log:
            self.procs["hub"], self.url = start_hub(port, drop=drop, swap=swap, seed=seed,
                                                    log=log)
        self._start("fake_robot", [str(PKG / "pas_fake_robot"), "__name:=fake_robot",
                                   "_kinematics:=holonomic", "_seed:=1000",
                                   f"_robot_max_speed:={SPEED}", f"_base_max_accel:={BASE_ACCEL}",
                                   f"_cmd_timeout:={BASE_TIMEOUT}", "_publish_goal:=false"])
        subprocess.run(["rosparam", "load", str(ROOT / "launch" / "driver_params.yaml"),
                        "/pas_driver"], env=self.env, check=True, timeout=30)
        self.start_driver()
        self._start("infer", [sys.executable, "-m", "pas.infer", "--model", str(world["model"]),
                              "--kinematics", "holonomic", "--lcm-url", self.url])
        self.probe = Probe(self.env)

    def _start(self, name, cmd):
        self.logs[name] = self.tmp / f"{name}.log"
        self.procs[name] = subprocess.Popen(cmd, env=self.env, stdout=open(self.logs[name], "w"),
                                            stderr=subprocess.STDOUT)

    def start_driver(self):
        self.driver_runs += 1
        self._start(f"driver{self.driver_runs}", [
            str(PKG / "pas_driver"), "__name:=pas_driver", f"_model:={self.world['model']}",
            f"_lcm_url:={self.url}", f"_max_linear_speed:={SPEED}", "_max_linear_accel:=2.0",
            "_person_radius:=0.35", "_lcm_connect_timeout:=5.0"])
        self.driver = self.procs[f"driver{self.driver_runs}"]

    def driver_log(self) -> str:
        return self.logs[f"driver{self.driver_runs}"].read_text(errors="replace")

    def wait_log(self, pattern, timeout, since=0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if re.search(pattern, self.driver_log()[since:]):
                return True
            assert self.driver.poll() is None, "pas_driver exited:\n" + self.driver_log()[-2000:]
            time.sleep(0.05)
        return False

    def wait_ready(self):
        """pas.infer warmed up and the driver connected to the hub and hearing it."""
        assert self.wait_log(r"inference process ready", 90), \
            "the driver never heard a ready pas.infer:\n" + self.driver_log()[-2000:]

    def send_goal(self, x, y):
        """Publishes a goal until the driver says it took it (a fresh subscriber may miss one)."""
        since = len(self.driver_log())
        for _ in range(5):
            self.probe.goal(x, y)
            if self.wait_log(rf"new goal \({x:.2f}, {y:.2f}\)", 3.0, since):
                return time.time()
        pytest.fail(f"the driver never took the goal ({x}, {y})")

    def stop_driver(self) -> dict:
        """SIGINT (a clean exit: the driver prints its counters); returns them."""
        stop_process_int(self.driver)
        m = re.search(r"lcm rejected (\d+), commands accepted (\d+) refused (\d+)",
                      self.driver_log())
        assert m, "no counter line in the driver's log:\n" + self.driver_log()[-2000:]
        return {"lcm_rejected": int(m.group(1)), "accepted": int(m.group(2)),
                "refused": int(m.group(3))}

    def close(self):
        if getattr(self, "probe", None):
            self.probe.stop()
        for name, p in reversed(list(self.procs.items())):
            if name.startswith("driver"):
                stop_process_int(p)
            else:
                stop_process(p)
        for name, path in [*self.logs.items(), ("hub", self.hub_log)]:
            if path.is_file():
                print(f"---- {name} (tail)\n" + "".join(path.read_text(errors="replace")
                                                      .splitlines(True)[-15:]))


def stop_process_int(proc, timeout=10.0):
    """SIGINT (roscpp's clean shutdown), then SIGKILL; by PID only."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout)


@pytest.fixture(scope="module")
def goal_model(tmp_path_factory):
    """The goal-seeker policy file (holonomic, SPEED)."""
    model = tmp_path_factory.mktemp("chain_faults_model") / "goal.ts"
    export = subprocess.run([sys.executable, "-m", "pas.export", "--goal-seeker", "--set",
                             f"env.scenario.robot_max_speed={SPEED}", "--out", str(model)],
                            capture_output=True, text=True, timeout=120)
    assert export.returncode == 0, export.stderr[-2000:]
    return model


@pytest.fixture(scope="module")
def world(tmp_path_factory, goal_model):
    """The goal-seeker policy file and a roscore on 127.0.0.1 for the module."""
    tmp = tmp_path_factory.mktemp("chain_faults")
    model = goal_model
    env = dict(os.environ)
    ros_port = free_port()
    env.update(ROS_MASTER_URI=f"http://127.0.0.1:{ros_port}", ROS_IP="127.0.0.1",
               ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(tmp / "ros_home"), PYTHONUNBUFFERED="1",
               ROSCONSOLE_STDOUT_LINE_BUFFERED="1")
    roscore = start_roscore(ros_port, env)
    try:
        yield {"env": env, "model": model}
    finally:
        _stop_group(roscore)


def _wait(cond, timeout, lc=None):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        if lc is not None:
            lc.handle_timeout(20)
        else:
            time.sleep(0.02)
    return cond()


def _pump(lc, seconds):
    """Handles LCM for `seconds` (handle_timeout returns early on every message)."""
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        lc.handle_timeout(max(1, int(left * 1000)))


def _moving_fast(probe, n=3, speed=0.8 * SPEED):
    rows = probe.odom[-n:]
    return len(rows) == n and all(r[3] > speed for r in rows)


def test_killed_driver_stops_the_base_and_restarts_without_moving_until_a_new_goal(world,
                                                                                   tmp_path):
    chain = Chain(world, tmp_path)
    try:
        chain.wait_ready()
        probe = chain.probe
        lc = _connect(chain.url)
        captured: list[bytes] = []  # the commands of before the restart, for replay
        sub = lc.subscribe(M.CMD_CHANNEL, lambda c, d: captured.append(d))
        chain.send_goal(-4.0, -4.0)
        assert _wait(lambda: _moving_fast(probe), 20, lc), "the robot did not start"
        _pump(lc, 0.5)

        # ---- kill -9 the driver mid-drive --------------------------------------------------------
        t_kill = time.time()
        v_kill = probe.odom[-1][3]
        chain.driver.kill()
        chain.driver.wait(5)
        t_last_cmd = max(r[0] for r in probe.cmd)
        assert t_kill - t_last_cmd < 0.2, "cmd_vel was already silent before the kill"
        time.sleep(BASE_TIMEOUT + v_kill / BASE_ACCEL + 1.5)  # base timeout, braking, standstill
        t_down_end = time.time()
        assert not [r for r in probe.cmd if r[0] > t_kill + 0.05], "cmd_vel after the kill"
        down = [r for r in probe.odom if t_last_cmd <= r[0] <= t_down_end]
        # The base keeps its last command until its own timeout, then brakes to a standstill.
        coast = [r for r in down if r[0] <= t_last_cmd + BASE_TIMEOUT - 0.1]
        assert coast and min(r[3] for r in coast) > 0.5 * v_kill, "stopped before the timeout?"
        still = [r for r in down if r[3] < 1e-6]
        assert still, "the base never stopped with the driver dead"
        t_still = still[0][0]
        assert all(r[3] < 1e-6 for r in down if r[0] >= t_still), "moved again, driver dead"
        budget = BASE_TIMEOUT + v_kill / BASE_ACCEL + 0.3
        assert t_still - t_last_cmd <= budget, \
            f"standstill {t_still - t_last_cmd:.2f} s after the last cmd_vel (> {budget:.2f} s)"
        x0, y0 = probe.odom[-1][1:3]
        print(f"killed at {v_kill:.2f} m/s; base standstill {t_still - t_last_cmd:.2f} s after "
              f"the last cmd_vel, "
              f"{math.dist(next(r for r in down)[1:3], (x0, y0)):.2f} m travelled after it")

        # ---- restart: reconnects, moves on nothing from before --------------------------------------
        lc.unsubscribe(sub)
        old = list(captured)
        assert len(old) >= 20, f"only {len(old)} commands captured before the kill"
        t_restart = time.time()
        chain.start_driver()
        chain.wait_ready()
        t_up = time.time()
        replayed = 0
        end = time.monotonic() + 2.0
        while time.monotonic() < end:  # the old commands, each twice, at 40 Hz
            lc.publish(M.CMD_CHANNEL, old[replayed // 2 % len(old)])
            replayed += 1
            _pump(lc, 0.025)
        t_goal = time.time()
        assert not [r for r in probe.cmd if r[0] > t_kill + 0.05], \
            "the restarted driver published before a new goal"
        idle = [r for r in probe.odom if t_still <= r[0] <= t_goal]
        assert idle and all(math.dist(r[1:3], (x0, y0)) < 1e-6 and r[3] < 1e-6 for r in idle), \
            "the robot moved between the kill and the new goal"

        # ---- a new goal: drives there (old commands still replayed; all refused) ------------------
        gx, gy = round(x0, 2), round(y0 - 3.0, 2)
        t_goal = chain.send_goal(gx, gy)
        reached = False
        end = time.monotonic() + 15
        while time.monotonic() < end and not reached:
            lc.publish(M.CMD_CHANNEL, old[replayed // 2 % len(old)])
            replayed += 1
            _pump(lc, 0.025)
            p = probe.pose()
            reached = p is not None and math.dist(p[1:3], (gx, gy)) < 0.35 and p[3] < 1e-6
        first_move = next((r[0] for r in probe.odom if r[0] > t_restart and r[3] > 1e-3), None)
        assert first_move is not None and first_move > t_goal - 0.05, "moved before the new goal"
        assert reached, f"did not reach the new goal: at {probe.pose()}, goal ({gx}, {gy})"
        counts = chain.stop_driver()
        log = chain.logs["driver2"].read_text()
        assert "command refused (unknown_observation)" in log, log[-2000:]
        assert counts["accepted"] > 0 and counts["refused"] >= replayed, (counts, replayed)
        print(f"driver back {t_up - t_restart:.2f} s after its restart; {replayed} replayed "
              f"old commands, driver: {counts}; moved {first_move - t_goal:.2f} s after the new "
              f"goal")
    finally:
        chain.close()


class ShadowGate:
    """The driver's command rules (cpp/ros/src/command_gate.cc, CommandGate::offer) applied to
    the stream this client receives, which is the driver's: the hub gives every subscriber the
    same fate. A command's time is its receipt here; an observation's is its scan stamp (utime),
    which the driver sends within a few ms, because a reordered observation reaches this client
    (and pas.infer) up to a control period after the driver sent it."""

    def __init__(self):
        self.sent: collections.deque = collections.deque()  # (seq, utime, time)
        self.last_seq = self.last_obs_seq = 0
        self.newest_obs = 0
        self.accepted: list[tuple[float, int, int, int]] = []  # (time, seq, obs_seq, obs lag)
        self.refused: collections.Counter = collections.Counter()
        self.regressions = 0  # accepted, yet answering an older observation than the last one

    def on_obs(self, channel, data):
        try:
            o = M.decode_observation(data)
        except M.MessageRejected:
            return
        self.sent.append((o.seq, o.utime, o.utime * 1e-6))
        self.newest_obs = max(self.newest_obs, o.seq)
        while self.sent and (len(self.sent) > 64 or time.time() - self.sent[0][2] > MAX_OBS_AGE):
            self.sent.popleft()

    def on_cmd(self, channel, data):
        try:
            c = M.decode_velocity_cmd(data)
        except M.MessageRejected:
            return
        now = time.time()
        match = [s for s in self.sent if s[0] == c.obs_seq and s[1] == c.obs_utime]
        if c.seq <= self.last_seq and c.obs_seq <= self.last_obs_seq:
            self.refused["stale_seq"] += 1
        elif not match:
            self.refused["unknown_observation"] += 1
        elif now - match[-1][2] > MAX_OBS_AGE:
            self.refused["too_old"] += 1
        else:
            self.regressions += c.obs_seq < self.last_obs_seq
            self.last_seq, self.last_obs_seq = c.seq, c.obs_seq
            self.accepted.append((now, c.seq, c.obs_seq, self.newest_obs - c.obs_seq))


DROP, SWAP = 0.1, 0.2


def test_dropped_and_reordered_lcm_messages_never_move_the_robot_on_a_stale_command(world,
                                                                                    tmp_path):
    chain = Chain(world, tmp_path, drop=DROP, swap=SWAP, seed=1)
    try:
        chain.wait_ready()
        probe = chain.probe
        lc = _connect(chain.url)
        shadow = ShadowGate()
        lc.subscribe(M.OBS_CHANNEL, shadow.on_obs)
        lc.subscribe(M.CMD_CHANNEL, shadow.on_cmd)
        goal = (-4.0, -4.0)  # 11.6 m from the start: about 50 observations and 250 commands
        t0 = chain.send_goal(*goal)
        reached = False
        end = time.monotonic() + 30
        while time.monotonic() < end and not reached:
            lc.handle_timeout(20)
            p = probe.pose()
            reached = p is not None and math.dist(p[1:3], goal) < 0.35 and p[3] < 1e-6
        _pump(lc, 0.5)
        counts = chain.stop_driver()
        stop_process(chain.procs["infer"])  # then the hub, whose exit line has the counts
        stop_process(chain.procs["hub"])
        hub = chain.hub_log.read_text().splitlines()[-1]
        assert reached, f"did not reach the goal through the faulty wire: at {probe.pose()}"

        # The wire did its job on both directions (a hub that drops nothing fails here).
        for ch in (M.OBS_CHANNEL, M.CMD_CHANNEL):
            assert re.search(rf"dropped \d+ \(.*{ch} [1-9]", hub), hub
            assert re.search(rf"swapped \d+ \(.*{ch} [1-9]", hub), hub
        # Reordered commands were refused by the driver, and counted; the shadow agrees.
        stale = sum(shadow.refused.values())
        assert shadow.refused["stale_seq"] >= 10, shadow.refused
        assert counts["refused"] >= 10, counts
        assert abs(counts["refused"] - stale) <= max(3, 0.1 * stale), (counts, shadow.refused)
        # Never a move on a stale command: every non-zero cmd_vel comes within the freshness
        # window after a command the rules accept (plus the probe's receipt delays).
        acc = [a[0] for a in shadow.accepted]
        moving = [r for r in probe.cmd if r[0] > t0 and (r[1] or r[2] or r[3])]
        assert len(moving) >= 50, f"only {len(moving)} moving Twists"
        late = []
        for t, *_ in moving:
            prior = [a for a in acc if a <= t + 0.05]
            if not prior or t - prior[-1] > FRESH + 0.05:
                late.append((t, t - prior[-1] if prior else math.inf))
        assert not late, f"{len(late)} moving Twists without a fresh accepted command: {late[:5]}"
        # Accepted commands answer one of the newest observations (max_observation_age 0.6 s:
        # at most two observations behind at the 0.25 s control period).
        lags = collections.Counter(a[3] for a in shadow.accepted)
        assert max(lags) <= MAX_OBS_AGE // TIME_STEP, lags
        gaps = sum(1 for a, b in zip(probe.cmd, probe.cmd[1:])
                   if a[0] > t0 and (a[1] or a[2]) and not (b[1] or b[2] or b[3]))
        print(f"drop {DROP} swap {SWAP}: hub {hub}; driver {counts}; shadow refused "
              f"{dict(shadow.refused)}, accepted {len(shadow.accepted)} ({shadow.regressions} for an older observation than "
              f"the previous one), observation lag of "
              f"accepted commands {dict(lags)}; {gaps} stops on the way; reached the goal "
              f"{probe.odom[-1][0] - t0:.1f} s after it was given")
    finally:
        chain.close()


# ---- what the reordering and hub tests found in pas.infer (in-process, memq://) -------------------

def _resets(node):
    calls = []
    reset = node.runner.reset
    node.runner.reset = lambda: (calls.append(1), reset())
    return calls


def test_infer_answers_the_newest_of_two_reordered_observations(goal_model):
    lc, node, cap = memq_node(goal_model)
    lc.publish(M.OBS_CHANNEL, obs_msg(1).encode())
    node.spin_once()
    lc.publish(M.OBS_CHANNEL, obs_msg(3).encode())  # 2 and 3 swapped on the wire
    lc.publish(M.OBS_CHANNEL, obs_msg(2).encode())
    node.spin_once()
    pump(lc)
    assert {c.obs_seq for c in cap.cmds} == {1, 3}


def test_infer_ignores_a_late_older_observation_and_keeps_its_recurrent_state(goal_model):
    lc, node, cap = memq_node(goal_model)
    resets = _resets(node)
    for seq in (1, 3, 2):  # 2 arrives late, after 3 was answered
        lc.publish(M.OBS_CHANNEL, obs_msg(seq).encode())
        node.spin_once()
    pump(lc)
    assert {c.obs_seq for c in cap.cmds} == {1, 3} and len(resets) == 1


def test_infer_survives_the_hub_going_away_and_speaks_again_when_it_is_back(goal_model,
                                                                            tmp_path):
    port = free_port()
    hub, url = start_hub(port)
    infer = None
    try:
        infer = subprocess.Popen([sys.executable, "-m", "pas.infer", "--model", str(goal_model),
                                  "--lcm-url", url], stdout=open(tmp_path / "infer.log", "w"),
                                 stderr=subprocess.STDOUT)
        beats: list[int] = []

        def listen():
            lc = _connect(url)
            lc.subscribe(M.HEARTBEAT_CHANNEL,
                         lambda c, d: beats.append(M.decode_heartbeat(d).state))
            return lc

        lc = listen()
        assert _wait(lambda: 2 in beats, 90, lc), "pas.infer never became ready"
        stop_process(hub)
        time.sleep(2.0)  # four heartbeat periods without a hub
        alive = infer.poll() is None
        hub, _ = start_hub(port)
        beats.clear()
        lc = listen()
        back = _wait(lambda: bool(beats), 5.0, lc)
        print((tmp_path / "infer.log").read_text()[-1500:])
        assert alive, "pas.infer exited while the hub was away"
        assert back, "pas.infer did not speak again once the hub was back"
    finally:
        stop_process(infer)
        stop_process(hub)
