"""Offline replay: a rosbag of pas_driver's inputs -> its observations -> the policy's commands.

    python -m pas.replay inputs.bag --model policy.ts --out DIR [--set person_radius=0.35]

The bag is what ``record_bag:=`` in launch/sim.launch or launch/turtlebot2i.launch records: the
driver's scan, detections, odometry, TF and goal, and its receipt log (``pas_driver/receipts``:
the order in which it handled them, and when). Three steps:

1. ``pas_replay`` (cpp/ros/tools/replay.cc, built beside pas_driver) feeds the messages to the
   driver's own code (``ObservationStream``, cpp/ros/src/observation_stream.cc) in the driver's
   order at the driver's receipt times, with its timer ticks, as the receipt log says (a bag
   without the log: in the recorder's order, on the bag's clock): the observations are the ones
   pas_driver made of these inputs, from the same C++ code, not a second implementation. A
   receipt whose message the bag lacks is skipped and counted, and said in one line: the replay
   is then not exact from there on. Its parameters: the YAML file
   the launch files load (``--params``, default launch/driver_params.yaml), then ``--set
   NAME=VALUE`` (what a launch file or rosrun's ``_NAME:=VALUE`` sets, typed as rosrun types
   it), then the model's geometry, as the driver takes it from its ``model`` parameter.
2. The policy runs on every observation as pas.infer runs it: the sha256-verified TorchScript
   file, one torch thread, the same 20 warm-up calls, the recurrent state carried and reset at a
   new episode, ``PolicyRunner.command`` (the model's limits). pas.infer answers only the newest
   observation when it falls behind; the replay answers every one.
3. Outputs in ``--out``: ``observations.lcmlog`` (an LCM event log of the observation_t
   messages, timestamped with their receipt time; ``lcm-logplayer`` plays it to pas.infer),
   ``commands.csv`` (per observation: receipt time and scan stamp [s], seq, episode, the command
   vx, vy [m/s, map frame], v [m/s], omega [rad/s]), ``replay.gif`` or ``replay.mp4`` (one frame
   per observation, in real time: the grid stack oldest first, robot-centred, +y up, with the
   goal direction and the command), ``replay.json`` (counts, topics, parameters, model), and
   ``pas_replay.log`` (the driver code's log lines: goals, rejected scans).

The exported TorchScript policy has no decoder (pas.export scripts the on-robot forward pass
only), so the animation shows the grids, not a PaS-VAE's decoded estimate.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pas.config import ConfigError, read_yaml
from pas.deploy import lcm_msgs as M
from pas.deploy.export import ModelFileError
from pas.deploy.infer import PolicyRunner, starts_over
from pas.resources import current_clone, find_data
from pas.util import PasError, atomic_replace, atomic_write_bytes

__all__ = ["ReplayStep", "find_replay_binary", "driver_arguments", "rebuild_observations",
           "order_note", "run_policy", "write_commands", "render_frames", "write_video", "main"]

DEFAULT_PARAMS = "launch/driver_params.yaml"  # found by pas.resources.find_data
CSV_COLUMNS = ["receipt_time", "stamp", "obs_seq", "episode_id", "vx", "vy", "v", "omega"]


@dataclass
class ReplayStep:
    """One observation as the driver made it, and the policy's answer."""

    receipt_time: float  # [s] receipt time (bag clock) of the message that completed it
    obs: object          # the decoded observation_t
    command: tuple[float, float, float, float] | None = None  # (vx, vy, v, omega)


# ---- step 1: the driver's code on the bag --------------------------------------------------------


def find_replay_binary(given: str | None = None) -> Path:
    """``given``, else pas_replay in ``$PAS_ROS_PACKAGE_DIR``, in a ``pas_ros`` package on
    ``$ROS_PACKAGE_PATH``, in the newest ``build*/ros/pas_ros`` of the clone that holds the
    current folder, or on PATH."""
    if given:
        return Path(given)
    cands = []
    if os.environ.get("PAS_ROS_PACKAGE_DIR"):
        cands.append(Path(os.environ["PAS_ROS_PACKAGE_DIR"]) / "pas_replay")
    for d in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        cands.append(Path(d) / "pas_ros" / "pas_replay")
    clone = current_clone()
    if clone is not None:
        cands += sorted(clone.glob("build*/ros/pas_ros/pas_replay"),
                        key=lambda p: -p.stat().st_mtime)
    on_path = shutil.which("pas_replay")
    cands += [Path(on_path)] if on_path else []
    for c in cands:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise PasError("pas_replay not found: build it with the driver (cmake --build build "
                   "--target pas_replay; needs librosbag-storage-dev) or give --replay-bin")


