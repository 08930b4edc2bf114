"""Clear refusals instead of silence: each way the deployment chain can sit still says why, once.

* A policy of the other kinematics is refused at start-up by pas.infer (``--kinematics``, which
  the launch files pass) and by pas_driver (turtlebot2i.launch sets the unicycle), each with one
  line naming expected and got, and a non-zero exit.
* pas_driver without an LCM hub, then without an inference process, says so once each, with the
  command that starts the missing piece, and keeps running with the robot stopped; a heartbeat of
  the other kinematics gets one line.
* A goal with an empty frame_id is refused with one warning (docs/deployment.md).
* Every launch argument is documented.

Kinds: command-line tests of pas.infer, process tests of pas_driver and roslaunch against a
roscore on 127.0.0.1 (the fixtures and helpers of tests/test_deploy_geometry.py: every process is
stopped by PID in a finally block), LCM over memq:// or tcpq://127.0.0.1 only, bounded waits.
"""

from __future__ import annotations

import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
lcm = pytest.importorskip("lcm")

from pas.config import load_config  # noqa: E402
from pas.deploy import export as E  # noqa: E402
from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.infer import PolicyRunner, check_expected  # noqa: E402
from pas.deploy.lcm_tools import free_port, start_hub, stop_process  # noqa: E402
from test_deploy_geometry import _driver, _py_env, _stop_group, needs_ros, roscore  # noqa: E402,F401

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def holonomic_model(tmp_path_factory):
    """The scripted goal seeker for the paper's holonomic robot (grid 4 x 100 x 100 at 0.1 m)."""
    out = tmp_path_factory.mktemp("refusals") / "holonomic.ts"
    E.export_goal_seeker(load_config([]), out)
    return out


def _wait_for(path: Path, text: str, timeout: float, proc=None) -> str:
    """The log at `path` once it contains `text`; fails after `timeout` s or if `proc` exits."""
    end = time.monotonic() + timeout
    while True:
        log = path.read_text() if path.is_file() else ""
        if text in log:
            return log
        assert time.monotonic() < end, f"no {text!r} within {timeout} s:\n{log[-3000:]}"
        assert proc is None or proc.poll() is None, f"exited with {proc.returncode}:\n{log}"
        time.sleep(0.1)


def _lines(log: str, text: str) -> list[str]:
    return [ln for ln in log.splitlines() if text in ln]


# ---- pas.infer ----------------------------------------------------------------------------------


