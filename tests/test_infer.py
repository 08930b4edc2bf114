"""pas.infer: the inference process over LCM.

Kinds: in-process tests over memq:// (latest-only answering, recurrent-state resets, hostile and
mismatched messages counted and dropped, the action-to-command limits) and one process test over
tcpq:// with the lcm wheel's hub on 127.0.0.1 (ready heartbeat after warm-up, one answer per
observation, keep-alive repeats that stop after the hold time, hostile messages survived). Every
process a test starts is stopped by PID in a finally block.
"""

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
lcm = pytest.importorskip("lcm")

from pas.deploy import export as E  # noqa: E402
from pas.deploy import lcm_msgs as M  # noqa: E402
from pas.config import load_config  # noqa: E402
from pas.deploy.infer import InferenceNode, PolicyRunner, action_to_command  # noqa: E402
from pas.deploy.lcm_tools import free_port, start_hub, stop_process  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["model.channels=[8,16,16,16,8]", "model.latent_dim=16", "model.rnn_hidden=16",
         "model.rnn_input=16", "model.actor_hidden=16", "model.critic_hidden=[16,8]"]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    from pas.learn.agent import build_agent

    torch.manual_seed(0)
    out = tmp_path_factory.mktemp("infer") / "policy.ts"
    E.export_policy(build_agent(load_config([], SMALL)), out, parity_steps=4)
    return out


@pytest.fixture(scope="module")
def goal_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("goal") / "goal.ts"
    E.export_goal_seeker(load_config([]), out)
    return out


def obs_msg(seq, episode=1, x=3.0, y=4.0, vx=0.0, vy=0.0, rows=100, kin=0, utime=None,
            obs_orca=(0.0, 0.0)):
    o = M.types.observation_t()
    o.utime = utime if utime is not None else 1_000_000 + seq * 250_000
    o.seq, o.schema_version, o.episode_id, o.kinematics = seq, M.SCHEMA_VERSION, episode, kin
    o.x, o.y, o.vx, o.vy, o.goal_x, o.goal_y = x, y, vx, vy, 0.0, 0.0
    o.obs_orca_action = list(obs_orca)
    o.time_step, o.resolution = 0.25, 0.1
    o.num_frames, o.rows, o.cols = 4, rows, rows
    o.num_cells = 4 * rows * rows
    o.grid = bytes(o.num_cells)
    return o


class Capture:
    def __init__(self, lc):
        self.cmds, self.hbs = [], []
        lc.subscribe(M.CMD_CHANNEL, lambda c, d: self.cmds.append(M.decode_velocity_cmd(d)))
        lc.subscribe(M.HEARTBEAT_CHANNEL, lambda c, d: self.hbs.append(M.decode_heartbeat(d)))


def pump(lc):
    for _ in range(1000):
        if lc.handle_timeout(0) <= 0:
            break


def memq_node(path):
    lc = lcm.LCM("memq://")
    node = InferenceNode(PolicyRunner(path), lc, keepalive_rate=20, hold=0.5, verbose=False)
    node.state = 2  # ready (warm-up is exercised by the process test)
    return lc, node, Capture(lc)


def test_latest_only(model):
    lc, node, cap = memq_node(model)
    for s in range(1, 11):
        lc.publish(M.OBS_CHANNEL, obs_msg(s).encode())
    node.spin_once()
    pump(lc)
    answered = {c.obs_seq for c in cap.cmds}
    assert answered == {10} and node.skipped == 9 and node.answered == 1


def test_each_observation_answered_and_hidden_reset(model):
    lc, node, cap = memq_node(model)
    runner = node.runner
    outs = []
    for s in range(1, 4):
        lc.publish(M.OBS_CHANNEL, obs_msg(s).encode())
        node.spin_once()
        pump(lc)
        outs.append(runner.hidden.clone())
    assert sorted({c.obs_seq for c in cap.cmds}) == [1, 2, 3]
    # The hidden state moves with every step (else the resets below would prove nothing)...
    assert not torch.allclose(outs[2], outs[0]) and not torch.allclose(outs[1], outs[0])
    # ...and the same observation in a new episode starts from a zero hidden state again.
    lc.publish(M.OBS_CHANNEL, obs_msg(4, episode=2, utime=1_250_000).encode())
    node.spin_once()
    pump(lc)
    assert torch.allclose(runner.hidden, outs[0])
    # A driver restart (seq back to 1) resets too.
    lc.publish(M.OBS_CHANNEL, obs_msg(1, episode=2, utime=1_250_000).encode())
    node.spin_once()
    pump(lc)
    assert torch.allclose(runner.hidden, outs[0])