def _rosrun_text(value) -> str:
    """A YAML value as rosrun's _name:=value text that roscpp types back to the same type."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if not value.is_integer() else f"{value:.1f}"
    return str(value)


def driver_arguments(model: Path, params: Path, sets: list[str]) -> list[str]:
    """The driver's parameters as pas_replay's ``_name:=value`` arguments: the YAML file, then
    ``sets`` (NAME=VALUE), then the model."""
    try:
        base = read_yaml(params)
    except ConfigError as e:
        raise PasError(str(e)) from None
    args = [f"_{k}:={_rosrun_text(v)}" for k, v in base.items() if not isinstance(v, (dict, list))]
    for s in sets:
        name, eq, value = s.partition("=")
        if not eq or not name:
            raise PasError(f"--set {s!r}: expected NAME=VALUE (a pas_driver parameter)")
        args.append(f"_{name}:={value}")
    return args + [f"_model:={model}"]


def rebuild_observations(bag: Path, out: Path, binary: Path, driver_args: list[str],
                         topics: dict[str, str] | None = None) -> tuple[list[ReplayStep], dict]:
    """Runs pas_replay on ``bag``; returns the observations in order and its summary (strings;
    ``order`` is ``receipts`` or ``bag``). Writes ``out``/observations.lcmlog,
    ``out``/pas_replay.log. ``topics``: role (scan, odom, detections, goal, receipts) -> topic."""
    if not bag.is_file():
        raise PasError(f"{bag}: no such bag")
    log_path, summary_path = out / "observations.lcmlog", out / "pas_replay.json"
    cmd = [str(binary), str(bag), str(log_path), "--summary", str(summary_path)]
    for role, topic in (topics or {}).items():
        cmd += [f"--{role}", topic]
    r = subprocess.run(cmd + driver_args, capture_output=True, text=True)
    (out / "pas_replay.log").write_text(r.stdout + r.stderr)
    if r.returncode != 0:
        tail = (r.stderr.strip() or r.stdout.strip()).splitlines()[-1:] or ["no output"]
        raise PasError(f"pas_replay failed (exit {r.returncode}): {tail[0]}")
    summary = json.loads(summary_path.read_text())
    summary_path.unlink()
    return read_observation_log(log_path), summary


def order_note(summary: dict) -> str | None:
    """One line when the replay may differ from what the driver made: no receipt log in the bag,
    or receipts the bag has no message for, or receipts the recorder dropped; else None."""
    if summary.get("order") != "receipts":
        return ("the bag has no receipt log (pas_driver/receipts, recorded by record_bag:= since "
                "the driver publishes it): messages in the recorder's order and times, which can "
                "differ from the driver's where inputs arrive within milliseconds")
    unmatched = int(summary.get("unmatched_receipts", 0))
    missed = int(summary.get("missed_receipts", 0))
    if not unmatched and not missed:
        return None
    by_input = summary.get("unmatched_receipts_by_input") or {}
    what = []
    if unmatched:
        what.append(f"{unmatched} of the driver's {summary.get('receipts')} receipts name a "
                    "message the bag lacks (" +
                    ", ".join(f"{k} {v}" for k, v in sorted(by_input.items())) + ")")
    if missed:
        what.append(f"{missed} receipts were not recorded")
    return "; ".join(what) + ": the replay is not exact from the first of them on"


def read_observation_log(path: Path) -> list[ReplayStep]:
    """The observations of an LCM log written by pas_replay, through the guarded decoder."""
    import lcm

    steps = []
    for ev in lcm.EventLog(str(path), "r"):
        try:
            obs = M.decode_observation(ev.data)
        except M.MessageRejected as e:
            raise PasError(f"{path}: event {ev.eventnum} rejected ({e.reason})") from None
        steps.append(ReplayStep(ev.timestamp * 1e-6, obs))
    return steps


# ---- step 2: the policy on them ------------------------------------------------------------------


def run_policy(runner: PolicyRunner, steps: list[ReplayStep]) -> None:
    """Sets each step's command, carrying the recurrent state as pas.infer does: reset when the
    episode id changes, or seq or utime goes backwards (a driver restart)."""
    last = None
    for st in steps:
        o = st.obs
        why = runner.matches(o)
        if why:
            raise PasError(f"observation {o.seq}: {why}: the driver sent {runner.describe(o)}, "
                           f"the model takes {runner.geometry()}")
        if starts_over(o, last):
            runner.reset()
        last = o
        action = runner.step(o)
        st.command = runner.command(action, o)


def write_commands(path: Path, steps: list[ReplayStep]) -> None:
    """commands.csv: CSV_COLUMNS, floats written exactly (repr)."""
    with atomic_replace(path, suffix=".csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for st in steps:
            w.writerow([repr(st.receipt_time), repr(st.obs.utime * 1e-6), st.obs.seq,
                        st.obs.episode_id, *map(repr, st.command)])


# ---- step 3: the animation -----------------------------------------------------------------------

CODE_RGB = np.array([[255, 255, 255], [150, 150, 150], [0, 0, 0]], np.uint8)  # free unknown occ
SCALE, GAP, CAPTION = 3, 8, 22  # pixels per cell, between frames, caption height


def render_frames(steps: list[ReplayStep]) -> list[np.ndarray]:
    """One RGB image per observation: its frames side by side, oldest first, each robot-centred
    with +y up; on the newest the robot, the goal direction (green) and the command (red); the
    caption's time is since the first observation."""
    from PIL import Image, ImageDraw

    images = []
    t0 = steps[0].receipt_time if steps else 0.0
    for st in steps:
        o = st.obs
        stack = np.frombuffer(bytes(o.grid), np.uint8).reshape(o.num_frames, o.rows, o.cols)
        h, w = o.rows * SCALE, o.cols * SCALE
        width = o.num_frames * w + (o.num_frames - 1) * GAP
        canvas = np.full((CAPTION + h, width + (-width) % 16, 3), 255, np.uint8)
        canvas = np.pad(canvas, ((0, (-canvas.shape[0]) % 16), (0, 0), (0, 0)),
                        constant_values=255)
        for k in range(o.num_frames):
            rgb = CODE_RGB[np.minimum(stack[k][::-1], 2)]  # row index along +y: flip for +y up
            x0 = k * (w + GAP)
            canvas[CAPTION:CAPTION + h, x0:x0 + w] = rgb.repeat(SCALE, 0).repeat(SCALE, 1)
        img = Image.fromarray(canvas)
        d = ImageDraw.Draw(img)
        cx, cy = (o.num_frames - 1) * (w + GAP) + w / 2, CAPTION + h / 2
        px_per_m = SCALE / o.resolution
        d.ellipse([cx - 4, cy - 4, cx + 4, cy + 4], fill=(255, 200, 0), outline=(0, 0, 0))
        gx, gy = o.goal_x - o.x, o.goal_y - o.y
        dist = math.hypot(gx, gy)
        if dist > 1e-6:
            r = min(dist * px_per_m, h / 2 - 2)
            d.line([cx, cy, cx + gx / dist * r, cy - gy / dist * r], fill=(0, 160, 0), width=2)
        vx, vy, v, omega = st.command or (0.0, 0.0, 0.0, 0.0)
        if o.kinematics == M.KIN_UNICYCLE:
            vx, vy = v * math.cos(o.theta), v * math.sin(o.theta)
        d.line([cx, cy, cx + vx * px_per_m, cy - vy * px_per_m], fill=(220, 0, 0), width=2)
        cmd = (f"v {v:+.2f} m/s w {omega:+.2f} rad/s" if o.kinematics == M.KIN_UNICYCLE
               else f"v ({vx:+.2f}, {vy:+.2f}) m/s")
        d.text((4, 4), f"obs {o.seq}  episode {o.episode_id}  t {st.receipt_time - t0:.2f} s  "
                       f"frames oldest -> newest  {cmd}  goal {dist:.2f} m", fill=(0, 0, 0))
        images.append(np.asarray(img))
    return images