def test_infer_refuses_a_model_of_the_other_kinematics_at_start_up(holonomic_model):
    r = subprocess.run([sys.executable, "-m", "pas.infer", "--model", str(holonomic_model),
                        "--kinematics", "unicycle", "--lcm-url", "memq://", "--max-runtime", "5"],
                       env=_py_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (r.stdout, r.stderr)
    err = r.stderr.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("pas.infer: refusing the model: ") and str(holonomic_model) in err[0]
    assert "kinematics unicycle (driver) vs holonomic (model)" in err[0], err[0]
    assert "ready" not in r.stdout


def test_infer_expectations_name_every_mismatch_and_accept_agreement(holonomic_model):
    _, meta = E.verify_model_file(holonomic_model)
    with pytest.raises(E.ModelFileError) as e:
        check_expected(meta, {"kinematics": "holonomic", "grid_size": 50, "grid_resolution": 0.2,
                              "time_step": 0.25, "grid_frames": None}, "policy.ts")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("policy.ts (goal-seeker, holonomic, grid 4 x 100")
    assert "does not match the driver: grid_size 50 (driver) vs 100 (model), grid_resolution " \
           "0.2 (driver) vs 0.1 (model);" in msg, msg
    runner = PolicyRunner(holonomic_model, expect={"kinematics": "holonomic", "grid_size": 100,
                                                   "grid_resolution": 0.1, "time_step": 0.25,
                                                   "grid_frames": 4})
    assert runner.kinematics == "holonomic"


def test_every_launch_argument_is_documented_and_infer_gets_the_drivers_kinematics():
    for name in ("sim.launch", "turtlebot2i.launch"):
        root = ET.parse(ROOT / "launch" / name).getroot()
        for arg in root.iter("arg"):
            assert arg.get("doc"), f"{name}: <arg name={arg.get('name')!r}> has no doc"
        infer = [n for n in root.iter("node") if n.get("type") == "pas_infer"]
        assert len(infer) == 1, name
        want = "--kinematics unicycle" if name == "turtlebot2i.launch" else \
            "--kinematics $(arg kinematics)"
        assert want in infer[0].get("args"), (name, infer[0].get("args"))
    # The fake robot's automatic goal is an argument (on by default, docs/deployment.md).
    sim = ET.parse(ROOT / "launch" / "sim.launch").getroot()
    fake = next(n for n in sim.iter("node") if n.get("type") == "pas_fake_robot")
    goal = next(p for p in fake.iter("param") if p.get("name") == "publish_goal")
    assert goal.get("value") == "$(arg auto_goal)"
    assert next(a for a in sim.iter("arg") if a.get("name") == "auto_goal").get("default") == "true"


# ---- pas_driver ---------------------------------------------------------------------------------


@needs_ros
@pytest.mark.ros
def test_turtlebot2i_launch_refuses_a_holonomic_policy_at_start_up(roscore, holonomic_model):
    log = roscore["tmp"] / "tb2i_holonomic.log"
    launch = subprocess.Popen(
        ["roslaunch", str(ROOT / "launch" / "turtlebot2i.launch"), f"model:={holonomic_model}",
         f"lcm_port:={free_port()}"],
        env=roscore["env"], stdout=open(log, "w"), stderr=subprocess.STDOUT,
        start_new_session=True)
    try:
        launch.wait(60)  # the driver is required: its refusal stops everything
    finally:
        _stop_group(launch)
    text = log.read_text()
    lines = _lines(text, "does not match")
    driver = [ln for ln in lines if ln.startswith("pas_driver: ")]
    assert len(driver) == 1, text[-3000:]
    assert "kinematics unicycle (driver) vs holonomic (model)" in driver[0], driver[0]
    assert "REQUIRED process [pas_driver" in text, text[-3000:]
    assert "pas.infer: ready" not in text and "inference process ready" not in text


@needs_ros
@pytest.mark.ros
def test_driver_without_hub_or_inference_says_so_once_and_keeps_waiting(roscore,
                                                                         holonomic_model):
    port = free_port()
    url = f"tcpq://127.0.0.1:{port}"
    log = roscore["tmp"] / "drv_nohub.log"
    drv = _driver(roscore, "drv_nohub", f"_model:={holonomic_model}", "_kinematics:=holonomic",
                  f"_lcm_url:={url}", "_lcm_connect_timeout:=1.5", log=open(log, "w"))
    hub = None
    try:
        _wait_for(log, "no LCM hub at", 30, drv)
        time.sleep(3.0)  # two grace periods more: still one line, still running
        text = log.read_text()
        lines = _lines(text, "no LCM hub at")
        assert len(lines) == 1, lines
        assert f"python -m pas.lcm_tools hub --port {port}" in lines[0], lines[0]
        assert f"python -m pas.infer --model {holonomic_model} --lcm-url {url}" in lines[0]
        assert "LCM tcpq" not in text, "liblcm's reconnect lines every cycle"
        assert drv.poll() is None, text
        hub, _ = start_hub(port)
        _wait_for(log, "no inference process", 30, drv)
        time.sleep(3.0)
        text = log.read_text()
        assert "LCM hub at " + url + " connected" in text
        lines = _lines(text, "no inference process")
        assert len(lines) == 1, lines
        assert f"Start it: python -m pas.infer --model {holonomic_model} --lcm-url {url}" \
            in lines[0], lines[0]
        # An inference process of the other kinematics: one line, however many heartbeats.
        lc = lcm.LCM(url)
        for seq in range(1, 4):
            hb = M.types.heartbeat_t()
            hb.utime, hb.seq, hb.schema_version = int(time.time() * 1e6), seq, M.SCHEMA_VERSION
            hb.state, hb.kinematics, hb.model_sha256 = 2, M.KIN_UNICYCLE, bytes(32)
            lc.publish(M.HEARTBEAT_CHANNEL, hb.encode())
            time.sleep(0.1)
        text = _wait_for(log, "inference process ready", 20, drv)
        time.sleep(0.5)
        text = log.read_text()
        lines = _lines(text, "runs a unicycle policy, this driver is holonomic")
        assert len(lines) == 1, text[-3000:]
        assert drv.poll() is None
    finally:
        _stop_group(drv)
        stop_process(hub)


@needs_ros
@pytest.mark.ros
def test_driver_refuses_a_goal_with_an_empty_frame_id(roscore):
    env = roscore["env"]
    log = roscore["tmp"] / "drv_goal.log"
    drv = _driver(roscore, "drv_goal", log=open(log, "w"))
    pubs = []

    def goal(header: str):
        # rostopic pub -1 latches for 3 s before it exits: do not wait for it.
        pubs.append(subprocess.Popen(
            ["rostopic", "pub", "-1", "/move_base_simple/goal", "geometry_msgs/PoseStamped",
             "{" + header + "pose: {position: {x: 1.0, y: 2.0}, orientation: {w: 1.0}}}"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))

    try:
        _wait_for(log, "pas_driver: unicycle, lcm memq://", 30, drv)
        goal("")
        text = _wait_for(log, "goal rejected", 30, drv)
        goal("header: {frame_id: map}, ")
        text = _wait_for(log, "new goal (1.00, 2.00) in map", 30, drv)
        lines = _lines(text, "goal rejected")
        assert len(lines) == 1 and "empty header.frame_id; give it as 'map'" in lines[0], lines
        assert text.index("goal rejected") < text.index("new goal")
    finally:
        for p in pubs:
            stop_process(p)
        _stop_group(drv)
