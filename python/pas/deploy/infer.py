"""The inference process: LCM observation_t in, TorchScript policy step, LCM velocity_cmd_t out.

    python -m pas.infer --model policy.ts --lcm-url tcpq://127.0.0.1:7700

Start-up, in this order, refusing cleanly (exit status 2, one line on stderr) at any failure:
the sha256 beside the file must match; the metadata (read from the archive without running it)
must be complete and agree with what the driver expects (``--kinematics``, ``--time-step``,
``--grid-frames``, ``--grid-size``, ``--grid-resolution``, each optional, named like the driver's
parameters; the launch files pass the driver's kinematics); ``torch.jit.load``; a probe forward
pass with the metadata's shapes must return a finite (1, 2) action and a hidden state of the
declared size; then ~20 warm-up calls (TorchScript's first calls are slow) while the heartbeat says
"warming up"; then "ready". A policy that corrects obs-orca (metadata ``prior: "obs-orca"``) is
given each observation's ``obs_orca_action`` (the driver's obs-orca action in that state) as its
fourth input; other policies take three and never read it.

Running: every received message goes through the guarded decoder (``pas.lcm_msgs``); hostile or
mismatched messages (grid shape, resolution, control period or kinematics other than the model's)
are counted and dropped, never raised; an observation whose geometry is not the model's is also
logged, the first at once and then at most every 5 s with the count, as one stderr line with both
geometries (the driver checks the same at its start-up when given the model file). Only the newest
observation is answered: observations that arrived while the policy was busy are counted as
skipped, never queued; one that is older than the newest already pending or answered (same
episode, seq and utime both not newer: reordered or duplicated on the wire) is counted as late
and dropped (``is_late``). The recurrent state is kept between observations and reset when the
episode id changes or the driver restarted (seq went backwards while utime did not;
``starts_over``). The answer is published at once and then repeated with a new seq at
``--keepalive-rate`` while its observation is younger than ``--hold`` seconds, so that the driver's
watchdog sees a live stream and stops the robot within 250 ms of this process dying.

Action to command (exactly the simulator's limits, from the metadata): holonomic, the velocity
change towards the desired velocity is limited to robot_max_accel * time_step and the speed to
robot_max_speed; unicycle, v = clip(v + clip(dv), +-robot_max_speed), omega = clip(dtheta) /
time_step, with v from the observation. The driver applies its own, independent safety limits.
A policy inside the obs-orca shield (metadata ``shield``): its velocity goes out as it is, and
the driver applies the shield and then the env's limits (``ObsOrca::shield``).

Arguments of the form ``name:=value`` (what roslaunch adds) are ignored.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np

from pas.deploy import lcm_msgs as M
from pas.deploy.export import ModelFileError, verify_model_file
from pas.deploy.lcm_tools import tcpq_accepts

__all__ = ["PolicyRunner", "action_to_command", "check_expected", "is_late", "starts_over",
           "state_vector", "InferenceNode", "main"]

STATE_STARTING, STATE_WARMING, STATE_READY, STATE_ERROR = 0, 1, 2, 3
MISMATCH_LOG_PERIOD = 5.0  # [s] between log lines about observations that do not fit the model


def _now_us() -> int:
    return int(time.time() * 1e6)


def action_to_command(kinematics: str, action, obs, limits: dict) -> tuple[float, float, float,
                                                                           float]:
    """Policy action -> (vx, vy, v, omega), with the env's own limits (see module docstring)."""
    a0, a1 = float(action[0]), float(action[1])
    if not (math.isfinite(a0) and math.isfinite(a1)):
        return 0.0, 0.0, 0.0, 0.0  # a broken policy output stops the robot
    dt = float(limits["time_step"])
    vmax = float(limits["robot_max_speed"])
    if kinematics == "holonomic":
        dvx, dvy = a0 - obs.vx, a1 - obs.vy
        n = math.hypot(dvx, dvy)
        max_dv = float(limits["robot_max_accel"]) * dt
        if n > max_dv:
            dvx, dvy = dvx * max_dv / n, dvy * max_dv / n
        vx, vy = obs.vx + dvx, obs.vy + dvy
        s = math.hypot(vx, vy)
        if s > vmax:
            vx, vy = vx * vmax / s, vy * vmax / s
        return vx, vy, 0.0, 0.0
    mdv, mdth = float(limits["unicycle_max_dv"]), float(limits["unicycle_max_dtheta"])
    dv = min(max(a0, -mdv), mdv)
    dth = min(max(a1, -mdth), mdth)
    v = min(max(obs.v + dv, -vmax), vmax)
    return 0.0, 0.0, v, dth / dt