def test_a_policy_that_corrects_obs_orca_is_given_the_observations_obs_orca_action(tmp_path):
    """The message's obs_orca_action is the exported prior policy's fourth input: its command is
    the eager agent's with that prior (untrained: obs-orca's action itself, within the env's
    limits), and another obs_orca_action gives another command. A policy without a prior never
    reads the field."""
    from pas.learn.agent import build_agent

    torch.manual_seed(0)
    agent = build_agent(load_config([], [*SMALL, "model.prior=obs-orca",
                                         "model.action_dist=gaussian"]))
    out = tmp_path / "prior.ts"
    E.export_policy(agent, out, parity_steps=4)
    lc, node, cap = memq_node(out)
    assert node.runner.prior == "obs-orca"
    for seq, prior in ((1, (0.2, -0.1)), (2, (-0.15, 0.05))):
        o = obs_msg(seq, obs_orca=prior)
        lc.publish(M.OBS_CHANNEL, o.encode())
        node.spin_once()
        pump(lc)
        vx, vy, _, _ = action_to_command("holonomic", prior, o, node.runner.limits)
        assert (cap.cmds[-1].obs_seq, cap.cmds[-1].vx, cap.cmds[-1].vy) == pytest.approx(
            (seq, vx, vy), abs=1e-6)
    assert cap.cmds[0].vx != pytest.approx(cap.cmds[1].vx)


def test_a_policy_without_a_prior_ignores_obs_orca_action(model):
    lc, node, cap = memq_node(model)
    assert node.runner.prior is None
    for seq, prior in ((1, (0.0, 0.0)), (2, (1.5, -1.0))):
        lc.publish(M.OBS_CHANNEL, obs_msg(seq, episode=seq, obs_orca=prior).encode())
        node.spin_once()
        pump(lc)
    assert (cap.cmds[0].vx, cap.cmds[0].vy) == (cap.cmds[1].vx, cap.cmds[1].vy)


def test_hostile_and_mismatched_messages_counted(model):
    lc, node, cap = memq_node(model)
    good = obs_msg(1).encode()
    nan = obs_msg(2)
    nan.x = math.nan
    hostile = [good[:100], good + b"x", b"", b"\0" * 7, E.__doc__.encode()[:64],
               M.types.heartbeat_t().encode(), nan.encode(), obs_msg(3, rows=50).encode(),
               obs_msg(4, kin=1).encode()]
    big = bytearray(obs_msg(5, rows=8).encode()[:300])
    hdr = len(obs_msg(5, rows=8).encode()) - 256
    big[hdr - 4:hdr] = (2**31 - 1).to_bytes(4, "big")
    hostile.append(bytes(big))
    for h in hostile:
        lc.publish(M.OBS_CHANNEL, h)
    node.spin_once()
    pump(lc)
    assert node.rejects.total == len(hostile) and not cap.cmds
    assert node.rejects.by_reason["mismatch_grid"] == 1
    assert node.rejects.by_reason["mismatch_kinematics"] == 1
    lc.publish(M.OBS_CHANNEL, obs_msg(9).encode())
    node.spin_once()
    pump(lc)
    assert [c.obs_seq for c in cap.cmds] == [9]


