"""Deployment follows the grid geometry: a policy trained on 50 x 50 cells of 0.2 m is exported
with that geometry, pas.infer answers observations of that geometry and refuses others with one
log line, pas_driver builds its grid from the model file and refuses at start-up a grid
parameter that does not match it, and the whole simulated chain (roscore, launch/sim.launch:
fake robot + pas_driver + lcm hub, and pas.infer) runs the policy.

Kinds: an end-to-end test of the chain with real processes (stopped by PID in finally blocks, as
in tests/test_ros_chain.py) and unit tests of pas.infer over memq://. The policy is really
trained (a few updates of a tiny obs-fe network at env.grid.size=50, env.grid.resolution=0.2):
what it learned does not matter here, only that its input is the 0.2 m grid.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_build import ros_package_dir

import pas

torch = pytest.importorskip("torch")
lcm = pytest.importorskip("lcm")

from pas.deploy import export as E  # noqa: E402
from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.deploy.infer import InferenceNode, PolicyRunner  # noqa: E402
from pas.deploy.lcm_tools import free_port, stop_process  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GRID = ["env.grid.size=50", "env.grid.resolution=0.2", "model.channels=[4,4,4,4]"]
TINY = ["train.torch_threads=1", "env.scenario.num_humans=2", "env.scenario.max_steps=20",
        "model.latent_dim=8", "model.rnn_hidden=8", "model.rnn_input=8", "model.actor_hidden=16",
        "model.critic_hidden=[16]", "model.state_embed=4", "ppo.num_envs=2", "ppo.num_steps=16",
        "ppo.num_minibatches=1", "ppo.update_epochs=1", "eval.val_episodes=2", "eval.num_envs=2",
        "train.val_interval=1", "train.checkpoint_interval=1", "train.log_interval=1"]


PKG = ros_package_dir()
needs_ros = pytest.mark.skipif(
    PKG is None or shutil.which("roscore") is None or shutil.which("roslaunch") is None,
    reason="needs roscore/roslaunch and the CMake build of pas_driver (build*/ros/pas_ros)")


def _py_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(Path(pas.__file__).resolve().parents[1]), env.get("PYTHONPATH")) if p)
    return env


@pytest.fixture(scope="module")
def model50(tmp_path_factory):
    """A tiny obs-fe policy trained at 50 x 50 cells of 0.2 m (two updates), exported."""
    tmp = tmp_path_factory.mktemp("geo")
    run = tmp / "run"
    r = subprocess.run([sys.executable, "-m", "pas.train", "--config", "configs/obs_fe.yaml",
                        "--out", str(run), "--total-steps", "64", "--set", *GRID, *TINY],
                       cwd=ROOT, env=_py_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    from pas.learn.agent import load_agent

    agent = load_agent(run, device="cpu")
    assert agent.config.env.grid.size == 50 and agent.config.env.grid.resolution == 0.2
    out = tmp / "policy50.ts"
    E.export_policy(agent, out, source=str(run), parity_steps=12)
    return out


def test_export_metadata_carries_the_grid_geometry(model50):
    sha, meta = E.verify_model_file(model50)
    g = meta["grid"]
    assert (g["frames"], g["rows"], g["cols"], g["resolution"]) == (4, 50, 50, 0.2)
    assert g["fov_radius"] == 3.0 and g["heading_aligned"] is False and g["dtype"] == "uint8"
    assert meta["kinematics"] == "holonomic" and meta["limits"]["time_step"] == 0.25
    assert meta["config"]["env"]["grid"]["size"] == 50 and meta["parity"]["max_abs_diff"] <= 1e-5
    runner = PolicyRunner(model50)  # the probe runs the 1 x 4 x 50 x 50 input
    assert (runner.frames, runner.rows, runner.cols, runner.resolution) == (4, 50, 50, 0.2)
    assert "grid 4 x 50 x 50 at 0.2 m" in runner.geometry()


def _obs(seq, rows, resolution):
    o = M.types.observation_t()
    o.utime, o.seq, o.schema_version, o.episode_id = 1_000_000 + seq * 250_000, seq, \
        M.SCHEMA_VERSION, 1
    o.kinematics = M.KIN_HOLONOMIC
    o.x, o.y, o.goal_x, o.goal_y = 3.0, 4.0, 0.0, 0.0
    o.time_step, o.resolution = 0.25, resolution
    o.num_frames, o.rows, o.cols = 4, rows, rows
    o.num_cells = 4 * rows * rows
    o.grid = bytes(o.num_cells)
    return o


def test_infer_answers_the_model_geometry_and_logs_a_mismatch(model50, capsys):
    lc = lcm.LCM("memq://")
    node = InferenceNode(PolicyRunner(model50), lc, verbose=False)
    node.state = 2  # ready
    cmds = []
    lc.subscribe(M.CMD_CHANNEL, lambda c, d: cmds.append(M.decode_velocity_cmd(d)))

    def pump():
        node.spin_once()
        while lc.handle_timeout(0) > 0:
            pass

    lc.publish(M.OBS_CHANNEL, _obs(1, 50, 0.2).encode())
    pump()
    assert [c.obs_seq for c in cmds] == [1] and node.rejects.total == 0
    # A 100 x 100 driver: refused, counted, and said at the first one...
    lc.publish(M.OBS_CHANNEL, _obs(2, 100, 0.1).encode())
    pump()
    err = capsys.readouterr().err.strip().splitlines()
    assert node.rejects.by_reason["mismatch_grid"] == 1
    assert len(err) == 1, err
    assert "driver sends grid 4 x 100 x 100 at 0.1 m" in err[0], err
    assert "model was trained on grid 4 x 50 x 50 at 0.2 m" in err[0], err
    # ...the same cells at another resolution too; the log line is not repeated every time.
    lc.publish(M.OBS_CHANNEL, _obs(3, 50, 0.1).encode())
    pump()
    assert node.rejects.by_reason["mismatch_grid"] == 2
    assert capsys.readouterr().err == ""
    assert {c.obs_seq for c in cmds} == {1}


# ---- pas_driver and the chain ------------------------------------------------------------------


def _stop_group(proc, timeout=10.0):
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, 2)
        proc.wait(timeout)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        try:
            os.killpg(proc.pid, 9)
        except ProcessLookupError:
            pass
        proc.wait(timeout)


@pytest.fixture(scope="module")
def roscore(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("geo_ros")
    port = free_port()
    env = _py_env()
    env.update(ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
               ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(tmp / "ros_home"),
               ROS_PACKAGE_PATH=f"{PKG.parent}:{env.get('ROS_PACKAGE_PATH', '/usr/share')}",
               PYTHONUNBUFFERED="1", ROSCONSOLE_STDOUT_LINE_BUFFERED="1")
    proc = subprocess.Popen(["roscore", "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        end = time.monotonic() + 30
        while subprocess.run(["rosparam", "list"], env=env, capture_output=True,
                             timeout=10).returncode != 0:
            assert time.monotonic() < end, "roscore did not come up"
            time.sleep(0.3)
        yield {"env": env, "tmp": tmp}
    finally:
        _stop_group(proc)


def _driver(roscore, name, *params, log=None):
    return subprocess.Popen([str(PKG / "pas_driver"), f"__name:={name}", "_lcm_url:=memq://",
                             *params], env=roscore["env"], stdout=log or subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


@needs_ros
@pytest.mark.ros
def test_driver_refuses_a_grid_other_than_the_models_at_start_up(roscore, model50):
    drv = _driver(roscore, "drv_bad", f"_model:={model50}", "_grid_size:=100",
                  "_grid_resolution:=0.1")
    try:
        out, _ = drv.communicate(timeout=20)
    finally:
        _stop_group(drv)
    assert drv.returncode == 1, out
    lines = [ln for ln in out.splitlines() if "does not match" in ln]
    assert lines, out
    assert ("grid_size 100 (driver) vs 50 (model), grid_resolution 0.1 (driver) vs 0.2 (model)"
            in lines[0]), lines[0]
    assert str(model50) in lines[0] and "grid 4 x 50 x 50 at 0.2 m" in lines[0]
    # A model file that is not a policy is refused at start-up as well.
    drv = _driver(roscore, "drv_junk", f"_model:={model50}.sha256")
    try:
        out, _ = drv.communicate(timeout=20)
    finally:
        _stop_group(drv)
    assert drv.returncode == 1 and "not a zip archive" in out, out


@needs_ros
@pytest.mark.ros
def test_driver_takes_the_models_grid_and_accepts_agreeing_params(roscore, model50):
    log = roscore["tmp"] / "drv_ok.log"
    drv = _driver(roscore, "drv_ok", f"_model:={model50}", "_grid_size:=50",
                  log=open(log, "w"))
    try:
        end = time.monotonic() + 20
        while "pas_driver: grid" not in log.read_text():
            assert time.monotonic() < end and drv.poll() is None, log.read_text()
            time.sleep(0.1)
        time.sleep(0.3)
        assert drv.poll() is None, log.read_text()
    finally:
        _stop_group(drv)
    lines = [ln for ln in log.read_text().splitlines() if "pas_driver: grid" in ln]
    assert "grid 4 x 50 x 50 at 0.2 m" in lines[0] and str(model50) in lines[0], lines


@needs_ros
@pytest.mark.ros
def test_a_policy_trained_at_0_2_m_runs_through_the_chain(roscore, model50):
    env, tmp = roscore["env"], roscore["tmp"]
    lcm_port = free_port()
    url = f"tcpq://127.0.0.1:{lcm_port}"
    launch = infer = None
    log = tmp / "launch.log"
    try:
        launch = subprocess.Popen(
            ["roslaunch", str(ROOT / "launch" / "sim.launch"), "with_infer:=false",
             f"model:={model50}", f"lcm_port:={lcm_port}", "kinematics:=holonomic",
             "start_half_width:=3.0", "min_start_goal_dist:=3.0"],
            env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True)
        infer = subprocess.Popen([sys.executable, "-m", "pas.infer", "--model", str(model50),
                                  "--lcm-url", url], env=env, stdout=open(tmp / "infer.log", "w"),
                                 stderr=subprocess.STDOUT)
        end = time.monotonic() + 30
        while True:
            try:
                lc = lcm.LCM(url)
                break
            except RuntimeError:
                assert time.monotonic() < end, "no lcm hub"
                time.sleep(0.2)
        beats, cmds = [], []
        lc.subscribe(M.HEARTBEAT_CHANNEL, lambda c, d: beats.append(M.decode_heartbeat(d)))
        lc.subscribe(M.CMD_CHANNEL, lambda c, d: cmds.append(M.decode_velocity_cmd(d)))
        end = time.monotonic() + 40
        while not (beats and beats[-1].answered >= 8):
            assert time.monotonic() < end, "the chain answered no observations"
            assert infer.poll() is None, "pas.infer exited"
            assert launch.poll() is None, "a required node exited"
            lc.handle_timeout(100)
        assert beats[-1].rejected == 0, "pas.infer refused the driver's observations"
        assert any(abs(c.vx) + abs(c.vy) > 0 for c in cmds), "the policy never moved the robot"
        text = log.read_text()
        assert "grid 4 x 50 x 50 at 0.2 m" in text, text[-3000:]
    finally:
        stop_process(infer)
        _stop_group(launch)
        for p in (log, tmp / "infer.log"):
            if p.is_file():
                print(f"---- {p.name} (tail)\n" + "".join(p.read_text().splitlines(True)[-20:]))