def state_vector(kinematics: str, obs) -> np.ndarray:
    """The policy's robot state s^R from an observation_t, as the core env lays it out:
    (x - g_x, y - g_y, v_x, v_y) [m, m/s] in the map frame, float32; a unicycle adds heading
    [rad], v [m/s] and omega [rad/s]."""
    s = [obs.x - obs.goal_x, obs.y - obs.goal_y, obs.vx, obs.vy]
    if kinematics == "unicycle":
        s += [obs.theta, obs.v, obs.omega]
    return np.asarray(s, np.float32)


def is_late(obs, newest) -> bool:
    """`obs` is `newest` or older in the same episode (neither seq nor utime is newer): reordered
    or duplicated on the wire, never to be answered. `newest` None: nothing to be late for."""
    return newest is not None and obs.episode_id == newest.episode_id and \
        obs.seq <= newest.seq and obs.utime <= newest.utime


def starts_over(obs, last) -> bool:
    """The recurrent state restarts before `obs`: the first observation (`last` None), a new
    episode, or a driver restart (seq or utime went backwards from the last one answered)."""
    return last is None or obs.episode_id != last.episode_id or obs.seq <= last.seq or \
        obs.utime < last.utime


def check_expected(meta: dict, expected: dict, where: str = "model") -> None:
    """Raises ModelFileError, one line naming every mismatch, when the metadata differs from
    ``expected`` (keys kinematics, time_step, grid_frames, grid_size, grid_resolution; None or
    absent: not checked). The driver words its own start-up refusal the same way."""
    g = meta["grid"]
    model = {"kinematics": meta["kinematics"], "time_step": float(meta["limits"]["time_step"]),
             "grid_frames": int(g["frames"]), "grid_size": int(g["rows"]),
             "grid_resolution": float(g["resolution"])}
    bad = []
    for key, theirs in model.items():
        mine = expected.get(key)
        if mine is None:
            continue
        same = mine == theirs if isinstance(mine, (str, int)) else abs(mine - theirs) < 1e-6
        if not same:
            bad.append(f"{key} {mine:g} (driver) vs {theirs:g} (model)" if key != "kinematics"
                       else f"{key} {mine} (driver) vs {theirs} (model)")
    if bad:
        raise ModelFileError(
            f"{where} ({meta.get('method')}, {meta['kinematics']}, grid {g['frames']} x "
            f"{g['rows']} x {g['cols']} at {float(g['resolution']):g} m) does not match the "
            f"driver: {', '.join(bad)}; give the driver and pas.infer the same policy, or export "
            f"one for this robot")