def test_action_to_command_limits():
    lim = {"time_step": 0.25, "robot_max_speed": 2.0, "robot_max_accel": 1.0,
           "unicycle_max_dv": 0.1, "unicycle_max_dtheta": 0.25}
    o = obs_msg(1, vx=1.0, vy=0.0)
    vx, vy, _, _ = action_to_command("holonomic", [5.0, 0.0], o, lim)
    assert (vx, vy) == pytest.approx((1.25, 0.0))
    o.vx = 2.0
    vx, vy, _, _ = action_to_command("holonomic", [3.0, 0.5], o, lim)
    assert math.hypot(vx, vy) == pytest.approx(2.0)
    o.v = 0.45
    _, _, v, w = action_to_command("unicycle", [0.5, -3.0], o, dict(lim, robot_max_speed=0.5))
    assert (v, w) == pytest.approx((0.5, -1.0))
    assert action_to_command("unicycle", [math.nan, 0.0], o, lim) == (0.0, 0.0, 0.0, 0.0)


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (env.get("PYTHONPATH"), str(ROOT / "python"))
                                        if p)
    return env


def _wait(lc, cond, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not cond():
        lc.handle_timeout(20)
    return cond()


def test_process_over_tcpq(goal_model):
    hub = proc = None
    try:
        hub, url = start_hub()
        proc = subprocess.Popen([sys.executable, "-m", "pas.infer", "--model", str(goal_model),
                                 "--lcm-url", url, "__name:=infer"], env=_env(),
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lc = lcm.LCM(url)
        cap = Capture(lc)
        assert _wait(lc, lambda: any(h.state == 2 for h in cap.hbs), 60), "never ready"
        t_ready = time.monotonic()
        for s in range(1, 6):
            lc.publish(M.OBS_CHANNEL, obs_msg(s).encode())
            assert _wait(lc, lambda: any(c.obs_seq == s for c in cap.cmds), 2.0)
            _wait(lc, lambda: False, 0.08)
        first = [c for c in cap.cmds if c.obs_seq == 1][0]
        # Goal seeker from (3, 4) at rest: 0.25 m/s towards the goal after the accel limit.
        assert (first.vx, first.vy) == pytest.approx((-0.15, -0.2), abs=1e-6)
        # Hostile messages on the observation channel do not kill it.
        for h in (b"", b"\xff" * 9, obs_msg(6).encode()[:-5], M.types.heartbeat_t().encode()):
            lc.publish(M.OBS_CHANNEL, h)
        lc.publish(M.OBS_CHANNEL, obs_msg(7).encode())
        assert _wait(lc, lambda: any(c.obs_seq == 7 for c in cap.cmds), 2.0)
        # Keep-alive: the answer to 7 repeats with new seqs, then stops after the hold time.
        _wait(lc, lambda: False, 1.0)
        rep = [c for c in cap.cmds if c.obs_seq == 7]
        assert 5 <= len(rep) <= 14, len(rep)
        seqs = [c.seq for c in cap.cmds]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        n = len(cap.cmds)
        _wait(lc, lambda: False, 0.4)
        assert len(cap.cmds) == n, "repeats must stop after the hold time"
        assert _wait(lc, lambda: cap.hbs[-1].rejected >= 4 and cap.hbs[-1].answered == 6, 2.0)
        assert proc.poll() is None
        assert time.monotonic() - t_ready < 30
    finally:
        stop_process(proc)
        stop_process(hub)
    out = proc.stdout.read()
    assert "ready" in out and '"answered": 6' in out, out


def test_started_before_its_hub_it_waits_quietly_and_connects(goal_model):
    """roslaunch starts pas.infer and the hub together: until the hub listens, pas.infer waits
    without LCM's "Connection refused" lines, then connects and becomes ready."""
    hub = proc = None
    port = free_port()
    url = f"tcpq://127.0.0.1:{port}"
    try:
        proc = subprocess.Popen([sys.executable, "-m", "pas.infer", "--model", str(goal_model),
                                 "--lcm-url", url], env=_env(), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        time.sleep(2.0)  # pas.infer is up and polling the closed port
        assert proc.poll() is None
        hub, _ = start_hub(port)
        lc = lcm.LCM(url)
        cap = Capture(lc)
        assert _wait(lc, lambda: any(h.state == 2 for h in cap.hbs), 60), "never ready"
    finally:
        stop_process(proc)
        stop_process(hub)
    out = proc.stdout.read()
    assert "ready" in out, out
    assert "refused" not in out.lower() and "unable to connect" not in out.lower(), out