def write_video(frames: list[np.ndarray], path: Path, fps: float) -> None:
    """GIF or MP4 (by suffix) via imageio, atomically."""
    import imageio.v2 as imageio

    options = (dict(format="GIF", duration=1000.0 / fps, loop=0) if path.suffix == ".gif" else
               dict(format="FFMPEG", fps=fps, codec="libx264", macro_block_size=16,
                    ffmpeg_log_level="error"))
    with atomic_replace(path, suffix=path.suffix) as tmp:
        imageio.mimwrite(tmp, frames, **options)


# ---- command line --------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m pas.replay", description=__doc__.split("\n")[0])
    p.add_argument("bag", help="rosbag of the driver's inputs (record_bag:= of the launch files)")
    p.add_argument("--model", required=True, help="the TorchScript policy file (pas.export)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--params", default=str(DEFAULT_PARAMS),
                   help="the driver's parameter file (default launch/driver_params.yaml, the shipped "
                        "one when the current folder has none)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a driver parameter as the launch file set it, e.g. person_radius=0.35 "
                        "(sim.launch, holonomic); repeatable")
    for role in ("scan", "odom", "detections", "goal", "receipts"):
        p.add_argument(f"--{role}-topic", default=None,
                       help=f"the {role} topic, when the bag has several of its type")
    p.add_argument("--video", choices=("gif", "mp4", "none"), default="gif",
                   help="replay.gif (default), replay.mp4, or no animation")
    p.add_argument("--replay-bin", default=None, help="the pas_replay executable")
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    out, bag, model = Path(args.out), Path(args.bag).resolve(), Path(args.model).resolve()
    out.mkdir(parents=True, exist_ok=True)
    try:  # verified, loaded and probed before the bag is read: a bad model fails first
        runner = PolicyRunner(model, threads=1)
    except ModelFileError as e:
        raise PasError(f"refusing the model: {e}") from None
    topics = {r: getattr(args, f"{r}_topic")
              for r in ("scan", "odom", "detections", "goal", "receipts")
              if getattr(args, f"{r}_topic")}
    driver_args = driver_arguments(model, find_data(args.params), args.set)
    steps, summary = rebuild_observations(bag, out, find_replay_binary(args.replay_bin),
                                          driver_args, topics)
    note = order_note(summary)
    if note:
        print(f"pas.replay: {note}", file=sys.stderr)
    runner.warm_up(20)  # as pas.infer does before its first answer
    run_policy(runner, steps)
    write_commands(out / "commands.csv", steps)
    video = None
    if args.video != "none" and steps:
        video = out / f"replay.{args.video}"
        write_video(render_frames(steps), video, 1.0 / runner.time_step)
    report = {"bag": str(bag), "model": str(model), "model_sha256": runner.sha256,
              "method": runner.meta.get("method"), "geometry": runner.geometry(),
              "observations": len(steps),
              "episodes": sorted({st.obs.episode_id for st in steps}),
              "decoder": "none: the exported policy has no decoder; the animation shows grids",
              "driver_arguments": driver_args, "pas_replay": summary,
              "files": ["observations.lcmlog", "commands.csv", "pas_replay.log"] +
                       ([video.name] if video else [])}
    atomic_write_bytes(out / "replay.json", (json.dumps(report, indent=1) + "\n").encode())
    order = ("the driver's receipt order" if summary.get("order") == "receipts"
             else "the recorder's order")
    print(f"pas.replay: {len(steps)} observations from {bag.name} "
          f"({summary.get('observations')} by the driver's code in {order}, episodes "
          f"{report['episodes']}), commands in {out / 'commands.csv'}"
          + (f", animation {video}" if video else ""), file=sys.stderr)
    return 0