class PolicyRunner:
    """A verified, loaded and warmed-up TorchScript policy with its recurrent state.

    ``expect``: what the driver will send (see ``check_expected``), checked before the model
    is loaded."""

    def __init__(self, model_path: str | Path, threads: int = 1, expect: dict | None = None):
        import torch

        self.torch = torch
        torch.set_flush_denormal(True)  # see pas.learn.agent.configure_torch
        torch.set_num_threads(max(1, int(threads)))
        self.sha256, self.meta = verify_model_file(model_path)
        check_expected(self.meta, expect or {}, str(model_path))
        try:
            self.module = torch.jit.load(str(model_path), map_location="cpu").eval()
        except Exception as e:  # noqa: BLE001 - any load failure is a refusal
            raise ModelFileError(f"{model_path}: torch.jit.load failed: {e}") from None
        g = self.meta["grid"]
        self.frames, self.rows, self.cols = int(g["frames"]), int(g["rows"]), int(g["cols"])
        self.resolution = float(g["resolution"])
        self.kinematics = self.meta["kinematics"]
        self.kin_code = M.KIN_UNICYCLE if self.kinematics == "unicycle" else M.KIN_HOLONOMIC
        self.state_dim = int(self.meta["state"]["dim"])
        self.hidden_dim = int(self.meta["hidden"]["dim"])
        self.limits = self.meta["limits"]
        self.time_step = float(self.limits["time_step"])
        self.hidden = torch.zeros(1, self.hidden_dim)
        self._grid = torch.zeros(1, self.frames, self.rows, self.cols, dtype=torch.uint8)
        self._state = torch.zeros(1, self.state_dim)
        # a policy that corrects obs-orca: obs-orca's action is its fourth input (export.py)
        self.prior = self.meta.get("prior")
        # a policy inside the obs-orca shield: its action goes out as it is (holonomic), the
        # driver shields it and then applies the env's limits (ObsOrca::shield)
        self.shield = self.meta.get("shield")
        self.probe()

    def probe(self) -> None:
        """One forward pass with the metadata's shapes; ModelFileError on any mismatch."""
        torch = self.torch
        try:
            with torch.inference_mode():
                a, h = self._forward(self._grid, self._state, torch.zeros(1, self.hidden_dim),
                                     torch.zeros(1, 2))
        except Exception as e:  # noqa: BLE001
            prior = f", {self.prior} action 1x2" if self.prior else ""
            raise ModelFileError(f"probe forward pass failed with the metadata's shapes "
                                 f"(grid 1x{self.frames}x{self.rows}x{self.cols}, state "
                                 f"1x{self.state_dim}, hidden 1x{self.hidden_dim}{prior}): "
                                 f"{str(e).splitlines()[0] if str(e) else type(e).__name__}") \
                from None
        if tuple(a.shape) != (1, 2) or tuple(h.shape) != (1, self.hidden_dim):
            raise ModelFileError(f"probe: action {tuple(a.shape)} / hidden {tuple(h.shape)}, "
                                 f"metadata says (1, 2) / (1, {self.hidden_dim})")
        if not bool(torch.isfinite(a).all()):
            raise ModelFileError("probe: non-finite action on an all-free grid")

    def _forward(self, grid, state, hidden, prior):
        """The module's step; `prior` (1, 2) is passed only to a policy that takes it."""
        if self.prior:
            return self.module(grid, state, hidden, prior)
        return self.module(grid, state, hidden)

    def warm_up(self, calls: int = 20, between=None) -> None:
        torch = self.torch
        gen = torch.Generator().manual_seed(0)
        h = torch.zeros(1, self.hidden_dim)
        with torch.inference_mode():
            for _ in range(calls):
                g = torch.randint(0, 3, self._grid.shape, dtype=torch.uint8, generator=gen)
                s = torch.randn(self._state.shape, generator=gen)
                _, h = self._forward(g, s, h, torch.randn(1, 2, generator=gen) * 0.1)
                if between is not None:
                    between()

    def reset(self) -> None:
        self.hidden = self.torch.zeros(1, self.hidden_dim)

    def matches(self, obs) -> str:
        """'' when `obs` fits the model, else a reason tag."""
        if obs.kinematics != self.kin_code:
            return "mismatch_kinematics"
        if (obs.num_frames, obs.rows, obs.cols) != (self.frames, self.rows, self.cols):
            return "mismatch_grid"
        if abs(obs.resolution - self.resolution) > 1e-9 or abs(obs.time_step - self.time_step) \
                > 1e-6:
            return "mismatch_grid"
        return ""

    def geometry(self) -> str:
        """The model's input, as ``describe`` writes an observation's."""
        kin = "unicycle" if self.kin_code == M.KIN_UNICYCLE else "holonomic"
        return (f"grid {self.frames} x {self.rows} x {self.cols} at {self.resolution:g} m, "
                f"time step {self.time_step:g} s, {kin}")

    @staticmethod
    def describe(obs) -> str:
        kin = {M.KIN_UNICYCLE: "unicycle", M.KIN_HOLONOMIC: "holonomic"}.get(
            obs.kinematics, f"kinematics {obs.kinematics}")
        return (f"grid {obs.num_frames} x {obs.rows} x {obs.cols} at {obs.resolution:g} m, "
                f"time step {obs.time_step:g} s, {kin}")

    def state_vector(self, obs) -> np.ndarray:
        return state_vector(self.kinematics, obs)

    def command(self, action, obs) -> tuple[float, float, float, float]:
        """(vx, vy, v, omega) to send for `action` in `obs`: the env's limits
        (``action_to_command``); a shielded policy's velocity as it is (non-finite: zero), which
        the driver shields and then limits (``ObsOrca::shield``)."""
        if not self.shield:
            return action_to_command(self.kinematics, action, obs, self.limits)
        a0, a1 = float(action[0]), float(action[1])
        if not (math.isfinite(a0) and math.isfinite(a1)):
            return 0.0, 0.0, 0.0, 0.0
        return a0, a1, 0.0, 0.0

    def step(self, obs) -> np.ndarray:
        torch = self.torch
        grid = torch.frombuffer(bytearray(obs.grid), dtype=torch.uint8).view(
            1, self.frames, self.rows, self.cols)
        state = torch.from_numpy(self.state_vector(obs)).view(1, self.state_dim)
        prior = torch.tensor([list(obs.obs_orca_action)], dtype=torch.float32)
        with torch.inference_mode():
            a, h = self._forward(grid, state, self.hidden, prior)
        self.hidden = h
        return a[0].numpy()


class InferenceNode:
    """LCM loop around a PolicyRunner (see the module docstring)."""

    def __init__(self, runner: PolicyRunner, lc, keepalive_rate: float = 20.0, hold: float = 0.5,
                 heartbeat_rate: float = 2.0, verbose: bool = True):
        self.runner, self.lc = runner, lc
        self.keepalive_period = 1.0 / keepalive_rate if keepalive_rate > 0 else math.inf
        self.hold = hold
        self.heartbeat_period = 1.0 / heartbeat_rate
        self.verbose = verbose
        self.rejects = M.RejectCounter()
        self.answered = self.skipped = self.late = self.lcm_errors = 0
        self.cmd_seq = self.hb_seq = 0
        self.state = STATE_STARTING
        self.latencies: collections.deque = collections.deque(maxlen=200)
        self.all_latencies: list[float] = []
        self.pending = None           # (observation, receive time) newest valid, unanswered
        self.last_answered = None     # the observation of the last answer
        self.answer = None            # (velocity_cmd_t, receive time of its observation)
        self.running = True
        self._next_hb = 0.0
        self._last_pub = -math.inf
        self._sha = bytes.fromhex(runner.sha256)
        self._last_mismatch_log = -math.inf
        self.mismatch_log: list[str] = []
        lc.subscribe(M.OBS_CHANNEL, self._on_observation)

    # -- LCM callback: guarded decode only, never raises ------------------------------------------
    def _on_observation(self, channel, data) -> None:
        try:
            obs = M.decode_observation(data)
        except M.MessageRejected as e:
            self.rejects.add(e.reason)
            return
        except Exception:  # noqa: BLE001 - nothing escapes into handle_timeout
            self.rejects.add("decoder_error")
            return
        reason = self.runner.matches(obs)
        if reason:
            self.rejects.add(reason)
            self._log_mismatch(obs)
            return
        if is_late(obs, self.pending[0] if self.pending is not None else self.last_answered):
            self.late += 1  # reordered or duplicated on the wire: never answered, no reset
            return
        if self.pending is not None:
            self.skipped += 1
        self.pending = (obs, time.monotonic())

    def _log_mismatch(self, obs) -> None:
        """One line at the first observation that does not fit the model, then at most every
        MISMATCH_LOG_PERIOD s with the count: the robot stays still, and the log says why."""
        now = time.monotonic()
        if now - self._last_mismatch_log < MISMATCH_LOG_PERIOD:
            return
        self._last_mismatch_log = now
        n = self.rejects.by_reason.get("mismatch_grid", 0) + \
            self.rejects.by_reason.get("mismatch_kinematics", 0)
        line = (f"pas.infer: observation refused ({n} so far): the driver sends "
                f"{self.runner.describe(obs)}; the model was trained on "
                f"{self.runner.geometry()} (set the driver's model parameter to this model)")
        self.mismatch_log.append(line)
        print(line, file=sys.stderr, flush=True)

    # -- publishing ---------------------------------------------------------------------------------
    def heartbeat(self) -> None:
        hb = M.types.heartbeat_t()
        self.hb_seq += 1
        hb.utime, hb.seq, hb.schema_version = _now_us(), self.hb_seq, M.SCHEMA_VERSION
        hb.state, hb.kinematics = self.state, self.runner.kin_code
        hb.model_sha256 = self._sha
        hb.answered, hb.skipped, hb.rejected = self.answered, self.skipped, self.rejects.total
        if self.latencies:
            lat = np.asarray(self.latencies)
            hb.latency_p50_ms = float(np.percentile(lat, 50))
            hb.latency_p99_ms = float(np.percentile(lat, 99))
            hb.latency_max_ms = float(lat.max())
        self._publish(M.HEARTBEAT_CHANNEL, hb.encode())

    def _publish(self, channel: str, data: bytes) -> None:
        """Publishes, counting a dropped link (the hub went away) instead of dying: the driver's
        watchdog stops the robot meanwhile, and LCM reconnects at a later publish."""
        try:
            self.lc.publish(channel, data)
        except OSError:
            self.lcm_errors += 1

    def _publish_cmd(self, cmd) -> None:
        self.cmd_seq += 1
        cmd.seq, cmd.utime = self.cmd_seq, _now_us()
        self._publish(M.CMD_CHANNEL, cmd.encode())
        self._last_pub = time.monotonic()

    def answer_pending(self) -> None:
        obs, t_recv = self.pending
        self.pending = None
        if starts_over(obs, self.last_answered):
            self.runner.reset()
        self.last_answered = obs
        action = self.runner.step(obs)
        vx, vy, v, omega = self.runner.command(action, obs)
        cmd = M.types.velocity_cmd_t()
        cmd.schema_version, cmd.kinematics = M.SCHEMA_VERSION, self.runner.kin_code
        cmd.vx, cmd.vy, cmd.v, cmd.omega = vx, vy, v, omega
        cmd.obs_seq, cmd.obs_utime, cmd.episode_id = obs.seq, obs.utime, obs.episode_id
        cmd.inference_ms = (time.monotonic() - t_recv) * 1e3
        self._publish_cmd(cmd)
        lat = (time.monotonic() - t_recv) * 1e3
        self.latencies.append(lat)
        self.all_latencies.append(lat)
        self.answered += 1
        self.answer = (cmd, t_recv)

    def spin_once(self) -> None:
        now = time.monotonic()
        wait = self._next_hb - now
        if self.answer is not None:
            wait = min(wait, self.keepalive_period)
        try:
            self.lc.handle_timeout(max(0, min(int(wait * 1000), 100)))
            for _ in range(1000):  # drain the queue: only the newest observation is answered
                if self.lc.handle_timeout(0) <= 0:
                    break
        except OSError:  # a signal interrupted select(), or the LCM link dropped: go on
            self.lcm_errors += 1
            if self.running:
                time.sleep(0.02)
        if self.pending is not None and self.state == STATE_READY:
            self.answer_pending()
        now = time.monotonic()
        if self.answer is not None:
            cmd, t_recv = self.answer
            if now - t_recv > self.hold:
                self.answer = None
            elif now - self._last_pub >= self.keepalive_period:
                self._publish_cmd(cmd)
        if now >= self._next_hb:
            self.heartbeat()
            self._next_hb = now + self.heartbeat_period

    def run(self, max_runtime: float | None = None) -> None:
        end = time.monotonic() + max_runtime if max_runtime else math.inf
        self.state = STATE_WARMING
        self.heartbeat()
        self.runner.warm_up(20, between=self.heartbeat)
        self.state = STATE_READY
        self.heartbeat()
        self._next_hb = time.monotonic() + self.heartbeat_period
        if self.verbose:
            print(f"pas.infer: ready ({self.runner.meta['method']}, {self.runner.geometry()}, "
                  f"sha256 {self.runner.sha256[:12]}...)", flush=True)
        while self.running and time.monotonic() < end:
            self.spin_once()

    def summary(self) -> dict:
        lat = np.asarray(self.all_latencies) if self.all_latencies else np.zeros(1)
        return {"answered": self.answered, "skipped": self.skipped, "late": self.late,
                "lcm_errors": self.lcm_errors,
                "rejected": self.rejects.total, "rejected_by_reason": dict(self.rejects.by_reason),
                "latency_ms": {"p50": float(np.percentile(lat, 50)),
                               "p99": float(np.percentile(lat, 99)), "max": float(lat.max()),
                               "n": len(self.all_latencies)}}


def main(argv=None) -> int:
    argv = [a for a in (sys.argv[1:] if argv is None else argv) if ":=" not in a]
    ap = argparse.ArgumentParser(prog="python -m pas.infer", description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, help="TorchScript file written by pas.export")
    ap.add_argument("--lcm-url", default="tcpq://127.0.0.1:7700",
                    help="LCM provider URL (tcpq://127.0.0.1:PORT with the lcm hub, or memq://)")
    ap.add_argument("--lcm-connect-timeout", type=float, default=15.0,
                    help="keep trying to reach the LCM hub this long at start [s]")
    ap.add_argument("--kinematics", choices=("unicycle", "holonomic"), default=None,
                    help="the driver's kinematics: refuse a model trained for the other")
    ap.add_argument("--time-step", type=float, default=None,
                    help="the driver's observation period [s]: refuse a model of another")
    ap.add_argument("--grid-frames", type=int, default=None, help="the driver's grid frames")
    ap.add_argument("--grid-size", type=int, default=None, help="the driver's cells per side")
    ap.add_argument("--grid-resolution", type=float, default=None,
                    help="the driver's grid resolution [m per cell]")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    ap.add_argument("--keepalive-rate", type=float, default=20.0,
                    help="repeat the current answer at this rate [Hz]")
    ap.add_argument("--hold", type=float, default=0.5,
                    help="repeat an answer only while its observation is younger than this [s]")
    ap.add_argument("--heartbeat-rate", type=float, default=2.0, help="[Hz]")
    ap.add_argument("--max-runtime", type=float, default=None, help="exit after this many s")
    ap.add_argument("--stats-json", default=None, help="write counters and latency here on exit")
    args = ap.parse_args(argv)

    try:
        runner = PolicyRunner(args.model, threads=args.threads, expect={
            "kinematics": args.kinematics, "time_step": args.time_step,
            "grid_frames": args.grid_frames, "grid_size": args.grid_size,
            "grid_resolution": args.grid_resolution})
    except ModelFileError as e:
        print(f"pas.infer: refusing the model: {e}", file=sys.stderr)
        return 2
    import lcm

    give_up = time.monotonic() + args.lcm_connect_timeout
    while True:  # the hub may come up after us (roslaunch starts everything together)
        try:
            # A tcpq hub is asked first whether it listens, so that LCM itself never tries a
            # closed port (it prints "Connection refused" to stderr on each try).
            if not tcpq_accepts(args.lcm_url):
                raise ConnectionRefusedError(f"nothing listens at {args.lcm_url}")
            lc = lcm.LCM(args.lcm_url)
            break
        except Exception as e:  # noqa: BLE001
            if time.monotonic() > give_up:
                port = args.lcm_url.rpartition(":")[2] if args.lcm_url.startswith("tcpq://") \
                    else ""
                hint = (f"; start the hub: python -m pas.lcm_tools hub --port {port}"
                        if port.isdigit() else "")
                print(f"pas.infer: cannot open LCM {args.lcm_url}: {e}{hint}", file=sys.stderr)
                return 3
            time.sleep(0.25)
    node = InferenceNode(runner, lc, args.keepalive_rate, args.hold, args.heartbeat_rate)

    def stop(*_):
        node.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    node.run(args.max_runtime)
    s = node.summary()
    print("pas.infer: " + json.dumps(s), flush=True)
    if args.stats_json:
        from pas.util import atomic_write_bytes

        atomic_write_bytes(args.stats_json, json.dumps(s, indent=1).encode())
    return 0
